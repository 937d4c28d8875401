//! The fill's per-column insertion sort, on a pool's threads for large fills.

use super::entry::ColumnEntry;
use crate::engine::columns::insertion_sort_by_key;

/// Buckets of the fill's counting sort per query-table bin.
pub(super) const BUCKETS_PER_BIN: usize = 2;

/// Sort the entries of every column (`start[c]..start[c + 1]`) by lower x, stable (an
/// insertion sort: after the counting sort by bucket the entries are nearly in place), and
/// set each column's largest x extent in `ext_max`; on the threads of `pool` if given (chunks
/// of columns; the same result).
pub(super) fn sort_columns(
    entries: &mut [ColumnEntry],
    start: &[u32],
    ext_max: &mut [f32],
    pool: Option<&rayon::ThreadPool>,
) {
    let nc = start.len() - 1;
    let sort = |part: &mut [ColumnEntry], c0: usize, ext_max: &mut [f32]| {
        let base = start[c0] as usize;
        for (k, m) in ext_max.iter_mut().enumerate() {
            let (s, e) = (
                start[c0 + k] as usize - base,
                start[c0 + k + 1] as usize - base,
            );
            let column = &mut part[s..e];
            insertion_sort_by_key(column, |e| e.lo_x);
            *m = column.iter().fold(0.0f32, |m, e| m.max(e.ext_x));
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
