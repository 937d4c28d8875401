//! The fill's counting sort (sequential, or on a pool's threads for large fills) and its
//! per-column insertion sort.

use super::boxes::for_each_column_of;
use super::entry::{ColumnEntry, Grid};
use crate::engine::kernel::disjoint::{DisjointWrites, chunk_offsets};
use crate::engine::kernel::sort::insertion_sort_by;

/// Buckets of the fill's counting sort per query-table bin.
pub(super) const BUCKETS_PER_BIN: usize = 2;

/// Sort the entries of every column (`start[c]..start[c + 1]`) by lower x, stable (an
/// insertion sort: after the counting sort by bucket the entries are nearly in place), and
/// set each column's largest x extent in `ext_max`; on the threads of `pool` if given (chunks
/// of columns; the same result).
pub(super) fn sort_columns(
    entries: &mut [ColumnEntry],
    start: &[u32],
    ext_max: &mut [u16],
    pool: Option<&rayon::ThreadPool>,
) {
    let nc = start.len() - 1;
    let sort = |part: &mut [ColumnEntry], c0: usize, ext_max: &mut [u16]| {
        let base = start[c0] as usize;
        for (k, m) in ext_max.iter_mut().enumerate() {
            let (s, e) = (
                start[c0 + k] as usize - base,
                start[c0 + k + 1] as usize - base,
            );
            let column = &mut part[s..e];
            insertion_sort_by(column, |a, b| a.lo[0] > b.lo[0]);
            *m = column.iter().fold(0, |m, e| m.max(e.ext[0]));
        }
    };
    let Some(pool) = pool else {
        return sort(entries, 0, ext_max);
    };
    let chunks = (8 * pool.current_num_threads()).min(nc.max(1));
    let mut parts = Vec::with_capacity(chunks);
    let (mut rest, mut rest_ext) = (entries, ext_max);
    for k in 1..=chunks {
        let (c0, c1) = ((k - 1) * nc / chunks, k * nc / chunks);
        let (part, tail) = rest.split_at_mut((start[c1] - start[c0]) as usize);
        let (ext, ext_tail) = rest_ext.split_at_mut(c1 - c0);
        parts.push((c0, part, ext));
        (rest, rest_ext) = (tail, ext_tail);
    }
    pool.install(|| {
        use rayon::prelude::*;
        parts
            .into_par_iter()
            .for_each(|(c0, part, ext)| sort(part, c0, ext));
    });
}

/// A box as the fill places it: its entry without column flags, and its column span
/// ([`Grid::span`]); 32 bytes, written once and read once per fill.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Placed {
    pub entry: ColumnEntry,
    pub span: [i32; 4],
}

/// How the fill cuts the box: the entries' grid (and its columns), columns a side and
/// x-buckets per column (a power of two: a bucket is the top bits of an x grid step, shifted
/// right by `shift`).
#[derive(Clone, Copy, Debug)]
pub(super) struct FillGeometry {
    pub grid: Grid,
    pub dims: usize,
    pub buckets: usize,
    pub shift: u32,
}

impl FillGeometry {
    /// An entry placed.
    #[inline(always)]
    fn place(&self, entry: ColumnEntry) -> Placed {
        Placed {
            entry,
            span: self.grid.span(&entry),
        }
    }

    /// The counting sort's key of a placed box in column c.
    #[inline(always)]
    fn key(&self, c: usize, p: &Placed) -> usize {
        c * self.buckets + (p.entry.lo[0] >> self.shift) as usize
    }
}

/// The fill's counting sort of the boxes' entries by (column, x-bucket), stable in slot order,
/// in two passes: each slot's entry (`entry_of(s)`) placed and its keys counted in one pass
/// over the slots, then after the prefix sum each entry put from the last slot back at the end
/// of its (column, bucket), which leaves in `counts` each bucket's first entry. Returns the
/// number of entries. (One pass reads the records and writes 32 bytes a slot, the other reads
/// those: at N = 1e5 about half the bytes that boxes, spans, counts and scatter in four passes
/// streamed.)
pub(super) fn scatter_sequential(
    (n, entry_of): (usize, impl Fn(usize) -> ColumnEntry),
    geo: FillGeometry,
    placed: &mut Vec<Placed>,
    counts: &mut Vec<u32>,
    entries: &mut Vec<ColumnEntry>,
) -> u32 {
    counts.clear();
    counts.resize(geo.dims * geo.dims * geo.buckets, 0);
    placed.clear();
    placed.extend((0..n).map(|s| {
        let p = geo.place(entry_of(s));
        for_each_column_of(geo.dims, p.span, |c, _| counts[geo.key(c, &p)] += 1);
        p
    }));
    let mut sum = 0;
    for x in counts.iter_mut() {
        sum += *x;
        *x = sum;
    }
    entries.resize(sum as usize, ColumnEntry::default());
    for p in placed.iter().rev() {
        for_each_column_of(geo.dims, p.span, |c, flags| {
            let at = &mut counts[geo.key(c, p)];
            *at -= 1;
            entries[*at as usize] = p.entry.at(flags);
        });
    }
    sum
}

/// The fill's counting sort of the boxes' entries by (column, x-bucket) on the threads of
/// `pool`, the same result as the sequential one: the boxes placed in parallel, the slots cut
/// into one chunk per thread, each chunk counted on its own, and each chunk's entries placed,
/// in slot order, after the earlier chunks' in every (column, bucket). Leaves in `counts`
/// each bucket's first entry (as the sequential scatter does) and returns the number of
/// entries. The arguments are those of [`scatter_sequential`], and the per-thread counts.
pub(super) fn scatter_parallel(
    (n, entry_of): (usize, impl Fn(usize) -> ColumnEntry + Sync),
    geo: FillGeometry,
    placed: &mut Vec<Placed>,
    (counts, chunk_counts): (&mut Vec<u32>, &mut Vec<Vec<u32>>),
    entries: &mut Vec<ColumnEntry>,
    pool: &rayon::ThreadPool,
) -> u32 {
    use rayon::prelude::*;
    let keys = geo.dims * geo.dims * geo.buckets;
    placed.clear();
    pool.install(|| placed.par_extend((0..n).into_par_iter().map(|s| geo.place(entry_of(s)))));
    let placed = &placed[..];
    let chunk = n.div_ceil(pool.current_num_threads()).max(1);
    let chunks = n.div_ceil(chunk);
    chunk_counts.resize_with(chunks, Vec::new);
    let count = |(k, own): (usize, &mut Vec<u32>)| {
        own.clear();
        own.resize(keys, 0);
        for p in &placed[k * chunk..((k + 1) * chunk).min(n)] {
            for_each_column_of(geo.dims, p.span, |c, _| own[geo.key(c, p)] += 1);
        }
    };
    pool.install(|| chunk_counts.par_iter_mut().enumerate().for_each(count));
    counts.clear();
    counts.resize(keys, 0);
    let sum = chunk_offsets(chunk_counts, counts);
    entries.resize(sum as usize, ColumnEntry::default());
    let out = DisjointWrites::new(entries);
    let scatter = |(k, next): (usize, &mut Vec<u32>)| {
        for p in &placed[k * chunk..((k + 1) * chunk).min(n)] {
            for_each_column_of(geo.dims, p.span, |c, flags| {
                let at = &mut next[geo.key(c, p)];
                // SAFETY: the chunks' counters hand out disjoint positions: each key's range
                // split among the chunks by their counts.
                unsafe { out.write(*at as usize, p.entry.at(flags)) };
                *at += 1;
            });
        }
    };
    pool.install(|| chunk_counts.par_iter_mut().enumerate().for_each(scatter));
    sum
}
