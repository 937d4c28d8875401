//! The column grid's rebuild on a pool's threads: the counting sort by column and the cut of
//! the sorted entries for the per-column sorts (see [`ColumnGrid::rebuild`]).

use super::{Anchors, ColumnGrid, Entry, SHIFTED};
use crate::engine::kernel::disjoint::{DisjointWrites, chunk_offsets};
use crate::geometry::PeriodicBox;

impl ColumnGrid {
    /// [`Self::bin_by_column`] on the threads of `pool`, the same result: the slots cut into
    /// one chunk per thread, each chunk counted per column, and each chunk's slots placed, in
    /// order, after those of the earlier chunks in their column.
    pub(super) fn bin_by_column_parallel(
        &mut self,
        bbox: &PeriodicBox,
        anchors: Anchors<'_>,
        cols: &mut Vec<u32>,
        pool: &rayon::ThreadPool,
    ) {
        use rayon::prelude::*;
        let nc = self.dims * self.dims;
        let n = anchors.at.len();
        let chunk = n.div_ceil(pool.current_num_threads());
        cols.resize(n, 0);
        let this = &*self;
        // Each chunk's counts are its own allocation, zeroed by the thread that counts into
        // them: reusing arrays kept between rebuilds measured 4 ns per slot slower at N = 5e5.
        let mut counts: Vec<Vec<u32>> = pool.install(|| {
            (cols.par_chunks_mut(chunk).enumerate())
                .map(|(k, cs)| {
                    let mut count = vec![0u32; nc];
                    this.bin_columns(bbox, anchors, k * chunk, cs, &mut count);
                    count
                })
                .collect()
        });
        self.start.clear();
        self.start.resize(nc + 1, 0);
        self.start[nc] = chunk_offsets(&mut counts, &mut self.start[..nc]);
        let out = DisjointWrites::new(&mut self.sorted);
        pool.install(|| {
            (cols.par_chunks(chunk).zip(counts.par_iter_mut()))
                .enumerate()
                .for_each(|(k, (cs, next))| {
                    let first = k * chunk;
                    let lo = anchors
                        .shifted
                        .partition_point(|(m, _)| (*m as usize) < first);
                    let mut shifted = anchors.shifted[lo..].iter();
                    for (i, &c) in cs.iter().enumerate() {
                        let at = &mut next[(c & !SHIFTED) as usize];
                        let slot = first + i;
                        let x = if c & SHIFTED != 0 {
                            let &(_, v) = shifted.next().expect("a shifted slot is listed");
                            anchors.shifted_anchor(slot, v)[0]
                        } else {
                            anchors.at[slot][0]
                        };
                        let entry = Entry {
                            key: bbox.wrap_coord(x),
                            slot: slot as u32,
                            col: c,
                        };
                        // SAFETY: the positions handed out by the chunks' counters are
                        // disjoint (each column's range split among the chunks by their
                        // counts) and below n.
                        unsafe { out.write(*at as usize, entry) };
                        *at += 1;
                    }
                });
        });
    }
}

/// `sorted` cut at column boundaries into about 4 parts per thread of `pool`: (columns,
/// their entries).
pub(super) fn split_by_columns<'a>(
    sorted: &'a mut [Entry],
    start: &[u32],
    pool: &rayon::ThreadPool,
) -> Vec<(std::ops::Range<usize>, &'a mut [Entry])> {
    let nc = start.len() - 1;
    let parts = (4 * pool.current_num_threads()).min(nc.max(1));
    let mut out = Vec::with_capacity(parts);
    let mut rest = sorted;
    for k in 1..=parts {
        let (c0, c1) = ((k - 1) * nc / parts, k * nc / parts);
        let (part, tail) = rest.split_at_mut((start[c1] - start[c0]) as usize);
        out.push((c0..c1, part));
        rest = tail;
    }
    out
}
