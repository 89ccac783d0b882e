//! `arrest accuracy` end to end on a small frictionless scene: the files it writes, and the
//! convergence orders it measures — Heun ≈ 2 and explicit Euler ≈ 1 (the methods' orders; a
//! frictionless packing has a smooth right-hand side between contact events).

use std::process::Command;

#[test]
fn accuracy_study_measures_the_orders_of_heun_and_euler() {
    let dir = std::env::temp_dir().join(format!("arrest-test-{}-accuracy", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_arrest"))
        .args(["accuracy", "quick", "--set", "particles.friction=0", "--quiet"])
        .args(["--stiffness", "1e3,3e2", "--dt-fractions", "0.05,0.1,0.2,0.4,0.8"])
        .args(["--stats-strain", "0.8", "--stats-after", "0.4", "--no-cache", "--out"])
        .arg(&dir)
        .output()
        .expect("arrest runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("accuracy.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "method,dt,stiffness,wall_secs,trajectory_error,error_packing_fraction,\
         error_contact_number,error_nematic_order,error_stress_ratio"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // Two methods × two stiffnesses × (5 fractions + the preset's δt).
    assert_eq!(rows.len(), 2 * 2 * 6, "{csv}");
    for r in &rows {
        assert_eq!(r.len(), 9);
        let traj: f64 = r[4].parse().unwrap_or_else(|_| panic!("trajectory error in {r:?}"));
        assert!(traj > 0.0 && traj < 1e-3, "{r:?}");
        let wall: f64 = r[3].parse().unwrap();
        assert!(wall > 0.0);
    }
    // The reference row (Heun, preset δt, stiffest k) has zero bias.
    let reference = rows
        .iter()
        .find(|r| {
            r[0] == "heun" && r[2] == "1000" && (r[1].parse::<f64>().unwrap() - 0.1).abs() < 0.01
        })
        .expect("reference row");
    assert_eq!(&reference[5..], &["0", "0", "0", "0"]);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("accuracy.json")).unwrap()).unwrap();
    let heun = json["convergence_order"]["heun"].as_f64().unwrap();
    let euler = json["convergence_order"]["euler"].as_f64().unwrap();
    assert!((heun - 2.0).abs() < 0.25, "Heun order {heun}");
    assert!((euler - 1.0).abs() < 0.15, "Euler order {euler}");
    for tol in ["1%", "2%", "5%"] {
        assert!(json["pareto"][tol]["per_observable"]["nematic_order"].is_object(), "{tol}");
    }
    assert!(!json["pareto_front"].as_array().unwrap().is_empty());
    for f in ["accuracy.png", "accuracy.svg"] {
        assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 10_000, "{f}");
    }
    let png = image::open(dir.join("accuracy.png")).unwrap();
    assert_eq!((png.width(), png.height()), (1800, 600));
    std::fs::remove_dir_all(&dir).ok();
}

/// Frictional Heun converges at second order: a contact that forms inside a step starts its
/// tangential spring at its estimated age (src/core/contact_law.rs). Starting it unstretched at
/// the step boundary, as before, made this scene's fitted order 1.18 (with 1.85 now; measured
/// 2026-12-16), and the full study of a frictional steady scene 1.09 against 2.12
/// (docs/ACCURACY.md).
#[test]
fn frictional_heun_is_second_order() {
    let dir = std::env::temp_dir().join(format!("arrest-test-{}-accuracy-mu", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_arrest"))
        .args(["accuracy", "quick", "--set", "particles.friction=0.4", "--quiet"])
        .args(["--stiffness", "1e3", "--dt-fractions", "0.05,0.1,0.2,0.4", "--methods", "heun"])
        .args(["--trajectory-strain", "0.1", "--stats-strain", "0.05", "--stats-after", "0.01"])
        .args(["--no-cache", "--threads", "1", "--out"])
        .arg(&dir)
        .output()
        .expect("arrest runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("accuracy.json")).unwrap()).unwrap();
    let order = json["convergence_order"]["heun"].as_f64().expect("a fitted order");
    assert!(order > 1.5, "frictional Heun order {order}");
    let _ = std::fs::remove_dir_all(&dir);
}
