//! One task of a run in a run directory: one seed and one restitution coefficient e
//! (physics.md, "Protocol"), driven by [`super::protocol::TaskDriver`] with the file outputs
//! plugged in as observers.
//!
//! 1. The relaxed state of the seed ([`super::protocol::relax`]), computed once and shared (in
//!    `relaxed/`) by every e of the seed, or the task's checkpoint.
//! 2. The protocol, step by step, with three observers: the progress bar ([`ProgressObserver`]),
//!    the XYZ snapshots ([`XyzFiles`]) and the checkpoints at intervals and on signals
//!    ([`Checkpoints`]), from which a resumed task continues bit for bit.
//! 3. The task's files, each written atomically, from its
//!    [`TaskResult`](super::result::TaskResult).
//!
//! The types the protocol records (the task's identity, its samples, the checkpointed progress)
//! and the per-task steady-state statistics are defined here too.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

use anyhow::{Context as _, Result};
use serde::{Deserialize, Serialize};

use super::observe::{Flow, Observer, SnapshotDue};
use super::protocol::{Start, TaskDriver, relax};
use super::{RunContext, checkpoint};
use crate::dsmc::DsmcCounters;
use crate::observables::VelocityHistogram;
use crate::state::State;

/// One (seed, e) pair.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskId {
    pub seed: u64,
    pub e_index: usize,
    pub e: f64,
}

impl TaskId {
    /// Directory name under `tasks/`, e.g. `seed0003_e0.850`.
    pub fn dir_name(&self) -> String {
        format!("seed{:04}_e{:.3}", self.seed, self.e)
    }

    /// Philox key of this task's kicks: the seed mixed with the e index (a Weyl step), so the
    /// runs of one seed at different e draw independent noise.
    pub fn kick_seed(&self) -> u64 {
        self.seed
            .wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(1 + self.e_index as u64))
    }
}

/// One sample of the observables: heated runs take it in the middle of a step, after its kick
/// (the time average of the kick sawtooth); unheated runs at a step boundary.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub step: u64,
    /// Time since the switch (physical units, also across free-cooling rescales).
    pub t: f64,
    /// Collisions per particle since the switch.
    pub tau: f64,
    /// Granular temperature (physical units).
    pub temperature: f64,
    /// a2, a3, a4, a5.
    pub a: [f64; 4],
    pub collisions: u64,
}

/// What a checkpoint holds besides the particles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub step: u64,
    pub next_sample: u64,
    pub samples: Vec<Sample>,
    /// f(x), x = v_x / sqrt(T), pooled over the steady-state window.
    pub histogram: VelocityHistogram,
    /// Snapshots of f(x) at the first sample past each `sampling.vdf_at_tau` (tau, histogram).
    #[serde(default)]
    pub snapshots: Vec<(f64, VelocityHistogram)>,
    /// How many of the sorted `sampling.snapshot_at_tau` have been written as XYZ files (the
    /// files themselves are in the task directory, written before the checkpoint that counts
    /// them; a resume from an earlier checkpoint writes the same bytes again).
    #[serde(default)]
    pub xyz_written: usize,
    /// Whether this task computed its seed's relaxation (false: read the state another task
    /// of the seed had written to `relaxed/`).
    #[serde(default)]
    pub relaxation_computed: bool,
    /// Free cooling: physical velocity = unit * simulated velocity.
    pub velocity_unit: f64,
    /// Physical time since the switch.
    pub time: f64,
    /// Temperature at the switch (free-cooling rescale reference).
    pub t_switch: f64,
    /// Wall seconds spent so far (across resumes).
    pub wall_s: f64,
    /// The DSMC's generator state (`method = "dsmc"`; absent for MD, whose noise needs none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dsmc: Option<DsmcCounters>,
}

pub use crate::formats::run::Steady;

/// What happened to a task.
#[derive(Debug, PartialEq)]
pub enum Outcome {
    Finished,
    AlreadyDone,
    Interrupted,
}

/// The relaxed state of `seed`, from `relaxed/` if an earlier task left it, else computed
/// (elastic, unheated, to `relaxation.tau`) and stored there.
pub fn relaxed_state(ctx: &RunContext, seed: u64) -> Result<State> {
    Ok(relaxed(ctx, seed)?.0)
}

/// The relaxed state of `seed` and whether this call computed it (false: read from
/// `relaxed/`). The tasks of one seed may run at once, as threads of one run or as separate
/// processes of a job array on a shared file system: an exclusive lock on
/// `relaxed/seedNNNN.lock` lets the first compute the relaxation while the others wait, then
/// read its state. The operating system drops the lock if its holder dies, so a killed task
/// leaves no stale lock; the state itself is written atomically, so a reader never sees half.
/// (On a network file system the lock is only as good as its lock service; NFSv4 and Lustre
/// with flock enabled honour it.)
fn relaxed(ctx: &RunContext, seed: u64) -> Result<(State, bool)> {
    let dir = ctx.out.join("relaxed");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let lock_path = dir.join(format!("seed{seed:04}.lock"));
    let lock = std::fs::File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .with_context(|| format!("opening {}", lock_path.display()))?;
    lock.lock()
        .with_context(|| format!("locking {}", lock_path.display()))?;
    let path = dir.join(format!("seed{seed:04}.ckpt"));
    if path.exists() {
        let (state, ()) = checkpoint::load::<()>(&path, &ctx.scene_text)?;
        return Ok((state, false));
    }
    let state = relax(ctx.scene, seed, &mut |dtau| ctx.add_progress(dtau))?;
    checkpoint::save(&path, &ctx.scene_text, &state, &())?;
    Ok((state, true))
}

fn task_dir(ctx: &RunContext, task: &TaskId) -> PathBuf {
    ctx.out.join("tasks").join(task.dir_name())
}

/// Run (or resume, or skip if finished) one task.
pub fn run_task(ctx: &RunContext, task: &TaskId) -> Result<Outcome> {
    // The task's name, once, on any error of it.
    run_task_named(ctx, task).with_context(|| format!("task seed {} e {}", task.seed, task.e))
}

fn run_task_named(ctx: &RunContext, task: &TaskId) -> Result<Outcome> {
    let dir = task_dir(ctx, task);
    if dir.join("run.json").exists() {
        ctx.add_progress(ctx.scene.run.tau);
        return Ok(Outcome::AlreadyDone);
    }
    let ckpt = dir.join("checkpoint.ckpt");
    let start = if ckpt.exists() {
        let (state, progress): (State, Progress) = checkpoint::load(&ckpt, &ctx.scene_text)?;
        ctx.add_progress(state.tau());
        Start::Resume { state, progress }
    } else {
        let (state, relaxation_computed) = relaxed(ctx, task.seed)?;
        Start::Relaxed {
            state,
            relaxation_computed,
        }
    };
    let n = match &start {
        Start::Resume { state, .. } | Start::Relaxed { state, .. } => state.len(),
    };
    let (stages, _) = ctx.make_stages(n)?;
    let driver = TaskDriver::new(ctx.scene, *task, start, stages, ctx.backend_note.clone());
    let mut observers = (
        ProgressObserver::new(ctx, driver.state().tau()),
        (
            XyzFiles { dir: dir.clone() },
            Checkpoints::new(ckpt.clone(), ctx),
        ),
    );
    let Some(result) = driver.run(&mut observers)? else {
        return Ok(Outcome::Interrupted);
    };
    result.write(&dir)?;
    if ckpt.exists() {
        std::fs::remove_file(&ckpt).ok();
    }
    Ok(Outcome::Finished)
}

/// The run's progress bar or status line: each step's collisions per particle.
pub struct ProgressObserver<'c, 'a> {
    ctx: &'c RunContext<'a>,
    last_tau: f64,
}

impl<'c, 'a> ProgressObserver<'c, 'a> {
    /// For a task now at `tau`.
    pub fn new(ctx: &'c RunContext<'a>, tau: f64) -> Self {
        Self { ctx, last_tau: tau }
    }
}

impl Observer for ProgressObserver<'_, '_> {
    fn on_step(&mut self, task: &TaskDriver) -> Result<Flow> {
        let tau = task.state().tau();
        self.ctx.add_progress(tau - self.last_tau);
        self.last_tau = tau;
        Ok(Flow::Continue)
    }
}

/// The XYZ configurations the scene asks for, written into the task directory `dir` as
/// `snapshot_tau<value>.xyz[.gz]` and `snapshot_end.xyz[.gz]` ([`crate::snapshot`]).
pub struct XyzFiles {
    pub dir: PathBuf,
}

impl Observer for XyzFiles {
    fn on_snapshot_due(&mut self, due: &SnapshotDue, task: &TaskDriver) -> Result<()> {
        let stem = match due.at_tau {
            // `+ 0.0` spells -0 as 0.
            Some(at) => format!("snapshot_tau{}", at + 0.0),
            None => "snapshot_end".into(),
        };
        let path = self.dir.join(snapshot_name(&stem, task.scene()));
        crate::snapshot::write_xyz(&path, task.state(), &due.info)
    }
}

/// Checkpoints of a task into `path`: every `execution.checkpoint_interval_s`, once per
/// SIGUSR1, and on SIGTERM / SIGINT or at [`super::Control::stop_at_step`], which then stop
/// the task.
pub struct Checkpoints {
    path: PathBuf,
    scene_text: String,
    interval_s: f64,
    control: std::sync::Arc<super::Control>,
    last: Instant,
    epoch_seen: u64,
}

impl Checkpoints {
    /// Checkpoints into `path` under the run `ctx`, the interval counted from now.
    pub fn new(path: PathBuf, ctx: &RunContext) -> Self {
        Self {
            path,
            scene_text: ctx.scene_text.clone(),
            interval_s: ctx.scene.execution.checkpoint_interval_s,
            control: ctx.control.clone(),
            last: Instant::now(),
            epoch_seen: ctx.control.checkpoint_epoch.load(Ordering::Relaxed),
        }
    }
}

impl Observer for Checkpoints {
    fn on_step(&mut self, task: &TaskDriver) -> Result<Flow> {
        let c = &self.control;
        let epoch = c.checkpoint_epoch.load(Ordering::Relaxed);
        let stop = c.stop.load(Ordering::Relaxed)
            || task.steps() >= c.stop_at_step.load(Ordering::Relaxed);
        let due = self.last.elapsed().as_secs_f64() >= self.interval_s;
        if stop || due || epoch != self.epoch_seen {
            checkpoint::save(
                &self.path,
                &self.scene_text,
                task.state(),
                &task.checkpoint(),
            )?;
            self.last = Instant::now();
            self.epoch_seen = epoch;
            if stop {
                return Ok(Flow::Stop);
            }
        }
        Ok(Flow::Continue)
    }
}

/// Record one sample of the current velocities (moments `m`, physical time `t`): the time
/// series, the pooled f(x) in the steady window and the next pending `vdf_at_tau` snapshot
/// (`snapshot_taus` sorted ascending; consumed in order).
pub(super) fn observe(
    p: &mut Progress,
    scene: &crate::scene::Scene,
    snapshot_taus: &[f64],
    state: &State,
    m: &crate::observables::Moments,
    t: f64,
) {
    let tau = state.tau();
    let t_sim = state.temperature();
    if tau >= scene.sampling.steady_from_tau && t_sim > 0.0 {
        p.histogram.add_scaled(&state.vel, 1.0 / t_sim.sqrt());
    }
    if let Some(&at) = snapshot_taus.get(p.snapshots.len())
        && tau >= at
        && t_sim > 0.0
    {
        let mut h = VelocityHistogram::new(
            scene.sampling.histogram_range,
            scene.sampling.histogram_bins,
        );
        h.add_scaled(&state.vel, 1.0 / t_sim.sqrt());
        p.snapshots.push((at, h));
    }
    let s = m.sonine();
    let u2 = p.velocity_unit * p.velocity_unit;
    p.samples.push(Sample {
        step: p.step,
        t,
        tau,
        temperature: m.temperature() * u2,
        a: [s.a2, s.a3, s.a4, s.a5],
        collisions: state.collisions,
    });
    p.next_sample = (tau / scene.sampling.interval_tau).floor() as u64 + 1;
}

/// `stem.xyz`, or `stem.xyz.gz` under `sampling.snapshot_gzip`.
fn snapshot_name(stem: &str, scene: &crate::scene::Scene) -> String {
    let ext = if scene.sampling.snapshot_gzip {
        "xyz.gz"
    } else {
        "xyz"
    };
    format!("{stem}.{ext}")
}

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
