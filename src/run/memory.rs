//! A whole scene run in memory: every task on the scene's thread pool, each advanced by a
//! [`TaskDriver`] with an observer of the caller's, then [`merge`]d. Nothing is written: no
//! run directory, no checkpoint, no relaxed state on disk (each seed's relaxation is computed
//! once and shared by its values of e in memory), and nothing is printed. The numbers are
//! those of `granular run` on the same scene, bit for bit (the task's files and the merge's
//! read back give the same values: [`super::result`]).
//!
//! ```no_run
//! # fn main() -> anyhow::Result<()> {
//! use granular::run::run_in_memory;
//! use granular::scene::Scene;
//! let mut scene = Scene::preset("quick")?;
//! scene.system.n = 2000;
//! scene.run.restitution = vec![0.9];
//! let run = run_in_memory(&scene)?;
//! println!("T_ss = {:?}", run.ensemble.summary.runs[0].t_ss);
//! # Ok(())
//! # }
//! ```

use anyhow::{Context, Result};

use super::merge::merge;
use super::observe::Observer;
use super::protocol::{Start, TaskDriver, relax};
use super::result::{EnsembleResult, TaskResult};
use super::task::TaskId;
use super::{StageChoice, run_tasks, task_list, task_threads};
use crate::scene::Scene;
use crate::state::State;

/// What [`run_in_memory_with`] returns.
pub struct MemoryRun<O> {
    /// Every task's result, in task order ([`task_list`]).
    pub tasks: Vec<TaskResult>,
    /// Every task's observer after its run, in the same order.
    pub observers: Vec<O>,
    /// The merge of the tasks.
    pub ensemble: EnsembleResult,
}

/// Run `scene` in memory without observers (see the module's text).
pub fn run_in_memory(scene: &Scene) -> Result<MemoryRun<()>> {
    run_in_memory_with(scene, |_| ())
}

/// Run `scene` in memory, each task watched by the observer `make` builds for it; the tasks
/// run at once on `execution.threads` threads, so each has its own observer. A task that its
/// observer stops ([`super::Flow::Stop`]) is an error here (nothing to resume from).
pub fn run_in_memory_with<O, F>(scene: &Scene, make: F) -> Result<MemoryRun<O>>
where
    O: Observer + Send,
    F: Fn(&TaskId) -> O + Sync,
{
    scene.validate()?;
    let stages = StageChoice::resolve(scene)?;
    let tasks = task_list(scene);
    let threads = task_threads(scene);
    let mut seeds: Vec<u64> = tasks.iter().map(|t| t.seed).collect();
    seeds.dedup();
    let relaxed: Vec<State> = run_tasks(threads, &seeds, |&seed| relax(scene, seed, &mut |_| {}))
        .into_iter()
        .collect::<Result<_>>()?;
    let done: Vec<(TaskResult, O)> = run_tasks(threads, &tasks, |t| {
        let k = seeds
            .iter()
            .position(|&s| s == t.seed)
            .expect("a task's seed");
        let state = relaxed[k].clone();
        let (task_stages, _) = stages.make(state.len())?;
        let start = Start::Relaxed {
            state,
            relaxation_computed: t.e_index == 0,
        };
        let mut obs = make(t);
        let driver = TaskDriver::new(scene, *t, start, task_stages, stages.note.clone());
        let result = driver
            .run(&mut obs)
            .with_context(|| format!("task seed {} e {}", t.seed, t.e))?
            .with_context(|| format!("task seed {} e {}: stopped", t.seed, t.e))?;
        Ok((result, obs))
    })
    .into_iter()
    .collect::<Result<_>>()?;
    let (results, observers): (Vec<TaskResult>, Vec<O>) = done.into_iter().unzip();
    let ensemble = merge(scene, &results)?;
    Ok(MemoryRun {
        tasks: results,
        observers,
        ensemble,
    })
}
