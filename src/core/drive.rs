//! The shear drive (docs/MODEL.md, "Walls and drive"): none (settling), steady shear at a viscous
//! number J, or oscillatory shear with strain amplitude γ0 at a target J'.
//!
//! - Steady: γ̇ = J P/η_f.
//! - Oscillatory: γ(t) = γ0 sin ψ(t), γ̇(t) = γ̇0 cos ψ(t), with phase ψ = 2πt/T,
//!   γ̇0 = (4/π) J' P/η_f (so that the shear-rate-weighted J' of a cycle is the target) and
//!   period T = 2π γ0/γ̇0.
//!
//! The phase is kept as ψ_ref + 2π(t − t_ref)/T so that a live change of γ0 or J' keeps the phase
//! continuous instead of jumping.

use super::error::CoreError;
use super::units::{FLUID_VISCOSITY, PRESSURE};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// What drives the walls.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Drive {
    /// No shear: the packing settles under the imposed pressure.
    None,
    /// Steady shear at viscous number J = η_f γ̇/P.
    Steady {
        /// J.
        viscous_number: f64,
    },
    /// Oscillatory shear.
    Oscillatory {
        /// Strain amplitude γ0.
        strain_amplitude: f64,
        /// Target shear-rate-weighted viscous number J'.
        viscous_number: f64,
    },
}

impl Drive {
    /// Reject non-physical drives.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad = |field, value, allowed| Err(CoreError::Parameter { field, value, allowed });
        match *self {
            Drive::None => Ok(()),
            Drive::Steady { viscous_number } => {
                if !(viscous_number > 0.0 && viscous_number.is_finite()) {
                    return bad("viscous_number", viscous_number, "J > 0");
                }
                Ok(())
            }
            Drive::Oscillatory { strain_amplitude, viscous_number } => {
                if !(strain_amplitude > 0.0 && strain_amplitude.is_finite()) {
                    return bad("strain_amplitude", strain_amplitude, "γ0 > 0");
                }
                if !(viscous_number > 0.0 && viscous_number.is_finite()) {
                    return bad("viscous_number", viscous_number, "J' > 0");
                }
                Ok(())
            }
        }
    }

    /// Shear-rate amplitude: γ̇ for steady shear, γ̇0 = (4/π) J' P/η_f for oscillatory.
    pub fn shear_rate_amplitude(&self) -> f64 {
        match *self {
            Drive::None => 0.0,
            Drive::Steady { viscous_number } => viscous_number * PRESSURE / FLUID_VISCOSITY,
            Drive::Oscillatory { viscous_number, .. } => {
                4.0 / PI * viscous_number * PRESSURE / FLUID_VISCOSITY
            }
        }
    }

    /// The strain amplitude γ0 (oscillatory drives) and the viscous number J or J' (shear
    /// drives), as set.
    pub fn parameters(&self) -> (Option<f64>, Option<f64>) {
        match *self {
            Drive::None => (None, None),
            Drive::Steady { viscous_number } => (None, Some(viscous_number)),
            Drive::Oscillatory { strain_amplitude, viscous_number } => {
                (Some(strain_amplitude), Some(viscous_number))
            }
        }
    }

    /// Oscillation period T = 2π γ0/γ̇0 (None for non-oscillatory drives).
    pub fn period(&self) -> Option<f64> {
        match *self {
            Drive::Oscillatory { strain_amplitude, .. } => {
                Some(TAU * strain_amplitude / self.shear_rate_amplitude())
            }
            _ => None,
        }
    }

    /// Time (in η_f/P) from phase ψ = 0 (the start of the drive, not its current phase) until
    /// the accumulated strain γ_acc = ∫|γ̇| dt reaches `strain` ≥ 0; None without a drive.
    /// Oscillatory: each quarter period T/4 accumulates γ0, as γ0 sin ωτ in the quarters where
    /// |γ| grows and γ0 (1 − cos ωτ) where it shrinks (ω = 2π/T).
    pub fn time_to_accumulate(&self, strain: f64) -> Option<f64> {
        let strain = strain.max(0.0);
        match *self {
            Drive::None => None,
            Drive::Steady { .. } => Some(strain / self.shear_rate_amplitude()),
            Drive::Oscillatory { strain_amplitude: g0, .. } => {
                let period = self.period()?;
                let quarters = (strain / g0).floor();
                let rest = ((strain - quarters * g0) / g0).clamp(0.0, 1.0);
                let tau = if quarters % 2.0 == 0.0 { rest.asin() } else { (1.0 - rest).acos() };
                Some((quarters + tau / (0.5 * PI)) * 0.25 * period)
            }
        }
    }
}

/// The drive with its phase bookkeeping.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveState {
    /// The drive.
    pub drive: Drive,
    /// Time at which `phase_ref` and `strain_ref` hold.
    pub time_ref: f64,
    /// Oscillation phase ψ at `time_ref`.
    pub phase_ref: f64,
    /// Strain γ at `time_ref` (for steady shear).
    pub strain_ref: f64,
}

impl DriveState {
    /// A drive starting at time t with phase 0 and strain 0.
    pub fn new(drive: Drive, time: f64) -> Self {
        DriveState { drive, time_ref: time, phase_ref: 0.0, strain_ref: 0.0 }
    }

    /// Phase ψ(t) of an oscillatory drive (0 otherwise).
    pub fn phase(&self, time: f64) -> f64 {
        match self.drive.period() {
            Some(period) => self.phase_ref + TAU * (time - self.time_ref) / period,
            None => 0.0,
        }
    }

    /// Shear rate γ̇(t).
    pub fn shear_rate(&self, time: f64) -> f64 {
        match self.drive {
            Drive::None => 0.0,
            Drive::Steady { .. } => self.drive.shear_rate_amplitude(),
            Drive::Oscillatory { .. } => self.drive.shear_rate_amplitude() * self.phase(time).cos(),
        }
    }

    /// Imposed strain γ(t).
    pub fn strain(&self, time: f64) -> f64 {
        match self.drive {
            Drive::None => self.strain_ref,
            Drive::Steady { .. } => {
                self.strain_ref + self.drive.shear_rate_amplitude() * (time - self.time_ref)
            }
            Drive::Oscillatory { strain_amplitude, .. } => {
                strain_amplitude * self.phase(time).sin()
            }
        }
    }

    /// Switch to a new drive at time t, keeping the phase (and strain) continuous.
    pub fn change(&mut self, drive: Drive, time: f64) {
        let phase = self.phase(time);
        let strain = self.strain(time);
        self.drive = drive;
        self.time_ref = time;
        self.phase_ref = if matches!(drive, Drive::Oscillatory { .. }) { phase } else { 0.0 };
        self.strain_ref = strain;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oscillatory_rates_follow_model_md() {
        let d = Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 };
        let rate0 = d.shear_rate_amplitude();
        assert!((rate0 - 0.4 / PI).abs() < 1e-15);
        let period = d.period().unwrap();
        assert!((period - TAU * 0.1 / rate0).abs() < 1e-15);
        let s = DriveState::new(d, 0.0);
        assert!((s.shear_rate(0.0) - rate0).abs() < 1e-15);
        assert!((s.strain(period / 4.0) - 0.1).abs() < 1e-14);
        // The strain is the integral of the rate (midpoint rule over a quarter period).
        let n = 100000;
        let h = period / 4.0 / n as f64;
        let integral: f64 = (0..n).map(|k| s.shear_rate((k as f64 + 0.5) * h) * h).sum();
        assert!((integral - 0.1).abs() < 1e-9);
    }

    #[test]
    fn time_to_accumulate_inverts_the_accumulated_strain() {
        let d = Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 };
        let s = DriveState::new(d, 0.0);
        // γ_acc(t) by the midpoint rule, at the time the inversion gives.
        let accumulated = |t: f64| {
            let n = 200_000;
            let h = t / n as f64;
            (0..n).map(|k| s.shear_rate((k as f64 + 0.5) * h).abs() * h).sum::<f64>()
        };
        for strain in [0.01, 0.1, 0.15, 0.2, 0.25, 0.4, 0.73] {
            let t = d.time_to_accumulate(strain).unwrap();
            assert!((accumulated(t) - strain).abs() < 1e-8, "γ_acc = {strain}");
        }
        let steady = Drive::Steady { viscous_number: 0.1 };
        assert_eq!(steady.time_to_accumulate(0.5), Some(5.0));
        assert_eq!(Drive::None.time_to_accumulate(0.5), None);
    }

    #[test]
    fn live_change_keeps_the_phase() {
        let mut s =
            DriveState::new(Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 }, 0.0);
        let t = 1.234;
        let phase = s.phase(t);
        s.change(Drive::Oscillatory { strain_amplitude: 1.0, viscous_number: 0.1 }, t);
        assert!((s.phase(t) - phase).abs() < 1e-15);
    }
}
