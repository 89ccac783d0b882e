//! The κ⁻¹ figures (`kappa-friction`, Fig. 2; `kappa-amplitude`, SI): which runs relaxed to the
//! non-directional state, the lower bounds of the others, and the power-law fit.

use super::{FigureName, FigurePoint, FigureReport, average_groups, log_space};
use crate::io::plot::{PALETTE, Panel, Series};
use std::collections::BTreeMap;
use std::fmt::Write as _;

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

/// The κ⁻¹ panel of figure `name` (κ⁻¹ against μp, or against γ0 at μp = 0) from `points`;
/// its rows go to `csv` and its fits and omissions to `report`.
pub(super) fn panel(
    name: FigureName,
    points: &[FigurePoint],
    fig: &str,
    csv: &mut String,
    report: &mut FigureReport,
) -> Panel {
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
    let chosen: Vec<&FigurePoint> =
        points.iter().filter(|p| p.presheared && (friction_axis || p.friction == 0.0)).collect();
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
            match relaxation_extent(p, points) {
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
    panel
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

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
            shear_stress: Default::default(),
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
        // The bound itself: from 0.9 towards a non-directional 0.1, half of the way is 0.5.
        let floor = point(false, 0.1, 0.1, None);
        for (plateau, past) in [(0.499, true), (0.501, false)] {
            let p = point(true, 0.9, plateau, Some((12.0, plateau)));
            let extent = relaxation_extent(&p, &[p.clone(), floor.clone()]);
            assert_eq!(matches!(extent, Extent::Complete(..)), past, "plateau {plateau}");
            assert_eq!(matches!(extent, Extent::LessThanHalf), !past, "plateau {plateau}");
        }
    }
}
