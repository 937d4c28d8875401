//! The event-driven engine: advances a synchronised [`State`] exactly from t to t + h.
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
//!   reach it is binned at its free-flight midpoint instead (`engine/midpoint.rs`), which it
//!   does not leave.
//! - One pending event per particle, lazily invalidated by counters: the sweep's events sorted
//!   once (the event loop hints the data of those a few ahead), the later ones in a binary heap
//!   (`events.rs`: the execution, and the re-prediction after an event).
//! - Positions are streamed lazily; only collisions and the step end move them (escapes and
//!   substep boundaries do not), so the arithmetic is the same as the brute-force reference's.
//! - Within a call the particles live in one-cache-line [`record::Record`]s. At a call's first
//!   substep (the hot path of a kicked run: one substep per kick) the sweep itself gathers them
//!   from the state, plane by plane, just before it reads them, and lists the *near pairs*
//!   (anchors within the column width) on the way; the re-predictions after events then read
//!   those per-slot lists instead of searching the grid. They are written back at the end.
//! - [`PhaseTimes`] says where the time goes (`granular bench engine` prints it).
//!
//! Between two calls of [`Engine::advance`] the caller may change every velocity (the kicks).

mod calendar;
pub mod columns;
mod disjoint;
mod events;
mod free_flight;
mod huge;
mod midpoint;
mod near_list;
pub mod predict;
mod prefetch;
mod regime;
pub mod record;
mod substep;
mod sweep;
mod swept;

pub use free_flight::{DEFAULT_CELL_WIDTH, FreeFlightEngine, FreeFlightStats, MIN_DIMS};
pub use near_list::NearListStats;
pub use regime::Regime;
pub use swept::{DEFAULT_COLUMN_WIDTH, DEFAULT_REACH, SweptEngine, SweptStats};

use std::collections::BinaryHeap;
use std::sync::Arc;
use std::time::Instant;

use crate::geometry::{Vec3, axpy};
use crate::state::State;
use columns::{ColumnGrid, NONE};
use events::Event;
use record::Record;
use substep::REANCHORED;
pub(crate) use substep::checked_sum_speed2;

/// Parameters of the engine.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineConfig {
    /// Normal coefficient of restitution e, in (0, 1]. Default 1 (elastic).
    pub restitution: f64,
    /// Skin D bound in diameters. Larger skins mean wider columns (more candidates per
    /// prediction) but longer substeps; 1.0 (columns of ~3 diameters) is where the elastic
    /// benchmark is fastest at n = 0.02.
    pub max_skin: f64,
    /// The speed, in units of the rms speed, that may cross the skin in one substep without an
    /// escape event. 2 leaves ~0.7% of a Maxwellian gas faster: binned at their midpoints in a
    /// call's first substep (up to twice that speed), escaping in the later ones.
    pub skin_speeds: f64,
    /// Smallest column side (diameters). Columns narrower than the skin needs cost more in
    /// bookkeeping than they save in pair tests; see `granular bench engine`.
    pub min_cell_width: f64,
    /// Inelastic-collapse guard: more than this many collisions per particle in one substep
    /// (where ~0.1 are expected) stops the run with [`EngineError::InelasticCollapse`].
    pub collapse_limit: f64,
    /// Threads for the prediction sweep of synchronised substeps (planes split among them;
    /// bit for bit the one-thread result). 1 = sequential. Default 1: a run fills the cores
    /// with tasks, which scales better.
    pub threads: usize,
    /// Record every collision (time, ids) for tests.
    pub record_collisions: bool,
    /// Which regime advances a call: [`Regime::Auto`] (the default) lets the engine choose
    /// from the step, the speeds and the density; the others force one (tests, benchmarks).
    pub regime: Regime,
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            restitution: 1.0,
            max_skin: 1.0,
            skin_speeds: 2.0,
            min_cell_width: 2.0,
            collapse_limit: 1000.0,
            threads: 1,
            record_collisions: false,
            regime: Regime::Auto,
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

/// Wall time of each phase of [`Engine::advance`], cumulative over the engine's life, in
/// seconds: where a step's time goes (`granular bench engine` reports it). A few clock reads
/// per substep, far below a substep's cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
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

/// The engine: configuration and scratch space, no physical state of its own.
#[derive(Debug, Default)]
pub struct Engine {
    pub config: EngineConfig,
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
}

/// What one substep sees: the end of its window and the live skin.
#[derive(Clone, Copy)]
struct Window {
    end: f64,
    skin: f64,
}

impl Engine {
    pub fn new(config: EngineConfig) -> Self {
        Self {
            pool: thread_pool(config.threads),
            config,
            ..Default::default()
        }
    }

    /// Advance `state` exactly from `state.time` to `state.time + h`, processing every collision
    /// in time order; on return every particle is synchronised at the new time and wrapped.
    pub fn advance(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
        let pool = self.pool.clone();
        run_on(pool.as_deref(), || self.advance_here(state, h))
    }

    /// [`Self::advance`] on the calling thread.
    fn advance_here(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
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
        if n > 1 && h > 0.0 {
            let t0 = Instant::now();
            let v_max = regime::max_speed(&state.vel)?;
            self.phases.plan += t0.elapsed().as_secs_f64();
            if let Some(skin) = self.near_list_skin(state, h, v_max) {
                return self.advance_near_list(state, h, v_max, skin);
            }
        }
        self.near.invalidate();
        self.last_regime = Regime::Sweep;
        let t_start = state.time;
        let t_final = t_start + h;
        let mut now = t_start;
        let mut first = true;
        while now < t_final && n > 1 {
            let t0 = Instant::now();
            let win = self.plan_substep(state, first, now, t_final)?;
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
        events::sort_by_time(events, scratch.0, scratch.1, (now, win.end));
        self.heap.clear();
    }
}

/// Fewest particles for which a call's passes over all of them (the column grid's counting
/// sort, the swept boxes and their fill's counting sort, the write-back) run on the pool's
/// threads: handing work to them costs some microseconds.
pub const PARALLEL_MIN_SLOTS: usize = 1 << 15;

/// `pool` where a pass has at least [`PARALLEL_MIN_SLOTS`] items to split, else none.
pub(crate) fn pool_for(
    pool: Option<&rayon::ThreadPool>,
    items: usize,
) -> Option<&rayon::ThreadPool> {
    pool.filter(|_| items >= PARALLEL_MIN_SLOTS)
}

/// An engine's thread pool: `threads` threads, or none for one (shared, so that a call can
/// run on it while the engine that holds it is borrowed).
pub(crate) fn thread_pool(threads: usize) -> Option<Arc<rayon::ThreadPool>> {
    (threads > 1).then(|| {
        Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("rayon thread pool"),
        )
    })
}

/// Run a whole engine call `f` on `pool` if there is one, else here. On the pool, the call's
/// sequential parts run on one of its threads, so that no idle thread of the pool, waiting
/// for work after a parallel part, competes with them for a core.
pub(crate) fn run_on<R: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}

/// Two distinct mutable elements of a slice (shared with the free-flight engine).
pub(crate) fn pair_mut<T>(v: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    assert_ne!(i, j);
    if i < j {
        let (a, b) = v.split_at_mut(j);
        (&mut a[i], &mut b[0])
    } else {
        let (a, b) = v.split_at_mut(i);
        (&mut b[0], &mut a[j])
    }
}
