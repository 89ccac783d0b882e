//! The viewer's worker protocol and app state without a window: slider commands reach the
//! running simulation in the next snapshot, pause stops the step count, step advances exactly
//! one step, reset restores the prepared state, steps-per-frame paces the worker, the worker
//! samples on `arrest run`'s schedule (also across a live γ0 change), and the comparison's sides
//! differ in the chosen parameter only. Uses the small `quick` preset.
#![cfg(feature = "gui")]

use arrest::scene::Preset;
use arrest::scene::builtin::builtin;
use arrest::scene::preset::PreparationKind;
use arrest::viewer::protocol::{Command, Snapshot, Speed, WorkerStatus};
use arrest::viewer::worker::{WorkerConfig, WorkerHandle};
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(120);
/// How long a wait may take that includes preparing packings (the worker without a cache; the
/// comparison, whose every switch of the differing parameter prepares two pre-sheared or random
/// packings of 60 under the default drag law): ≈ 90 s on a free core of a 2-core machine, over
/// 120 s while the rest of the suite runs beside it.
const PREPARATION_WAIT: Duration = Duration::from_secs(600);

fn quick() -> Preset {
    Preset::from_toml(builtin("quick").expect("quick preset"), &[]).expect("quick parses")
}

fn worker(name: &str, paused: bool) -> WorkerHandle {
    let cache =
        std::env::temp_dir().join(format!("arrest-viewer-test-{}-{name}", std::process::id()));
    let config = WorkerConfig {
        cache: Some(cache),
        paused,
        speed: Speed::Fastest,
        ..WorkerConfig::new(quick(), name)
    };
    WorkerHandle::spawn(config, || {}).expect("worker starts")
}

fn ready(w: &WorkerHandle, status: WorkerStatus) -> Snapshot {
    w.wait_for(WAIT, |s| s.frame.is_some() && s.status == status)
        .unwrap_or_else(|| panic!("no {status:?} snapshot with a frame"))
}

/// Wait until the worker has stopped: two snapshots in a row with the same step.
fn paused(w: &WorkerHandle) -> Snapshot {
    assert!(w.send(Command::Pause));
    let mut last = ready(w, WorkerStatus::Paused);
    // A snapshot published while pausing may still be stepping; the Paused one is the last.
    std::thread::sleep(Duration::from_millis(200));
    if let Some(s) = w.latest() {
        last = s;
    }
    last
}

#[test]
fn a_slider_command_shows_in_the_next_snapshot_while_running_and_while_paused() {
    let w = worker("sliders", false);
    let first = ready(&w, WorkerStatus::Running);
    assert_eq!(first.params.friction, 0.4);
    assert_eq!(first.params.strain_amplitude, Some(0.1));

    // Running: the worker applies commands between steps, before its next publication. At most
    // one snapshot can already be on its way when the command is sent.
    assert!(w.send(Command::SetStrainAmplitude(0.3)));
    let mut seen = 0;
    let s = w
        .wait_for(WAIT, |s| {
            seen += 1;
            s.params.strain_amplitude == Some(0.3)
        })
        .expect("γ0 change seen");
    assert!(seen <= 2, "γ0 change took {seen} snapshots");
    assert_eq!(s.frame.as_ref().and_then(|f| f.info.strain_amplitude), Some(0.3));

    // Paused: exactly the next snapshot.
    let before = paused(&w);
    assert!(w.send(Command::SetFriction(0.0)));
    let next = w.wait_for(WAIT, |_| true).expect("a snapshot after SetFriction");
    assert_eq!(next.params.friction, 0.0, "μp = 0 exactly");
    assert!(next.seq > before.seq);
    assert_eq!(next.frame.as_ref().map(|f| f.info.friction), Some(0.0));
    assert!(w.send(Command::SetViscousNumber(0.05)));
    let next = w.wait_for(WAIT, |_| true).expect("a snapshot after SetViscousNumber");
    assert_eq!(next.params.viscous_number, Some(0.05));
    // The history of the packing is kept: still the same run, not a new preparation.
    assert_eq!(next.step, before.step);
}

#[test]
fn pause_stops_the_step_count_and_step_advances_exactly_one() {
    let w = worker("pause", false);
    let running = ready(&w, WorkerStatus::Running);
    let later =
        w.wait_for(WAIT, |s| s.step > running.step).expect("the step count advances while running");
    assert!(later.step > running.step);

    let p = paused(&w);
    std::thread::sleep(Duration::from_millis(300));
    assert!(w.send(Command::SetForces(true)), "a paused worker answers commands");
    let again = w.wait_for(WAIT, |_| true).expect("a snapshot after a paused command");
    assert_eq!(again.step, p.step, "paused: the step count stays");
    assert_eq!(again.status, WorkerStatus::Paused);

    assert!(w.send(Command::Step));
    let stepped = w.wait_for(WAIT, |s| s.step != p.step).expect("a snapshot after Step");
    assert_eq!(stepped.step, p.step + 1, "Step advances exactly one step");
    assert!(w.send(Command::Step));
    assert!(w.send(Command::Step));
    let two = w.wait_for(WAIT, |s| s.step == p.step + 3).expect("two more steps");
    assert_eq!(two.status, WorkerStatus::Paused);
    std::thread::sleep(Duration::from_millis(300));
    if let Some(s) = w.latest() {
        assert_eq!(s.step, p.step + 3, "no steps after Step while paused");
    }
}

#[test]
fn reset_restores_the_prepared_state() {
    let w = worker("reset", true);
    // Started paused: the first frame is the prepared state at step 0.
    let prepared = ready(&w, WorkerStatus::Paused);
    assert_eq!(prepared.step, 0);
    assert_eq!(prepared.preparation, PreparationKind::Random);
    let start = prepared.frame.clone().expect("frame");

    assert!(w.send(Command::Resume));
    let moved = w.wait_for(WAIT, |s| s.step > 50 && s.frame.is_some()).expect("the run advances");
    assert_ne!(moved.frame.as_ref().expect("frame").particles, start.particles);
    assert!(!moved.history.is_empty(), "samples were taken");

    assert!(w.send(Command::Pause));
    assert!(w.send(Command::Reset { preparation: PreparationKind::Random }));
    let reset = w
        .wait_for(WAIT, |s| s.step == 0 && s.status == WorkerStatus::Paused)
        .expect("a snapshot of the reset state");
    let frame = reset.frame.expect("frame");
    assert_eq!(frame.particles, start.particles, "positions and angles of the preparation");
    assert_eq!(reset.accumulated_strain, 0.0);
    assert_eq!(reset.history.len(), 1, "the history restarts with the sample at step 0");
}

#[test]
fn load_preset_replaces_the_scene() {
    let w = worker("load", true);
    let first = ready(&w, WorkerStatus::Paused);
    // A different drive on the same (cached) preparation.
    let mut p = quick();
    p.drive.strain_amplitude = 0.5;
    p.drive.viscous_number = 0.2;
    assert!(w.send(Command::LoadPreset(Box::new(p))));
    let s = w
        .wait_for(WAIT, |s| s.frame.is_some() && s.params.strain_amplitude == Some(0.5))
        .expect("the new preset's snapshot");
    assert_eq!(s.params.viscous_number, Some(0.2));
    assert_eq!(s.step, 0);
    assert!(s.seq > first.seq);
}

#[test]
fn steps_per_frame_does_that_many_steps_per_snapshot_taken() {
    let w = worker("speed", false);
    ready(&w, WorkerStatus::Running);
    assert!(w.send(Command::SetSpeed(Speed::StepsPerFrame(3))));
    // Let the mode take hold, then compare consecutive snapshots the "UI" takes.
    std::thread::sleep(Duration::from_millis(100));
    let _ = w.latest();
    let mut last = w.wait_for(WAIT, |_| true).expect("a snapshot").step;
    for _ in 0..5 {
        let s = w.wait_for(WAIT, |_| true).expect("a snapshot");
        assert_eq!(s.step, last + 3, "3 steps per taken snapshot");
        last = s.step;
    }
}

/// The viewer measures what `arrest run` measures: on the same preset and preparation, the
/// worker's samples and cycle averages equal the headless run's timeseries.csv and cycles.csv.
#[test]
fn the_viewer_samples_the_headless_schedule() {
    use arrest::headless::summary::Table;
    let dir = std::env::temp_dir().join(format!("arrest-viewer-test-{}-run", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arrest"))
        .args(["run", "quick", "--no-cache", "--quiet", "--out"])
        .arg(&dir)
        .output()
        .expect("arrest runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let ts = Table::read(&dir.join("timeseries.csv")).expect("timeseries.csv");
    let cycles = Table::read(&dir.join("cycles.csv")).expect("cycles.csv");
    let s2 = ts.column("nematic_order");
    let strain = ts.column("accumulated_strain");
    let cycle_s2 = cycles.column("nematic_order");
    assert_eq!(cycle_s2.len(), 2, "quick runs two periods");

    let config = WorkerConfig {
        cache: None,
        speed: Speed::StepsPerFrame(50),
        ..WorkerConfig::new(quick(), "headless schedule")
    };
    let w = WorkerHandle::spawn(config, || {}).expect("worker starts");
    let s = w
        .wait_for(PREPARATION_WAIT, |s| s.history.cycle_nematic_order.len() >= 2)
        .expect("two cycles in the viewer");
    assert!(s.history.len() >= s2.len(), "{} viewer samples", s.history.len());
    for k in 0..s2.len() {
        let (a, b) = (s.history.nematic_order[k], s2[k]);
        assert!((a - b).abs() <= 1e-12 * b.abs(), "sample {k}: S2 {a} (viewer) vs {b} (run)");
        let (a, b) = (s.history.accumulated_strain[k], strain[k]);
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1e-9), "sample {k}: γ_acc {a} vs {b}");
    }
    for (k, c) in cycle_s2.iter().enumerate() {
        let v = s.history.cycle_nematic_order[k][1];
        assert!((v - c).abs() <= 1e-12 * c.abs(), "cycle {k}: S2 {v} (viewer) vs {c} (run)");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Poll `state` until `accept` holds for the newest snapshots of all its simulations (within
/// [`PREPARATION_WAIT`]: a change of the comparison prepares its sides again).
fn until(
    state: &mut arrest::viewer::ViewerState,
    what: &str,
    accept: impl Fn(&[&Snapshot]) -> bool,
) {
    let end = std::time::Instant::now() + PREPARATION_WAIT;
    while std::time::Instant::now() < end {
        state.poll();
        let latest: Vec<&Snapshot> = state.sims.iter().filter_map(|s| s.latest.as_ref()).collect();
        if latest.len() == state.sims.len() && accept(&latest) {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("timed out waiting for {what}");
}

/// The comparison's sides differ in the chosen parameter only: switching to γ0 gives the left
/// side's μp to both and γ0 0.1 vs 1; switching to the preparation restarts random vs
/// pre-sheared at one γ0. Through the real app state and workers.
#[test]
fn comparison_sides_differ_in_the_chosen_parameter_only() {
    use arrest::viewer::{Differ, Scene, ViewerState};
    let sets = vec!["particles.count=60".to_string()];
    let presets = ViewerState::presets_of(&Scene::Comparison, &sets).expect("demo presets");
    let cache =
        std::env::temp_dir().join(format!("arrest-viewer-test-{}-differ", std::process::id()));
    let mut state =
        ViewerState::new(Scene::Comparison, presets, Some(cache), sets, egui::Context::default())
            .expect("the comparison starts");
    until(&mut state, "both sides running with μp 0 and 0.4", |s| {
        s.iter().all(|s| s.status == WorkerStatus::Running)
            && s[0].params.friction == 0.0
            && s[1].params.friction == 0.4
    });

    // Everything but the chosen parameter is the same on both sides, and both restarted.
    let same_rest = |s: &[&Snapshot]| {
        s[0].params.viscous_number == s[1].params.viscous_number
            && s[0].params.viscous_number.is_some()
    };
    // Paused, a restart shows as step 0 in the next snapshots.
    state.broadcast(Command::Pause);
    until(&mut state, "both paused", |s| {
        s.iter().all(|s| s.status == WorkerStatus::Paused && s.step > 0)
    });
    state.set_differ(Differ::StrainAmplitude);
    until(&mut state, "γ0 0.1 vs 1 at μp 0, both pre-sheared, restarted", |s| {
        s[0].params.strain_amplitude == Some(0.1)
            && s[1].params.strain_amplitude == Some(1.0)
            && s.iter().all(|s| s.params.friction == 0.0)
            && s.iter().all(|s| s.preparation == PreparationKind::Presheared)
            && same_rest(s)
            && s.iter().all(|s| s.step == 0)
    });
    state.broadcast(Command::Resume);
    assert!(state.sims[1].label.starts_with("γ0 = 1,"), "{}", state.sims[1].label);
    // A shared control (μp now) sets both sides; the differing one only its own.
    state.set_friction(0, 0.2);
    state.set_strain_amplitude(1, 0.5);
    until(&mut state, "μp 0.2 on both, γ0 0.1 vs 0.5", |s| {
        s.iter().all(|s| s.params.friction == 0.2)
            && s[0].params.strain_amplitude == Some(0.1)
            && s[1].params.strain_amplitude == Some(0.5)
    });
    let label = |s: &Snapshot| s.frame.as_ref().map(|f| f.info.label.clone()).unwrap_or_default();
    until(&mut state, "the frames' labels follow", |s| label(s[1]).starts_with("γ0 = 0.5,"));

    state.set_differ(Differ::Preparation);
    until(&mut state, "random vs pre-sheared at one γ0 and μp", |s| {
        s[0].preparation == PreparationKind::Random
            && s[1].preparation == PreparationKind::Presheared
            && s.iter().all(|s| s.params.strain_amplitude == Some(0.1))
            && s.iter().all(|s| s.params.friction == 0.2)
            && same_rest(s)
            && s.iter().all(|s| s.status == WorkerStatus::Running)
    });
    assert!(state.sims[0].label.starts_with("random start"), "{}", state.sims[0].label);
}

/// A live γ0 change in the middle of a cycle keeps the schedule on the phase grid: every cycle
/// that closes afterwards ends at ψ = 2πm, where the imposed strain γ = γ0 sin ψ is zero to
/// within the half step (docs/MODEL.md's ≥ 60 steps per period bounds it by γ0 sin(π/60)). A
/// schedule restarted in time at the change would end its cycles at the change's phase.
#[test]
fn after_a_live_gamma0_change_cycles_still_close_at_zero_phase() {
    let cache =
        std::env::temp_dir().join(format!("arrest-viewer-test-{}-live", std::process::id()));
    let config = WorkerConfig {
        cache: Some(cache),
        speed: Speed::StepsPerFrame(50),
        ..WorkerConfig::new(quick(), "live change")
    };
    let w = WorkerHandle::spawn(config, || {}).expect("worker starts");
    let spc = quick().measure.samples_per_cycle as usize;
    // A third of the way into the second cycle.
    let before =
        w.wait_for(WAIT, |s| s.history.len() > spc + spc / 3).expect("one and a third cycles");
    assert!(w.send(Command::SetStrainAmplitude(0.2)));
    let changed_at = w
        .wait_for(WAIT, |s| s.params.strain_amplitude == Some(0.2))
        .expect("the change arrives")
        .accumulated_strain;
    let cycles_before = before.history.cycle_nematic_order.len();
    let s = w
        .wait_for(WAIT, |s| {
            s.history.cycle_nematic_order.iter().filter(|c| c[0] > changed_at).count() >= 2
        })
        .expect("two cycles after the change");
    let h = &s.history;
    assert!(cycles_before >= 1);
    for c in h.cycle_nematic_order.iter().filter(|c| c[0] > changed_at) {
        let k = h
            .accumulated_strain
            .iter()
            .position(|&g| g == c[0])
            .expect("the closing sample is in the history");
        let strain = h.strain[k];
        let bound = 0.2 * (std::f64::consts::PI / 60.0).sin();
        assert!(strain.abs() <= bound, "a cycle closed at γ = {strain} (bound {bound})");
    }
}
