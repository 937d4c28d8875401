//! The half-shell sweep on several threads: planes split among them, bit for bit the
//! one-thread result.

use super::{Best, PairTests, Recs, Scratch, earlier, half_shell, sweep_planes};
use crate::engine::kernel::queue::NONE;
use crate::engine::kernel::record::Record;
use crate::engine::synchronised::columns::ColumnGrid;
use crate::geometry::PeriodicBox;

/// [`half_shell`] for a synchronised state on `scratches.len()` threads of `pool`: thread k
/// sweeps the planes `z_k..z_k+1` and writes the earliest events of their slots in place;
/// those of plane `z_k+1`, which belongs to the next thread, go to a private spill that is
/// merged at the end. With the order-free tie rule of `Best::offer` the result equals the
/// one-thread sweep's bit for bit. Falls back to one thread where the grid has too few planes.
/// `near`: collect the near pairs in each thread's `scratch.near` (all in the first scratch
/// when it falls back to one thread; the others are then left as they are).
#[allow(clippy::too_many_arguments)]
pub fn half_shell_parallel(
    grid: &ColumnGrid,
    bbox: PeriodicBox,
    recs: &mut [Record],
    near: bool,
    (now, end): (f64, f64),
    (best_t, best_p): (&mut [f64], &mut [u32]),
    scratches: &mut [Scratch],
    pool: &rayon::ThreadPool,
) -> u64 {
    let (d, threads) = (grid.dims, scratches.len());
    if d < 4 * threads || threads < 2 {
        return half_shell(
            grid,
            bbox,
            recs,
            None,
            true,
            near,
            (now, end),
            (best_t, best_p),
            &mut scratches[0],
        );
    }
    let recs: &[Record] = recs;
    let plane_start = |z: usize| grid.start[(z % d) * d] as usize;
    let bound = |k: usize| k * d / threads;
    // Split the arrays at the chunks' first slots.
    let mut own = Vec::with_capacity(threads);
    let (mut rest_t, mut rest_p) = (&mut *best_t, &mut *best_p);
    for k in 0..threads {
        let len = if k + 1 == threads {
            rest_t.len()
        } else {
            plane_start(bound(k + 1)) - plane_start(bound(k))
        };
        let (t, tail_t) = rest_t.split_at_mut(len);
        let (p, tail_p) = rest_p.split_at_mut(len);
        own.push((t, p));
        (rest_t, rest_p) = (tail_t, tail_p);
    }
    let tests: u64 = pool.install(|| {
        use rayon::prelude::*;
        own.into_par_iter()
            .zip(scratches.par_iter_mut())
            .enumerate()
            .map(|(k, ((own_t, own_p), scratch))| {
                let next = bound(k + 1) % d;
                let spill_lo = plane_start(next);
                let spill_len = grid.start[next * d + d] as usize - spill_lo;
                let mut spill_t = std::mem::take(&mut scratch.spill_t);
                let mut spill_p = std::mem::take(&mut scratch.spill_p);
                spill_t.clear();
                spill_t.resize(spill_len, f64::INFINITY);
                spill_p.clear();
                spill_p.resize(spill_len, NONE);
                let best = Best {
                    own_lo: plane_start(bound(k)),
                    own_t,
                    own_p,
                    spill_lo,
                    spill_t: &mut spill_t,
                    spill_p: &mut spill_p,
                };
                let tests = PairTests::new(
                    (bbox, grid.width),
                    (now, end),
                    true,
                    Recs::Shared(recs),
                    None,
                    best,
                );
                let count = sweep_planes(grid, bound(k)..bound(k + 1), scratch, tests, near);
                scratch.spill_t = spill_t;
                scratch.spill_p = spill_p;
                count
            })
            .sum()
    });
    // Fold the spills into the earliest events of the slots they cover.
    for (k, scratch) in scratches.iter().enumerate() {
        let lo = plane_start(bound(k + 1));
        for (i, (&t, &p)) in scratch.spill_t.iter().zip(&scratch.spill_p).enumerate() {
            if earlier(t, p, best_t[lo + i], best_p[lo + i]) {
                best_t[lo + i] = t;
                best_p[lo + i] = p;
            }
        }
    }
    tests
}
