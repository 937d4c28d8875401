//! Running a scene: every (seed, e) task on all cores, or one task of a job array, then the
//! merge into ensemble averages, the summary and the figures.
//!
//! The API in memory, from the bottom up: a [`TaskDriver`] ([`protocol`]) owns one task's
//! state, dynamics and stages and advances it a step at a time, handing each typed sample to an
//! [`Observer`] ([`observe`]); at its end it gives a [`TaskResult`] ([`result`]); [`merge()`]
//! turns the tasks' results into an [`EnsembleResult`]; [`run_in_memory`] ([`memory`]) does all
//! of it for a scene without touching a file (`bench accuracy`, `bench density` and
//! `examples/scene_from_code.rs` use it). [`run_scene`] is the same with a run directory: the
//! checkpoints, the XYZ snapshots and the progress bar plugged in as observers (`src/run/task.rs`, `src/run/progress.rs`), the
//! results written as files and merged from them ([`merge::merge_dir`]).
//!
//! A run directory holds `scene.toml` (the resolved scene), `relaxed/` (the shared relaxed
//! state of each seed, until the merge removes it), `tasks/<seed>_<e>/` (per task `timeseries.csv`, `vdf.csv`, `run.json`, or
//! a `checkpoint.ckpt` while unfinished, and the particle snapshots `snapshot_*.xyz[.gz]` that
//! the scene asks for, [`crate::snapshot`]) and, once merged, `timeseries.csv`, `vdf.csv`,
//! `summary.json`, `summary.md` and `figures/`.

pub mod checkpoint;
pub mod memory;
pub mod merge;
pub mod observe;
mod progress;
pub mod protocol;
pub mod result;
mod task;

pub use memory::{MemoryRun, run_in_memory, run_in_memory_with};
pub use merge::merge;
pub use observe::{Flow, Observer, SnapshotDue};
pub use protocol::{Start, Stepped, TaskDriver};
pub use result::{EnsembleResult, TaskResult};
pub use task::{Progress, Sample, TaskId};

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use anyhow::{Context, Result, bail};

use crate::scene::Scene;
use crate::stages::{self, Backend, CpuStages, Stages};
use progress::RunProgress;
use task::Outcome;

/// Flags set by signal handlers (or tests) and read by tasks at step boundaries.
#[derive(Debug)]
pub struct Control {
    /// SIGTERM / SIGINT: checkpoint and stop.
    pub stop: AtomicBool,
    /// Incremented by SIGUSR1: every task checkpoints once and goes on.
    pub checkpoint_epoch: AtomicU64,
    /// Every task checkpoints and stops when its step counter reaches this (tests of resume;
    /// `u64::MAX`, the default, never).
    pub stop_at_step: AtomicU64,
}

impl Default for Control {
    fn default() -> Self {
        Self {
            stop: AtomicBool::new(false),
            checkpoint_epoch: AtomicU64::new(0),
            stop_at_step: AtomicU64::new(u64::MAX),
        }
    }
}

impl Control {
    /// Install the handlers: SIGTERM and SIGINT stop after a checkpoint, SIGUSR1 checkpoints.
    pub fn with_signal_handlers() -> Result<Arc<Control>> {
        let control = Arc::new(Control::default());
        for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
            let c = control.clone();
            // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
            unsafe {
                signal_hook::low_level::register(sig, move || c.stop.store(true, Ordering::Relaxed))
            }?;
        }
        let c = control.clone();
        // SAFETY: as above.
        unsafe {
            signal_hook::low_level::register(signal_hook::consts::SIGUSR1, move || {
                c.checkpoint_epoch.fetch_add(1, Ordering::Relaxed);
            })
        }?;
        Ok(control)
    }
}

/// Which stage implementation tasks use, resolved once per run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StageKind {
    Cpu,
    Gpu,
}

/// The stage implementation of a run's tasks, resolved once from `execution.backend`
/// (measuring once for `auto`), then made afresh for each task.
#[derive(Clone, Debug)]
pub(crate) struct StageChoice {
    kind: StageKind,
    backend: Backend,
    /// What was chosen and why (recorded in run.json and printed).
    pub(crate) note: String,
}

impl StageChoice {
    /// Resolve the scene's backend for its N.
    pub(crate) fn resolve(scene: &Scene) -> Result<Self> {
        let (probe, note) = stages::create(scene.execution.backend, scene.system.n, Some(1))?;
        let kind = if probe.is_gpu() {
            StageKind::Gpu
        } else {
            StageKind::Cpu
        };
        Ok(Self {
            kind,
            backend: scene.execution.backend,
            note,
        })
    }

    /// A fresh stage implementation of the resolved kind for one task of `n` particles (one
    /// CPU thread: the tasks themselves fill the cores), and its name.
    pub(crate) fn make(&self, n: usize) -> Result<(Box<dyn Stages>, String)> {
        match self.kind {
            StageKind::Cpu => Ok((Box::new(CpuStages::new(Some(1))?), "cpu".into())),
            StageKind::Gpu => {
                let b = match self.backend {
                    Backend::GpuF32 => Backend::GpuF32,
                    _ => Backend::Gpu,
                };
                stages::create(b, n, Some(1))
            }
        }
    }
}

/// What every task of a run directory shares (the progress report apart: [`progress`]).
pub(crate) struct RunContext<'a> {
    pub(crate) scene: &'a Scene,
    /// The resolved scene as TOML (checkpoints carry it to refuse a resume under another).
    pub(crate) scene_text: String,
    pub(crate) out: PathBuf,
    pub(crate) control: Arc<Control>,
    stages: StageChoice,
    /// What was chosen and why (recorded in run.json and printed).
    pub(crate) backend_note: String,
}

impl<'a> RunContext<'a> {
    /// Resolve the backend (measuring once for `auto`).
    pub(crate) fn new(scene: &'a Scene, out: &Path, control: Arc<Control>) -> Result<Self> {
        let stages = StageChoice::resolve(scene)?;
        Ok(Self {
            scene,
            scene_text: scene.to_toml(),
            out: out.to_path_buf(),
            control,
            backend_note: stages.note.clone(),
            stages,
        })
    }

    /// A fresh stage implementation of the resolved kind for one task ([`StageChoice::make`]).
    pub(crate) fn make_stages(&self, n: usize) -> Result<(Box<dyn Stages>, String)> {
        self.stages.make(n)
    }
}

/// Options of `granular run`.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Overwrite a finished run directory.
    pub force: bool,
    /// Run only task K (0-based, seed-major) and skip the merge.
    pub task: Option<usize>,
    /// No progress bar.
    pub quiet: bool,
}

/// The tasks of a scene in task order.
pub fn task_list(scene: &Scene) -> Vec<TaskId> {
    scene
        .tasks()
        .into_iter()
        .map(|(seed, e_index)| TaskId {
            seed,
            e_index,
            e: scene.run.restitution[e_index],
        })
        .collect()
}

/// Prepare the run directory: a new one gets `scene.toml`; an existing one must hold the same
/// scene (then it is resumed), unless `force`, which clears it first.
pub(crate) fn prepare_dir(scene: &Scene, out: &Path, force: bool) -> Result<()> {
    let scene_path = out.join("scene.toml");
    if out.join("summary.json").exists() && !force {
        bail!(
            "{} holds a finished run (summary.json); use --force to overwrite it, or --out to choose another directory",
            out.display()
        );
    }
    if force && out.exists() {
        for sub in ["tasks", "relaxed", "figures"] {
            let p = out.join(sub);
            if p.exists() {
                std::fs::remove_dir_all(&p).with_context(|| format!("clearing {}", p.display()))?;
            }
        }
        for f in [
            "summary.json",
            "summary.md",
            "timeseries.csv",
            "vdf.csv",
            "scene.toml",
        ] {
            std::fs::remove_file(out.join(f)).ok();
        }
    }
    if scene_path.exists() {
        let old = std::fs::read_to_string(&scene_path)?;
        if old != scene.to_toml() {
            bail!(
                "{} holds a run of a different scene; resume it with `granular run {}`, or use --force or another --out",
                out.display(),
                out.display()
            );
        }
    } else {
        crate::formats::files::write_atomic(&scene_path, scene.to_toml().as_bytes())?;
    }
    Ok(())
}

/// For free cooling: each e whose homogeneous cooling state is unstable in the scene's box
/// (L above the shear-instability length L_c, [`crate::theory::instability`]), said with the
/// numbers and the fix. Heated runs have no such limit here.
pub fn homogeneity_warnings(scene: &Scene) -> Vec<String> {
    if scene.thermostat.kind != crate::scene::ThermostatKind::None {
        return Vec::new();
    }
    let (n, density) = (scene.system.n as f64, scene.system.density);
    let l = (n / density).cbrt();
    scene
        .run
        .restitution
        .iter()
        .filter_map(|&e| {
            let lc = crate::theory::shear_critical_length(e, density);
            (l > lc).then(|| {
                format!(
                    "free cooling at e = {e} in a box of L = {l:.1} > L_c = {lc:.1}: shear modes \
                     grow and the gas leaves the homogeneous cooling state (its a_k are then not \
                     the HCS's); for the HCS take N < {:.0} at n = {density}",
                    density * lc.powi(3)
                )
            })
        })
        .collect()
}

/// Run a scene into the run directory `out` (a new one, or one to resume): all tasks on
/// `execution.threads` threads (or one with `opts.task`), then merge. Returns the merged
/// summary's path, or None for a single task or an interrupted run. `control` carries the
/// signals ([`Control::with_signal_handlers`]; `Arc::new(Control::default())` for none).
pub fn run_scene(
    scene: &Scene,
    out: &Path,
    opts: &RunOptions,
    control: Arc<Control>,
) -> Result<Option<PathBuf>> {
    prepare_dir(scene, out, opts.force)?;
    if !opts.quiet {
        for w in homogeneity_warnings(scene) {
            eprintln!("warning: {w}");
        }
    }
    let tasks = task_list(scene);
    if let Some(k) = opts.task {
        if k >= tasks.len() {
            bail!(
                "--task {k} is out of range: this scene has {} tasks (0 to {}: {} seeds x {} values of e)",
                tasks.len(),
                tasks.len() - 1,
                scene.seeds.count,
                scene.run.restitution.len()
            );
        }
        let ctx = RunContext::new(scene, out, control)?;
        let progress = RunProgress::new(scene, 1, opts.quiet);
        eprintln!(
            "task {k}: seed {} e {}; stages: {}",
            tasks[k].seed, tasks[k].e, ctx.backend_note
        );
        let outcome = task::run_task(&ctx, &progress, &tasks[k])?;
        progress.finish();
        report_outcome(&outcome, out);
        return Ok(None);
    }
    let ctx = RunContext::new(scene, out, control)?;
    let progress = RunProgress::new(scene, tasks.len(), opts.quiet);
    if !opts.quiet {
        eprintln!(
            "{} tasks ({} seeds x {} values of e), N = {}; stages: {}",
            tasks.len(),
            scene.seeds.count,
            scene.run.restitution.len(),
            scene.system.n,
            ctx.backend_note
        );
    }
    let results = run_tasks(task_threads(scene), &tasks, |t| {
        task::run_task(&ctx, &progress, t)
    });
    progress.finish();
    let mut interrupted = false;
    for r in results {
        match r? {
            Outcome::Interrupted => interrupted = true,
            Outcome::Finished | Outcome::AlreadyDone => {}
        }
    }
    if interrupted {
        report_outcome(&Outcome::Interrupted, out);
        return Ok(None);
    }
    let summary = merge::merge_dir(out)?;
    Ok(Some(summary))
}

/// The worker threads a scene's tasks run on: `execution.threads` (0: all cores).
pub(super) fn task_threads(scene: &Scene) -> usize {
    match scene.execution.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    }
}

/// Stack of a task's worker thread: the main thread's 8 MiB, where `--task` runs its task.
const TASK_STACK: usize = 8 << 20;

/// `run` on every task, on `threads` plain worker threads that take the next task in order
/// (seed-major: the first task of a seed relaxes it, its other tasks wait on the seed's lock
/// file and then load the shared relaxed state, `task::relaxed`); the results in task order.
///
/// Plain threads rather than a rayon pool: a rayon worker that waits (a task's stages run on
/// their own one-thread pool, `StageChoice::make`) steals other jobs meanwhile, so a whole
/// other task ran on top of the waiting one's stack. The tasks nested as deep as the run had
/// tasks per thread (600 seeds overflowed the stack), and a task of a seed could come to wait
/// on that seed's lock held by the task beneath it.
pub(super) fn run_tasks<T: Sync, R: Send>(
    threads: usize,
    tasks: &[T],
    run: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    use std::sync::Mutex;
    use std::sync::atomic::AtomicUsize;
    let next = AtomicUsize::new(0);
    let results: Vec<Mutex<Option<R>>> = tasks.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads.clamp(1, tasks.len().max(1)))
            .map(|w| {
                std::thread::Builder::new()
                    .name(format!("task worker {w}"))
                    .stack_size(TASK_STACK)
                    .spawn_scoped(s, || {
                        loop {
                            let k = next.fetch_add(1, Ordering::Relaxed);
                            let Some(t) = tasks.get(k) else { break };
                            let r = run(t);
                            *results[k].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                        }
                    })
                    .expect("spawning a task worker thread")
            })
            .collect();
        for w in workers {
            if let Err(panic) = w.join() {
                std::panic::resume_unwind(panic);
            }
        }
    });
    results
        .into_iter()
        .map(|r| {
            r.into_inner()
                .unwrap_or_else(|p| p.into_inner())
                .expect("every task ran")
        })
        .collect()
}

fn report_outcome(outcome: &Outcome, out: &Path) {
    match outcome {
        Outcome::Interrupted => eprintln!(
            "interrupted: checkpoints written; resume with `granular run {}`",
            out.display()
        ),
        Outcome::AlreadyDone => eprintln!("task already finished"),
        Outcome::Finished => eprintln!(
            "task finished; merge with `granular merge {}` once all tasks are done",
            out.display()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::run_tasks;
    use std::cell::Cell;

    thread_local! {
        /// Tasks running on this thread now.
        static DEPTH: Cell<usize> = const { Cell::new(0) };
    }

    /// Tasks that wait on another rayon pool, as every task's CPU stages do (their own
    /// one-thread pool), run one at a time on each worker: none runs on top of another, and
    /// the results come back in task order. Under the former rayon task pool a waiting worker
    /// stole the next task, nesting them (600 seeds overflowed the stack).
    #[test]
    fn tasks_never_nest_on_a_worker() {
        let stages = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let tasks: Vec<u64> = (0..200).collect();
        let work = |t: u64| (0..1000u64).map(|x| x ^ t).sum::<u64>();
        let done = run_tasks(2, &tasks, |&t| {
            let depth = DEPTH.with(|d| {
                d.set(d.get() + 1);
                d.get()
            });
            let sum: u64 = (0..20).map(|_| stages.install(|| work(t))).sum();
            DEPTH.with(|d| d.set(d.get() - 1));
            (depth, sum)
        });
        assert_eq!(done.len(), tasks.len());
        for (t, &(depth, sum)) in tasks.iter().zip(&done) {
            assert_eq!(depth, 1, "task {t} ran on top of another");
            assert_eq!(sum, 20 * work(*t), "task {t}'s result out of order");
        }
    }
}
