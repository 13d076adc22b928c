//! The statistics of the reports: mean and standard error, and bootstrapped confidence
//! intervals.

use host_sim::rng::Rng;

/// Mean and standard error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanSe {
    /// The mean.
    pub mean: f64,
    /// Its standard error (0 for fewer than two values).
    pub se: f64,
}

/// Mean and standard error of `xs`.
pub fn mean_se(xs: &[f64]) -> MeanSe {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let se = if xs.len() > 1 {
        (xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)).sqrt() / n.sqrt()
    } else {
        0.0
    };
    MeanSe { mean, se }
}

/// A bootstrapped 95 % confidence interval of the mean of `xs` (percentile method).
pub fn bootstrap_ci(xs: &[f64], resamples: usize, seed: u64) -> (f64, f64) {
    let mut rng = Rng::stream(seed, 7);
    let n = xs.len();
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| {
            (0..n)
                .map(|_| xs[(rng.next_u64() % n as u64) as usize])
                .sum::<f64>()
                / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| means[((q * (resamples - 1) as f64).round() as usize).min(resamples - 1)];
    (at(0.025), at(0.975))
}
