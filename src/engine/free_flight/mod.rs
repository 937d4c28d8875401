//! The classic asynchronous event-driven engine, for runs whose velocities change only by
//! collisions between two calls (the elastic relaxation, free cooling): no substeps, no sweeps.
//!
//! Design (Rapaport; Smallenburg's cell-list EDMD):
//! - A fixed grid of `dims^3` cells of side `width >= cell_width >= 1` (so two particles in
//!   contact are in neighbouring cells), one doubly linked list per cell (O(1) moves).
//! - Each particle keeps its own time `t` and is streamed lazily: only collisions and the end of
//!   a call move positions (cell crossings do not), so the arithmetic is the brute-force
//!   reference's and the collision sequence is the same bit for bit ([`super::predict`]).
//! - Each particle stores its best collision candidate (partner, partner's collision counter at
//!   prediction) and its next cell crossing; its one pending event, the earlier of the two, sits
//!   in a calendar queue ([`calendar`]) and is invalidated lazily by a per-particle sequence number.
//! - On a crossing only the 9 cells of the newly entered layer are scanned and compared with the
//!   stored candidate, after checking that the candidate's partner has not collided since (if it
//!   has, a full 27-cell prediction). After a collision both particles get a full prediction.
//! - Cells are tracked by integer indices per axis, unwrapped (a particle's position is not
//!   wrapped within a call): the faces of cell `k` are at `k w` and `(k + 1) w` in the frame of
//!   its position, the wrapped cell is `k mod dims`, so crossing out of the last cell enters
//!   cell 0. The next face in the direction of motion is a whole `w` further, so a particle never
//!   crosses the same face twice at one instant; round-off that leaves it a hair outside its
//!   cell makes the crossing happen at once (times are clamped to the present).
//!
//! Everything is rebuilt at the start of each [`FreeFlightEngine::advance`] (the caller may
//! change any velocity between calls), so long calls (several mean free times) are the cheap
//! ones. Boxes too small for [`MIN_DIMS`] cells of side `cell_width` fall back to [`Engine`].

use std::cmp::Ordering;

mod calendar;
mod dynamics;

use super::kernel::disjoint::pair_mut;
use super::kernel::huge::reserve_huge;
use super::kernel::{CollisionRecord, EngineConfig, EngineError, checked_sum_speed2};
use super::synchronised::Engine;
use crate::geometry::{Vec3, axpy};
use crate::state::State;
use crate::theory::omega_maxwell;
use calendar::{Calendar, Timed};

/// Marks "no particle" in the cell lists and candidates.
const NONE: u32 = u32::MAX;

/// Default cell side (diameters). Measured at N = 1e5, n = 0.02, T = 1 (`granular bench engine
/// --engine free-flight --cell-width ...`, us per collision): 1.2: 16.8, 1.5: 12.5, 1.6: 10.3,
/// 2.0: 9.4, 2.4: 9.4, 2.8: 9.9, 3.0: 11.2. Narrow cells mean more crossings (32.9 / w per
/// collision), wide ones more candidates per layer (9 n w^3); 2 is the flat minimum's start.
pub const DEFAULT_CELL_WIDTH: f64 = 2.0;

/// Fewest cells per side. With 4 a neighbour pair may sit exactly L/2 apart per axis, where the
/// nearest image that [`pair_time`](crate::engine::predict::pair_time) picks is a tie; from 5 on it is unique.
pub const MIN_DIMS: usize = 5;

/// Mean events per calendar bucket (the queue's width is this over the expected event rate;
/// the ring has N / this buckets, so it spans about one event per particle). See
/// [`calendar::SLOT_ENTRIES`].
const QUEUE_EVENTS_PER_BUCKET: f64 = 8.0;

/// Cells per particle at most (memory of the list heads at low density: 4 bytes a cell).
const MAX_CELLS_PER_PARTICLE: usize = 64;

/// The part of a particle every pair test reads: one cache line.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Particle {
    /// Position at time `t` (not wrapped within a call).
    pos: Vec3,
    vel: Vec3,
    /// Local time: the particle is at `pos + vel (t' - t)` at time t'.
    t: f64,
    /// Next particle of the same cell, or [`NONE`].
    next: u32,
}

/// Event bookkeeping of a particle.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Book {
    /// Best collision candidate: time (infinite if none before the call's end), partner and the
    /// partner's `count` at prediction.
    cand_t: f64,
    cand_p: u32,
    cand_c: u32,
    /// Next cell crossing: time and code `2 axis + (1 if towards +)`.
    cross_t: f64,
    cross: u8,
    /// Bumped whenever a new event is scheduled: queue entries with an older value are stale.
    seq: u32,
    /// Previous particle of the same cell, or [`NONE`].
    prev: u32,
    /// Unwrapped cell indices (faces at `k w`, `(k + 1) w` in the frame of `pos`).
    k: [i32; 3],
    /// Wrapped cell indices, `k mod dims`.
    c: [u32; 3],
}

impl Default for Book {
    fn default() -> Self {
        Self {
            cand_t: f64::INFINITY,
            cand_p: NONE,
            cand_c: 0,
            cross_t: f64::INFINITY,
            cross: 0,
            seq: 0,
            prev: NONE,
            k: [0; 3],
            c: [0; 3],
        }
    }
}

/// A particle and its bookkeeping: two adjacent cache lines (fetched as a pair).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(128))]
struct Slot {
    p: Particle,
    b: Book,
}

/// A queue entry: the pending event of `owner` at `time`, valid while `seq` matches.
#[derive(Clone, Copy, Debug, Default)]
struct Entry {
    time: f64,
    owner: u32,
    seq: u32,
}

impl Timed for Entry {
    #[inline(always)]
    fn time(&self) -> f64 {
        self.time
    }
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    /// Reversed, so that `BinaryHeap` pops the earliest; ties by owner, then sequence.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .time
            .total_cmp(&self.time)
            .then_with(|| other.owner.cmp(&self.owner))
            .then_with(|| other.seq.cmp(&self.seq))
    }
}

/// Counters of the work done, cumulative over the engine's life.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FreeFlightStats {
    /// Calls of `advance`.
    pub calls: u64,
    /// Calls handed to [`Engine`] (box with fewer than [`MIN_DIMS`] cells a side, or N < 2).
    pub fallback_calls: u64,
    /// Collisions processed (fallback calls included).
    pub collisions: u64,
    /// Cell crossings processed (about 32.9 / `cell_width` per collision at any density).
    pub crossings: u64,
    /// Popped events that were out of date, or whose partner had collided since (re-predicted).
    pub stale_events: u64,
    /// Pair-time evaluations ([`pair_time`](super::predict::pair_time) calls).
    pub pair_tests: u64,
    /// 27-cell predictions (after collisions, stale partners, and at the start of each call).
    pub full_predictions: u64,
}

/// The free-flight engine: configuration and scratch space, no physical state of its own.
#[derive(Debug)]
pub struct FreeFlightEngine {
    /// Restitution, collapse limit and recording are used; the substep fields are ignored.
    pub config: EngineConfig,
    /// Smallest cell side in diameters (> 1); [`DEFAULT_CELL_WIDTH`] by default.
    pub cell_width: f64,
    /// Work counters, cumulative over the engine's life.
    pub stats: FreeFlightStats,
    /// Every collision (time, ids) when `config.record_collisions`.
    pub log: Vec<CollisionRecord>,
    slots: Vec<Slot>,
    /// Collisions of each slot in this call: a candidate is valid while its partner's is
    /// unchanged. Apart from the slots (4 bytes a particle), so the checks hit the cache.
    count: Vec<u32>,
    /// Permanent ids of the slots (cell order).
    ids: Vec<u32>,
    /// First slot of each cell's list, or [`NONE`].
    head: Vec<u32>,
    queue: Calendar<Entry>,
    /// Sort keys (cell, old slot) of the setup.
    keys: Vec<u64>,
    dims: usize,
    width: f64,
    t_final: f64,
    fallback: Option<Engine>,
}

impl FreeFlightEngine {
    /// An engine with cells of side at least [`DEFAULT_CELL_WIDTH`].
    pub fn new(config: EngineConfig) -> Self {
        Self::with_cell_width(config, DEFAULT_CELL_WIDTH)
    }

    /// An engine with cells of side at least `cell_width` diameters (must exceed 1).
    pub fn with_cell_width(config: EngineConfig, cell_width: f64) -> Self {
        assert!(
            cell_width > 1.0 + 1e-9 && cell_width.is_finite(),
            "cells must be wider than a diameter"
        );
        Self {
            config,
            cell_width,
            stats: FreeFlightStats::default(),
            log: Vec::new(),
            slots: Vec::new(),
            count: Vec::new(),
            ids: Vec::new(),
            head: Vec::new(),
            queue: Calendar::default(),
            keys: Vec::new(),
            dims: 0,
            width: 0.0,
            t_final: 0.0,
            fallback: None,
        }
    }

    /// Advance `state` exactly from `state.time` to `state.time + h`, processing every collision
    /// in time order; on return every particle is synchronised at the new time and wrapped (the
    /// contract of [`Engine::advance`]). Slots are reordered by cell.
    ///
    /// Inelastic-collapse guard: more than `collapse_limit * N * max(1, omega_M h)` collisions
    /// in one call (omega_M h: the Maxwellian collisions per particle expected in h at the
    /// temperature on entry; 2 * collapse_limit times the expected total, so a normal run is
    /// never stopped), which stops with [`EngineError::InelasticCollapse`] and leaves the state
    /// synchronised at the last collision.
    pub fn advance(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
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
        self.stats.calls += 1;
        let sum_v2 = checked_sum_speed2(state)?;
        let cap = ((MAX_CELLS_PER_PARTICLE * n.max(1)) as f64).cbrt().floor() as usize;
        let dims = ((bbox.length / self.cell_width).floor() as usize).min(cap.max(MIN_DIMS));
        let width = bbox.length / dims as f64;
        if n < 2 || dims < MIN_DIMS || width < self.cell_width {
            return self.advance_fallback(state, h);
        }
        self.dims = dims;
        self.width = width;
        let t0 = state.time;
        self.t_final = t0 + h;
        self.setup(state);
        let temperature = sum_v2 / (3.0 * n as f64);
        let expected = omega_maxwell(state.density(), temperature) * h;
        let limit = (self.config.physics.collapse_limit * n as f64 * expected.max(1.0)) as u64;
        let result = self.run(state, limit);
        let end = match result {
            Err(EngineError::InelasticCollapse { time, .. }) => time,
            _ => self.t_final,
        };
        self.write_back(state, end);
        result
    }

    /// Delegate to the synchronised engine (boxes with fewer than [`MIN_DIMS`] cells a side).
    fn advance_fallback(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
        self.stats.fallback_calls += 1;
        let config = self.config.clone();
        let eng = self.fallback.get_or_insert_with(|| Engine::new(config));
        let before = eng.stats;
        let result = eng.advance(state, h);
        self.stats.collisions += eng.stats.collisions - before.collisions;
        self.stats.pair_tests += eng.stats.pair_tests - before.pair_tests;
        self.stats.stale_events += eng.stats.stale_events - before.stale_events;
        self.log.append(&mut eng.log);
        result
    }

    /// Unwrapped cell index of a coordinate, consistent with the face positions `k w`.
    #[inline(always)]
    fn cell_coord(&self, x: f64) -> i32 {
        let w = self.width;
        let mut k = (x / w).floor() as i32;
        if k as f64 * w > x {
            k -= 1;
        }
        if (k + 1) as f64 * w <= x {
            k += 1;
        }
        k
    }

    #[inline(always)]
    fn flat(&self, c: [u32; 3]) -> usize {
        let d = self.dims;
        (c[2] as usize * d + c[1] as usize) * d + c[0] as usize
    }

    /// Sort the slots by cell, fill the particle records and cell lists, predict everything.
    fn setup(&mut self, state: &State) {
        let n = state.len();
        let d = self.dims as i32;
        let ncells = self.dims * self.dims * self.dims;
        if self.head.len() != ncells {
            reserve_huge(&mut self.head, ncells);
            self.head.resize(ncells, NONE);
        }
        self.keys.clear();
        for (o, p) in state.pos.iter().enumerate() {
            let k = [0, 1, 2].map(|a| self.cell_coord(p[a]).rem_euclid(d) as u32);
            self.keys.push(((self.flat(k) as u64) << 32) | o as u64);
        }
        self.keys.sort_unstable();
        let t0 = state.time;
        reserve_huge(&mut self.slots, n);
        self.ids.clear();
        self.count.clear();
        self.count.resize(n, 0);
        for &key in &self.keys {
            let o = (key & 0xffff_ffff) as usize;
            let pos = state.pos[o];
            let k = pos.map(|x| self.cell_coord(x));
            self.slots.push(Slot {
                p: Particle {
                    pos,
                    vel: state.vel[o],
                    t: t0,
                    next: NONE,
                },
                b: Book {
                    k,
                    c: k.map(|x| x.rem_euclid(d) as u32),
                    ..Default::default()
                },
            });
            self.ids.push(state.id[o]);
        }
        for s in (0..n).rev() {
            self.insert(s, self.flat(self.slots[s].b.c));
        }
        // Buckets of about QUEUE_EVENTS_PER_BUCKET events: the event rate is N times the
        // crossing rate 3 <|v_x|> / w plus the collision rate, with <|v_x|> = sqrt(2 T / pi).
        let temperature = state.temperature();
        let rate = n as f64
            * (3.0 * (2.0 * temperature / std::f64::consts::PI).sqrt() / self.width
                + omega_maxwell(state.density(), temperature));
        let width = if rate > 0.0 {
            QUEUE_EVENTS_PER_BUCKET / rate
        } else {
            1.0
        };
        self.queue
            .reset(t0, width, n / QUEUE_EVENTS_PER_BUCKET as usize);
        for s in 0..n {
            self.predict_full(&state.bbox, s, t0);
            self.crossing(s, t0);
            self.schedule(s);
        }
    }

    /// Put slot `s` at the head of cell `cell`'s list.
    #[inline(always)]
    fn insert(&mut self, s: usize, cell: usize) {
        let h = self.head[cell];
        self.slots[s].p.next = h;
        self.slots[s].b.prev = NONE;
        if h != NONE {
            self.slots[h as usize].b.prev = s as u32;
        }
        self.head[cell] = s as u32;
    }

    /// Take slot `s` out of cell `cell`'s list.
    #[inline(always)]
    fn remove(&mut self, s: usize, cell: usize) {
        let (prev, next) = (self.slots[s].b.prev, self.slots[s].p.next);
        if prev == NONE {
            self.head[cell] = next;
        } else {
            self.slots[prev as usize].p.next = next;
        }
        if next != NONE {
            self.slots[next as usize].b.prev = prev;
        }
    }

    /// Stream every particle to `t`, wrap, copy back into the state (slots in cell order),
    /// and clear the cell heads for the next call.
    fn write_back(&mut self, state: &mut State, t: f64) {
        let bbox = state.bbox;
        for (s, Slot { p, .. }) in self.slots.iter().enumerate() {
            state.pos[s] = bbox.wrap(axpy(p.pos, p.vel, t - p.t));
            state.vel[s] = p.vel;
            state.id[s] = self.ids[s];
        }
        for k in 0..self.slots.len() {
            let c = self.flat(self.slots[k].b.c);
            self.head[c] = NONE;
        }
        state.time = t;
    }
}

/// Hint the CPU to load both cache lines of a slot (no effect on the result).
#[inline(always)]
fn prefetch(slot: &Slot) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = slot as *const Slot as *const i8;
        // SAFETY: a prefetch never faults and both addresses lie inside `slot`.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.add(64));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = slot;
}
