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
///   the layers next to the walls lead the fluid, so the walls carry more shear stress than the
///   bulk (docs/MODEL-NOTES.md, "Which shear stress");
/// - on average: the virial −σ_xy of the window equals the mean force across lines through the
///   window to a few per cent (the virial is the line average of the crossing forces);
/// - σ_yy(bulk) ≈ P and the y-force across the mid line ≈ P.
#[test]
fn steady_shear_stress_balances_the_wall_forces() {
    // Soft and small so that it runs in seconds; sheared long enough that the dilation that
    // follows the start of shear (drag-limited, strain ~ 5 here) is over.
    let mut s = prepared_packing(100, 3.0, 0.4, 300.0, 4);
    s.set_drive(Drive::Steady { viscous_number: 0.1 }).unwrap();
    while s.accumulated_strain() < 8.0 {
        s.step().unwrap();
    }
    let (mut tau_xy, mut syy, mut line_y, mut lines_x, mut bottom, mut drag, mut n) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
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
            line_y += mid_y;
            // Mean x-force across 10 lines spread over the window.
            let mut lx_sum = 0.0;
            for q in 0..10 {
                let c = w.y_lo + (q as f64 + 0.5) / 10.0 * (w.y_hi - w.y_lo);
                lx_sum += force_across_line(&mut s, c).0;
            }
            lines_x += lx_sum / 10.0;
            let (b, _) = s.evaluated().wall_forces();
            let lx = s.lx();
            // Fluid drag on the mobile particles below the mid line = −their contact force.
            let y: Vec<f64> = s.positions()[..s.n_mobile()].iter().map(|q| q.y).collect();
            let f = s.evaluated().contact_forces();
            let drag_below: f64 =
                y.iter().zip(&f).filter(|(y, _)| **y < 0.5 * h).map(|(_, f)| -f.x).sum::<f64>()
                    / lx;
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
            n += 1.0;
        }
        s.step().unwrap();
        k += 1;
    }
    let (tau_xy, syy, line_y, lines_x, bottom, drag) =
        (tau_xy / n, syy / n, line_y / n, lines_x / n, bottom / n, drag / n);
    assert!((syy - 1.0).abs() < 0.08, "virial σ_yy = {syy} (P = 1)");
    assert!((line_y - 1.0).abs() < 0.08, "force across the mid line = {line_y} (P = 1)");
    assert!(tau_xy > 0.3, "a sheared packing resists: τ = {tau_xy}");
    assert!(
        (tau_xy + lines_x).abs() < 0.05 * tau_xy,
        "virial −σ_xy = {tau_xy} vs mean force across lines {}",
        -lines_x
    );
    // The walls carry the bulk stress plus the drag of the layers between: both parts present.
    assert!(bottom > tau_xy, "wall {bottom} ≤ bulk {tau_xy}");
    assert!(drag.abs() > 0.02 * bottom.abs(), "drag below the mid line {drag} vs wall {bottom}");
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
