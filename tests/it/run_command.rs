//! `arrest run` end to end, through the real binary: the files it writes, byte-identical
//! results for any thread count, resuming a run killed with SIGKILL, and the rejection of bad
//! presets (exit code 2, a message naming the key and range, no output directory).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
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

fn run_ok(args: &[&str]) -> Output {
    let out = arrest().args(args).output().expect("arrest runs");
    assert!(
        out.status.success(),
        "arrest {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `arrest run quick --out OUT --cache CACHE --quiet`, which must succeed.
fn run_quick(out: &Path, cache: &Path) -> Output {
    run_ok(&[
        "run",
        "quick",
        "--out",
        out.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--quiet",
    ])
}

/// Every output file except `summary.json`, whose `run` block records wall time and threads.
fn data_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for name in [
        "timeseries.csv",
        "cycles.csv",
        "halfcycles.csv",
        "state.bin",
        "prepared.bin",
        "preset.toml",
    ] {
        files.push((name.to_string(), std::fs::read(dir.join(name)).unwrap()));
    }
    let mut summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    summary.as_object_mut().unwrap().remove("run");
    files.push(("summary.json (without run)".into(), summary.to_string().into_bytes()));
    files
}

#[test]
fn quick_run_writes_every_file_with_real_values() {
    let dir = scratch("quick");
    let out = dir.join("run");
    run_quick(&out, &dir.join("cache"));
    let ts = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = ts.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,time,strain,accumulated_strain,shear_rate,packing_fraction,contact_number,\
         contact_number_nonrattler,nematic_order,mean_angle_deg,sigma_xx,sigma_xy,sigma_yy,\
         wall_gap,sigma_yx,wall_shear_bottom,wall_shear_top"
    );
    // Two periods of 60 samples, sharing the boundary sample: 121 rows.
    assert_eq!(lines.count(), 121);
    assert!(!ts.contains("NaN") && !ts.contains("inf"));
    let cycles = std::fs::read_to_string(out.join("cycles.csv")).unwrap();
    assert!(cycles.starts_with(
        "cycle,accumulated_strain,viscous_number,mu_prime,mu_double_prime,mu_abs,eta_prime,\
         eta_double_prime,eta_abs,packing_fraction,contact_number,nematic_order\n"
    ));
    assert_eq!(cycles.lines().count(), 3);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let steady = &summary["steady"];
    // The drive hits its target J' = 0.1: γ̇0 = (4/π) J'.
    let j = steady["viscous_number"].as_f64().unwrap();
    assert!((j - 0.1).abs() < 1e-3, "J' = {j}");
    for key in
        ["stress_ratio", "packing_fraction", "contact_number", "nematic_order", "mean_angle_deg"]
    {
        assert!(steady[key].is_number(), "steady.{key} missing: {steady}");
        assert!(steady.get(format!("{key}_stderr")).is_some(), "steady.{key}_stderr missing");
    }
    let phi = steady["packing_fraction"].as_f64().unwrap();
    assert!((0.6..0.95).contains(&phi), "φ = {phi}");
    for key in ["mean_angle_deg", "nematic_order", "packing_fraction", "contact_number"] {
        let r = &summary["relaxation"][key];
        assert!(r["resolved"].is_boolean(), "relaxation.{key}");
        let verdict = r["verdict"].as_str().unwrap_or_default();
        assert!(
            ["resolved", "faster_than_first_point", "slower_than_run", "no_relaxation"]
                .contains(&verdict),
            "relaxation.{key}.verdict = {verdict:?}"
        );
        assert_eq!(r["resolved"].as_bool(), Some(verdict == "resolved"));
    }
    let run = &summary["run"];
    assert!(run["steps"].as_u64().unwrap() > 1000);
    assert!(run["particle_steps_per_sec"].as_f64().unwrap() > 0.0);
    assert_eq!(summary["preset"]["name"], "quick");
    // The final state loads as a preparation.
    let loaded = arrest::io::state_file::load(&out.join("state.bin")).unwrap();
    assert_eq!(loaded.state.counts[0], 60);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn results_are_byte_identical_for_one_and_two_threads() {
    let dir = scratch("threads");
    let cache = dir.join("cache");
    let mut results = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.join(format!("t{threads}"));
        run_ok(&[
            "run",
            "quick",
            "--out",
            out.to_str().unwrap(),
            "--threads",
            threads,
            "--cache",
            cache.to_str().unwrap(),
            "--quiet",
        ]);
        results.push(data_files(&out));
    }
    for ((name, a), (_, b)) in results[0].iter().zip(&results[1]) {
        assert!(a == b, "{name} differs between 1 and 2 threads");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_avx2_baseline_and_scalar_paths_give_byte_identical_results() {
    // The batched contact kernel and the particle pass run four lanes per AVX2 instruction when
    // the processor has AVX2 and two per SSE2 instruction otherwise (ARREST_NO_AVX2 forces the
    // latter); ARREST_SCALAR_PARTICLES makes the particle pass take one particle at a time. All
    // do the scalar path's operations in its order, so frictional and frictionless ellipses and
    // frictional discs (~100 particles, some 150 contacts, most solved in lanes) must agree to
    // the byte. On a processor without AVX2 the first two coincide and the third still differs.
    let dir = scratch("avx2");
    let cache = dir.join("cache");
    let variants: [(&str, Option<&str>); 3] = [
        ("avx2", None),
        ("baseline", Some("ARREST_NO_AVX2")),
        ("scalar", Some("ARREST_SCALAR_PARTICLES")),
    ];
    for (friction, alpha) in [("0.4", "3"), ("0", "3"), ("0.4", "1")] {
        let mut results = Vec::new();
        for (name, env) in variants {
            let out = dir.join(format!("mu{friction}-a{alpha}-{name}"));
            let mut cmd = arrest();
            if let Some(var) = env {
                cmd.env(var, "1");
            }
            let status = cmd
                .args(["run", "quick", "--out", out.to_str().unwrap()])
                .args(["--cache", cache.to_str().unwrap(), "--quiet", "--threads", "1"])
                .args(["--set", "particles.count=100", "--set"])
                .arg(format!("particles.friction={friction}"))
                .arg("--set")
                .arg(format!("particles.aspect_ratio={alpha}"))
                .status()
                .expect("arrest runs");
            assert!(status.success());
            results.push(data_files(&out));
        }
        assert!(!results[0].is_empty());
        for (k, other) in results.iter().enumerate().skip(1) {
            for ((name, a), (_, b)) in results[0].iter().zip(other) {
                assert!(
                    a == b,
                    "{name} differs between the {} and {} paths (μp = {friction}, α = {alpha})",
                    variants[0].0,
                    variants[k].0
                );
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_killed_with_sigkill_resumes_to_identical_files() {
    let dir = scratch("resume");
    let cache = dir.join("cache");
    let sets = ["--set", "run.strain=4.0", "--set", "run.checkpoint_secs=0.3"];
    // The reference, uninterrupted.
    let reference = dir.join("reference");
    let mut args = vec![
        "run",
        "quick",
        "--out",
        reference.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--quiet",
    ];
    args.extend(sets);
    run_ok(&args);
    // The same, killed part-way.
    let killed = dir.join("killed");
    let mut args = vec![
        "run",
        "quick",
        "--out",
        killed.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--quiet",
    ];
    args.extend(sets);
    let mut child = arrest().args(&args).spawn().unwrap();
    let start = Instant::now();
    // Wait until the run has written some rows past a checkpoint, then kill it.
    loop {
        std::thread::sleep(Duration::from_millis(100));
        let rows = std::fs::read_to_string(killed.join("timeseries.csv"))
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if rows > 250 || start.elapsed() > Duration::from_secs(120) {
            break;
        }
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let partial = std::fs::read_to_string(killed.join("timeseries.csv")).unwrap().lines().count();
    assert!(partial > 100 && partial < 601, "killed mid-run ({partial} lines)");
    assert!(!killed.join("summary.json").exists());
    run_ok(&["run", "--resume", killed.to_str().unwrap(), "--quiet"]);
    for ((name, a), (_, b)) in data_files(&reference).iter().zip(&data_files(&killed)) {
        assert!(a == b, "{name} differs after resume");
    }
    // A finished run cannot be started over in the same directory.
    let again = arrest()
        .args(["run", "quick", "--out", killed.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("already holds a run"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_presets_are_rejected_with_exit_code_2_and_no_output() {
    let presets = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/presets");
    let dir = scratch("bad");
    let cases: &[(&str, &[&str])] = &[
        ("bad-unknown-key.toml", &["frictoin", "line 4"]),
        ("bad-wrong-type.toml", &["count", "line 3"]),
        ("bad-negative-friction.toml", &["particles.friction", "-0.4", "μp ≥ 0"]),
        ("bad-aspect-ratio.toml", &["particles.aspect_ratio", "0.5", "1 ≤ α ≤ 10"]),
        ("bad-dt.toml", &["integrator.dt", "δt/t0 > 0"]),
        ("bad-count.toml", &["particles.count", "≥ 1"]),
        ("bad-syntax.toml", &["line 2"]),
        ("bad-drive-kind.toml", &["wobble", "line 3"]),
        ("bad-load-without-path.toml", &["preparation.path"]),
    ];
    for (file, needles) in cases {
        let out_dir = dir.join(file);
        let path = format!("{presets}/{file}");
        let out = arrest()
            .args(["run", &path, "--out", out_dir.to_str().unwrap(), "--quiet"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {stderr}");
        for n in *needles {
            assert!(stderr.contains(n), "{file}: message lacks `{n}`: {stderr}");
        }
        assert!(!stderr.contains("panicked"), "{file}: {stderr}");
        assert!(!out_dir.exists(), "{file}: an output directory was created");
    }
    // A missing preset, a bad override, and a bad thread count.
    let out = arrest().args(["run", "no-such-preset", "--quiet"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("arrest presets"));
    let out = arrest()
        .args(["run", "quick", "--set", "particles.friction=-1", "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("particles.friction"));
    let out = arrest().args(["run", "quick", "--set", "nonsense", "--quiet"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = arrest().args(["run", "quick", "--threads", "0", "--quiet"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    // `bench --ab` needs an A/B build (feature `ab`) and at least two repetitions.
    let cache = dir.join("bench-cache");
    let out = arrest()
        .args(["bench", "--ab", "--repeat", "1", "--steps", "1", "--cache"])
        .arg(&cache)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let needle = if cfg!(feature = "ab") { "--repeat" } else { "--features ab" };
    assert!(stderr.contains(needle), "{stderr}");
    assert!(!cache.exists(), "a refused bench prepared a packing");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn time_steps_beyond_the_stability_limit_are_refused_unless_forced() {
    let dir = scratch("stability");
    let out_dir = dir.join("refused");
    let out = arrest()
        .args(["run", "quick", "--set", "integrator.dt=0.3", "--quiet", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    // α = 3: the largest stable δt/t0 is 0.1 × 2√3/1.6 = 0.2165.
    for needle in ["integrator.dt", "0.2165", "--force"] {
        assert!(stderr.contains(needle), "message lacks `{needle}`: {stderr}");
    }
    assert!(!out_dir.exists());
    // Just below the limit it runs, and the summary records the margin.
    let below = dir.join("below");
    run_ok(&[
        "run",
        "quick",
        "--set",
        "integrator.dt=0.21",
        "--set",
        "run.strain=0.4",
        "--quiet",
        "--out",
        below.to_str().unwrap(),
    ]);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(below.join("summary.json")).unwrap()).unwrap();
    let margin = summary["run"]["stability_margin"].as_f64().unwrap();
    assert!((margin - 0.2165 / 0.21).abs() < 1e-3, "margin {margin}");
    // --force runs it anyway (the estimate is conservative: this packing survives) and the
    // summary says the margin was below 1.
    let forced = dir.join("forced");
    let out = arrest()
        .args(["run", "quick", "--set", "integrator.dt=0.3", "--set", "run.strain=0.4"])
        .args(["--quiet", "--force", "--out"])
        .arg(&forced)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("running anyway"));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(forced.join("summary.json")).unwrap()).unwrap();
    assert!(summary["run"]["stability_margin"].as_f64().unwrap() < 1.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_tripped_guard_stops_the_run_keeps_its_files_and_saves_the_last_good_state() {
    let dir = scratch("guard");
    let out_dir = dir.join("run");
    // Overlaps in this soft packing are ~10⁻³ d: a guard at 10⁻⁴ trips on the first step.
    let out = arrest()
        .args(["run", "quick", "--set", "run.max_overlap=1e-4", "--quiet", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    for needle in ["step 1 (", "particles", "overlap", "failed-state.bin", "run.max_overlap"] {
        assert!(stderr.contains(needle), "message lacks `{needle}`: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    // What was written is kept: the header and the first sample, no NaN anywhere.
    let ts = std::fs::read_to_string(out_dir.join("timeseries.csv")).unwrap();
    assert_eq!(ts.lines().count(), 2, "{ts}");
    assert!(!ts.to_lowercase().contains("nan"));
    for f in ["preset.toml", "prepared.bin", "checkpoint.bin", "cycles.csv"] {
        assert!(out_dir.join(f).exists(), "{f} missing");
    }
    assert!(!out_dir.join("summary.json").exists());
    // The saved state loads as a preparation and continues with a sensible guard.
    let failed = out_dir.join("failed-state.bin");
    let again = dir.join("again");
    run_ok(&[
        "run",
        "quick",
        "--set",
        "preparation.kind=\"load\"",
        "--set",
        &format!("preparation.path={:?}", failed.display().to_string()),
        "--set",
        "run.strain=0.4",
        "--quiet",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(again.join("summary.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn presets_are_listed() {
    let out = run_ok(&["presets"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "quick",
        "fig1-frictional-presheared",
        "fig1-frictionless-random",
        "steady-frictional-J0.01",
    ] {
        assert!(text.contains(name), "{name} not listed");
    }
    let out = run_ok(&["presets", "--show", "quick"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("name = \"quick\""));
}

/// A preparation-cache entry that cannot be read (another version's format, or damaged) is
/// prepared again, with a warning, and replaced: the run gives the same files as with a good one.
#[test]
fn an_unreadable_cache_entry_is_prepared_again() {
    let dir = scratch("stale-cache");
    let cache = dir.join("cache");
    let run = |name: &str| {
        let out = dir.join(name);
        let o = run_quick(&out, &cache);
        (data_files(&out), String::from_utf8_lossy(&o.stderr).to_string())
    };
    let (first, _) = run("first");
    let entries: Vec<PathBuf> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "state"))
        .collect();
    assert_eq!(entries.len(), 1, "one cached preparation: {entries:?}");
    std::fs::write(&entries[0], b"not a state file").unwrap();
    let (second, stderr) = run("second");
    assert!(stderr.contains("preparing it again"), "{stderr}");
    assert!(first == second, "a re-prepared packing gives the same run");
    let rewritten = std::fs::read(&entries[0]).unwrap();
    assert!(rewritten.len() > 1000, "the entry was replaced ({} bytes)", rewritten.len());
    let (_, stderr) = run("third");
    assert!(!stderr.contains("preparing it again"), "the replaced entry is read: {stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

/// With stderr not a terminal (a pipe here, a file in a batch job) and no --quiet, a run prints
/// plain progress lines — phase, percentage, strain — from its start and at its end; --quiet
/// prints none.
#[test]
fn progress_is_plain_lines_off_a_terminal() {
    let dir = scratch("plain-progress");
    let out = arrest()
        .args(["run", "quick", "--no-cache", "--out"])
        .arg(dir.join("loud"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    assert!(
        lines.iter().any(|l| l.starts_with("prepare: ") && l.contains('%')),
        "no plain preparation progress:\n{stderr}"
    );
    let run_lines: Vec<&&str> = lines.iter().filter(|l| l.starts_with("run: ")).collect();
    assert!(run_lines.len() >= 2, "start and end of the run:\n{stderr}");
    assert!(run_lines.iter().all(|l| l.contains("γ_acc") && l.contains('%')), "{stderr}");
    assert!(run_lines.last().unwrap().starts_with("run: 100%"), "{stderr}");
    assert!(!stderr.contains('\u{1b}'), "no terminal control codes in a pipe:\n{stderr}");
    let quiet = arrest()
        .args(["run", "quick", "--no-cache", "--quiet", "--out"])
        .arg(dir.join("quiet"))
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&quiet.stderr).contains("run: "));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_presheared_preparation_records_the_strain_it_sheared() {
    // docs/MODEL.md "Preparations": the pre-shear runs until S2 and θ stop drifting over the
    // last window (at least one window, at most the cap), or for a fixed strain; summary.json
    // records the strain of each stage, which must be the steady drive's γ̇ × time.
    let dir = scratch("preshear-strain");
    let cache = dir.join("cache");
    let summary = |rule: &[&str]| -> serde_json::Value {
        let out = dir.join(format!("run-{}", rule.len()));
        let mut args = vec!["run", "quick", "--out", out.to_str().unwrap()];
        args.extend(["--cache", cache.to_str().unwrap(), "--quiet", "--threads", "1"]);
        for set in ["preparation.kind=presheared", "particles.count=60", "run.strain=0.2"]
            .iter()
            .chain(rule)
        {
            args.extend(["--set", set]);
        }
        run_ok(&args);
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
    };
    let shear_stages = |s: &serde_json::Value| -> Vec<serde_json::Value> {
        let stages = s["preparation"]["stages"].as_array().expect("stages").clone();
        for st in &stages {
            if st["stage"]["drive"]["kind"] != "steady" {
                assert_eq!(st["strain"].as_f64(), Some(0.0), "a stage without shear: {st}");
            }
        }
        stages.into_iter().filter(|st| st["stage"]["drive"]["kind"] == "steady").collect()
    };
    // The stage's strain, checked against γ̇ × time, and γ̇ δt (the strain of one step).
    let check_rate = |st: &serde_json::Value| {
        let strain = st["strain"].as_f64().unwrap();
        let rate = st["stage"]["drive"]["viscous_number"].as_f64().unwrap(); // γ̇ = J P/η_f
        let time = st["time"].as_f64().unwrap();
        assert!(
            (strain - rate * time).abs() < 1e-6 * strain.max(1.0),
            "{strain} vs {rate} × {time}"
        );
        (strain, rate * time / st["steps"].as_f64().unwrap())
    };
    // Until steady: window 2, cap 8.
    let s = summary(&["preparation.presheared_window=2", "preparation.presheared_max_strain=8"]);
    let stages = shear_stages(&s);
    assert_eq!(stages.len(), 1, "one pre-shear stage");
    let st = &stages[0];
    assert_eq!(st["stage"]["stop"]["until"], "steady_orientation");
    let (strain, _) = check_rate(st);
    assert!((2.0 - 1e-9..=8.0 + 1e-3).contains(&strain), "strain {strain} outside [window, cap]");
    let settled = st["settled"].as_bool().unwrap();
    assert_eq!(settled, strain < 8.0 - 1e-3, "settled {settled} at strain {strain} of cap 8");
    // A fixed strain is sheared to the step.
    let s = summary(&["preparation.presheared_strain=1.5"]);
    let stages = shear_stages(&s);
    assert_eq!(stages.len(), 1);
    let (strain, per_step) = check_rate(&stages[0]);
    assert!((strain - 1.5).abs() <= per_step + 1e-12, "fixed strain {strain} vs 1.5");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_loaded_state_is_sheared_on_under_the_presets_drag_law() {
    // preparation.kind = "load" continues a saved configuration under the preset's model, even
    // one whose drag law differs from the run that saved it (docs/MODEL-NOTES.md, "The J
    // scale"): the start is the same configuration (φ, Z of the first sample agree), the
    // stronger drag then gives another trajectory, and the preset records the law it ran.
    let dir = scratch("load-drag-law");
    let cache = dir.join("cache");
    let src = dir.join("src");
    run_quick(&src, &cache);
    let state = format!("preparation.path={:?}", src.join("state.bin").to_str().unwrap());
    let load = |name: &str, drag: &str| -> Vec<Vec<f64>> {
        let out = dir.join(name);
        let mut args = vec!["run", "quick", "--out", out.to_str().unwrap(), "--quiet"];
        args.extend(["--threads", "1", "--set", "preparation.kind=load", "--set", &state]);
        let law = format!("model.drag={drag:?}");
        args.extend(["--set", "run.strain=0.2", "--set", &law]);
        run_ok(&args);
        let preset = std::fs::read_to_string(out.join("preset.toml")).unwrap();
        // Every law is written out, the default too, so a record names its model.
        assert!(preset.contains(&format!("drag = {drag:?}")), "{preset}");
        let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let cols: Vec<usize> = ["packing_fraction", "contact_number", "wall_gap"]
            .iter()
            .map(|c| header.iter().position(|h| h == c).expect(c))
            .collect();
        lines
            .map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                cols.iter().map(|&c| v[c].parse().unwrap()).collect()
            })
            .collect()
    };
    let printed = load("as-printed", "as-printed");
    let minor = load("minor-axis", "chwang-wu-minor-axis");
    assert_eq!(printed.len(), minor.len());
    assert_eq!(printed[0][..2], minor[0][..2], "the same start configuration");
    let last = printed.len() - 1;
    assert_ne!(printed[last], minor[last], "the drag law must change the trajectory");
    std::fs::remove_dir_all(&dir).ok();
}
