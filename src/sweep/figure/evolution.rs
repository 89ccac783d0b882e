//! The `evolution` figure (Fig. 1 and the SI evolutions): θ, S2, φ, Z per cycle against the
//! accumulated strain, one column per friction kind, with the resolved fits.

use super::{FigurePoint, FigureReport, friction_columns, run_label, table_column};
use crate::headless::summary::per_cycle_means;
use crate::io::plot::{PALETTE, Panel, Series};
use crate::io::table::read_csv;
use crate::measure::relaxation::{Relaxation, Verdict};
use anyhow::Result;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Tables already read, by path: each run's `cycles.csv` and `timeseries.csv` are read once for
/// all four quantities.
type Tables = HashMap<PathBuf, (Vec<String>, Vec<Vec<f64>>)>;

/// The table at `path`, read on first use.
fn table(tables: &mut Tables, path: PathBuf) -> Result<&(Vec<String>, Vec<Vec<f64>>)> {
    if !tables.contains_key(&path) {
        let t = read_csv(&path)?;
        tables.insert(path.clone(), t);
    }
    Ok(&tables[&path])
}

/// Per-cycle values of `key` of a finished point against the accumulated strain: φ, Z and S2
/// from `cycles.csv`, θ as the per-cycle mean of `timeseries.csv` (as the summary fits them).
fn per_cycle_series(
    p: &FigurePoint,
    key: &str,
    tables: &mut Tables,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let cycles = p.dir.join("cycles.csv");
    let (header, rows) = table(tables, cycles.clone())?;
    let x = table_column(&cycles, header, rows, "accumulated_strain")?;
    let y = if key == "mean_angle_deg" {
        let path = p.dir.join("timeseries.csv");
        let (h, ts) = table(tables, path.clone())?;
        per_cycle_means(&table_column(&path, h, ts, key)?, p.samples_per_cycle)
    } else {
        let (header, rows) = table(tables, cycles.clone())?;
        table_column(&cycles, header, rows, key)?
    };
    let n = x.len().min(y.len());
    Ok((x[..n].to_vec(), y[..n].to_vec()))
}

/// The eight (or four) panels of `evolution` from `points`; rows to `csv`, counts to `report`.
pub(super) fn panels(
    points: &[FigurePoint],
    fig: &str,
    csv: &mut String,
    report: &mut FigureReport,
) -> Result<Vec<Panel>> {
    let mut panels = Vec::new();
    let mut tables = Tables::new();
    let quantities = [
        ("mean_angle_deg", "θ_e·ŷ (°)"),
        ("nematic_order", "S2"),
        ("packing_fraction", "φ"),
        ("contact_number", "Z"),
    ];
    // A column only for the frictions the sweeps have.
    let columns = friction_columns(points);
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
                let (x, y) = per_cycle_series(p, key, &mut tables)?;
                let ci = groups.iter().position(|g| *g == group(p)).unwrap_or(0);
                let series = run_label(p);
                for (a, b) in x.iter().zip(&y) {
                    let _ = writeln!(csv, "{fig},\"{}\",\"{series}\",{a},{b},", panel.title);
                }
                report.points += x.len();
                if let Some(&[a0, a_inf, kappa_inv, x0]) = p.fits.get(key) {
                    // The summary's fit as a Relaxation, so that the curve is its own formula.
                    let fit = Relaxation {
                        resolved: true,
                        kappa_inv,
                        kappa_inv_stderr: f64::NAN,
                        a0,
                        a_inf,
                        a0_stderr: f64::NAN,
                        a_inf_stderr: f64::NAN,
                        points: x.len(),
                        strain_range: [x0, x.last().copied().unwrap_or(x0)],
                        verdict: Verdict::Resolved,
                    };
                    let (xs, ys) = fit.curve(100).into_iter().map(|[a, b]| (a, b)).unzip();
                    panel.series.push(Series {
                        label: if fit_labelled { String::new() } else { "exponential fit".into() },
                        x: xs,
                        y: ys,
                        colour: (0, 0, 0),
                        ..Default::default()
                    });
                    fit_labelled = true;
                }
                let label =
                    if labelled.insert((group(p), p.presheared)) { series } else { String::new() };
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
    Ok(panels)
}
