//! Long heated runs on the GPU f32 path against the CPU f64 path: the f32 path rounds every
//! velocity to f32 at each step's upload (relative 2^-24) and sums the moments in f32 blocks; any
//! systematic effect of that round-off would show as a drift of T away from the f64 path's as the
//! run goes on. Both runs are the same scene (same seeds, same initial states, same noise), but
//! chaos decorrelates them within a few collisions, so they are two independent samples of the
//! same process and their difference is judged against its standard error.
//!
//! Statistics: the steady window is cut into M segments much longer than T's correlation time
//! (~ 2 / (1 - e^2) = 10.5 collisions per particle at e = 0.9). For each (path, seed, segment)
//! the mean T is one value; the variance of those values about their segment's mean, pooled over
//! segments and both paths (2 M (S - 1) degrees of freedom), gives the standard error of a
//! segment's seed average, sigma = sqrt(var / S), and of a difference, sqrt(2) sigma. Every
//! segment's difference must be within z = 3.5 of those (two-sided 4.7e-4 per segment, below
//! 0.5% for the whole test with M <= 10); so must the slope of the difference against tau over
//! the window (weighted least squares, its error from the same sigma). The seeds are fixed, so
//! the outcome is deterministic. The two runs draw the same kicks and start alike, so the early
//! samples and the xi^2 part of the heating are positively correlated between them: that makes
//! the true error of a difference smaller than sqrt(2) sigma, so the bound is conservative.
//! Skipped without a GPU adapter unless GRANULAR_REQUIRE_GPU=1.
//!
//! Heavy case: `cargo test --release --test stress_gpu -- --ignored --nocapture`.

mod common;

use std::path::Path;
use std::sync::Arc;

use granular::run::{Control, RunOptions, run_scene};
use granular::scene::Scene;

const Z: f64 = 3.5;

/// The shape of one comparison.
struct Case {
    n: usize,
    seeds: u64,
    tau: f64,
    settle: f64,
    segments: usize,
    threads: usize,
}

/// `(tau, T)` of every sample of every task of a finished run, one list per seed.
fn series(dir: &Path) -> Vec<Vec<(f64, f64)>> {
    let mut tasks: Vec<_> = std::fs::read_dir(dir.join("tasks"))
        .unwrap()
        .map(|d| d.unwrap().path())
        .collect();
    tasks.sort();
    tasks
        .iter()
        .map(|t| {
            let text = std::fs::read_to_string(t.join("timeseries.csv")).unwrap();
            text.lines()
                .skip(1)
                .map(|l| {
                    let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                    (f[2], f[3])
                })
                .collect()
        })
        .collect()
}

/// Per seed, the mean T of each of `m` equal segments of [settle, tau).
fn segment_means(s: &[Vec<(f64, f64)>], c: &Case) -> Vec<Vec<f64>> {
    let width = (c.tau - c.settle) / c.segments as f64;
    s.iter()
        .map(|samples| {
            (0..c.segments)
                .map(|k| {
                    let (lo, hi) = (
                        c.settle + k as f64 * width,
                        c.settle + (k + 1) as f64 * width,
                    );
                    let w: Vec<f64> = samples
                        .iter()
                        .filter(|p| p.0 >= lo && p.0 < hi)
                        .map(|p| p.1)
                        .collect();
                    assert!(w.len() > 10, "segment {k} has {} samples", w.len());
                    w.iter().sum::<f64>() / w.len() as f64
                })
                .collect()
        })
        .collect()
}

fn run(c: &Case, backend: &str) -> Vec<Vec<f64>> {
    let scene = Scene::preset("quick")
        .unwrap()
        .with_overrides(&[
            format!("name=drift-{backend}"),
            format!("system.n={}", c.n),
            "initial.velocities=\"gaussian\"".into(),
            "initial.scale=0.0435".into(),
            "relaxation.tau=0".into(),
            "run.restitution=[0.9]".into(),
            format!("run.tau={}", c.tau),
            format!("sampling.steady_from_tau={}", c.settle),
            "sampling.vdf_at_tau=[]".into(),
            format!("seeds.count={}", c.seeds),
            format!("execution.backend=\"{backend}\""),
            format!("execution.threads={}", c.threads),
        ])
        .unwrap();
    let dir = std::env::temp_dir().join(format!(
        "granular-drift-{}-{}-{backend}",
        std::process::id(),
        c.n
    ));
    std::fs::remove_dir_all(&dir).ok();
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    run_scene(&scene, &dir, &opts, Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    let means = segment_means(&series(&dir), c);
    std::fs::remove_dir_all(&dir).ok();
    means
}

/// Seed average of each segment.
fn average(v: &[Vec<f64>]) -> Vec<f64> {
    let s = v.len() as f64;
    (0..v[0].len())
        .map(|k| v.iter().map(|x| x[k]).sum::<f64>() / s)
        .collect()
}

fn compare(c: &Case) {
    if !common::gpu_available() {
        return;
    }
    let f64_path = run(c, "cpu");
    let f32_path = run(c, "gpu-f32");
    let (m64, m32) = (average(&f64_path), average(&f32_path));
    // Pooled variance of the per-seed segment means about their segment's seed average.
    let mut ss = 0.0;
    for (v, m) in [(&f64_path, &m64), (&f32_path, &m32)] {
        for seed in v {
            ss += seed
                .iter()
                .zip(m)
                .map(|(x, m)| (x - m) * (x - m))
                .sum::<f64>();
        }
    }
    let dof = 2 * c.segments * (c.seeds as usize - 1);
    let sigma_d = (2.0 * ss / dof as f64 / c.seeds as f64).sqrt();
    let width = (c.tau - c.settle) / c.segments as f64;
    let mut worst: f64 = 0.0;
    let (mut sx, mut sxx, mut sxy, mut sy) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..c.segments {
        let d = m32[k] - m64[k];
        let x = c.settle + (k as f64 + 0.5) * width;
        eprintln!(
            "segment {k} (tau {:.0}..{:.0}): T f64 {:.6}, f32 {:.6}, diff {:+.2e} = {:+.2} sigma",
            x - 0.5 * width,
            x + 0.5 * width,
            m64[k],
            m32[k],
            d,
            d / sigma_d
        );
        worst = worst.max((d / sigma_d).abs());
        (sx, sxx, sxy, sy) = (sx + x, sxx + x * x, sxy + x * d, sy + d);
    }
    let m = c.segments as f64;
    let det = m * sxx - sx * sx;
    let slope = (m * sxy - sx * sy) / det;
    let slope_err = sigma_d * (m / det).sqrt();
    let t_mean = m64.iter().sum::<f64>() / m;
    eprintln!(
        "N = {}, {} seeds, tau {}: sigma(diff) per segment {sigma_d:.2e} ({:.3}% of T), worst {worst:.2} sigma; drift of f32 - f64: {:+.2e} +- {:.2e} per collision ({:+.2} sigma), {:+.4}% +- {:.4}% of T over the window",
        c.n,
        c.seeds,
        c.tau,
        100.0 * sigma_d / t_mean,
        slope,
        slope_err,
        slope / slope_err,
        100.0 * slope * (c.tau - c.settle) / t_mean,
        100.0 * slope_err * (c.tau - c.settle) / t_mean
    );
    assert!(sigma_d > 0.0 && sigma_d / t_mean < 0.05);
    assert!(
        worst < Z,
        "a segment's f32 - f64 difference is {worst:.2} sigma"
    );
    assert!(
        (slope / slope_err).abs() < Z,
        "f32 - f64 drifts by {slope:.2e} +- {slope_err:.2e} per collision"
    );
}

/// CI: N = 1000, 4 seeds, 300 collisions per particle at e = 0.9 and the default dt (~10^4 kicks
/// per seed), 5 segments of 59.
#[test]
fn f32_gpu_path_does_not_drift_from_the_f64_cpu_path() {
    compare(&Case {
        n: 1000,
        seeds: 4,
        tau: 300.0,
        settle: 5.0,
        segments: 5,
        threads: 2,
    });
}

/// Heavy: N = 2000, 4 seeds, 2000 collisions per particle (twice the study's run, ~6.6e4 kicks
/// per seed), 10 segments of 199.5.
#[test]
#[ignore]
fn f32_gpu_path_does_not_drift_in_a_long_run() {
    compare(&Case {
        n: 2000,
        seeds: 4,
        tau: 2000.0,
        settle: 5.0,
        segments: 10,
        threads: 2,
    });
}
