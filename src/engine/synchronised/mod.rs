//! The synchronised engine, [`Engine`]: advances a synchronised [`State`] exactly from t to
//! t + h. Heated runs use it (every kick changes every velocity, so every prediction is
//! invalidated at every kick), and the swept-box and free-flight engines hand it the calls
//! they cannot take (boxes too small for their grids).
//!
//! The engine's regimes live in this folder, chosen per call by `regime.rs` ([`Regime`]) from
//! the call's length, the largest speed and the density:
//! - the *sweep* regime (the design below): substeps on the column grid with a global skin,
//!   every particle predicted at every call; for kicks about a mean free time / 40 and longer;
//! - the *near-list* regime (`near_list.rs`, `near_pairs.rs`): the pairs within `sigma + D`
//!   kept across calls, only those that may close their gap within the call tested; for the
//!   study's kicks, ~1/1000 of a mean free time;
//! - the *swept-box* regime: the call handed to the swept-box engine ([`SweptEngine`]) as one
//!   substep of per-particle boxes, where the sweep would need several substeps (a dilute gas,
//!   or long kicks).
//!
//! Files: this one (the engine, its counters, a call's loop of substeps and the sweep's
//! schedule), `substep.rs` (at each substep's start: the plan, the anchors and the grid's
//! rebuild), `midpoint.rs` (a call's first substep: the fast particles' midpoint anchors),
//! [`columns`] (the column grid, with `columns_*.rs`), `sweep/` (the half-shell sweep: every
//! slot's first event in the substep), `events.rs` (the event loop and its re-predictions).
//!
//! Design (performance.md; DynamO's split of prediction and execution):
//! - A step `[t, t + h]` is cut into substeps short enough that a particle at `skin_speeds`
//!   times the rms speed moves at most the skin D (`max_skin`) in one.
//! - At each substep start the column grid is rebuilt (columns along x of side `>= sigma + 2 D`,
//!   sorted by x; see [`columns`]), the slots are reordered by column and x, and every particle's
//!   earliest event *before the substep's end* is found by one half-shell sweep. No
//!   cell-crossing events exist: the only bookkeeping event is the rare *escape* of a particle
//!   that reaches the edge of its skin (faster than assumed, or sped up by a collision), which
//!   re-anchors it into its new column. In a call's first substep a particle fast enough to
//!   reach it is binned at its free-flight midpoint instead (`midpoint.rs`), which it
//!   does not leave.
//! - One pending event per particle, lazily invalidated by counters: the sweep's events sorted
//!   once (the event loop hints the data of those a few ahead), the later ones in a binary heap
//!   (the kernel's [`queue`]; `events.rs`: the execution, and the re-prediction after an event).
//! - Positions are streamed lazily; only collisions and the step end move them (escapes and
//!   substep boundaries do not), so the arithmetic is the same as the brute-force reference's.
//! - Within a call the particles live in one-cache-line [`Record`]s. At a call's first
//!   substep (the hot path of a kicked run: one substep per kick) the sweep itself gathers them
//!   from the state, plane by plane, just before it reads them, and lists the *near pairs*
//!   (anchors within the column width) on the way; the re-predictions after events then read
//!   those per-slot lists instead of searching the grid. They are written back at the end.
//! - [`PhaseTimes`] says where the time goes (`granular bench engine` prints it).
//!
//! Between two calls of [`Engine::advance`] the caller may change every velocity (the kicks).

pub(crate) mod columns;
mod events;
mod midpoint;
mod near_list;
mod regime;
mod substep;
mod sweep;
mod tuning;

use std::collections::BinaryHeap;
use std::sync::Arc;
use std::time::Instant;

use crate::engine::kernel::queue::{Event, NONE};
use crate::engine::kernel::record::{self, Record};
use crate::engine::kernel::threads::{run_on, thread_pool};
use crate::engine::kernel::{CollisionRecord, EngineConfig, EngineError, PhaseTimes, queue};
use crate::engine::swept::SweptEngine;
use crate::geometry::{Vec3, axpy};
use crate::state::State;
use columns::ColumnGrid;
use substep::REANCHORED;

pub use near_list::NearListStats;
pub use regime::Regime;
pub use tuning::SyncTuning;

/// Counters of the work done, cumulative over the engine's life.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EngineStats {
    pub substeps: u64,
    pub collisions: u64,
    pub escapes: u64,
    /// Slots anchored at their free-flight midpoints (the particles fast enough to leave a
    /// skin centred where they start), summed over first substeps.
    pub midpoints: u64,
    /// Popped events whose partner had changed (re-predicted) or whose owner had (discarded).
    pub stale_events: u64,
    pub pair_tests: u64,
}

/// The synchronised engine: configuration and scratch space, no physical state of its own.
///
/// `Engine::new(EngineConfig::new(e))`, then [`advance`](Self::advance) a [`State`] by any h
/// as often as needed, changing velocities in between (kicks); the
/// `dynamics::Dynamics` trait is the same through one interface for every engine.
/// `stats`, `phases` and `log` (the collisions, under `EngineConfig::record_collisions`)
/// accumulate over calls.
#[derive(Debug, Default)]
pub struct Engine {
    pub config: EngineConfig,
    /// Its own substeps' and regime's tuning.
    pub tuning: SyncTuning,
    pub stats: EngineStats,
    pub phases: PhaseTimes,
    pub log: Vec<CollisionRecord>,
    grid: ColumnGrid,
    /// The particles during a call, in slot order (column, then x).
    recs: Vec<Record>,
    /// Where each slot was binned (its skin's centre); see [`Engine::anchor_of`].
    anchor: Vec<Vec3>,
    /// In a call's first substep, where slot i's anchor is: [`AT_RECORD`], [`MIDPOINT`],
    /// [`PINNED`] or [`REANCHORED`].
    anchor_kind: Vec<u8>,
    /// Half the first substep's length (the midpoint anchors' shift is `vel half`).
    half: f64,
    /// The first substep's midpoint slots (by state index).
    midpoints: midpoint::MidpointSet,
    /// A first substep's near pairs (anchors within the column width; listed by the sweep,
    /// in each thread's scratch) as lists per slot: `near_list[near_start[i]..near_start[i +
    /// 1]]`. Empty `near_start` when the substep has none.
    near_start: Vec<u32>,
    near_list: Vec<u32>,
    best_t: Vec<f64>,
    best_p: Vec<u32>,
    order: Vec<u32>,
    scratch_r: Vec<Record>,
    scratch_a: Vec<Vec3>,
    /// The candidates of one prediction.
    cands: Vec<u32>,
    /// The sweep's events, sorted once with the earliest last (so that the event loop can
    /// hint the data of the events a few ahead), and the heap of the events predicted after
    /// it; the event loop pops the earlier of the two. With the bucket counts and the sorted
    /// copy of the schedule's sort.
    schedule: Vec<Event>,
    heap: BinaryHeap<Event>,
    schedule_counts: Vec<u32>,
    schedule_scratch: Vec<Event>,
    skin: f64,
    /// Every slot's local time equals the substep start (the first substep of a call).
    synced: bool,
    pool: Option<Arc<rayon::ThreadPool>>,
    /// One sweep scratch per thread.
    sweep_scratch: Vec<sweep::Scratch>,
    /// The near-list regime's list and scratch.
    near: near_list::NearList,
    /// The regime of the last call.
    last_regime: Regime,
    /// The calls' typical length (see `near_list_skin`).
    typical_h: f64,
    /// The uniform velocity this call subtracts as it first reads the state's velocities
    /// (see [`Engine::advance_shifted`]).
    shift: Vec3,
    /// The swept-box regime's engine (made at its first call).
    boxes: Option<Box<SweptEngine>>,
}

/// Subtract `shift` from every velocity in place (nothing for a zero shift), as
/// [`crate::stages::com::subtract`] does.
fn subtract(vel: &mut [Vec3], shift: Vec3) {
    if shift != [0.0; 3] {
        for v in vel {
            *v = crate::geometry::sub(*v, shift);
        }
    }
}

/// What one substep sees: the end of its window and the live skin.
#[derive(Clone, Copy)]
struct Window {
    end: f64,
    skin: f64,
}

impl Engine {
    /// An engine of `config` with the default [`SyncTuning`].
    pub fn new(config: EngineConfig) -> Self {
        Self::with_tuning(config, SyncTuning::default())
    }

    /// An engine of `config` with its own `tuning`.
    pub fn with_tuning(config: EngineConfig, tuning: SyncTuning) -> Self {
        Self {
            pool: thread_pool(config.threads),
            config,
            tuning,
            ..Default::default()
        }
    }

    /// Advance `state` exactly from `state.time` to `state.time + h`, processing every collision
    /// in time order; on return every particle is synchronised at the new time and wrapped.
    pub fn advance(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
        self.advance_shifted(state, h, [0.0; 3])
    }

    /// Subtract the uniform velocity `shift` from every particle, then [`Self::advance`]: the
    /// same bits as [`crate::stages::com::subtract`]`(&mut state.vel, shift)` followed by
    /// `advance`, without the subtraction's own pass over the velocities (the sweep regime
    /// subtracts as it first reads each velocity). This is how a kicked run folds its
    /// centre-of-mass reset into the engine (a uniform shift changes no relative velocity,
    /// hence no collision; [`crate::stages::Stages::step_folded`] returns the mean unsubtracted).
    pub fn advance_shifted(
        &mut self,
        state: &mut State,
        h: f64,
        shift: Vec3,
    ) -> Result<(), EngineError> {
        let pool = self.pool.clone();
        run_on(pool.as_deref(), || self.advance_here(state, h, shift))
    }

    /// [`Self::advance_shifted`] on the calling thread.
    fn advance_here(&mut self, state: &mut State, h: f64, shift: Vec3) -> Result<(), EngineError> {
        assert!(
            h >= 0.0 && h.is_finite(),
            "step length must be finite and >= 0"
        );
        let n = state.len();
        if state.bbox.length <= 2.0 {
            return Err(EngineError::BoxTooSmall {
                length: state.bbox.length,
            });
        }
        let mut first_sum_v2 = 0.0;
        if n > 1 && h > 0.0 {
            let t0 = Instant::now();
            // One pass: the largest speed, the plan's sum of v^2 and its midpoint candidates.
            let bound = self.midpoints.bound();
            let scan =
                regime::scan_velocities(&state.vel, shift, bound, &mut self.midpoints.candidates)?;
            self.phases.plan += t0.elapsed().as_secs_f64();
            if let Some(skin) = self.near_list_skin(state, h, scan) {
                subtract(&mut state.vel, shift);
                return self.advance_near_list(state, h, scan.v_max, skin);
            }
            if let Some(reach) = self.swept_boxes_reach(state, h, scan) {
                subtract(&mut state.vel, shift);
                return self.advance_swept_boxes(state, h, reach);
            }
            first_sum_v2 = scan.sum_v2;
            self.shift = shift;
        } else {
            subtract(&mut state.vel, shift);
        }
        self.near.invalidate();
        self.last_regime = Regime::Sweep;
        let t_start = state.time;
        let t_final = t_start + h;
        let mut now = t_start;
        let mut first = true;
        while now < t_final && n > 1 {
            let t0 = Instant::now();
            let win = self.plan_substep(state, first.then_some(first_sum_v2), now, t_final)?;
            let t1 = Instant::now();
            self.rebuild(state, first, now, win);
            first = false;
            let t2 = Instant::now();
            self.sweep(state, now, win);
            let t3 = Instant::now();
            let result = self.run_events(state, now, win);
            let t4 = Instant::now();
            let p = &mut self.phases;
            p.plan += (t1 - t0).as_secs_f64();
            p.rebuild += (t2 - t1).as_secs_f64();
            p.sweep += (t3 - t2).as_secs_f64();
            p.events += (t4 - t3).as_secs_f64();
            if let Err(e) = result {
                // Leave a consistent state behind: everyone at the moment of failure.
                if let EngineError::InelasticCollapse { time, .. } = e {
                    self.write_back(state, time);
                }
                return Err(e);
            }
            self.stats.substeps += 1;
            now = win.end;
        }
        if first {
            // No substep (h = 0 or fewer than two particles): free flight.
            for (p, v) in state.pos.iter_mut().zip(&state.vel) {
                *p = state.bbox.wrap(axpy(*p, *v, h));
            }
            state.time = t_final;
        } else {
            let t5 = Instant::now();
            self.write_back(state, t_final);
            self.phases.write_back += t5.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// Stream every record to time `t`, wrap it into the box, copy it back into the state (in
    /// slot order) and set the state's clock.
    fn write_back(&mut self, state: &mut State, t: f64) {
        record::write_back(&self.recs, state, t, self.pool.as_deref());
    }

    /// Earliest event of every slot before the window's end, then the heap.
    fn sweep(&mut self, state: &State, now: f64, win: Window) {
        let (n, bbox) = (state.len(), state.bbox);
        let first = self.synced;
        if first {
            // Filled by the sweep, with the records.
            self.best_t.resize(n, 0.0);
            self.best_p.resize(n, NONE);
        } else {
            self.best_t.clear();
            self.best_p.clear();
            for r in &self.recs {
                let (t, p) = sweep::escape_or_end(r.vel, now, win.end, win.skin);
                self.best_t.push(t);
                self.best_p.push(p);
            }
        }
        let threads = self.config.threads.max(1);
        self.sweep_scratch.resize_with(threads, Default::default);
        // `index_near` reads every scratch's near pairs; a sweep fills only those it uses.
        for s in &mut self.sweep_scratch {
            s.near.len = 0;
        }
        let gather = sweep::Gather {
            pos: &state.pos,
            vel: &state.vel,
            id: &state.id,
            order: &self.order,
            midpoint: &self.grid.shifted,
            skin: win.skin,
            shift: self.shift,
        };
        let window = (now, win.end);
        match &self.pool {
            Some(pool) if first => {
                // Records filled in parallel first (contiguous chunks), then swept in parallel.
                use rayon::prelude::*;
                let chunk = n.div_ceil(threads).max(1);
                let outs = self
                    .best_t
                    .par_chunks_mut(chunk)
                    .zip(self.best_p.par_chunks_mut(chunk));
                pool.install(|| {
                    self.recs
                        .par_chunks_mut(chunk)
                        .zip(outs)
                        .enumerate()
                        .for_each(|(k, (r, best))| gather.fill(k * chunk, window, r, best));
                });
                self.stats.pair_tests += sweep::half_shell_parallel(
                    &self.grid,
                    bbox,
                    &mut self.recs,
                    true,
                    window,
                    (&mut self.best_t[..], &mut self.best_p[..]),
                    &mut self.sweep_scratch,
                    pool,
                );
            }
            _ => {
                self.stats.pair_tests += sweep::half_shell(
                    &self.grid,
                    bbox,
                    &mut self.recs,
                    first.then_some(gather),
                    first,
                    first,
                    window,
                    (&mut self.best_t[..], &mut self.best_p[..]),
                    &mut self.sweep_scratch[0],
                );
            }
        }
        self.index_near(n, first);
        let events = &mut self.schedule;
        events.clear();
        for (k, (&t, &p)) in self.best_t.iter().zip(&self.best_p).enumerate() {
            if p != NONE {
                events.push(Event {
                    time: t.max(now),
                    owner: k as u32,
                    partner: p,
                    owner_count: 0,
                    partner_count: 0,
                });
            }
        }
        // In heap order, the earliest (the greatest) last.
        let scratch = (&mut self.schedule_counts, &mut self.schedule_scratch);
        queue::sort_by_time(events, scratch.0, scratch.1, (now, win.end));
        self.heap.clear();
    }
}
