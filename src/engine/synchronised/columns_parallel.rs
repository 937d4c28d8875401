//! The column grid's rebuild on a pool's threads: the counting sort by column and the cut of
//! its outputs at column boundaries for the per-column pass (see [`ColumnGrid::rebuild`]).

use super::{Anchors, ColumnGrid, ColumnOuts, SHIFTED, entry};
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
        order: &mut [u32],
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
        let (keys, slots) = (
            DisjointWrites::new(&mut self.key),
            DisjointWrites::new(order),
        );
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
                        let (key, slot) = entry(bbox, anchors, first + i, c, &mut shifted);
                        // SAFETY: the positions handed out by the chunks' counters are
                        // disjoint (each column's range split among the chunks by their
                        // counts) and below n.
                        unsafe {
                            keys.write(*at as usize, key);
                            slots.write(*at as usize, slot);
                        }
                        *at += 1;
                    }
                });
        });
    }
}

impl<'a> ColumnOuts<'a> {
    /// The outputs cut at column boundaries into about 4 parts per thread of `pool`:
    /// (columns, their slots' outputs).
    pub(super) fn split_by_columns(
        self,
        start: &[u32],
        pool: &rayon::ThreadPool,
    ) -> Vec<(std::ops::Range<usize>, ColumnOuts<'a>)> {
        let nc = start.len() - 1;
        let parts = (4 * pool.current_num_threads()).min(nc.max(1));
        let mut out = Vec::with_capacity(parts);
        let mut rest = self;
        for k in 1..=parts {
            let (c0, c1) = ((k - 1) * nc / parts, k * nc / parts);
            let m = (start[c1] - start[c0]) as usize;
            let (key, key_rest) = rest.key.split_at_mut(m);
            let (order, order_rest) = rest.order.split_at_mut(m);
            let (col_of, col_rest) = rest.col_of.split_at_mut(m);
            let (bin, bin_rest) = rest.bin.split_at_mut(m);
            let (shifted, shifted_rest) = rest.shifted.split_at_mut(m);
            out.push((
                c0..c1,
                ColumnOuts {
                    key,
                    order,
                    col_of,
                    bin,
                    shifted,
                },
            ));
            rest = ColumnOuts {
                key: key_rest,
                order: order_rest,
                col_of: col_rest,
                bin: bin_rest,
                shifted: shifted_rest,
            };
        }
        out
    }
}
