//! The event-driven engines: each advances a [`State`](crate::state::State) exactly from t to
//! t + h, every collision in time order, and leaves every particle synchronised at t + h.
//!
//! Which engine runs when (`run::protocol::dynamics` picks):
//! - `synchronised/`: [`Engine`], the synchronised engine, in three regimes it chooses per call
//!   ([`Regime`]): substeps with one skin for all particles on a column grid, each substep's
//!   first events found by a half-shell sweep (kicks of ~1/40 of a mean free time at the
//!   study's density), the near pairs kept across calls (the study's kicks, ~1/1000 of a mean
//!   free time), or the call handed to the swept-box engine below where the sweep would need
//!   several substeps (a dilute gas, long kicks). **Heated runs**: the thermostat's kicks
//!   change every velocity every dt, and so every prediction. Also what the two below hand the
//!   calls their grids cannot take (a box too small for them, N < 2).
//! - `swept/`: [`SweptEngine`], the swept-box engine: substeps in which each particle's
//!   candidates come from its own swept box. **Unheated runs** (the relaxation before every
//!   run, free cooling), and the heated calls that the synchronised engine hands it.
//! - `free_flight/`: [`FreeFlightEngine`], the free-flight comparator: classic asynchronous
//!   EDMD, fixed cells and crossing events. **Benchmarks and tests only** (`granular bench
//!   engine --engine free-flight`, `tests/free_flight.rs`, `tests/swept.rs`); no run uses it.
//! - `src/reference.rs` (outside this folder): the brute-force all-pairs engine. **Tests
//!   only**: the collision sequence that every engine reproduces bit for bit.
//!
//! `kernel/`, the parts that more than one engine shares:
//! - [`predict`]: the pair time and free streaming, pure functions of two trajectories (why
//!   every engine and the reference give the same collision sequence);
//! - `record.rs`: the one-cache-line particle record of the synchronised and swept-box engines,
//!   a collision of two records, the write-back into the state;
//! - `queue.rs`: the event queue of those two (one pending event per slot, a substep's sweep's
//!   events sorted once, a heap after them); `prefilter.rs`: the vectorised prefilter of
//!   candidate pairs that both their sweeps run. The free-flight engine keeps its own calendar
//!   queue (`free_flight/calendar.rs`);
//! - what every engine takes and gives back ([`Physics`], [`EngineConfig`], [`EngineError`],
//!   [`CollisionRecord`], [`PhaseTimes`]), its thread pool ([`PARALLEL_MIN_SLOTS`]), and small
//!   helpers: the insertion sort of nearly sorted input, disjoint writes of the parallel
//!   counting sorts, prefetch hints, huge pages.
//!
//! A part that one engine alone uses lives in that engine's folder (the synchronised engine's
//! tuning, [`SyncTuning`], in `synchronised/`). The one interface of all the engines, and of
//! the DSMC, is the `Dynamics` trait of `src/dynamics.rs`, above them.

mod free_flight;
mod kernel;
mod swept;
mod synchronised;

pub use free_flight::{DEFAULT_CELL_WIDTH, FreeFlightEngine, FreeFlightStats, MIN_DIMS};
pub use kernel::threads::PARALLEL_MIN_SLOTS;
pub use kernel::{CollisionRecord, EngineConfig, EngineError, PhaseTimes, Physics, predict};
pub use swept::{
    DEFAULT_COLUMN_WIDTH, DEFAULT_REACH, REACH_DENSITY, REACH_EXPONENT, SweptEngine, SweptStats,
    default_reach,
};
pub use synchronised::{Engine, EngineStats, NearListStats, Regime, SyncTuning};
