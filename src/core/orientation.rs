//! The orientational order of a set of particle directions: the nematic order S2 = |⟨e^{2iθ}⟩|
//! and the mean direction angle θ_{e·ŷ} (docs/MODEL.md, "Measurements").
//!
//! It lives in the core, not in `measure`, because a core preparation needs it: the pre-shear
//! runs until S2 and θ stop drifting ([`preparation`](super::preparation)).
//! `measure::instant::orientation` applies it to the particles of the measuring window.

use std::f64::consts::SQRT_2;

/// (S2, θ_{e·ŷ} in degrees) of unit directions e = (cos θ, sin θ).
///
/// S2 = √(⟨cos 2θ⟩² + ⟨sin 2θ⟩²); θ_{e·ŷ} is the mean angle between the director and ŷ, each
/// e taken with e_y ≥ 0 (an ellipse's axis has no head), in (−90°, 90°], positive towards +x.
/// An empty set gives (0, 0).
pub fn orientation_order(directions: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let (mut c2, mut s2, mut angle, mut n) = (0.0, 0.0, 0.0, 0usize);
    for (mut ex, mut ey) in directions {
        // e^{2iθ} = (c² − s², 2cs).
        c2 += ex * ex - ey * ey;
        s2 += 2.0 * ex * ey;
        if ey < 0.0 || (ey == 0.0 && ex < 0.0) {
            ex = -ex;
            ey = -ey;
        }
        angle += ex.atan2(ey);
        n += 1;
    }
    if n == 0 {
        return (0.0, 0.0);
    }
    let n = n as f64;
    (((c2 / n).powi(2) + (s2 / n).powi(2)).sqrt(), (angle / n).to_degrees())
}

/// The pre-shear's no-drift test splits its window into this many blocks (half in each half).
pub const STEADY_BLOCKS: usize = 10;
/// Samples of S2 and θ per block.
pub const STEADY_SAMPLES_PER_BLOCK: usize = 10;

/// Block means of S2 and θ along a pre-shear, and the no-drift test on their last window of
/// [`STEADY_BLOCKS`] blocks.
#[derive(Clone, Debug, Default)]
pub struct OrientationDrift {
    /// Completed blocks' (mean S2, mean θ).
    blocks: Vec<(f64, f64)>,
    /// Sums of the block being filled, and its sample count.
    sum: (f64, f64),
    samples: usize,
}

impl OrientationDrift {
    /// Add a sample of (S2, θ).
    pub fn add(&mut self, s2: f64, theta: f64) {
        self.sum.0 += s2;
        self.sum.1 += theta;
        self.samples += 1;
        if self.samples == STEADY_SAMPLES_PER_BLOCK {
            let k = self.samples as f64;
            self.blocks.push((self.sum.0 / k, self.sum.1 / k));
            self.sum = (0.0, 0.0);
            self.samples = 0;
        }
    }

    /// Whether the last [`STEADY_BLOCKS`] blocks show no drift of S2 or θ: for each, the means
    /// of the two halves agree within two standard errors of their difference, taken as √2 ×
    /// the second half's (the candidate steady state's) block error — the rule of
    /// docs/validation/steady_curves.py; the first half's own scatter is not used, because a
    /// rise within it (the start of a pre-shear) makes it as large as the rise — and the slope
    /// of a straight line through the block means is within twice its standard error of zero.
    pub fn steady(&self) -> bool {
        if self.blocks.len() < STEADY_BLOCKS {
            return false;
        }
        let last = &self.blocks[self.blocks.len() - STEADY_BLOCKS..];
        let (first, second) = last.split_at(STEADY_BLOCKS / 2);
        let flat = |pick: fn(&(f64, f64)) -> f64| {
            let (m1, _) = mean_and_error(first.iter().map(pick));
            let (m2, e2) = mean_and_error(second.iter().map(pick));
            let (slope, slope_err) = slope_and_error(last.iter().map(pick));
            (m1 - m2).abs() <= 2.0 * SQRT_2 * e2 && slope.abs() <= 2.0 * slope_err
        };
        flat(|b| b.0) && flat(|b| b.1)
    }
}

/// Least-squares slope of values against their index, and its standard error (from the
/// residuals, n − 2 degrees of freedom).
fn slope_and_error(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = values.clone().count() as f64;
    let xm = (n - 1.0) / 2.0;
    let ym = values.clone().sum::<f64>() / n;
    let sxx: f64 = (0..n as usize).map(|k| (k as f64 - xm).powi(2)).sum();
    let sxy: f64 = values.clone().enumerate().map(|(k, y)| (k as f64 - xm) * (y - ym)).sum();
    let slope = sxy / sxx;
    let ss: f64 = values.enumerate().map(|(k, y)| (y - ym - slope * (k as f64 - xm)).powi(2)).sum();
    (slope, (ss / (n - 2.0) / sxx).sqrt())
}

/// Mean and standard error of the mean of a few values.
fn mean_and_error(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    let var = values.map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_directions_are_fully_ordered_and_a_cross_is_not() {
        let t = 30f64.to_radians();
        let (s2, theta) = orientation_order([(t.cos(), t.sin()), (-t.cos(), -t.sin())].into_iter());
        assert!((s2 - 1.0).abs() < 1e-12);
        // e = (cos 30°, sin 30°) is 60° from ŷ towards +x.
        assert!((theta - 60.0).abs() < 1e-9, "{theta}");
        let (s2, _) = orientation_order([(1.0, 0.0), (0.0, 1.0)].into_iter());
        assert!(s2.abs() < 1e-12);
        assert_eq!(orientation_order(std::iter::empty()), (0.0, 0.0));
    }

    /// A noisy plateau passes once a window has filled; a drift as slow as the frictional
    /// pre-shear's fall after its overshoot (S2 0.86 → 0.81 over strain 10) does not.
    #[test]
    fn the_no_drift_test_passes_a_plateau_and_fails_a_drift() {
        let samples = STEADY_BLOCKS * STEADY_SAMPLES_PER_BLOCK;
        let noise = |k: usize| 0.01 * ((k as f64 * 12.9898).sin() * 43758.5453).fract();
        let mut flat = OrientationDrift::default();
        let mut drifting = OrientationDrift::default();
        for k in 0..samples {
            assert!(!flat.steady(), "steady before a window has filled (sample {k})");
            flat.add(0.81 + noise(k), 48.0 + 100.0 * noise(k));
            let s = k as f64 / samples as f64;
            drifting.add(0.86 - 0.05 * s + noise(k), 54.0 - 6.0 * s + 100.0 * noise(k));
        }
        assert!(flat.steady());
        assert!(!drifting.steady());
        // A rise to a plateau within the window (the start of a pre-shear: S2 0.47 → 0.87 over
        // its first fifth, flat after) fails, although the halves' means agree within the
        // first half's large scatter.
        let mut rising = OrientationDrift::default();
        for k in 0..samples {
            let s = (k as f64 / samples as f64 * 5.0).min(1.0);
            rising.add(0.47 + 0.4 * s + noise(k), 20.0 + 35.0 * s + 100.0 * noise(k));
        }
        assert!(!rising.steady());
        // θ alone drifting also fails.
        let mut turning = OrientationDrift::default();
        for k in 0..samples {
            turning.add(0.81 + noise(k), 40.0 + 10.0 * k as f64 / samples as f64 + noise(k));
        }
        assert!(!turning.steady());
    }
}
