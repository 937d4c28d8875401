//! Events of the synchronised engine (the kernel's [`queue`](crate::engine::kernel::queue)):
//! their execution, and the re-prediction of the slots an event changed.

use super::columns::prefix_sum;
use super::{Engine, REANCHORED, Window};
use crate::collision::escape_time;
use crate::engine::kernel::prefetch::prefetch_line;
use crate::engine::kernel::queue::{ESCAPE, Event, NONE, pop_earliest};
use crate::engine::kernel::record::collide_records;
use crate::engine::kernel::{CollisionRecord, EngineError, predict::pair_time};
use crate::geometry::{PeriodicBox, axpy, sub};
use crate::state::State;

impl Engine {
    /// Pop and execute events until the window's end.
    pub(super) fn run_events(
        &mut self,
        state: &mut State,
        now: f64,
        win: Window,
    ) -> Result<(), EngineError> {
        let (n, bbox) = (state.len(), state.bbox);
        let e = self.config.physics.restitution;
        let limit = (self.config.physics.collapse_limit * n as f64) as u64;
        let mut collisions = 0u64;
        while let Some(ev) = pop_earliest(&mut self.schedule, &mut self.heap) {
            self.prefetch_schedule();
            if let Some(next) = self.heap.peek() {
                prefetch_line(&self.recs[next.owner as usize]);
            }
            let i = ev.owner as usize;
            if self.recs[i].count != ev.owner_count {
                self.stats.stale_events += 1;
                continue;
            }
            if ev.partner == ESCAPE {
                self.stats.escapes += 1;
                let r = &self.recs[i];
                let a = axpy(r.pos, r.vel, ev.time - r.t);
                self.anchor[i] = a;
                if self.synced {
                    self.anchor_kind[i] = REANCHORED;
                }
                let col = self.grid.column_of(&bbox, a);
                let bin = self.grid.bin_of(bbox.wrap_coord(a[0]));
                self.grid.arrive(i as u32, col, bin);
                self.grid.prefetch_candidates(col);
                self.predict(&bbox, i, ev.time, win);
                continue;
            }
            let j = ev.partner as usize;
            if self.recs[j].count != ev.partner_count {
                self.stats.stale_events += 1;
                self.predict(&bbox, i, ev.time, win);
                continue;
            }
            let t = ev.time;
            self.pin_anchor(i);
            self.pin_anchor(j);
            state.energy_dissipated += collide_records(&mut self.recs, i, j, t, &bbox, e);
            state.collisions += 1;
            collisions += 1;
            self.stats.collisions += 1;
            if self.config.record_collisions {
                self.log
                    .push(CollisionRecord::new(t, self.recs[i].id, self.recs[j].id));
            }
            if collisions > limit {
                return Err(EngineError::InelasticCollapse {
                    time: t,
                    collisions,
                    n,
                    substep: win.end - now,
                    limit: self.config.physics.collapse_limit,
                });
            }
            self.prefetch_prediction(i);
            self.prefetch_prediction(j);
            self.predict(&bbox, i, t, win);
            self.predict(&bbox, j, t, win);
        }
        Ok(())
    }

    /// Turn the near pairs of a first substep's sweep into per-slot lists (a counting sort),
    /// or mark that this substep has none.
    pub(super) fn index_near(&mut self, n: usize, first: bool) {
        self.near_start.clear();
        if !first {
            return;
        }
        let start = &mut self.near_start;
        start.resize(n + 1, 0);
        // Plain loops over each scratch's pairs: with a flattening iterator, and an inner loop
        // over both orders, the scatter below took 1.7x as long.
        for s in &self.sweep_scratch {
            for &(a, b) in &s.near.pairs[..s.near.len] {
                start[a as usize] += 1;
                start[b as usize] += 1;
            }
        }
        prefix_sum(start, 0);
        let sum = start[n];
        self.near_list.resize(sum as usize, 0);
        let list = &mut self.near_list[..];
        for s in &self.sweep_scratch {
            for &(a, b) in &s.near.pairs[..s.near.len] {
                let ea = start[a as usize] - 1;
                start[a as usize] = ea;
                let eb = start[b as usize] - 1;
                start[b as usize] = eb;
                list[ea as usize] = b;
                list[eb as usize] = a;
            }
        }
    }

    /// Software pipeline over the scheduled events, while one runs (each is a chain of
    /// misses at N = 5e5, where the records do not fit in the cache): the records of the
    /// event 4 ahead, the bounds of its slots' near lists 3 ahead, the lists 2 ahead, the
    /// records of the listed candidates 1 ahead (each load issued after the one it depends on
    /// was hinted an event earlier). No effect on results.
    #[inline(always)]
    fn prefetch_schedule(&self) {
        let len = self.schedule.len();
        let slots = |back: usize| {
            let ev = self.schedule[len - back];
            let partner = (ev.partner < ESCAPE).then_some(ev.partner as usize);
            [Some(ev.owner as usize), partner].into_iter().flatten()
        };
        if len >= 4 {
            for s in slots(4) {
                prefetch_line(&self.recs[s]);
            }
        }
        if self.near_start.is_empty() {
            return;
        }
        if len >= 3 {
            for s in slots(3) {
                prefetch_line(&self.near_start[s]);
            }
        }
        if len >= 2 {
            for s in slots(2) {
                if let Some(first) = self.near_list.get(self.near_start[s] as usize) {
                    prefetch_line(first);
                }
            }
        }
        if len >= 1 {
            for s in slots(1) {
                let (a, b) = (self.near_start[s] as usize, self.near_start[s + 1] as usize);
                for &k in &self.near_list[a..b] {
                    prefetch_line(&self.recs[k as usize]);
                }
            }
        }
    }

    /// Hint the first loads of [`Self::predict`] for slot i: its near list's bounds, or the
    /// keys of the grid's windows.
    #[inline(always)]
    fn prefetch_prediction(&self, i: usize) {
        if self.near_list_holds(i) {
            prefetch_line(&self.near_start[i]);
        } else {
            self.grid.prefetch_candidates(self.grid.col_of[i]);
        }
    }

    /// Find slot i's earliest event from `now` and push it.
    fn predict(&mut self, bbox: &PeriodicBox, i: usize, now: f64, win: Window) {
        let recs = &self.recs;
        let me = recs[i];
        let mut best_t = win.end;
        let mut best_p = NONE;
        let anchor = self.anchor_of(i);
        let d = sub(axpy(me.pos, me.vel, now - me.t), anchor);
        let te = now + escape_time(d, me.vel, self.skin);
        if te < best_t {
            best_t = te;
            best_p = ESCAPE;
        }
        // List the candidates, hint their records, then test them: their misses overlap.
        // In a first substep, a slot still at its first anchor takes its near list (every
        // slot whose first anchor is within reach of its own) and the arrivals around it;
        // else the grid's windows.
        let near_list_holds = self.near_list_holds(i);
        let cands = &mut self.cands;
        cands.clear();
        let col = self.grid.col_of[i];
        let x = bbox.wrap_coord(anchor[0]);
        if near_list_holds {
            let (s, e) = (self.near_start[i] as usize, self.near_start[i + 1] as usize);
            cands.extend_from_slice(&self.near_list[s..e]);
            self.grid.for_each_arrival(col, self.grid.bin_of(x), |k| {
                if k as usize != i {
                    cands.push(k);
                }
            });
        } else {
            self.grid.for_each_candidate(col, x, |k| {
                if k as usize != i {
                    cands.push(k);
                }
            });
        }
        for &k in cands.iter() {
            prefetch_line(&recs[k as usize]);
        }
        for &k in cands.iter() {
            let k = k as usize;
            let other = &recs[k];
            if let Some(tc) = pair_time(
                bbox, me.pos, me.vel, me.t, other.pos, other.vel, other.t, now, best_t,
            ) {
                let tc = tc.max(now);
                // Earlier, or as early with a smaller slot (not over an escape): the choice
                // does not depend on the order of the candidates.
                if tc < best_t || (tc == best_t && best_p < ESCAPE && (k as u32) < best_p) {
                    best_t = tc;
                    best_p = k as u32;
                }
            }
        }
        self.stats.pair_tests += cands.len() as u64;
        if best_p != NONE {
            let partner_count = if best_p == ESCAPE {
                0
            } else {
                recs[best_p as usize].count
            };
            self.heap.push(Event {
                time: best_t,
                owner: i as u32,
                partner: best_p,
                owner_count: me.count,
                partner_count,
            });
        }
    }
}
