//! Forward/backward half-cycle stress statistics (the paper's Fig. 4 and its SI): per cycle, the
//! mean |σ| while shearing along the initial mean orientation ("forward") and against it
//! ("backward"), and their normalised difference.
//!
//! The forward direction is the sign of the initial mean angle θ_{e·ŷ}: after a pre-shear at
//! γ̇ > 0 the ellipses lean towards +x (θ_{e·ŷ} > 0), and shearing with γ̇ > 0 is shearing along
//! them. A run whose initial mean angle is 0 has no forward direction; γ̇ > 0 is taken.

use super::cycle::CycleSample;

/// Half-cycle stress statistics of one cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfCycleStress {
    /// Mean |σ| over the forward half.
    pub forward: f64,
    /// Mean |σ| over the backward half.
    pub backward: f64,
    /// (forward − backward) / ((forward + backward)/2).
    pub asymmetry: f64,
}

/// Forward direction (+1 or −1) from the initial mean angle θ_{e·ŷ} in degrees.
pub fn forward_sign(initial_mean_angle_deg: f64) -> f64 {
    if initial_mean_angle_deg < 0.0 { -1.0 } else { 1.0 }
}

/// Statistics of one cycle's samples (equally spaced in time).
pub fn half_cycle_stress(samples: &[CycleSample], forward: f64) -> HalfCycleStress {
    let mean_abs = |sign: f64| {
        let (sum, n) = samples
            .iter()
            .filter(|s| s.shear_rate * sign > 0.0)
            .fold((0.0, 0usize), |(a, n), s| (a + s.shear_stress.abs(), n + 1));
        if n == 0 { f64::NAN } else { sum / n as f64 }
    };
    let f = mean_abs(forward);
    let b = mean_abs(-forward);
    HalfCycleStress { forward: f, backward: b, asymmetry: (f - b) / (0.5 * (f + b)) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn asymmetric_response_is_measured() {
        // |σ| = 2 while γ̇ > 0 and 1 while γ̇ < 0.
        let samples: Vec<CycleSample> = (0..60)
            .map(|k| {
                let w = TAU * (k as f64 + 0.5) / 60.0;
                let rate = w.cos();
                CycleSample {
                    time: k as f64,
                    strain: w.sin(),
                    shear_rate: rate,
                    shear_stress: if rate > 0.0 { 2.0 } else { -1.0 },
                    packing_fraction: 0.8,
                    contact_number: 4.0,
                    nematic_order: 0.3,
                    mean_angle_deg: 0.0,
                }
            })
            .collect();
        let h = half_cycle_stress(&samples, forward_sign(30.0));
        assert_eq!((h.forward, h.backward), (2.0, 1.0));
        assert!((h.asymmetry - 2.0 / 3.0).abs() < 1e-12);
        let h = half_cycle_stress(&samples, forward_sign(-30.0));
        assert_eq!((h.forward, h.backward), (1.0, 2.0));
    }
}
