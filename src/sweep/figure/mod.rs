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
//!   (`kappa::non_directional_s2`), else 0 — than to the start). A run that covered less than
//!   half of the way (an arrested plateau, a drift, no change) is drawn as a lower bound: had S2
//!   relaxed exponentially towards the non-directional state, covering less than half in a
//!   strain L means κ⁻¹ > L/ln 2.
//! - `kappa-amplitude`: the same against γ0 at μp = 0, normalised at the largest γ0 (SI).
//! - `evolution`: θ_{e·ŷ}, S2, φ and Z per cycle against the accumulated strain (Fig. 1 and the
//!   SI evolutions), frictional runs left, frictionless right (one column if the sweeps have
//!   one kind), with the fitted relaxations (black) where resolved.
//! - `forward-backward`: τ/P and γ̇/γ̇0 of pre-sheared runs over a few periods after φ has
//!   relaxed (Fig. 4); `asymmetry`: the per-period forward/backward difference of the mean |τ|
//!   against γ_acc, pre-sheared and random (SI) — [`forward_backward`].
//! - `protocol`: φ, S2, Z and |μ*| against J' of the frictionless runs at γ0 ≤ 0.1, pre-sheared
//!   and random side by side, with the steady-shear laws (SI "Protocol").

mod evolution;
mod forward_backward;
mod kappa;

use super::{Manifest, PointState};
use crate::io::plot::{PALETTE, Panel, Series, plot_png, plot_svg};
use crate::io::table::read_csv;
use crate::scene::preset::PreparationKind;
use crate::scene::{Preset, UsageError};
use anyhow::{Context, Result};
pub use kappa::fit_power_law;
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
    /// τ/P and γ̇/γ̇0 over a few periods of pre-sheared runs (Fig. 4).
    ForwardBackward,
    /// The forward/backward asymmetry of the mean |τ| per period against γ_acc (SI).
    Asymmetry,
    /// φ, S2, Z, |μ*| of frictionless pre-sheared and random runs at low γ0 against J' (SI).
    Protocol,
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
    /// The run's reading of the shear stress τ from σ_xy and σ_yx.
    pub shear_stress: crate::measure::instant::ShearStress,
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
            let s2_start = first_row(cycles.as_ref(), "nematic_order");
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
                shear_stress: preset.measure.shear_stress,
                dir: pdir,
            });
        }
    }
    Ok(out)
}

/// Column `name` of the first row of a table read by [`read_csv`] (NaN if absent).
fn first_row(table: Option<&(Vec<String>, Vec<Vec<f64>>)>, name: &str) -> f64 {
    table
        .and_then(|(h, rows)| rows.first()?.get(h.iter().position(|c| c == name)?).copied())
        .unwrap_or(f64::NAN)
}

/// The resolved relaxations of a summary, by quantity: (A0, A∞, κ⁻¹, the fit's first strain;
/// summaries before `strain_range` was written start at the first cycle).
fn resolved_fits(
    summary: &Value,
    cycles: Option<&(Vec<String>, Vec<Vec<f64>>)>,
) -> BTreeMap<String, [f64; 4]> {
    let first_cycle = first_row(cycles, "accumulated_strain");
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

/// A named column of a table read with [`read_csv`] (from `path`, for the error).
pub(super) fn table_column(
    path: &Path,
    header: &[String],
    rows: &[Vec<f64>],
    name: &str,
) -> Result<Vec<f64>> {
    let k = header
        .iter()
        .position(|c| c == name)
        .with_context(|| format!("{}: no column {name}", path.display()))?;
    Ok(rows.iter().map(|r| r.get(k).copied().unwrap_or(f64::NAN)).collect())
}

/// The per-friction columns of the time-series figures, (title, frictional?), for the friction
/// kinds present among `points`: frictional left, frictionless right.
pub(super) fn friction_columns(points: &[FigurePoint]) -> Vec<(&'static str, bool)> {
    [("frictional", true), ("frictionless, μp = 0", false)]
        .into_iter()
        .filter(|(_, frictional)| points.iter().any(|p| (p.friction > 0.0) == *frictional))
        .collect()
}

/// The legend label of one run in the time-series figures.
pub(super) fn run_label(p: &FigurePoint) -> String {
    let prep = if p.presheared { "pre-sheared" } else { "random" };
    format!(
        "μp = {}, γ0 = {}, J' = {} ({prep})",
        p.friction, p.strain_amplitude, p.nominal_viscous_number
    )
}

/// The `protocol` figure's frictionless points have γ0 at most this ("low oscillatory
/// strains").
pub const PROTOCOL_MAX_AMPLITUDE: f64 = 0.1;

/// Summary key, axis label and steady-shear law (fit key, whether it is c − a J^{1/n}) of the
/// quantities drawn against J'.
type JPrimeQuantity = (&'static str, &'static str, Option<(&'static str, bool)>);

fn j_prime_quantity(name: FigureName) -> JPrimeQuantity {
    match name {
        FigureName::Phi => ("packing_fraction", "φ", Some(("phi", true))),
        FigureName::Contacts => ("contact_number", "Z", Some(("Z", true))),
        FigureName::NematicOrder => ("nematic_order", "S2", None),
        _ => ("stress_ratio", "|μ*|", Some(("mu_sym", false))),
    }
}

/// One panel of a quantity against the measured J' for the points `mine` (all of friction
/// `mu`), one series per (γ0, preparation), with this model's steady-shear law in grey.
#[allow(clippy::too_many_arguments)]
fn j_prime_panel(
    mine: &[&FigurePoint],
    (key, label, law): JPrimeQuantity,
    mu: f64,
    panel_tag: &str,
    fig: &str,
    fits: Option<&Value>,
    csv: &mut String,
    report: &mut FigureReport,
) -> Panel {
    let mut panel =
        Panel { x_label: "J'".into(), y_label: label.into(), log_x: true, ..Default::default() };
    // Seeds of the same point are averaged: x the mean measured J', y the mean, its error
    // from the runs' errors (or their spread if larger).
    let average_seeds = |group: &[&FigurePoint]| {
        average_groups(group.iter().filter_map(|p| {
            let (j, &(v, e)) = (p.steady.get("viscous_number")?, p.steady.get(key)?);
            Some((p.nominal_viscous_number.to_bits(), (j.0, v, e)))
        }))
    };
    let prefix = format!("{fig},{panel_tag}");
    amplitude_series(&mut panel, mine, average_seeds, &prefix, csv, report);
    if let (Some(fits), Some((law_key, minus))) = (fits, law) {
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
    panel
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
            let quantity = j_prime_quantity(name);
            for (tag, mu) in [("(a) frictional, μp = 0.4", 0.4), ("(b) frictionless, μp = 0", 0.0)]
            {
                let mine: Vec<&FigurePoint> =
                    points.iter().filter(|p| (p.friction - mu).abs() < 1e-9).collect();
                let panel_tag = mu.to_string();
                let mut panel = j_prime_panel(
                    &mine,
                    quantity,
                    mu,
                    &panel_tag,
                    &fig,
                    fits.as_ref(),
                    &mut csv,
                    &mut report,
                );
                panel.title = tag.to_string();
                panel.legend_upper_right = name != FigureName::ComplexFriction;
                panels.push(panel);
            }
        }
        FigureName::Protocol => {
            // The frictionless preparations at low γ0 side by side (SI "Protocol").
            let mine: Vec<&FigurePoint> = points
                .iter()
                .filter(|p| p.friction == 0.0 && p.strain_amplitude <= PROTOCOL_MAX_AMPLITUDE)
                .collect();
            for (letter, q) in [
                ("(a)", FigureName::Phi),
                ("(b)", FigureName::NematicOrder),
                ("(c)", FigureName::Contacts),
                ("(d)", FigureName::ComplexFriction),
            ] {
                let quantity = j_prime_quantity(q);
                // The CSV's panel column names the quantity (all four panels are μp = 0).
                let mut panel = j_prime_panel(
                    &mine,
                    quantity,
                    0.0,
                    quantity.0,
                    &fig,
                    fits.as_ref(),
                    &mut csv,
                    &mut report,
                );
                panel.title =
                    format!("{letter} {}, frictionless, γ0 ≤ {PROTOCOL_MAX_AMPLITUDE}", quantity.1);
                panel.legend_upper_right = q != FigureName::ComplexFriction;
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
            panels.push(kappa::panel(name, &points, &fig, &mut csv, &mut report));
        }
        FigureName::Evolution => {
            panels.extend(evolution::panels(&points, &fig, &mut csv, &mut report)?);
        }
        FigureName::ForwardBackward => {
            panels.extend(forward_backward::stress_panels(&points, &fig, &mut csv, &mut report)?);
        }
        FigureName::Asymmetry => {
            panels.extend(forward_backward::asymmetry_panels(
                &points,
                &fig,
                &mut csv,
                &mut report,
            )?);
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
