//! `arrest run --dump`: the extended-XYZ trajectory read back with OVITO's own Python module
//! (`ovito` from PyPI, installed into `.venv` by setup.sh): frame count, particle count and
//! kinds, positions, orientation quaternions and semi-axes against the run's prepared state to
//! 10⁻⁶, the periodic cell, and the frame attributes against timeseries.csv.

use arrest::headless::outputs::FrameCadence;
use arrest::io::state_file;
use arrest::scene::preset::Preset;
use std::path::Path;
use std::process::Command;

#[test]
fn ovito_reads_the_dumped_trajectory() {
    let dir = std::env::temp_dir().join(format!("arrest-test-{}-dump", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let traj = dir.join("traj.xyz");
    let run = dir.join("run");
    let out = Command::new(env!("CARGO_BIN_EXE_arrest"))
        .args(["run", "quick", "--frame-every", "0.2", "--quiet", "--no-cache", "--dump"])
        .arg(&traj)
        .arg("--out")
        .arg(&run)
        .output()
        .expect("arrest runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ovito_read.py");
    let read = Command::new(&venv)
        .arg(&script)
        .arg(&traj)
        .output()
        .expect("the ovito module in .venv (run ./setup.sh)");
    assert!(read.status.success(), "ovito: {}", String::from_utf8_lossy(&read.stderr));
    let seen: serde_json::Value = serde_json::from_slice(&read.stdout).expect("JSON from ovito");

    // One frame per --frame-every of accumulated strain, as the cadence takes them from the
    // samples of timeseries.csv.
    let preset = Preset::parse(&std::fs::read_to_string(run.join("preset.toml")).unwrap())
        .expect("the run's preset");
    let options = arrest::headless::outputs::OutputOptions::from_preset(&preset).unwrap();
    let mut cadence = FrameCadence::new(&preset, &options);
    let csv = std::fs::read_to_string(run.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "accumulated_strain").unwrap();
    let strains: Vec<f64> =
        lines.map(|l| l.split(',').nth(col).unwrap().parse().unwrap()).collect();
    let expected: Vec<f64> = strains
        .iter()
        .enumerate()
        .filter(|(k, g)| cadence.take(*k as u64, **g))
        .map(|(_, g)| *g)
        .collect();
    assert_eq!(seen["frames"].as_u64().unwrap() as usize, expected.len());
    assert!(expected.len() >= 4);

    // Frame 0 is the prepared state.
    let state = state_file::load(&run.join("prepared.bin")).unwrap().state;
    let system = arrest::core::System::from_state(state).unwrap();
    let first = &seen["data"][0];
    let n = system.n_total();
    assert_eq!(first["count"].as_u64().unwrap() as usize, n);
    assert_eq!(first["timestep"].as_u64(), Some(0));
    let lx = system.lx();
    assert!((first["cell"][0][0].as_f64().unwrap() - lx).abs() < 1e-6);
    assert_eq!(first["pbc"], serde_json::json!([true, false, false]));
    let (a, b) = (system.major_semi_axes(), system.minor_semi_axes());
    let mut kinds = [0usize; 3];
    for (k, p) in system.positions().iter().enumerate() {
        let pos = &first["position"][k];
        let (x, y) = (pos[0].as_f64().unwrap(), pos[1].as_f64().unwrap());
        let dx = (x - p.x.rem_euclid(lx)).abs();
        assert!(dx.min(lx - dx) < 1e-6 && (y - p.y).abs() < 1e-6, "particle {k}: ({x}, {y})");
        let q: Vec<f64> = (0..4).map(|c| first["orientation"][k][c].as_f64().unwrap()).collect();
        let theta = 2.0 * q[2].atan2(q[3]);
        let turn = (theta - p.theta).rem_euclid(std::f64::consts::TAU);
        assert!(q[0].abs() < 1e-12 && q[1].abs() < 1e-12, "rotation about z only: {q:?}");
        assert!(turn.min(std::f64::consts::TAU - turn) < 1e-6, "particle {k}: θ {theta}");
        let s: Vec<f64> = (0..3).map(|c| first["shape"][k][c].as_f64().unwrap()).collect();
        assert!((s[0] - a[k]).abs() < 1e-6 && (s[1] - b[k]).abs() < 1e-6 && s[2] == s[1]);
        match first["type"][k].as_str().unwrap() {
            "mobile" => kinds[0] += 1,
            "bottom_wall" => kinds[1] += 1,
            "top_wall" => kinds[2] += 1,
            other => panic!("particle type {other}"),
        }
    }
    assert_eq!(kinds[0], system.n_mobile());
    assert!(kinds[1] > 0 && kinds[2] > 0 && kinds.iter().sum::<usize>() == n);
    assert!(first["contacts"].as_array().unwrap().iter().any(|c| c.as_u64().unwrap() >= 3));
    // The last frame carries its own accumulated strain.
    let last = &seen["data"][1];
    let g = last["accumulated_strain"].as_f64().unwrap();
    assert!((g - expected[expected.len() - 1]).abs() < 1e-9, "{g} vs {expected:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
