//! The fill's counting sort (sequential, or on a pool's threads for large fills) and its
//! per-column insertion sort.

use super::SweptBox;
use super::boxes::for_each_column_of;
use super::entry::{ColumnEntry, Grid};
use crate::engine::columns::insertion_sort_by;
use crate::engine::disjoint::{DisjointWrites, chunk_offsets};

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

/// The fill's counting sort of the boxes' entries by (column, x-bucket), stable in slot order:
/// count, prefix-sum, then each entry placed from the last slot back at the end of its
/// (column, bucket), which leaves in `counts` each bucket's first entry. Returns the number of
/// entries. The arguments are those of [`scatter_parallel`].
pub(super) fn scatter_sequential(
    (boxes, spans, grid): (&[SweptBox], &[[i32; 4]], Grid),
    (dims, nb): (usize, usize),
    bucket: impl Fn(&SweptBox) -> usize,
    counts: &mut Vec<u32>,
    entries: &mut Vec<ColumnEntry>,
) -> u32 {
    counts.clear();
    counts.resize(dims * dims * nb, 0);
    for (b, &span) in boxes.iter().zip(spans) {
        let k = bucket(b);
        for_each_column_of(dims, span, |c, _| counts[c * nb + k] += 1);
    }
    let mut sum = 0;
    for x in counts.iter_mut() {
        sum += *x;
        *x = sum;
    }
    entries.resize(sum as usize, ColumnEntry::default());
    for (s, b) in boxes.iter().enumerate().rev() {
        let (entry, k) = (grid.entry(s, b), bucket(b));
        for_each_column_of(dims, spans[s], |c, flags| {
            let at = &mut counts[c * nb + k];
            *at -= 1;
            entries[*at as usize] = entry.at(flags);
        });
    }
    sum
}

/// The fill's counting sort of the boxes' entries by (column, x-bucket) on the threads of
/// `pool`, the same result as the sequential one: the slots cut into one chunk per thread,
/// each chunk counted on its own, and each chunk's entries placed, in slot order, after the
/// earlier chunks' in every (column, bucket). Leaves in `counts` each bucket's first entry
/// (as the sequential scatter does) and returns the number of entries.
///
/// `boxes`: the boxes, their column spans and the grid of the entries; `(dims, nb)`: columns a
/// side, buckets per column; `bucket`: a box's bucket in its columns.
pub(super) fn scatter_parallel(
    (boxes, spans, grid): (&[SweptBox], &[[i32; 4]], Grid),
    (dims, nb): (usize, usize),
    bucket: impl Fn(&SweptBox) -> usize + Sync,
    (counts, chunk_counts): (&mut Vec<u32>, &mut Vec<Vec<u32>>),
    entries: &mut Vec<ColumnEntry>,
    pool: &rayon::ThreadPool,
) -> u32 {
    use rayon::prelude::*;
    let keys = dims * dims * nb;
    let chunk = boxes.len().div_ceil(pool.current_num_threads()).max(1);
    let chunks = boxes.len().div_ceil(chunk);
    chunk_counts.resize_with(chunks, Vec::new);
    let count = |(k, own): (usize, &mut Vec<u32>)| {
        own.clear();
        own.resize(keys, 0);
        let range = k * chunk..((k + 1) * chunk).min(boxes.len());
        for (b, &span) in boxes[range.clone()].iter().zip(&spans[range]) {
            let x = bucket(b);
            for_each_column_of(dims, span, |c, _| own[c * nb + x] += 1);
        }
    };
    pool.install(|| chunk_counts.par_iter_mut().enumerate().for_each(count));
    counts.clear();
    counts.resize(keys, 0);
    let sum = chunk_offsets(chunk_counts, counts);
    entries.resize(sum as usize, ColumnEntry::default());
    let out = DisjointWrites::new(entries);
    let scatter = |(k, next): (usize, &mut Vec<u32>)| {
        let first = k * chunk;
        let range = first..((k + 1) * chunk).min(boxes.len());
        for (i, b) in boxes[range].iter().enumerate() {
            let s = first + i;
            let (entry, x) = (grid.entry(s, b), bucket(b));
            for_each_column_of(dims, spans[s], |c, flags| {
                let at = &mut next[c * nb + x];
                // SAFETY: the chunks' counters hand out disjoint positions: each key's range
                // split among the chunks by their counts.
                unsafe { out.write(*at as usize, entry.at(flags)) };
                *at += 1;
            });
        }
    };
    pool.install(|| chunk_counts.par_iter_mut().enumerate().for_each(scatter));
    sum
}
