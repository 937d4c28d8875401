//! `granular bench engine`: the cost of the event-driven core, as JSON lines.
//!
//! Two modes (issue 2):
//! - `elastic`: a Maxwellian gas at T = 1, n = 0.02, advanced in long steps so the engine picks
//!   its own substeps; cost per collision.
//! - `kicked`: the study's regime: e (default 0.8) at the steady temperature of the study's
//!   thermostat r (default 0.001; energy balance with the hierarchy's a2, a3), every velocity
//!   kicked every dt by the real CPU stages on one thread (Philox uniform xi, then the COM
//!   reset), so that `--kick-dt 0.04` is the study's step, ~1/1000 of a mean free time at
//!   e = 0.8; cost per particle-step, engine alone and with the stages.
//!
//! Either mode runs on either engine (`--engine synced,free-flight` measures both in one run):
//! the synchronised [`Engine`] or the asynchronous [`FreeFlightEngine`] (built for unheated
//! runs; in the kicked mode it rebuilds everything at every kick).

use std::time::Instant;

use crate::dynamics::{Counters, Dynamics};
use crate::engine::{
    Engine, EngineConfig, FreeFlightEngine, PhaseTimes, Regime, SweptEngine, SyncTuning,
};
pub use crate::formats::engine_bench::{
    BenchMode, CostUnit, EngineBenchRow, EngineKind, Versus, VersusRow,
};
use crate::geometry::Vec3;
use crate::init::{InitConfig, Placement, VelocityLaw, initial_state};
use crate::noise::{KickParams, NoiseLaw};
use crate::stages::{CpuStages, Stages};
use crate::state::State;
use crate::theory::{
    collision_frequency, heating_rate, omega_maxwell, steady_temperature, white_noise_sonine,
};

#[cfg(feature = "gpu")]
pub mod stages;
mod versus;
pub use versus::run_versus;

/// Number density of both modes by default (the study's; `--density`).
pub const DENSITY: f64 = 0.02;

/// Steps of the elastic mode, in mean free times: the synchronised engine cuts them into its
/// own substeps whatever their length (0.4 is its historical value); the free-flight engine
/// rebuilds at every call, so it gets the long steps its callers pass (4 mean free times).
fn elastic_chunk(kind: EngineKind) -> f64 {
    match kind {
        EngineKind::Synced => 0.4,
        EngineKind::FreeFlight | EngineKind::Swept => 4.0,
    }
}

/// `now - before` of a counter the engine has.
fn since(now: Option<u64>, before: Option<u64>) -> Option<u64> {
    Some(now? - before?)
}

/// The per-engine event counts from `before` to `now` (the other fields left at their
/// defaults).
fn counts_since(now: &Counters, before: &Counters) -> Counters {
    Counters {
        substeps: since(now.substeps, before.substeps),
        calls: since(now.calls, before.calls),
        escapes: since(now.escapes, before.escapes),
        crossings: since(now.crossings, before.crossings),
        truncations: since(now.truncations, before.truncations),
        ..Counters::default()
    }
}

/// The engine of `opts`: the synchronised one with `tuning`, the others with their own tuning
/// from the options.
pub(crate) fn engine(
    opts: &EngineBenchOptions,
    config: EngineConfig,
    tuning: SyncTuning,
) -> Box<dyn Dynamics> {
    match opts.engine {
        EngineKind::Synced => Box::new(Engine::with_tuning(config, tuning)),
        EngineKind::FreeFlight => Box::new(match opts.cell_width {
            Some(w) => FreeFlightEngine::with_cell_width(config, w),
            None => FreeFlightEngine::new(config),
        }),
        EngineKind::Swept => {
            let mut e = SweptEngine::new(config);
            if let Some(w) = opts.cell_width {
                e.column_width = w;
            }
            e.reach = opts.reach;
            Box::new(e)
        }
    }
}

/// Options of one engine benchmark.
#[derive(Clone, Debug)]
pub struct EngineBenchOptions {
    pub n: usize,
    /// Number density n (sigma^-3): the study's 0.02 by default; the dilute series of
    /// `bench density` runs down to 0.0025, where a step sweeps more empty space per particle.
    pub density: f64,
    pub threads: usize,
    /// Kick interval dt; `None` runs the elastic mode.
    pub kick_dt: Option<f64>,
    /// Work to do: collisions (elastic) or particle-steps (kicked).
    pub work: f64,
    pub seed: u64,
    /// The engine to measure.
    pub engine: EngineKind,
    /// Cell side of the free-flight engine, column side of the swept-box engine; `None`:
    /// the engine's default.
    pub cell_width: Option<f64>,
    /// Substep reach of the swept-box engine; `None`: its default.
    pub reach: Option<f64>,
    /// Restitution e of the kicked mode (default 0.8, the study's most inelastic).
    pub restitution: f64,
    /// Heating strength r of the kicked mode (default 0.001, the study's).
    pub r: f64,
    /// The synchronised engine's regime ([`Regime::Auto`]: its own choice).
    pub regime: Regime,
}

impl EngineBenchOptions {
    /// The defaults of `granular bench engine` for N particles and `engine`.
    pub fn new(n: usize, engine: EngineKind) -> Self {
        Self {
            n,
            density: DENSITY,
            threads: 1,
            kick_dt: None,
            work: 2e6,
            seed: 1,
            engine,
            cell_width: None,
            reach: None,
            restitution: 0.8,
            r: 0.001,
            regime: Regime::Auto,
        }
    }
}

/// A gas of N particles at number density `density`, Gaussian velocities at `temperature`,
/// random placement.
pub(crate) fn start(n: usize, density: f64, temperature: f64, seed: u64) -> State {
    initial_state(&InitConfig {
        n,
        density,
        velocities: VelocityLaw::Gaussian { temperature },
        placement: Placement::Random,
        seed,
    })
    .expect("benchmark initial state")
}

/// The kicked mode's thermostat: the real CPU stages on one thread (the study's uniform xi
/// by Philox, then the COM reset), as a run's steps call them.
pub struct Thermostat {
    stages: CpuStages,
    seed: u64,
    amplitude: f64,
}

impl Thermostat {
    /// Kicks of amplitude A = sqrt(r dt) keyed by `seed`.
    pub fn new(seed: u64, amplitude: f64) -> Self {
        Self {
            stages: CpuStages::new(Some(1)).expect("a one-thread pool"),
            seed,
            amplitude,
        }
    }

    /// What the rows' `stages` field says.
    pub fn describe(&self) -> String {
        format!("{}: kick (uniform xi) + COM reset", self.stages.describe())
    }

    /// Kick step `step` and the COM sum: returns the mean velocity, for the engine to
    /// subtract as it first reads the velocities ([`Engine::advance_shifted`], the way runs
    /// fold the COM reset; the benchmarks subtract it first for the other engines).
    pub fn kick(&mut self, state: &mut State, step: u64) -> Vec3 {
        let p = KickParams {
            seed: self.seed,
            step,
            amplitude: self.amplitude,
            noise: NoiseLaw::Uniform,
        };
        let (_, shift) = self
            .stages
            .step_folded(&mut state.vel, &state.id, Some(&p), false)
            .expect("CPU stages");
        shift
    }
}

/// Run one engine benchmark.
pub fn run_engine(opts: &EngineBenchOptions) -> EngineBenchRow {
    match opts.kick_dt {
        None => elastic(opts),
        Some(dt) => kicked(opts, dt),
    }
}

/// The elastic mode's start: a Maxwellian gas at T = 1, the engine configuration and the
/// synchronised engine's tuning (its own choice of regime).
pub(crate) fn elastic_setup(opts: &EngineBenchOptions) -> (State, EngineConfig, SyncTuning) {
    let s = start(opts.n, opts.density, 1.0, opts.seed);
    let config = EngineConfig {
        threads: opts.threads,
        ..Default::default()
    };
    (s, config, SyncTuning::default())
}

/// The elastic mode's warm-up (two time units, from the initial Maxwellian).
const ELASTIC_WARM_UP: f64 = 2.0;

fn elastic(opts: &EngineBenchOptions) -> EngineBenchRow {
    let (mut s, config, tuning) = elastic_setup(opts);
    let mut eng = engine(opts, config, tuning);
    eng.advance(&mut s, ELASTIC_WARM_UP).expect("warm-up");
    let before = eng.counters();
    let c0 = s.collisions;
    let target = opts.work as u64;
    let chunk = elastic_chunk(opts.engine) / omega_maxwell(opts.density, 1.0);
    let t = Instant::now();
    while s.collisions - c0 < target {
        eng.advance(&mut s, chunk).expect("elastic run");
    }
    let wall = t.elapsed().as_secs_f64();
    let collisions = s.collisions - c0;
    let counts = counts_since(&eng.counters(), &before);
    EngineBenchRow {
        n: opts.n,
        density: opts.density,
        mode: BenchMode::Elastic,
        engine: opts.engine,
        cell_width: cell_width(opts),
        reach: reach(opts),
        threads: opts.threads,
        collisions,
        us_per_collision: wall * 1e6 / collisions as f64,
        ns_per_particle_step: None,
        ns_per_particle_step_with_kick: None,
        steps: 0,
        restitution: None,
        stages: None,
        kicks_per_free_time: None,
        regime: None,
        rebuilds_per_step: None,
        substeps: counts.substeps,
        calls: counts.calls,
        escapes: counts.escapes,
        crossings: counts.crossings,
        truncations: counts.truncations,
        entries_per_particle_substep: entries_per_particle_substep(opts, &*eng, &before),
        pair_tests_per_collision: (eng.counters().pair_tests - before.pair_tests) as f64
            / collisions as f64,
        phase_ns_per_particle_step: None,
        phase_us_per_collision: phases_since(&*eng, &before, 1e6 / collisions as f64),
        temperature: s.temperature(),
        kick_dt: None,
        wall_s: wall,
    }
}

/// The synchronised engine's phase times since `before`, times `scale`.
fn phases_since(eng: &dyn Dynamics, before: &Counters, scale: f64) -> Option<PhaseTimes> {
    let (now, then) = (eng.counters().phases?, before.phases?);
    Some(now.since(&then, scale))
}

/// The swept-box engine's column entries per particle and substep since `before`.
fn entries_per_particle_substep(
    opts: &EngineBenchOptions,
    eng: &dyn Dynamics,
    before: &Counters,
) -> Option<f64> {
    let now = eng.counters();
    let substeps = since(now.substeps, before.substeps)?;
    let entries = since(now.entries, before.entries)?;
    (opts.engine == EngineKind::Swept && substeps > 0)
        .then(|| entries as f64 / (substeps as f64 * opts.n as f64))
}

/// The swept-box engine's substep reach (its default at the bench's density unless given).
fn reach(opts: &EngineBenchOptions) -> Option<f64> {
    (opts.engine == EngineKind::Swept).then(|| {
        opts.reach
            .unwrap_or_else(|| crate::engine::default_reach(opts.density))
    })
}

fn cell_width(opts: &EngineBenchOptions) -> Option<f64> {
    match opts.engine {
        EngineKind::FreeFlight => {
            Some(opts.cell_width.unwrap_or(crate::engine::DEFAULT_CELL_WIDTH))
        }
        EngineKind::Swept => Some(
            opts.cell_width
                .unwrap_or(crate::engine::DEFAULT_COLUMN_WIDTH),
        ),
        EngineKind::Synced => None,
    }
}

/// The kicked mode's start: e and r of the options, the gas at the steady temperature of that
/// thermostat (energy balance with the Sonine hierarchy's a2, a3 at e), its engine
/// configuration, the synchronised engine's tuning (the options' regime) and the kick
/// amplitude sqrt(r dt).
pub(crate) fn kicked_setup(
    opts: &EngineBenchOptions,
    dt: f64,
) -> (State, EngineConfig, SyncTuning, f64) {
    let e = opts.restitution;
    let a = white_noise_sonine(e);
    let heating = heating_rate(opts.r, opts.n, NoiseLaw::Uniform);
    let temperature = steady_temperature(opts.density, e, heating, a[0], a[1]);
    let amplitude = (opts.r * dt).sqrt();
    let s = start(opts.n, opts.density, temperature, opts.seed);
    let config = EngineConfig {
        threads: opts.threads,
        ..EngineConfig::new(e)
    };
    (s, config, SyncTuning::with_regime(opts.regime), amplitude)
}

/// Kicked steps before the measurement.
const KICKED_WARM_UP_STEPS: u64 = 10;

/// The kicked steps a measurement runs: `work` particle-steps, at least 5 steps.
fn kicked_steps(opts: &EngineBenchOptions) -> u64 {
    ((opts.work / opts.n as f64).ceil() as u64).max(5)
}

fn kicked(opts: &EngineBenchOptions, dt: f64) -> EngineBenchRow {
    let (mut s, config, tuning, amplitude) = kicked_setup(opts, dt);
    let mut eng = engine(opts, config, tuning);
    let mut thermostat = Thermostat::new(opts.seed, amplitude);
    for step in 0..KICKED_WARM_UP_STEPS {
        let shift = thermostat.kick(&mut s, step);
        eng.advance_shifted(&mut s, dt, shift).expect("warm-up");
    }
    let steps = kicked_steps(opts);
    let before = eng.counters();
    let c0 = s.collisions;
    let (mut t_engine, mut t_kick) = (0.0, 0.0);
    for step in KICKED_WARM_UP_STEPS..KICKED_WARM_UP_STEPS + steps {
        let t = Instant::now();
        let shift = thermostat.kick(&mut s, step);
        let t_mid = Instant::now();
        eng.advance_shifted(&mut s, dt, shift).expect("kicked run");
        t_engine += t_mid.elapsed().as_secs_f64();
        t_kick += (t_mid - t).as_secs_f64();
    }
    let collisions = s.collisions - c0;
    let counts = counts_since(&eng.counters(), &before);
    let particle_steps = (steps * opts.n as u64) as f64;
    EngineBenchRow {
        n: opts.n,
        density: opts.density,
        mode: BenchMode::Kicked,
        engine: opts.engine,
        cell_width: cell_width(opts),
        reach: reach(opts),
        threads: opts.threads,
        collisions,
        us_per_collision: t_engine * 1e6 / collisions.max(1) as f64,
        ns_per_particle_step: Some(t_engine * 1e9 / particle_steps),
        ns_per_particle_step_with_kick: Some((t_engine + t_kick) * 1e9 / particle_steps),
        steps,
        restitution: Some(opts.restitution),
        stages: Some(thermostat.describe()),
        kicks_per_free_time: Some(
            1.0 / (collision_frequency(opts.density, s.temperature(), 0.0) * dt),
        ),
        regime: eng.counters().last_regime,
        rebuilds_per_step: (opts.engine == EngineKind::Synced)
            .then(|| since(eng.counters().near_list_rebuilds, before.near_list_rebuilds))
            .flatten()
            .map(|r| r as f64 / steps as f64),
        substeps: counts.substeps,
        calls: counts.calls,
        escapes: counts.escapes,
        crossings: counts.crossings,
        truncations: counts.truncations,
        entries_per_particle_substep: entries_per_particle_substep(opts, &*eng, &before),
        pair_tests_per_collision: (eng.counters().pair_tests - before.pair_tests) as f64
            / collisions.max(1) as f64,
        phase_ns_per_particle_step: phases_since(&*eng, &before, 1e9 / particle_steps),
        phase_us_per_collision: None,
        temperature: s.temperature(),
        kick_dt: Some(dt),
        wall_s: t_engine + t_kick,
    }
}
