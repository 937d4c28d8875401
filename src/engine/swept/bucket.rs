//! The fill's per-column sort: a bucket pass that also yields the query table.

use super::boxes::QUERY_BINS;
use super::entry::ColumnEntry;
use crate::engine::columns::insertion_sort_by_key;

/// The sorted side of the columns: `start[c]..start[c + 1]` the entries of column c (in
/// `entries`), its query-table row (`QUERY_BINS + 1` offsets in `bins`) and its largest x
/// extent.
pub(super) struct Columns<'a> {
    pub start: &'a [u32],
    pub entries: &'a mut [ColumnEntry],
    pub bins: &'a mut [u32],
    pub ext_max: &'a mut [f32],
}

impl<'a> Columns<'a> {
    /// Split at column `c` (relative to this part's first column `c0`): the columns before
    /// it and from it.
    fn split_at(self, c0: usize, c: usize) -> (Self, Self) {
        let base = self.start[c0] as usize;
        let (e0, e1) = self.entries.split_at_mut(self.start[c] as usize - base);
        let (b0, b1) = self.bins.split_at_mut((c - c0) * (QUERY_BINS + 1));
        let (x0, x1) = self.ext_max.split_at_mut(c - c0);
        (
            Self {
                start: self.start,
                entries: e0,
                bins: b0,
                ext_max: x0,
            },
            Self {
                start: self.start,
                entries: e1,
                bins: b1,
                ext_max: x1,
            },
        )
    }

    /// Bucket-sort columns `c0..c0 + ext_max.len()` from `unsorted` (laid out as `entries`).
    fn sort(self, c0: usize, unsorted: &[ColumnEntry], scale: f64, counts: &mut Vec<u32>) {
        let row = QUERY_BINS + 1;
        let base = self.start[c0] as usize;
        for (k, ext_max) in self.ext_max.iter_mut().enumerate() {
            let c = c0 + k;
            let (s, e) = (self.start[c] as usize, self.start[c + 1] as usize);
            let (src, dst) = (&unsorted[s..e], &mut self.entries[s - base..e - base]);
            let table = &mut self.bins[k * row..(k + 1) * row];
            *ext_max = bucket_sort(src, dst, scale, counts, table);
        }
    }
}

/// Bucket-sort every column of `columns` from `unsorted` (the entries in column order),
/// on the threads of `pool` if given (chunks of columns; the same result).
pub(super) fn sort_columns(
    unsorted: &[ColumnEntry],
    columns: Columns<'_>,
    scale: f64,
    counts: &mut Vec<u32>,
    pool: Option<&rayon::ThreadPool>,
) {
    let nc = columns.ext_max.len();
    let Some(pool) = pool else {
        return columns.sort(0, unsorted, scale, counts);
    };
    let chunks = (8 * pool.current_num_threads()).min(nc.max(1));
    let mut parts = Vec::with_capacity(chunks);
    let mut rest = columns;
    for k in 1..=chunks {
        let (c0, c1) = ((k - 1) * nc / chunks, k * nc / chunks);
        let (part, tail) = rest.split_at(c0, c1);
        parts.push((c0, part));
        rest = tail;
    }
    pool.install(|| {
        use rayon::prelude::*;
        parts
            .into_par_iter()
            .for_each_init(Vec::new, |counts, (c0, part)| {
                part.sort(c0, unsorted, scale, counts)
            });
    });
}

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
