//! `summary.json`: steady averages with block-averaging errors and relaxation fits, computed from
//! the run's own `timeseries.csv` and `cycles.csv` (so that the summary is a function of the data
//! files alone, and a resumed run summarises exactly like an uninterrupted one).
//!
//! - Oscillatory drives: averages over the cycles that end at γ_acc ≥ `steady_after` (at least
//!   one): J', |μ*| (as `stress_ratio`), μ', μ'', η', η'', |η*|, the shear-rate-weighted φ, Z, S2,
//!   and θ_{e·ŷ} averaged over the same samples. Relaxations fitted to the per-cycle values
//!   (θ as the cycle's sample mean) against γ_acc at the cycle's end.
//! - Steady shear: averages over the samples at γ_acc ≥ `steady_after`: J, μ = τ/P, η = τ/γ̇, φ, Z,
//!   S2, θ. Relaxations fitted to the samples.
//! - No drive: averages over the samples at t ≥ `steady_after` (a time), no relaxation fits.

use crate::io::table::read_csv;
use crate::measure::relaxation::{Relaxation, Verdict, fit_relaxation};
use crate::measure::stats::{Estimate, block_average};
use crate::scene::preset::{DriveKind, Preset};
use anyhow::{Context, Result};
use serde_json::{Map, Value, json};
use std::path::Path;

/// A table read back: column lookup by name.
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    /// Read a CSV file.
    pub fn read(path: &Path) -> Result<Table> {
        let (header, rows) = read_csv(path)?;
        Ok(Table { header, rows })
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Vec<f64> {
        match self.header.iter().position(|h| h == name) {
            Some(k) => self.rows.iter().map(|r| r[k]).collect(),
            None => Vec::new(),
        }
    }
}

fn put_estimate(out: &mut Map<String, Value>, key: &str, e: &Estimate) {
    out.insert(key.into(), finite(e.mean));
    out.insert(format!("{key}_stderr"), finite(e.stderr));
}

/// A JSON number, or null if not finite.
pub fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn relaxation_json(r: &Relaxation) -> Value {
    match r.verdict {
        Verdict::Resolved => json!({
            "resolved": true,
            "verdict": r.verdict,
            "kappa_inv": r.kappa_inv,
            "kappa_inv_stderr": finite(r.kappa_inv_stderr),
            "a0": r.a0,
            "a_inf": r.a_inf,
            "a0_stderr": finite(r.a0_stderr),
            "a_inf_stderr": finite(r.a_inf_stderr),
            "points": r.points,
            "strain_range": r.strain_range,
        }),
        Verdict::FasterThanFirstPoint => json!({
            "resolved": false,
            "verdict": r.verdict,
            "points": r.points,
            "kappa_inv_below": r.strain_range[0],
            "note": "relaxed before the first point: the start value lies off a flat series",
        }),
        Verdict::SlowerThanRun => json!({
            "resolved": false,
            "verdict": r.verdict,
            "points": r.points,
            "kappa_inv_above": 0.5 * (r.strain_range[1] - r.strain_range[0]),
            "strain_range": r.strain_range,
            "note": "still changing at the end of the run: longer than the run",
        }),
        Verdict::NotExponential => json!({
            "resolved": false,
            "verdict": r.verdict,
            "points": r.points,
            "strain_range": r.strain_range,
            "note": "a significant change that levelled off within the run: not resolved by an exponential",
        }),
        Verdict::NoRelaxation => json!({
            "resolved": false,
            "verdict": r.verdict,
            "points": r.points,
            "note": "no relaxation detected",
        }),
    }
}

fn select(values: &[f64], keep: &[bool]) -> Vec<f64> {
    values.iter().zip(keep).filter(|(v, k)| **k && v.is_finite()).map(|(v, _)| *v).collect()
}

/// The `steady` and `relaxation` blocks of the summary, from the files in `dir`.
pub fn analyse(dir: &Path, preset: &Preset) -> Result<(Value, Value)> {
    let ts = Table::read(&dir.join("timeseries.csv")).context("summarising the run")?;
    let after = preset.measure.steady_after;
    let mut steady = Map::new();
    let mut relax = Map::new();
    match preset.drive.kind {
        DriveKind::Oscillatory => {
            let cycles = Table::read(&dir.join("cycles.csv"))?;
            let acc = cycles.column("accumulated_strain");
            let mut keep: Vec<bool> = acc.iter().map(|&g| g >= after).collect();
            if !keep.iter().any(|&k| k) && !keep.is_empty() {
                // At least one full period counts (the largest γ0).
                *keep.last_mut().unwrap_or(&mut false) = true;
            }
            let n = keep.iter().filter(|&&k| k).count();
            for (key, column) in [
                ("viscous_number", "viscous_number"),
                ("stress_ratio", "mu_abs"),
                ("mu_prime", "mu_prime"),
                ("mu_double_prime", "mu_double_prime"),
                ("eta_prime", "eta_prime"),
                ("eta_double_prime", "eta_double_prime"),
                ("viscosity", "eta_abs"),
                ("packing_fraction", "packing_fraction"),
                ("contact_number", "contact_number"),
                ("nematic_order", "nematic_order"),
            ] {
                put_estimate(
                    &mut steady,
                    key,
                    &block_average(&select(&cycles.column(column), &keep)),
                );
            }
            // θ: per-cycle means of the samples, so that cycles are the averaging unit.
            let per_cycle = per_cycle_means(
                &ts.column("mean_angle_deg"),
                preset.measure.samples_per_cycle as usize,
            );
            let first_kept = keep.iter().position(|&k| k).unwrap_or(keep.len());
            let angles: Vec<f64> =
                per_cycle.iter().skip(first_kept).cloned().filter(|v| v.is_finite()).collect();
            put_estimate(&mut steady, "mean_angle_deg", &block_average(&angles));
            steady.insert("samples".into(), json!(n));
            steady.insert("unit".into(), json!("cycles"));
            // The value at the start (the first sample, γ_acc = 0) tells a relaxation within
            // the first cycle from none.
            let start_strain = ts.column("accumulated_strain").first().copied();
            for (key, values) in [
                ("mean_angle_deg", per_cycle.clone()),
                ("nematic_order", cycles.column("nematic_order")),
                ("packing_fraction", cycles.column("packing_fraction")),
                ("contact_number", cycles.column("contact_number")),
            ] {
                let initial = start_strain.zip(ts.column(key).first().copied());
                relax.insert(key.into(), relaxation_json(&fit_relaxation(&acc, &values, initial)));
            }
        }
        DriveKind::Steady | DriveKind::None => {
            let x = if preset.drive.kind == DriveKind::Steady {
                ts.column("accumulated_strain")
            } else {
                ts.column("time")
            };
            let keep: Vec<bool> = x.iter().map(|&g| g >= after).collect();
            let n = keep.iter().filter(|&&k| k).count();
            let rate = ts.column("shear_rate");
            let reading = preset.measure.shear_stress;
            let tau: Vec<f64> = ts
                .column("sigma_xy")
                .iter()
                .zip(ts.column("sigma_yx"))
                .map(|(&xy, yx)| reading.of(xy, yx))
                .collect();
            let j: Vec<f64> = rate
                .iter()
                .map(|g| g * crate::core::units::FLUID_VISCOSITY / crate::core::units::PRESSURE)
                .collect();
            let mu: Vec<f64> = tau.iter().map(|t| t / crate::core::units::PRESSURE).collect();
            let eta: Vec<f64> = tau
                .iter()
                .zip(&rate)
                .map(|(t, g)| if *g != 0.0 { t / g } else { f64::NAN })
                .collect();
            put_estimate(&mut steady, "viscous_number", &block_average(&select(&j, &keep)));
            put_estimate(&mut steady, "stress_ratio", &block_average(&select(&mu, &keep)));
            put_estimate(&mut steady, "viscosity", &block_average(&select(&eta, &keep)));
            for key in [
                "packing_fraction",
                "contact_number",
                "contact_number_nonrattler",
                "nematic_order",
                "mean_angle_deg",
                "sigma_yy",
                "wall_gap",
                "sigma_xy",
                "sigma_yx",
                "wall_shear_bottom",
                "wall_shear_top",
            ] {
                put_estimate(&mut steady, key, &block_average(&select(&ts.column(key), &keep)));
            }
            steady.insert("samples".into(), json!(n));
            steady.insert("unit".into(), json!("samples"));
            if preset.drive.kind == DriveKind::Steady {
                for key in ["mean_angle_deg", "nematic_order", "packing_fraction", "contact_number"]
                {
                    let fit = fit_relaxation(&x, &ts.column(key), None);
                    relax.insert(key.into(), relaxation_json(&fit));
                }
            }
        }
    }
    Ok((Value::Object(steady), Value::Object(relax)))
}

/// Mean of a per-sample column over each complete cycle of `samples_per_cycle` samples (the
/// shared boundary sample counts in the cycle it closes).
pub(crate) fn per_cycle_means(values: &[f64], samples_per_cycle: usize) -> Vec<f64> {
    let spc = samples_per_cycle.max(1);
    let n = values.len();
    let mut out = Vec::new();
    let mut start = 0;
    while start + spc < n {
        let window = &values[start + 1..=start + spc];
        out.push(window.iter().sum::<f64>() / spc as f64);
        start += spc;
    }
    out
}
