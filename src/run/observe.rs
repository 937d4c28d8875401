//! What a running task tells the outside: the [`Observer`] trait that a [`TaskDriver`] calls
//! with each typed [`Sample`], each configuration snapshot that falls due and after each step.
//!
//! The driver itself writes nothing. `granular run` plugs in the file outputs as observers
//! (the XYZ snapshots, the checkpoints at intervals and on signals, the progress bar:
//! `super::task`), and writes the task's CSV and JSON files from its [`TaskResult`] at the
//! end; a library user plugs in their own (an observable of the velocities at every sample, a
//! stop condition) and writes nothing at all (`examples/scene_from_code.rs`). Observers
//! compose as tuples: `(a, (b, c))` is an observer that calls `a`, then `b`, then `c`.
//!
//! [`TaskResult`]: super::result::TaskResult

use anyhow::Result;

use super::protocol::{Sample, TaskDriver};
use crate::snapshot::FrameInfo;

/// What the driver does after an observer has seen a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// Stop the task here (after this step); a checkpoint written at this point resumes it.
    Stop,
}

/// A configuration snapshot that the scene asks for, due now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SnapshotDue {
    /// The `sampling.snapshot_at_tau` value it is for (the first sample past it), or None for
    /// the end of the run (`sampling.snapshot_at_end`).
    pub at_tau: Option<f64>,
    /// The frame's time, tau, e and velocity unit, as an XYZ file records them.
    pub info: FrameInfo,
}

/// Called by [`TaskDriver`] as it advances a task. Every method has a default that does
/// nothing, so an observer implements only what it needs; each gets the driver, read-only, for
/// the state ([`TaskDriver::state`]), the task, the scene and the progress so far.
pub trait Observer {
    /// A sample of the observables, just recorded (the state is the one it was taken from:
    /// heated runs in the middle of a step, after its kick).
    fn on_sample(&mut self, sample: &Sample, task: &TaskDriver) -> Result<()> {
        let _ = (sample, task);
        Ok(())
    }

    /// A configuration snapshot is due (called after the sample it belongs to; at the end,
    /// after the last sample). The driver counts it as written once this returns `Ok`.
    fn on_snapshot_due(&mut self, due: &SnapshotDue, task: &TaskDriver) -> Result<()> {
        let _ = (due, task);
        Ok(())
    }

    /// A step is complete (its time and counters updated, free cooling's rescale done): the
    /// point at which a checkpoint resumes bit for bit. [`Flow::Stop`] ends the task here.
    fn on_step(&mut self, task: &TaskDriver) -> Result<Flow> {
        let _ = task;
        Ok(Flow::Continue)
    }
}

/// No observer.
impl Observer for () {}

/// A borrowed observer (also `&mut *boxed` for a `Box<dyn Observer>`).
impl<O: Observer + ?Sized> Observer for &mut O {
    fn on_sample(&mut self, sample: &Sample, task: &TaskDriver) -> Result<()> {
        (**self).on_sample(sample, task)
    }
    fn on_snapshot_due(&mut self, due: &SnapshotDue, task: &TaskDriver) -> Result<()> {
        (**self).on_snapshot_due(due, task)
    }
    fn on_step(&mut self, task: &TaskDriver) -> Result<Flow> {
        (**self).on_step(task)
    }
}

/// Both, first `A` then `B`; the task stops after a step if either says [`Flow::Stop`] (both
/// see the step).
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn on_sample(&mut self, sample: &Sample, task: &TaskDriver) -> Result<()> {
        self.0.on_sample(sample, task)?;
        self.1.on_sample(sample, task)
    }
    fn on_snapshot_due(&mut self, due: &SnapshotDue, task: &TaskDriver) -> Result<()> {
        self.0.on_snapshot_due(due, task)?;
        self.1.on_snapshot_due(due, task)
    }
    fn on_step(&mut self, task: &TaskDriver) -> Result<Flow> {
        let a = self.0.on_step(task)?;
        let b = self.1.on_step(task)?;
        Ok(if a == Flow::Stop || b == Flow::Stop {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }
}
