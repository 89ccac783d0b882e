//! Anisotropic Stokes drag and torque on an ellipse: the Chwang–Wu coefficients (docs/MODEL.md,
//! "Fluid and motion"), and the overdamped mobility that turns a contact force and torque into a
//! velocity.
//!
//! With eccentricity e = √(1 − α⁻²) and L = ln((1+e)/(1−e)):
//! - c_fa = (8/3) e³ / (−2e + (1+e²) L)          (drag along the major axis)
//! - c_fb = (16/3) e³ / (2e + (3e²−1) L)          (drag along the minor axis)
//! - c_Ma = c_fa, c_Mb = c_fa / (1−e²)            (vorticity coupling)
//! - c_Mr = (4/3) e³ ((2−e²)/(1−e²)) / (−2e + (1+e²) L)   (rotational drag)
//!
//! All tend to 1 as α → 1. The closed forms cancel catastrophically for small e (the
//! denominators are O(e³) differences of O(e) terms), so for e < [`SERIES_BELOW_ECCENTRICITY`]
//! the denominators are summed as their power series in e, which is exact to rounding there.

use super::units::FLUID_VISCOSITY;
use std::f64::consts::PI;

/// Below this eccentricity the Chwang–Wu denominators are evaluated by their power series.
pub const SERIES_BELOW_ECCENTRICITY: f64 = 0.5;

/// The Chwang–Wu drag and torque coefficients of an ellipse of aspect ratio α.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChwangWu {
    /// Aspect ratio α = a/b ≥ 1.
    pub aspect_ratio: f64,
    /// c_fa: drag coefficient along the major axis.
    pub c_fa: f64,
    /// c_fb: drag coefficient along the minor axis.
    pub c_fb: f64,
    /// c_Ma = c_fa: coupling of the fluid vorticity to rotation when the major axis is along x.
    pub c_ma: f64,
    /// c_Mb = c_fa/(1−e²): the same when the major axis is along y.
    pub c_mb: f64,
    /// c_Mr: rotational drag coefficient.
    pub c_mr: f64,
}

impl ChwangWu {
    /// Coefficients for aspect ratio α ≥ 1 (α = 1 gives the disc, all coefficients 1).
    pub fn new(aspect_ratio: f64) -> Self {
        assert!(
            aspect_ratio >= 1.0 && aspect_ratio.is_finite(),
            "aspect ratio must be ≥ 1, got {aspect_ratio}"
        );
        let e2 = 1.0 - 1.0 / (aspect_ratio * aspect_ratio);
        let e = e2.sqrt();
        // d_a = −2e + (1+e²)L and d_b = 2e + (3e²−1)L, each divided by e³.
        let (da_over_e3, db_over_e3) = if e < SERIES_BELOW_ECCENTRICITY {
            series_denominators(e2)
        } else {
            let l = ((1.0 + e) / (1.0 - e)).ln();
            let e3 = e * e2;
            ((-2.0 * e + (1.0 + e2) * l) / e3, (2.0 * e + (3.0 * e2 - 1.0) * l) / e3)
        };
        let c_fa = (8.0 / 3.0) / da_over_e3;
        let c_fb = (16.0 / 3.0) / db_over_e3;
        let c_mr = (4.0 / 3.0) * ((2.0 - e2) / (1.0 - e2)) / da_over_e3;
        ChwangWu { aspect_ratio, c_fa, c_fb, c_ma: c_fa, c_mb: c_fa / (1.0 - e2), c_mr }
    }

    /// Translational drag coefficient along the major axis, ζ_a = 3π η_f c_fa (per length).
    pub fn drag_major(&self) -> f64 {
        3.0 * PI * FLUID_VISCOSITY * self.c_fa
    }

    /// Translational drag coefficient along the minor axis, ζ_b = 3π η_f c_fb.
    pub fn drag_minor(&self) -> f64 {
        3.0 * PI * FLUID_VISCOSITY * self.c_fb
    }

    /// The smallest translational drag coefficient, min(ζ_a, ζ_b) (the fastest direction).
    pub fn drag_min(&self) -> f64 {
        self.drag_major().min(self.drag_minor())
    }

    /// Rotational drag of an ellipse with semi-axes a, b: ζ_r = 4π η_f a b c_Mr.
    pub fn rotational_drag(&self, a: f64, b: f64) -> f64 {
        4.0 * PI * FLUID_VISCOSITY * a * b * self.c_mr
    }

    /// Characteristic contact time t0 = 3π η_f c_fa / (k_n √α) for normal stiffness k_n.
    pub fn contact_time(&self, normal_stiffness: f64) -> f64 {
        self.drag_major() / (normal_stiffness * self.aspect_ratio.sqrt())
    }
}

/// Power series of d_a/e³ and d_b/e³ in e² (docs/MODEL.md's denominators), from
/// atanh(e) = Σ_{m≥0} e^{2m+1}/(2m+1) and L = 2 atanh(e):
/// d_a/e³ = 2 Σ_{k≥1} e^{2k−2} · 4k/(4k²−1),  d_b/e³ = 2 Σ_{k≥1} e^{2k−2} · 4(k+1)/(4k²−1).
fn series_denominators(e2: f64) -> (f64, f64) {
    let mut da = 0.0;
    let mut db = 0.0;
    let mut power = 1.0; // e^{2k−2}
    for k in 1..200 {
        let kf = k as f64;
        let denom = 4.0 * kf * kf - 1.0;
        let ta = power * 4.0 * kf / denom;
        let tb = power * 4.0 * (kf + 1.0) / denom;
        da += ta;
        db += tb;
        if tb < 1e-18 * db {
            break;
        }
        power *= e2;
    }
    (2.0 * da, 2.0 * db)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_md_values_at_aspect_ratio_three() {
        let c = ChwangWu::new(3.0);
        assert!((c.c_fa - 0.468155).abs() < 1e-6, "{}", c.c_fa);
        assert!((c.c_fb - 0.575874).abs() < 1e-6, "{}", c.c_fb);
        assert!((c.c_mb - 4.213393).abs() < 1e-6, "{}", c.c_mb);
        assert!((c.c_mr - 2.340774).abs() < 1e-6, "{}", c.c_mr);
        // t0 at k_n/P = 3e4 (docs/MODEL.md).
        assert!((c.contact_time(3e4) - 8.4914e-5).abs() < 1e-9);
    }

    #[test]
    fn disc_limit_is_one() {
        let c = ChwangWu::new(1.0);
        for v in [c.c_fa, c.c_fb, c.c_ma, c.c_mb, c.c_mr] {
            assert!((v - 1.0).abs() < 1e-15, "{v}");
        }
    }

    #[test]
    fn series_and_closed_form_agree_at_the_switch() {
        // Evaluate both branches near e = 0.5, where the closed form is still well conditioned.
        for e in [0.45_f64, 0.5, 0.55] {
            let e2 = e * e;
            let (sa, sb) = series_denominators(e2);
            let l = ((1.0 + e) / (1.0 - e)).ln();
            let e3 = e * e2;
            let ca = (-2.0 * e + (1.0 + e2) * l) / e3;
            let cb = (2.0 * e + (3.0 * e2 - 1.0) * l) / e3;
            assert!((sa - ca).abs() < 1e-12 * ca, "{sa} {ca}");
            assert!((sb - cb).abs() < 1e-12 * cb, "{sb} {cb}");
        }
    }

    #[test]
    fn jeffery_ratios_hold_for_all_aspect_ratios() {
        // c_Ma/c_Mr = 2/(α²+1), c_Mb/c_Mr = 2α²/(α²+1): the free ellipse follows Jeffery's orbit.
        for alpha in [1.0, 1.001, 1.01, 1.5, 3.0, 10.0] {
            let c = ChwangWu::new(alpha);
            let a2 = alpha * alpha;
            assert!((c.c_ma / c.c_mr - 2.0 / (a2 + 1.0)).abs() < 1e-13);
            assert!((c.c_mb / c.c_mr - 2.0 * a2 / (a2 + 1.0)).abs() < 1e-13);
        }
    }

    #[test]
    fn coefficients_are_continuous_near_one() {
        let a = ChwangWu::new(1.0 + 1e-9);
        assert!((a.c_fa - 1.0).abs() < 1e-8 && (a.c_fb - 1.0).abs() < 1e-8);
        assert!((a.c_mr - 1.0).abs() < 1e-8);
    }
}
