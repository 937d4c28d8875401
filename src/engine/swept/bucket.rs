//! The fill's per-column sort: a bucket pass that also yields the query table.

use super::boxes::{ColumnEntry, QUERY_BINS};
use crate::engine::columns::insertion_sort_by_key;

/// Buckets of the fill's sort per query-table bin.
pub(super) const BUCKETS_PER_BIN: usize = 2;

/// Stable sort of one column's entries `src` by lower x (in `[0, L)`; `scale` = buckets per
/// unit length) into `dst`: a counting pass over `QUERY_BINS * BUCKETS_PER_BIN` buckets (~1
/// entry each at the default layout), a scatter, and an insertion sort that finds the
/// entries nearly in place. Fills the column's query-table row from the bucket counts and
/// returns its largest x extent.
pub(super) fn bucket_sort(
    src: &[ColumnEntry],
    dst: &mut [ColumnEntry],
    scale: f64,
    counts: &mut Vec<u32>,
    table: &mut [u32],
) -> f32 {
    let nb = QUERY_BINS * BUCKETS_PER_BIN;
    let bucket = |e: &ColumnEntry| ((e.lo_x * scale) as usize).min(nb - 1);
    counts.clear();
    counts.resize(nb + 1, 0);
    let mut ext_max = 0.0f32;
    for e in src {
        counts[bucket(e) + 1] += 1;
        ext_max = ext_max.max(e.ext_x);
    }
    for k in 1..=nb {
        counts[k] += counts[k - 1];
    }
    for (k, t) in table.iter_mut().enumerate() {
        *t = counts[k * BUCKETS_PER_BIN];
    }
    for e in src {
        let k = &mut counts[bucket(e)];
        dst[*k as usize] = *e;
        *k += 1;
    }
    insertion_sort_by_key(dst, |e| e.lo_x);
    ext_max
}
