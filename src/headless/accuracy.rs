//! `arrest accuracy`: a work-precision study of one scene (issue 6, docs/ACCURACY.md).
//!
//! For every (method, δt, k_n/P) of a grid it measures two errors and what they cost:
//! 1. the *trajectory error*: from the same settled start, drive the scene for a short fixed
//!    time T (until a fixed accumulated strain, from phase 0) and compare the final
//!    positions and angles with a Heun reference at δt/16 of the grid's smallest step,
//!    e = √(⟨|Δr|² + (a_i Δθ)²⟩)/d̄ (Δθ folded into (−π/2, π/2], a_i turning angle into tip
//!    displacement). Its slope against δt is the method's order.
//! 2. the *statistical bias* of the observables (φ, Z, S2, μ steady averages over a stated
//!    strain window) against the reference settings (Heun, the preset's δt, the stiffest k_n/P),
//!    each with its standard error, so that a bias smaller than the noise is reported as such.
//!    These are real `arrest run`s (their directories are kept under `runs/`).
//!
//! Cost: `wall_secs` is single-thread wall time per unit of accumulated strain with those
//! settings (∝ k_n/δt), measured on the statistics run where there is one (long, so reliable)
//! and on the trajectory run otherwise; `cost_source` in accuracy.json says which. A run of
//! strain γ costs about γ × wall_secs on one thread.
//!
//! (Longer than ~600 lines because the grid, its two error measures, the fits and the report
//! are one study read top to bottom; splitting them would scatter one method.)

use super::run::{self, RunRequest};
use super::summary::finite;
use crate::core::stability::stability;
use crate::core::{Drive, Guards, Integrator, ModelParams, System};
use crate::io::plot::{PALETTE, Panel, Series, plot_png, plot_svg};
use crate::io::state_file::{self, StateFile};
use crate::io::table::{Cell, CsvTable};
use crate::scene::preset::{OutputSection, PreparationKind, Preset};
use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The CSV header (issue 6).
pub const ACCURACY_HEADER: &[&str] = &[
    "method",
    "dt",
    "stiffness",
    "wall_secs",
    "trajectory_error",
    "error_packing_fraction",
    "error_contact_number",
    "error_nematic_order",
    "error_stress_ratio",
];

/// The observables whose bias is measured: summary.json `steady` keys.
const OBSERVABLES: [&str; 4] =
    ["packing_fraction", "contact_number", "nematic_order", "stress_ratio"];

/// Tolerances of the Pareto front.
const TOLERANCES: [f64; 3] = [0.01, 0.02, 0.05];

/// The largest |relative bias| of a row's observables; a NaN bias (an unmeasured observable)
/// counts as infinitely bad, so that such a row never looks perfect on a Pareto front.
fn worst_bias(r: &Row) -> f64 {
    r.bias
        .iter()
        .map(|b| if b.relative.is_nan() { f64::INFINITY } else { b.relative.abs() })
        .fold(0.0, f64::max)
}

/// A bias below this many standard errors is reported as within the noise.
const NOISE_SIGMAS: f64 = 2.0;

/// What to study.
#[derive(Clone, Debug, Serialize)]
pub struct AccuracyOptions {
    /// Methods.
    pub methods: Vec<Integrator>,
    /// k_n/P values (the largest is the reference).
    pub stiffness: Vec<f64>,
    /// δt as fractions of the estimated stability limit; the preset's δt is added.
    pub dt_fractions: Vec<f64>,
    /// Accumulated strain of the trajectory comparison.
    pub trajectory_strain: f64,
    /// Accumulated strain of each statistics run.
    pub stats_strain: f64,
    /// Statistics are averaged after this accumulated strain.
    pub stats_after: f64,
    /// Statistics runs longer than this many steps are skipped (the reference always runs).
    pub stats_max_steps: f64,
    /// Settling time (in t0) after changing the stiffness of the prepared start.
    pub settle_t0: f64,
    /// Rows run concurrently (one thread each).
    pub threads: usize,
    /// No progress messages.
    pub quiet: bool,
    /// Preparation cache.
    pub cache: Option<PathBuf>,
}

/// One statistics estimate.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct Estimate {
    #[serde(deserialize_with = "nan_if_null")]
    mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    stderr: f64,
}

/// One row of the study.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Row {
    method: Integrator,
    #[serde(deserialize_with = "nan_if_null")]
    dt: f64,
    #[serde(deserialize_with = "nan_if_null")]
    stiffness: f64,
    steps: u64,
    /// Single-thread wall seconds per unit accumulated strain.
    #[serde(deserialize_with = "nan_if_null")]
    wall_secs: f64,
    /// "statistics" or "trajectory": which run timed it.
    cost_source: String,
    trajectory_error: Option<f64>,
    /// Why the trajectory run stopped, if it did.
    failure: Option<String>,
    stats: Option<Stats>,
    /// Relative biases (x − x_ref)/|x_ref| and whether each is within the noise.
    bias: Vec<Bias>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Stats {
    dir: String,
    steps: u64,
    #[serde(deserialize_with = "nan_if_null")]
    wall_secs: f64,
    #[serde(deserialize_with = "nan_if_null")]
    accumulated_strain: f64,
    values: Vec<(String, Estimate)>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Bias {
    observable: String,
    #[serde(deserialize_with = "nan_if_null")]
    relative: f64,
    #[serde(deserialize_with = "nan_if_null")]
    relative_stderr: f64,
    within_noise: bool,
}

/// Read a float written by serde_json, where NaN was written as null.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn say(quiet: bool, msg: impl AsRef<str>) {
    if !quiet {
        eprintln!("{}", msg.as_ref());
    }
}

/// The prepared start, settled at stiffness `k`.
fn start_at(base: &System, k: f64, settle_t0: f64) -> Result<System> {
    let mut s = System::from_state(base.to_state())?;
    let params = ModelParams { stiffness: k, ..s.params().clone() };
    if params.stiffness != base.params().stiffness {
        let dt_over_t0 = params.dt_over_t0;
        s.set_params(params)?;
        s.set_drive(Drive::None)?;
        let steps = (settle_t0 / dt_over_t0).ceil() as u64;
        s.run(steps).with_context(|| format!("settling the start at k_n/P = {k}"))?;
    }
    s.reset_clock();
    Ok(s)
}

/// Run from `start` with `method` and `dt_over_t0` for `steps` steps; the final poses and the
/// single-thread wall time, or why it failed.
fn trajectory(
    start: &System,
    drive: Drive,
    method: Integrator,
    dt_over_t0: f64,
    steps: u64,
    max_overlap: f64,
) -> Result<(Vec<crate::core::Pose>, f64, f64), String> {
    super::with_pool(Some(1), || {
        let mut s = System::from_state(start.to_state()).map_err(|e| e.to_string())?;
        let params = ModelParams { integrator: method, dt_over_t0, ..s.params().clone() };
        s.set_params(params).map_err(|e| e.to_string())?;
        s.set_guards(Guards { max_overlap_ratio: Some(max_overlap), gap_range: None })
            .map_err(|e| e.to_string())?;
        s.set_drive(drive).map_err(|e| e.to_string())?;
        s.reset_clock();
        let t = Instant::now();
        s.run(steps).map_err(|e| e.to_string())?;
        let wall = t.elapsed().as_secs_f64();
        Ok((s.positions()[..s.n_mobile()].to_vec(), wall, s.accumulated_strain()))
    })
    .map_err(|e| e.to_string())?
}

/// e = √(⟨|Δr|² + (a Δθ)²⟩)/d̄, x through the periodic image, θ mod π.
fn trajectory_error(
    a: &[crate::core::Pose],
    b: &[crate::core::Pose],
    axes: &[f64],
    lx: f64,
) -> f64 {
    let mut sum = 0.0;
    for ((p, q), &ai) in a.iter().zip(b).zip(axes) {
        let mut dx = p.x - q.x;
        dx -= lx * (dx / lx).round();
        let dy = p.y - q.y;
        let mut dth = (p.theta - q.theta) % PI;
        if dth > FRAC_PI_2 {
            dth -= PI;
        } else if dth <= -FRAC_PI_2 {
            dth += PI;
        }
        sum += dx * dx + dy * dy + (ai * dth).powi(2);
    }
    (sum / a.len() as f64).sqrt() / crate::core::units::MEAN_DIAMETER
}

/// The statistics run of one setting: a real `arrest run` into `dir`.
fn stats_run(
    preset: &Preset,
    start_file: &Path,
    method: Integrator,
    dt: f64,
    k: f64,
    opts: &AccuracyOptions,
    dir: &Path,
) -> Result<Stats> {
    let mut p = preset.clone();
    p.contact.stiffness = k;
    p.integrator.method = method;
    p.integrator.dt = dt;
    p.preparation.kind = PreparationKind::Load;
    p.preparation.path = Some(start_file.to_path_buf());
    p.run.strain = opts.stats_strain;
    p.run.checkpoint_secs = 3600.0;
    p.measure.steady_after = opts.stats_after;
    p.output = OutputSection::default();
    p.validate().context("the statistics run's preset")?;
    let stats = run::start(
        RunRequest {
            preset: p,
            out: dir.to_path_buf(),
            threads: Some(1),
            quiet: true,
            cache: None,
        },
        Vec::new(),
    )?;
    let summary: Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json"))?)?;
    let steady = &summary["steady"];
    let values = OBSERVABLES
        .iter()
        .map(|&key| {
            let mean = steady[key].as_f64().unwrap_or(f64::NAN);
            let stderr = steady[format!("{key}_stderr")].as_f64().unwrap_or(f64::NAN);
            (key.to_string(), Estimate { mean, stderr })
        })
        .collect();
    Ok(Stats {
        dir: dir.display().to_string(),
        steps: stats.steps,
        wall_secs: stats.wall_secs,
        accumulated_strain: summary["run"]["accumulated_strain"].as_f64().unwrap_or(f64::NAN),
        values,
    })
}

fn label(method: Integrator, dt: f64, k: f64) -> String {
    format!("{}-dt{dt:.5}-k{k:.0e}", method.name())
}

/// Run the study and write accuracy.csv, accuracy.json, accuracy.png and accuracy.svg into
/// `out` (which must not exist yet or be empty).
pub fn run_accuracy(preset: &Preset, opts: &AccuracyOptions, out: &Path) -> Result<()> {
    if out.join("accuracy.csv").exists() {
        bail!("{} already holds an accuracy study; choose another --out", out.display());
    }
    std::fs::create_dir_all(out.join("starts"))
        .with_context(|| format!("creating {}", out.display()))?;
    let drive = preset.drive();
    let rate = drive.shear_rate_amplitude();
    if rate.is_nan() || rate <= 0.0 {
        bail!(
            "the accuracy study needs a shear drive (drive.kind = \"oscillatory\" or \"steady\")"
        );
    }
    // Mean |γ̇| over a period: (2/π) γ̇0 for oscillatory drives.
    let mean_rate = if matches!(drive, Drive::Oscillatory { .. }) { 2.0 / PI * rate } else { rate };
    say(opts.quiet, format!("preparing {} ({} particles)…", preset.name, preset.particles.count));
    let cache = opts.cache.clone();
    let (base, record) = super::with_pool(None, || {
        crate::io::prepared::prepare(preset, cache.as_deref(), &mut |_| true)
    })??;
    let mut ks = opts.stiffness.clone();
    ks.sort_by(|a, b| b.total_cmp(a));
    ks.dedup();
    let k_ref = ks[0];
    let mut rows: Vec<Row> = Vec::new();
    let mut starts = Vec::new();
    for &k in &ks {
        let start = super::with_pool(None, || start_at(&base, k, opts.settle_t0))??;
        let path = out.join("starts").join(format!("k{k:.0e}.bin"));
        state_file::save(
            &path,
            &StateFile { state: start.to_state(), preparation: record.clone(), run: None },
        )?;
        starts.push((k, start, path));
    }
    // In units of the contact time t0 = ζ/k_n the stability limit does not depend on k_n.
    let limit = stability(&preset.model_params()).max_dt_over_t0;
    // The time in which the drive accumulates the trajectory's strain.
    let horizon = drive.time_to_accumulate(opts.trajectory_strain).unwrap_or(f64::NAN);
    for (k, start, _) in &starts {
        let k = *k;
        let t0 = start.derived().contact_time;
        // δt values: fractions of the limit, and the preset's; each adjusted so that a whole
        // number of steps lands exactly on the horizon.
        let mut grid: Vec<(Integrator, u64)> = Vec::new();
        for &m in &opts.methods {
            let mut fr: Vec<f64> = opts.dt_fractions.iter().map(|f| f * limit).collect();
            fr.push(preset.integrator.dt);
            for dt in fr {
                let n = (horizon / (dt * t0)).ceil().max(1.0) as u64;
                if !grid.contains(&(m, n)) {
                    grid.push((m, n));
                }
            }
        }
        let n_ref = 16 * grid.iter().map(|g| g.1).max().unwrap_or(1);
        let dt_of = |n: u64| horizon / n as f64 / t0;
        say(
            opts.quiet,
            format!(
                "k_n/P = {k:e}: trajectory over γ = {} ({} grid points, reference Heun at δt = {:.3e} t0, {n_ref} steps)",
                opts.trajectory_strain,
                grid.len(),
                dt_of(n_ref)
            ),
        );
        let mut jobs: Vec<(Integrator, u64)> = vec![(Integrator::Heun, n_ref)];
        jobs.extend(grid.iter().copied());
        let results: Vec<_> = super::with_pool(Some(opts.threads), || {
            jobs.par_iter()
                .map(|&(m, n)| {
                    trajectory(start, drive, m, dt_of(n), n, preset.run.overlap_limit(k))
                })
                .collect()
        })?;
        let reference = match &results[0] {
            Ok((poses, _, _)) => poses.clone(),
            Err(e) => bail!("the reference trajectory at k_n/P = {k} failed: {e}"),
        };
        let axes = start.major_semi_axes()[..start.n_mobile()].to_vec();
        for (&(m, n), r) in grid.iter().zip(&results[1..]) {
            let (err, wall, failure) = match r {
                Ok((poses, wall, strain)) => (
                    Some(trajectory_error(poses, &reference, &axes, start.lx())),
                    wall / strain,
                    None,
                ),
                Err(e) => (None, f64::NAN, Some(e.clone())),
            };
            rows.push(Row {
                method: m,
                dt: dt_of(n),
                stiffness: k,
                steps: n,
                wall_secs: wall,
                cost_source: "trajectory".into(),
                trajectory_error: err,
                failure,
                stats: None,
                bias: Vec::new(),
            });
        }
    }
    // Statistics: the reference first, then every affordable stable row, `threads` at a time.
    let stats_steps = |dt: f64, k: f64| {
        let t0 = starts.iter().find(|s| s.0 == k).map(|s| s.1.derived().contact_time);
        opts.stats_strain / mean_rate / (dt * t0.unwrap_or(f64::NAN))
    };
    let ref_dt = preset.integrator.dt;
    let ref_index = rows
        .iter()
        .position(|r| {
            r.method == Integrator::Heun
                && r.stiffness == k_ref
                && (r.dt - ref_dt).abs() < 0.01 * ref_dt
        })
        .context("the reference row")?;
    let mut todo: Vec<usize> = vec![ref_index];
    for (i, r) in rows.iter().enumerate() {
        if i != ref_index
            && r.failure.is_none()
            && stats_steps(r.dt, r.stiffness) <= opts.stats_max_steps
        {
            todo.push(i);
        }
    }
    say(opts.quiet, format!("statistics: {} runs of γ = {} each…", todo.len(), opts.stats_strain));
    let done: Vec<(usize, Result<Stats>)> = super::with_pool(Some(opts.threads), || {
        todo.par_iter()
            .map(|&i| {
                let r = &rows[i];
                let start = &starts.iter().find(|s| s.0 == r.stiffness).expect("a start").2;
                let dir = out.join("runs").join(label(r.method, r.dt, r.stiffness));
                (i, stats_run(preset, start, r.method, r.dt, r.stiffness, opts, &dir))
            })
            .collect()
    })?;
    for (i, s) in done {
        match s {
            Ok(s) => {
                if s.wall_secs > 0.0 && s.accumulated_strain > 0.0 {
                    rows[i].wall_secs = s.wall_secs / s.accumulated_strain;
                    rows[i].cost_source = "statistics".into();
                }
                rows[i].stats = Some(s)
            }
            Err(e) if i == ref_index => return Err(e.context("the reference statistics run")),
            Err(e) => rows[i].failure = Some(format!("statistics run: {e:#}")),
        }
    }
    let reference = rows[ref_index].stats.clone().context("reference statistics")?;
    for r in rows.iter_mut() {
        if let Some(s) = &r.stats {
            r.bias = OBSERVABLES
                .iter()
                .zip(&s.values)
                .zip(&reference.values)
                .map(|((&name, (_, x)), (_, x0))| {
                    let scale = x0.mean.abs();
                    let relative = (x.mean - x0.mean) / scale;
                    let se = (x.stderr.powi(2) + x0.stderr.powi(2)).sqrt() / scale;
                    Bias {
                        observable: name.into(),
                        relative,
                        relative_stderr: se,
                        within_noise: relative.abs() <= NOISE_SIGMAS * se,
                    }
                })
                .collect();
        }
    }
    write_csv(&out.join("accuracy.csv"), &rows)?;
    let json = summary_json(preset, opts, &rows, ref_index, &reference);
    state_file::write_atomic(
        &out.join("accuracy.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    write_plots(out, &rows)?;
    say(opts.quiet, format!("accuracy study written to {}", out.display()));
    Ok(())
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let mut t = CsvTable::create(path, ACCURACY_HEADER)?;
    for r in rows {
        let bias = |name: &str| {
            r.bias.iter().find(|b| b.observable == name).map_or(f64::NAN, |b| b.relative)
        };
        t.write_row(&[
            Cell::Text(r.method.name()),
            Cell::Float(r.dt),
            Cell::Float(r.stiffness),
            Cell::Float(r.wall_secs),
            Cell::Float(r.trajectory_error.unwrap_or(f64::NAN)),
            Cell::Float(bias("packing_fraction")),
            Cell::Float(bias("contact_number")),
            Cell::Float(bias("nematic_order")),
            Cell::Float(bias("stress_ratio")),
        ])?;
    }
    t.sync()
}

/// Redraw accuracy.png and accuracy.svg of a finished study from its accuracy.json.
pub fn replot(out: &Path) -> Result<()> {
    let path = out.join("accuracy.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let json: Value =
        serde_json::from_str(&text).with_context(|| format!("in {}", path.display()))?;
    let rows: Vec<Row> = serde_json::from_value(json["rows"].clone())
        .with_context(|| format!("the rows of {}", path.display()))?;
    write_plots(out, &rows)
}

/// Least-squares slope of log e against log δt.
fn log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    Some(sxy / sxx)
}

fn row_json(r: &Row) -> Value {
    json!({
        "method": r.method.name(),
        "dt": r.dt,
        "stiffness": r.stiffness,
        "wall_secs": finite(r.wall_secs),
        "cost_source": r.cost_source.as_str(),
    })
}

fn summary_json(
    preset: &Preset,
    opts: &AccuracyOptions,
    rows: &[Row],
    ref_index: usize,
    reference: &Stats,
) -> Value {
    // Convergence order per method (and per stiffness): the slope over δt ≤ half the limit,
    // where the error is in its asymptotic range.
    let mut order = serde_json::Map::new();
    let mut by_k = serde_json::Map::new();
    let k_ref = rows[ref_index].stiffness;
    for m in &opts.methods {
        let mut per_k = serde_json::Map::new();
        let mut ks: Vec<f64> = rows.iter().map(|r| r.stiffness).collect();
        ks.dedup();
        // In units of t0 the stability limit does not depend on k_n.
        let limit = stability(&preset.model_params()).max_dt_over_t0;
        for k in ks {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.method == *m && r.stiffness == k && r.dt <= 0.5 * limit)
                .filter_map(|r| r.trajectory_error.map(|e| (r.dt, e)))
                .collect();
            let slope = log_slope(&pts);
            per_k.insert(format!("{k:e}"), json!(slope));
            if k == k_ref {
                order.insert(m.name().into(), json!(slope));
            }
        }
        by_k.insert(m.name().into(), Value::Object(per_k));
    }
    // Pareto: the fastest settings whose every observable (and each observable alone) stays
    // within the tolerance of the reference.
    let with_stats: Vec<&Row> = rows.iter().filter(|r| !r.bias.is_empty()).collect();
    let mut pareto = serde_json::Map::new();
    for tol in TOLERANCES {
        let fastest = |ok: &dyn Fn(&Row) -> bool| {
            with_stats
                .iter()
                .filter(|r| ok(r))
                .min_by(|a, b| a.wall_secs.total_cmp(&b.wall_secs))
                .map(|r| {
                    let mut v = row_json(r);
                    v["resolved"] =
                        json!(r.bias.iter().all(|b| NOISE_SIGMAS * b.relative_stderr <= tol));
                    v
                })
        };
        let all = fastest(&|r: &Row| r.bias.iter().all(|b| b.relative.abs() <= tol));
        let mut each = serde_json::Map::new();
        for name in OBSERVABLES {
            let best = fastest(&|r: &Row| {
                r.bias.iter().any(|b| b.observable == name && b.relative.abs() <= tol)
            });
            each.insert(name.into(), json!(best));
        }
        pareto.insert(
            format!("{}%", (tol * 100.0).round()),
            json!({ "all_observables": all, "per_observable": each }),
        );
    }
    // The non-dominated front in (wall time, largest |bias|).
    let mut front: Vec<&Row> = Vec::new();
    let mut sorted = with_stats.clone();
    sorted.sort_by(|a, b| a.wall_secs.total_cmp(&b.wall_secs));
    let mut best = f64::INFINITY;
    for r in sorted {
        if worst_bias(r) < best {
            best = worst_bias(r);
            front.push(r);
        }
    }
    json!({
        "preset": preset,
        "options": opts,
        "trajectory_error": "sqrt(<|Δr|² + (a Δθ)²>)/d̄ after the trajectory strain, against Heun at δt/16 of the smallest step",
        "bias": "(x − x_ref)/|x_ref| of the steady averages over the statistics window; within_noise when |bias| ≤ 2 standard errors",
        "reference": {
            "method": "heun",
            "dt": rows[ref_index].dt,
            "stiffness": rows[ref_index].stiffness,
            "values": reference.values.iter().map(|(k, e)| (k.clone(), json!({"mean": finite(e.mean), "stderr": finite(e.stderr)}))).collect::<serde_json::Map<_, _>>(),
        },
        "convergence_order": order,
        "convergence_order_by_stiffness": by_k,
        "pareto": pareto,
        "pareto_front": front.iter().map(|r| { let mut v = row_json(r); v["max_abs_bias"] = json!(worst_bias(r)); v }).collect::<Vec<_>>(),
        "rows": rows,
    })
}

fn write_plots(out: &Path, rows: &[Row]) -> Result<()> {
    let mut lines: Vec<(Integrator, f64)> = Vec::new();
    for r in rows {
        if !lines.contains(&(r.method, r.stiffness)) {
            lines.push((r.method, r.stiffness));
        }
    }
    let mut traj_time = Vec::new();
    let mut traj_dt = Vec::new();
    let mut bias_time = Vec::new();
    let mut ks: Vec<f64> = lines.iter().map(|l| l.1).collect();
    ks.dedup();
    for &(m, k) in &lines {
        // One hue per stiffness; Euler in a lighter shade of it.
        let ki = ks.iter().position(|&x| x == k).unwrap_or(0);
        let base = PALETTE[ki % PALETTE.len()];
        let light = |c: u8| (c as f64 + 0.55 * (255.0 - c as f64)).round() as u8;
        let colour = match m {
            Integrator::Heun => base,
            Integrator::Euler => (light(base.0), light(base.1), light(base.2)),
        };
        let label = format!("{} k={k:.0e}", m.name());
        let sel: Vec<&Row> = rows.iter().filter(|r| r.method == m && r.stiffness == k).collect();
        let pts = |f: &dyn Fn(&Row) -> Option<(f64, f64)>| -> (Vec<f64>, Vec<f64>) {
            let mut v: Vec<(f64, f64)> = sel
                .iter()
                .filter_map(|r| f(r))
                .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v.into_iter().unzip()
        };
        let (x, y) = pts(&|r| r.trajectory_error.map(|e| (r.wall_secs, e)));
        traj_time.push(Series {
            label: label.clone(),
            x,
            y,
            colour,
            markers: true,
            ..Default::default()
        });
        let (x, y) = pts(&|r| r.trajectory_error.map(|e| (r.dt, e)));
        traj_dt.push(Series {
            label: label.clone(),
            x,
            y,
            colour,
            markers: true,
            ..Default::default()
        });
        let (x, y) = pts(&|r| {
            r.stats.as_ref()?;
            let worst = worst_bias(r);
            worst.is_finite().then_some((r.wall_secs, worst.max(1e-5)))
        });
        bias_time.push(Series { label, x, y, colour, markers: true, ..Default::default() });
    }
    let panels = [
        Panel {
            title: "Trajectory error vs cost".into(),
            x_label: "wall time per unit strain (s, 1 thread)".into(),
            y_label: "trajectory error / d̄".into(),
            log_x: true,
            log_y: true,
            series: traj_time,
            legend_upper_right: true,
        },
        Panel {
            title: "Trajectory error vs time step".into(),
            x_label: "δt / t0".into(),
            y_label: "trajectory error / d̄".into(),
            log_x: true,
            log_y: true,
            series: traj_dt,
            legend_upper_right: false,
        },
        Panel {
            title: "Largest observable bias vs cost".into(),
            x_label: "wall time per unit strain (s, 1 thread)".into(),
            y_label: "max |bias| / reference".into(),
            log_x: true,
            log_y: true,
            series: bias_time,
            legend_upper_right: true,
        },
    ];
    plot_png(&out.join("accuracy.png"), (1800, 600), &panels, (1, 3))?;
    plot_svg(&out.join("accuracy.svg"), (1800, 600), &panels, (1, 3))
}
