//! The event loop of the free-flight engine: predictions, crossings, collisions.

use super::{Entry, FreeFlightEngine, NONE, Slot, pair_mut, prefetch};
use crate::collision::collide;
use crate::engine::kernel::predict::{pair_time, stream};
use crate::engine::kernel::prefetch::prefetch_line;
use crate::engine::{CollisionRecord, EngineError};
use crate::geometry::{PeriodicBox, sub};
use crate::state::State;

impl FreeFlightEngine {
    /// Earliest contact of `i` with the particles of the list from slot `k` on, strictly
    /// before `*best_t`, from the moment `now`; returns the pair tests.
    #[inline(always)]
    fn scan_list(
        &self,
        bbox: &PeriodicBox,
        i: usize,
        now: f64,
        mut k: u32,
        best: &mut (f64, u32),
    ) -> u64 {
        let pi = &self.slots[i].p;
        let mut tests = 0;
        while k != NONE {
            let pk = &self.slots[k as usize].p;
            if k as usize != i {
                tests += 1;
                if let Some(tc) = pair_time(
                    bbox, pi.pos, pi.vel, pi.t, pk.pos, pk.vel, pk.t, now, best.0,
                ) {
                    let tc = tc.max(now);
                    if tc < best.0 {
                        *best = (tc, k);
                    }
                }
            }
            k = pk.next;
        }
        tests
    }

    /// [`Self::scan_list`] over the cells `xs x ys x zs` (wrapped coordinates), z slowest.
    #[inline(always)]
    fn scan(
        &self,
        bbox: &PeriodicBox,
        i: usize,
        now: f64,
        [xs, ys, zs]: [&[u32]; 3],
        best: &mut (f64, u32),
    ) -> u64 {
        let d = self.dims;
        let mut tests = 0;
        for &z in zs {
            for &y in ys {
                let row = (z as usize * d + y as usize) * d;
                for &x in xs {
                    tests += self.scan_list(bbox, i, now, self.head[row + x as usize], best);
                }
            }
        }
        tests
    }

    /// The 9 cells (flat) of the layer at wrapped coordinate `at` along `axis` around `c`, in
    /// the order of [`Self::scan`] (the higher free axis slowest), so that ties between equal
    /// contact times go the same way. A fixed count of 9, whatever the axis: the scan's loop
    /// has no trip counts that change from one crossing to the next (mispredicted exits).
    #[inline(always)]
    fn layer_cells(&self, c: [u32; 3], axis: usize, at: u32) -> [usize; 9] {
        let d = self.dims;
        let stride = [1, d, d * d];
        let (lo, hi) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let base = at as usize * stride[axis];
        let his = self.around(c[hi]).map(|u| base + u as usize * stride[hi]);
        let los = self.around(c[lo]).map(|v| v as usize * stride[lo]);
        let mut cells = [0; 9];
        for (k, cell) in cells.iter_mut().enumerate() {
            *cell = his[k / 3] + los[k % 3];
        }
        cells
    }

    /// The wrapped coordinates `c - 1, c, c + 1` along one axis.
    #[inline(always)]
    fn around(&self, c: u32) -> [u32; 3] {
        let d = self.dims as u32;
        [
            if c == 0 { d - 1 } else { c - 1 },
            c,
            if c + 1 == d { 0 } else { c + 1 },
        ]
    }

    /// Store a candidate found by a scan (`NONE` partner: no contact before the call's end).
    #[inline(always)]
    fn set_candidate(&mut self, i: usize, (t, p): (f64, u32)) {
        let count = if p == NONE { 0 } else { self.count[p as usize] };
        let b = &mut self.slots[i].b;
        if p == NONE {
            b.cand_t = f64::INFINITY;
            b.cand_p = NONE;
        } else {
            b.cand_t = t;
            b.cand_p = p;
            b.cand_c = count;
        }
    }

    /// Full 27-cell prediction of `i`'s collision candidate from `now`.
    pub(super) fn predict_full(&mut self, bbox: &PeriodicBox, i: usize, now: f64) {
        let c = self.slots[i].b.c;
        let (xs, ys, zs) = (self.around(c[0]), self.around(c[1]), self.around(c[2]));
        let mut best = (self.t_final, NONE);
        self.stats.pair_tests += self.scan(bbox, i, now, [&xs, &ys, &zs], &mut best);
        self.stats.full_predictions += 1;
        self.set_candidate(i, best);
    }

    /// `i`'s next cell crossing from its present trajectory, not before `now`.
    #[inline(always)]
    pub(super) fn crossing(&mut self, i: usize, now: f64) {
        let Slot { p, b } = &mut self.slots[i];
        let w = self.width;
        let (mut best, mut code) = (f64::INFINITY, 0u8);
        for a in 0..3 {
            let v = p.vel[a];
            let (face, c) = if v > 0.0 {
                ((b.k[a] + 1) as f64 * w, 2 * a as u8 + 1)
            } else if v < 0.0 {
                (b.k[a] as f64 * w, 2 * a as u8)
            } else {
                continue;
            };
            let t = p.t + (face - p.pos[a]) / v;
            if t < best {
                best = t;
                code = c;
            }
        }
        b.cross_t = best.max(now);
        b.cross = code;
    }

    /// Schedule `i`'s pending event (the earlier of candidate and crossing) if it falls
    /// before the call's end; older queue entries of `i` become stale either way.
    #[inline(always)]
    pub(super) fn schedule(&mut self, i: usize) {
        let b = &mut self.slots[i].b;
        b.seq = b.seq.wrapping_add(1);
        let time = b.cand_t.min(b.cross_t);
        if time < self.t_final {
            self.queue.push(Entry {
                time,
                owner: i as u32,
                seq: b.seq,
            });
        }
    }

    /// Move `i` across the face of its pending crossing at `now` and update its candidate: the
    /// 9 cells of the newly entered layer if the stored candidate is still valid, else all 27.
    fn cross(&mut self, bbox: &PeriodicBox, i: usize, now: f64) {
        self.stats.crossings += 1;
        let b = self.slots[i].b;
        let (axis, up) = ((b.cross >> 1) as usize, b.cross & 1 == 1);
        self.remove(i, self.flat(b.c));
        let d = self.dims as u32;
        let mut nb = b;
        if up {
            nb.k[axis] += 1;
            nb.c[axis] = if b.c[axis] + 1 == d { 0 } else { b.c[axis] + 1 };
        } else {
            nb.k[axis] -= 1;
            nb.c[axis] = if b.c[axis] == 0 { d - 1 } else { b.c[axis] - 1 };
        }
        self.slots[i].b.k = nb.k;
        self.slots[i].b.c = nb.c;
        self.insert(i, self.flat(nb.c));
        let valid = b.cand_p == NONE || self.count[b.cand_p as usize] == b.cand_c;
        if valid {
            let ahead = self.around(nb.c[axis])[if up { 2 } else { 0 }];
            let cells = self.layer_cells(nb.c, axis, ahead);
            let mut best = if b.cand_p == NONE {
                (self.t_final, NONE)
            } else {
                (b.cand_t, b.cand_p)
            };
            let mut tests = 0;
            for c in cells {
                tests += self.scan_list(bbox, i, now, self.head[c], &mut best);
            }
            self.stats.pair_tests += tests;
            if best.1 != b.cand_p {
                self.set_candidate(i, best);
            }
        } else {
            self.stats.stale_events += 1;
            self.predict_full(bbox, i, now);
        }
        self.crossing(i, now);
        self.schedule(i);
    }

    /// Hint the loads of `i`'s pending event: the partner's slot, or the list neighbours and
    /// the cell heads of the layer a crossing enters.
    #[inline(always)]
    fn prefetch_event(&self, i: usize) {
        let Slot { p, b } = &self.slots[i];
        if b.cand_t <= b.cross_t {
            if b.cand_p != NONE {
                prefetch(&self.slots[b.cand_p as usize]);
            }
            return;
        }
        for s in [b.prev, p.next] {
            if s != NONE {
                prefetch(&self.slots[s as usize]);
            }
        }
        let (axis, up) = ((b.cross >> 1) as usize, b.cross & 1 == 1);
        let d = self.dims as u32;
        let mut c = b.c;
        let step = |x: u32| {
            if up {
                if x + 1 == d { 0 } else { x + 1 }
            } else if x == 0 {
                d - 1
            } else {
                x - 1
            }
        };
        c[axis] = step(step(c[axis]));
        let (o1, o2) = ((axis + 1) % 3, (axis + 2) % 3);
        for u in self.around(c[o1]) {
            for v in self.around(c[o2]) {
                let mut cc = c;
                cc[o1] = u;
                cc[o2] = v;
                prefetch_line(&self.head[self.flat(cc)]);
            }
        }
    }

    /// Process the events in time order up to the call's end.
    pub(super) fn run(&mut self, state: &mut State, limit: u64) -> Result<(), EngineError> {
        let bbox = state.bbox;
        let e = self.config.physics.restitution;
        let mut collisions = 0u64;
        while let Some(ev) = self.queue.pop() {
            // Software pipeline: load the slots of the events after next, and for the next
            // event (whose slot an earlier round loaded) what it will touch.
            let slots = &self.slots;
            self.queue
                .for_each_upcoming(|e| prefetch(&slots[e.owner as usize]));
            if let Some(next) = self.queue.peek_near() {
                self.prefetch_event(next.owner as usize);
            }
            let i = ev.owner as usize;
            let b = self.slots[i].b;
            if b.seq != ev.seq {
                self.stats.stale_events += 1;
                continue;
            }
            let now = ev.time;
            if b.cand_t > b.cross_t {
                self.cross(&bbox, i, now);
                continue;
            }
            let j = b.cand_p as usize;
            if self.count[j] != b.cand_c {
                self.stats.stale_events += 1;
                self.predict_full(&bbox, i, now);
                self.schedule(i);
                continue;
            }
            let (si, sj) = pair_mut(&mut self.slots, i, j);
            let (pi, pj) = (&mut si.p, &mut sj.p);
            stream(&mut pi.pos, pi.vel, &mut pi.t, now);
            stream(&mut pj.pos, pj.vel, &mut pj.t, now);
            let dr = bbox.min_image(sub(pi.pos, pj.pos));
            state.energy_dissipated += collide(&mut pi.vel, &mut pj.vel, dr, e);
            self.count[i] = self.count[i].wrapping_add(1);
            self.count[j] = self.count[j].wrapping_add(1);
            state.collisions += 1;
            collisions += 1;
            self.stats.collisions += 1;
            if self.config.record_collisions {
                self.log
                    .push(CollisionRecord::new(now, self.ids[i], self.ids[j]));
            }
            if collisions > limit {
                return Err(EngineError::InelasticCollapse {
                    time: now,
                    collisions,
                    n: state.len(),
                    substep: self.t_final - state.time,
                    limit: self.config.physics.collapse_limit,
                });
            }
            for s in [i, j] {
                self.predict_full(&bbox, s, now);
                self.crossing(s, now);
                self.schedule(s);
            }
        }
        Ok(())
    }
}
