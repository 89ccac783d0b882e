//! Stability of the explicit integrators (docs/MODEL.md check 7).
//!
//! Heun and explicit Euler applied to ζẋ = −kx are stable for λδt ≤ 2 with λ = k/ζ (both
//! methods' stability regions cross the negative real axis at −2). In a packing the stiffest
//! mode is about λ_max = 2 Z_max k/ζ_min with k = max(k_n, k_t): a particle squeezed by Z_max contacts, moving along
//! its most mobile direction (ζ_min = 3π η_f min(c_fa, c_fb)). Rotation has its own mode: a
//! contact force with the largest possible lever arm a (a tangential spring at the tip has
//! k_t a²; a normal force's arm is at most a − b) is bounded, deliberately on the safe side, by a
//! torque stiffness k a² against the rotational drag 4π η_f a b c_Mr:
//! λ_rot = 2 Z_max k α/(4π η_f c_Mr). Rates are in 1/time (units η_f/P, docs/MODEL.md); the margin
//! 2/(λ_max δt) is dimensionless: above 1 the step is stable.

use super::drag::ChwangWu;
use super::params::{Derived, ModelParams};
use super::units::FLUID_VISCOSITY;
use serde::Serialize;
use std::f64::consts::PI;

/// Contacts of the most crowded particle assumed by the margin. Prepared packings have up to
/// 6–11 contacts on their most crowded particle (mean 2.7–5.6; docs/STABILITY.md), but the bound
/// 2 Z_max k_n/ζ_min also assumes every contact acts along the most mobile direction at once, and
/// sheared packings were measured to blow up only at 4–6× the step it allows; 8 keeps the paper's
/// δt = 0.1 t0 allowed for discs (margin 1.25) while staying safe.
pub const MAX_CONTACTS: f64 = 8.0;

/// Largest λδt of Heun's (and Euler's) stability interval on the negative real axis.
pub const STABILITY_LIMIT: f64 = 2.0;

/// The stability estimate of a parameter set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stability {
    /// 2/(λ_max δt): above 1 is stable.
    pub margin: f64,
    /// Translational rate 2 Z_max k/ζ_min, k = max(k_n, k_t) (1/time, time in η_f/P).
    pub translational_rate: f64,
    /// Rotational rate 2 Z_max k α/(4π η_f c_Mr) (1/time).
    pub rotational_rate: f64,
    /// The largest stable δt/t0 (margin exactly 1).
    pub max_dt_over_t0: f64,
}

/// The stability margin of `params`.
pub fn stability(params: &ModelParams) -> Stability {
    let d = Derived::new(params);
    let drag: ChwangWu = d.drag;
    // The stiffer of the normal and tangential springs (k_t = k_n/2 by default; presets allow
    // any ratio).
    let k = d.normal_stiffness.max(d.tangential_stiffness);
    let translational_rate = 2.0 * MAX_CONTACTS * k / drag.drag_min();
    let rotational_rate =
        2.0 * MAX_CONTACTS * k * params.aspect_ratio / (4.0 * PI * FLUID_VISCOSITY * drag.c_mr);
    let rate = translational_rate.max(rotational_rate);
    let margin = STABILITY_LIMIT / (rate * d.dt);
    Stability {
        margin,
        translational_rate,
        rotational_rate,
        max_dt_over_t0: params.dt_over_t0 * margin,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tangential_spring_stiffer_than_the_normal_one_sets_the_bound() {
        let base = ModelParams::default();
        let soft = stability(&ModelParams { tangential_ratio: 1.0, ..base.clone() });
        let stiff = stability(&ModelParams { tangential_ratio: 2.0, ..base.clone() });
        assert_eq!(soft.margin, stability(&base).margin, "k_t ≤ k_n: k_n sets it");
        assert!((stiff.margin - 0.5 * soft.margin).abs() < 1e-12 * soft.margin);
    }

    #[test]
    fn paper_settings_are_stable_with_margin() {
        let s = stability(&ModelParams::default());
        // α = 3: ζ_min = ζ_a, so λ_max δt = 2·8·0.1/√3 and the margin is 2√3/1.6 ≈ 2.17.
        assert!((s.margin - 2.0 * 3f64.sqrt() / 1.6).abs() < 1e-12, "{}", s.margin);
        assert!(s.translational_rate > s.rotational_rate);
        assert!((s.max_dt_over_t0 - 0.1 * s.margin).abs() < 1e-15);
        // The margin scales as 1/δt.
        let p = ModelParams { dt_over_t0: 0.2, ..ModelParams::default() };
        assert!((stability(&p).margin - s.margin / 2.0).abs() < 1e-12);
    }

    #[test]
    fn discs_at_the_default_step_are_stable() {
        // α = 1: λ_max δt = 2·8·0.1 = 1.6, margin 1.25.
        let p = ModelParams { aspect_ratio: 1.0, ..ModelParams::default() };
        assert!((stability(&p).margin - 1.25).abs() < 1e-12);
    }
}
