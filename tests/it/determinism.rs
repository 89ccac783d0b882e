//! Determinism: the same state and parameters give bit-identical trajectories for any thread
//! count; a save → load → continue round trip through a real state file is bit-identical to an
//! uninterrupted run; and measuring between steps changes nothing.

use crate::common::*;
use arrest::core::{Drive, Integrator, LiveChange, System, SystemState};
use arrest::io::state_file::{self, StateFile};

fn bits(s: &SystemState) -> Vec<u64> {
    let mut v = Vec::new();
    for p in &s.pose {
        v.extend([p.x, p.y, p.theta, p.cos, p.sin].map(f64::to_bits));
    }
    for w in &s.warm {
        v.extend(w.to_words().map(f64::to_bits));
    }
    v.extend(s.springs.iter().map(|x| x.to_bits()));
    let w = s.walls.unwrap();
    v.extend(
        [w.top_y, w.bottom_offset, w.top_offset, s.time, s.accumulated_strain].map(f64::to_bits),
    );
    v.push(s.steps);
    v
}

/// A sheared frictional packing with a small skin, so that rebuilds happen within the test.
fn sheared(alpha: f64) -> System {
    static PACKINGS: std::sync::Mutex<Vec<(u64, System)>> = std::sync::Mutex::new(Vec::new());
    let mut cache = PACKINGS.lock().unwrap();
    let key = alpha.to_bits();
    let mut s = match cache.iter().find(|(k, _)| *k == key) {
        Some((_, s)) => s.clone(),
        None => {
            let s = prepared_packing(80, alpha, 0.4, 1e3, 7);
            cache.push((key, s.clone()));
            s
        }
    };
    drop(cache);
    let mut p = s.params().clone();
    p.skin = 0.02;
    s.set_params(p).unwrap();
    s.set_drive(Drive::Oscillatory { strain_amplitude: 0.5, viscous_number: 0.2 }).unwrap();
    s
}

fn run_with_threads(mut s: System, threads: usize, steps: u64) -> System {
    // Split even this small system over all threads, so that the parallel passes really run.
    arrest::core::parallel::set_min_items_per_thread(1);
    // And over three threads even on a two-core machine.
    arrest::core::parallel::set_oversubscription(true);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| s.run(steps).unwrap());
    s
}

#[test]
fn one_and_two_threads_are_bit_identical() {
    for alpha in [3.0, 1.0] {
        let start = sheared(alpha);
        let one = run_with_threads(start.clone(), 1, 600);
        let two = run_with_threads(start.clone(), 2, 600);
        let three = run_with_threads(start, 3, 600);
        assert!(one.counters().rebuilds >= 2, "the test must cross pair-list rebuilds");
        assert!(one.to_state().pairs.len() > 100);
        assert_eq!(bits(&one.to_state()), bits(&two.to_state()), "α = {alpha}: 1 vs 2 threads");
        assert_eq!(bits(&one.to_state()), bits(&three.to_state()), "α = {alpha}: 1 vs 3 threads");
    }
}

#[test]
fn save_load_continue_is_bit_identical() {
    let dir = std::env::temp_dir().join(format!("arrest-roundtrip-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("state.bin");
    let start = sheared(3.0);
    let mut straight = start.clone();
    straight.run(700).unwrap();
    let mut first = start;
    first.run(350).unwrap();
    // A measurement between steps must not perturb the trajectory.
    let _ = first.evaluated().contacts().count();
    state_file::save(&path, &StateFile { state: first.to_state(), preparation: None, run: None })
        .unwrap();
    let loaded = state_file::load(&path).unwrap();
    assert_eq!(bits(&loaded.state), bits(&first.to_state()));
    let mut resumed = System::from_state(loaded.state).unwrap();
    resumed.run(350).unwrap();
    assert!(straight.counters().rebuilds >= 2);
    assert_eq!(bits(&resumed.to_state()), bits(&straight.to_state()));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_state_taken_right_after_a_step_continues_bit_identically() {
    // A state taken right after a step (no evaluation in between, unlike the round trip above)
    // holds everything the next step reads, in either integrator: the springs committed at the
    // step's end and the last stage's warm starts.
    for integrator in [Integrator::Heun, Integrator::Euler] {
        let mut start = sheared(3.0);
        let mut p = start.params().clone();
        p.integrator = integrator;
        start.set_params(p).unwrap();
        let mut straight = start.clone();
        straight.run(400).unwrap();
        let mut first = start;
        first.run(200).unwrap();
        let mut resumed = System::from_state(first.to_state()).unwrap();
        resumed.run(200).unwrap();
        assert!(straight.counters().rebuilds >= 1, "{integrator:?}");
        let state = straight.to_state();
        assert!(state.springs.iter().filter(|x| **x != 0.0).count() > 50, "{integrator:?}");
        assert_eq!(bits(&resumed.to_state()), bits(&state), "{integrator:?}");
    }
}

#[test]
fn a_state_whose_pairs_are_out_of_order_is_refused() {
    // The force gather takes each particle's pairs (p, ·) as one run of the sorted list: a state
    // (from a file) with two pairs swapped would give wrong forces, so it is refused.
    let s = sheared(3.0);
    let mut state = s.to_state();
    assert!(System::from_state(state.clone()).is_ok());
    let k = (1..state.pairs.len()).find(|&k| state.pairs[k].0 != state.pairs[k - 1].0).unwrap();
    state.pairs.swap(k - 1, k);
    let Err(err) = System::from_state(state) else { panic!("unsorted pairs must be refused") };
    assert!(format!("{err}").contains("sorted by (i, j)"), "{err}");
}

#[test]
fn corrupt_or_truncated_state_files_are_rejected() {
    let s = sheared(3.0);
    let bytes =
        state_file::encode(&StateFile { state: s.to_state(), preparation: None, run: None })
            .unwrap();
    assert!(state_file::decode(&bytes).is_ok());
    let err = state_file::decode(&bytes[..bytes.len() - 100]).unwrap_err();
    assert!(format!("{err:#}").contains("checksum") || format!("{err:#}").contains("truncated"));
    let mut flipped = bytes.clone();
    flipped[200] ^= 1;
    assert!(format!("{:#}", state_file::decode(&flipped).unwrap_err()).contains("checksum"));
    assert!(
        format!("{:#}", state_file::decode(b"not a state file at all.....").unwrap_err())
            .contains("magic")
    );
}

#[test]
fn live_friction_change_keeps_history_and_runs() {
    let mut s = sheared(3.0);
    s.run(100).unwrap();
    let contacts_before = s.evaluated().contacts().count();
    // Switch friction off and on again between steps: no restart, the contacts stay.
    s.set_live(LiveChange { friction: Some(0.0), ..Default::default() }).unwrap();
    assert!(s.to_state().springs.is_empty(), "frictionless systems keep no springs");
    assert_eq!(s.evaluated().contacts().count(), contacts_before);
    s.run(50).unwrap();
    s.set_live(LiveChange {
        friction: Some(0.4),
        strain_amplitude: Some(1.0),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(s.to_state().springs.len(), s.to_state().pairs.len());
    s.run(50).unwrap();
    // Invalid values are rejected and change nothing.
    let before = s.to_state();
    assert!(s.set_live(LiveChange { friction: Some(-1.0), ..Default::default() }).is_err());
    assert!(s.set_live(LiveChange { strain_amplitude: Some(0.0), ..Default::default() }).is_err());
    assert_eq!(bits(&before), bits(&s.to_state()));
}
