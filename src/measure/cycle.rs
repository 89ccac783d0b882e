//! Per-oscillation averages (docs/MODEL.md, "Measurements"; the paper's SI), from the samples of
//! one period, integrated with the trapezoid rule over the actual sample times:
//!
//! - J' = η_f ∫(γ̇/P) γ̇ dt / ∫|γ̇| dt;
//! - μ' = ∫(σ/P) γ̇ dt / ∫|γ̇| dt (viscous), μ'' = ∫(σ/P) γ dt / ∫|γ| dt (elastic), |μ*| = √(μ'² + μ''²);
//! - η' = ∫σ cos(ωt) dt / (γ̇0 ∫cos²(ωt) dt), η'' = ∫σ sin(ωt) dt / (γ̇0 ∫sin²(ωt) dt),
//!   |η*| = √(η'² + η''²), with cos(ωt) = γ̇/γ̇0 and sin(ωt) = γ/γ0;
//! - shear-rate-weighted A_|γ̇| = ∫A|γ̇| dt / ∫|γ̇| dt for φ, Z and S2.
//!
//! σ is the shear stress τ = −σ_xy (sign of γ̇ in steady shear). P = η_f = 1.

use crate::core::units::{FLUID_VISCOSITY, PRESSURE};

/// One sample within a cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleSample {
    /// Time.
    pub time: f64,
    /// Imposed strain γ.
    pub strain: f64,
    /// Shear rate γ̇.
    pub shear_rate: f64,
    /// Shear stress τ = −σ_xy.
    pub shear_stress: f64,
    /// φ.
    pub packing_fraction: f64,
    /// Z.
    pub contact_number: f64,
    /// S2.
    pub nematic_order: f64,
    /// θ_{e·ŷ}, degrees.
    pub mean_angle_deg: f64,
}

impl CycleSample {
    /// The part of an instantaneous sample that cycle averages use (τ in the sample's reading).
    pub fn of(s: &crate::measure::instant::Sample) -> CycleSample {
        CycleSample {
            time: s.time,
            strain: s.strain,
            shear_rate: s.shear_rate,
            shear_stress: s.shear_stress,
            packing_fraction: s.packing_fraction,
            contact_number: s.contact_number,
            nematic_order: s.nematic_order,
            mean_angle_deg: s.mean_angle_deg,
        }
    }
}

/// Averages over one oscillation period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleAverages {
    /// J'.
    pub viscous_number: f64,
    /// μ'.
    pub mu_prime: f64,
    /// μ''.
    pub mu_double_prime: f64,
    /// |μ*|.
    pub mu_abs: f64,
    /// η'.
    pub eta_prime: f64,
    /// η''.
    pub eta_double_prime: f64,
    /// |η*|.
    pub eta_abs: f64,
    /// φ_|γ̇|.
    pub packing_fraction: f64,
    /// Z_|γ̇|.
    pub contact_number: f64,
    /// S2_|γ̇|.
    pub nematic_order: f64,
    /// θ_{e·ŷ} of the cycle (degrees): the plain mean of its samples after the opening one
    /// (the one it shares with the previous cycle), not rate-weighted.
    pub mean_angle_deg: f64,
}

/// ∫ f dt by the trapezoid rule over the samples.
fn integrate(samples: &[CycleSample], f: impl Fn(&CycleSample) -> f64) -> f64 {
    samples.windows(2).map(|w| 0.5 * (w[1].time - w[0].time) * (f(&w[0]) + f(&w[1]))).sum()
}

/// Averages of one period from its samples (first and last at the period's ends), for a drive
/// with shear-rate amplitude γ̇0 and strain amplitude γ0.
pub fn cycle_averages(
    samples: &[CycleSample],
    rate_amplitude: f64,
    strain_amplitude: f64,
) -> CycleAverages {
    let abs_rate = integrate(samples, |s| s.shear_rate.abs());
    let abs_strain = integrate(samples, |s| s.strain.abs());
    let weighted =
        |f: fn(&CycleSample) -> f64| integrate(samples, |s| f(s) * s.shear_rate.abs()) / abs_rate;
    let viscous_number =
        FLUID_VISCOSITY * integrate(samples, |s| s.shear_rate / PRESSURE * s.shear_rate) / abs_rate;
    let mu_prime = integrate(samples, |s| s.shear_stress / PRESSURE * s.shear_rate) / abs_rate;
    let mu_double_prime = integrate(samples, |s| s.shear_stress / PRESSURE * s.strain) / abs_strain;
    let cos = |s: &CycleSample| s.shear_rate / rate_amplitude;
    let sin = |s: &CycleSample| s.strain / strain_amplitude;
    let eta_prime = integrate(samples, |s| s.shear_stress * cos(s))
        / (rate_amplitude * integrate(samples, |s| cos(s) * cos(s)));
    let eta_double_prime = integrate(samples, |s| s.shear_stress * sin(s))
        / (rate_amplitude * integrate(samples, |s| sin(s) * sin(s)));
    CycleAverages {
        viscous_number,
        mu_prime,
        mu_double_prime,
        mu_abs: mu_prime.hypot(mu_double_prime),
        eta_prime,
        eta_double_prime,
        eta_abs: eta_prime.hypot(eta_double_prime),
        packing_fraction: weighted(|s| s.packing_fraction),
        contact_number: weighted(|s| s.contact_number),
        nematic_order: weighted(|s| s.nematic_order),
        mean_angle_deg: samples.iter().skip(1).map(|s| s.mean_angle_deg).sum::<f64>()
            / samples.len().saturating_sub(1).max(1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    /// Samples of one period of σ(t) = η'' γ̇0 sin(ωt) + η' γ̇0 cos(ωt), the paper's linear response.
    fn synthetic(eta1: f64, eta2: f64, rate0: f64, gamma0: f64, n: usize) -> Vec<CycleSample> {
        let period = TAU * gamma0 / rate0;
        (0..=n)
            .map(|k| {
                let t = period * k as f64 / n as f64;
                let w = TAU * t / period;
                CycleSample {
                    time: t,
                    strain: gamma0 * w.sin(),
                    shear_rate: rate0 * w.cos(),
                    shear_stress: eta2 * rate0 * w.sin() + eta1 * rate0 * w.cos(),
                    packing_fraction: 0.8 + 0.01 * w.cos().abs(),
                    contact_number: 4.0,
                    nematic_order: 0.3,
                    mean_angle_deg: 10.0 + k as f64,
                }
            })
            .collect()
    }

    #[test]
    fn pure_sine_stress_gives_its_complex_viscosity() {
        let (rate0, gamma0) = (4.0 / PI * 0.1, 0.1);
        let c = cycle_averages(&synthetic(12.0, 5.0, rate0, gamma0, 60), rate0, gamma0);
        assert!((c.eta_prime - 12.0).abs() < 1e-9, "{}", c.eta_prime);
        assert!((c.eta_double_prime - 5.0).abs() < 1e-9, "{}", c.eta_double_prime);
        assert!((c.eta_abs - 13.0).abs() < 1e-9);
        // J' of the target: γ̇0 = (4/π) J'.
        assert!((c.viscous_number - 0.1).abs() < 1e-4, "{}", c.viscous_number);
        // μ' = η' γ̇0 ∫cos²/∫|cos| = η' γ̇0 π/4; μ'' = η'' γ̇0 (π/4) likewise (∫sin² / ∫|sin| γ0).
        assert!((c.mu_prime - 12.0 * rate0 * PI / 4.0).abs() < 1e-3 * c.mu_prime);
        assert!((c.mu_double_prime - 5.0 * rate0 * PI / 4.0).abs() < 1e-3 * c.mu_double_prime);
        // Shear-rate weighting: ⟨0.8 + 0.01|cos|⟩ weighted by |cos| = 0.8 + 0.01·π/4.
        assert!((c.packing_fraction - (0.8 + 0.01 * PI / 4.0)).abs() < 1e-4);
        assert!((c.contact_number - 4.0).abs() < 1e-12);
        // θ: the mean of samples 1..=60 of 10 + k, i.e. 10 + 30.5.
        assert!((c.mean_angle_deg - 40.5).abs() < 1e-12, "{}", c.mean_angle_deg);
    }
}
