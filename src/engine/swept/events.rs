//! The swept-box engine's sweep (every slot's earliest collision in the substep), the event
//! loop, and the re-predictions after an event.

use super::{SweptBox, SweptEngine};
use crate::engine::kernel::predict::pair_time;
use crate::engine::kernel::prefetch::prefetch_line;
use crate::engine::kernel::prefilter::Filter;
use crate::engine::kernel::queue::{Event, NONE, pop_earliest, sort_by_time};
use crate::engine::kernel::record::collide_records;
use crate::engine::{CollisionRecord, EngineError};
use crate::geometry::{PeriodicBox, axpy};
use crate::state::State;

/// The order of offers: time, then partner slot (independent of the order of the tests).
#[inline(always)]
fn earlier(t: f64, p: u32, best_t: f64, best_p: u32) -> bool {
    t < best_t || (t == best_t && p < best_p)
}

/// Offer the contact of slots i and j at `tc` to both slots' earliest events.
#[inline(always)]
fn offer((best_t, best_p): (&mut [f64], &mut [u32]), i: usize, j: usize, tc: f64) {
    if earlier(tc, j as u32, best_t[i], best_p[i]) {
        (best_t[i], best_p[i]) = (tc, j as u32);
    }
    if earlier(tc, i as u32, best_t[j], best_p[j]) {
        (best_t[j], best_p[j]) = (tc, i as u32);
    }
}

/// Pairs that touch before a substep's end, and when.
type Hits = Vec<(u32, u32, f64)>;

/// The sweep on the threads of `pool`: the columns cut into chunks, each listing its pairs'
/// contact times before `end` (no running horizon), folded into `best` in one thread at the
/// end. The order-free tie rule of [`earlier`] makes it the one-thread sweep bit for bit.
/// Returns the number of pair tests.
fn sweep_parallel(
    cols: &super::BoxColumns,
    recs: &[crate::engine::kernel::record::Record],
    bbox: &PeriodicBox,
    (now, end): (f64, f64),
    (best_t, best_p): (&mut [f64], &mut [u32]),
    pool: &rayon::ThreadPool,
) -> u64 {
    use rayon::prelude::*;
    let nc = cols.columns();
    let chunks = (8 * pool.current_num_threads()).min(nc);
    let found: Vec<(Hits, u64)> = pool.install(|| {
        (0..chunks)
            .into_par_iter()
            .map_init(Filter::default, |filter, k| {
                let (mut hits, mut tests) = (Vec::new(), 0u64);
                cols.for_each_batch_in(k * nc / chunks..(k + 1) * nc / chunks, |batch| {
                    tests += batch.len() as u64;
                    for (i, j) in filter.kept(bbox, recs, batch, (now, end)) {
                        let (a, b) = (&recs[i], &recs[j]);
                        if let Some(tc) =
                            pair_time(bbox, a.pos, a.vel, a.t, b.pos, b.vel, b.t, now, end)
                        {
                            hits.push((i as u32, j as u32, tc.max(now)));
                        }
                    }
                });
                (hits, tests)
            })
            .collect()
    });
    let mut tests = 0;
    for (hits, count) in found {
        tests += count;
        for (i, j, tc) in hits {
            offer((&mut *best_t, &mut *best_p), i as usize, j as usize, tc);
        }
    }
    tests
}

impl SweptEngine {
    /// Every slot's earliest collision before `end`, from one pass over the column pairs;
    /// then the schedule of those events (sorted once).
    pub(super) fn sweep(&mut self, state: &State, now: f64, end: f64) {
        let (n, bbox) = (state.len(), state.bbox);
        self.best_t.clear();
        self.best_t.resize(n, end);
        self.best_p.clear();
        self.best_p.resize(n, NONE);
        let recs = &self.recs;
        let (best_t, best_p) = (&mut self.best_t, &mut self.best_p);
        let mut tests = 0u64;
        let pool = (self.cols.len() >= super::boxes::PARALLEL_MIN_ENTRIES)
            .then_some(self.pool.as_ref())
            .flatten();
        if let Some(pool) = pool {
            tests = sweep_parallel(&self.cols, recs, &bbox, (now, end), (best_t, best_p), pool);
        } else {
            let filter = &mut self.filter;
            self.cols
                .for_each_batch_in(0..self.cols.columns(), |batch| {
                    tests += batch.len() as u64;
                    for (i, j) in filter.kept(&bbox, recs, batch, (now, end)) {
                        let (a, b) = (&recs[i], &recs[j]);
                        let horizon = best_t[i].max(best_t[j]);
                        if let Some(tc) =
                            pair_time(&bbox, a.pos, a.vel, a.t, b.pos, b.vel, b.t, now, horizon)
                        {
                            offer((&mut *best_t, &mut *best_p), i, j, tc.max(now));
                        }
                    }
                });
        }
        self.stats.pair_tests += tests;
        self.heap.clear();
        let events = &mut self.schedule;
        events.clear();
        for k in 0..n {
            let p = self.best_p[k];
            if p != NONE {
                events.push(Event {
                    time: self.best_t[k],
                    owner: k as u32,
                    partner: p,
                    owner_count: self.recs[k].count,
                    partner_count: self.recs[p as usize].count,
                });
            }
        }
        // In heap order: the earliest (the greatest) last.
        sort_by_time(
            events,
            &mut self.counts,
            &mut self.sorted_events,
            (now, end),
        );
    }

    /// Pop and execute events until `end`, or until a collision leaves a box longer than
    /// `ext_max` (the substep then ends there). Returns where the substep ended.
    pub(super) fn run_events(
        &mut self,
        state: &mut State,
        now: f64,
        end: f64,
        ext_max: f64,
    ) -> Result<f64, EngineError> {
        let (n, bbox) = (state.len(), state.bbox);
        let e = self.config.physics.restitution;
        let limit = (self.config.physics.collapse_limit * n as f64) as u64;
        let mut collisions = 0u64;
        while let Some(ev) = pop_earliest(&mut self.schedule, &mut self.heap) {
            // Software pipeline over the scheduled events, while this one runs: the records
            // of the event 4 ahead, the query tables at the collision point 2 ahead (whose
            // records came in two rounds ago), the sorted entries there 1 ahead.
            let len = self.schedule.len();
            if len >= 4 {
                let ahead = self.schedule[len - 4];
                prefetch_line(&self.recs[ahead.owner as usize]);
                prefetch_line(&self.recs[ahead.partner as usize]);
            }
            let point_ahead = |back: usize| {
                let ahead = self.schedule[len - back];
                let r = &self.recs[ahead.owner as usize];
                axpy(r.pos, r.vel, ahead.time - r.t)
            };
            if len >= 2 {
                self.cols.prefetch_table(&bbox, point_ahead(2));
            }
            if len >= 1 {
                self.cols.prefetch_entries(&bbox, point_ahead(1));
            }
            let i = ev.owner as usize;
            if self.recs[i].count != ev.owner_count {
                self.stats.stale_events += 1;
                continue;
            }
            let j = ev.partner as usize;
            let t = ev.time;
            if self.recs[j].count != ev.partner_count {
                self.stats.stale_events += 1;
                // A box from now on: it holds i's sphere for the rest of the substep.
                let r = &self.recs[i];
                let q = SweptBox::new(axpy(r.pos, r.vel, t - r.t), r.vel, end - t, bbox.length);
                self.predict(&bbox, i, &q, t, end);
                continue;
            }
            // The boxes the two registered after earlier collisions in this substep (a slot
            // that collided is at its collision point at its local time: the box is rebuilt
            // from the same numbers, bit for bit).
            let previous = [i, j].map(|s| {
                let r = &self.recs[s];
                (r.count != 0).then(|| SweptBox::new(r.pos, r.vel, end - r.t, bbox.length))
            });
            let before = [self.recs[i].vel, self.recs[j].vel];
            state.energy_dissipated += collide_records(&mut self.recs, i, j, t, &bbox, e);
            self.track_speeds((i, j), before);
            for s in [i, j] {
                if self.recs[s].count == 1 {
                    self.collided.push(s as u32);
                }
            }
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
                    substep: end - now,
                    limit: self.config.physics.collapse_limit,
                });
            }
            let long = [i, j].iter().any(|&s| {
                let v = self.recs[s].vel;
                let longest = v[0].abs().max(v[1].abs()).max(v[2].abs());
                1.0 + longest * (end - t) > ext_max
            });
            if long {
                // Everything stays exact: nothing after t has been executed.
                self.stats.truncations += 1;
                self.heap.clear();
                self.schedule.clear();
                return Ok(t);
            }
            let boxes = [i, j].map(|s| {
                let r = &self.recs[s];
                SweptBox::new(r.pos, r.vel, end - r.t, bbox.length)
            });
            // Both queries first, their candidates' records hinted, then the registrations
            // while those records come in, then the tests. A query before the registrations
            // misses only the pair's own new boxes, and the pair has just parted.
            let (mut ci, mut cj) = (
                std::mem::take(&mut self.cands),
                std::mem::take(&mut self.cands_j),
            );
            self.candidates(i, &boxes[0], &mut ci);
            self.candidates(j, &boxes[1], &mut cj);
            for (k, s) in [i, j].into_iter().enumerate() {
                self.cols.register(s, previous[k].as_ref(), &boxes[k]);
            }
            self.predict_from(&bbox, i, &ci, t, end);
            self.predict_from(&bbox, j, &cj, t, end);
            (self.cands, self.cands_j) = (ci, cj);
        }
        Ok(end)
    }

    /// Find slot i's earliest collision from `now` to `end` (the candidates of `q`, a box
    /// holding its sphere until `end`) and push it.
    fn predict(&mut self, bbox: &PeriodicBox, i: usize, q: &SweptBox, now: f64, end: f64) {
        let mut cands = std::mem::take(&mut self.cands);
        self.candidates(i, q, &mut cands);
        self.predict_from(bbox, i, &cands, now, end);
        self.cands = cands;
    }

    /// The slots other than i whose entries `q` finds, into `out`, their records hinted (so
    /// that their misses overlap each other and whatever runs before the tests).
    fn candidates(&self, i: usize, q: &SweptBox, out: &mut Vec<u32>) {
        out.clear();
        self.cols.query(q, out);
        out.retain(|&k| k as usize != i);
        for &k in out.iter() {
            prefetch_line(&self.recs[k as usize]);
        }
    }

    /// Slot i's earliest collision with one of `cands` from `now` to `end`, pushed.
    fn predict_from(&mut self, bbox: &PeriodicBox, i: usize, cands: &[u32], now: f64, end: f64) {
        let recs = &self.recs;
        let me = recs[i];
        let (mut best_t, mut best_p) = (end, NONE);
        for &k in cands {
            let o = &recs[k as usize];
            if let Some(tc) = pair_time(bbox, me.pos, me.vel, me.t, o.pos, o.vel, o.t, now, best_t)
            {
                let tc = tc.max(now);
                if earlier(tc, k, best_t, best_p) {
                    (best_t, best_p) = (tc, k);
                }
            }
        }
        self.stats.pair_tests += cands.len() as u64;
        if best_p != NONE {
            self.heap.push(Event {
                time: best_t,
                owner: i as u32,
                partner: best_p,
                owner_count: me.count,
                partner_count: recs[best_p as usize].count,
            });
        }
    }
}
