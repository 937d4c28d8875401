//! The near-list regime of the synchronised engine: kicked steps much shorter than the mean
//! free time (the study's dt = 0.04 is ~1/1000 of it at e = 0.8).
//!
//! The sweep regime rebuilds its column grid and re-predicts every particle at every call,
//! whatever little happens in it. Here the *near pairs*, those within `sigma + D` (the skin D)
//! of each other at a rebuild, are kept across calls; a call tests only them, over `[t, t + h]`
//! (~0.1-1 pair per particle at n = 0.02), executes the few collisions in time order with
//! their re-predictions from each slot's partners, and streams everyone to the end.
//!
//! The guarantee: a pair that is not listed was at least `sigma + D` apart at the rebuild, and
//! every particle has moved at most `moved` since (the integral of the largest speed over time:
//! the path of any particle is no longer). While `2 moved < D` no unlisted pair can touch. A
//! call checks the bound for its whole length before it starts (the largest speed after the
//! kick) and again whenever a collision raises the largest speed; where the bound would be
//! used up, the list is rebuilt first: at a call's start with the slots reordered by cell for
//! locality, within a call (rare: a collision that speeds a particle up past the bound) from
//! the streamed positions without moving any slot, and everything is predicted again from
//! that moment. Predictions are pure functions of two trajectories ([`crate::engine::predict`]), so
//! the collision sequence is the brute-force reference's, bit for bit, for any h.
//!
//! The list belongs to the state it was built for: a call on a state whose clock, size or
//! first and last ids differ from those the last call left behind rebuilds it, and so does
//! a call after the sweep regime has reordered the slots.

use std::collections::BinaryHeap;
use std::time::Instant;

use crate::collision::{collide, contact_time_before};
use crate::engine::kernel::predict::{pair_time, stream};
use crate::engine::kernel::prefetch::prefetch_line;
use crate::engine::kernel::queue::Event;
use crate::engine::kernel::{CollisionRecord, EngineError, PhaseTimes};
use crate::geometry::{PeriodicBox, Vec3, axpy, norm2, sub, truncate_to_index};
use crate::state::State;

#[path = "near_pairs.rs"]
mod pairs;
pub(super) use pairs::CellList;

/// Fewest cells per side: with 3 the 13 forward neighbours of a cell are distinct cells, and
/// the cutoff `sigma + D <= L / 3` is below `L / 2`, so a pair's minimum image is unique.
pub const MIN_CELLS: usize = 3;

/// What a call of the near-list regime needs from the engine.
#[derive(Clone, Copy, Debug)]
pub(super) struct Call {
    /// The skin D of a list this call builds (diameters).
    pub skin: f64,
    /// Restitution e.
    pub restitution: f64,
    /// The largest speed of the state at the call's start.
    pub v_max: f64,
    /// Collisions per particle in one call that count as inelastic collapse.
    pub collapse_limit: f64,
    pub record: bool,
}

/// Work counters of the regime, cumulative.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NearListStats {
    /// Lists built at a call's start (slots reordered).
    pub rebuilds: u64,
    /// Lists rebuilt within a call because a collision used up the skin.
    pub inner_rebuilds: u64,
    /// Listed pairs tested (at the call's start and in re-predictions).
    pub pair_tests: u64,
}

/// The regime's persistent list and scratch.
#[derive(Debug, Default)]
pub(super) struct NearList {
    /// The skin D of the current list.
    skin: f64,
    /// Bound on any particle's displacement since the list was built.
    moved: f64,
    /// (clock, N, first id, last id) of the state the list belongs to, after the last call.
    owner: Option<(f64, usize, u32, u32)>,
    /// The listed pairs (slots), and each slot's partners: `adj[adj_start[i]..adj_start[i+1]]`.
    pairs: Vec<[u32; 2]>,
    /// Per pair, the displacement bound before which it cannot touch (0: test it).
    due: Vec<f64>,
    /// The pairs a scan tests (scratch).
    testing: Vec<u32>,
    adj_start: Vec<u32>,
    adj: Vec<u32>,
    cells: CellList,
    /// Velocity-change counter of each slot (lazy invalidation of events).
    count: Vec<u32>,
    /// `stamp[i] == epoch`: slot i collided in this call, at time `t_loc[i]`, and its position
    /// is streamed to then.
    stamp: Vec<u32>,
    t_loc: Vec<f64>,
    epoch: u32,
    /// Slots that collided in this call.
    touched: Vec<u32>,
    heap: BinaryHeap<Event>,
    /// Streamed positions for a rebuild within a call.
    scratch_pos: Vec<Vec3>,
    /// The collided slots' final positions (scratch of the write-back).
    fixed: Vec<Vec3>,
    pub stats: NearListStats,
}

impl NearList {
    /// Forget the list (the slots were reordered by someone else).
    pub fn invalidate(&mut self) {
        self.owner = None;
    }

    /// The skin of the current list, if it is valid for `state`.
    pub fn current_skin(&self, state: &State) -> Option<f64> {
        (self.owner == Some(fingerprint(state))).then_some(self.skin)
    }

    /// Advance `state` exactly from `state.time` to `state.time + h`.
    pub fn advance(
        &mut self,
        state: &mut State,
        h: f64,
        call: Call,
        log: &mut Vec<CollisionRecord>,
        phases: &mut PhaseTimes,
    ) -> Result<(), EngineError> {
        let n = state.len();
        let t0 = state.time;
        let t_end = t0 + h;
        let clock = Instant::now();
        let mut bound = Bound {
            moved: self.moved,
            t_ref: t0,
            v: call.v_max,
        };
        if self.current_skin(state).is_none() || bound.until(self.skin) < t_end {
            // A list that would not last the call is rebuilt now, where everyone is
            // synchronised and the slots can be reordered.
            self.rebuild_sorted(state, call.skin);
            bound.moved = 0.0;
        }
        self.begin_call(n);
        let clock = lap(clock, &mut phases.rebuild);
        let bbox = state.bbox;
        // The list holds until `horizon`: the call's end, or earlier for a long call, or where
        // the bound reaches a pair that the scan skipped (`m_skip`: after a speed-up).
        let mut horizon = bound.until(self.skin).min(t_end);
        let mut m_skip = self.scan(state, t0, t0, horizon, bound.moved, bound.at(t_end));
        let clock = lap(clock, &mut phases.sweep);
        let limit = (call.collapse_limit * n as f64) as u64;
        let mut collisions = 0u64;
        loop {
            let ev = match self.heap.pop() {
                Some(ev) if ev.time < horizon => ev,
                _ if horizon < t_end => {
                    // Before the call's end the skin is used up (a long call, or a collision
                    // that sped a particle up), or a skipped pair may come within reach: list
                    // again from the positions at the horizon if need be, and predict from
                    // there.
                    let now = horizon;
                    if bound.until(self.skin) <= now {
                        let skin = self.skin;
                        self.rebuild_streamed(state, t0, now, skin);
                        bound = Bound {
                            moved: 0.0,
                            t_ref: now,
                            v: bound.v,
                        };
                    }
                    horizon = bound.until(self.skin).min(t_end);
                    m_skip = self.scan(state, t0, now, horizon, f64::NAN, bound.at(t_end));
                    continue;
                }
                _ => break,
            };
            let (a, b) = (ev.owner as usize, ev.partner as usize);
            if self.count[a] != ev.owner_count || self.count[b] != ev.partner_count {
                continue;
            }
            let t = ev.time;
            let (mut ta, mut tb) = (self.local_time(a, t0), self.local_time(b, t0));
            stream(&mut state.pos[a], state.vel[a], &mut ta, t);
            stream(&mut state.pos[b], state.vel[b], &mut tb, t);
            let dr = bbox.min_image(sub(state.pos[a], state.pos[b]));
            let (mut va, mut vb) = (state.vel[a], state.vel[b]);
            state.energy_dissipated += collide(&mut va, &mut vb, dr, call.restitution);
            state.vel[a] = va;
            state.vel[b] = vb;
            state.collisions += 1;
            collisions += 1;
            if call.record {
                log.push(CollisionRecord::new(t, state.id[a], state.id[b]));
            }
            for s in [a, b] {
                self.count[s] = self.count[s].wrapping_add(1);
                self.touch(s, t);
            }
            if collisions > limit {
                let err = EngineError::InelasticCollapse {
                    time: t,
                    collisions,
                    n,
                    substep: h,
                    limit: call.collapse_limit,
                };
                self.finish(state, t0, t);
                self.owner = None;
                lap(clock, &mut phases.events);
                return Err(err);
            }
            let v_fast = norm2(va).max(norm2(vb)).sqrt();
            if v_fast > bound.v {
                // Faster than the bound assumed: the list holds for a shorter time.
                bound = Bound {
                    moved: bound.at(t),
                    t_ref: t,
                    v: v_fast,
                };
                horizon = horizon
                    .min(bound.until(self.skin))
                    .min(bound.reaches(m_skip));
            }
            self.predict_slot(state, a, t0, t, horizon);
            self.predict_slot(state, b, t0, t, horizon);
        }
        self.moved = bound.at(t_end);
        let clock = lap(clock, &mut phases.events);
        self.finish(state, t0, t_end);
        self.owner = Some(fingerprint(state));
        lap(clock, &mut phases.write_back);
        Ok(())
    }

    /// Prepare the per-slot arrays for a call on `n` slots.
    fn begin_call(&mut self, n: usize) {
        if self.count.len() != n {
            self.count.clear();
            self.count.resize(n, 0);
        }
        if self.stamp.len() != n {
            self.stamp.clear();
            self.stamp.resize(n, 0);
            self.t_loc.resize(n, 0.0);
            self.epoch = 0;
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.fill(0);
            self.epoch = 1;
        }
        self.touched.clear();
    }

    /// Slot s's local time: its last collision in this call, else the call's start.
    #[inline(always)]
    fn local_time(&self, s: usize, t0: f64) -> f64 {
        if self.stamp[s] == self.epoch {
            self.t_loc[s]
        } else {
            t0
        }
    }

    /// Slot s collided at t (its position is streamed to t).
    fn touch(&mut self, s: usize, t: f64) {
        if self.stamp[s] != self.epoch {
            self.stamp[s] = self.epoch;
            self.touched.push(s as u32);
        }
        self.t_loc[s] = t;
    }

    /// Predict slot s's listed pairs from `now` to `t_end`.
    fn predict_slot(&mut self, state: &State, s: usize, t0: f64, now: f64, t_end: f64) {
        let (lo, hi) = (self.adj_start[s] as usize, self.adj_start[s + 1] as usize);
        let ts = self.local_time(s, t0);
        for k in lo..hi {
            let p = self.adj[k] as usize;
            let tp = self.local_time(p, t0);
            let (ps, vs, pp, vp) = (state.pos[s], state.vel[s], state.pos[p], state.vel[p]);
            if let Some(t) = pair_time(&state.bbox, ps, vs, ts, pp, vp, tp, now, t_end) {
                self.heap.push(event(t.max(now), s, p, &self.count));
            }
        }
        self.stats.pair_tests += (hi - lo) as u64;
    }

    /// Predict, from `now` to `horizon`, every listed pair that may touch by the call's end:
    /// those whose `due` is at most `b_end`, the bound at the end. The others are skipped;
    /// returns the least `due` among them. At a call's start (`now == t0`, everyone
    /// synchronised, the bound `b_now`) each tested pair's `due` is set from its distance r:
    /// it cannot touch before the bound has grown by (r - sigma) / 2.
    fn scan(
        &mut self,
        state: &State,
        t0: f64,
        now: f64,
        horizon: f64,
        b_now: f64,
        b_end: f64,
    ) -> f64 {
        let bbox = state.bbox;
        let synced = now == t0;
        self.heap.clear();
        // The pairs to test first (a sequential pass over `due`), then their tests, with the
        // particles of the test PREFETCH ahead hinted: the tested pairs are a few percent of
        // the list, so each test's particles are cache misses, overlapped this way.
        let mut m_skip = f64::INFINITY;
        self.testing.clear();
        for (k, &due) in self.due.iter().enumerate() {
            if due > b_end {
                m_skip = m_skip.min(due);
            } else {
                self.testing.push(k as u32);
            }
        }
        const PREFETCH: usize = 8;
        let tested = self.testing.len() as u64;
        for q in 0..self.testing.len() {
            if let Some(&k) = self.testing.get(q + PREFETCH) {
                let [a, b] = self.pairs[k as usize];
                prefetch_line(&state.pos[a as usize]);
                prefetch_line(&state.vel[a as usize]);
                prefetch_line(&state.pos[b as usize]);
                prefetch_line(&state.vel[b as usize]);
            }
            let k = self.testing[q] as usize;
            let [a, b] = self.pairs[k];
            let (a, b) = (a as usize, b as usize);
            let (pa, va, pb, vb) = (state.pos[a], state.vel[a], state.pos[b], state.vel[b]);
            let t = if synced {
                // The streaming terms vanish: `pair_time_synchronised`'s arithmetic, with the
                // distance kept for `due`.
                let dr = bbox.min_image(sub(pa, pb));
                let r2 = norm2(dr);
                self.due[k] = b_now + 0.5 * (r2.sqrt() - 1.0) * (1.0 - 1e-9);
                contact_time_before(dr, sub(va, vb), 1.0, horizon - t0).map(|dt| t0 + dt)
            } else {
                let (ta, tb) = (self.local_time(a, t0), self.local_time(b, t0));
                pair_time(&bbox, pa, va, ta, pb, vb, tb, now, horizon)
            };
            if let Some(t) = t {
                self.heap.push(event(t.max(now), a, b, &self.count));
            }
        }
        self.stats.pair_tests += tested;
        m_skip
    }

    /// Stream every slot to `t`, wrap it, and set the clock: those that collided from their
    /// own local times, the rest over `t - t0` (the reference's arithmetic for both).
    fn finish(&mut self, state: &mut State, t0: f64, t: f64) {
        let bbox = state.bbox;
        // The collided slots' final positions first: the bulk pass below overwrites them.
        let mut fixed = std::mem::take(&mut self.fixed);
        fixed.clear();
        fixed.extend(self.touched.iter().map(|&s| {
            let s = s as usize;
            bbox.wrap(axpy(state.pos[s], state.vel[s], t - self.t_loc[s]))
        }));
        let h = t - t0;
        for (p, v) in state.pos.iter_mut().zip(&state.vel) {
            *p = bbox.wrap(axpy(*p, *v, h));
        }
        for (&s, &p) in self.touched.iter().zip(&fixed) {
            state.pos[s as usize] = p;
        }
        self.fixed = fixed;
        state.time = t;
    }

    /// A new list at the call's start (everyone synchronised): slots reordered by cell, the
    /// counters reset.
    fn rebuild_sorted(&mut self, state: &mut State, skin: f64) {
        self.cells.sort_state(state, skin);
        self.cells
            .list_pairs(&state.bbox, &state.pos, skin, &mut self.pairs);
        self.index_pairs(state.len());
        self.count.clear();
        self.count.resize(state.len(), 0);
        (self.skin, self.moved) = (skin, 0.0);
        self.stats.rebuilds += 1;
    }

    /// A new list within a call, from the positions streamed to `t`; no slot moves.
    fn rebuild_streamed(&mut self, state: &State, t0: f64, t: f64, skin: f64) {
        let mut pos = std::mem::take(&mut self.scratch_pos);
        pos.clear();
        pos.extend((0..state.len()).map(|s| {
            let dt = t - self.local_time(s, t0);
            state.bbox.wrap(axpy(state.pos[s], state.vel[s], dt))
        }));
        self.cells.bin(&state.bbox, &pos, skin);
        self.cells
            .list_pairs(&state.bbox, &pos, skin, &mut self.pairs);
        self.scratch_pos = pos;
        self.index_pairs(state.len());
        (self.skin, self.moved) = (skin, 0.0);
        self.stats.inner_rebuilds += 1;
    }

    /// Each slot's partners from the pair list (a counting sort).
    fn index_pairs(&mut self, n: usize) {
        self.due.clear();
        self.due.resize(self.pairs.len(), 0.0);
        let start = &mut self.adj_start;
        start.clear();
        start.resize(n + 1, 0);
        for &[a, b] in &self.pairs {
            start[a as usize + 1] += 1;
            start[b as usize + 1] += 1;
        }
        for k in 1..=n {
            start[k] += start[k - 1];
        }
        self.adj.clear();
        self.adj.resize(2 * self.pairs.len(), 0);
        let mut next: Vec<u32> = start[..n].to_vec();
        for &[a, b] in &self.pairs {
            self.adj[next[a as usize] as usize] = b;
            next[a as usize] += 1;
            self.adj[next[b as usize] as usize] = a;
            next[b as usize] += 1;
        }
    }
}

/// The event of the pair (a, b) at `time`, stamped with both counters.
#[inline(always)]
fn event(time: f64, a: usize, b: usize, count: &[u32]) -> Event {
    Event {
        time,
        owner: a as u32,
        partner: b as u32,
        owner_count: count[a],
        partner_count: count[b],
    }
}

/// How far any particle may have moved since the list was built: `moved` at `t_ref`, and
/// at most `v` (the largest speed since) per unit time after.
#[derive(Clone, Copy, Debug)]
struct Bound {
    moved: f64,
    t_ref: f64,
    v: f64,
}

impl Bound {
    /// The bound at time t.
    fn at(&self, t: f64) -> f64 {
        self.moved + self.v * (t - self.t_ref)
    }

    /// When the bound reaches `m` (infinite at rest).
    fn reaches(&self, m: f64) -> f64 {
        if self.v > 0.0 {
            self.t_ref + ((m - self.moved) / self.v).max(0.0)
        } else {
            f64::INFINITY
        }
    }

    /// When two particles may together have moved the skin D (less a margin of 1e-9 D for
    /// the rounding of the list's distances and of this bound); infinite at rest.
    fn until(&self, skin: f64) -> f64 {
        let left = 0.5 * skin * (1.0 - 1e-9) - self.moved;
        if left <= 0.0 {
            return self.t_ref;
        }
        if self.v > 0.0 {
            self.t_ref + left / self.v
        } else {
            f64::INFINITY
        }
    }
}

/// Add the time since `since` to `phase`; the clock now.
fn lap(since: Instant, phase: &mut f64) -> Instant {
    let now = Instant::now();
    *phase += (now - since).as_secs_f64();
    now
}

/// What identifies the state a list was built for (after a call).
fn fingerprint(state: &State) -> (f64, usize, u32, u32) {
    let n = state.len();
    let (first, last) = (state.id.first(), state.id.last());
    (
        state.time,
        n,
        first.copied().unwrap_or(0),
        last.copied().unwrap_or(0),
    )
}

/// Cells per side for lists with skin D in `bbox` (0 where fewer than [`MIN_CELLS`] fit).
pub fn cells_per_side(bbox: &PeriodicBox, skin: f64) -> usize {
    let dims = (bbox.length / (1.0 + skin)).floor() as usize;
    if dims >= MIN_CELLS { dims } else { 0 }
}

/// The cell index of coordinate `x` of a wrapped position on `dims` cells per side.
#[inline(always)]
fn cell_coord(x: f64, scale: f64, dims: usize) -> usize {
    truncate_to_index(x * scale, dims - 1)
}
