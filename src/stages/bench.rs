//! Timing of the stages: the benchmark's velocities and kicks, medians of repeated calls, the
//! fused step's time (what `Backend::Auto` measures) and its traffic. The rows of `granular
//! bench stages` are built from these in `bench::stages` (feature `cli`).
//! Times are medians over repetitions (robust to a machine shared with other work).

use super::gpu::GpuStages;
use super::{KickParams, NoiseLaw, Stages};
use crate::geometry::Vec3;
use crate::philox::{self, Stream};
use anyhow::Result;
use std::time::Instant;

/// Random non-zero velocities (components uniform in [-1, 1) plus a drift, so the COM reset has
/// work) and permuted ids, deterministic in `n`.
pub fn test_state(n: usize) -> (Vec<Vec3>, Vec<u32>) {
    let vel = (0..n as u32)
        .map(|i| {
            let w = philox::draw(77, Stream::Test, 0, i);
            [
                2.0 * philox::centered_uniform(w[0]) + 0.01,
                2.0 * philox::centered_uniform(w[1]) - 0.02,
                2.0 * philox::centered_uniform(w[2]) + 0.03,
            ]
        })
        .collect();
    let ids = (0..n as u32).rev().collect();
    (vel, ids)
}

/// The kick used by the benchmark: the study's r = 0.001 with dt = 1, uniform xi.
pub fn bench_kick(step: u64) -> KickParams {
    KickParams {
        seed: 2024,
        step,
        amplitude: KickParams::amplitude_for(1e-3, 1.0),
        noise: NoiseLaw::Uniform,
    }
}

/// Median seconds per call of `f`, after one warm-up call; repetitions fill ~0.3 s (3 to 50).
pub(crate) fn median_seconds(mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let t0 = Instant::now();
    f()?;
    let first = t0.elapsed().as_secs_f64();
    let reps = ((0.3 / first.max(1e-6)).ceil() as usize).clamp(3, 50);
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps {
        let s = Instant::now();
        f()?;
        t.push(s.elapsed().as_secs_f64());
    }
    t.sort_by(f64::total_cmp);
    Ok(t[reps / 2])
}

/// Median seconds of one fused step (moments + kick + COM) of `stages` at `n` particles, over
/// `reps` calls after a warm-up (used by `Backend::Auto`).
pub(crate) fn time_fused_step(stages: &mut dyn Stages, n: usize, reps: usize) -> Result<f64> {
    let (mut vel, ids) = test_state(n);
    let mut step = 0;
    stages.step(&mut vel, &ids, Some(&bench_kick(step)), true)?;
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps.max(1) {
        step += 1;
        let s = Instant::now();
        stages.step(&mut vel, &ids, Some(&bench_kick(step)), true)?;
        t.push(s.elapsed().as_secs_f64());
    }
    t.sort_by(f64::total_cmp);
    Ok(t[t.len() / 2])
}

/// Bytes uploaded by one fused step with a kick: velocities, ids, parameter block.
pub(crate) fn step_upload_bytes(g: &GpuStages, n: usize) -> u64 {
    (3 * n * g.precision().bytes() + 4 * n + 48) as u64
}

/// Bytes downloaded by one fused step with a kick and moments: velocities and moment partials.
pub(crate) fn step_download_bytes(g: &GpuStages, n: usize) -> u64 {
    let rs = g.precision().bytes();
    let v = (3 * n * rs) as u64;
    v.div_ceil(8) * 8 + (n.div_ceil(super::CHUNK) * 5 * rs) as u64
}
