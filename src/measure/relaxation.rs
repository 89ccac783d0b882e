//! Exponential relaxation fits over accumulated strain (the paper's Fig. 1):
//! A(γ_acc) = A∞ + (A0 − A∞) exp(−κ γ_acc), by Levenberg–Marquardt least squares (nalgebra),
//! with κ = e^s fitted through s so that it stays positive. Standard errors come from the
//! covariance σ̂² (JᵀJ)⁻¹ at the optimum, σ̂² = SSR/(n − 3); κ⁻¹'s error by the delta method.
//!
//! A relaxation counts as resolved only if the fit converged, the relaxation strain κ⁻¹ lies
//! inside the data (between the sample spacing and the strain range), its relative error is below
//! [`MAX_RELATIVE_ERROR`], and the amplitude |A0 − A∞| exceeds twice its own error. Otherwise the
//! result says "not resolved" (no relaxation detected).

use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::Serialize;

/// Largest relative error of κ⁻¹ for a resolved relaxation.
pub const MAX_RELATIVE_ERROR: f64 = 0.5;
/// Levenberg–Marquardt iteration cap.
const MAX_ITERATIONS: usize = 200;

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
        let mut p = Vector3::new(a_inf, a0, (1.0 / (start_scale * range)).ln());
        let mut cost = ssr(&p, &xs, y);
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
                let c = ssr(&trial, &xs, y);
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
        if best.as_ref().is_none_or(|(_, c)| cost < *c) {
            best = Some((p, cost));
        }
    }
    let Some((p, cost)) = best else { return unresolved };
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
        strain_range: [x0, x[n - 1]],
    }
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
}
