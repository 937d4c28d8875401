//! Steady-state statistics of one task's time series: the mean over the window and its
//! batch-means standard error ([`mean_and_error`]), the per-task [`Steady`] averages of
//! `run.json` ([`steady`]), and the mean and error over seeds ([`over_seeds`]).

use crate::formats::run::Steady;
use crate::observables::Sample;

/// Mean and batch-means standard error (10 batches) of a time series; 0 error if too short.
pub fn mean_and_error(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let batches = 10;
    if n < 2 * batches {
        return (mean, 0.0);
    }
    let size = n / batches;
    let means: Vec<f64> = (0..batches)
        .map(|b| x[b * size..(b + 1) * size].iter().sum::<f64>() / size as f64)
        .collect();
    let bm = means.iter().sum::<f64>() / batches as f64;
    let var = means.iter().map(|m| (m - bm) * (m - bm)).sum::<f64>() / (batches - 1) as f64;
    (mean, (var / batches as f64).sqrt())
}

/// Mean and standard error over seeds, `sqrt(var / n)` with the n - 1 variance; with a single
/// seed its own error `single_err`.
pub fn over_seeds(values: &[f64], single_err: f64) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, single_err);
    }
    let var = values.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Steady-state averages over the samples with tau >= `from`.
pub fn steady(samples: &[Sample], from: f64) -> Steady {
    let w: Vec<&Sample> = samples.iter().filter(|s| s.tau >= from).collect();
    let (temperature, temperature_err) =
        mean_and_error(&w.iter().map(|s| s.temperature).collect::<Vec<_>>());
    let mut a = [0.0; 4];
    let mut a_err = [0.0; 4];
    for k in 0..4 {
        (a[k], a_err[k]) = mean_and_error(&w.iter().map(|s| s.a[k]).collect::<Vec<_>>());
    }
    let rate = match (w.first(), w.last()) {
        (Some(f), Some(l)) if l.t > f.t => (l.tau - f.tau) / (l.t - f.t),
        _ => f64::NAN,
    };
    Steady {
        samples: w.len(),
        temperature,
        temperature_err,
        a,
        a_err,
        collisions_per_particle_per_time: rate,
    }
}
