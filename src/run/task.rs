//! One task of a run in a run directory: one seed and one restitution coefficient e
//! (physics.md, "Protocol"), driven by [`super::protocol::TaskDriver`] with the file outputs
//! plugged in as observers.
//!
//! 1. The relaxed state of the seed ([`super::protocol::relax`]), computed once and shared (in
//!    `relaxed/`) by every e of the seed, or the task's checkpoint.
//! 2. The protocol, step by step, with three observers: the progress report
//!    ([`super::progress::ProgressObserver`]),
//!    the XYZ snapshots ([`XyzFiles`]) and the checkpoints at intervals and on signals
//!    ([`Checkpoints`]), from which a resumed task continues bit for bit.
//! 3. The task's files, each written atomically, from its
//!    [`TaskResult`](super::result::TaskResult).
//!
//! The types the protocol records (the task's identity, the checkpointed progress) are defined
//! here too, and re-exported by [`crate::run`].

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

use anyhow::{Context as _, Result};
use serde::{Deserialize, Serialize};

use super::observe::{Flow, Observer, SnapshotDue};
use super::progress::{ProgressObserver, RunProgress};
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
pub use crate::observables::Sample;

/// What happened to a task.
#[derive(Debug, PartialEq)]
pub(crate) enum Outcome {
    Finished,
    AlreadyDone,
    Interrupted,
}

/// The relaxed state of `seed` and whether this call computed it (false: read from
/// `relaxed/`). The tasks of one seed may run at once, as threads of one run or as separate
/// processes of a job array on a shared file system: an exclusive lock on
/// `relaxed/seedNNNN.lock` lets the first compute the relaxation while the others wait, then
/// read its state. The operating system drops the lock if its holder dies, so a killed task
/// leaves no stale lock; the state itself is written atomically, so a reader never sees half.
/// (On a network file system the lock is only as good as its lock service; NFSv4 and Lustre
/// with flock enabled honour it.)
fn relaxed(ctx: &RunContext, progress: &mut dyn FnMut(f64), seed: u64) -> Result<(State, bool)> {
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
    let state = relax(ctx.scene, seed, progress)?;
    checkpoint::save(&path, &ctx.scene_text, &state, &())?;
    Ok((state, true))
}

fn task_dir(ctx: &RunContext, task: &TaskId) -> PathBuf {
    ctx.out.join("tasks").join(task.dir_name())
}

/// Run (or resume, or skip if finished) one task.
pub(crate) fn run_task(ctx: &RunContext, progress: &RunProgress, task: &TaskId) -> Result<Outcome> {
    // The task's name, once, on any error of it.
    run_task_named(ctx, progress, task)
        .with_context(|| format!("task seed {} e {}", task.seed, task.e))
}

fn run_task_named(ctx: &RunContext, progress: &RunProgress, task: &TaskId) -> Result<Outcome> {
    let dir = task_dir(ctx, task);
    if dir.join("run.json").exists() {
        progress.add(ctx.scene.run.tau);
        return Ok(Outcome::AlreadyDone);
    }
    let ckpt = dir.join("checkpoint.ckpt");
    let start = if ckpt.exists() {
        let (state, saved): (State, Progress) = checkpoint::load(&ckpt, &ctx.scene_text)?;
        progress.add(state.tau());
        Start::Resume {
            state,
            progress: saved,
        }
    } else {
        let (state, relaxation_computed) = relaxed(ctx, &mut |dtau| progress.add(dtau), task.seed)?;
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
        ProgressObserver::new(progress, driver.state().tau()),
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

/// The XYZ configurations the scene asks for, written into the task directory `dir` as
/// `snapshot_tau<value>.xyz[.gz]` and `snapshot_end.xyz[.gz]` ([`crate::snapshot`]).
pub(crate) struct XyzFiles {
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
pub(crate) struct Checkpoints {
    path: PathBuf,
    scene_text: String,
    interval_s: f64,
    control: std::sync::Arc<super::Control>,
    last: Instant,
    epoch_seen: u64,
}

impl Checkpoints {
    /// Checkpoints into `path` under the run `ctx`, the interval counted from now.
    pub(crate) fn new(path: PathBuf, ctx: &RunContext) -> Self {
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
