//! The vectorised prefilters of the pair tests: cheap, conservative tests over a whole batch,
//! after which the exact test runs only on the few pairs kept.

use super::record::Record;
use crate::geometry::{PeriodicBox, Vec3, axpy};

/// Structure-of-arrays copies of one batch's relative positions and velocities.
#[derive(Debug, Default)]
pub struct Filter {
    d: [Vec<f64>; 3],
    w: [Vec<f64>; 3],
    pub keep: Vec<bool>,
    /// Set by [`Filter::mark`]: the pair's separation is within its `reach`.
    pub near: Vec<bool>,
}

impl Filter {
    fn resize(&mut self, n: usize) {
        for v in self.d.iter_mut().chain(self.w.iter_mut()) {
            v.resize(n, 0.0);
        }
        self.keep.resize(n, false);
        self.near.resize(n, false);
    }

    /// The first n elements of every array, as slices of exactly n elements: no bounds checks
    /// in the loops over them, so they vectorise.
    #[allow(clippy::type_complexity)]
    fn lanes(&mut self, n: usize) -> ([&[f64]; 3], [&[f64]; 3], &mut [bool], &mut [bool]) {
        let [d0, d1, d2] = &self.d;
        let [w0, w1, w2] = &self.w;
        (
            [&d0[..n], &d1[..n], &d2[..n]],
            [&w0[..n], &w1[..n], &w2[..n]],
            &mut self.keep[..n],
            &mut self.near[..n],
        )
    }

    /// Fill the lanes of `batch`: `d` the separation of each pair's positions as `at` gives
    /// them, `w` its relative velocity. Through zipped outputs: no bounds check per store.
    fn gather(&mut self, recs: &[Record], batch: &[(u32, u32)], at: impl Fn(&Record) -> Vec3) {
        self.resize(batch.len());
        let [d0, d1, d2] = &mut self.d;
        let [w0, w1, w2] = &mut self.w;
        let d = d0.iter_mut().zip(d1.iter_mut()).zip(d2.iter_mut());
        let w = w0.iter_mut().zip(w1.iter_mut()).zip(w2.iter_mut());
        for (&(a, b), (((dx, dy), dz), ((wx, wy), wz))) in batch.iter().zip(d.zip(w)) {
            let (ra, rb) = (&recs[a as usize], &recs[b as usize]);
            let (pa, pb) = (at(ra), at(rb));
            (*dx, *dy, *dz) = (pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]);
            (*wx, *wy, *wz) = (
                ra.vel[0] - rb.vel[0],
                ra.vel[1] - rb.vel[1],
                ra.vel[2] - rb.vel[2],
            );
        }
    }

    /// Mark the pairs of `batch` that may touch before `now + horizon`: the very arithmetic of
    /// `contact_time_before` (after the same minimum image) with a horizon larger than any the
    /// exact test uses, so it never drops a pair the exact test would keep. Rounding aside,
    /// the test `q <= 0 or q^2 < h^2 disc` only gets weaker as h grows (b < 0). Also marks in
    /// `near` the pairs whose separation is at most `reach`. Four pairs at a time straight from
    /// the records on x86-64 with AVX2 (`prefilter_avx2.rs`), two at a time without it
    /// ([`mark_pairs_sse41`]: no copy of the batch into lanes), else
    /// plain loops over arrays that the compiler vectorises; both give the same marks.
    pub fn mark(
        &mut self,
        bbox: &PeriodicBox,
        recs: &[Record],
        batch: &[(u32, u32)],
        horizon: f64,
        reach: f64,
    ) {
        let c = SyncedTest::new(bbox, horizon, reach);
        #[cfg(all(target_arch = "x86_64", target_feature = "sse4.1"))]
        {
            let n = batch.len();
            self.keep.resize(n, false);
            self.near.resize(n, false);
            // Four pairs at a time where the processor has AVX2, then two at a time.
            let quads = if super::prefilter_avx2::available() {
                n / 4 * 4
            } else {
                0
            };
            let pairs = n / 2 * 2;
            // SAFETY: AVX2 was detected above; SSE4.1 is enabled at compile time (the cfg).
            unsafe {
                if quads > 0 {
                    super::prefilter_avx2::mark_quads(
                        &c,
                        recs,
                        &batch[..quads],
                        &mut self.keep[..quads],
                        &mut self.near[..quads],
                    );
                }
                mark_pairs_sse41(
                    &c,
                    recs,
                    &batch[quads..pairs],
                    &mut self.keep[quads..pairs],
                    &mut self.near[quads..pairs],
                )
            };
            if pairs < n {
                let (a, b) = batch[pairs];
                let (ra, rb) = (&recs[a as usize], &recs[b as usize]);
                let d = [0, 1, 2].map(|k| ra.pos[k] - rb.pos[k]);
                let w = [0, 1, 2].map(|k| ra.vel[k] - rb.vel[k]);
                (self.keep[pairs], self.near[pairs]) = c.marks(d, w);
            }
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "sse4.1")))]
        self.mark_lanes(recs, batch, &c);
    }

    /// [`Self::mark`] through the structure-of-arrays lanes, one pair at a time.
    #[cfg_attr(
        all(target_arch = "x86_64", target_feature = "sse4.1"),
        allow(dead_code)
    )]
    fn mark_lanes(&mut self, recs: &[Record], batch: &[(u32, u32)], c: &SyncedTest) {
        let n = batch.len();
        self.gather(recs, batch, |r| r.pos);
        let ([dx, dy, dz], [wx, wy, wz], keep, near) = self.lanes(n);
        for k in 0..n {
            (keep[k], near[k]) = c.marks([dx[k], dy[k], dz[k]], [wx[k], wy[k], wz[k]]);
        }
    }

    /// The pairs of `batch` that [`Self::mark_streamed`] keeps for the window `now..end`, as
    /// slot pairs: the only ones whose exact pair time can fall in the window.
    pub fn kept<'b>(
        &'b mut self,
        bbox: &PeriodicBox,
        recs: &[Record],
        batch: &'b [(u32, u32)],
        (now, end): (f64, f64),
    ) -> impl Iterator<Item = (usize, usize)> + 'b {
        self.mark_streamed(bbox, recs, batch, now, end - now);
        (batch.iter().zip(&self.keep))
            .filter(|(_, keep)| **keep)
            .map(|(&(i, j), _)| (i as usize, j as usize))
    }

    /// Mark the pairs of `batch` (lazily streamed: slot i is at `pos + vel (t - t_loc)`) whose
    /// closest approach between now and `now + horizon` is within `1 + 1e-6`: the distance
    /// at the clamped time of closest approach of the relative trajectory streamed to now. A
    /// pair the exact test accepts touches at some t in that window (or overlaps now), so it is
    /// within 1 plus round-off of each other then; the margin of 1e-6 (and of the horizon) is
    /// many orders above that round-off. Written as plain loops over arrays so that the
    /// compiler vectorises them.
    pub fn mark_streamed(
        &mut self,
        bbox: &PeriodicBox,
        recs: &[Record],
        batch: &[(u32, u32)],
        now: f64,
        horizon: f64,
    ) {
        let n = batch.len();
        self.gather(recs, batch, |r| axpy(r.pos, r.vel, now - r.t));
        let (l, il) = (bbox.length, 1.0 / bbox.length);
        let h = horizon * (1.0 + 1e-6) + 1e-9;
        let reach2 = (1.0 + 1e-6) * (1.0 + 1e-6);
        let ([dx, dy, dz], [wx, wy, wz], keep, _) = self.lanes(n);
        for k in 0..n {
            let [x, y, z] = [dx[k], dy[k], dz[k]].map(|d| d - l * (d * il).round_ties_even());
            let w2 = wx[k] * wx[k] + wy[k] * wy[k] + wz[k] * wz[k];
            let b = x * wx[k] + y * wy[k] + z * wz[k];
            // w2 == 0 implies b == 0: s = -0 / tiny = 0, the distance now.
            let s = (-b / w2.max(f64::MIN_POSITIVE)).clamp(0.0, h);
            let (cx, cy, cz) = (x + wx[k] * s, y + wy[k] * s, z + wz[k] * s);
            keep[k] = cx * cx + cy * cy + cz * cz <= reach2;
        }
    }
}

/// The constants of the synchronised prefilter ([`Filter::mark`]).
pub(super) struct SyncedTest {
    /// The box length and its inverse (the minimum image).
    pub(super) l: f64,
    pub(super) il: f64,
    /// The horizon, widened by a relative 1e-6.
    pub(super) hl: f64,
    /// `reach^2 - 1`: a pair with `|d|^2 - 1` at most this is near.
    pub(super) near_gap: f64,
}

impl SyncedTest {
    fn new(bbox: &PeriodicBox, horizon: f64, reach: f64) -> Self {
        Self {
            l: bbox.length,
            il: 1.0 / bbox.length,
            hl: horizon * (1.0 + 1e-6),
            near_gap: reach * reach - 1.0,
        }
    }

    /// (keep, near) of one pair with separation `d` (before the minimum image) and relative
    /// velocity `w`: the arithmetic [`mark_pairs_sse41`] does two lanes at a time.
    #[inline(always)]
    fn marks(&self, d: Vec3, w: Vec3) -> (bool, bool) {
        let (l, il, hl) = (self.l, self.il, self.hl);
        let [x, y, z] = d.map(|d| d - l * (d * il).round_ties_even());
        let b = x * w[0] + y * w[1] + z * w[2];
        let gap = x * x + y * y + z * z - 1.0;
        let disc = b * b - (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) * gap;
        let q = gap + hl * b;
        let keep = (b < 0.0) & (disc >= 0.0) & ((q <= 0.0) | (q * q < hl * hl * disc));
        (keep, gap <= self.near_gap)
    }
}

/// [`SyncedTest::marks`] for an even number of pairs, two at a time, read straight from the
/// records: each record's position and velocity are three aligned 16-byte loads, the two
/// pairs' differences are transposed into x, y, z lanes by unpacks, and the marks come out of
/// the compares' sign bits. The same operations in the same order as the scalar test (no FMA),
/// so the same marks bit for bit. Replaces copying every pair into six arrays and reading them
/// back (the gather was half of the prefilter's time).
///
/// # Safety
/// Needs SSE4.1 (`_mm_round_pd`).
#[cfg(all(target_arch = "x86_64", target_feature = "sse4.1"))]
#[target_feature(enable = "sse4.1")]
unsafe fn mark_pairs_sse41(
    c: &SyncedTest,
    recs: &[Record],
    batch: &[(u32, u32)],
    keep: &mut [bool],
    near: &mut [bool],
) {
    use std::arch::x86_64::*;
    debug_assert!(
        batch.len().is_multiple_of(2) && keep.len() == batch.len() && near.len() == batch.len()
    );
    // A record's first 48 bytes, position then velocity, as three aligned (f64, f64) lanes.
    const _: () =
        assert!(std::mem::offset_of!(Record, pos) == 0 && std::mem::offset_of!(Record, vel) == 24);
    #[inline(always)]
    unsafe fn lanes(r: &Record) -> [__m128d; 3] {
        let p = (r as *const Record).cast::<f64>();
        // SAFETY: `Record` is repr(C) and 64-byte aligned, pos at byte 0 and vel at 24 (the
        // assertion above): the loads at bytes 0, 16 and 32 are aligned and inside it.
        unsafe { [_mm_load_pd(p), _mm_load_pd(p.add(2)), _mm_load_pd(p.add(4))] }
    }
    let (l, il, hl) = (_mm_set1_pd(c.l), _mm_set1_pd(c.il), _mm_set1_pd(c.hl));
    let (one, zero) = (_mm_set1_pd(1.0), _mm_setzero_pd());
    let hl2 = _mm_set1_pd(c.hl * c.hl);
    let near_gap = _mm_set1_pd(c.near_gap);
    let outs = keep.chunks_exact_mut(2).zip(near.chunks_exact_mut(2));
    for (pair, (keep, near)) in batch.chunks_exact(2).zip(outs) {
        let (a0, b0, a1, b1) = (
            &recs[pair[0].0 as usize],
            &recs[pair[0].1 as usize],
            &recs[pair[1].0 as usize],
            &recs[pair[1].1 as usize],
        );
        // SAFETY: the loads read inside the records (see `lanes`); SSE4.1 is enabled.
        unsafe {
            let ([p0, q0, s0], [p0b, q0b, s0b]) = (lanes(a0), lanes(b0));
            let ([p1, q1, s1], [p1b, q1b, s1b]) = (lanes(a1), lanes(b1));
            // Pair k's (dx, dy), (dz, wx), (wy, wz).
            let (e0, f0, g0) = (
                _mm_sub_pd(p0, p0b),
                _mm_sub_pd(q0, q0b),
                _mm_sub_pd(s0, s0b),
            );
            let (e1, f1, g1) = (
                _mm_sub_pd(p1, p1b),
                _mm_sub_pd(q1, q1b),
                _mm_sub_pd(s1, s1b),
            );
            let image = |d: __m128d| {
                let k = _mm_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
                    _mm_mul_pd(d, il),
                );
                _mm_sub_pd(d, _mm_mul_pd(l, k))
            };
            let x = image(_mm_unpacklo_pd(e0, e1));
            let y = image(_mm_unpackhi_pd(e0, e1));
            let z = image(_mm_unpacklo_pd(f0, f1));
            let (wx, wy, wz) = (
                _mm_unpackhi_pd(f0, f1),
                _mm_unpacklo_pd(g0, g1),
                _mm_unpackhi_pd(g0, g1),
            );
            let dot = |a: [__m128d; 3], b: [__m128d; 3]| {
                _mm_add_pd(
                    _mm_add_pd(_mm_mul_pd(a[0], b[0]), _mm_mul_pd(a[1], b[1])),
                    _mm_mul_pd(a[2], b[2]),
                )
            };
            let b = dot([x, y, z], [wx, wy, wz]);
            let gap = _mm_sub_pd(dot([x, y, z], [x, y, z]), one);
            let w2 = dot([wx, wy, wz], [wx, wy, wz]);
            let disc = _mm_sub_pd(_mm_mul_pd(b, b), _mm_mul_pd(w2, gap));
            let q = _mm_add_pd(gap, _mm_mul_pd(hl, b));
            let within = _mm_or_pd(
                _mm_cmple_pd(q, zero),
                _mm_cmplt_pd(_mm_mul_pd(q, q), _mm_mul_pd(hl2, disc)),
            );
            let kept = _mm_and_pd(
                _mm_and_pd(_mm_cmplt_pd(b, zero), _mm_cmpge_pd(disc, zero)),
                within,
            );
            let k = _mm_movemask_pd(kept);
            let m = _mm_movemask_pd(_mm_cmple_pd(gap, near_gap));
            keep[0] = k & 1 != 0;
            keep[1] = k & 2 != 0;
            near[0] = m & 1 != 0;
            near[1] = m & 2 != 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Filter, SyncedTest};
    use crate::engine::kernel::record::Record;
    use crate::geometry::PeriodicBox;
    use crate::philox::{PhiloxRng, Stream};
    use rand::Rng;

    /// The synchronised prefilter's marks equal those of the plain lanes, pair for pair, for
    /// random pairs within 2.5 in each axis in a small box (some across its edge, so that the
    /// minimum image matters) and
    /// batches of every parity; and both kinds of mark occur and fail to.
    #[test]
    fn two_lane_marks_equal_the_plain_ones() {
        let bbox = PeriodicBox::new(12.0);
        let mut rng = PhiloxRng::new(3, Stream::Test);
        let mut u = |a: f64, b: f64| a + (b - a) * rng.random::<f64>();
        // Record 2k + 1 within 2.5 of record 2k in each axis, wrapped into the box.
        let mut recs = Vec::new();
        for _ in 0..2000 {
            let pos = [u(0.0, 12.0), u(0.0, 12.0), u(0.0, 12.0)];
            let near = bbox.wrap(pos.map(|x| x + u(-2.5, 2.5)));
            for p in [pos, near] {
                let vel = [u(-2.0, 2.0), u(-2.0, 2.0), u(-2.0, 2.0)];
                recs.push(Record::new(p, vel, 0.0, 0));
            }
        }
        let pairs: Vec<(u32, u32)> = (0..recs.len() as u32 / 2)
            .map(|k| (2 * k, 2 * k + 1))
            .collect();
        let (mut kept, mut near) = (0, 0);
        for len in [0, 1, 2, 3, 4, 5, 6, 7, 8, 511, 512, pairs.len()] {
            let batch = &pairs[..len];
            let mut filter = Filter::default();
            filter.mark(&bbox, &recs, batch, 0.7, 2.2);
            let (keep, is_near) = (filter.keep[..len].to_vec(), filter.near[..len].to_vec());
            filter.mark_lanes(&recs, batch, &SyncedTest::new(&bbox, 0.7, 2.2));
            assert_eq!(keep, filter.keep[..len], "keep, {len} pairs");
            assert_eq!(is_near, filter.near[..len], "near, {len} pairs");
            kept = keep.iter().filter(|&&k| k).count();
            near = is_near.iter().filter(|&&k| k).count();
        }
        assert!(kept > 100 && kept < pairs.len() / 2, "kept {kept}");
        assert!(near > 100 && near < pairs.len() / 2, "near {near}");
    }
}
