//! docs/MODEL.md check 6 on prepared packings: σ_yy(bulk) ≈ P at rest and in steady shear, and in
//! steady shear the momentum balance between the walls, the bulk stress and the fluid drag.

use crate::common::*;
use arrest::core::Drive;
use arrest::measure::instant::{MeasureSet, Window, sample};

#[test]
fn settled_packing_carries_the_imposed_pressure() {
    let mut s = prepared_packing(150, 3.0, 0.4, 1e3, 3);
    let w = Window::new(&s, 3.0);
    let m = sample(s.evaluated(), &w, MeasureSet::ALL);
    assert!((m.stress.yy - 1.0).abs() < 0.05, "σ_yy = {} (P = 1)", m.stress.yy);
    assert!(m.stress.xy.abs() < 0.05, "σ_xy = {} at rest", m.stress.xy);
    assert!(
        m.packing_fraction > 0.6 && m.contact_number > 2.5,
        "φ = {}, Z = {}",
        m.packing_fraction,
        m.contact_number
    );
    // At rest the top wall is held by the packing: Σ F_y(top) = P L_x.
    let (_, top) = s.evaluated().wall_forces();
    assert!(
        (top.1 - s.lx()).abs() < 1e-3 * s.lx(),
        "top wall force {} vs P L_x = {}",
        top.1,
        s.lx()
    );
}

/// y-force that the particles below the line y = c exert on those above it, per length: the
/// mechanical normal stress across the line, independent of the virial formula.
fn force_across_line(s: &mut arrest::core::System, c: f64) -> (f64, f64) {
    let y: Vec<f64> = s.positions().iter().map(|q| q.y).collect();
    let lx = s.lx();
    let (mut fx, mut fy) = (0.0, 0.0);
    for k in s.evaluated().contacts() {
        if (y[k.i] - c) * (y[k.j] - c) < 0.0 {
            let sign = if y[k.i] > y[k.j] { 1.0 } else { -1.0 };
            fx += sign * k.force.0;
            fy += sign * k.force.1;
        }
    }
    (fx / lx, fy / lx)
}

/// Momentum balance in steady shear, to rounding and on average:
/// - exactly, at every sample: the x-force the bottom wall takes from the particles equals the
///   force across the mid line plus the fluid drag on the mobile particles between the wall and
///   the line (overdamped: drag = −contact force on each particle). The drag is not negligible:
///   the layers next to the walls lead the fluid, so on average over seeds the walls carry more
///   shear stress than the bulk (docs/MODEL-NOTES.md, "Bulk stress against the wall forces");
/// - exactly, at every sample, the same in y: the y-force across the mid line equals the force on
///   the top wall plus the y-drag of the particles above the line (docs/MODEL-NOTES.md, "σ_yy in
///   steady shear");
/// - on average: the virial −σ_xy and σ_yy of the window equal the mean forces across lines
///   through the window to a few per cent (the virial is the line average of the crossing forces);
/// - the top wall carries P (its mean force exceeds P L_x only by its drag while the gap dilates);
///   σ_yy(bulk) is P plus the y-drag of the particles above, whose mean over strain 12 of this
///   100-particle scene scatters by ±0.09 P between seeds, so σ_yy ≈ P only to that scatter.
#[test]
fn steady_shear_stress_balances_the_wall_forces() {
    steady_shear_balance(4);
}

/// The same over preparation seeds 1–8 (≈ 4 min on one core; docs/validation/balance_seeds has
/// the printed means): `cargo test --release --test it -- --ignored balance_over_seeds
/// --nocapture`.
#[test]
#[ignore]
fn steady_shear_balance_over_seeds() {
    for seed in 1..=8 {
        steady_shear_balance(seed);
    }
}

/// The balance test's body for one preparation seed.
fn steady_shear_balance(seed: u64) {
    // Soft and small so that it runs in seconds. The dilation that follows the start of shear is
    // fast up to strain ~ 5 and then creeps (the gap still grows by 0.07–0.85 d̄ over the window
    // for seeds 1–8), which is why the y-balance below keeps the drag terms.
    let mut s = prepared_packing(100, 3.0, 0.4, 300.0, seed);
    s.set_drive(Drive::Steady { viscous_number: 0.1 }).unwrap();
    while s.accumulated_strain() < 8.0 {
        s.step().unwrap();
    }
    let (mut tau_xy, mut syy, mut lines_x, mut lines_y, mut top, mut n) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut bottom, mut drag, mut drag_size) = (0.0, 0.0, 0.0);
    let every = (0.01 / (0.1 * s.derived().dt)).round() as u64;
    let mut k = 0u64;
    while s.accumulated_strain() < 20.0 {
        if k.is_multiple_of(every) {
            let w = Window::new(&s, 3.0);
            let m = sample(s.evaluated(), &w, MeasureSet::ALL);
            tau_xy += -m.stress.xy;
            syy += m.stress.yy;
            let h = s.wall_gap().unwrap();
            let (mid_x, mid_y) = force_across_line(&mut s, 0.5 * h);
            // Mean forces across 10 lines spread over the window.
            let (mut lx_sum, mut ly_sum) = (0.0, 0.0);
            for q in 0..10 {
                let c = w.y_lo + (q as f64 + 0.5) / 10.0 * (w.y_hi - w.y_lo);
                let (fx, fy) = force_across_line(&mut s, c);
                lx_sum += fx;
                ly_sum += fy;
            }
            lines_x += lx_sum / 10.0;
            lines_y += ly_sum / 10.0;
            let (b, t) = s.evaluated().wall_forces();
            let lx = s.lx();
            // Fluid drag on the mobile particles below (x) and above (y) the mid line = −their
            // contact force.
            let y: Vec<f64> = s.positions()[..s.n_mobile()].iter().map(|q| q.y).collect();
            let f = s.evaluated().contact_forces();
            let drag_of = |above: bool, comp: fn(&arrest::core::Dof) -> f64| {
                y.iter()
                    .zip(&f)
                    .filter(|(y, _)| (**y > 0.5 * h) == above)
                    .map(|(_, f)| -comp(f))
                    .sum::<f64>()
                    / lx
            };
            let drag_below = drag_of(false, |f| f.x);
            let drag_above_y = drag_of(true, |f| f.y);
            // Particles above the line: pushed up by the lower side (mid_y), down by the top wall
            // (−t.1) and their y-drag balances the rest.
            assert!(
                (mid_y - (t.1 / lx - drag_above_y)).abs() < 1e-9 * mid_y.abs().max(1.0),
                "line {mid_y} vs top wall {} − y-drag above {drag_above_y}",
                t.1 / lx
            );
            top += t.1 / lx;
            // The wall's force from the particles is minus the force the wall exerts on them.
            let wall = b.0 / lx;
            // Force on the particles below the line: −wall (from the wall) − mid_x (from above,
            // mid_x being the force of the lower on the upper side); their drag balances it.
            assert!(
                (wall - (drag_below - mid_x)).abs() < 1e-9 * wall.abs().max(1.0),
                "wall {wall} vs drag below {drag_below} − line {mid_x}"
            );
            bottom += wall;
            drag += drag_below;
            drag_size += drag_below.abs();
            n += 1.0;
        }
        s.step().unwrap();
        k += 1;
    }
    let (tau_xy, syy, lines_x, lines_y, top) =
        (tau_xy / n, syy / n, lines_x / n, lines_y / n, top / n);
    let (bottom, drag, drag_size) = (bottom / n, drag / n, drag_size / n);
    println!(
        "seed {seed}: τ {tau_xy:.4}, across lines {:.4}; σ_yy {syy:.4}, across lines {lines_y:.4}; \
         top wall {top:.4}; bottom wall {bottom:.4} = drag below {drag:.4} + line; ⟨|drag|⟩ \
         {drag_size:.4}",
        -lines_x
    );
    // The top wall's mean force is P L_x plus its drag ζ_w ⟨ẏ_w⟩ while the gap moves: 0.992–1.032
    // in docs/validation/balance_seeds.
    assert!((top - 1.0).abs() < 0.05, "top wall force per length {top} (P = 1)");
    assert!(
        (syy - lines_y).abs() < 0.04,
        "virial σ_yy = {syy} vs mean force across lines {lines_y}"
    );
    // σ_yy − P is the y-drag above the line (seeds 1–8: σ_yy 0.93–1.17, sd 0.086): a bound at
    // three standard deviations catches a wrong stress, not a fluctuation.
    assert!((syy - 1.0).abs() < 0.25, "virial σ_yy = {syy} (P = 1)");
    assert!(tau_xy > 0.3, "a sheared packing resists: τ = {tau_xy}");
    assert!(
        (tau_xy + lines_x).abs() < 0.05 * tau_xy,
        "virial −σ_xy = {tau_xy} vs mean force across lines {}",
        -lines_x
    );
    // The x-balance above is not met by dropping the drag: at each sample it is a sizeable part
    // of the wall force. Its mean (wall − bulk) is positive in all runs of docs/validation/balance_seeds (0.009–0.56, the first
    // layers lead the fluid) but scatters too much between seeds to bound from one trajectory.
    assert!(drag_size > 0.1 * bottom.abs(), "drag below the mid line {drag_size} vs wall {bottom}");
}

#[test]
fn a_random_preparation_compacts_within_its_caps_under_every_drag_law() {
    // The schedule's caps and settling tests are in the drag law's own time f̄ t0
    // (core::preparation). With caps in t0, the demo's caps (compression 2×10⁴ t0, stages
    // 5×10³) left the minor-axis law's packing (f̄ = 6) uncompacted: the compression stopped at
    // its cap and the demo ran at φ ≈ 0.45.
    use arrest::core::params::DragLaw;
    use arrest::core::preparation::{self, PackingSpec, ScheduleOptions};
    let spec = PackingSpec { count: 60, aspect_ratio: 3.0, polydispersity: 0.5, seed: 1 };
    let opts = ScheduleOptions {
        compression_max_time_t0: 2e4,
        stage_max_time_t0: 5e3,
        settle_max_time_t0: 5e3,
        ..ScheduleOptions::default()
    };
    for law in [DragLaw::AsPrinted, DragLaw::ChwangWuMinorAxis] {
        let target = arrest::core::ModelParams { drag_law: law, ..params(3.0, 1e3, 0.4, 0.1) };
        let (mut s, record) =
            preparation::prepare_random(&target, &spec, &opts, &mut |_| true).expect("preparation");
        let compression = &record.stages[0];
        assert!(compression.settled, "{law:?}: {} ended at its cap", compression.stage.label);
        let w = Window::new(&s, 2.0);
        let m = sample(s.evaluated(), &w, MeasureSet::ALL);
        assert!(
            m.packing_fraction > 0.7 && (m.stress.yy - 1.0).abs() < 0.1,
            "{law:?}: φ = {}, σ_yy = {}",
            m.packing_fraction,
            m.stress.yy
        );
    }
}

#[test]
fn the_demo_presheared_preparation_recompacts_within_its_caps_under_the_default_drag_law() {
    // After the pre-shear stops, the sheared packing (φ ≈ 0.67 at J = 0.1 under the default
    // law) recompacts against the drag of the whole column, a time set by that drag and P, not
    // by the contacts. With the demo's first caps (5×10³ f̄ t0 per stage) it was still
    // compacting when the oscillation began (σ_yy ≈ 0.5 P, φ creeping up by 0.03 over strain 8:
    // docs/MODEL-NOTES.md, "The settling after the pre-shear"). The demo preset's schedule, on
    // a smaller packing of the same scene, must settle there and carry the pressure.
    use arrest::core::preparation::{self, PackingSpec, PreshearStop};
    use arrest::scene::preset::Preset;
    let text = arrest::scene::builtin::builtin("demo").expect("the demo preset");
    let demo = Preset::from_toml(text, &[]).expect("the demo preset parses");
    let spec = PackingSpec { count: 60, seed: 1, ..demo.packing() };
    let target = demo.model_params();
    let (mut s, record) = preparation::prepare_presheared(
        &target,
        &spec,
        demo.preparation.presheared_viscous_number,
        PreshearStop::Strain(2.0),
        &demo.schedule(),
        &mut |_| true,
    )
    .expect("preparation");
    let resettle = record
        .stages
        .iter()
        .find(|r| r.stage.label.starts_with("stop shear"))
        .expect("a settling stage after the pre-shear");
    assert!(resettle.settled, "{} ended at its cap", resettle.stage.label);
    let w = Window::new(&s, 2.0);
    let m = sample(s.evaluated(), &w, MeasureSet::ALL);
    assert!(
        m.packing_fraction > 0.7 && (m.stress.yy - 1.0).abs() < 0.15,
        "φ = {}, σ_yy = {}",
        m.packing_fraction,
        m.stress.yy
    );
}
