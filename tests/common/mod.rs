//! Helpers shared by integration tests: the GPU skip rule, the two-path comparison of long
//! heated runs (tests/stress_gpu.rs, tests/heated.rs) and the drive to inelastic collapse
//! (tests/stress.rs, tests/free_flight.rs); `engines`: the checks of the asynchronous engines;
//! `stages`: the GPU stage tests' adapter and test states; `files`: quiet run options and PNG
//! statistics for the tests that run scenes and draw figures.
#![allow(dead_code)]

pub mod engines;
pub mod files;
pub mod stages;

use std::path::Path;
use std::sync::Arc;

use granular::formats::files::read_csv_rows;
use granular::formats::series::TimeseriesRow;
use granular::run::{Control, RunOptions, run_scene};
use granular::scene::Scene;
use granular::stages::gpu;

/// The bound on each segment's difference and on the slope, in standard errors.
pub const Z: f64 = 3.5;

/// The shape of one two-path comparison (heated, e = 0.9, started at T_ss).
pub struct Case {
    pub n: usize,
    pub seeds: u64,
    pub tau: f64,
    pub settle: f64,
    pub segments: usize,
    pub threads: usize,
    /// The kick interval (None: the `quick` preset's, 1.0) and the regime of the synchronised
    /// engine every task must have run in at its end (None: not checked).
    pub dt: Option<f64>,
    pub regime: Option<&'static str>,
}

/// `(tau, T, a2)` of every sample of every task of a finished run, one list per seed.
fn series(dir: &Path) -> Vec<Vec<[f64; 3]>> {
    let mut tasks: Vec<_> = std::fs::read_dir(dir.join("tasks"))
        .unwrap()
        .map(|d| d.unwrap().path())
        .collect();
    tasks.sort();
    tasks
        .iter()
        .map(|t| {
            read_csv_rows::<TimeseriesRow>(&t.join("timeseries.csv"))
                .unwrap()
                .iter()
                .map(|r| [r.tau, r.temperature, r.a2])
                .collect()
        })
        .collect()
}

/// Per seed, the mean of column `col` (1: T, 2: a2) over each of the equal segments of
/// [settle, tau).
fn segment_means(s: &[Vec<[f64; 3]>], c: &Case, col: usize) -> Vec<Vec<f64>> {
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
                        .filter(|p| p[0] >= lo && p[0] < hi)
                        .map(|p| p[col])
                        .collect();
                    assert!(w.len() > 10, "segment {k} has {} samples", w.len());
                    w.iter().sum::<f64>() / w.len() as f64
                })
                .collect()
        })
        .collect()
}

/// Segment means of T and of a2 of one path.
fn run(c: &Case, backend: &str) -> [Vec<Vec<f64>>; 2] {
    let mut sets = vec![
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
    ];
    if let Some(dt) = c.dt {
        sets.push(format!("thermostat.dt={dt}"));
    }
    let scene = Scene::preset("quick")
        .unwrap()
        .with_overrides(&sets)
        .unwrap();
    // One directory per case: tests of one binary run concurrently in one process.
    let dt = c.dt.map_or("default".to_string(), |dt| dt.to_string());
    let dir = std::env::temp_dir().join(format!(
        "granular-drift-{}-{}-dt{dt}-{backend}",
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
    let s = series(&dir);
    if let Some(want) = c.regime {
        for t in std::fs::read_dir(dir.join("tasks")).unwrap() {
            let json = std::fs::read_to_string(t.unwrap().path().join("run.json")).unwrap();
            let run: granular::formats::run::RunJson = serde_json::from_str(&json).unwrap();
            let granular::formats::run::EngineCounters::Synchronised { last_regime, .. } =
                run.engine
            else {
                panic!("{backend}: a heated task on another engine than the synchronised one");
            };
            assert_eq!(
                serde_json::to_value(last_regime).unwrap(),
                want,
                "{backend}: the engine's regime"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    [segment_means(&s, c, 1), segment_means(&s, c, 2)]
}

/// Seed average of each segment.
fn average(v: &[Vec<f64>]) -> Vec<f64> {
    let s = v.len() as f64;
    (0..v[0].len())
        .map(|k| v.iter().map(|x| x[k]).sum::<f64>() / s)
        .collect()
}

/// Run `c` on backends `a` and `b` and assert that neither T nor a2 of `b` drifts from `a`'s
/// (module doc of tests/stress_gpu.rs for the statistics). Skips without a GPU.
pub fn compare_paths(c: &Case, a: &str, b: &str) {
    if !gpu_available() {
        return;
    }
    let [ta, aa] = run(c, a);
    let [tb, ab] = run(c, b);
    check(c, "T", &ta, &tb);
    check(c, "a2", &aa, &ab);
}

fn check(c: &Case, what: &str, f64_path: &[Vec<f64>], f32_path: &[Vec<f64>]) {
    let (m64, m32) = (average(f64_path), average(f32_path));
    // Pooled variance of the per-seed segment means about their segment's seed average.
    let mut ss = 0.0;
    for (v, m) in [(f64_path, &m64), (f32_path, &m32)] {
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
            "{what} segment {k} (tau {:.0}..{:.0}): first path {:.6}, second {:.6}, diff {:+.2e} = {:+.2} sigma",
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
    let t_mean = (m64.iter().sum::<f64>() / m).abs();
    eprintln!(
        "{what}: N = {}, {} seeds, tau {}: sigma(diff) per segment {sigma_d:.2e} ({:.3}% of the mean), worst {worst:.2} sigma; drift of the difference: {:+.2e} +- {:.2e} per collision ({:+.2} sigma), {:+.4}% +- {:.4}% of the mean over the window",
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
    assert!(sigma_d.is_finite() && sigma_d >= 0.0);
    if sigma_d == 0.0 {
        // Bit-identical paths (the GPU f64 kick can equal the CPU's exactly).
        assert_eq!(m64, m32, "{what}: zero spread but different means");
        return;
    }
    assert!(
        worst < Z,
        "{what}: a segment's difference is {worst:.2} sigma"
    );
    assert!(
        (slope / slope_err).abs() < Z,
        "{what}: the difference drifts by {slope:.2e} +- {slope_err:.2e} per collision"
    );
}

/// Whether a GPU adapter is available; without one, prints why and returns false, or fails if
/// `GRANULAR_REQUIRE_GPU=1` (CI, with lavapipe).
pub fn gpu_available() -> bool {
    match gpu::GpuStages::new(gpu::GpuOptions::default()) {
        Ok(_) => true,
        Err(e) => {
            assert!(
                std::env::var("GRANULAR_REQUIRE_GPU").as_deref() != Ok("1"),
                "GRANULAR_REQUIRE_GPU=1 but no GPU: {e:#}"
            );
            eprintln!("skipping GPU test: {e:#}");
            false
        }
    }
}

/// Advance a gas of number density `density` in steps of 0.2 mean free times, rescaling it to T = 1 whenever it has
/// cooled below 1e-6, until the engine fails; returns its error (panics if it has not failed
/// by tau = 100).
pub fn drive_to_collapse<E>(
    s: &mut granular::state::State,
    density: f64,
    mut advance: impl FnMut(&mut granular::state::State, f64) -> Result<(), E>,
) -> E {
    loop {
        let h = 0.2 / granular::theory::omega_maxwell(density, s.temperature());
        if let Err(e) = advance(s, h) {
            return e;
        }
        assert!(s.tau() < 100.0, "no collapse by tau = 100");
        if s.temperature() < 1e-6 {
            s.remove_mean_velocity();
            s.scale_velocities((1.0 / s.temperature()).sqrt());
        }
    }
}
