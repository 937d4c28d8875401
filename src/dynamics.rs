//! One interface for every engine: [`Dynamics`], what a run, a benchmark or a test drives.
//!
//! A *dynamics* advances a synchronised [`State`] exactly from t to t + h and leaves every
//! particle synchronised at t + h (for the DSMC, which never moves positions, its velocities
//! only). Between two calls the caller may change every velocity (kicks, a centre-of-mass
//! reset, a rescale). Four implement it:
//! - [`Engine`], the synchronised engine (heated runs: a kick every dt),
//! - [`SweptEngine`], the swept-box engine (unheated runs: the relaxation, free cooling),
//! - [`FreeFlightEngine`], the classic free-flight comparator (benchmarks and tests),
//! - [`Dsmc`], the direct simulation Monte Carlo of the Boltzmann limit (`method = "dsmc"`).
//!
//! Each is built from the shared [`Physics`] (restitution, the collapse guard) and its own
//! tuning ([`EngineConfig`](crate::engine::EngineConfig)'s threads and collision log,
//! [`SyncTuning`](crate::engine::SyncTuning), the swept-box engine's
//! `reach`, the free-flight engine's `cell_width`, [`DsmcConfig`](crate::dsmc::DsmcConfig)'s density and key), then used
//! through `Box<dyn Dynamics>` (a run's choice: `run::protocol::dynamics`). A call does O(N) work at least, so the virtual
//! call costs nothing measurable.

use crate::collision::Physics;
use crate::dsmc::{Dsmc, DsmcCounters, DsmcError};
use crate::engine::{
    CollisionRecord, Engine, EngineError, FreeFlightEngine, PhaseTimes, Regime, SweptEngine,
};
use crate::formats::run::EngineCounters;
use crate::geometry::Vec3;
use crate::state::State;

/// Why a dynamics stopped: an event-driven engine's error or the DSMC's (their own messages).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DynamicsError {
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error(transparent)]
    Dsmc(#[from] DsmcError),
}

/// Work counters, cumulative over a dynamics' life: the two every engine has, then those only
/// some have (`None` where an engine has no such counter).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Collisions executed (the DSMC: accepted attempts).
    pub collisions: u64,
    /// Pair tests: pair-time evaluations of the event-driven engines (the synchronised
    /// engine's sweep and near list together), collision attempts of the DSMC.
    pub pair_tests: u64,
    /// Calls of `advance` (swept-box, free-flight).
    pub calls: Option<u64>,
    /// Calls handed to the synchronised engine, for a box too small for the engine's own grid
    /// (swept-box, free-flight).
    pub fallback_calls: Option<u64>,
    /// Substeps (synchronised, swept-box).
    pub substeps: Option<u64>,
    /// Escapes from a skin (synchronised).
    pub escapes: Option<u64>,
    /// Cell crossings (free-flight).
    pub crossings: Option<u64>,
    /// Substeps ended early by a collision that made a box too long (swept-box).
    pub truncations: Option<u64>,
    /// Column entries of the fills (swept-box).
    pub entries: Option<u64>,
    /// Near-list builds, at calls' starts and within calls (synchronised).
    pub near_list_rebuilds: Option<u64>,
    /// Wall time of each phase (synchronised, swept-box).
    pub phases: Option<PhaseTimes>,
    /// The regime of the last call (synchronised).
    pub last_regime: Option<Regime>,
}

/// An engine: advances a synchronised state by h, keeps its counters, says why it stopped.
pub trait Dynamics: Send {
    /// Subtract the uniform velocity `shift` from every velocity (a folded centre-of-mass
    /// reset), then advance `state` exactly from `state.time` to `state.time + h`: the same
    /// bits as [`crate::stages::com::subtract`] followed by [`Dynamics::advance`]. The
    /// synchronised engine folds the subtraction into its first reads of the velocities; the
    /// others subtract in a pass of their own.
    fn advance_shifted(
        &mut self,
        state: &mut State,
        h: f64,
        shift: Vec3,
    ) -> Result<(), DynamicsError>;

    /// Advance `state` exactly from `state.time` to `state.time + h`, every collision in time
    /// order; on return every particle is synchronised at the new time (and wrapped).
    fn advance(&mut self, state: &mut State, h: f64) -> Result<(), DynamicsError> {
        self.advance_shifted(state, h, [0.0; 3])
    }

    /// The shared physical parameters it runs with.
    fn physics(&self) -> Physics;

    /// Its work counters.
    fn counters(&self) -> Counters;

    /// Its counters as a task's `run.json` reports them (each engine's under its own names).
    fn report(&self) -> EngineCounters;

    /// The generator state a checkpoint must hold to resume bit for bit (the DSMC's; `None`
    /// for the event-driven engines, which draw no random numbers).
    fn generator(&self) -> Option<DsmcCounters> {
        None
    }

    /// Continue from a checkpoint's generator state (nothing for a deterministic engine).
    fn restore_generator(&mut self, _counters: DsmcCounters) {}

    /// Move the collisions recorded since the last call out (time, ids; empty unless the
    /// engine was built to record them, [`EngineConfig::record_collisions`](crate::engine::EngineConfig::record_collisions); the DSMC never
    /// does).
    fn take_log(&mut self) -> Vec<CollisionRecord> {
        Vec::new()
    }
}

/// Subtract `shift` from every velocity, then advance: the engines without a folded shift.
fn subtract_then<E>(
    state: &mut State,
    shift: Vec3,
    advance: impl FnOnce(&mut State) -> Result<(), E>,
) -> Result<(), DynamicsError>
where
    DynamicsError: From<E>,
{
    crate::stages::com::subtract(&mut state.vel, shift);
    Ok(advance(state)?)
}

impl Dynamics for Engine {
    fn advance_shifted(
        &mut self,
        state: &mut State,
        h: f64,
        shift: Vec3,
    ) -> Result<(), DynamicsError> {
        Ok(Engine::advance_shifted(self, state, h, shift)?)
    }

    fn physics(&self) -> Physics {
        self.config.physics
    }

    fn counters(&self) -> Counters {
        let near = self.near_list_stats();
        Counters {
            collisions: self.stats.collisions,
            pair_tests: self.stats.pair_tests + near.pair_tests,
            substeps: Some(self.stats.substeps),
            escapes: Some(self.stats.escapes),
            near_list_rebuilds: Some(near.rebuilds + near.inner_rebuilds),
            phases: Some(self.phases),
            last_regime: Some(self.last_regime()),
            ..Counters::default()
        }
    }

    fn report(&self) -> EngineCounters {
        let c = self.counters();
        EngineCounters::Synchronised {
            last_regime: c.last_regime,
            substeps: self.stats.substeps,
            escapes: self.stats.escapes,
            pair_tests: c.pair_tests,
            near_list_rebuilds: c.near_list_rebuilds,
        }
    }

    fn take_log(&mut self) -> Vec<CollisionRecord> {
        std::mem::take(&mut self.log)
    }
}

impl Dynamics for SweptEngine {
    fn advance_shifted(
        &mut self,
        state: &mut State,
        h: f64,
        shift: Vec3,
    ) -> Result<(), DynamicsError> {
        subtract_then(state, shift, |s| SweptEngine::advance(self, s, h))
    }

    fn physics(&self) -> Physics {
        self.config.physics
    }

    fn counters(&self) -> Counters {
        Counters {
            collisions: self.stats.collisions,
            pair_tests: self.stats.pair_tests,
            calls: Some(self.stats.calls),
            fallback_calls: Some(self.stats.fallback_calls),
            substeps: Some(self.stats.substeps),
            truncations: Some(self.stats.truncations),
            entries: Some(self.stats.entries),
            phases: Some(self.phases),
            ..Counters::default()
        }
    }

    fn report(&self) -> EngineCounters {
        EngineCounters::SweptBox {
            calls: self.stats.calls,
            substeps: self.stats.substeps,
            truncations: self.stats.truncations,
            pair_tests: self.stats.pair_tests,
        }
    }

    fn take_log(&mut self) -> Vec<CollisionRecord> {
        std::mem::take(&mut self.log)
    }
}

impl Dynamics for FreeFlightEngine {
    fn advance_shifted(
        &mut self,
        state: &mut State,
        h: f64,
        shift: Vec3,
    ) -> Result<(), DynamicsError> {
        subtract_then(state, shift, |s| FreeFlightEngine::advance(self, s, h))
    }

    fn physics(&self) -> Physics {
        self.config.physics
    }

    fn counters(&self) -> Counters {
        Counters {
            collisions: self.stats.collisions,
            pair_tests: self.stats.pair_tests,
            calls: Some(self.stats.calls),
            fallback_calls: Some(self.stats.fallback_calls),
            crossings: Some(self.stats.crossings),
            ..Counters::default()
        }
    }

    fn report(&self) -> EngineCounters {
        EngineCounters::FreeFlight {
            calls: self.stats.calls,
            crossings: self.stats.crossings,
            pair_tests: self.stats.pair_tests,
        }
    }

    fn take_log(&mut self) -> Vec<CollisionRecord> {
        std::mem::take(&mut self.log)
    }
}

impl Dynamics for Dsmc {
    fn advance_shifted(
        &mut self,
        state: &mut State,
        h: f64,
        shift: Vec3,
    ) -> Result<(), DynamicsError> {
        subtract_then(state, shift, |s| Dsmc::advance(self, s, h))
    }

    fn physics(&self) -> Physics {
        self.config.physics
    }

    fn counters(&self) -> Counters {
        Counters {
            collisions: self.stats.accepted,
            pair_tests: self.stats.attempts,
            ..Counters::default()
        }
    }

    fn report(&self) -> EngineCounters {
        EngineCounters::Dsmc {
            attempts: self.stats.attempts,
            accepted: self.stats.accepted,
            bound_raises: self.stats.bound_raises,
            bound_exceeded: self.stats.bound_exceeded,
            counters: self.counters,
        }
    }

    fn generator(&self) -> Option<DsmcCounters> {
        Some(self.counters)
    }

    fn restore_generator(&mut self, counters: DsmcCounters) {
        self.counters = counters;
    }
}
