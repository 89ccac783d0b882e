//! Exponential relaxation fits over accumulated strain (the paper's Fig. 1):
//! A(γ_acc) = A∞ + (A0 − A∞) exp(−κ γ_acc), by Levenberg–Marquardt least squares (nalgebra),
//! with κ = e^s fitted through s so that it stays positive. Standard errors come from the
//! covariance σ̂² (JᵀJ)⁻¹ at the optimum, σ̂² = SSR/(n − 3); κ⁻¹'s error by the delta method.
//!
//! A relaxation counts as resolved only if the fit converged, the relaxation strain κ⁻¹ lies
//! inside the data (between the sample spacing and the strain range), its relative error is below
//! [`MAX_RELATIVE_ERROR`], and the amplitude |A0 − A∞| exceeds twice its own error.
//!
//! [`fit_relaxation`] (what `summary.json` reports) adds two things:
//! - errors that hold for correlated residuals: successive cycles (or samples) of a sheared
//!   packing are correlated, and the covariance error assumes they are not, so it is too small by
//!   up to √((1+ρ)/(1−ρ)) for lag-one correlation ρ. A moving-block bootstrap of the residuals
//!   (blocks longer than their correlation) refits each resample; the larger of the two errors is
//!   kept;
//! - a verdict that tells apart the ways a relaxation can fail to be resolved: faster than the
//!   first point (the value at γ_acc = 0 differs from a flat series: it relaxed within the first
//!   cycle), slower than the run (a significant drift with no plateau), a change that levelled
//!   off but is not an exponential (e.g. a delayed onset), or none at all.

use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::Serialize;

/// Largest relative error of κ⁻¹ for a resolved relaxation.
pub const MAX_RELATIVE_ERROR: f64 = 0.5;
/// Levenberg–Marquardt iteration cap.
const MAX_ITERATIONS: usize = 200;

/// What a relaxation fit concluded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// κ⁻¹ resolved inside the data.
    Resolved,
    /// The series is flat but its start value (γ_acc = 0) lies off its plateau: κ⁻¹ is shorter
    /// than the strain of the first point (for cycle averages, one cycle).
    FasterThanFirstPoint,
    /// A significant change with no plateau: κ⁻¹ is longer than the run.
    SlowerThanRun,
    /// A significant change that levelled off within the run but that the exponential does not
    /// resolve (κ⁻¹'s error above [`MAX_RELATIVE_ERROR`] or the amplitude within its error),
    /// e.g. a delayed onset followed by a fall: the change is real, an exponential's time scale
    /// is not a description of it.
    NotExponential,
    /// No significant change.
    NoRelaxation,
}

/// A fitted relaxation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Relaxation {
    /// Whether the relaxation was resolved.
    pub resolved: bool,
    /// Relaxation strain κ⁻¹.
    pub kappa_inv: f64,
    /// Its standard error.
    pub kappa_inv_stderr: f64,
    /// A0.
    pub a0: f64,
    /// A∞.
    pub a_inf: f64,
    /// Standard error of A0.
    pub a0_stderr: f64,
    /// Standard error of A∞.
    pub a_inf_stderr: f64,
    /// Number of points fitted.
    pub points: usize,
    /// The accumulated strain of the first and last points: the fit's origin (A = A0 at the
    /// first) and the range it covers.
    pub strain_range: [f64; 2],
    /// The verdict ([`fit_exponential`] alone knows only resolved / not; [`fit_relaxation`]
    /// tells the unresolved cases apart).
    pub verdict: Verdict,
}

impl Relaxation {
    /// The fitted curve at accumulated strain x: A∞ + (A0 − A∞) exp(−(x − x_first)/κ⁻¹).
    pub fn value_at(&self, x: f64) -> f64 {
        self.a_inf + (self.a0 - self.a_inf) * (-(x - self.strain_range[0]) / self.kappa_inv).exp()
    }

    /// `n` + 1 evenly spaced points (x, A(x)) of the curve over the fitted range, for plots.
    pub fn curve(&self, n: usize) -> Vec<[f64; 2]> {
        let [x0, x1] = self.strain_range;
        let n = n.max(1);
        (0..=n)
            .map(|m| {
                let x = x0 + (x1 - x0) * m as f64 / n as f64;
                [x, self.value_at(x)]
            })
            .collect()
    }
}

fn model(p: &Vector3<f64>, x: f64) -> f64 {
    let (a_inf, a0, kappa) = (p[0], p[1], p[2].exp());
    a_inf + (a0 - a_inf) * (-kappa * x).exp()
}

fn jacobian_row(p: &Vector3<f64>, x: f64) -> [f64; 3] {
    let (a_inf, a0, kappa) = (p[0], p[1], p[2].exp());
    let e = (-kappa * x).exp();
    // d/ds with κ = e^s: dA/dκ · κ.
    [1.0 - e, e, -(a0 - a_inf) * x * e * kappa]
}

fn ssr(p: &Vector3<f64>, x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(&xi, &yi)| (model(p, xi) - yi).powi(2)).sum()
}

/// Fit A(x) = A∞ + (A0 − A∞) e^{−κx} to points (x, y), x the accumulated strain.
pub fn fit_exponential(x: &[f64], y: &[f64]) -> Relaxation {
    let n = x.len().min(y.len());
    let unresolved = Relaxation {
        resolved: false,
        kappa_inv: f64::NAN,
        kappa_inv_stderr: f64::NAN,
        a0: y.first().copied().unwrap_or(f64::NAN),
        a_inf: y.last().copied().unwrap_or(f64::NAN),
        a0_stderr: f64::NAN,
        a_inf_stderr: f64::NAN,
        points: n,
        strain_range: [
            x.first().copied().unwrap_or(f64::NAN),
            x.get(n.saturating_sub(1)).copied().unwrap_or(f64::NAN),
        ],
        verdict: Verdict::NoRelaxation,
    };
    if n < 6 || !x.iter().chain(y).all(|v| v.is_finite()) {
        return unresolved;
    }
    let (x, y) = (&x[..n], &y[..n]);
    let x0 = x[0];
    let xs: Vec<f64> = x.iter().map(|v| v - x0).collect();
    let range = xs[n - 1];
    if range.is_nan() || range <= 0.0 {
        return unresolved;
    }
    // Start: A0 from the first tenth, A∞ from the last fifth, κ⁻¹ at a fifth of the range.
    let head = (n / 10).max(1);
    let tail = (n / 5).max(1);
    let a0 = y[..head].iter().sum::<f64>() / head as f64;
    let a_inf = y[n - tail..].iter().sum::<f64>() / tail as f64;
    let mut best: Option<(Vector3<f64>, f64)> = None;
    for start_scale in [0.05, 0.2, 1.0] {
        let p = refine(Vector3::new(a_inf, a0, (1.0 / (start_scale * range)).ln()), &xs, y);
        let cost = ssr(&p, &xs, y);
        if best.as_ref().is_none_or(|(_, c)| cost < *c) {
            best = Some((p, cost));
        }
    }
    let Some((p, cost)) = best else { return unresolved };
    finish(p, cost, &xs, x0, unresolved)
}

/// Least squares from the start `p0` (LM, one start): the optimum and its SSR.
fn refine(p0: Vector3<f64>, xs: &[f64], y: &[f64]) -> Vector3<f64> {
    let mut p = p0;
    let mut cost = ssr(&p, xs, y);
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vector3::zeros();
        for (&xi, &yi) in xs.iter().zip(y) {
            let row = Vector3::from(jacobian_row(&p, xi));
            let r = model(&p, xi) - yi;
            jtj += row * row.transpose();
            jtr += row * r;
        }
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj;
            for d in 0..3 {
                a[(d, d)] += lambda * jtj[(d, d)].max(1e-300);
            }
            let Some(step) = a.lu().solve(&(-jtr)) else { break };
            let trial = p + step;
            let c = ssr(&trial, xs, y);
            if c.is_finite() && c < cost {
                let converged = (cost - c) <= 1e-14 * cost.max(1e-300);
                p = trial;
                cost = c;
                lambda = (lambda * 0.3).max(1e-12);
                improved = !converged;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    p
}

/// Covariance errors and the resolved test at the optimum `p`.
fn finish(p: Vector3<f64>, cost: f64, xs: &[f64], x0: f64, unresolved: Relaxation) -> Relaxation {
    let n = xs.len();
    let range = xs[n - 1];
    // Covariance at the optimum.
    let jac = DMatrix::from_fn(n, 3, |r, c| jacobian_row(&p, xs[r])[c]);
    let dof = (n - 3) as f64;
    let sigma2 = cost / dof;
    let Some(cov) = (jac.transpose() * &jac).try_inverse() else { return unresolved };
    let cov = cov * sigma2;
    let kappa = p[2].exp();
    let s_err = cov[(2, 2)].max(0.0).sqrt();
    let kappa_inv = 1.0 / kappa;
    // κ⁻¹ = e^{−s}: d(κ⁻¹)/ds = −κ⁻¹.
    let kappa_inv_stderr = kappa_inv * s_err;
    let (a_inf, a0) = (p[0], p[1]);
    let (a_inf_stderr, a0_stderr) = (cov[(0, 0)].max(0.0).sqrt(), cov[(1, 1)].max(0.0).sqrt());
    let amp_err = (cov[(0, 0)] + cov[(1, 1)] - 2.0 * cov[(0, 1)]).max(0.0).sqrt();
    let spacing = range / (n - 1) as f64;
    let resolved = kappa_inv.is_finite()
        && kappa_inv > spacing
        && kappa_inv < range
        && kappa_inv_stderr < MAX_RELATIVE_ERROR * kappa_inv
        && (a0 - a_inf).abs() > 2.0 * amp_err;
    Relaxation {
        resolved,
        kappa_inv,
        kappa_inv_stderr,
        a0,
        a_inf,
        a0_stderr,
        a_inf_stderr,
        points: n,
        strain_range: [x0, x0 + range],
        verdict: if resolved { Verdict::Resolved } else { Verdict::NoRelaxation },
    }
}

/// Bootstrap resamples of [`fit_relaxation`].
pub const BOOTSTRAP_RESAMPLES: usize = 200;

/// Length of the bootstrap blocks for residuals `r`: twice their integrated autocorrelation time
/// (the autocorrelation summed up to its first negative value), at least n^{1/3}, at most n/4.
fn block_length(r: &[f64]) -> usize {
    let n = r.len();
    let mean = r.iter().sum::<f64>() / n as f64;
    let var = r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    let mut tau = 0.5;
    if var > 0.0 {
        for lag in 1..n / 2 {
            let c = (0..n - lag).map(|k| (r[k] - mean) * (r[k + lag] - mean)).sum::<f64>()
                / (n as f64 * var);
            if c <= 0.0 {
                break;
            }
            tau += c;
        }
    }
    let cube_root = (n as f64).cbrt().ceil() as usize;
    ((2.0 * tau).ceil() as usize).max(cube_root).min((n / 4).max(1))
}

/// [`fit_exponential`] with errors from a moving-block bootstrap of the residuals (the larger of
/// that and the covariance error; deterministic, seeded) and a [`Verdict`]. `initial` is the
/// value at γ_acc = `initial.0` before the first point (e.g. the prepared state), which tells a
/// relaxation faster than the first point from no relaxation; `None` if there is none.
pub fn fit_relaxation(x: &[f64], y: &[f64], initial: Option<(f64, f64)>) -> Relaxation {
    let mut fit = fit_exponential(x, y);
    let n = fit.points;
    if n < 6 || !fit.kappa_inv.is_finite() {
        return fit;
    }
    let x0 = x[0];
    let xs: Vec<f64> = x[..n].iter().map(|v| v - x0).collect();
    let y = &y[..n];
    let p = Vector3::new(fit.a_inf, fit.a0, (1.0 / fit.kappa_inv).ln());
    let residual: Vec<f64> = xs.iter().zip(y).map(|(&xi, &yi)| yi - model(&p, xi)).collect();
    let block = block_length(&residual);
    let mut rng = crate::core::rng::Rng::new(0x5eed_4e1a);
    let (mut s1, mut s2, mut a1, mut a2, mut count) = (0.0, 0.0, 0.0, 0.0, 0usize);
    let mut y_star = vec![0.0; n];
    for _ in 0..BOOTSTRAP_RESAMPLES {
        let mut k = 0;
        while k < n {
            let start = ((rng.uniform() * (n - block + 1) as f64) as usize).min(n - block);
            for b in 0..block.min(n - k) {
                y_star[k] = model(&p, xs[k]) + residual[start + b];
                k += 1;
            }
        }
        let q = refine(p, &xs, &y_star);
        let (kappa_inv, amp) = ((-q[2]).exp(), q[1] - q[0]);
        if kappa_inv.is_finite() && amp.is_finite() {
            s1 += kappa_inv;
            s2 += kappa_inv * kappa_inv;
            a1 += amp;
            a2 += amp * amp;
            count += 1;
        }
    }
    let spread = |m1: f64, m2: f64| {
        let c = count as f64;
        ((m2 / c - (m1 / c).powi(2)).max(0.0) * c / (c - 1.0)).sqrt()
    };
    let amp_err = if count > 10 { spread(a1, a2) } else { f64::NAN };
    if count > 10 {
        fit.kappa_inv_stderr = fit.kappa_inv_stderr.max(spread(s1, s2));
    }
    let range = xs[n - 1];
    let amplitude_significant = (fit.a0 - fit.a_inf).abs() > 2.0 * amp_err;
    fit.resolved = fit.resolved
        && fit.kappa_inv_stderr < MAX_RELATIVE_ERROR * fit.kappa_inv
        && amplitude_significant;
    // A significant change over the run: the first and last quarters differ by more than three
    // (block-averaged) standard errors.
    let quarter = n / 4;
    let (head, tail) = (
        crate::measure::stats::block_average(&y[..quarter]),
        crate::measure::stats::block_average(&y[n - quarter..]),
    );
    let changed = (tail.mean - head.mean).abs() > 3.0 * head.stderr.hypot(tail.stderr);
    // Is the start value off the series' plateau? Then whatever relaxed did so before the first
    // point.
    let plateau = crate::measure::stats::block_average(y);
    let start_off = initial.is_some_and(|(xi, yi)| {
        xi < x0 && (yi - plateau.mean).abs() > 3.0 * plateau.stderr.max(f64::EPSILON)
    });
    fit.verdict = if fit.resolved {
        Verdict::Resolved
    } else if changed && fit.kappa_inv >= 0.5 * range {
        Verdict::SlowerThanRun
    } else if changed {
        Verdict::NotExponential
    } else if start_off {
        Verdict::FasterThanFirstPoint
    } else {
        Verdict::NoRelaxation
    };
    fit
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::rng::Rng;

    #[test]
    fn recovers_a_known_exponential_with_noise() {
        let mut rng = Rng::new(3);
        let x: Vec<f64> = (0..300).map(|k| k as f64 * 0.2).collect();
        let y: Vec<f64> = x
            .iter()
            .map(|&g| 0.1 + (0.6 - 0.1) * (-g / 8.0).exp() + 0.01 * (rng.uniform() - 0.5))
            .collect();
        let r = fit_exponential(&x, &y);
        assert!(r.resolved, "{r:?}");
        assert!((r.kappa_inv - 8.0).abs() < 3.0 * r.kappa_inv_stderr + 0.05, "{r:?}");
        assert!(r.kappa_inv_stderr < 0.5);
        assert!((r.a0 - 0.6).abs() < 0.01 && (r.a_inf - 0.1).abs() < 0.01);
    }

    #[test]
    fn exact_exponential_is_exact() {
        let x: Vec<f64> = (0..100).map(|k| 10.0 + k as f64 * 0.5).collect();
        let y: Vec<f64> = x.iter().map(|&g| 2.0 - 1.5 * (-(g - 10.0) / 5.0).exp()).collect();
        let r = fit_exponential(&x, &y);
        assert!(r.resolved);
        assert!(
            (r.kappa_inv - 5.0).abs() < 1e-6
                && (r.a0 - 0.5).abs() < 1e-6
                && (r.a_inf - 2.0).abs() < 1e-6
        );
        // The curve it exposes is the data's, on the data's own strain axis (origin at 10).
        assert_eq!(r.strain_range, [10.0, 59.5]);
        for (&g, &a) in x.iter().zip(&y) {
            assert!((r.value_at(g) - a).abs() < 1e-6, "A({g}) = {} vs {a}", r.value_at(g));
        }
        let c = r.curve(10);
        assert_eq!(c.len(), 11);
        assert_eq!(c[0][0], 10.0);
        assert!((c[10][0] - 59.5).abs() < 1e-12 && (c[10][1] - y[99]).abs() < 1e-6);
    }

    #[test]
    fn flat_noise_is_not_resolved() {
        let mut rng = Rng::new(4);
        let x: Vec<f64> = (0..200).map(|k| k as f64).collect();
        let y: Vec<f64> = x.iter().map(|_| 0.5 + 0.01 * (rng.uniform() - 0.5)).collect();
        assert!(!fit_exponential(&x, &y).resolved);
    }

    #[test]
    fn relaxation_longer_than_the_window_is_not_resolved() {
        let x: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
        let mut rng = Rng::new(5);
        let y: Vec<f64> =
            x.iter().map(|&g| 0.5 - 0.001 * g + 0.01 * (rng.uniform() - 0.5)).collect();
        assert!(!fit_exponential(&x, &y).resolved);
    }

    #[test]
    fn verdicts_tell_fast_slow_and_none_apart() {
        let mut rng = Rng::new(6);
        let x: Vec<f64> = (1..=100).map(|k| k as f64 * 0.4).collect();
        let noise = |rng: &mut Rng| 0.01 * (rng.uniform() - 0.5);
        // Relaxed within the first point: flat at 0.1, started at 0.6.
        let y: Vec<f64> = x.iter().map(|_| 0.1 + noise(&mut rng)).collect();
        let fast = fit_relaxation(&x, &y, Some((0.0, 0.6)));
        assert_eq!(fast.verdict, Verdict::FasterThanFirstPoint, "{fast:?}");
        assert!(!fast.resolved);
        // The same series started on its plateau: nothing relaxed.
        let none = fit_relaxation(&x, &y, Some((0.0, 0.1)));
        assert_eq!(none.verdict, Verdict::NoRelaxation, "{none:?}");
        assert_eq!(fit_relaxation(&x, &y, None).verdict, Verdict::NoRelaxation);
        // A drift with no plateau: slower than the run.
        let y: Vec<f64> = x.iter().map(|&g| 0.5 - 0.002 * g + noise(&mut rng)).collect();
        let slow = fit_relaxation(&x, &y, Some((0.0, 0.5)));
        assert_eq!(slow.verdict, Verdict::SlowerThanRun, "{slow:?}");
        // Inside the data: resolved.
        let y: Vec<f64> =
            x.iter().map(|&g| 0.1 + 0.5 * (-g / 8.0).exp() + noise(&mut rng)).collect();
        let ok = fit_relaxation(&x, &y, Some((0.0, 0.6)));
        assert_eq!(ok.verdict, Verdict::Resolved, "{ok:?}");
        assert!((ok.kappa_inv - 8.0).abs() < 3.0 * ok.kappa_inv_stderr + 0.1, "{ok:?}");
    }

    /// The shape of a frictional run at μp = 1 (paper-lite-fig2, J' = 0.1): S2 holds at 0.59
    /// for a strain of 8, falls to 0.07 by 20 and then fluctuates slowly around 0.12. A change
    /// of 0.5 is never "no relaxation", whether or not an exponential resolves it.
    #[test]
    fn a_delayed_fall_is_a_relaxation_even_when_not_exponential() {
        let mut rng = Rng::new(12);
        let x: Vec<f64> = (1..=100).map(|k| k as f64 * 0.4).collect();
        let mut e = 0.0;
        let y: Vec<f64> = x
            .iter()
            .map(|&g| {
                e = 0.95 * e + 0.02 * (rng.uniform() - 0.5);
                let mean = if g < 8.0 { 0.59 } else { (0.59 - 0.52 * (g - 8.0) / 12.0).max(0.12) };
                mean + e
            })
            .collect();
        let fit = fit_relaxation(&x, &y, Some((0.0, 0.58)));
        assert!(matches!(fit.verdict, Verdict::Resolved | Verdict::NotExponential), "{fit:?}");
        // A straight step down is not an exponential from the first point: the fit cannot
        // resolve it, and the verdict says so instead of "none".
        let step: Vec<f64> = x
            .iter()
            .map(|&g| if g < 14.0 { 0.6 } else { 0.1 } + 0.002 * (rng.uniform() - 0.5))
            .collect();
        let fit = fit_relaxation(&x, &step, Some((0.0, 0.6)));
        assert_ne!(fit.verdict, Verdict::NoRelaxation, "{fit:?}");
        assert_ne!(fit.verdict, Verdict::FasterThanFirstPoint, "{fit:?}");
    }

    /// Strongly correlated residuals (AR(1), ρ = 0.9): the covariance error alone assumes
    /// independent points and covers the true κ⁻¹ far less often than it should; the
    /// block-bootstrap error restores the coverage.
    #[test]
    fn bootstrap_errors_cover_the_truth_for_correlated_residuals() {
        let mut rng = Rng::new(11);
        let x: Vec<f64> = (0..200).map(|k| k as f64 * 0.25).collect();
        let (trials, mut naive_hits, mut boot_hits) = (40, 0, 0);
        for _ in 0..trials {
            let mut e = 0.0;
            let y: Vec<f64> = x
                .iter()
                .map(|&g| {
                    e = 0.9 * e + 0.02 * (rng.uniform() - 0.5);
                    0.2 + 0.4 * (-g / 10.0).exp() + e
                })
                .collect();
            let naive = fit_exponential(&x, &y);
            let boot = fit_relaxation(&x, &y, None);
            assert_eq!(naive.kappa_inv, boot.kappa_inv);
            assert!(boot.kappa_inv_stderr >= naive.kappa_inv_stderr);
            naive_hits += ((naive.kappa_inv - 10.0).abs() < 2.0 * naive.kappa_inv_stderr) as u32;
            boot_hits += ((boot.kappa_inv - 10.0).abs() < 2.0 * boot.kappa_inv_stderr) as u32;
        }
        eprintln!("2σ coverage: covariance {naive_hits}/{trials}, bootstrap {boot_hits}/{trials}");
        // 2σ covers ≈ 95 % of trials with honest errors.
        assert!(boot_hits as f64 >= 0.8 * trials as f64, "bootstrap {boot_hits}/{trials}");
        assert!(naive_hits < boot_hits, "naive {naive_hits} vs bootstrap {boot_hits}");
        assert!((naive_hits as f64) < 0.8 * trials as f64, "naive {naive_hits}/{trials}");
    }
}
