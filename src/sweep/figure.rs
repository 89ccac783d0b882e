//! `arrest figure NAME --from DIR...`: the paper's figures drawn from sweep results.
//!
//! Every finished point of the given sweep directories is read from its own files (the run's
//! `preset.toml` for μp, γ0, the nominal J' and the preparation; its `summary.json` for the
//! cycle-averaged values and errors); unfinished points are missing from the figure, never
//! filled in. Symbols follow the paper: open = pre-sheared, full = random (non-directional);
//! one colour per γ0 (or per J' in the κ⁻¹ figures). The plotted numbers are written beside the
//! picture as CSV (`FILE.csv`), with an SVG (`FILE.svg`).
//!
//! - `phi`, `contacts`, `nematic-order`, `complex-friction`: φ, Z, S2, |μ*| against the measured
//!   J' (SI figures), (a) μp = 0.4, (b) μp = 0; with `--steady FITS` (e.g.
//!   docs/validation/steady_curves.fits.json) the steady-shear laws of this model in grey.
//! - `viscosity`: |η*|/η_f against φ and against Z (Fig. 3), with the steady-shear curve
//!   η = μ(J)/J against φ(J) or Z(J) from the fits.
//! - `kappa-friction`: κ⁻¹ of S2 (pre-sheared) against μp at each J', normalised by its value
//!   at the largest μp, with the fit κ⁻¹ = a μp^−β + 1 (Fig. 2; the paper: β = 3.1 ± 0.3).
//!   κ⁻¹ is the strain of the relaxation from the pre-sheared order to the non-directional
//!   state, so a fit counts only if its plateau A∞ lies more than half of the way there (closer
//!   to the non-directional S2 — a random preparation's of the same scene among the sweeps read
//!   ([`non_directional_s2`]), else 0 — than to the start). A run that covered less than half of the way (an arrested plateau, a drift, no
//!   change) is drawn as a lower bound: had S2 relaxed exponentially towards the
//!   non-directional state, covering less than half in a strain L means κ⁻¹ > L/ln 2.
//! - `kappa-amplitude`: the same against γ0 at μp = 0, normalised at the largest γ0 (SI).
//! - `evolution`: θ_{e·ŷ}, S2, φ and Z per cycle against the accumulated strain (Fig. 1 and the
//!   SI evolutions), frictional runs left, frictionless right (one column if the sweeps have
//!   one kind), with the fitted relaxations (black) where resolved.

use super::{Manifest, PointState};
use crate::headless::summary::per_cycle_means;
use crate::io::plot::{PALETTE, Panel, Series, plot_png, plot_svg};
use crate::io::table::read_csv;
use crate::scene::preset::PreparationKind;
use crate::scene::{Preset, UsageError};
use anyhow::{Context, Result};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The figures `arrest figure` draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FigureName {
    /// φ against J'.
    Phi,
    /// Z against J'.
    Contacts,
    /// S2 against J'.
    NematicOrder,
    /// |μ*| against J'.
    ComplexFriction,
    /// |η*|/η_f against φ and against Z (Fig. 3).
    Viscosity,
    /// κ⁻¹(S2) against μp (Fig. 2).
    KappaFriction,
    /// κ⁻¹(S2) against γ0 at μp = 0.
    KappaAmplitude,
    /// θ, S2, φ, Z against the accumulated strain (Fig. 1).
    Evolution,
}

/// One finished point as a figure sees it.
#[derive(Clone, Debug)]
pub struct FigurePoint {
    /// μp.
    pub friction: f64,
    /// γ0.
    pub strain_amplitude: f64,
    /// The preset's J' (the drive's nominal value; series are grouped by it).
    pub nominal_viscous_number: f64,
    /// Pre-sheared (open symbols) or random (full).
    pub presheared: bool,
    /// Cycle-averaged values and their standard errors, by summary key.
    pub steady: BTreeMap<String, (f64, f64)>,
    /// κ⁻¹ of S2 and its error, if resolved.
    pub kappa_inv_s2: Option<(f64, f64)>,
    /// The fitted plateau A∞ of S2, if resolved.
    pub s2_plateau: Option<f64>,
    /// S2 of the first cycle (the start of the relaxation).
    pub s2_start: f64,
    /// The accumulated strain the run covered.
    pub run_strain: f64,
    /// The point's directory (its tables, for `evolution`).
    pub dir: PathBuf,
    /// Samples per oscillation period (to average θ per cycle).
    pub samples_per_cycle: usize,
    /// The resolved relaxation fits by quantity: (A0, A∞, κ⁻¹, first strain of the fit).
    pub fits: BTreeMap<String, [f64; 4]>,
}

fn number(v: Option<&Value>) -> f64 {
    v.and_then(Value::as_f64).unwrap_or(f64::NAN)
}

/// Every finished point of the sweep directories.
pub fn load(dirs: &[PathBuf]) -> Result<Vec<FigurePoint>> {
    let mut out = Vec::new();
    // A preset (scene and seed) seen before is the same run — trajectories are deterministic —
    // so a point that two sweeps share counts once, not as two seeds.
    let mut seen = std::collections::HashSet::new();
    for dir in dirs {
        let manifest = Manifest::read(dir)?;
        for p in &manifest.points {
            let pdir = manifest.point_dir(dir, p);
            if PointState::of_dir(&pdir) != PointState::Done {
                continue;
            }
            let text = std::fs::read_to_string(pdir.join("preset.toml"))
                .with_context(|| format!("reading {}/preset.toml", pdir.display()))?;
            let preset = Preset::from_toml(&text, &[])
                .map_err(|e| UsageError(format!("{}/preset.toml: {e}", pdir.display())))?;
            if !seen.insert(text.clone()) {
                continue;
            }
            let summary: Value = serde_json::from_str(
                &std::fs::read_to_string(pdir.join("summary.json"))
                    .with_context(|| format!("reading {}/summary.json", pdir.display()))?,
            )
            .with_context(|| format!("parsing {}/summary.json", pdir.display()))?;
            let mut steady = BTreeMap::new();
            if let Some(Value::Object(m)) = summary.get("steady") {
                for (k, v) in m {
                    if k.ends_with("_stderr") || !v.is_number() {
                        continue;
                    }
                    steady.insert(
                        k.clone(),
                        (number(Some(v)), number(m.get(&format!("{k}_stderr")))),
                    );
                }
            }
            let s2 = summary.pointer("/relaxation/nematic_order");
            let resolved =
                s2.and_then(|r| r.get("resolved")).and_then(Value::as_bool) == Some(true);
            let fitted = s2.filter(|_| resolved).unwrap_or(&Value::Null);
            let kappa_inv_s2 = resolved
                .then(|| (number(fitted.get("kappa_inv")), number(fitted.get("kappa_inv_stderr"))));
            let s2_plateau = resolved.then(|| number(fitted.get("a_inf")));
            let cycles = read_csv(&pdir.join("cycles.csv")).ok();
            let s2_start = cycles
                .as_ref()
                .and_then(|(h, rows)| {
                    let k = h.iter().position(|c| c == "nematic_order")?;
                    rows.first()?.get(k).copied()
                })
                .unwrap_or(f64::NAN);
            out.push(FigurePoint {
                friction: preset.particles.friction,
                strain_amplitude: preset.drive.strain_amplitude,
                nominal_viscous_number: preset.drive.viscous_number,
                presheared: preset.preparation.kind == PreparationKind::Presheared,
                steady,
                kappa_inv_s2,
                s2_plateau,
                s2_start,
                run_strain: number(summary.pointer("/run/accumulated_strain")),
                samples_per_cycle: preset.measure.samples_per_cycle as usize,
                fits: resolved_fits(&summary, cycles.as_ref()),
                dir: pdir,
            });
        }
    }
    Ok(out)
}

/// The resolved relaxations of a summary, by quantity: (A0, A∞, κ⁻¹, the fit's first strain;
/// summaries before `strain_range` was written start at the first cycle).
fn resolved_fits(
    summary: &Value,
    cycles: Option<&(Vec<String>, Vec<Vec<f64>>)>,
) -> BTreeMap<String, [f64; 4]> {
    let first_cycle = cycles
        .and_then(|(h, rows)| {
            let k = h.iter().position(|c| c == "accumulated_strain")?;
            rows.first()?.get(k).copied()
        })
        .unwrap_or(f64::NAN);
    let mut out = BTreeMap::new();
    if let Some(Value::Object(m)) = summary.get("relaxation") {
        for (key, r) in m {
            if r.get("resolved").and_then(Value::as_bool) != Some(true) {
                continue;
            }
            let x0 = r.pointer("/strain_range/0").and_then(Value::as_f64).unwrap_or(first_cycle);
            out.insert(
                key.clone(),
                [number(r.get("a0")), number(r.get("a_inf")), number(r.get("kappa_inv")), x0],
            );
        }
    }
    out
}

/// Per-cycle values of `key` of a finished point against the accumulated strain: φ, Z and S2
/// from `cycles.csv`, θ as the per-cycle mean of `timeseries.csv` (as the summary fits them).
fn per_cycle_series(p: &FigurePoint, key: &str) -> Result<(Vec<f64>, Vec<f64>)> {
    let (header, rows) = read_csv(&p.dir.join("cycles.csv"))?;
    let column = |h: &[String], rows: &[Vec<f64>], name: &str| -> Result<Vec<f64>> {
        let k = h
            .iter()
            .position(|c| c == name)
            .with_context(|| format!("{}: no column {name}", p.dir.display()))?;
        Ok(rows.iter().map(|r| r.get(k).copied().unwrap_or(f64::NAN)).collect())
    };
    let x = column(&header, &rows, "accumulated_strain")?;
    let y = if key == "mean_angle_deg" {
        let (h, ts) = read_csv(&p.dir.join("timeseries.csv"))?;
        per_cycle_means(&column(&h, &ts, key)?, p.samples_per_cycle)
    } else {
        column(&header, &rows, key)?
    };
    let n = x.len().min(y.len());
    Ok((x[..n].to_vec(), y[..n].to_vec()))
}

/// A fitted steady-shear law from `steady_curves.fits.json`: (c, a, n) of c ∓ a J^{…}.
fn steady_law(fits: &Value, key: &str) -> Option<[f64; 3]> {
    let f = fits.get(key)?;
    let p = |k: &str| f.get(k)?.get(0)?.as_f64();
    Some([p("c")?, p("a")?, p("n")?])
}

/// The law at J: c − a J^{1/n} (φ, Z: `decreasing`) or c + a J^n (μ).
fn law_at([c, a, n]: [f64; 3], decreasing: bool, j: f64) -> f64 {
    if decreasing { c - a * j.powf(1.0 / n) } else { c + a * j.powf(n) }
}

/// `count` + 1 log-spaced values from lo to hi.
fn log_space(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    (0..=count).map(|k| lo * (hi / lo).powf(k as f64 / count as f64)).collect()
}

/// The J range the steady-shear laws are drawn over (that of the curves, 10⁻³ … 1).
fn steady_j_range() -> Vec<f64> {
    log_space(1e-3, 1.0, 60)
}

/// Runs grouped by a key (e.g. the bits of the nominal J' or of the abscissa), each group
/// averaged over its seeds ([`mean_of_runs`]), in key order.
fn average_groups(runs: impl IntoIterator<Item = (u64, (f64, f64, f64))>) -> Vec<(f64, f64, f64)> {
    let mut groups: BTreeMap<u64, Vec<(f64, f64, f64)>> = BTreeMap::new();
    for (key, run) in runs {
        groups.entry(key).or_default().push(run);
    }
    groups.values().map(|runs| mean_of_runs(runs)).collect()
}

/// The mean of seeds' (x, y, error): error √(Σe²)/n, or the standard error of the ys if that is
/// larger (or the runs have none).
fn mean_of_runs(runs: &[(f64, f64, f64)]) -> (f64, f64, f64) {
    let n = runs.len() as f64;
    let x = runs.iter().map(|r| r.0).sum::<f64>() / n;
    let y = runs.iter().map(|r| r.1).sum::<f64>() / n;
    let propagated = runs.iter().map(|r| r.2 * r.2).sum::<f64>().sqrt() / n;
    let spread = if runs.len() > 1 {
        (runs.iter().map(|r| (r.1 - y).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
    } else {
        f64::NAN
    };
    let e = match (propagated.is_finite(), spread.is_finite()) {
        (true, true) => propagated.max(spread),
        (true, false) => propagated,
        (false, _) => spread,
    };
    (x, y, e)
}

/// How far a pre-sheared run's S2 relaxed towards the non-directional state.
enum Extent {
    /// A resolved exponential whose plateau lies more than half of the way: κ⁻¹ and its error.
    Complete(f64, f64),
    /// The run ended less than half of the way (by its steady S2): κ⁻¹ is above L/ln 2.
    LessThanHalf,
    /// More than half of the way by the data, but no resolved exponential (or no data).
    Unresolved,
}

/// The non-directional S2 of point `p`'s scene: the mean steady S2 of the random preparations
/// at the same μp, γ0 and J' among `all`; failing that, of those at the same γ0 and J' with any
/// μp (a random packing between walls is not isotropic: S2 ≈ 0.4–0.5 at N = 200, and it depends
/// on μp only weakly); failing that, 0 (isotropy).
fn non_directional_s2(p: &FigurePoint, all: &[FigurePoint]) -> f64 {
    let mean_of = |same_friction: bool| {
        let values: Vec<f64> = all
            .iter()
            .filter(|q| {
                !q.presheared
                    && (!same_friction || q.friction == p.friction)
                    && q.strain_amplitude == p.strain_amplitude
                    && q.nominal_viscous_number == p.nominal_viscous_number
            })
            .filter_map(|q| q.steady.get("nematic_order").map(|v| v.0))
            .collect();
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    };
    mean_of(true).or_else(|| mean_of(false)).unwrap_or(0.0)
}

/// [`Extent`] of `p`: "more than half of the way" means the value (the fitted plateau A∞, or
/// the steady S2 at the end) is closer to the non-directional S2 than to the start.
fn relaxation_extent(p: &FigurePoint, all: &[FigurePoint]) -> Extent {
    let nd = non_directional_s2(p, all);
    let past_half = |value: f64| value - nd < p.s2_start - value;
    let end = p.steady.get("nematic_order").map_or(f64::NAN, |v| v.0);
    match (p.kappa_inv_s2, p.s2_plateau) {
        (Some((k, e)), Some(a_inf)) if past_half(a_inf) => Extent::Complete(k, e),
        _ if end.is_finite() && p.s2_start.is_finite() && !past_half(end) => Extent::LessThanHalf,
        _ => Extent::Unresolved,
    }
}

/// What `draw` did: the output files and the fits it printed.
#[derive(Clone, Debug, Default)]
pub struct FigureReport {
    /// PNG, SVG and CSV written.
    pub files: Vec<PathBuf>,
    /// Points drawn.
    pub points: usize,
    /// One line per fit.
    pub fits: Vec<String>,
}

/// The largest β [`fit_power_law`] tries.
const POWER_LAW_MAX_BETA: f64 = 10.01;

/// κ⁻¹/κ⁻¹_ref = a x^−β + 1 by weighted least squares over β (a in closed form for each β);
/// the error of β from Δχ² = 1, scaled by √(χ²/dof) when that exceeds 1. None with < 3 points.
pub fn fit_power_law(x: &[f64], y: &[f64], e: &[f64]) -> Option<(f64, f64, f64)> {
    if x.len() < 3 {
        return None;
    }
    let w: Vec<f64> = e.iter().map(|e| 1.0 / e.max(1e-6).powi(2)).collect();
    let chi2 = |beta: f64| {
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..x.len() {
            let g = x[k].powf(-beta);
            num += w[k] * (y[k] - 1.0) * g;
            den += w[k] * g * g;
        }
        let a = if den > 0.0 { num / den } else { 0.0 };
        let c: f64 = (0..x.len()).map(|k| w[k] * (y[k] - 1.0 - a * x[k].powf(-beta)).powi(2)).sum();
        (c, a)
    };
    // χ² on a grid of β (once per β), its minimum, and the Δχ² interval around it.
    let grid: Vec<(f64, (f64, f64))> = (0..=2000)
        .map(|k| 0.01 + k as f64 * (POWER_LAW_MAX_BETA - 0.01) / 2000.0)
        .map(|b| (b, chi2(b)))
        .collect();
    let &(best, (c_min, a)) = grid.iter().min_by(|p, q| p.1.0.total_cmp(&q.1.0))?;
    let dof = (x.len() - 2).max(1) as f64;
    let scale = (c_min / dof).max(1.0);
    let mut inside = grid.iter().filter(|g| g.1.0 <= c_min + scale).map(|g| g.0);
    let first = inside.next()?;
    let err = 0.5 * (inside.next_back().unwrap_or(first) - first);
    Some((a, best, err))
}

/// One series per (γ0, preparation) of `mine` on `panel`: a colour per γ0, open symbols for
/// pre-sheared, full for random; `rows` turns a group's points into (x, y, error). The rows go
/// to the CSV (after `prefix`) and into the report's count.
fn amplitude_series(
    panel: &mut Panel,
    mine: &[&FigurePoint],
    rows: impl Fn(&[&FigurePoint]) -> Vec<(f64, f64, f64)>,
    prefix: &str,
    csv: &mut String,
    report: &mut FigureReport,
) {
    let mut amplitudes: Vec<f64> = mine.iter().map(|p| p.strain_amplitude).collect();
    amplitudes.sort_by(f64::total_cmp);
    amplitudes.dedup();
    for (ci, g0) in amplitudes.iter().enumerate() {
        for pre in [true, false] {
            let group: Vec<&FigurePoint> = mine
                .iter()
                .copied()
                .filter(|p| p.strain_amplitude == *g0 && p.presheared == pre)
                .collect();
            let mut pts = rows(&group);
            if pts.is_empty() {
                continue;
            }
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let series = format!("γ0 = {g0} ({})", if pre { "pre-sheared" } else { "random" });
            for (x, y, e) in &pts {
                let _ = writeln!(csv, "{prefix},\"{series}\",{x},{y},{e}");
            }
            report.points += pts.len();
            panel.series.push(Series {
                label: series,
                x: pts.iter().map(|p| p.0).collect(),
                y: pts.iter().map(|p| p.1).collect(),
                y_err: pts.iter().map(|p| p.2).collect(),
                colour: PALETTE[ci % PALETTE.len()],
                markers: true,
                open: pre,
                ..Default::default()
            });
        }
    }
}

/// Draw figure `name` from the sweeps in `dirs` into `out` (PNG; SVG and CSV beside it).
pub fn draw(
    name: FigureName,
    dirs: &[PathBuf],
    out: &Path,
    steady: Option<&Path>,
) -> Result<FigureReport> {
    let points = load(dirs)?;
    let fits: Option<Value> = match steady {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| UsageError(format!("--steady {}: {e}", path.display())))?;
            // Python's json writes NaN for undetermined errors.
            Some(
                serde_json::from_str(&text.replace("NaN", "null"))
                    .with_context(|| format!("parsing {}", path.display()))?,
            )
        }
        None => None,
    };
    let mut csv = String::from("figure,panel,series,x,y,y_err\n");
    let mut report = FigureReport { points: 0, ..Default::default() };
    let mut panels = Vec::new();
    // The CLI's name of the figure (`kappa-friction`), as the user typed it.
    let fig = clap::ValueEnum::to_possible_value(&name)
        .map(|v| v.get_name().to_string())
        .unwrap_or_else(|| format!("{name:?}"));
    match name {
        FigureName::Phi
        | FigureName::Contacts
        | FigureName::NematicOrder
        | FigureName::ComplexFriction => {
            let (key, label, law) = match name {
                FigureName::Phi => ("packing_fraction", "φ", Some(("phi", true))),
                FigureName::Contacts => ("contact_number", "Z", Some(("Z", true))),
                FigureName::NematicOrder => ("nematic_order", "S2", None),
                _ => ("stress_ratio", "|μ*|", Some(("mu_sym", false))),
            };
            for (tag, mu) in [("(a) frictional, μp = 0.4", 0.4), ("(b) frictionless, μp = 0", 0.0)]
            {
                let mut panel = Panel {
                    title: tag.to_string(),
                    x_label: "J'".into(),
                    y_label: label.into(),
                    log_x: true,
                    legend_upper_right: name != FigureName::ComplexFriction,
                    ..Default::default()
                };
                let mine: Vec<&FigurePoint> =
                    points.iter().filter(|p| (p.friction - mu).abs() < 1e-9).collect();
                // Seeds of the same point are averaged: x the mean measured J', y the mean,
                // its error from the runs' errors (or their spread if larger).
                let average_seeds = |group: &[&FigurePoint]| {
                    average_groups(group.iter().filter_map(|p| {
                        let (j, &(v, e)) = (p.steady.get("viscous_number")?, p.steady.get(key)?);
                        Some((p.nominal_viscous_number.to_bits(), (j.0, v, e)))
                    }))
                };
                let prefix = format!("{fig},{mu}");
                amplitude_series(&mut panel, &mine, average_seeds, &prefix, &mut csv, &mut report);
                if let (Some(fits), Some((law_key, minus))) = (&fits, law) {
                    let key = format!("{law_key}, μp = {}", if mu > 0.0 { "0.4" } else { "0" });
                    if let Some(law) = steady_law(fits, &key) {
                        let xs = steady_j_range();
                        let ys = xs.iter().map(|&j| law_at(law, minus, j)).collect();
                        panel.series.push(Series {
                            label: "steady shear (this model's fit)".into(),
                            x: xs,
                            y: ys,
                            colour: (150, 150, 150),
                            ..Default::default()
                        });
                    }
                }
                panels.push(panel);
            }
        }
        FigureName::Viscosity => {
            // (a, b) |η*| against φ, (c, d) against Z; the steady-shear curve is the fitted
            // laws taken together, η = μ(J)/J against φ(J) or Z(J), for 10⁻³ ≤ J ≤ 1.
            for (xkey, xlabel, law_x) in
                [("packing_fraction", "φ", "phi"), ("contact_number", "Z", "Z")]
            {
                for (tag, mu) in [("frictional, μp = 0.4", 0.4), ("frictionless, μp = 0", 0.0)] {
                    let mut panel = Panel {
                        title: format!("|η*|/η_f against {xlabel}, {tag}"),
                        x_label: xlabel.into(),
                        y_label: "|η*|/η_f".into(),
                        log_y: true,
                        legend_upper_right: false,
                        ..Default::default()
                    };
                    let mine: Vec<&FigurePoint> =
                        points.iter().filter(|p| (p.friction - mu).abs() < 1e-9).collect();
                    let every_run = |group: &[&FigurePoint]| {
                        group
                            .iter()
                            .filter_map(|p| {
                                let (eta, err) = *p.steady.get("viscosity")?;
                                Some((p.steady.get(xkey)?.0, eta, err))
                            })
                            .collect()
                    };
                    let prefix = format!("{fig},{xlabel} {mu}");
                    amplitude_series(&mut panel, &mine, every_run, &prefix, &mut csv, &mut report);
                    if let Some(fits) = &fits {
                        let m = if mu > 0.0 { "0.4" } else { "0" };
                        if let (Some(law_x), Some(law_mu)) = (
                            steady_law(fits, &format!("{law_x}, μp = {m}")),
                            steady_law(fits, &format!("mu_sym, μp = {m}")),
                        ) {
                            // Steady shear: η/η_f = σ_xy/(η_f γ̇) = μ P/(η_f γ̇) = μ(J)/J.
                            let js = steady_j_range();
                            panel.series.push(Series {
                                label: "steady shear (this model's fits)".into(),
                                x: js.iter().map(|&j| law_at(law_x, true, j)).collect(),
                                y: js.iter().map(|&j| law_at(law_mu, false, j) / j).collect(),
                                colour: (150, 150, 150),
                                ..Default::default()
                            });
                        }
                    }
                    panels.push(panel);
                }
            }
        }
        FigureName::KappaFriction | FigureName::KappaAmplitude => {
            let friction_axis = name == FigureName::KappaFriction;
            let mut panel = Panel {
                title: if friction_axis {
                    "κ⁻¹(S2), pre-sheared, normalised at the largest μp".into()
                } else {
                    "κ⁻¹(S2), pre-sheared, μp = 0, normalised at the largest γ0".into()
                },
                x_label: if friction_axis { "μp".into() } else { "γ0".into() },
                y_label: "κ⁻¹ / κ⁻¹(ref)".into(),
                log_x: true,
                log_y: true,
                // Lower bounds sit high at small μp, the normalised points low at large μp.
                legend_upper_right: false,
                ..Default::default()
            };
            let chosen: Vec<&FigurePoint> = points
                .iter()
                .filter(|p| p.presheared && (friction_axis || p.friction == 0.0))
                .collect();
            let abscissa = |p: &FigurePoint| {
                if friction_axis { p.friction } else { p.strain_amplitude }
            };
            let mut js: Vec<f64> = chosen.iter().map(|p| p.nominal_viscous_number).collect();
            js.sort_by(f64::total_cmp);
            js.dedup();
            for (ci, j) in js.iter().enumerate() {
                let mut complete = Vec::new();
                let mut bounds: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
                let mut unresolved = 0;
                for p in chosen.iter().filter(|p| p.nominal_viscous_number == *j) {
                    let x = abscissa(p);
                    if x <= 0.0 {
                        continue;
                    }
                    match relaxation_extent(p, &points) {
                        Extent::Complete(k, e) => complete.push((x.to_bits(), (x, k, e))),
                        Extent::LessThanHalf => {
                            // Each run's bound holds alone: the strongest (longest run) is drawn.
                            let bound = p.run_strain / std::f64::consts::LN_2;
                            let entry = bounds.entry(x.to_bits()).or_insert((x, bound));
                            entry.1 = entry.1.max(bound);
                        }
                        Extent::Unresolved => unresolved += 1,
                    }
                }
                // Seeds at the same abscissa are averaged.
                let mut pts = average_groups(complete);
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                for p in &pts {
                    bounds.remove(&p.0.to_bits());
                }
                let series = format!("J' = {j}");
                let Some(reference) = pts.last().map(|p| p.1) else {
                    report.fits.push(format!(
                        "J' = {j}: no relaxation to the non-directional state to normalise by \
                         ({} lower bounds, {unresolved} unresolved): not drawn",
                        bounds.len()
                    ));
                    continue;
                };
                let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
                let y: Vec<f64> = pts.iter().map(|p| p.1 / reference).collect();
                let e: Vec<f64> = pts.iter().map(|p| p.2 / reference).collect();
                for k in 0..x.len() {
                    let _ = writeln!(csv, "{fig},,\"{series}\",{},{},{}", x[k], y[k], e[k]);
                }
                report.points += x.len();
                let fit = fit_power_law(&x, &y, &e);
                if let Some((a, beta, _)) = fit
                    && (a <= 0.0 || beta >= POWER_LAW_MAX_BETA - 0.01)
                {
                    // A growing κ⁻¹ needs a > 0; β at the end of its range is no minimum.
                    report.fits.push(format!(
                        "J' = {j}: the points do not follow a x^−β + 1 (a = {a:.3}, β = {beta:.2}): \
                         no fit drawn"
                    ));
                }
                if let Some((a, beta, err)) =
                    fit.filter(|&(a, beta, _)| a > 0.0 && beta < POWER_LAW_MAX_BETA - 0.01)
                {
                    let what = if friction_axis { "μp" } else { "γ0" };
                    report.fits.push(format!(
                        "J' = {j}: κ⁻¹/κ⁻¹(ref) = {a:.3} {what}^−β + 1, β = {beta:.2} ± {err:.2} ({} points)",
                        x.len()
                    ));
                    let xs = log_space(x[0], x[x.len() - 1], 40);
                    let ys = xs.iter().map(|v| a * v.powf(-beta) + 1.0).collect();
                    panel.series.push(Series {
                        label: format!("fit, β = {beta:.2} ± {err:.2}"),
                        x: xs,
                        y: ys,
                        colour: PALETTE[ci % PALETTE.len()],
                        ..Default::default()
                    });
                }
                if !bounds.is_empty() {
                    let label = format!("{series}: lower bound (less than half relaxed)");
                    let (bx, by): (Vec<f64>, Vec<f64>) =
                        bounds.values().map(|&(x, b)| (x, b / reference)).unzip();
                    for (x, y) in bx.iter().zip(&by) {
                        let _ = writeln!(csv, "{fig},,\"{label}\",{x},{y},");
                    }
                    report.points += bx.len();
                    panel.series.push(Series {
                        label,
                        x: bx,
                        y: by,
                        colour: PALETTE[ci % PALETTE.len()],
                        lower_bound: true,
                        ..Default::default()
                    });
                }
                if unresolved > 0 {
                    report.fits.push(format!(
                        "J' = {j}: {unresolved} run(s) relaxed more than half of the way without \
                         a resolved exponential: not drawn"
                    ));
                }
                panel.series.push(Series {
                    label: series,
                    x,
                    y,
                    y_err: e,
                    colour: PALETTE[ci % PALETTE.len()],
                    markers: true,
                    open: true,
                    ..Default::default()
                });
            }
            panels.push(panel);
        }
        FigureName::Evolution => {
            let quantities = [
                ("mean_angle_deg", "θ_e·ŷ (°)"),
                ("nematic_order", "S2"),
                ("packing_fraction", "φ"),
                ("contact_number", "Z"),
            ];
            // A column only for the frictions the sweeps have.
            let columns: Vec<(&str, bool)> =
                [("frictional", true), ("frictionless, μp = 0", false)]
                    .into_iter()
                    .filter(|(_, frictional)| {
                        points.iter().any(|p| (p.friction > 0.0) == *frictional)
                    })
                    .collect();
            for (key, label) in quantities {
                for &(tag, frictional) in &columns {
                    let mut panel = Panel {
                        title: format!("{label}, {tag}"),
                        x_label: "γ_acc".into(),
                        y_label: label.into(),
                        legend_upper_right: true,
                        ..Default::default()
                    };
                    let mine: Vec<&FigurePoint> =
                        points.iter().filter(|p| (p.friction > 0.0) == frictional).collect();
                    // One colour per (μp, γ0, J'); seeds share it and only the first is labelled.
                    let group = |p: &FigurePoint| {
                        (
                            p.friction.to_bits(),
                            p.strain_amplitude.to_bits(),
                            p.nominal_viscous_number.to_bits(),
                        )
                    };
                    let mut groups: Vec<_> = mine.iter().map(|p| group(p)).collect();
                    groups.sort();
                    groups.dedup();
                    let mut labelled = std::collections::BTreeSet::new();
                    let mut fit_labelled = false;
                    for p in &mine {
                        let (x, y) = per_cycle_series(p, key)?;
                        let ci = groups.iter().position(|g| *g == group(p)).unwrap_or(0);
                        let prep = if p.presheared { "pre-sheared" } else { "random" };
                        let series = format!(
                            "μp = {}, γ0 = {}, J' = {} ({prep})",
                            p.friction, p.strain_amplitude, p.nominal_viscous_number
                        );
                        for (a, b) in x.iter().zip(&y) {
                            let _ =
                                writeln!(csv, "{fig},\"{}\",\"{series}\",{a},{b},", panel.title);
                        }
                        report.points += x.len();
                        if let Some(&[a0, a_inf, kappa_inv, x0]) = p.fits.get(key) {
                            let x1 = x.last().copied().unwrap_or(x0);
                            let xs: Vec<f64> =
                                (0..=100).map(|m| x0 + (x1 - x0) * m as f64 / 100.0).collect();
                            let ys = xs
                                .iter()
                                .map(|g| a_inf + (a0 - a_inf) * (-(g - x0) / kappa_inv).exp())
                                .collect();
                            panel.series.push(Series {
                                label: if fit_labelled {
                                    String::new()
                                } else {
                                    "exponential fit".into()
                                },
                                x: xs,
                                y: ys,
                                colour: (0, 0, 0),
                                ..Default::default()
                            });
                            fit_labelled = true;
                        }
                        let label = if labelled.insert((group(p), p.presheared)) {
                            series
                        } else {
                            String::new()
                        };
                        // Drawn under the fits: insert before them.
                        panel.series.insert(
                            0,
                            Series {
                                label,
                                x,
                                y,
                                colour: PALETTE[ci % PALETTE.len()],
                                markers: true,
                                open: p.presheared,
                                ..Default::default()
                            },
                        );
                    }
                    panels.push(panel);
                }
            }
        }
    }
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let grid = match panels.len() {
        4 => (2, 2),
        8 => (4, 2),
        n => (1, n),
    };
    let size = (700 * grid.1 as u32, 560 * grid.0 as u32);
    plot_png(out, size, &panels, grid)?;
    let svg = out.with_extension("svg");
    plot_svg(&svg, size, &panels, grid)?;
    let csv_path = out.with_extension("csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    report.files = vec![out.to_path_buf(), svg, csv_path];
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_power_law_fit_recovers_its_exponent() {
        let x = [0.02, 0.05, 0.1, 0.2, 0.4, 1.0, 2.0];
        let y: Vec<f64> = x.iter().map(|v: &f64| 0.4 * v.powf(-3.0) + 1.0).collect();
        let e: Vec<f64> = y.iter().map(|v| 0.02 * v).collect();
        let (a, beta, err) = fit_power_law(&x, &y, &e).unwrap();
        assert!((beta - 3.0).abs() < 0.01, "β = {beta}");
        assert!((a - 0.4).abs() < 0.01, "a = {a}");
        assert!(err > 0.0 && err < 0.1, "error {err}");
    }

    fn point(presheared: bool, start: f64, end: f64, fit: Option<(f64, f64)>) -> FigurePoint {
        FigurePoint {
            friction: 0.4,
            strain_amplitude: 0.1,
            nominal_viscous_number: 0.1,
            presheared,
            steady: [("nematic_order".to_string(), (end, 0.001))].into_iter().collect(),
            kappa_inv_s2: fit.map(|(k, _)| (k, 0.1 * k)),
            s2_plateau: fit.map(|(_, a_inf)| a_inf),
            s2_start: start,
            run_strain: 40.0,
            dir: PathBuf::new(),
            samples_per_cycle: 60,
            fits: BTreeMap::new(),
        }
    }

    /// κ⁻¹ of Fig. 2 is the relaxation towards the non-directional state: a resolved fit
    /// counts only past half of the way, a run short of half is a lower bound, and the
    /// non-directional S2 is the random preparation's when the sweep has one.
    #[test]
    fn relaxations_count_only_past_half_of_the_way_to_the_non_directional_state() {
        // The paper-lite-fig2 cases: μp = 0.05 relaxes 0.92 → 0.87 (an ordered plateau), μp =
        // 0.4 relaxes 0.82 → 0.05.
        let arrested = point(true, 0.92, 0.871, Some((9.7, 0.869)));
        let relaxed = point(true, 0.82, 0.06, Some((30.0, 0.054)));
        let all = vec![arrested.clone(), relaxed.clone()];
        assert!(matches!(relaxation_extent(&arrested, &all), Extent::LessThanHalf));
        assert!(matches!(relaxation_extent(&relaxed, &all), Extent::Complete(k, _) if k == 30.0));
        // A run that fell past half without a resolved fit is neither a point nor a bound.
        let fell = point(true, 0.6, 0.12, None);
        assert!(matches!(relaxation_extent(&fell, &all), Extent::Unresolved));
        // With a random preparation at S2 = 0.85 in the sweep, 0.92 → 0.869 is past half.
        let random = point(false, 0.85, 0.85, None);
        let with_random = vec![arrested.clone(), random];
        assert!(matches!(relaxation_extent(&arrested, &with_random), Extent::Complete(..)));
        // A random preparation at another μp of the same γ0 and J' stands in for one at this μp.
        let mut other = point(false, 0.85, 0.85, None);
        other.friction = 0.0;
        assert_eq!(non_directional_s2(&arrested, &[arrested.clone(), other.clone()]), 0.85);
        let mut own = point(false, 0.5, 0.5, None);
        own.friction = 0.4;
        assert_eq!(non_directional_s2(&arrested, &[other, own]), 0.5, "the same μp first");
    }
}
