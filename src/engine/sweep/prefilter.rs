//! The vectorised prefilters of the pair tests: cheap, conservative tests over a whole batch,
//! after which the exact test runs only on the few pairs kept.

use crate::engine::record::Record;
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
    /// `near` the pairs whose separation is at most `reach`. Written as plain loops over arrays
    /// so that the compiler vectorises them.
    pub fn mark(
        &mut self,
        bbox: &PeriodicBox,
        recs: &[Record],
        batch: &[(u32, u32)],
        horizon: f64,
        reach: f64,
    ) {
        let n = batch.len();
        self.gather(recs, batch, |r| r.pos);
        let (l, il) = (bbox.length, 1.0 / bbox.length);
        let hl = horizon * (1.0 + 1e-6);
        let near_gap = reach * reach - 1.0;
        let ([dx, dy, dz], [wx, wy, wz], keep, near) = self.lanes(n);
        for k in 0..n {
            let [x, y, z] = [dx[k], dy[k], dz[k]].map(|d| d - l * (d * il).round_ties_even());
            let b = x * wx[k] + y * wy[k] + z * wz[k];
            let gap = x * x + y * y + z * z - 1.0;
            let disc = b * b - (wx[k] * wx[k] + wy[k] * wy[k] + wz[k] * wz[k]) * gap;
            let q = gap + hl * b;
            keep[k] = (b < 0.0) & (disc >= 0.0) & ((q <= 0.0) | (q * q < hl * hl * disc));
            near[k] = gap <= near_gap;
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
