//! `arrest sweep` end to end, through the real binary: a sweep run locally writes one run per
//! point and results.csv; rerunning it runs nothing again; a sweep killed mid-way resumes to
//! the same results; a bad spec is refused with exit code 2 before anything is written; and the
//! same sweep submitted to a real one-node Slurm (`scripts/slurm-local.sh up`) gives the same
//! results.csv as the local run (timing columns aside).

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn arrest() -> Command {
    Command::new(env!("CARGO_BIN_EXE_arrest"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("arrest-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(args: &[&str]) -> Output {
    let out = arrest().args(args).output().expect("arrest runs");
    assert!(
        out.status.success(),
        "arrest {args:?} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// results.csv as rows of (column → cell), without the timing columns.
fn results(dir: &Path) -> Vec<Vec<(String, String)>> {
    let text = std::fs::read_to_string(dir.join("results.csv")).expect("results.csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let timing = ["run.wall_secs", "run.particle_steps_per_sec", "run.threads"];
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .filter(|(h, _)| !timing.contains(&h.as_str()))
                .map(|(h, c)| (h.clone(), c.to_string()))
                .collect()
        })
        .collect()
}

fn column<'a>(row: &'a [(String, String)], name: &str) -> &'a str {
    &row.iter().find(|(h, _)| h == name).unwrap_or_else(|| panic!("no column {name}")).1
}

/// The tiny built-in sweep locally into `dir`.
fn tiny_local(dir: &Path) -> Output {
    ok(&["sweep", "tiny", "--out", dir.to_str().unwrap(), "--jobs", "2", "--quiet"])
}

#[test]
fn a_local_sweep_runs_every_point_once_and_tabulates_them() {
    let base = scratch("sweep-local");
    let dir = base.join("tiny");
    tiny_local(&dir);
    let rows = results(&dir);
    assert_eq!(rows.len(), 4, "2 frictions × 2 seeds");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(column(row, "index"), k.to_string());
        assert_eq!(column(row, "state"), "done");
        let phi: f64 = column(row, "steady.packing_fraction").parse().unwrap();
        assert!((0.4..0.95).contains(&phi), "φ = {phi}");
        let steps: u64 = column(row, "run.steps").parse().unwrap();
        assert!(steps > 0);
    }
    assert_eq!(column(&rows[0], "particles.friction"), "0.0");
    assert_eq!(column(&rows[2], "particles.friction"), "0.4");
    assert_eq!(column(&rows[1], "seed"), "2");
    // Each point is a real run directory, named by its values.
    let point = dir.join("points/friction=0.4_seed=1");
    assert!(point.join("summary.json").exists() && point.join("timeseries.csv").exists());
    let preset = std::fs::read_to_string(point.join("preset.toml")).unwrap();
    assert!(preset.contains("friction = 0.4"), "{preset}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(manifest["points"].as_array().unwrap().len(), 4);
    assert!(manifest["states"].as_array().unwrap().iter().all(|s| s == "done"));
    // Rerun: nothing runs again (the summaries are untouched).
    let stamp = std::fs::metadata(point.join("summary.json")).unwrap().modified().unwrap();
    let out = ok(&["sweep", "tiny", "--out", dir.to_str().unwrap(), "--jobs", "2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("running 0"), "{err}");
    assert_eq!(std::fs::metadata(point.join("summary.json")).unwrap().modified().unwrap(), stamp);
    // Status reads the same from the directory.
    let status = ok(&["sweep", "--status", dir.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("4 done"), "{text}");
    // Plan prints the cost without running.
    let plan = ok(&["sweep", "--plan", "tiny"]);
    assert!(String::from_utf8_lossy(&plan.stdout).contains("4 points"));
    // A figure from the results: φ against J', seeds averaged, the numbers in a CSV beside.
    let phi = |row: &[(String, String)]| -> f64 {
        column(row, "steady.packing_fraction").parse().unwrap()
    };
    let fig = base.join("fig/phi.png");
    let figure = || {
        ok(&["figure", "phi", "--from", dir.to_str().unwrap(), "--out", fig.to_str().unwrap()]);
        let csv = std::fs::read_to_string(fig.with_extension("csv")).unwrap();
        csv.lines()
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    let plotted = figure();
    assert!(fig.exists() && fig.with_extension("svg").exists());
    assert_eq!(plotted.len(), 2, "one point per friction: {plotted:?}");
    let frictional = plotted.iter().find(|r| r[1] == "0.4").expect("a μp = 0.4 row");
    let y: f64 = frictional[4].parse().unwrap();
    assert!((y - 0.5 * (phi(&rows[2]) + phi(&rows[3]))).abs() < 1e-12, "mean of the seeds");
    // SI "Protocol": the frictionless runs only (γ0 ≤ 0.1), φ, S2, Z, |μ*| in four panels named
    // by their quantity in the CSV, one point per panel here (one J', one γ0, one preparation),
    // the mean of the two seeds.
    let proto = base.join("fig/protocol.png");
    ok(&["figure", "protocol", "--from", dir.to_str().unwrap(), "--out", proto.to_str().unwrap()]);
    let csv = std::fs::read_to_string(proto.with_extension("csv")).unwrap();
    let cells: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    let panels: std::collections::BTreeSet<&str> = cells.iter().map(|r| r[1]).collect();
    let expected = ["contact_number", "nematic_order", "packing_fraction", "stress_ratio"];
    assert_eq!(panels.into_iter().collect::<Vec<_>>(), expected, "{csv}");
    assert_eq!(cells.len(), 4, "one point per panel: {csv}");
    let drawn_phi: f64 =
        cells.iter().find(|r| r[1] == "packing_fraction").unwrap()[4].parse().unwrap();
    let frictionless = 0.5 * (phi(&rows[0]) + phi(&rows[1]));
    assert!((drawn_phi - frictionless).abs() < 1e-12, "φ {drawn_phi} vs {frictionless}");
    // Fig. 3: |η*| against φ and Z, every run a point (4 runs × 2 abscissae), all finite.
    let eta = base.join("fig/viscosity.png");
    ok(&["figure", "viscosity", "--from", dir.to_str().unwrap(), "--out", eta.to_str().unwrap()]);
    let csv = std::fs::read_to_string(eta.with_extension("csv")).unwrap();
    let cells: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(cells.len(), 8, "{csv}");
    assert!(
        cells.iter().all(|r| r[3].parse::<f64>().is_ok_and(f64::is_finite)
            && r[4].parse::<f64>().is_ok_and(|v| v > 0.0)),
        "{csv}"
    );
    // Fig. 1: the per-cycle values of every run, read back from its own cycles.csv (S2) and
    // its timeseries.csv averaged per cycle (θ), in 8 panels (4 quantities × 2 frictions).
    let evo = base.join("fig/evolution.png");
    ok(&["figure", "evolution", "--from", dir.to_str().unwrap(), "--out", evo.to_str().unwrap()]);
    let csv = std::fs::read_to_string(evo.with_extension("csv")).unwrap();
    let panels: std::collections::BTreeSet<&str> =
        csv.lines().skip(1).filter_map(|l| l.split('"').nth(1)).collect();
    assert_eq!(panels.len(), 8, "{panels:?}");
    let point = dir.join("points/friction=0.4_seed=1");
    let cycles = std::fs::read_to_string(point.join("cycles.csv")).unwrap();
    let header: Vec<&str> = cycles.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "nematic_order").unwrap();
    let first: f64 = cycles.lines().nth(1).unwrap().split(',').nth(k).unwrap().parse().unwrap();
    let drawn: Vec<f64> = csv
        .lines()
        .filter(|l| l.contains("\"S2, frictional\""))
        .map(|l| l.rsplit(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert!(drawn.contains(&first), "the first cycle's S2 {first} is drawn: {drawn:?}");
    // The SI asymmetry figure: every run's per-period forward/backward difference, read back
    // from its halfcycles.csv, in one panel per friction.
    let asym = base.join("fig/asymmetry.png");
    ok(&["figure", "asymmetry", "--from", dir.to_str().unwrap(), "--out", asym.to_str().unwrap()]);
    let csv = std::fs::read_to_string(asym.with_extension("csv")).unwrap();
    let halves = std::fs::read_to_string(point.join("halfcycles.csv")).unwrap();
    let header: Vec<&str> = halves.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "asymmetry").unwrap();
    let expected: Vec<f64> =
        halves.lines().skip(1).map(|l| l.split(',').nth(k).unwrap().parse().unwrap()).collect();
    assert!(!expected.is_empty(), "the run has a completed period");
    let drawn: Vec<f64> = csv
        .lines()
        .filter(|l| l.contains("μp = 0.4, γ0 = 0.1") && l.contains("frictional\""))
        .map(|l| l.rsplit(',').nth(1).unwrap().parse().unwrap())
        .collect();
    for v in &expected {
        assert!(drawn.contains(v), "asymmetry {v} of {} is drawn: {drawn:?}", point.display());
    }
    // Fig. 4: τ/P over whole periods and γ̇/γ̇0 (the tiny sweep has random runs only, so those
    // are drawn, and said to be); τ is the run's symmetric reading of its two stresses.
    let fb = base.join("fig/forward-backward.png");
    let out = ok(&[
        "figure",
        "forward-backward",
        "--from",
        dir.to_str().unwrap(),
        "--out",
        fb.to_str().unwrap(),
    ]);
    assert!(fb.exists(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(fb.with_extension("csv")).unwrap();
    let rates: Vec<f64> = csv
        .lines()
        .filter(|l| l.contains("γ̇/γ̇0, frictional\""))
        .map(|l| l.rsplit(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert!(!rates.is_empty() && rates.iter().all(|r| r.abs() <= 1.0 + 1e-12), "{rates:?}");
    assert!(rates.iter().any(|r| *r > 0.9) && rates.iter().any(|r| *r < -0.9), "a whole period");
    let ts = std::fs::read_to_string(point.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = ts.lines().next().unwrap().split(',').collect();
    let (ixy, iyx) = (
        header.iter().position(|h| *h == "sigma_xy").unwrap(),
        header.iter().position(|h| *h == "sigma_yx").unwrap(),
    );
    let taus: Vec<f64> = ts
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
            -0.5 * (c[ixy] + c[iyx])
        })
        .collect();
    let drawn_tau: Vec<f64> = csv
        .lines()
        .filter(|l| l.contains("τ/P, frictional\"") && l.contains("μp = 0.4"))
        .map(|l| l.rsplit(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert!(!drawn_tau.is_empty());
    assert!(
        drawn_tau.iter().all(|t| taus.iter().any(|v| v == t)),
        "every τ drawn is a sample's −(σ_xy + σ_yx)/2 of the first seed's run"
    );
    // A point that is not finished is missing from the figure, not invented.
    std::fs::remove_file(dir.join("points/friction=0.4_seed=2/summary.json")).unwrap();
    let plotted = figure();
    let frictional = plotted.iter().find(|r| r[1] == "0.4").expect("a μp = 0.4 row");
    let y: f64 = frictional[4].parse().unwrap();
    assert_eq!(y, phi(&rows[2]), "only the finished seed");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_killed_sweep_resumes_to_the_same_results() {
    let base = scratch("sweep-resume");
    let spec = base.join("longer.toml");
    // Points long enough to be killed mid-run, with checkpoints every 0.2 s.
    std::fs::write(
        &spec,
        "base = \"quick\"\nseeds = [1]\n[set]\n\"run.strain\" = 4.0\n\"run.checkpoint_secs\" = 0.2\n\"measure.steady_after\" = 2.0\n[grid]\n\"particles.friction\" = [0.0, 0.4]\n",
    )
    .unwrap();
    let whole = base.join("whole");
    ok(&["sweep", spec.to_str().unwrap(), "--out", whole.to_str().unwrap(), "--quiet"]);
    let cut = base.join("cut");
    let mut child = arrest()
        .args(["sweep", spec.to_str().unwrap(), "--out", cut.to_str().unwrap(), "--jobs", "2"])
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .unwrap();
    // Wait until both points have a checkpoint, then kill the sweep and its workers.
    let t0 = Instant::now();
    let checkpoints = || {
        ["friction=0.0_seed=1", "friction=0.4_seed=1"]
            .iter()
            .all(|p| cut.join("points").join(p).join("checkpoint.bin").exists())
    };
    while !checkpoints() && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(checkpoints(), "no checkpoints within 120 s");
    let killed_before_end = !cut.join("points/friction=0.0_seed=1/summary.json").exists();
    // SIGKILL to the whole process group (sweep and workers).
    kill_group(child.id());
    let _ = child.wait();
    // SIGKILL is delivered asynchronously: a worker (reparented to init, not our child) can
    // still be alive for a moment after the sweep itself has been reaped, and then it is
    // rightly shown as running. Wait for it to go, up to 10 s.
    let status_text = || {
        let status = ok(&["sweep", "--status", cut.to_str().unwrap()]);
        String::from_utf8_lossy(&status.stdout).to_string()
    };
    let t1 = Instant::now();
    let mut text = status_text();
    while text.contains("running") && t1.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(100));
        text = status_text();
    }
    assert!(!text.contains("running"), "a worker outlived SIGKILL by 10 s:\n{text}");
    if killed_before_end {
        assert!(text.contains("partial"), "{text}");
    }
    ok(&["sweep", spec.to_str().unwrap(), "--out", cut.to_str().unwrap(), "--quiet"]);
    assert_eq!(results(&cut), results(&whole));
    let _ = std::fs::remove_dir_all(&base);
}

fn kill_group(pid: u32) {
    // `--` so that the negative id is a process group, not an option (without it a `kill`
    // may read `-PID` differently, e.g. as -1: every process).
    let status = Command::new("kill").args(["-s", "KILL", "--", &format!("-{pid}")]).status();
    assert!(status.is_ok_and(|s| s.success()), "kill -s KILL -- -{pid}");
}

#[test]
fn a_bad_spec_is_refused_before_anything_runs() {
    let base = scratch("sweep-bad");
    let spec = base.join("bad.toml");
    std::fs::write(&spec, "base = \"quick\"\n[grid]\n\"particles.friction\" = [0.4, -1.0]\n")
        .unwrap();
    let out_dir = base.join("out");
    let out = arrest()
        .args(["sweep", spec.to_str().unwrap(), "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("particles.friction") && err.contains("point 1"), "{err}");
    assert!(!out_dir.exists(), "nothing is written for a bad spec");
    let _ = std::fs::remove_dir_all(&base);
}

/// The same sweep through a real Slurm: `scripts/slurm-local.sh up` (idempotent; installs
/// slurm-wlm and munge on Debian, needs root or sudo), submit, wait, compare with the local run.
#[test]
fn a_sweep_through_slurm_gives_the_local_results() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let up = Command::new(root.join("scripts/slurm-local.sh")).arg("up").output().unwrap();
    assert!(
        up.status.success(),
        "scripts/slurm-local.sh up failed:\n{}{}",
        String::from_utf8_lossy(&up.stdout),
        String::from_utf8_lossy(&up.stderr)
    );
    let base = scratch("sweep-slurm");
    let local = base.join("local");
    tiny_local(&local);
    let via = base.join("slurm");
    // The script alone first: one array over the four points.
    ok(&["sweep", "tiny", "--out", via.to_str().unwrap(), "--slurm=script"]);
    let script = std::fs::read_to_string(via.join("slurm/array.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-3\n"), "{script}");
    assert!(script.contains("sweep --point \"$SLURM_ARRAY_TASK_ID\""), "{script}");
    let out =
        ok(&["sweep", "tiny", "--out", via.to_str().unwrap(), "--slurm", "--max-running", "2"]);
    let job = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert!(job.parse::<u64>().is_ok(), "sbatch job id: {job:?}");
    let t0 = Instant::now();
    loop {
        let status = ok(&["sweep", "--status", via.to_str().unwrap()]);
        let text = String::from_utf8_lossy(&status.stdout).to_string();
        if text.contains("4 done") {
            break;
        }
        assert!(!text.contains("failed"), "{text}");
        assert!(t0.elapsed() < Duration::from_secs(600), "Slurm did not finish in 600 s:\n{text}");
        std::thread::sleep(Duration::from_secs(2));
    }
    assert_eq!(results(&via), results(&local));
    // Resubmitting a finished sweep submits nothing.
    let again = ok(&["sweep", "tiny", "--out", via.to_str().unwrap(), "--slurm"]);
    assert!(String::from_utf8_lossy(&again.stderr).contains("finished"));
    // Each task left its Slurm log.
    let logs = std::fs::read_dir(via.join("slurm/logs")).unwrap().count();
    assert_eq!(logs, 4);
    let _ = std::fs::remove_dir_all(&base);
}
