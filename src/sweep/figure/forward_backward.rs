//! The forward/backward figures (the paper's Fig. 4 and the SI figures of the asymmetry):
//!
//! - `forward-backward` (Fig. 4): the shear stress τ/P of pre-sheared runs (random ones if the
//!   sweeps have none; one run — the first seed — per scene) over a few periods once φ has
//!   relaxed (from the first period whose γ_acc reaches [`AFTER_PHI_KAPPAS`] times the run's
//!   fitted κ⁻¹ of φ, or [`DEFAULT_START`] if φ's relaxation was not resolved; the last periods
//!   of a shorter run), with |τ|/P beside it, and below them γ̇/γ̇0 of the same samples.
//!   "Forward" is shearing along the initial mean orientation (measure::asymmetry); the panels'
//!   titles say which sign of γ̇ that is.
//! - `asymmetry` (SI): per period, (⟨|τ|⟩_F − ⟨|τ|⟩_B)/mean — the normalised difference of the
//!   mean |τ| over the forward and the backward half (the run's `halfcycles.csv`) — against
//!   γ_acc, pre-sheared open, random full. The paper plots its absolute value; the signed value
//!   is drawn here because its sign tells a memory of the preparation (one sign, decaying) from
//!   noise (both signs), which the absolute value hides.
//!
//! Frictional runs left, frictionless right (one column if the sweeps have one kind).

use super::{FigurePoint, FigureReport, friction_columns, run_label, table_column};
use crate::io::plot::{PALETTE, Panel, Series};
use crate::io::table::read_csv;
use crate::measure::asymmetry::forward_sign;
use anyhow::Result;
use std::fmt::Write as _;

/// Periods of τ drawn in `forward-backward`.
pub const PERIODS_SHOWN: usize = 3;
/// `forward-backward` starts this many fitted κ⁻¹(φ) after the start (φ has relaxed by e⁻³).
pub const AFTER_PHI_KAPPAS: f64 = 3.0;
/// Its start (in γ_acc) when φ's relaxation was not resolved.
pub const DEFAULT_START: f64 = 2.0;

/// The four (or two) panels of `forward-backward`.
pub(super) fn stress_panels(
    points: &[FigurePoint],
    fig: &str,
    csv: &mut String,
    report: &mut FigureReport,
) -> Result<Vec<Panel>> {
    // Pre-sheared runs (the figure's subject); random ones only if there are none.
    let any_presheared = points.iter().any(|p| p.presheared);
    let presheared: Vec<FigurePoint> =
        points.iter().filter(|p| p.presheared == any_presheared).cloned().collect();
    let cols = friction_columns(&presheared);
    let mut stress_row = Vec::new();
    let mut rate_row = Vec::new();
    for &(tag, frictional) in &cols {
        let mut stress = Panel {
            x_label: "t/T (periods)".into(),
            y_label: "τ/P".into(),
            legend_upper_right: true,
            ..Default::default()
        };
        let mut rate = Panel {
            title: format!("γ̇/γ̇0, {tag}"),
            x_label: "t/T (periods)".into(),
            y_label: "γ̇/γ̇0".into(),
            ..Default::default()
        };
        // One run per scene (μp, γ0, J'): the first seed, as the paper shows one run.
        let mut scenes = std::collections::BTreeSet::new();
        let mine: Vec<&FigurePoint> = presheared
            .iter()
            .filter(|p| (p.friction > 0.0) == frictional)
            .filter(|p| {
                let key = (
                    p.friction.to_bits(),
                    p.strain_amplitude.to_bits(),
                    p.nominal_viscous_number.to_bits(),
                );
                scenes.insert(key)
            })
            .collect();
        // Each run's forward direction follows its own pre-shear angle; the title names it only
        // when all runs of the panel agree, the legend always.
        let mut forward_signs = std::collections::BTreeSet::new();
        for (ci, p) in mine.iter().enumerate() {
            let path = p.dir.join("timeseries.csv");
            let (h, rows) = read_csv(&path)?;
            let time = table_column(&path, &h, &rows, "time")?;
            let gacc = table_column(&path, &h, &rows, "accumulated_strain")?;
            let rate_v = table_column(&path, &h, &rows, "shear_rate")?;
            let xy = table_column(&path, &h, &rows, "sigma_xy")?;
            let yx = table_column(&path, &h, &rows, "sigma_yx")?;
            let theta = table_column(&path, &h, &rows, "mean_angle_deg")?;
            let per = p.samples_per_cycle.max(1);
            let start_strain = p
                .fits
                .get("packing_fraction")
                .map(|f| f[3] + AFTER_PHI_KAPPAS * f[2])
                .unwrap_or(DEFAULT_START);
            // The first whole period (samples are per period from t = 0) past the start, or
            // the last periods of a run too short for that.
            let periods = (gacc.len().saturating_sub(1) / per).max(1);
            let last_start = periods.saturating_sub(PERIODS_SHOWN);
            let first = (0..periods)
                .find(|&c| gacc[c * per] >= start_strain)
                .unwrap_or(last_start)
                .min(last_start);
            let lo = first * per;
            let hi = ((first + PERIODS_SHOWN) * per + 1).min(time.len());
            let period = time[per.min(time.len() - 1)] - time[0];
            let rate0 = rate_v.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let sign = forward_sign(theta.first().copied().unwrap_or(0.0));
            let forward = if sign > 0.0 { ">" } else { "<" };
            forward_signs.insert(forward);
            let (mut tx, mut tau, mut tau_abs, mut g) = (vec![], vec![], vec![], vec![]);
            for k in lo..hi {
                let t = (time[k] - time[lo]) / period;
                let v = p.shear_stress.of(xy[k], yx[k]);
                tx.push(t);
                tau.push(v);
                tau_abs.push(v.abs());
                g.push(rate_v[k] / rate0);
                let _ = writeln!(csv, "{fig},\"τ/P, {tag}\",\"{}\",{t},{v},", run_label(p));
                let _ = writeln!(
                    csv,
                    "{fig},\"γ̇/γ̇0, {tag}\",\"{}\",{t},{},",
                    run_label(p),
                    rate_v[k] / rate0
                );
            }
            report.points += tx.len();
            let colour = PALETTE[ci % PALETTE.len()];
            stress.series.push(Series {
                label: format!("|τ|/P, {}", run_label(p)),
                x: tx.clone(),
                y: tau_abs,
                colour: (colour.0 / 2 + 127, colour.1 / 2 + 127, colour.2 / 2 + 127),
                ..Default::default()
            });
            stress.series.push(Series {
                label: format!(
                    "τ/P, {} (from γ_acc = {:.1}; forward: γ̇ {forward} 0)",
                    run_label(p),
                    gacc[lo]
                ),
                x: tx.clone(),
                y: tau,
                colour,
                markers: true,
                open: true,
                ..Default::default()
            });
            rate.series.push(Series {
                label: String::new(),
                x: tx,
                y: g,
                colour,
                ..Default::default()
            });
        }
        let kind = if any_presheared { "" } else { "random (no pre-sheared run), " };
        let forward_note = match forward_signs.iter().collect::<Vec<_>>().as_slice() {
            [one] => format!(" (forward: γ̇ {one} 0)"),
            [] => String::new(),
            _ => " (forward direction per run: legend)".to_string(),
        };
        stress.title = format!("τ/P, {kind}{tag}{forward_note}");
        stress_row.push(stress);
        rate_row.push(rate);
    }
    stress_row.extend(rate_row);
    Ok(stress_row)
}

/// The two (or one) panels of `asymmetry`.
pub(super) fn asymmetry_panels(
    points: &[FigurePoint],
    fig: &str,
    csv: &mut String,
    report: &mut FigureReport,
) -> Result<Vec<Panel>> {
    let mut panels = Vec::new();
    for (tag, frictional) in friction_columns(points) {
        let mut panel = Panel {
            title: format!("(⟨|τ|⟩_F − ⟨|τ|⟩_B)/mean per period, {tag}"),
            x_label: "γ_acc".into(),
            y_label: "(F − B)/mean".into(),
            legend_upper_right: true,
            ..Default::default()
        };
        let mine: Vec<&FigurePoint> =
            points.iter().filter(|p| (p.friction > 0.0) == frictional).collect();
        let mut x_max = 0.0f64;
        for (ci, p) in mine.iter().enumerate() {
            let path = p.dir.join("halfcycles.csv");
            let (h, rows) = read_csv(&path)?;
            let x = table_column(&path, &h, &rows, "accumulated_strain")?;
            let y = table_column(&path, &h, &rows, "asymmetry")?;
            for (a, b) in x.iter().zip(&y) {
                let _ = writeln!(csv, "{fig},\"{}\",\"{}\",{a},{b},", panel.title, run_label(p));
            }
            report.points += x.len();
            x_max = x.iter().fold(x_max, |m, v| m.max(*v));
            panel.series.push(Series {
                label: run_label(p),
                x,
                y,
                colour: PALETTE[ci % PALETTE.len()],
                markers: true,
                open: p.presheared,
                ..Default::default()
            });
        }
        panel.series.push(Series {
            label: String::new(),
            x: vec![0.0, x_max],
            y: vec![0.0, 0.0],
            colour: (150, 150, 150),
            ..Default::default()
        });
        panels.push(panel);
    }
    Ok(panels)
}
