//! The swept-box engine: synchronised substeps with a *per-particle* reach, for runs whose
//! velocities change only by collisions between calls (elastic relaxation, free cooling), and
//! for the kicked calls that the synchronised engine hands it as one substep (its swept-box
//! regime: a dilute gas, long kicks). Any velocities may change between calls.
//!
//! Design:
//! - A call is cut into substeps `[t0, t1]` of about `reach / v_rms`. At each substep start
//!   every particle's *swept box* (the axis-aligned box its sphere covers until t1, see
//!   [`boxes`]) is entered into every column along x that its y and z ranges overlap, the
//!   entries are sorted by column and the boxes' lower x (one counting sort by column and
//!   x-bucket, then an insertion sort per column), and one sweep over the columns tests every
//!   pair of overlapping boxes once: each slot's earliest collision before t1. The filters
//!   that pick the pairs run without data-dependent branches.
//! - A pair can touch only if its boxes overlap, so a slow particle has a small box and few
//!   candidates while a fast one has a long box: the reach is the particle's own, not the
//!   fastest one's (the synchronised [`Engine`](super::Engine)'s skin is global, and its
//!   columns must hold the fastest particle's reach). There are no cell crossings and no skin
//!   escapes: a collision registers the two new boxes (from the collision to t1) in cells
//!   (the columns cut along x), and the re-predictions query the columns and the cells with
//!   them.
//! - One pending event per particle, invalidated lazily by collision counters (as in the
//!   synchronised engine), which start at zero in each substep: a slot's counter also tells
//!   whether it registered a box in the substep. The sweep's events are sorted once, the
//!   later predictions go to a small binary heap beside them. Positions are streamed lazily
//!   with the brute-force reference's arithmetic ([`super::predict`]): the same collision
//!   sequence bit for bit.
//! - A box may span at most half the columns and a quarter of the box (so that the first common
//!   column of two boxes and the nearest image of a pair are unique). The substep is capped
//!   for the fastest particle; a collision that gives a particle a longer box ends the substep
//!   at that collision (`truncations`).
//!
//! The records are sorted by column (and coarsely by x) every `SORT_EVERY` substeps and
//! written back in that order; the caller may change any velocity between calls.
//!
//! The sweep hands its pairs in batches to the kernel's vectorised streamed prefilter (the
//! synchronised engine's sweep runs it too; a conservative closest-approach test), and only the
//! pairs it keeps get the exact pair time. After a collision both slots' queries run before the two registrations, so that
//! the candidates' record misses overlap the registrations.
//!
//! With `config.threads` > 1 the whole call runs on a thread pool; the fill (the boxes, their
//! column spans, the counting sort: chunks of slots, and the per-column sorts: chunks of
//! columns) and the sweep (chunks of columns; its contact times are folded in one thread) run
//! on its threads (the passes over the boxes from [`super::PARALLEL_MIN_SLOTS`] boxes, the
//! sorts and the sweep from [`boxes::PARALLEL_MIN_ENTRIES`] entries); the results are the
//! one-thread ones bit for bit.
//!
//! Cost (`granular bench engine --n 100000,500000 --work 2e6 --engine swept`, the 2-core AMD
//! development machine, one thread, columns of 6): 3.3 us per collision at N = 1e5 and 3.85
//! at 5e5 against 8.1 and 11.3 for the free-flight engine; at N = 1e5 its
//! `phase_us_per_collision` splits a collision into the fill (~1.07 us: boxes, entries,
//! sorts), the sweep (~0.84) and the events (~1.31: two re-predictions, two registrations).
//! Two threads (`--threads 2`): 2.85 and 3.05 (the events stay on one). On the Intel
//! machine of the latest rounds, with the 16-byte grid entries ([`entry`]) and columns of 9:
//! 1.85-2.45 and 2.66-3.59 us at N = 1e5 and 5e5 (lone runs, drifting with the machine's
//! neighbours; f4a017b, before those, gave 2.19-3.13 and 3.52-6.16 alternating with them),
//! split at N = 1e5 into the fill 0.68, the sweep 0.49 and the events 0.67
//! (docs/performance.md).

mod boxes;
mod bucket;
mod entry;
mod events;

use std::collections::BinaryHeap;
use std::time::Instant;

use super::kernel::huge::reserve_huge;
use super::kernel::queue::Event;
use super::kernel::record::{self, Record};
use super::kernel::threads::{run_on, thread_pool};
use super::kernel::{CollisionRecord, EngineConfig, EngineError, PhaseTimes, checked_sum_speed2};
use super::synchronised::Engine;
use crate::geometry::{Vec3, axpy, truncate_to_index};
use crate::state::State;
use boxes::BoxColumns;
pub use boxes::SweptBox;

/// Default substep, as the distance (diameters) a particle at the rms speed travels in one.
/// Longer substeps mean fewer sweeps per collision but longer boxes (more candidates each,
/// and more re-registered boxes to search). Measured at N = 1e5 with columns of 6 (`granular
/// bench engine --engine swept --reach ...`, us per collision, when the defaults were chosen,
/// before the later event and fill changes): 1.5: 5.6, 2: 5.4, 3: 5.9; again at commit
/// "collision counters reset at each substep" (`--work 1e6`): 1.5: 4.18, 2: 3.92, 2.5: 3.94,
/// 3: 4.04; again at 2c02e01 (`--n 100000,500000 --work 1e6`, two runs each, N = 1e5 / 5e5):
/// 2: 3.21-3.31 / 3.79-3.80, 2.5: 3.19-3.25 / 3.85, 3: 3.31-3.37 / 4.04-4.09.
pub const DEFAULT_REACH: f64 = 2.0;

/// The density (the study's) at and above which the substep's reach is [`DEFAULT_REACH`].
pub const REACH_DENSITY: f64 = 0.02;

/// How the default reach grows below [`REACH_DENSITY`]: as `(REACH_DENSITY / n)^REACH_EXPONENT`.
/// A dilute gas has few candidates per box, so its boxes may be longer before their searches
/// cost more than the fills they save. The optimum measured in the elastic benchmark (`granular
/// bench engine --n 20000 --density n --versus reach=R`, one thread, ratios side by side) lies
/// at 2-4 diameters for n = 0.02 (flat: 3 and 4 within 1.5% of 2), 4-6 at n = 0.01 (ratios to
/// 2: 3 0.87, 4 0.82, 6 0.80, 8 0.87), 8-12 at 0.005 (4 0.75, 8 0.68, 12 0.69, 16 0.86) and
/// about 11 at 0.0025 (4 0.67, 8 0.56, 11 0.54, 16 0.58); at n = 0.1 1, 1.5 and 3 are all
/// within 0.7% of 2. This exponent puts the reach at 3.6, 6.5 and 11.7 there.
pub const REACH_EXPONENT: f64 = 0.85;

/// The default substep reach (diameters travelled at the rms speed) at number density
/// `density`: [`DEFAULT_REACH`] at and above [`REACH_DENSITY`], growing as
/// `(REACH_DENSITY / n)^REACH_EXPONENT` below it.
pub fn default_reach(density: f64) -> f64 {
    if density > 0.0 && density < REACH_DENSITY {
        DEFAULT_REACH * (REACH_DENSITY / density).powf(REACH_EXPONENT)
    } else {
        DEFAULT_REACH
    }
}

/// Default column side (diameters). Any side is exact; wide columns mean fewer entries per box
/// (each box enters every column it overlaps) and longer sorted lists. Measured at N = 1e5,
/// reach 2 (`--cell-width ...`, same build): 2.5: 6.1, 3: 5.8, 4: 5.5, 5: 5.4, 6: 5.4, 8: 5.5;
/// again with the reach scan's second build: 5: 4.01, 6: 3.92, 8: 3.99; and at 2c02e01
/// (N = 1e5 / 5e5, as for the reach): 5: 3.46-3.50 / 3.92-3.95, 6: 3.27-3.36 / 3.79-3.93,
/// 7: 3.23-3.28 / 3.83-3.87, 8: 3.26-3.30 / 3.94-3.96 (7 and 6 within the noise; an AMD
/// EPYC machine, 512 KiB of L2 a core). On an Intel Xeon one (2 MiB of L2 a core), side by side
/// in one run (`granular bench engine --n 10000,100000,500000 --work 3e6 --versus
/// cell-width=6`, from a build with 7), 6 costs 3.7% / 6.0% / 2.9% more than 7 at N = 1e4 / 1e5
/// / 5e5; 8 costs -2.4% / +1.0% (N = 1e5 / 5e5) and 9 -2.1% / -0.2%: 7 was the side that was
/// no slower on either machine. With the 16-byte grid entries (cheaper to write, sort and
/// scan, so longer lists cost less), from a build with 7 (`--versus cell-width=W`, `--work
/// 6e6`, N = 1e5 / 5e5): 6 costs +3.3% / +0.6%, 8 -1.3% / -1.1%, 9 +1.0% / -3.6% (at
/// `--work 1.2e7`, N = 1e5: -1.1%), 10 -1.3% / -3.5%: 9.
pub const DEFAULT_COLUMN_WIDTH: f64 = 9.0;

/// The records are sorted by column and x-bin every this many substeps (a particle moves ~`reach`
/// per substep, so the order stays good for a few; sorting costs about a third of a fill).
const SORT_EVERY: usize = 3;

/// x-bins per column of the records' sort: the records are sorted by column and, within a
/// column, by x to a bin of `L / RECORD_XBINS` (~2.7 diameters at N = 1e5, ~4.6 at 5e5), so
/// that the fill's scatter into (column, x-bucket) and the sweep's record reads run nearly in
/// order. Measured (`granular bench engine --n 100000,500000 --work 1e6`, us per collision at
/// N = 1e5 / 5e5, alternating builds): columns only 3.46 / 3.94, 16 bins 3.34-3.40 /
/// 3.85-3.96, 32: 3.33 / 3.87, 64: 3.26-3.33 / 3.88-3.92, 128: 3.32 / 3.86; the previous
/// fill (a counting sort by column, then a bucket sort per column) gave 3.34 / 4.00 with
/// columns only and 3.47 / 4.17 with 64 bins.
const RECORD_XBINS: usize = 64;

/// Fewest columns per side: a box spans at most half of them.
const MIN_DIMS: usize = 6;

/// Counters of the work done, cumulative over the engine's life.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SweptStats {
    pub calls: u64,
    /// Calls handed to [`Engine`] (boxes shorter than 6 diameters, N < 2, or h = 0).
    pub fallback_calls: u64,
    pub substeps: u64,
    pub collisions: u64,
    /// Substeps ended early by a collision that made a box too long.
    pub truncations: u64,
    /// Popped events whose owner or partner had collided since.
    pub stale_events: u64,
    /// Pair-time evaluations.
    pub pair_tests: u64,
    /// Column entries of the substeps' fills.
    pub entries: u64,
}

/// The swept-box engine: configuration and scratch space, no physical state of its own.
#[derive(Debug)]
pub struct SweptEngine {
    /// Restitution, collapse limit and recording are used; the substep fields are ignored.
    pub config: EngineConfig,
    /// Substep length as the distance travelled at the rms speed (diameters); `None` (the
    /// default): [`default_reach`] at the gas's density.
    pub reach: Option<f64>,
    /// Smallest column side (diameters, > 1); [`DEFAULT_COLUMN_WIDTH`].
    pub column_width: f64,
    pub stats: SweptStats,
    pub phases: PhaseTimes,
    /// Every collision (time, ids) when `config.record_collisions`.
    pub log: Vec<CollisionRecord>,
    recs: Vec<Record>,
    /// The slots that collided in the substep: their collision counters, which tell whether
    /// a slot registered a box in the substep, are reset at the next one.
    collided: Vec<u32>,
    cols: BoxColumns,
    best_t: Vec<f64>,
    best_p: Vec<u32>,
    /// The sweep's events, sorted with the earliest last; and the heap of the events
    /// predicted after it.
    schedule: Vec<Event>,
    heap: BinaryHeap<Event>,
    /// The schedule's sort: bucket counts and the sorted copy.
    counts: Vec<u32>,
    sorted_events: Vec<Event>,
    /// The candidates of a prediction, and of the second slot of a collision.
    cands: Vec<u32>,
    cands_j: Vec<u32>,
    /// The sweep's prefilter.
    filter: crate::engine::kernel::prefilter::Filter,
    /// For the sort of the records: each one's column, the columns' starts, the sorted copy.
    order: Vec<u32>,
    column_start: Vec<u32>,
    sorted: Vec<Record>,
    fallback: Option<Engine>,
    /// Substeps since the records were last sorted.
    unsorted_substeps: usize,
    /// The records' sum of v^2 and a bound on their largest velocity component at the
    /// substep's start: exact after a sort of the records (its pass reads every velocity),
    /// kept by the collisions in between ([`SweptEngine::track_speeds`]), so that no
    /// substep reads all records for them.
    speeds: (f64, f64),
    /// The sweep's threads (`config.threads` > 1).
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
}

impl SweptEngine {
    pub fn new(config: EngineConfig) -> Self {
        let pool = thread_pool(config.threads);
        Self::with_pool(config, pool)
    }

    /// An engine of `config` that runs on `pool` (the synchronised engine's own, when it hands
    /// a call to this one).
    pub(in crate::engine) fn with_pool(
        config: EngineConfig,
        pool: Option<std::sync::Arc<rayon::ThreadPool>>,
    ) -> Self {
        Self {
            config,
            reach: None,
            column_width: DEFAULT_COLUMN_WIDTH,
            stats: SweptStats::default(),
            phases: PhaseTimes::default(),
            log: Vec::new(),
            recs: Vec::new(),
            collided: Vec::new(),
            cols: BoxColumns::default(),
            best_t: Vec::new(),
            best_p: Vec::new(),
            schedule: Vec::new(),
            counts: Vec::new(),
            sorted_events: Vec::new(),
            heap: BinaryHeap::new(),
            cands: Vec::new(),
            cands_j: Vec::new(),
            filter: Default::default(),
            order: Vec::new(),
            column_start: Vec::new(),
            sorted: Vec::new(),
            fallback: None,
            unsorted_substeps: 0,
            speeds: (0.0, 0.0),
            pool,
        }
    }

    /// Advance `state` exactly from `state.time` to `state.time + h`, processing every collision
    /// in time order; on return every particle is synchronised at the new time and wrapped (the
    /// contract of [`Engine::advance`]). Slots are reordered by column.
    pub fn advance(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
        let pool = self.pool.clone();
        run_on(pool.as_deref(), || self.advance_here(state, h))
    }

    /// [`Self::advance`] on the calling thread.
    fn advance_here(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
        checked_sum_speed2(state)?;
        self.advance_checked(state, h)
    }

    /// [`Self::advance_here`] without its check of the velocities: for the synchronised engine's
    /// swept-box regime, whose own scan of the call's velocities has refused a non-finite one
    /// (on its pool, which this engine shares).
    pub(in crate::engine) fn advance_checked(
        &mut self,
        state: &mut State,
        h: f64,
    ) -> Result<(), EngineError> {
        assert!(
            h >= 0.0 && h.is_finite(),
            "step length must be finite and >= 0"
        );
        let n = state.len();
        let bbox = state.bbox;
        if bbox.length <= 2.0 {
            return Err(EngineError::BoxTooSmall {
                length: bbox.length,
            });
        }
        assert!(
            n <= entry::SLOT_MASK as usize + 1,
            "the swept engine's entries hold slots below 2^29"
        );
        self.stats.calls += 1;
        // Columns narrower than asked for in small boxes (any width is exact; a box must only
        // span at most half of them), down to sigma.
        let dims = ((bbox.length / self.column_width).floor() as usize).max(MIN_DIMS);
        if !Self::takes(n, bbox.length, h) {
            return self.advance_fallback(state, h);
        }
        self.cols.layout(dims, bbox.length);
        let t0 = Instant::now();
        self.setup(state);
        self.phases.rebuild += t0.elapsed().as_secs_f64();
        let t_final = state.time + h;
        let mut now = state.time;
        let result = loop {
            if now >= t_final {
                break Ok(());
            }
            match self.substep(state, now, t_final) {
                Ok(end) => now = end,
                Err(e) => break Err(e),
            }
        };
        let end = match result {
            Err(EngineError::InelasticCollapse { time, .. }) => time,
            _ => t_final,
        };
        let t1 = Instant::now();
        self.write_back(state, end);
        self.phases.write_back += t1.elapsed().as_secs_f64();
        result
    }

    /// Whether a call of `n` particles in a box of side `length` over `h` runs here; the
    /// others (N < 2, h = 0, a box too small for the columns) go to the synchronised engine.
    pub(in crate::engine) fn takes(n: usize, length: f64, h: f64) -> bool {
        n >= 2 && length >= MIN_DIMS as f64 && h > 0.0
    }

    /// Delegate to the synchronised engine (small boxes, N < 2, h = 0).
    fn advance_fallback(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
        self.stats.fallback_calls += 1;
        let config = self.config.clone();
        let eng = self.fallback.get_or_insert_with(|| Engine::new(config));
        let before = eng.stats;
        let result = eng.advance(state, h);
        self.stats.collisions += eng.stats.collisions - before.collisions;
        self.stats.pair_tests += eng.stats.pair_tests - before.pair_tests;
        self.log.append(&mut eng.log);
        result
    }

    /// The records, all at the state's time. Sorted as [`Self::sort_records`] sorts them,
    /// straight from the state into their sorted places (the records in the state's order,
    /// then sorted, give the same records in the same order); but where the last sort is fewer
    /// than [`SORT_EVERY`] substeps old, copied in the state's order, which is then the order
    /// the last call wrote back (nearly sorted, unless the caller reordered the state: any order
    /// gives the same collisions). The kicked calls of the synchronised engine's swept-box
    /// regime, one substep each, sort at every third.
    fn setup(&mut self, state: &State) {
        let (pos, vel, id, t) = (&state.pos, &state.vel, &state.id, state.time);
        self.collided.clear();
        if self.unsorted_substeps < SORT_EVERY && self.recs.len() == state.len() {
            let mut speeds = (0.0, 0.0);
            for (o, r) in self.recs.iter_mut().enumerate() {
                *r = Record::new(pos[o], vel[o], t, id[o]);
                add_speed(&mut speeds, r.vel);
            }
            self.speeds = speeds;
            return;
        }
        sized(&mut self.recs, state.len());
        self.speeds = sort_by_column(
            &self.cols,
            &state.bbox,
            t,
            |o| Record::new(pos[o], vel[o], t, id[o]),
            (&mut self.order, &mut self.column_start),
            &mut self.recs,
        );
        self.unsorted_substeps = 0;
    }

    /// Sort the records by the column (y, z) of their positions at `now` and, within a column,
    /// by x-bin ([`RECORD_XBINS`]; a stable counting sort), so that a column's boxes are
    /// neighbours in memory, nearly in x order. Sets the exact speeds on the way (the sum in
    /// slot order, as [`speeds`] takes it).
    fn sort_records(&mut self, state: &State, now: f64) {
        sized(&mut self.sorted, self.recs.len());
        let recs = &self.recs;
        self.speeds = sort_by_column(
            &self.cols,
            &state.bbox,
            now,
            |o| recs[o],
            (&mut self.order, &mut self.column_start),
            &mut self.sorted,
        );
        std::mem::swap(&mut self.recs, &mut self.sorted);
    }

    /// Keep the speeds through a collision of slots i and j whose velocities were `before`:
    /// the sum of v^2 changed by the pair's change, and the bound raised to their new largest
    /// component (the bound stays above the largest component until the next sort makes it
    /// exact again; a bound above it only shortens a substep).
    pub(super) fn track_speeds(&mut self, (i, j): (usize, usize), before: [Vec3; 2]) {
        let v2 = |v: Vec3| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let (vi, vj) = (self.recs[i].vel, self.recs[j].vel);
        let (sum_v2, v_max) = &mut self.speeds;
        *sum_v2 += (v2(vi) + v2(vj)) - (v2(before[0]) + v2(before[1]));
        *sum_v2 = sum_v2.max(0.0);
        *v_max = v_max.max(largest_component(vi).max(largest_component(vj)));
    }

    /// The longest box extent a substep allows (diameters): a quarter of the box plus sigma / 2
    /// (unique nearest images), and few enough columns that a box spans at most half of them.
    fn max_extent(&self, length: f64) -> f64 {
        let half_cols = (self.cols.dims / 2) as f64 - 1.0;
        (0.25 * length + 0.5).min(half_cols * self.cols.width) * (1.0 - 1e-6)
    }

    /// One substep from `now` towards `t_final`: plan, fill, sweep, events. Returns where it
    /// ended.
    fn substep(&mut self, state: &mut State, now: f64, t_final: f64) -> Result<f64, EngineError> {
        let t0 = Instant::now();
        let (n, length) = (state.len(), state.bbox.length);
        // A new substep: no slot has collided in it (the events' counts start afresh).
        for &s in &self.collided {
            self.recs[s as usize].count = 0;
        }
        self.collided.clear();
        // The records' sort first: it makes the speeds exact.
        if self.unsorted_substeps >= SORT_EVERY {
            self.sort_records(state, now);
            self.unsorted_substeps = 0;
        }
        self.unsorted_substeps += 1;
        let t_sort = Instant::now();
        let (sum_v2, v_max) = self.speeds;
        #[cfg(test)]
        speeds_tests::check_kept_speeds(&self.recs, self.speeds);
        let v_rms = (sum_v2 / n as f64).sqrt();
        let remaining = t_final - now;
        let reach = self.reach.unwrap_or_else(|| default_reach(state.density()));
        let mut h = if v_rms > 0.0 {
            reach / v_rms
        } else {
            remaining
        };
        let ext_max = self.max_extent(length);
        if v_max > 0.0 {
            h = h.min((ext_max - 1.0) / v_max);
        }
        if h < remaining {
            h = remaining / (remaining / h).ceil();
        }
        let end = if h >= remaining { t_final } else { now + h };
        let t1 = Instant::now();
        let (recs, grid) = (&self.recs, self.cols.grid());
        let entry_of = |s: usize| {
            let r = &recs[s];
            grid.entry_of_motion(s, axpy(r.pos, r.vel, now - r.t), r.vel, end - now)
        };
        self.cols.fill(n, entry_of, self.pool.as_deref());
        self.stats.entries += self.cols.len() as u64;

        let t2 = Instant::now();
        self.sweep(state, now, end);
        let t3 = Instant::now();
        let result = self.run_events(state, now, end, ext_max);
        let t4 = Instant::now();
        let p = &mut self.phases;
        p.plan += (t1 - t_sort).as_secs_f64();
        p.rebuild += (t2 - t1 + (t_sort - t0)).as_secs_f64();
        p.sweep += (t3 - t2).as_secs_f64();
        p.events += (t4 - t3).as_secs_f64();
        self.stats.substeps += 1;
        result
    }

    /// Stream every record to time `t`, wrap it into the box, copy it back into the state (in
    /// slot order) and set the state's clock.
    fn write_back(&mut self, state: &mut State, t: f64) {
        record::write_back(&self.recs, state, t, self.pool.as_deref());
    }
}

/// Make `v` hold `n` records (in huge pages where it grows): the sorts overwrite every one, so
/// a buffer of the right length is left as it is.
fn sized(v: &mut Vec<Record>, n: usize) {
    if v.len() != n {
        reserve_huge(v, n);
        v.resize(n, Record::default());
    }
}

/// The stable counting sort of the records `record(0..)` (as many as `sorted` holds) by the
/// column and x-bin of their positions at `now` into `sorted`, with the scratch `order` and
/// `start`; returns their sum of v^2 (in the input's order) and largest velocity component.
fn sort_by_column(
    cols: &BoxColumns,
    bbox: &crate::geometry::PeriodicBox,
    now: f64,
    record: impl Fn(usize) -> Record,
    (order, start): (&mut Vec<u32>, &mut Vec<u32>),
    sorted: &mut [Record],
) -> (f64, f64) {
    let (d, xb) = (cols.dims, RECORD_XBINS);
    let inv_x = xb as f64 / bbox.length;
    let mut speeds = (0.0, 0.0);
    order.clear();
    order.extend((0..sorted.len()).map(|o| {
        let r = record(o);
        add_speed(&mut speeds, r.vel);
        let p = axpy(r.pos, r.vel, now - r.t);
        let k = truncate_to_index(bbox.wrap_coord(p[0]) * inv_x, xb - 1);
        (cols.column_at(bbox, p) * xb + k) as u32
    }));
    start.clear();
    start.resize(d * d * xb + 1, 0);
    for &c in order.iter() {
        start[c as usize + 1] += 1;
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    for (o, &c) in order.iter().enumerate() {
        let at = &mut start[c as usize];
        sorted[*at as usize] = record(o);
        *at += 1;
    }
    speeds
}

/// Add a velocity to the running (sum of v^2, largest component) of [`SweptEngine::speeds`]
/// (the sum in the records' order: its bits set the substep's length).
#[inline(always)]
fn add_speed((sum_v2, v_max): &mut (f64, f64), v: Vec3) {
    *sum_v2 += v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    *v_max = v_max.max(largest_component(v));
}

/// The largest of a velocity's components in magnitude.
#[inline(always)]
fn largest_component(v: Vec3) -> f64 {
    v[0].abs().max(v[1].abs()).max(v[2].abs())
}

/// A xorshift64 stream of test data from `seed` (unit tests of this engine only).
#[cfg(test)]
pub(super) fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut x = seed;
    move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    }
}

#[cfg(test)]
mod speeds_tests;
