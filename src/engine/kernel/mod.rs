//! The shared kernel of the engines: what each of them predicts, stores and schedules with.
//!
//! - [`predict`]: the pair time and free streaming, pure functions of two trajectories (the
//!   brute-force reference, `src/reference.rs`, uses the same ones, hence the same collision
//!   sequences bit for bit).
//! - [`record`]: the one-cache-line particle [`Record`](record::Record) of the synchronised and
//!   swept-box engines, a collision between two of them, and the write-back into the state.
//! - [`queue`]: one pending [`Event`](queue::Event) per slot, the sweep's schedule sorted once
//!   and the heap after it (the synchronised and swept-box engines; the free-flight engine's
//!   calendar queue is its own).
//! - [`prefilter`]: the vectorised, conservative prefilter of batches of candidate pairs (the
//!   synchronised engine's sweep, the swept-box engine's sweep).
//! - [`sort`], [`disjoint`], [`threads`], [`prefetch`], [`huge`]: the stable insertion sort of
//!   nearly sorted input, disjoint writes of parallel counting sorts (and a collision's two
//!   slots), the thread pools, cache hints and huge pages.
//! - Here: what every engine takes and gives back ([`EngineConfig`], [`EngineError`],
//!   [`CollisionRecord`], [`PhaseTimes`]) and the check of the velocities at a call's entry.

pub(in crate::engine) mod disjoint;
pub(in crate::engine) mod huge;
pub mod predict;
pub(in crate::engine) mod prefetch;
pub(in crate::engine) mod prefilter;
#[cfg(all(target_arch = "x86_64", target_feature = "sse4.1"))]
mod prefilter_avx2;
pub(in crate::engine) mod queue;
pub mod record;
pub(in crate::engine) mod sort;
pub(in crate::engine) mod threads;

pub use crate::collision::Physics;
use crate::geometry::{Vec3, norm2};
use crate::state::State;

/// What every event-driven engine takes: the shared [`Physics`] (restitution, collapse guard)
/// and how it runs (threads, the collision log). Each engine's own tuning is its own: the
/// synchronised engine's [`SyncTuning`](crate::engine::SyncTuning), the swept-box engine's
/// `reach` and `column_width`, the free-flight engine's `cell_width`.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineConfig {
    /// Restitution and the collapse guard.
    pub physics: Physics,
    /// Threads of a call (the synchronised engine's prediction sweep, the swept-box engine's
    /// whole call; bit for bit the one-thread result). 1 = sequential. Default 1: a run fills
    /// the cores with tasks, which scales better.
    pub threads: usize,
    /// Record every collision (time, ids) for tests.
    pub record_collisions: bool,
}

impl EngineConfig {
    /// Restitution `e`, the default collapse guard, one thread, no log.
    pub fn new(restitution: f64) -> Self {
        Self {
            physics: Physics::new(restitution),
            ..Self::default()
        }
    }
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            physics: Physics::default(),
            threads: 1,
            record_collisions: false,
        }
    }
}

/// Why the engine stopped.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EngineError {
    #[error(
        "inelastic collapse at t = {time:.6e}: {collisions} collisions among {n} particles within one substep of length {substep:.3e} (more than {limit} per particle); raise the restitution coefficient, lower the density, or enable a collapse guard"
    )]
    InelasticCollapse {
        time: f64,
        collisions: u64,
        n: usize,
        substep: f64,
        limit: f64,
    },
    #[error("the box (L = {length}) is too small for hard spheres of diameter 1: it needs L > 2")]
    BoxTooSmall { length: f64 },
    #[error("a velocity is not finite (slot {slot}): the state is corrupt")]
    NonFiniteVelocity { slot: usize },
}

/// Sum of v^2 over all particles, refusing a non-finite velocity (the swept-box and free-flight
/// engines check at entry).
pub(crate) fn checked_sum_speed2(state: &State) -> Result<f64, EngineError> {
    checked_sum_of_speed2(state.vel.iter(), |_, _, _| {})
}

/// Sum of v^2 over velocities, refusing a non-finite one (the error names its slot); `each`
/// sees every (slot, v^2, velocity) on the way.
pub(in crate::engine) fn checked_sum_of_speed2<'a>(
    vel: impl Iterator<Item = &'a Vec3>,
    mut each: impl FnMut(usize, f64, &Vec3),
) -> Result<f64, EngineError> {
    let mut sum_v2 = 0.0;
    for (slot, v) in vel.enumerate() {
        let v2 = norm2(*v);
        if !v2.is_finite() {
            return Err(EngineError::NonFiniteVelocity { slot });
        }
        sum_v2 += v2;
        each(slot, v2, v);
    }
    Ok(sum_v2)
}

/// One collision, for tests: time and the two permanent ids (smaller first).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionRecord {
    pub time: f64,
    pub ids: (u32, u32),
}

impl CollisionRecord {
    /// The collision of the particles with ids a and b at `time`.
    pub fn new(time: f64, a: u32, b: u32) -> Self {
        Self {
            time,
            ids: (a.min(b), a.max(b)),
        }
    }
}

/// Wall time of each phase of [`Engine::advance`](crate::engine::Engine::advance), cumulative
/// over the engine's life, in seconds: where a step's time goes (`granular bench engine`
/// reports it). A few clock reads per substep, far below a substep's cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseTimes {
    /// Choosing the substep (one pass over the velocities).
    pub plan: f64,
    /// Binning, sorting and gathering the records in the new slot order.
    pub rebuild: f64,
    /// Every slot's earliest event: listing, prefilter, pair tests, the heap.
    pub sweep: f64,
    /// Executing the events in time order, with their re-predictions.
    pub events: f64,
    /// Streaming every particle to the step's end and copying it back into the state.
    pub write_back: f64,
}

impl PhaseTimes {
    /// Add `other`'s time to each phase.
    pub fn add(&mut self, other: &Self) {
        self.plan += other.plan;
        self.rebuild += other.rebuild;
        self.sweep += other.sweep;
        self.events += other.events;
        self.write_back += other.write_back;
    }

    /// Each phase's time from `before` to `self`, times `scale`.
    pub fn since(&self, before: &Self, scale: f64) -> Self {
        Self {
            plan: (self.plan - before.plan) * scale,
            rebuild: (self.rebuild - before.rebuild) * scale,
            sweep: (self.sweep - before.sweep) * scale,
            events: (self.events - before.events) * scale,
            write_back: (self.write_back - before.write_back) * scale,
        }
    }
}
