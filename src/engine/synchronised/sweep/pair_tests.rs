//! The pair tests of a sweep: each listed pair tested (after the prefilter), both slots'
//! earliest events updated; and, in a fused sweep, the records filled plane by plane just
//! before the listing reads them.

use super::Sink;
use crate::engine::kernel::predict::{pair_time, pair_time_synchronised};
use crate::engine::kernel::prefetch::prefetch_line;
use crate::engine::kernel::prefilter::Filter;
use crate::engine::kernel::queue::{ESCAPE, NONE};
use crate::engine::kernel::record::Record;
use crate::engine::synchronised::midpoint::midpoint_escape;
use crate::geometry::{PeriodicBox, Vec3, norm2, sub};

/// The earliest events a sweep may update: its own slots `own_lo..` and, in a parallel sweep,
/// a private copy (the spill) of the slots of the next thread's first plane, `spill_lo..`.
pub(in crate::engine) struct Best<'a> {
    pub(super) own_lo: usize,
    pub(super) own_t: &'a mut [f64],
    pub(super) own_p: &'a mut [u32],
    pub(super) spill_lo: usize,
    pub(super) spill_t: &'a mut [f64],
    pub(super) spill_p: &'a mut [u32],
}

impl Best<'_> {
    #[inline(always)]
    pub(super) fn get(&self, slot: usize) -> f64 {
        let k = slot.wrapping_sub(self.own_lo);
        if k < self.own_t.len() {
            self.own_t[k]
        } else {
            self.spill_t[slot - self.spill_lo]
        }
    }

    /// Keep (t, partner) if it is earlier, or as early with a smaller partner slot: the result
    /// does not depend on the order of the offers, hence not on the number of threads.
    #[inline(always)]
    pub(super) fn offer(&mut self, slot: usize, t: f64, partner: u32) {
        let k = slot.wrapping_sub(self.own_lo);
        let (bt, bp) = if k < self.own_t.len() {
            (&mut self.own_t[k], &mut self.own_p[k])
        } else {
            let k = slot - self.spill_lo;
            (&mut self.spill_t[k], &mut self.spill_p[k])
        };
        if earlier(t, partner, *bt, *bp) {
            *bt = t;
            *bp = partner;
        }
    }
}

/// The order of offers: time, then partner slot.
#[inline(always)]
pub(super) fn earlier(t: f64, p: u32, best_t: f64, best_p: u32) -> bool {
    t < best_t || (t == best_t && p < best_p)
}

/// The first event of a slot with velocity `v` before any pair test: its escape from the
/// skin if it can reach it before `end`, else nothing (`end`, [`NONE`]).
///
/// An escape needs speed > skin / h. The square root and division of its time are taken only
/// past 0.9 of that speed: the margin is far above the round-off of h = end - now (so no
/// escape is lost), and lets through the few percent of slots near the threshold, whose
/// times are then computed exactly.
#[inline(always)]
pub fn escape_or_end(v: Vec3, now: f64, end: f64, skin: f64) -> (f64, u32) {
    let h = end - now;
    let v2 = norm2(v);
    if v2 * (h * h) > (0.9 * skin) * (0.9 * skin) {
        let te = now + skin / v2.sqrt();
        if te < end {
            return (te, ESCAPE);
        }
    }
    (end, NONE)
}

/// The first event of a slot in a call's first substep before any pair test: as
/// [`escape_or_end`], or for a slot anchored at its midpoint
/// ([`crate::engine::synchronised::midpoint`]) its escape from that skin, which it does not
/// leave (unless round-off puts it at the edge).
#[inline(always)]
pub fn first_event(
    pos: Vec3,
    vel: Vec3,
    midpoint: bool,
    (now, end): (f64, f64),
    skin: f64,
) -> (f64, u32) {
    if midpoint {
        return match midpoint_escape(pos, vel, (now, end), skin) {
            Some(te) => (te, ESCAPE),
            None => (end, NONE),
        };
    }
    escape_or_end(vel, now, end, skin)
}

/// How many slots ahead [`Gather::fill`] hints the state's position and velocity lines. The
/// state is in the last call's slot order, so the gather runs nearly in order but jumps
/// where particles changed columns, which the hardware prefetcher does not follow: at N = 5e5
/// the hints take the sweep from 58-61 to 56.6-57.6 ns per particle-step (`granular bench
/// engine --n 500000 --kick-dt 1.0`, alternating; 16 ahead gained less).
const FILL_AHEAD: usize = 48;

/// Where a fused sweep takes its records from: the state's arrays, in the rebuild's order.
///
/// Filling the records plane by plane just before the listing first reads them (rather than
/// all of them before the sweep) means the pair tests find them in cache: at N = 5e5 the
/// records (32 MB) do not fit in it, and a separate pass would bring each one in from memory
/// twice.
pub struct Gather<'a> {
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub id: &'a [u32],
    /// New slot -> index in the state's arrays.
    pub order: &'a [u32],
    /// 1 where a new slot is anchored at its midpoint (the grid's [`ColumnGrid::shifted`]).
    ///
    /// [`ColumnGrid::shifted`]: crate::engine::synchronised::columns::ColumnGrid::shifted
    pub midpoint: &'a [u8],
    /// The substep's skin D (for the escapes, [`first_event`]).
    pub skin: f64,
    /// The uniform velocity subtracted from every velocity as it is read (the call's folded
    /// centre-of-mass reset, `Engine::advance_shifted`; zero for a plain call).
    pub shift: Vec3,
}

impl Gather<'_> {
    /// Fill the records of the new slots `first..` (as many as `recs` holds) and their first
    /// events (escapes, [`first_event`]) for the window `now..end`.
    pub fn fill(
        &self,
        first: usize,
        (now, end): (f64, f64),
        recs: &mut [Record],
        (best_t, best_p): (&mut [f64], &mut [u32]),
    ) {
        let outs = recs
            .iter_mut()
            .zip(best_t.iter_mut().zip(best_p.iter_mut()));
        let ahead = &self.order[(first + FILL_AHEAD).min(self.order.len())..];
        for (k, (r, (t, p))) in outs.enumerate() {
            if let Some(&o) = ahead.get(k) {
                prefetch_line(&self.pos[o as usize]);
                prefetch_line(&self.vel[o as usize]);
            }
            let o = self.order[first + k] as usize;
            let (pos, vel) = (self.pos[o], sub(self.vel[o], self.shift));
            *r = Record::new(pos, vel, now, self.id[o]);
            let midpoint = self.midpoint[first + k] != 0;
            (*t, *p) = first_event(pos, vel, midpoint, (now, end), self.skin);
        }
    }
}

/// The near pairs a sweep lists (its pairs within the reach): `pairs[..len]` (the rest is
/// room, not cleared). They are the candidates of the re-predictions after events (see
/// `Engine::predict`).
#[derive(Debug, Default)]
pub struct NearPairs {
    pub pairs: Vec<(u32, u32)>,
    pub len: usize,
}

impl NearPairs {
    /// Append the pairs of `batch` whose `near` flag is set, without a branch on it: every
    /// pair is written, the flagged ones kept.
    #[inline(always)]
    fn extend(&mut self, batch: &[(u32, u32)], near: &[bool]) {
        let need = self.len + batch.len();
        if self.pairs.len() < need {
            self.pairs.resize(need.next_power_of_two(), (0, 0));
        }
        let room = &mut self.pairs[self.len..need];
        let mut k = 0;
        for ((&pair, &is_near), _) in batch.iter().zip(near).zip(0..room.len()) {
            room[k] = pair;
            k += is_near as usize;
        }
        self.len += k;
    }
}

/// The records a sweep reads: shared by the threads of a parallel sweep, or its own to fill
/// in a fused one.
pub(in crate::engine) enum Recs<'a> {
    Shared(&'a [Record]),
    Own(&'a mut [Record]),
}

impl Recs<'_> {
    #[inline(always)]
    fn get(&self) -> &[Record] {
        match self {
            Recs::Shared(r) => r,
            Recs::Own(r) => r,
        }
    }
}

/// The sweep's view of the slots: each test updates both slots' earliest event.
pub(in crate::engine) struct PairTests<'a> {
    pub(super) bbox: PeriodicBox,
    pub(super) now: f64,
    pub(super) end: f64,
    /// Every record's local time is `now`: the cheaper synchronised pair time applies.
    pub(super) synced: bool,
    pub(super) recs: Recs<'a>,
    /// Fill the records as the listing reaches them (see [`Gather`]; needs `Recs::Own`).
    pub(super) gather: Option<Gather<'a>>,
    /// Slots below this are filled (a fused sweep fills the planes in order).
    pub(super) gathered_to: usize,
    pub(super) best: Best<'a>,
    /// Separation within which a pair is near (the column width).
    pub(super) reach: f64,
    /// Where the near pairs go, if they are collected (synchronised sweeps only).
    pub(super) near: Option<NearPairs>,
    pub(super) filter: Filter,
    /// Pairs tested (the prefilter's count as tests).
    pub(super) tests: u64,
}

impl<'a> PairTests<'a> {
    /// Tests over `recs` in the window `now..end`, updating `best`; the filter and the near
    /// pairs are lent by [`super::sweep_planes`].
    pub(super) fn new(
        (bbox, reach): (PeriodicBox, f64),
        (now, end): (f64, f64),
        synced: bool,
        recs: Recs<'a>,
        gather: Option<Gather<'a>>,
        best: Best<'a>,
    ) -> Self {
        Self {
            bbox,
            now,
            end,
            synced,
            recs,
            gather,
            gathered_to: 0,
            best,
            reach,
            near: None,
            filter: Filter::default(),
            tests: 0,
        }
    }
}

impl PairTests<'_> {
    #[inline(always)]
    fn test<const SYNCED: bool>(&mut self, a: usize, b: usize) {
        let horizon = self.best.get(a).max(self.best.get(b));
        let recs = self.recs.get();
        let (ra, rb) = (&recs[a], &recs[b]);
        let hit = if SYNCED {
            pair_time_synchronised(
                &self.bbox, ra.pos, ra.vel, rb.pos, rb.vel, self.now, horizon,
            )
        } else {
            pair_time(
                &self.bbox, ra.pos, ra.vel, ra.t, rb.pos, rb.vel, rb.t, self.now, horizon,
            )
        };
        if let Some(tc) = hit {
            self.best.offer(a, tc, b as u32);
            self.best.offer(b, tc, a as u32);
        }
    }
}

impl Sink for PairTests<'_> {
    fn ready(&mut self, slots: std::ops::Range<usize>) {
        let (Some(g), Recs::Own(recs)) = (&self.gather, &mut self.recs) else {
            return;
        };
        if slots.start != self.gathered_to {
            return; // filled already (the first plane, reached again past the last)
        }
        // Own slots only: a fused sweep is sequential.
        let (t, p) = (&mut self.best.own_t, &mut self.best.own_p);
        let window = (self.now, self.end);
        let range = slots.clone();
        g.fill(
            slots.start,
            window,
            &mut recs[range.clone()],
            (&mut t[range.clone()], &mut p[range]),
        );
        self.gathered_to = slots.end;
    }

    #[inline(always)]
    fn ahead(&mut self, slots: std::ops::Range<usize>) {
        if self.gather.is_none() {
            for r in &self.recs.get()[slots] {
                prefetch_line(r);
            }
        }
    }

    /// Test the pairs of a batch after the prefilter.
    fn batch(&mut self, batch: &[(u32, u32)]) {
        self.tests += batch.len() as u64;
        let horizon = self.end - self.now;
        let mut filter = std::mem::take(&mut self.filter);
        if self.synced {
            filter.mark(&self.bbox, self.recs.get(), batch, horizon, self.reach);
            for (&(a, b), &keep) in batch.iter().zip(&filter.keep) {
                if keep {
                    self.test::<true>(a as usize, b as usize);
                }
            }
            if let Some(near) = self.near.as_mut() {
                near.extend(batch, &filter.near);
            }
        } else {
            filter.mark_streamed(&self.bbox, self.recs.get(), batch, self.now, horizon);
            for (&(a, b), &keep) in batch.iter().zip(&filter.keep) {
                if keep {
                    self.test::<false>(a as usize, b as usize);
                }
            }
        }
        self.filter = filter;
    }
}
