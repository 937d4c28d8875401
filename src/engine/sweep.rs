//! The half-shell sweep: every slot's earliest collision before the substep's end, each
//! unordered candidate pair tested once.
//!
//! Two passes per column, so that the pair tests run in a long loop without data-dependent
//! branches (a window holds ~0.5 slots on average, and a loop over it would mispredict its exit
//! every time): first the candidate pairs are listed, as slot ranges found in the x-bin tables
//! (`ColumnGrid::plane_bin_table`) and copied 4 at a time; then they are tested. A slot's
//! candidates are those after it in its own column within the window, and the windows of the 4
//! forward columns (`ColumnGrid::forward_columns`).

use super::columns::{BINS_PER_WIDTH, ColumnGrid};
use super::predict::{pair_time, pair_time_synchronised};
use crate::geometry::{PeriodicBox, Vec3};
use crate::state::State;

/// Pairs listed before they are tested (a few kB: stays in L1).
const BATCH: usize = 512;
/// Ranges up to this long are copied without a loop (a window holds ~0.5 slots; measured
/// at N = 5e5: 2 is 6% faster than 4, and 1 no faster than 2).
const UNROLL: usize = 2;
/// Room past a batch for one slot's unrolled copies (at most 9 ranges).
const SLACK: usize = 10 * UNROLL;

/// Reusable buffers of the sweep.
#[derive(Debug, Default)]
pub struct Scratch {
    /// Bin tables of planes 0, z and z + 1.
    plane0: Vec<u32>,
    here: Vec<u32>,
    next: Vec<u32>,
    pairs: Vec<(u32, u32)>,
    filter: Filter,
}

/// Structure-of-arrays copies of one batch's relative positions and velocities, for the
/// vectorised prefilter of the synchronised pair tests.
#[derive(Debug, Default)]
struct Filter {
    d: [Vec<f64>; 3],
    w: [Vec<f64>; 3],
    keep: Vec<bool>,
}

impl Filter {
    /// Mark the pairs of `batch` that may touch before `now + horizon`: the very arithmetic of
    /// `contact_time_before` (after the same minimum image) with a horizon larger than any the
    /// exact test uses, so it never drops a pair the exact test would keep. Rounding aside,
    /// the test `q <= 0 or q^2 < h^2 disc` only gets weaker as h grows (b < 0). Written as
    /// plain loops over arrays so that the compiler vectorises them.
    fn mark(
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

/// The sweep's view of the slots: each test updates both slots' earliest event.
struct PairTests<'a> {
    bbox: PeriodicBox,
    now: f64,
    pos: &'a [Vec3],
    vel: &'a [Vec3],
    t_loc: &'a [f64],
    best_t: &'a mut [f64],
    best_p: &'a mut [u32],
    /// Pairs tested (the prefilter's count as tests).
    tests: u64,
}

impl PairTests<'_> {
    #[inline(always)]
    fn test<const SYNCED: bool>(&mut self, a: usize, b: usize) {
        let horizon = self.best_t[a].max(self.best_t[b]);
        let (p, v, t) = (self.pos, self.vel, self.t_loc);
        let hit = if SYNCED {
            pair_time_synchronised(&self.bbox, p[a], v[a], p[b], v[b], self.now, horizon)
        } else {
            pair_time(
                &self.bbox, p[a], v[a], t[a], p[b], v[b], t[b], self.now, horizon,
            )
        };
        if let Some(tc) = hit {
            if tc < self.best_t[a] {
                self.best_t[a] = tc;
                self.best_p[a] = b as u32;
            }
            if tc < self.best_t[b] {
                self.best_t[b] = tc;
                self.best_p[b] = a as u32;
            }
        }
    }
}

/// The listed pairs of one batch.
struct PairList<'a> {
    items: &'a mut Vec<(u32, u32)>,
    len: usize,
}

impl PairList<'_> {
    /// Append (a, b) for b in lo..hi.
    #[inline(always)]
    fn push_range(&mut self, a: usize, lo: usize, hi: usize) {
        let count = hi - lo;
        if count <= UNROLL {
            // Copy UNROLL pairs whatever the count and keep `count` of them: no branch on it.
            for k in 0..UNROLL {
                self.items[self.len + k] = (a as u32, (lo + k) as u32);
            }
            self.len += count;
        } else {
            // Keep the room the unrolled copies of this slot's other ranges need.
            let need = self.len + count + SLACK;
            if need > self.items.len() {
                self.items.resize(need, (0, 0));
            }
            for (k, b) in (lo..hi).enumerate() {
                self.items[self.len + k] = (a as u32, b as u32);
            }
            self.len += count;
        }
    }
}

/// Fold into `best_t`/`best_p` the earliest collision of every slot with a candidate before
/// the horizon already there (at most `end`); returns the number of pair tests. `t_loc`: the
/// slots' local times, or `None` when every slot is at `now` (the first substep of a step), so
/// that the cheaper synchronised pair time applies.
pub fn half_shell(
    grid: &ColumnGrid,
    state: &State,
    t_loc: Option<&[f64]>,
    (now, end): (f64, f64),
    (best_t, best_p): (&mut [f64], &mut [u32]),
    scratch: &mut Scratch,
) -> u64 {
    let mut tests = PairTests {
        bbox: state.bbox,
        now,
        pos: &state.pos,
        vel: &state.vel,
        t_loc: t_loc.unwrap_or(&[]),
        best_t,
        best_p,
        tests: 0,
    };
    if t_loc.is_none() {
        let mut filter = std::mem::take(&mut scratch.filter);
        list_pairs(grid, scratch, |batch| {
            filter.mark(&state.bbox, &state.pos, &state.vel, batch, end - now);
            tests.tests += batch.len() as u64;
            for (&(a, b), &keep) in batch.iter().zip(&filter.keep) {
                if keep {
                    tests.test::<true>(a as usize, b as usize);
                }
            }
        });
        scratch.filter = filter;
    } else {
        list_pairs(grid, scratch, |batch| {
            tests.tests += batch.len() as u64;
            for &(a, b) in batch {
                tests.test::<false>(a as usize, b as usize);
            }
        });
    }
    tests.tests
}

/// Every unordered pair of slots whose anchors may be within `reach` (the column width), each
/// once, handed to `sink` in batches.
pub fn list_pairs(grid: &ColumnGrid, scratch: &mut Scratch, mut sink: impl FnMut(&[(u32, u32)])) {
    let d = grid.dims;
    let n = grid.key.len();
    if d == 1 {
        let mut batch = Vec::with_capacity(n);
        for a in 0..n as u32 {
            batch.clear();
            batch.extend((a + 1..n as u32).map(|b| (a, b)));
            sink(&batch);
        }
        return;
    }
    let Scratch {
        plane0,
        here,
        next,
        pairs,
        ..
    } = scratch;
    if pairs.len() < BATCH + SLACK {
        pairs.resize(BATCH + SLACK, (0, 0));
    }
    let mut list = PairList {
        items: pairs,
        len: 0,
    };
    let (nb, w) = (grid.bins(), BINS_PER_WIDTH);
    let stride = nb + 1;
    grid.plane_bin_table(0, plane0);
    here.clone_from(plane0);
    for z in 0..d {
        let zp = if z + 1 == d { 0 } else { z + 1 };
        if zp == 0 {
            next.clone_from(plane0);
        } else {
            grid.plane_bin_table(zp, next);
        }
        for y in 0..d {
            let (s, e) = grid.range(z * d + y);
            if s == e {
                continue;
            }
            let own = &here[y * stride..(y + 1) * stride];
            // Forward columns (see ColumnGrid::forward_columns): (y+1, z), then plane z + 1.
            let f = grid.forward_columns(y, z);
            let tables = [
                &here[(f[0] % d) * stride..][..stride],
                &next[(f[1] % d) * stride..][..stride],
                &next[(f[2] % d) * stride..][..stride],
                &next[(f[3] % d) * stride..][..stride],
            ];
            for a in s..e {
                let ix = grid.bin_of(grid.key[a]);
                // Own column: the slots after a up to bin ix + w, then past L from the start.
                if ix + w < nb {
                    list.push_range(a, a + 1, own[ix + w + 1] as usize);
                } else {
                    list.push_range(a, a + 1, e);
                    list.push_range(a, s, own[ix + w + 1 - nb] as usize);
                }
                // Forward columns: bins ix - w ..= ix + w, periodic.
                for t in tables {
                    if ix >= w && ix + w < nb {
                        list.push_range(a, t[ix - w] as usize, t[ix + w + 1] as usize);
                    } else if ix < w {
                        list.push_range(a, t[0] as usize, t[ix + w + 1] as usize);
                        list.push_range(a, t[ix + nb - w] as usize, t[nb] as usize);
                    } else {
                        list.push_range(a, t[ix - w] as usize, t[nb] as usize);
                        list.push_range(a, t[0] as usize, t[ix + w + 1 - nb] as usize);
                    }
                }
                if list.len >= BATCH {
                    sink(&list.items[..list.len]);
                    list.len = 0;
                }
            }
        }
        std::mem::swap(here, next);
    }
    sink(&list.items[..list.len]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{PeriodicBox, norm2, sub};
    use crate::philox::{PhiloxRng, Stream};
    use rand::Rng;
    use std::collections::HashSet;

    /// Every pair within reach is listed, none twice, none with itself; and every slot's
    /// `for_each_candidate` window holds every slot within reach of it.
    #[test]
    fn pairs_within_reach_are_listed_once() {
        for (length, n, skin) in [(23.4, 256, 0.6), (17.0, 400, 0.3), (40.0, 3000, 1.0)] {
            let bbox = PeriodicBox::new(length);
            let mut rng = PhiloxRng::new(n as u64, Stream::Test);
            let anchors: Vec<Vec3> = (0..n)
                .map(|_| std::array::from_fn(|_| rng.random::<f64>() * length))
                .collect();
            let (dims, _) = ColumnGrid::layout(&bbox, skin);
            assert!(dims >= 4);
            let mut grid = ColumnGrid::default();
            let mut order = Vec::new();
            grid.rebuild(&bbox, dims, &anchors, &mut order);
            let at = |s: usize| anchors[order[s] as usize];
            let mut listed = HashSet::new();
            list_pairs(&grid, &mut Scratch::default(), |batch| {
                for &(a, b) in batch {
                    assert_ne!(a, b);
                    assert!(listed.insert((a.min(b), a.max(b))), "pair {a}, {b} twice");
                }
            });
            let reach2 = grid.width * grid.width;
            let mut within = 0;
            for a in 0..n {
                let mut window = HashSet::new();
                grid.for_each_candidate(grid.col_of[a], grid.key[a], |b| {
                    window.insert(b as usize);
                });
                for b in a + 1..n {
                    if norm2(bbox.min_image(sub(at(a), at(b)))) <= reach2 {
                        within += 1;
                        assert!(listed.contains(&(a as u32, b as u32)), "{a}, {b} missed");
                        assert!(window.contains(&b), "{b} not in the window of {a}");
                    }
                }
            }
            assert!(
                within > n / 4,
                "too few pairs within reach to test anything"
            );
        }
    }
}
