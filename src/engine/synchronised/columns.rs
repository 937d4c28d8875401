//! The neighbour structure of the synchronised engine: `dims^2` columns along x, each a list of
//! slots sorted by the x of their anchors, rebuilt at every (sub)step.
//!
//! The guarantee it gives: every particle stays within the skin D of its *anchor* (the position
//! it was binned at), so two particles can touch within the substep only if their anchors are
//! within `reach >= sigma + 2 D` of each other. Columns have side `width = reach` in y and z, so
//! a partner's anchor lies in one of the 9 columns around a particle's own, and within `reach`
//! in x: a window of the column's sorted list, found from x-bin tables in the sweep and by a
//! binary search in a prediction (after a call's first substep; in the first, predictions use
//! the sweep's near pairs). An exact window would test ~1.9 candidate pairs per particle
//! at n = 0.02 and 2.2-diameter columns, cubic cells of the same side ~2.8 (their window is 3
//! cells wide); the sweep's x-bins widen the exact window by a quarter, and `granular bench
//! engine --kick-dt 1.0` counts 2.4 pair tests per particle-step (sweep and re-predictions)
//! against 3.0 for the cells. A column holds ~30 particles where a cell held 0.2, so the
//! counting sort works on an array in cache.
//!
//! A particle about to leave its skin is re-anchored and joins the per-column `arrival` list of
//! its new column; its old entry stays in the sorted list with the old key (visiting it again is
//! harmless: a pair time is exact for any pair, and callers only take minima). A slot binned at
//! a shifted anchor ([`Anchors`]: the synchronised engine's midpoint anchors) is an arrival of
//! its column from the start. The arrivals a search visits are filtered by x-bin, as the sorted
//! lists are by their windows.

use crate::geometry::{PeriodicBox, Vec3, truncate_to_index};

#[path = "columns_parallel.rs"]
mod parallel;
#[path = "columns_search.rs"]
mod search;
#[path = "columns_sorts.rs"]
mod sorts;
use search::Arrival;
pub(in crate::engine) use sorts::prefix_sum;
use sorts::sort_by_key;

/// Marks "no slot" in the linked lists (the kernel's event queue defines it).
pub use crate::engine::kernel::queue::NONE;

/// Columns per side must be 1 (everything is a neighbour of everything) or at least 4: with 3
/// the minimum image of a neighbour pair can be ambiguous, and the 4 forward columns alias.
const MIN_DIMS: usize = 4;

/// Offsets (dy, dz) of the 4 "forward" columns (half shell): every unordered pair of
/// neighbouring columns is (c, forward neighbour of c) for exactly one c.
const FORWARD: [(isize, isize); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];

/// x-bins per column width in the sweep's bin tables. A slot's window `x +- reach` is covered
/// by the `2 BINS_PER_WIDTH + 1` bins around its own, found by two table loads and no search;
/// it is `1 + 1 / (2 BINS_PER_WIDTH)` times wider than the exact window (more bins: fewer
/// candidates, larger tables).
pub const BINS_PER_WIDTH: usize = 2;

/// Most columns per side; with [`BINS_PER_WIDTH`], every bin index fits the u16 of `bin`.
const MAX_DIMS: usize = 1 << 15;
const _: () = assert!(BINS_PER_WIDTH * MAX_DIMS <= 1 << 16);

/// A slot as a long column's sort moves it: its key and its flagged slot (see
/// `sorts::sort_by_key`).
#[derive(Clone, Copy, Debug, Default)]
struct Entry {
    key: f64,
    slot: u32,
}

/// The bit of a binned column index that marks a shifted anchor (column indices stay below
/// `MAX_DIMS^2 = 2^30`).
const SHIFTED: u32 = 1 << 31;

/// Where [`ColumnGrid::rebuild`] bins each slot: at `at[k]`, except the slots listed in
/// `shifted` (ascending, each with a velocity v), at `at[k] + v half`; the rebuild records
/// which in [`ColumnGrid::shifted`].
#[derive(Clone, Copy)]
pub struct Anchors<'a> {
    pub at: &'a [Vec3],
    pub shifted: &'a [(u32, Vec3)],
    pub half: f64,
}

impl<'a> Anchors<'a> {
    /// Every slot at `at[k]`.
    pub fn at(at: &'a [Vec3]) -> Self {
        Self {
            at,
            shifted: &[],
            half: 0.0,
        }
    }

    /// The anchor of slot k, listed in `shifted` with velocity v.
    #[inline(always)]
    fn shifted_anchor(&self, k: usize, v: Vec3) -> Vec3 {
        crate::geometry::axpy(self.at[k], v, self.half)
    }
}

#[derive(Clone, Debug, Default)]
pub struct ColumnGrid {
    /// Columns per side (in y and in z).
    pub dims: usize,
    /// Column side (diameters), `L / dims`; also the x-window `reach`.
    pub width: f64,
    inv_width: f64,
    /// x-bins per box length over their length, `BINS_PER_WIDTH dims / L`.
    inv_bin: f64,
    length: f64,
    /// `start[c]..start[c + 1]` are the slots binned into column c at the last rebuild.
    pub start: Vec<u32>,
    /// Anchor x of each slot at the last rebuild, wrapped into `[0, L)`; ascending within a
    /// column.
    pub key: Vec<f64>,
    /// x-bin of each slot's key (`bin_of(key)`, computed once at the rebuild).
    pub bin: Vec<u16>,
    /// Column of each slot now (changes when a particle is re-anchored).
    pub col_of: Vec<u32>,
    /// 1 where the slot was binned at a shifted anchor ([`Anchors`]), else 0.
    pub shifted: Vec<u8>,
    /// The slots binned at shifted anchors, ascending: (slot, column, x-bin), for
    /// [`Self::arrive_shifted`].
    shifted_slots: Vec<(u32, u32, u16)>,
    /// Head of each column's list of re-anchored arrivals, into `arrivals`.
    arrival_head: Vec<u32>,
    /// The nodes of the arrival lists; append-only within a substep.
    arrivals: Vec<Arrival>,
    /// Columns whose `arrival_head` must be cleared at the next rebuild.
    touched: Vec<u32>,
    /// Scratch for the counting sort: each slot's column (with [`SHIFTED`]).
    col_before: Vec<u32>,
}

impl ColumnGrid {
    /// Column side and count for the skin `skin` (D) in `bbox`: the largest `dims` with
    /// `L / dims >= sigma + 2 D`, or 1 if that is below `MIN_DIMS` (4).
    pub fn layout(bbox: &PeriodicBox, skin: f64) -> (usize, f64) {
        let dims = (bbox.length / (1.0 + 2.0 * skin)).floor() as usize;
        let dims = if dims < MIN_DIMS {
            1
        } else {
            dims.min(MAX_DIMS)
        };
        (dims, bbox.length / dims as f64)
    }

    /// The largest skin a box allows when everything is one column: the minimum image stays
    /// unambiguous while `L / 2 > sigma + 4 D`.
    pub fn single_cell_max_skin(bbox: &PeriodicBox) -> f64 {
        ((0.5 * bbox.length - 1.0) / 4.0).max(0.0) * 0.999
    }

    /// Column of a position (any image).
    #[inline(always)]
    pub fn column_of(&self, bbox: &PeriodicBox, r: Vec3) -> u32 {
        let d = self.dims;
        let c = |x: f64| truncate_to_index(bbox.wrap_coord(x) * self.inv_width, d - 1);
        (c(r[2]) * d + c(r[1])) as u32
    }

    /// Set up for `anchors.at.len()` slots with the given layout: the permutation `order` (new
    /// slot -> old slot) that sorts slots by column and, within a column, by anchor x (stable,
    /// so ties keep the previous order and the result depends only on the history), and the
    /// keys, columns, bins and shifted flags of the new slots. On the threads of `pool` for
    /// [`PARALLEL_MIN_SLOTS`](crate::engine::PARALLEL_MIN_SLOTS) slots or more: the same result.
    pub fn rebuild(
        &mut self,
        bbox: &PeriodicBox,
        dims: usize,
        anchors: Anchors<'_>,
        order: &mut Vec<u32>,
        pool: Option<&rayon::ThreadPool>,
    ) {
        self.dims = dims;
        self.length = bbox.length;
        self.width = bbox.length / dims as f64;
        self.inv_width = 1.0 / self.width;
        self.inv_bin = (BINS_PER_WIDTH * dims) as f64 / bbox.length;
        let nc = dims * dims;
        let n = anchors.at.len();
        if self.arrival_head.len() != nc {
            self.arrival_head.clear();
            self.arrival_head.resize(nc, NONE);
        } else {
            for &c in &self.touched {
                self.arrival_head[c as usize] = NONE;
            }
        }
        self.touched.clear();
        self.arrivals.clear();
        let pool = crate::engine::kernel::threads::pool_for(pool, n);
        assert!(
            n < SHIFTED as usize,
            "the column grid takes fewer than 2^31 slots"
        );
        let mut cols = std::mem::take(&mut self.col_before);
        // Every key and order entry is overwritten by the counting sort: no need to clear.
        order.resize(n, 0);
        self.key.resize(n, 0.0);
        match pool {
            None => self.bin_by_column(bbox, anchors, &mut cols, order),
            Some(pool) => self.bin_by_column_parallel(bbox, anchors, &mut cols, order, pool),
        }
        debug_assert_eq!(self.start[nc], n as u32);
        self.col_before = cols;
        // Then each column: its slots by x, and their columns, bins and shifted flags. The
        // previous order was sorted by the previous keys, which moved by at most a skin, so
        // each column is nearly sorted and the (adaptive, stable) sort is cheap; done column
        // by column, while the column's keys are in L1. One column holds everything when
        // dims == 1, and then every pair is a candidate anyway: no sort.
        self.col_of.resize(n, 0);
        self.bin.resize(n, 0);
        self.shifted.resize(n, 0);
        let mut list = std::mem::take(&mut self.shifted_slots);
        list.clear();
        let finish = ColumnFinish {
            start: &self.start,
            inv_bin: self.inv_bin,
            last: self.bins() - 1,
            sort: dims > 1,
        };
        let outs = ColumnOuts {
            key: &mut self.key,
            order,
            col_of: &mut self.col_of,
            bin: &mut self.bin,
            shifted: &mut self.shifted,
        };
        match pool {
            None => finish.columns(0..nc, outs, &mut list),
            Some(pool) => {
                use rayon::prelude::*;
                let parts = outs.split_by_columns(&self.start, pool);
                let lists: Vec<Vec<_>> = pool.install(|| {
                    parts
                        .into_par_iter()
                        .map(|(cs, part)| {
                            let mut list = Vec::new();
                            finish.columns(cs, part, &mut list);
                            list
                        })
                        .collect()
                });
                list.extend(lists.into_iter().flatten());
            }
        }
        self.shifted_slots = list;
    }

    /// The counting sort by column of [`Self::rebuild`]: `start`, and the keys and slots
    /// (`key`, `order`, the slot with [`SHIFTED`] set for a shifted anchor) in column order,
    /// stable. Count into start[c], prefix-sum to column ends, then place slots from the last
    /// to the first at --start[c]; that leaves start[c] at the column's first slot and keeps
    /// the order stable.
    fn bin_by_column(
        &mut self,
        bbox: &PeriodicBox,
        anchors: Anchors<'_>,
        cols: &mut Vec<u32>,
        order: &mut [u32],
    ) {
        let nc = self.dims * self.dims;
        let mut start = std::mem::take(&mut self.start);
        start.clear();
        start.resize(nc + 1, 0);
        // Every entry is overwritten: no need to clear the old ones first.
        cols.resize(anchors.at.len(), 0);
        self.bin_columns(bbox, anchors, 0, cols, &mut start);
        let mut sum = 0;
        for x in start.iter_mut() {
            sum += *x;
            *x = sum;
        }
        let mut shifted = anchors.shifted.iter().rev();
        for (k, &c) in cols.iter().enumerate().rev() {
            let end = &mut start[(c & !SHIFTED) as usize];
            *end -= 1;
            let (key, slot) = entry(bbox, anchors, k, c, &mut shifted);
            self.key[*end as usize] = key;
            order[*end as usize] = slot;
        }
        self.start = start;
    }

    /// The columns of slots `first..first + cols.len()` of `anchors` into `cols`, with
    /// [`SHIFTED`] set for the shifted ones, each counted in `count`: one pass over the
    /// positions, which shifts the listed slots (a few) as it reaches them.
    #[inline(always)]
    fn bin_columns(
        &self,
        bbox: &PeriodicBox,
        anchors: Anchors<'_>,
        first: usize,
        cols: &mut [u32],
        count: &mut [u32],
    ) {
        let at = &anchors.at[first..first + cols.len()];
        let lo = anchors
            .shifted
            .partition_point(|(m, _)| (*m as usize) < first);
        let mut shifted = anchors.shifted[lo..].iter().peekable();
        for (k, (c, a)) in (first..).zip(cols.iter_mut().zip(at)) {
            *c = match shifted.next_if(|(m, _)| *m as usize == k) {
                Some(&(_, v)) => self.column_of(bbox, anchors.shifted_anchor(k, v)) | SHIFTED,
                None => self.column_of(bbox, *a),
            };
            count[(*c & !SHIFTED) as usize] += 1;
        }
    }

    /// Slot range of column c as binned at the last rebuild.
    #[inline(always)]
    pub fn range(&self, c: usize) -> (usize, usize) {
        (self.start[c] as usize, self.start[c + 1] as usize)
    }

    /// Number of x-bins along the box, `BINS_PER_WIDTH dims`.
    #[inline(always)]
    pub fn bins(&self) -> usize {
        BINS_PER_WIDTH * self.dims
    }

    /// Bin tables of the columns of plane z: `table[y * (bins + 1) + k]` is the first slot of
    /// column (y, z) whose key's bin is >= k (so bin k is `table[k]..table[k + 1]`). Built by
    /// counting, without a data-dependent branch, and a 4-lane running sum (`prefix_sum`:
    /// sweep -1 ns per particle-step at N = 5e5).
    pub fn plane_bin_table(&self, z: usize, table: &mut Vec<u32>) {
        let stride = self.bins() + 1;
        // Every row is zeroed just before it is counted (in L1), not the whole plane first.
        table.resize(self.dims * stride, 0);
        for (y, row) in table.chunks_exact_mut(stride).enumerate() {
            let (s, e) = self.range(z * self.dims + y);
            row.fill(0);
            for &b in &self.bin[s..e] {
                row[b as usize + 1] += 1;
            }
            prefix_sum(row, s as u32);
        }
    }

    /// The column at (y, z) + (dy, dz), periodic, for |dy|, |dz| <= 1 (a compare and an add
    /// per axis rather than a division: the predictions call this 9 times each).
    #[inline(always)]
    fn offset(&self, y: usize, z: usize, dy: isize, dz: isize) -> usize {
        let d = self.dims as isize;
        let w = |a: usize, o: isize| {
            let k = a as isize + o;
            (if k < 0 {
                k + d
            } else if k >= d {
                k - d
            } else {
                k
            }) as usize
        };
        w(z, dz) * self.dims + w(y, dy)
    }

    /// The 4 forward columns of column (y, z) (see `FORWARD`).
    #[inline(always)]
    pub fn forward_columns(&self, y: usize, z: usize) -> [usize; 4] {
        FORWARD.map(|(dy, dz)| self.offset(y, z, dy, dz))
    }
}

/// The key and the flagged slot of slot k, binned in column `c` (with [`SHIFTED`] set for a
/// shifted anchor, whose velocity `shifted` yields next: the shifted slots in the order the
/// caller visits them).
#[inline(always)]
fn entry<'a>(
    bbox: &PeriodicBox,
    anchors: Anchors<'_>,
    k: usize,
    c: u32,
    shifted: &mut impl Iterator<Item = &'a (u32, Vec3)>,
) -> (f64, u32) {
    let x = if c & SHIFTED != 0 {
        let &(_, v) = shifted.next().expect("a shifted slot is listed");
        anchors.shifted_anchor(k, v)[0]
    } else {
        anchors.at[k][0]
    };
    (bbox.wrap_coord(x), k as u32 | (c & SHIFTED))
}

/// What the per-column pass of the rebuild writes: the slots' keys and flagged slots (in,
/// then sorted and unflagged) and their columns, bins and shifted flags (out), all indexed
/// by new slot from the first slot of the first column handed over.
struct ColumnOuts<'a> {
    key: &'a mut [f64],
    order: &'a mut [u32],
    col_of: &'a mut [u32],
    bin: &'a mut [u16],
    shifted: &'a mut [u8],
}

/// What the per-column pass reads.
#[derive(Clone, Copy)]
struct ColumnFinish<'a> {
    start: &'a [u32],
    inv_bin: f64,
    last: usize,
    sort: bool,
}

impl ColumnFinish<'_> {
    /// Sort each of `columns` by key (if `sort`), then fill its slots' columns, bins and
    /// shifted flags, clear the flags of `order`, and list the shifted slots (slot, column,
    /// bin) in `list`.
    fn columns(
        &self,
        columns: std::ops::Range<usize>,
        o: ColumnOuts<'_>,
        list: &mut Vec<(u32, u32, u16)>,
    ) {
        let base = self.start[columns.start] as usize;
        for c in columns {
            let (s, e) = (
                self.start[c] as usize - base,
                self.start[c + 1] as usize - base,
            );
            if self.sort {
                sort_by_key(&mut o.key[s..e], &mut o.order[s..e]);
            }
            for k in s..e {
                let b = bin_index(o.key[k], self.inv_bin, self.last);
                let flag = o.order[k] >> 31;
                o.order[k] &= !SHIFTED;
                (o.col_of[k], o.bin[k], o.shifted[k]) = (c as u32, b, flag as u8);
                if flag != 0 {
                    list.push(((base + k) as u32, c as u32, b));
                }
            }
        }
    }
}

/// x-bin of a key, `floor(x inv_bin)` clamped to `0..=last` (below 2^16, see [`MAX_DIMS`]).
#[inline(always)]
fn bin_index(x: f64, inv_bin: f64, last: usize) -> u16 {
    truncate_to_index(x * inv_bin, last) as u16
}
