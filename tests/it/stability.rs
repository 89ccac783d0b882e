//! Issue 6's extreme-case matrix (docs/STABILITY.md): every case either runs stably — bounded
//! overlaps (a step guard at δn/d = 0.05, stricter than the default, never trips), finite measurements, the top wall
//! carrying P L_x after the preparation — or is refused with a clear error. Small N and short
//! runs, so that all of it runs in CI.
//!
//! The packing cases vary one factor at a time around a base (N = 40, α = 3, k_n/P = 10³,
//! μp = 0.4, oscillatory γ0 = 0.1 at J' = 0.1), each over the same number of steps: stability is
//! a property of the step, so a fixed step count tests it equally at every stiffness.

use crate::common::*;
use arrest::core::preparation::{self, PackingSpec, ScheduleOptions};
use arrest::core::stability::stability;
use arrest::core::{
    CoreError, Drive, Guards, Integrator, ModelParams, Particle, StepFailureKind, System,
};
use arrest::measure::instant::{MeasureSet, Window, sample};
use std::f64::consts::FRAC_PI_2;

/// Stable cases keep every overlap below this δn/d: stricter than `arrest run`'s default guard
/// min(0.5, 1000 P/k_n) at the matrix's stiffnesses up to 2×10⁴.
const MAX_OVERLAP: f64 = 0.05;

struct Case {
    alpha: f64,
    stiffness: f64,
    friction: f64,
    drive: Drive,
    count: usize,
    max_overlap: f64,
}

impl Case {
    fn base() -> Case {
        Case {
            alpha: 3.0,
            stiffness: 1e3,
            friction: 0.4,
            drive: Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 },
            count: 40,
            max_overlap: MAX_OVERLAP,
        }
    }
}

/// Prepare the case's packing, check that it carries the pressure, shear it for `steps` steps
/// under the guards, and check that everything measured stays finite. Returns the largest
/// overlap seen.
fn run_case(label: &str, case: Case, steps: u64) -> f64 {
    let started = std::time::Instant::now();
    let params = params(case.alpha, case.stiffness, case.friction, 0.1);
    assert!(stability(&params).margin > 1.0, "{label}: the default step must be stable");
    let spec =
        PackingSpec { count: case.count, aspect_ratio: case.alpha, polydispersity: 0.5, seed: 7 };
    let (mut s, _) = preparation::prepare_random(&params, &spec, &schedule(), &mut |_| true)
        .unwrap_or_else(|e| panic!("{label}: preparation failed: {e}"));
    // σ_yy ≈ P at the wall: the settled packing holds the top wall, Σ F_y = P L_x. docs/MODEL.md's
    // settling criterion is a rate per t0, and t0 ∝ 1/k_n: at k_n/P = 10⁶ it is met while the
    // wall still creeps, drag-limited, with the force off by up to ~20 %.
    let (_, top) = s.evaluated().wall_forces();
    let tolerance = if case.stiffness <= 3e4 { 0.02 } else { 0.3 };
    assert!(
        (top.1 - s.lx()).abs() < tolerance * s.lx(),
        "{label}: top wall force {} vs P L_x = {}",
        top.1,
        s.lx()
    );
    let h0 = s.wall_gap().expect("walls");
    s.set_guards(Guards {
        max_overlap_ratio: Some(case.max_overlap),
        gap_range: Some((h0 / 2.0, 2.0 * h0)),
    })
    .unwrap();
    s.set_drive(case.drive).unwrap();
    s.reset_clock();
    let window = Window::new(&s, 1.0);
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        s.step().unwrap_or_else(|e| panic!("{label}: step {k}: {e}"));
        worst = worst.max(s.max_overlap_ratio());
        if k % (steps / 4) == 0 || k + 1 == steps {
            let m = sample(s.evaluated(), &window, MeasureSet::ALL);
            for (name, v) in [
                ("φ", m.packing_fraction),
                ("Z", m.contact_number),
                ("S2", m.nematic_order),
                ("θ", m.mean_angle_deg),
                ("σ_xx", m.stress.xx),
                ("σ_xy", m.stress.xy),
                ("σ_yy", m.stress.yy),
                ("h", m.wall_gap),
            ] {
                assert!(v.is_finite(), "{label}: {name} = {v} at step {k}");
            }
        }
    }
    eprintln!(
        "{label}: stable over {steps} steps, max δn/d = {worst:.2e}, accumulated strain {:.3e} ({:.1} s)",
        s.accumulated_strain(),
        started.elapsed().as_secs_f64()
    );
    worst
}

const STEPS: u64 = 2000;

/// The default preparation with shorter caps (small packings settle quickly; the σ_yy check
/// catches one that did not).
fn schedule() -> ScheduleOptions {
    ScheduleOptions {
        compression_max_time_t0: 2e4,
        stage_max_time_t0: 5e3,
        settle_max_time_t0: 1e4,
        ..ScheduleOptions::default()
    }
}

#[test]
fn stiffness_from_soft_to_very_stiff() {
    let mut worst = Vec::new();
    for k in [3e4, 1e6] {
        worst.push(run_case(
            &format!("k_n/P = {k:e}"),
            Case { stiffness: k, ..Case::base() },
            STEPS,
        ));
    }
    // Overlaps scale as P/k_n.
    assert!(worst[1] < worst[0] / 10.0, "{worst:?}");
}

#[test]
fn very_soft_contacts_trip_a_fixed_guard_but_run_under_the_default_one() {
    // At k_n/P = 10² a settled packing's contacts overlap by several per cent: a fixed guard at
    // δn/d = 0.05 refuses the first step, naming the pair. `arrest run`'s default guard scales
    // with the expected overlap P/k_n (capped at 0.5), and under it the scene runs.
    let params = params(3.0, 1e2, 0.4, 0.1);
    let spec = PackingSpec { count: 40, aspect_ratio: 3.0, polydispersity: 0.5, seed: 7 };
    let (mut s, _) = preparation::prepare_random(&params, &spec, &schedule(), &mut |_| true)
        .expect("preparation");
    s.set_guards(Guards { max_overlap_ratio: Some(MAX_OVERLAP), gap_range: None }).unwrap();
    match s.step() {
        Err(CoreError::Step(f)) => {
            assert_eq!(f.step, 1, "{f}");
            assert!(matches!(f.kind, StepFailureKind::Overlap { .. }), "{f}");
            assert!(f.to_string().contains("step 1") && f.to_string().contains("overlap"), "{f}")
        }
        other => panic!("expected the overlap guard, got {other:?}"),
    }
    let run = arrest::scene::preset::RunSection::default();
    assert_eq!(run.overlap_limit(1e2), 0.5);
    assert_eq!(run.overlap_limit(1e3), 0.5);
    assert_eq!(run.overlap_limit(1e4), 0.1);
    assert!((run.overlap_limit(3e4) - 1.0 / 30.0).abs() < 1e-15);
    let limit = run.overlap_limit(1e2);
    let w =
        run_case("k_n/P = 1e2", Case { stiffness: 1e2, max_overlap: limit, ..Case::base() }, STEPS);
    assert!(w > MAX_OVERLAP && w < limit, "{w}");
}

#[test]
fn aspect_ratios_from_discs_to_needles() {
    for alpha in [1.0, 1.01, 3.0, 10.0] {
        run_case(&format!("α = {alpha}"), Case { alpha, ..Case::base() }, STEPS);
    }
}

#[test]
fn friction_from_none_to_huge() {
    for mu in [0.0, 0.4, 10.0] {
        run_case(&format!("μp = {mu}"), Case { friction: mu, ..Case::base() }, STEPS);
    }
}

#[test]
fn strain_amplitudes_and_viscous_numbers_at_the_extremes() {
    for g0 in [1e-3, 10.0] {
        let drive = Drive::Oscillatory { strain_amplitude: g0, viscous_number: 0.1 };
        run_case(&format!("γ0 = {g0}"), Case { drive, ..Case::base() }, STEPS);
    }
    for j in [1e-4, 1.0] {
        let drive = Drive::Steady { viscous_number: j };
        run_case(&format!("steady J = {j}"), Case { drive, ..Case::base() }, STEPS);
    }
}

#[test]
fn one_and_two_particles_between_walls() {
    for n in [1, 2] {
        run_case(&format!("N = {n}"), Case { count: n, ..Case::base() }, STEPS);
    }
}

/// Two ellipses in a periodic box without walls, pushed together by ±F along x.
fn pair(p0: Particle, p1: Particle, alpha: f64, force: f64) -> System {
    let mut s = free_system(params(alpha, 1e3, 0.4, 0.1), 30.0, &[p0, p1], Drive::None);
    s.set_external_force(Some(vec![
        arrest::core::Dof { x: force, y: 0.0, theta: 0.0 },
        arrest::core::Dof { x: -force, y: 0.0, theta: 0.0 },
    ]))
    .unwrap();
    s.set_guards(Guards { max_overlap_ratio: Some(MAX_OVERLAP), gap_range: None }).unwrap();
    s
}

#[test]
fn ellipses_starting_exactly_touching() {
    let (a, alpha) = (1.0, 3.0);
    let b = a / alpha;
    // Side by side, exactly touching (centre distance 2b), and exactly aligned tip to tip
    // (centre distance 2a, both major axes on the line of centres).
    for (label, p0, p1, d) in [
        (
            "side by side",
            ellipse(10.0, 5.0, FRAC_PI_2, a, alpha),
            ellipse(10.0 + 2.0 * b, 5.0, FRAC_PI_2, a, alpha),
            2.0 * b,
        ),
        (
            "tip to tip",
            ellipse(10.0, 5.0, 0.0, a, alpha),
            ellipse(12.0, 5.0, 0.0, a, alpha),
            2.0 * a,
        ),
    ] {
        let mut s = pair(p0, p1, alpha, 1.0);
        s.run(5000).unwrap_or_else(|e| panic!("{label}: {e}"));
        let q = s.positions();
        let dist = ((q[1].x - q[0].x).powi(2) + (q[1].y - q[0].y).powi(2)).sqrt();
        let kn = s.derived().normal_stiffness;
        // Settled at the equilibrium overlap F/k_n, not blown apart, not rotated off the axis.
        assert!((dist - (d - 1.0 / kn)).abs() < 1e-6, "{label}: distance {dist}");
        assert!((q[0].y - 5.0).abs() < 1e-9 && (q[1].y - 5.0).abs() < 1e-9, "{label}");
    }
}

#[test]
fn nested_near_overlaps_are_refused_by_the_guard() {
    // A bad initial state: the second ellipse almost on top of the first (crossed, and nearly
    // concentric and parallel). The guard refuses the first step and names the pair; the state
    // is left as it was. With either integrator, and also when a measurement evaluated the
    // start state just before (the step then reuses that evaluation).
    for (label, theta1, dx) in [("crossed", FRAC_PI_2, 1e-3), ("parallel", 0.0, 1e-9)] {
        for integrator in [Integrator::Heun, Integrator::Euler] {
            for measured in [false, true] {
                let label = format!("{label}, {integrator:?}, measured first: {measured}");
                let mut s = pair(
                    ellipse(10.0, 5.0, 0.0, 1.0, 3.0),
                    ellipse(10.0 + dx, 5.0, theta1, 1.0, 3.0),
                    3.0,
                    0.0,
                );
                s.set_params(ModelParams { integrator, ..s.params().clone() }).unwrap();
                if measured {
                    assert_eq!(s.evaluated().contacts().count(), 1, "{label}");
                }
                let before = s.to_state();
                match s.step() {
                    Err(CoreError::Step(f)) => {
                        let (i, j) = match f.kind {
                            StepFailureKind::Overlap { i, j, .. } => (i, j),
                            _ => panic!("{label}: expected an overlap, got {f}"),
                        };
                        assert_eq!((i, j, f.step), (0, 1, 1), "{label}: {f}");
                        assert!(f.to_string().starts_with("step 1 "), "{label}: {f}");
                    }
                    other => panic!("{label}: expected the overlap guard, got {other:?}"),
                }
                // The whole state (poses, time, springs, warm starts), compared through Debug:
                // warm starts of pairs out of contact are NaN, which == never equals.
                let after = s.to_state();
                assert_eq!(
                    format!("{before:?}"),
                    format!("{after:?}"),
                    "{label}: a refused step must be undone"
                );
                assert_eq!(s.steps(), 0);
                // Without the guard the solver still gives finite forces (the non-finite check
                // is always on) that push them apart.
                s.set_guards(Guards::default()).unwrap();
                s.step().unwrap_or_else(|e| panic!("{label}, unguarded: {e}"));
                let first = s.max_overlap_ratio();
                s.run(200).unwrap_or_else(|e| panic!("{label}, unguarded: {e}"));
                let last = s.max_overlap_ratio();
                assert!(last < 0.5 * first, "{label}: overlap {first:.3e} → {last:.3e}");
            }
        }
    }
}

#[test]
fn time_steps_just_below_and_far_beyond_the_estimated_limit() {
    let base = params(3.0, 1e3, 0.4, 0.1);
    let limit = stability(&base).max_dt_over_t0;
    let at = ModelParams { dt_over_t0: limit, ..base.clone() };
    assert!((stability(&at).margin - 1.0).abs() < 1e-12, "the largest stable step has margin 1");
    let below = ModelParams { dt_over_t0: 0.99 * limit, ..base };
    // Just below the limit a sheared packing runs stably.
    let mut s = prepared_packing(40, 3.0, 0.4, 1e3, 7);
    s.set_params(below).unwrap();
    s.set_guards(Guards { max_overlap_ratio: Some(MAX_OVERLAP), gap_range: None }).unwrap();
    s.set_drive(Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 }).unwrap();
    // (The overlap guard is armed at MAX_OVERLAP, so running through means no overlap beyond it.)
    s.run(STEPS).expect("stable just below the limit");
    // Just above it `arrest run` refuses (tests/it/run_command.rs); the estimate is conservative,
    // so the packing itself only blows up well beyond it (docs/STABILITY.md). Far beyond it the
    // guard catches the blow-up within a few steps, with a clear error and the state undone.
    let far = ModelParams { dt_over_t0: 20.0 * limit, ..base };
    s.set_params(far).unwrap();
    let mut failed = None;
    for _ in 0..2000 {
        let before = format!("{:?}", s.to_state());
        if let Err(e) = s.step() {
            failed = Some((e, before));
            break;
        }
    }
    let (e, before) = failed.expect("20× beyond the limit must trip a guard");
    let msg = e.to_string();
    assert!(
        msg.contains(": step ")
            && msg.contains(" (t = ")
            && (msg.contains("overlap") || msg.contains("non-finite")),
        "{msg}"
    );
    // Undone: the whole state is the one the failing step started from (compared through
    // Debug: warm starts out of contact are NaN).
    assert_eq!(before, format!("{:?}", s.to_state()), "the failing step was not undone");
}

/// How conservative the estimate is: the factor beyond the estimated limit at which sheared
/// packings actually blow up (for docs/STABILITY.md; run with `cargo test --release --test
/// stability -- --ignored --nocapture`).
#[test]
#[ignore = "a measurement for docs/STABILITY.md, not a check"]
fn measured_blow_up_beyond_the_estimated_limit() {
    for (alpha, friction) in [(1.0, 0.4), (3.0, 0.0), (3.0, 0.4), (10.0, 0.4)] {
        let s0 = prepared_packing(100, alpha, friction, 1e3, 11);
        let limit = stability(s0.params()).max_dt_over_t0;
        let mut first_failure = None;
        for factor in [1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 8.0] {
            let mut s = System::from_state(s0.to_state()).unwrap();
            let p = ModelParams { dt_over_t0: factor * limit, ..s.params().clone() };
            s.set_params(p).unwrap();
            s.set_guards(Guards { max_overlap_ratio: Some(MAX_OVERLAP), gap_range: None }).unwrap();
            s.set_drive(Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 }).unwrap();
            if let Err(e) = s.run(3000) {
                first_failure = Some((factor, e.to_string()));
                break;
            }
        }
        match &first_failure {
            Some((f, e)) => eprintln!(
                "α = {alpha}, μp = {friction}: estimated limit δt = {limit:.4} t0; first failure at {f}× ({e})"
            ),
            None => eprintln!("α = {alpha}, μp = {friction}: limit {limit:.4} t0; stable up to 8×"),
        }
        assert!(first_failure.is_none_or(|(f, _)| f > 1.0), "the estimate is not conservative");
    }
}

#[test]
fn a_contact_force_that_overflows_is_caught_and_the_step_undone() {
    // Two particles on one centre at k_n/P = 10³⁰⁸: k_n δn overflows to ∞ (δn = 2 for the discs
    // of radius 1, ≈ 4 for the crossed ellipses a = 3, b = 1), so the pair's force is
    // non-finite. The pair pass does not test its forces; the particles' velocities carry the
    // ∞ or NaN and the step is refused and undone. Four particles, so that the particle pass
    // runs its lanes; discs and ellipses, with and without friction.
    for (alpha, a) in [(1.0, 1.0), (3.0, 3.0)] {
        for friction in [0.0, 0.4] {
            let label = format!("α = {alpha}, μp = {friction}");
            let particles = [
                ellipse(10.0, 10.0, 0.0, a, alpha),
                ellipse(10.0, 10.0, FRAC_PI_2, a, alpha),
                ellipse(20.0, 10.0, 0.0, 1.0, alpha),
                ellipse(25.0, 10.0, 0.0, 1.0, alpha),
            ];
            let mut s =
                free_system(params(alpha, 1e308, friction, 0.1), 30.0, &particles, Drive::None);
            let before = format!("{:?}", s.to_state());
            match s.step() {
                Err(CoreError::Step(f)) => assert!(
                    matches!(
                        f.kind,
                        StepFailureKind::NonFinitePosition { particle: 0 | 1 }
                            | StepFailureKind::NonFiniteForce { particle: 0 | 1 }
                            | StepFailureKind::NonFiniteVelocity { particle: 0 | 1 }
                    ),
                    "{label}: {f}"
                ),
                other => panic!("{label}: expected a non-finite step, got {other:?}"),
            }
            assert_eq!(before, format!("{:?}", s.to_state()), "{label}: the step was not undone");
            assert_eq!(s.steps(), 0, "{label}");
        }
    }
}
