//! The vectorised prefilter of the synchronised pair tests.

use crate::geometry::{PeriodicBox, Vec3};

/// Structure-of-arrays copies of one batch's relative positions and velocities, for the
/// vectorised prefilter of the synchronised pair tests.
#[derive(Debug, Default)]
pub struct Filter {
    d: [Vec<f64>; 3],
    w: [Vec<f64>; 3],
    pub keep: Vec<bool>,
}

impl Filter {
    /// Mark the pairs of `batch` that may touch before `now + horizon`: the very arithmetic of
    /// `contact_time_before` (after the same minimum image) with a horizon larger than any the
    /// exact test uses, so it never drops a pair the exact test would keep. Rounding aside,
    /// the test `q <= 0 or q^2 < h^2 disc` only gets weaker as h grows (b < 0). Written as
    /// plain loops over arrays so that the compiler vectorises them.
    pub fn mark(
        &mut self,
        bbox: &PeriodicBox,
        pos: &[Vec3],
        vel: &[Vec3],
        batch: &[(u32, u32)],
        horizon: f64,
    ) {
        let n = batch.len();
        for v in self.d.iter_mut().chain(self.w.iter_mut()) {
            v.resize(n, 0.0);
        }
        self.keep.resize(n, false);
        for (k, &(a, b)) in batch.iter().enumerate() {
            let (pa, pb, va, vb) = (
                pos[a as usize],
                pos[b as usize],
                vel[a as usize],
                vel[b as usize],
            );
            for c in 0..3 {
                self.d[c][k] = pa[c] - pb[c];
                self.w[c][k] = va[c] - vb[c];
            }
        }
        let (l, il) = (bbox.length, 1.0 / bbox.length);
        let hl = horizon * (1.0 + 1e-6);
        // Slices of exactly n elements: no bounds checks in the loop, so it vectorises.
        let [dx, dy, dz] = [&self.d[0][..n], &self.d[1][..n], &self.d[2][..n]];
        let [wx, wy, wz] = [&self.w[0][..n], &self.w[1][..n], &self.w[2][..n]];
        let keep = &mut self.keep[..n];
        for k in 0..n {
            let x = dx[k] - l * (dx[k] * il).round_ties_even();
            let y = dy[k] - l * (dy[k] * il).round_ties_even();
            let z = dz[k] - l * (dz[k] * il).round_ties_even();
            let b = x * wx[k] + y * wy[k] + z * wz[k];
            let gap = x * x + y * y + z * z - 1.0;
            let disc = b * b - (wx[k] * wx[k] + wy[k] * wy[k] + wz[k] * wz[k]) * gap;
            let q = gap + hl * b;
            keep[k] = (b < 0.0) & (disc >= 0.0) & ((q <= 0.0) | (q * q < hl * hl * disc));
        }
    }
}
