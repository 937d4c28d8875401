//! `granular bench dsmc`: the cost of the DSMC per collision on one core, as JSON lines.
//!
//! Three modes: `elastic` (a Maxwellian at T = 1, e = 1, advanced in calls of 4 mean free
//! times, as the relaxation does), `kicked` (e at the steady temperature of the study's
//! thermostat, kicked every `kick_dt` by the real CPU stages on one thread, then advanced by
//! the DSMC: the cost per collision includes the kicks) and `continuum` (`kick_dt = 0`: the
//! Wiener thermostat inside the DSMC, advanced in calls of half a mean free time, as a run
//! with `sampling.interval_tau = 1` does).

use std::time::Instant;

use anyhow::Result;
use serde::Serialize;

use super::{Dsmc, DsmcConfig, max_speed2};
use crate::init::{InitConfig, Placement, VelocityLaw, initial_state};
use crate::noise::{KickParams, NoiseLaw};
use crate::philox::Stream;
use crate::stages::{CpuStages, Stages};
use crate::theory::{heating_rate, omega_maxwell, steady_temperature, white_noise_sonine};

/// Number density of the benchmark gas (the study's; it only sets the time unit).
pub const DENSITY: f64 = 0.02;

/// What to measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DsmcBenchOptions {
    /// Particles N.
    pub n: usize,
    /// Restitution e of the kicked and continuum modes (the elastic mode has e = 1).
    pub restitution: f64,
    /// Heating strength r of the thermostat (the study's 0.001).
    pub r: f64,
    /// `None`: the elastic mode; `Some(dt > 0)`: kicks every dt; `Some(0)`: the continuum
    /// thermostat.
    pub kick_dt: Option<f64>,
    /// Collisions to time (after one untimed call).
    pub work: f64,
}

/// One measurement.
#[derive(Clone, Debug, Serialize)]
pub struct DsmcBenchRow {
    /// Always "dsmc".
    pub bench: &'static str,
    /// Particles N.
    pub n: usize,
    /// "elastic", "kicked" or "continuum".
    pub mode: &'static str,
    /// Restitution e.
    pub restitution: f64,
    /// Kick interval dt (kicked), 0 (continuum), absent (elastic).
    pub kick_dt: Option<f64>,
    /// Temperature of the gas at the start of the timing.
    pub temperature: f64,
    /// One core: the DSMC is sequential and the stages run on one thread.
    pub threads: usize,
    /// Collisions timed.
    pub collisions: u64,
    /// Attempts per collision (1 / acceptance of the majorant).
    pub attempts_per_collision: f64,
    /// Wall time per collision, DSMC alone, in ns.
    pub ns_per_collision: f64,
    /// Processor time of the DSMC's thread per collision, in ns (Linux:
    /// `/proc/thread-self/schedstat` over the timed part; not in the kicked mode, where the
    /// thread also spins while the stages' pool kicks). Unlike the wall time it does not count
    /// the time other processes hold the core, so it compares builds on a loaded machine.
    pub cpu_ns_per_collision: Option<f64>,
    /// Wall time per collision including the kicks and COM resets of the stages (kicked mode).
    pub ns_per_collision_with_kick: Option<f64>,
    /// Wall seconds of the timed part.
    pub wall_s: f64,
    /// Elastic mode: the attempts' own cost, wall ns per attempt, of the same gas's batches
    /// without any collision, by the majorant its calls take (the tiers,
    /// `dsmc::tiers::attempt_costs`): `[decode, decode + decisions]`. Times
    /// `attempts_per_collision` they give the share of `ns_per_collision` that is attempts;
    /// the rest is the collisions and their bookkeeping.
    pub attempt_ns: Option<[f64; 2]>,
}

/// Run one measurement.
pub fn run(opts: &DsmcBenchOptions) -> Result<DsmcBenchRow> {
    let (e, temperature) = match opts.kick_dt {
        None => (1.0, 1.0),
        Some(_) => {
            let e = opts.restitution;
            let a = white_noise_sonine(e);
            let h = heating_rate(opts.r, opts.n, NoiseLaw::Uniform);
            (e, steady_temperature(DENSITY, e, h, a[0], a[1]))
        }
    };
    let mut state = initial_state(&InitConfig {
        n: opts.n,
        density: DENSITY,
        velocities: VelocityLaw::Gaussian { temperature },
        placement: Placement::Lattice,
        seed: 1,
    })?;
    let continuum = opts.kick_dt == Some(0.0);
    let mut dsmc = Dsmc::new(DsmcConfig {
        physics: crate::collision::Physics::new(e),
        density: DENSITY,
        key: 1,
        stream: Stream::Dsmc,
        diffusion: continuum.then(|| opts.r * NoiseLaw::Uniform.variance()),
    });
    let mut stages = CpuStages::new(Some(1))?;
    let free_time = 1.0 / omega_maxwell(DENSITY, temperature);
    let (h, mode) = match opts.kick_dt {
        None => (4.0 * free_time, "elastic"),
        Some(dt) if dt > 0.0 => (dt, "kicked"),
        Some(_) => (0.5 * free_time, "continuum"),
    };
    let kicked = mode == "kicked";
    let mut step = 0u64;
    // (DSMC seconds, stage seconds) of one step.
    let mut one = |state: &mut crate::state::State, dsmc: &mut Dsmc| -> Result<(f64, f64)> {
        let mut kick_s = 0.0;
        if kicked {
            let k = KickParams {
                seed: 1,
                step,
                amplitude: KickParams::amplitude_for(opts.r, h),
                noise: NoiseLaw::Uniform,
            };
            let t = Instant::now();
            stages.step(&mut state.vel, &state.id, Some(&k), false)?;
            kick_s = t.elapsed().as_secs_f64();
            step += 1;
        }
        let t = Instant::now();
        dsmc.advance(state, h)?;
        Ok((t.elapsed().as_secs_f64(), kick_s))
    };
    one(&mut state, &mut dsmc)?;
    let (c0, a0) = (state.collisions, dsmc.stats.attempts);
    let cpu0 = thread_cpu_ns();
    let (mut engine_s, mut kick_s) = (0.0, 0.0);
    while ((state.collisions - c0) as f64) < opts.work {
        let (d, k) = one(&mut state, &mut dsmc)?;
        engine_s += d;
        kick_s += k;
    }
    let cpu = thread_cpu_ns().zip(cpu0).map(|(b, a)| b.saturating_sub(a));
    let collisions = state.collisions - c0;
    let per = |s: f64| s * 1e9 / collisions as f64;
    Ok(DsmcBenchRow {
        bench: "dsmc",
        n: opts.n,
        mode,
        restitution: e,
        kick_dt: opts.kick_dt,
        temperature,
        threads: 1,
        collisions,
        attempts_per_collision: (dsmc.stats.attempts - a0) as f64 / collisions as f64,
        ns_per_collision: per(engine_s),
        cpu_ns_per_collision: cpu
            .filter(|_| !kicked)
            .map(|ns| ns as f64 / collisions as f64),
        ns_per_collision_with_kick: kicked.then(|| per(engine_s + kick_s)),
        wall_s: engine_s + kick_s,
        attempt_ns: (mode == "elastic").then(|| {
            let per_bound = dsmc.uniform_per_bound(opts.n);
            if dsmc.takes_tiers(opts.n, h, per_bound, max_speed2(&state.vel)) {
                super::tiers::attempt_costs(&dsmc.config, &state.vel)
            } else {
                attempt_costs(&dsmc, &state.vel)
            }
        }),
    })
}

/// Wall ns per attempt of `dsmc`'s batches on velocities `vel`, none of them executed:
/// `[decode, decode + times + decisions]` (decode: the words, waiting times, pairs and
/// prefetches, `words::decode`; then the running attempt times and the acceptance
/// masks of `batched.rs`, windows of 32, at the bound of the largest speed). The velocities
/// never change, so the decisions' loads are as cached as in the real loop's.
pub fn attempt_costs(dsmc: &Dsmc, vel: &[crate::geometry::Vec3]) -> [f64; 2] {
    use super::batched::{decide, times_from};
    const B: usize = super::PER_BATCH as usize;
    let batches = (2e7 / B as f64) as u64;
    let mut b = Box::new(super::Batch::EMPTY);
    let per = |t: Instant| t.elapsed().as_secs_f64() * 1e9 / (batches * B as u64) as f64;
    let rule = super::PairRule::uniform(vel.len());
    let mut keep = 0u64;
    let t = Instant::now();
    for k in 0..batches {
        super::words::decode(&dsmc.config, k, vel, rule, &mut b);
        keep = keep.wrapping_add(u64::from(b.pi[k as usize % B]));
    }
    let decode = per(t);
    let bound = 2.0 * crate::stages::moments::max_speed2(vel).sqrt();
    let mut times = [0.0f64; B];
    let t = Instant::now();
    for k in 0..batches {
        super::words::decode(&dsmc.config, k, vel, rule, &mut b);
        let end = times_from(&b.wait, 0, 0.0, 1.0, f64::INFINITY, &mut times);
        for w0 in (0..end).step_by(32) {
            keep = keep.wrapping_add(decide(&b, vel, w0, (w0 + 32).min(end), bound));
        }
    }
    let decided = per(t);
    std::hint::black_box((keep, times));
    [decode, decided]
}

/// Processor time of the calling thread so far, in ns (Linux; `None` elsewhere).
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}
