//! Statistics of correlated series: the mean with its standard error from block averaging
//! (Flyvbjerg & Petersen 1989): the series is halved into pair-averaged blocks repeatedly; the
//! naive standard error of the block means grows while blocks are shorter than the correlation
//! time and plateaus beyond it. The largest estimate over levels with at least
//! [`MIN_BLOCKS`] blocks is reported, a conservative plateau estimate.

/// Levels with fewer blocks than this are too noisy to use.
pub const MIN_BLOCKS: usize = 8;

/// A mean with its standard error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Mean.
    pub mean: f64,
    /// Standard error of the mean (NaN for fewer than 2 values).
    pub stderr: f64,
    /// Number of values.
    pub samples: usize,
}

/// Mean and block-averaging standard error of `values`.
pub fn block_average(values: &[f64]) -> Estimate {
    let n = values.len();
    if n == 0 {
        return Estimate { mean: f64::NAN, stderr: f64::NAN, samples: 0 };
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Estimate { mean, stderr: f64::NAN, samples: n };
    }
    let naive = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64;
        (var / v.len() as f64).sqrt()
    };
    let mut best = naive(values);
    let mut blocks: Vec<f64> = values.to_vec();
    while blocks.len() / 2 >= MIN_BLOCKS {
        blocks = blocks.chunks_exact(2).map(|c| 0.5 * (c[0] + c[1])).collect();
        best = best.max(naive(&blocks));
    }
    Estimate { mean, stderr: best, samples: n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::rng::Rng;

    #[test]
    fn white_noise_error_is_sigma_over_sqrt_n() {
        let mut rng = Rng::new(1);
        let v: Vec<f64> = (0..4096).map(|_| rng.uniform() - 0.5).collect();
        let e = block_average(&v);
        let sigma = (1.0f64 / 12.0).sqrt();
        let expect = sigma / 4096f64.sqrt();
        assert!(e.mean.abs() < 4.0 * expect);
        assert!(e.stderr > 0.7 * expect && e.stderr < 1.6 * expect, "{} vs {expect}", e.stderr);
    }

    #[test]
    fn correlated_noise_gets_a_larger_error() {
        // AR(1) with correlation 0.95: the true error is √((1+ρ)/(1−ρ)) ≈ 6.2× the naive one.
        let mut rng = Rng::new(2);
        let mut x = 0.0;
        let v: Vec<f64> = (0..1 << 15)
            .map(|_| {
                x = 0.95 * x + (rng.uniform() - 0.5);
                x
            })
            .collect();
        let e = block_average(&v);
        let m = e.mean;
        let var = v.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
        let naive = (var / v.len() as f64).sqrt();
        assert!(e.stderr > 4.0 * naive, "{} vs naive {naive}", e.stderr);
    }
}
