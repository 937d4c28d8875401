//! The protocol of one task, in memory: [`TaskDriver`] owns the state, the dynamics and the
//! stages of one (seed, e) task and advances it by a step at a time (physics.md, "Protocol"),
//! handing each typed [`Sample`] to an [`Observer`]; at the end it returns the task's
//! [`TaskResult`]. It reads and writes no file: the relaxation, the checkpoints and the task's
//! files are `granular run`'s (`super::task`), done through [`relax`], [`Start::Resume`],
//! observers and [`TaskResult::write`].
//!
//! After the switch (e < 1, the thermostat on, counters reset) each step is of dt: kick and
//! COM reset (the stages), then the exact advance over dt (event-driven MD, or the DSMC under
//! `method = "dsmc"`, whose `thermostat.dt = 0` heats continuously inside its advance and
//! samples at step boundaries); on sampling steps the advance is cut in two halves and the
//! moments are taken between them. Free cooling has no kicks and takes steps of half a
//! sampling interval, rescaling velocities (after a COM reset) when T falls by 1e4.
//!
//! [`TaskResult::write`]: super::result::TaskResult::write

use std::time::Instant;

use anyhow::{Context as _, Result, bail};

use super::observe::{Flow, Observer, SnapshotDue};
use super::result::TaskResult;
use super::task::{Progress, observe};
pub use super::task::{Sample, TaskId};
use crate::collision::Physics;
use crate::dsmc::{Dsmc, DsmcConfig};
use crate::dynamics::Dynamics;
use crate::engine::{Engine, EngineConfig, SweptEngine};
use crate::init::initial_state;
use crate::observables::{Moments, VelocityHistogram};
use crate::philox::Stream;
use crate::scene::{Method, Scene};
use crate::snapshot::FrameInfo;
use crate::stages::{KickParams, Stages};
use crate::state::State;
use crate::theory::omega_maxwell;

/// The dynamics of a task: the synchronised [`Engine`] when kicks change every velocity each
/// dt, the [`SweptEngine`] for unheated runs (relaxation, free cooling), whose substeps follow
/// each particle's own reach (the fastest engine there, `granular bench engine --engine
/// swept,free-flight`). Both give the same collision sequence. Under `method = "dsmc"` the
/// [`Dsmc`] instead (velocities only; its continuum thermostat for `thermostat.dt = 0`).
/// `key` is the Philox key of the DSMC (the task's kick seed, or the seed for the relaxation,
/// with `relaxation` true).
pub fn dynamics(
    scene: &Scene,
    heated: bool,
    e: f64,
    key: u64,
    relaxation: bool,
) -> Box<dyn Dynamics> {
    let physics = Physics::new(e);
    if scene.method == Method::Dsmc {
        let th = &scene.thermostat;
        return Box::new(Dsmc::new(DsmcConfig {
            physics,
            density: scene.system.density,
            key,
            stream: if relaxation {
                Stream::DsmcRelax
            } else {
                Stream::Dsmc
            },
            diffusion: (heated && th.dt == 0.0).then(|| th.r * th.noise.variance()),
        }));
    }
    let config = EngineConfig {
        physics,
        ..Default::default()
    };
    if heated {
        Box::new(Engine::new(config))
    } else {
        Box::new(SweptEngine::new(config))
    }
}

/// The relaxed state of `seed`: its initial state run elastic and unheated to
/// `relaxation.tau`, then its clock and counters reset (the switch). `progress` is told each
/// advance's collisions per particle, counted up to `relaxation.tau`. In memory; `granular
/// run` computes it once per seed and shares it through `relaxed/`.
pub fn relax(scene: &Scene, seed: u64, progress: &mut dyn FnMut(f64)) -> Result<State> {
    let mut state =
        initial_state(&scene.init_config(seed)).with_context(|| format!("seed {seed}"))?;
    let mut engine = dynamics(scene, false, 1.0, seed, true);
    let density = state.density();
    let relax = scene.relaxation.tau;
    while state.tau() < relax {
        // A few collisions per particle per call: the engine's set-up is then small.
        let h = 4.0 / omega_maxwell(density, state.temperature());
        let before = state.tau();
        engine
            .advance(&mut state, h)
            .with_context(|| format!("relaxing seed {seed}"))?;
        // The last call overshoots the relaxation's tau: the progress counts only up to it.
        progress(state.tau().min(relax) - before.min(relax));
    }
    state.time = 0.0;
    state.collisions = 0;
    state.energy_dissipated = 0.0;
    Ok(state)
}

/// Where a task starts.
pub enum Start {
    /// At the switch, from its seed's relaxed state ([`relax`]); `relaxation_computed` says
    /// whether this task computed it (recorded in `run.json`).
    Relaxed {
        state: State,
        relaxation_computed: bool,
    },
    /// From a checkpoint: the state and progress [`TaskDriver::checkpoint`] gave.
    Resume { state: State, progress: Progress },
}

/// What one [`TaskDriver::step`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stepped {
    /// A step of the protocol was taken.
    Advanced,
    /// An observer said [`Flow::Stop`] after the step: the task is resumable from here.
    Stopped,
    /// The run reached `run.tau` and took its last sample: [`TaskDriver::finish`] next.
    Ended,
}

/// One task (seed, e) of a scene, advanced step by step (the protocol: the module's text).
///
/// Made from a [`Start`] (its seed's relaxed state, or a checkpoint) and a stage
/// implementation; [`step`](Self::step) takes one step and hands what it sampled to an
/// [`Observer`], [`run`](Self::run) steps to the end, [`checkpoint`](Self::checkpoint) is
/// what a resume needs beside the state. Between steps the state, the samples so far and the
/// dynamics' counters can be read.
///
/// ```no_run
/// # fn main() -> anyhow::Result<()> {
/// use granular::run::{Start, Stepped, TaskDriver, protocol::relax, task_list};
/// use granular::scene::Scene;
/// use granular::stages::CpuStages;
///
/// let scene = Scene::preset("quick")?;
/// let task = task_list(&scene)[0];
/// let state = relax(&scene, task.seed, &mut |_| {})?;
/// let start = Start::Relaxed { state, relaxation_computed: true };
/// let stages = Box::new(CpuStages::new(Some(1))?);
/// let mut driver = TaskDriver::new(&scene, task, start, stages, "cpu".into());
/// while driver.step(&mut ())? == Stepped::Advanced {
///     // driver.state(), driver.samples(), driver.dynamics().counters(), ...
/// }
/// let result = driver.finish(&mut ())?;
/// println!("T_ss = {}", result.run.steady.temperature);
/// # Ok(())
/// # }
/// ```
pub struct TaskDriver {
    scene: Scene,
    task: TaskId,
    state: State,
    p: Progress,
    engine: Box<dyn Dynamics>,
    stages: Box<dyn Stages>,
    backend_choice: String,
    heated: bool,
    /// Discrete kicks; heated with dt = 0 is the DSMC's continuum thermostat, sampled at step
    /// boundaries like an unheated run (no kick sawtooth to average over).
    kicked: bool,
    amplitude: f64,
    /// `sampling.vdf_at_tau` and `sampling.snapshot_at_tau`, sorted, consumed in order.
    vdf_taus: Vec<f64>,
    xyz_taus: Vec<f64>,
    started: Instant,
    wall_before: f64,
    ended: bool,
}

impl TaskDriver {
    /// A task of `scene` from `start`, its stages `stages` (one implementation per task);
    /// `backend_choice` is recorded in `run.json` (what chose the stages and why).
    pub fn new(
        scene: &Scene,
        task: TaskId,
        start: Start,
        stages: Box<dyn Stages>,
        backend_choice: String,
    ) -> Self {
        let (state, p) = match start {
            Start::Resume { state, progress } => (state, progress),
            Start::Relaxed {
                state,
                relaxation_computed,
            } => {
                let s = &scene.sampling;
                let p = Progress {
                    step: 0,
                    next_sample: 0,
                    samples: Vec::new(),
                    histogram: VelocityHistogram::new(s.histogram_range, s.histogram_bins),
                    snapshots: Vec::new(),
                    xyz_written: 0,
                    relaxation_computed,
                    velocity_unit: 1.0,
                    time: 0.0,
                    t_switch: state.temperature(),
                    wall_s: 0.0,
                    dsmc: None,
                };
                (state, p)
            }
        };
        let heated = scene.heated();
        let mut engine = dynamics(scene, heated, task.e, task.kick_seed(), false);
        if let Some(c) = p.dsmc {
            engine.restore_generator(c);
        }
        let th = &scene.thermostat;
        let sorted = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            v
        };
        Self {
            scene: scene.clone(),
            task,
            wall_before: p.wall_s,
            state,
            p,
            engine,
            stages,
            backend_choice,
            heated,
            kicked: heated && th.dt > 0.0,
            amplitude: KickParams::amplitude_for(th.r, th.dt),
            vdf_taus: sorted(&scene.sampling.vdf_at_tau),
            xyz_taus: sorted(&scene.sampling.snapshot_at_tau),
            started: Instant::now(),
            ended: false,
        }
    }

    /// The scene the task belongs to.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Which task this is.
    pub fn task(&self) -> &TaskId {
        &self.task
    }

    /// The particles now (simulated velocities: times [`Self::velocity_unit`] physical).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Physical velocity per simulated velocity (free cooling rescales; 1 otherwise).
    pub fn velocity_unit(&self) -> f64 {
        self.p.velocity_unit
    }

    /// Steps of dt taken since the switch.
    pub fn steps(&self) -> u64 {
        self.p.step
    }

    /// Physical time since the switch.
    pub fn time(&self) -> f64 {
        self.p.time
    }

    /// The samples so far.
    pub fn samples(&self) -> &[Sample] {
        &self.p.samples
    }

    /// The dynamics advancing the task (its counters: [`Dynamics::counters`]).
    pub fn dynamics(&self) -> &dyn Dynamics {
        &*self.engine
    }

    /// What a checkpoint records besides the particles: with [`Start::Resume`] the task goes on
    /// bit for bit from here (taken after a step, in [`Observer::on_step`]).
    pub fn checkpoint(&self) -> Progress {
        let mut p = self.p.clone();
        p.wall_s = self.wall_s();
        p.dsmc = self.engine.generator();
        p
    }

    fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    fn frame_info(&self, t: f64) -> FrameInfo {
        FrameInfo {
            time: t,
            tau: self.state.tau(),
            restitution: self.task.e,
            velocity_unit: self.p.velocity_unit,
        }
    }

    /// Record a sample of the current velocities (moments `m`, physical time `t`), hand it to
    /// `obs`, then every `sampling.snapshot_at_tau` snapshot the state has reached.
    fn sample(&mut self, m: &Moments, t: f64, obs: &mut dyn Observer) -> Result<()> {
        observe(&mut self.p, &self.scene, &self.vdf_taus, &self.state, m, t);
        let sample = *self.p.samples.last().expect("observe pushes a sample");
        obs.on_sample(&sample, self)?;
        while let Some(&at) = self.xyz_taus.get(self.p.xyz_written)
            && self.state.tau() >= at
        {
            let due = SnapshotDue {
                at_tau: Some(at),
                info: self.frame_info(t),
            };
            obs.on_snapshot_due(&due, self)?;
            self.p.xyz_written += 1;
        }
        Ok(())
    }

    /// One step of the protocol (module text), its samples and snapshots handed to `obs`,
    /// then [`Observer::on_step`]. After [`Stepped::Ended`], an error.
    pub fn step(&mut self, obs: &mut dyn Observer) -> Result<Stepped> {
        if self.ended {
            bail!("the task has ended: finish it");
        }
        let scene = &self.scene;
        let th = &scene.thermostat;
        let interval = scene.sampling.interval_tau;
        let run_tau = scene.run.tau;
        let tau = self.state.tau();
        let done = tau >= run_tau;
        let want = done || tau >= self.p.next_sample as f64 * interval;
        let h = if self.kicked {
            th.dt
        } else {
            0.5 * interval / omega_maxwell(self.state.density(), self.state.temperature())
        };
        if self.kicked {
            // Kick, then sample in the middle of the step: T rises by r dt / 12 at each kick
            // and decays between kicks, so a sample just before the kick would sit at the
            // bottom of that sawtooth, r dt / 24 below its time average (first order in dt);
            // the midpoint is the time average to second order (docs/accuracy.md). The
            // first sample, T(0), is the state at the switch, before any kick.
            if self.p.step == 0 && self.p.samples.is_empty() {
                let m = self.stages.moments(&self.state.vel)?;
                self.sample(&m, 0.0, obs)?;
            }
            let want = done || tau >= self.p.next_sample as f64 * interval;
            let kick = KickParams {
                seed: self.task.kick_seed(),
                step: self.p.step,
                amplitude: self.amplitude,
                noise: self.scene.thermostat.noise,
            };
            // The COM reset is folded into the engine's first reads of the velocities (the
            // same bits as subtracting it here, one pass over them fewer).
            let (_, shift) =
                self.stages
                    .step_folded(&mut self.state.vel, &self.state.id, Some(&kick), false)?;
            let half = if want { 0.5 * h } else { h };
            self.engine.advance_shifted(&mut self.state, half, shift)?;
            if want {
                let m = self.stages.moments(&self.state.vel)?;
                let t = self.p.time + half / self.p.velocity_unit;
                self.sample(&m, t, obs)?;
                if done {
                    self.ended = true;
                    return Ok(Stepped::Ended);
                }
                self.engine.advance(&mut self.state, h - half)?;
            }
        } else {
            if want {
                let (m, t) = (self.stages.moments(&self.state.vel)?, self.p.time);
                self.sample(&m, t, obs)?;
            }
            if done {
                self.ended = true;
                return Ok(Stepped::Ended);
            }
            self.engine.advance(&mut self.state, h)?;
        }
        self.p.time += h / self.p.velocity_unit;
        self.p.step += 1;
        if !self.heated && self.state.temperature() < 1e-4 * self.p.t_switch {
            // Hard spheres have no time scale: rescale, COM first (physics.md pitfall), with the
            // stages' order-independent sum (the same bits whatever the engine's slot order).
            crate::stages::com::remove_com(&mut self.state.vel)?;
            let s = (self.p.t_switch / self.state.temperature()).sqrt();
            self.state.scale_velocities(s);
            self.p.velocity_unit /= s;
        }
        Ok(match obs.on_step(self)? {
            Flow::Continue => Stepped::Advanced,
            Flow::Stop => Stepped::Stopped,
        })
    }

    /// Step to the end and finish: the task's result, or None where an observer stopped it.
    pub fn run(mut self, obs: &mut dyn Observer) -> Result<Option<TaskResult>> {
        loop {
            match self.step(obs)? {
                Stepped::Advanced => {}
                Stepped::Stopped => return Ok(None),
                Stepped::Ended => return self.finish(obs).map(Some),
            }
        }
    }

    /// After [`Stepped::Ended`]: the end snapshot (`sampling.snapshot_at_end`) handed to
    /// `obs`, and the task's result.
    pub fn finish(mut self, obs: &mut dyn Observer) -> Result<TaskResult> {
        if !self.ended {
            bail!("the task has not reached run.tau = {}", self.scene.run.tau);
        }
        if self.scene.sampling.snapshot_at_end {
            // The run ends on the final sample: the state and time of the last row.
            let t = self.p.samples.last().map_or(self.p.time, |s| s.t);
            let due = SnapshotDue {
                at_tau: None,
                info: self.frame_info(t),
            };
            obs.on_snapshot_due(&due, &self)?;
        }
        self.p.wall_s = self.wall_s();
        Ok(TaskResult::new(
            &self.scene,
            self.task,
            &self.state,
            &self.p,
            &*self.engine,
            self.stages.describe(),
            self.backend_choice,
        ))
    }
}
