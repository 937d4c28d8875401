//! Long heated runs on the GPU f32 path against the CPU f64 path, T and a2: the f32 path rounds every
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
//! ~1% for the whole test with M <= 10 and two observables); so must the slope of the difference against tau over
//! the window (weighted least squares, its error from the same sigma). The seeds are fixed, so
//! the outcome is deterministic. The two runs draw the same kicks and start alike, so the early
//! samples and the xi^2 part of the heating are positively correlated between them: that makes
//! the true error of a difference smaller than sqrt(2) sigma, so the bound is conservative.
//! Skipped without a GPU adapter unless GRANULAR_REQUIRE_GPU=1.
//!
//! Heavy case: `cargo test --release --test stress_gpu -- --ignored --nocapture`.

mod common;

use common::Case;

/// CI: N = 1000, 4 seeds, 300 collisions per particle at e = 0.9 and the default dt (~10^4 kicks
/// per seed), 5 segments of 59.
#[test]
fn f32_gpu_path_does_not_drift_from_the_f64_cpu_path() {
    common::compare_paths(
        &Case {
            n: 1000,
            seeds: 4,
            tau: 300.0,
            settle: 5.0,
            segments: 5,
            threads: 2,
            dt: None,
            regime: None,
        },
        "cpu",
        "gpu-f32",
    );
}

/// Heavy: N = 2000, 4 seeds, 2000 collisions per particle (twice the study's run, ~6.6e4 kicks
/// per seed), 10 segments of 199.5.
#[test]
#[ignore]
fn f32_gpu_path_does_not_drift_in_a_long_run() {
    common::compare_paths(
        &Case {
            n: 2000,
            seeds: 4,
            tau: 2000.0,
            settle: 5.0,
            segments: 10,
            threads: 1,
            dt: None,
            regime: None,
        },
        "cpu",
        "gpu-f32",
    );
}
