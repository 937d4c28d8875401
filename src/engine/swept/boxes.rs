//! The neighbour structure of the swept-box engine: every particle's *swept box* (the
//! axis-aligned box its sphere sweeps over the rest of the substep) entered into every column
//! along x that the box's y and z ranges overlap; within a column the entries are sorted by the
//! box's lower x. An entry holds the box's ranges on a grid of 2^16 steps per box length,
//! rounded outward ([`super::entry`]): every filter below passes every pair of overlapping
//! boxes, and may pass boxes a grid step apart.
//!
//! The guarantee: two spheres can touch in the substep only if their swept boxes overlap (the
//! contact point lies in both), and two boxes that overlap share a column. Each pair of boxes
//! is reported in exactly one column, the *first common column* of their y and z ranges: a
//! column c in both ranges is the first common one along an axis iff it is the first of one of
//! the two ranges (every range covers at most half the columns, so two ranges meet in one
//! run of columns). Entries carry that "first along y / z" flag.
//!
//! Boxes registered during a substep (after a collision changed a velocity) go to the lists
//! of *cells*: a column cut along x into bins of about [`EXTRA_BIN_LENGTH`], each box in every
//! cell its ranges overlap and reported in its first common one with the query's, as above.
//! The fill's entries of such a particle stay (visiting them again is harmless: the pair
//! times are exact, and callers take minima).

use super::bucket::{
    BUCKETS_PER_BIN, FillGeometry, Placed, scatter_parallel, scatter_sequential, sort_columns,
};
use super::entry::{
    ColumnEntry, FIRST_X, FIRST_Y, FIRST_Z, GRID_STEPS, Grid, SLOT_MASK, compact_into, first_common,
};
use crate::engine::kernel::prefetch::prefetch_line;
use crate::engine::kernel::threads::pool_for;
use crate::geometry::{PeriodicBox, Vec3, truncate_to_index};

/// Fewest entries for which the fill's sorts and the sweep run on the pool's threads.
pub const PARALLEL_MIN_ENTRIES: usize = 1 << 16;

/// Length (diameters) of the x-bins that cut a column into the cells of the registered boxes.
/// A query reads the cells its x range overlaps, not the whole column. A column's registered
/// boxes grow in proportion to the box length: 0.083 collisions per particle-substep
/// (`granular bench engine --n 100000`: `collisions` over `substeps` times `n`) register 2
/// boxes of ~1.7 columns each, ~36 per column of side 6 at N = 1e5 by a substep's end.
/// Measured (`granular bench engine --n 100000,500000 --work 1e6 --engine swept`, events
/// phase, us per collision, builds of commit 9078ddb with this length changed): one list per
/// column (4478fda) 1.87 / 2.90 at N = 1e5 / 5e5; bins of 6: 1.83 / -, 12: 1.76 / 2.38, 24:
/// 1.69 / 2.30, 40: 1.75 / 2.28.
const EXTRA_BIN_LENGTH: f64 = 24.0;

/// Fewest x-bins per column: a box's x range (at most a quarter of the box length plus
/// sigma / 2) then spans at most half of them, so the first common cell is unique.
const MIN_XBINS: usize = 8;

/// x-bins per column in the query tables: a query reads two offsets of a table row and
/// then only the entries of the bins its window covers, contiguous, rather than binary
/// searching the column (a chain of cache misses). Measured (`granular bench engine --n
/// 100000,500000 --work 1e6 --engine swept`, events phase, us per collision, at commit
/// 6a659f7 with 256 buckets a column): 64 bins 1.74 / 2.32 at N = 1e5 / 5e5, 128 bins 1.71 /
/// 2.15, 256 bins 1.73 / 2.19.
pub(super) const QUERY_BINS: usize = 128;

/// Grid steps per box length, as a u32 (an unwrapped x end passes it where it wraps).
const GRID: u32 = GRID_STEPS as u32;

/// A grid step's query-table bin is its top bits: `QUERY_BINS` = 2^(16 - BIN_SHIFT).
const BIN_SHIFT: u32 = 16 - QUERY_BINS.trailing_zeros();

/// A grid step's fill bucket is its top bits: `QUERY_BINS * BUCKETS_PER_BIN` buckets.
const BUCKET_SHIFT: u32 = BIN_SHIFT - BUCKETS_PER_BIN.trailing_zeros();

/// Round-off pad of a box (diameters): far above the error of its arithmetic at L ~ 1e3 (and
/// so of the products that put its ranges on the entries' grid), far below anything physical.
pub(super) const PAD: f64 = 1e-9;

/// A particle's swept box over `[t, end]`: `lo[a] .. lo[a] + ext[a]` along each axis a, with
/// `ext[a] = sigma + |v_a| (end - t)` (plus a round-off pad). `lo[0]` is wrapped into `[0, L)`;
/// y and z are in the frame where the particle's position at t is in `[0, L)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SweptBox {
    pub lo: Vec3,
    pub ext: Vec3,
}

impl SweptBox {
    /// The box swept from position `p` (any image) with velocity `v` over a time `h`.
    #[inline(always)]
    pub fn new(p: Vec3, v: Vec3, h: f64, length: f64) -> Self {
        let mut lo = [0.0; 3];
        let mut ext = [0.0; 3];
        for a in 0..3 {
            let x = p[a] - (p[a] / length).floor() * length;
            let d = v[a] * h;
            lo[a] = x + d.min(0.0) - 0.5 - PAD;
            ext[a] = d.abs() + 1.0 + 2.0 * PAD;
        }
        if lo[0] < 0.0 {
            lo[0] += length;
        }
        if lo[0] >= length {
            lo[0] -= length;
        }
        Self { lo, ext }
    }
}

/// The columns of the swept boxes.
#[derive(Debug, Default)]
pub struct BoxColumns {
    /// Columns per side (y and z).
    pub dims: usize,
    /// Column side, `L / dims`.
    pub width: f64,
    inv_width: f64,
    length: f64,
    /// The entries' grid.
    grid: Grid,
    /// `start[c]..start[c + 1]`: the entries of column c, sorted by their x grid step.
    start: Vec<u32>,
    entries: Vec<ColumnEntry>,
    /// Largest x extent (grid steps) of each column's sorted entries.
    col_ext_max: Vec<u16>,
    /// Per column, `QUERY_BINS + 1` offsets into the column: bin k (of the box length cut
    /// into `QUERY_BINS`) holds the entries `bins[k]..bins[k + 1]` (lower x in the bin).
    bins: Vec<u32>,
    /// x-bins per column of the registered boxes' cells, and their number per unit length.
    xbins: usize,
    inv_xbin: f64,
    /// The boxes registered in each cell (column c, x-bin k: `c * xbins + k`) during the
    /// substep (contiguous per cell, so a query scans them without chasing pointers; capacity
    /// kept from substep to substep).
    extra: Vec<Vec<ColumnEntry>>,
    /// Cells whose `extra` must be cleared.
    touched: Vec<u32>,
    /// The cells of a box being registered.
    scratch: Vec<(usize, u32)>,
    /// The fill's placed boxes: entries without column flags, and column spans.
    placed: Vec<Placed>,
    /// The fill's counts per (column, x-bucket).
    counts: Vec<u32>,
    /// A parallel fill's counts, one array per thread.
    chunk_counts: Vec<Vec<u32>>,
}

impl BoxColumns {
    /// Set the layout: `dims` columns a side in a box of side `length`.
    pub fn layout(&mut self, dims: usize, length: f64) {
        self.dims = dims;
        self.length = length;
        self.width = length / dims as f64;
        self.inv_width = 1.0 / self.width;
        self.xbins = ((length / EXTRA_BIN_LENGTH).round() as usize).max(MIN_XBINS);
        self.inv_xbin = self.xbins as f64 / length;
        self.grid = Grid::new(length, dims);
    }

    /// Calls `f(cell, tag bits)` for every cell of the registered boxes that box `b` (whose
    /// entry is `e`: its columns come from the grid ranges) overlaps.
    #[inline(always)]
    fn for_each_cell(&self, b: &SweptBox, e: &ColumnEntry, mut f: impl FnMut(usize, u32)) {
        let xb = self.xbins;
        // lo_x is in [0, L) and the x range shorter than L / 2: one wrap at most.
        let k0 = truncate_to_index(b.lo[0] * self.inv_xbin, usize::MAX);
        let k1 = truncate_to_index((b.lo[0] + b.ext[0]) * self.inv_xbin, usize::MAX);
        for_each_column_of(self.dims, self.grid.span(e), |c, flags| {
            for k in k0..=k1 {
                let fx = if k == k0 { FIRST_X } else { 0 };
                let k = if k >= xb { k - xb } else { k };
                f(c * xb + k, flags | fx);
            }
        });
    }

    /// The column holding point `p` (any image) in `bbox` (the box of the layout), from the
    /// f64 coordinates: it may differ from the grid's column ([`Grid::span`]) within a grid
    /// step of a side, which only the records' order and the hints use.
    #[inline(always)]
    pub fn column_at(&self, bbox: &PeriodicBox, p: Vec3) -> usize {
        let d = self.dims;
        let k = |x: f64| truncate_to_index(bbox.wrap_coord(x) * self.inv_width, d - 1);
        k(p[2]) * d + k(p[1])
    }

    /// The column of point `p`, its x wrapped into `[0, L)`, and the query-table bin of that x.
    #[inline(always)]
    fn query_bin(&self, bbox: &PeriodicBox, p: Vec3) -> (usize, f64, usize) {
        let x = bbox.wrap_coord(p[0]);
        let bin = truncate_to_index(x * QUERY_BINS as f64 / self.length, QUERY_BINS - 1);
        (self.column_at(bbox, p), x, bin)
    }

    /// Hint the first loads of a query whose box starts at `p` (a collision a few events
    /// ahead): the part of p's column's query-table row around p (a window reaches a few
    /// bins back), and the extra list of p's cell. No effect on results.
    #[inline(always)]
    pub fn prefetch_table(&self, bbox: &PeriodicBox, p: Vec3) {
        let (c, x, bin) = self.query_bin(bbox, p);
        let row = QUERY_BINS + 1;
        for k in [bin.saturating_sub(8), bin, (bin + 4).min(QUERY_BINS)] {
            prefetch_line(&self.bins[c * row + k]);
        }
        prefetch_line(&self.start[c]);
        let k = truncate_to_index(x * self.inv_xbin, self.xbins - 1);
        if let Some(e) = self.extra[c * self.xbins + k].first() {
            prefetch_line(e);
        }
    }

    /// Hint the sorted entries a query from `p` reads first (the next event's; its table row
    /// was hinted earlier): in p's column, from the bin of the window's start (p less the
    /// column's longest x extent, where the query's reads begin) to the bin after p's (from
    /// the bin before p's: -1.7% with `--versus`, `--work 6e6`, N = 1e5).
    #[inline(always)]
    pub fn prefetch_entries(&self, bbox: &PeriodicBox, p: Vec3) {
        let (c, x, bin) = self.query_bin(bbox, p);
        let row = QUERY_BINS + 1;
        let table = &self.bins[c * row..(c + 1) * row];
        let back = self.col_ext_max[c] as f64 * self.length / GRID_STEPS + 1.0;
        let first = truncate_to_index((x - back).max(0.0) * QUERY_BINS as f64 / self.length, bin);
        let (lo, hi) = (
            table[first] as usize,
            table[(bin + 2).min(QUERY_BINS)] as usize,
        );
        let base = self.start[c] as usize;
        // Four entries a line.
        for k in (base + lo..base + hi).step_by(4) {
            prefetch_line(&self.entries[k]);
        }
    }

    /// The entries' grid.
    pub(super) fn grid(&self) -> Grid {
        self.grid
    }

    /// Enter every slot's box (its entry `entry_of(s)` for the slots `0..n`): one counting
    /// sort of the entries by (column, x-bucket), stable in slot order, whose counts also give
    /// the query tables; then an insertion sort of each column by lower x, which finds the
    /// entries nearly in place. Empties the extra lists.
    pub fn fill(
        &mut self,
        n: usize,
        entry_of: impl Fn(usize) -> ColumnEntry + Sync,
        pool: Option<&rayon::ThreadPool>,
    ) {
        let dims = self.dims;
        let nc = dims * dims;
        if self.extra.len() != nc * self.xbins {
            self.extra.clear();
            self.extra.resize_with(nc * self.xbins, Vec::new);
        } else {
            for &c in &self.touched {
                self.extra[c as usize].clear();
            }
        }
        self.touched.clear();
        // x-buckets per column: ~one entry each at the default layout.
        let nb = QUERY_BINS * BUCKETS_PER_BIN;
        let geo = FillGeometry {
            grid: self.grid,
            dims,
            buckets: nb,
            shift: BUCKET_SHIFT,
        };
        let mut counts = std::mem::take(&mut self.counts);
        let (entries, placed) = (&mut self.entries, &mut self.placed);
        // The passes over the boxes on the threads when there are enough of them.
        let sum = match pool_for(pool, n) {
            None => scatter_sequential((n, entry_of), geo, placed, &mut counts, entries),
            Some(pool) => {
                let counts = (&mut counts, &mut self.chunk_counts);
                scatter_parallel((n, entry_of), geo, placed, counts, entries, pool)
            }
        };
        let start = &mut self.start;
        start.clear();
        start.extend((0..nc).map(|c| counts[c * nb]));
        start.push(sum);
        let row = QUERY_BINS + 1;
        self.bins.resize(nc * row, 0);
        for (c, table) in self.bins.chunks_exact_mut(row).enumerate() {
            let base = start[c];
            for (k, t) in table[..QUERY_BINS].iter_mut().enumerate() {
                *t = counts[c * nb + k * BUCKETS_PER_BIN] - base;
            }
            table[QUERY_BINS] = start[c + 1] - base;
        }
        // Threads pay only for large fills (handing work to them has a fixed cost).
        let pool = pool.filter(|_| sum as usize >= PARALLEL_MIN_ENTRIES);
        self.col_ext_max.resize(nc, 0);
        sort_columns(entries, start, &mut self.col_ext_max, pool);
        self.counts = counts;
    }

    /// [`Self::fill`] from a slice of boxes (tests).
    #[cfg(test)]
    pub fn fill_boxes(&mut self, boxes: &[SweptBox], pool: Option<&rayon::ThreadPool>) {
        let grid = self.grid;
        self.fill(boxes.len(), |s| grid.entry(s, &boxes[s]), pool)
    }

    /// Entries in the sorted lists (the fill's work).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Number of columns.
    pub fn columns(&self) -> usize {
        self.dims * self.dims
    }

    /// Calls `f(i, j)` once for every pair of slots whose boxes overlap (within the entries'
    /// grid rounding), in their first common column (tests; the sweeps take them in batches).
    #[cfg(test)]
    pub fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        self.for_each_batch_in(0..self.columns(), |batch| {
            for &(i, j) in batch {
                f(i as usize, j as usize);
            }
        })
    }

    /// Hands `f`, in batches, every pair of slots whose boxes overlap (within the entries'
    /// grid rounding) and whose first common column is in `columns`, once. The pairs are listed
    /// without a branch on the filters.
    pub fn for_each_batch_in(
        &self,
        columns: std::ops::Range<usize>,
        mut f: impl FnMut(&[(u32, u32)]),
    ) {
        const BATCH: usize = 256;
        let mut batch: Vec<(u32, u32)> = Vec::with_capacity(2 * BATCH);
        let mut flush = |batch: &mut Vec<(u32, u32)>| {
            f(batch);
            batch.clear();
        };
        for c in columns {
            let col = &self.entries[self.start[c] as usize..self.start[c + 1] as usize];
            for (a, ea) in col.iter().enumerate() {
                let hi = ea.hi_x();
                let si = ea.tag & SLOT_MASK;
                // Room for the pairs of this slot: those after it within its x range, and
                // where the range wraps past L, those from the column's start.
                let mut push = |eb: &ColumnEntry| {
                    let k = batch.len();
                    batch.push((si, eb.tag & SLOT_MASK));
                    // Keep it only if it passes (a truncation, not a branch on the filter).
                    batch.truncate(k + ea.pairs_with(eb) as usize);
                };
                for eb in &col[a + 1..] {
                    if eb.lo[0] as u32 > hi {
                        break;
                    }
                    push(eb);
                }
                if hi >= GRID {
                    let hi = hi - GRID;
                    for eb in &col[..a] {
                        if eb.lo[0] as u32 > hi {
                            break;
                        }
                        push(eb);
                    }
                }
                if batch.len() >= BATCH {
                    flush(&mut batch);
                }
            }
        }
        flush(&mut batch);
    }

    /// Enter slot `s`'s new box into the extra lists of its cells.
    ///
    /// `previous`: the box slot s registered earlier in this substep, if any; its entries are
    /// taken out of the extra lists first, so that a list holds at most one entry per slot
    /// (without this, a cluster colliding many times in one substep, as in an inelastic
    /// collapse, would grow its lists, and every query, without bound).
    pub fn register(&mut self, s: usize, previous: Option<&SweptBox>, b: &SweptBox) {
        let entry = self.grid.entry(s, b);
        let mut cols = std::mem::take(&mut self.scratch);
        if let Some(old) = previous {
            cols.clear();
            let old_entry = self.grid.entry(s, old);
            self.for_each_cell(old, &old_entry, |c, flags| cols.push((c, flags)));
            for &(c, _) in &cols {
                self.extra[c].retain(|e| (e.tag & SLOT_MASK) as usize != s);
            }
        }
        cols.clear();
        self.for_each_cell(b, &entry, |c, flags| cols.push((c, flags)));
        for &(c, flags) in &cols {
            let list = &mut self.extra[c];
            if list.is_empty() {
                self.touched.push(c as u32);
            }
            list.push(entry.at(flags));
        }
        self.scratch = cols;
    }

    /// Append to `out` the slot of every entry whose box overlaps `q` (within the grid rounding) in
    /// their first common column (sorted lists and extra lists). A slot may come more than
    /// once (its old entries), and `q`'s own slot too.
    #[inline(always)]
    pub fn query(&self, q: &SweptBox, out: &mut Vec<u32>) {
        let qe = self.grid.entry(0, q);
        let row = QUERY_BINS + 1;
        let xb = self.xbins;
        let (k0, k1) = (
            truncate_to_index(q.lo[0] * self.inv_xbin, usize::MAX),
            truncate_to_index((q.lo[0] + q.ext[0]) * self.inv_xbin, usize::MAX),
        );
        for_each_column_of(self.dims, self.grid.span(&qe), |c, qtag| {
            let keep = |e: &ColumnEntry| first_common(e.tag, qtag) & qe.overlaps(e);
            let col = &self.entries[self.start[c] as usize..self.start[c + 1] as usize];
            let table = &self.bins[c * row..(c + 1) * row];
            // The bins of the window of lower x from the query's less the column's longest
            // x extent to the query's end (grid steps, unwrapped; shorter than the box), as up
            // to two runs of wrapped bins.
            let lo = qe.lo[0] as i64 - self.col_ext_max[c] as i64;
            let runs = bin_runs(lo >> BIN_SHIFT, qe.hi_x() as i64 >> BIN_SHIFT);
            for (s, e) in runs.map(|(a, z)| (table[a] as usize, table[z] as usize)) {
                compact_into(out, &col[s..e], keep);
            }
            for k in k0..=k1 {
                let qx = if k == k0 { FIRST_X } else { 0 };
                let k = if k >= xb { k - xb } else { k };
                compact_into(out, &self.extra[c * xb + k], |e| {
                    ((e.tag | qx) & FIRST_X != 0) & keep(e)
                });
            }
        });
    }
}

/// The query-table bins `k0..=k1` (unwrapped, fewer than a box length's worth) as up to two
/// runs `a..z` of wrapped bins.
#[inline(always)]
fn bin_runs(k0: i64, k1: i64) -> [(usize, usize); 2] {
    let b = QUERY_BINS as i64;
    let k1 = k1.min(k0 + b - 1);
    let (w0, w1) = (k0.rem_euclid(b) as usize, k1.rem_euclid(b) as usize);
    if k1 - k0 == w1 as i64 - w0 as i64 {
        [(w0, w1 + 1), (0, 0)]
    } else {
        [(w0, QUERY_BINS), (0, w1 + 1)]
    }
}

/// Calls `f(column, tag bits)` for every column of a span ([`Grid::span`]) of `dims^2`.
#[inline(always)]
pub(super) fn for_each_column_of(
    dims: usize,
    [y0, y1, z0, z1]: [i32; 4],
    mut f: impl FnMut(usize, u32),
) {
    let d = dims as i32;
    // A box starts within a box length below 0 and ends within two above: the wrapped index
    // is one comparison away.
    let wrap = |k: i32| {
        if k < 0 {
            k + d
        } else if k >= d {
            k - d
        } else {
            k
        }
    };
    for z in z0..=z1 {
        let row = wrap(z) * d;
        let fz = if z == z0 { FIRST_Z } else { 0 };
        for y in y0..=y1 {
            let fy = if y == y0 { FIRST_Y } else { 0 };
            f((row + wrap(y)) as usize, fy | fz);
        }
    }
}

#[cfg(test)]
#[path = "boxes_tests.rs"]
mod tests;
