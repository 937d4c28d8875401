//! The cell grid of the engine: a cube of `dims^3` cells of side `width >= sigma + 2 D`,
//! rebuilt at every (sub)step by a counting sort, so that the slots of one cell are contiguous.
//!
//! The guarantee it gives: every particle stays within the skin D of its *anchor* (the position
//! it was binned at), so two particles whose anchors lie in cells that are not neighbours are
//! at least `width - 2 D >= sigma` apart and cannot touch. A particle about to leave its skin is
//! re-anchored and moves to another cell through the per-cell `extra` lists.

use crate::geometry::{PeriodicBox, Vec3};
use crate::state::State;

/// Marks "no slot" in the linked lists.
pub const NONE: u32 = u32::MAX;

/// Cells per side must be 1 (everything is a neighbour of everything) or at least 4: with 3 the
/// minimum image of a neighbour pair can be ambiguous, and the 13 forward neighbours alias.
const MIN_DIMS: usize = 4;

#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    /// Cells per side.
    pub dims: usize,
    /// Cell side (diameters), `L / dims`.
    pub width: f64,
    inv_width: f64,
    /// `start[c]..start[c + 1]` are the slots binned into cell c at the last rebuild.
    pub start: Vec<u32>,
    /// Cell of each slot now (changes when a particle is re-anchored).
    pub cell_of: Vec<u32>,
    /// Head of each cell's list of re-anchored arrivals, into `extra_nodes`.
    extra_head: Vec<u32>,
    /// (slot, next) nodes of the arrival lists; append-only within a step.
    extra_nodes: Vec<(u32, u32)>,
    /// Cells whose `extra_head` must be cleared at the next rebuild.
    touched: Vec<u32>,
    /// One bit per cell: set when the cell has arrivals. 1/32 of `extra_head`'s size, so a
    /// prediction checks its 27 cells in cache and loads a list head only where there is one.
    extra_bits: Vec<u64>,
    /// Scratch for the counting sort: the cell of each slot before the permutation.
    cell_before: Vec<u32>,
}

impl CellGrid {
    /// Cell side and count for the skin `skin` (D) in `bbox`: the largest `dims` with
    /// `L / dims >= sigma + 2 D`, or 1 if that is below `MIN_DIMS` (4).
    pub fn layout(bbox: &PeriodicBox, skin: f64) -> (usize, f64) {
        let dims = (bbox.length / (1.0 + 2.0 * skin)).floor() as usize;
        let dims = if dims < MIN_DIMS {
            1
        } else {
            dims.min(1 << 10)
        };
        (dims, bbox.length / dims as f64)
    }

    /// The largest skin a box allows when everything is one cell: the minimum image stays
    /// unambiguous while `L / 2 > sigma + 4 D`.
    pub fn single_cell_max_skin(bbox: &PeriodicBox) -> f64 {
        ((0.5 * bbox.length - 1.0) / 4.0).max(0.0) * 0.999
    }

    #[inline(always)]
    pub fn ncells(&self) -> usize {
        self.dims * self.dims * self.dims
    }

    /// Cell of a wrapped position.
    #[inline(always)]
    pub fn cell_index(&self, bbox: &PeriodicBox, r: Vec3) -> u32 {
        let d = self.dims;
        let c = |x: f64| (((bbox.wrap_coord(x)) * self.inv_width) as usize).min(d - 1);
        ((c(r[2]) * d + c(r[1])) * d + c(r[0])) as u32
    }

    /// Set up for `n` slots with the given layout; computes the cell of every anchor and the
    /// permutation `order` (new slot -> old slot) that sorts slots by cell, stable.
    pub fn rebuild(
        &mut self,
        bbox: &PeriodicBox,
        dims: usize,
        anchors: &[Vec3],
        order: &mut Vec<u32>,
    ) {
        self.dims = dims;
        self.width = bbox.length / dims as f64;
        self.inv_width = 1.0 / self.width;
        let nc = self.ncells();
        let n = anchors.len();
        if self.extra_head.len() != nc {
            self.extra_head.clear();
            self.extra_head.resize(nc, NONE);
            self.extra_bits.clear();
            self.extra_bits.resize(nc.div_ceil(64), 0);
            self.touched.clear();
        } else {
            for &c in &self.touched {
                self.extra_head[c as usize] = NONE;
                self.extra_bits[c as usize / 64] = 0;
            }
            self.touched.clear();
        }
        self.extra_nodes.clear();
        // Counting sort in one array: count into start[c], prefix-sum to cell ends, then place
        // slots from the last to the first at --start[c]; that leaves start[c] at the cell's
        // first slot and keeps the order stable.
        self.start.clear();
        self.start.resize(nc + 1, 0);
        let mut cells = std::mem::take(&mut self.cell_before);
        cells.clear();
        cells.extend(anchors.iter().map(|a| self.cell_index(bbox, *a)));
        self.cell_before = cells;
        for &c in &self.cell_before {
            self.start[c as usize] += 1;
        }
        let mut sum = 0;
        for x in self.start.iter_mut() {
            sum += *x;
            *x = sum;
        }
        order.clear();
        order.resize(n, 0);
        for (k, &c) in self.cell_before.iter().enumerate().rev() {
            let end = &mut self.start[c as usize];
            *end -= 1;
            order[*end as usize] = k as u32;
        }
        debug_assert_eq!(self.start[nc], n as u32);
        // After the permutation the cell of new slot s is the cell of old slot order[s].
        self.cell_of.clear();
        self.cell_of
            .extend(order.iter().map(|&o| self.cell_before[o as usize]));
    }

    /// Move `slot` into cell `cell` (after a re-anchoring).
    pub fn move_to(&mut self, slot: u32, cell: u32) {
        if self.cell_of[slot as usize] == cell {
            return;
        }
        self.cell_of[slot as usize] = cell;
        let head = self.extra_head[cell as usize];
        if head == NONE {
            self.touched.push(cell);
            self.extra_bits[cell as usize / 64] |= 1 << (cell % 64);
        }
        self.extra_nodes.push((slot, head));
        self.extra_head[cell as usize] = (self.extra_nodes.len() - 1) as u32;
    }

    /// Calls `f(slot)` for every slot now in cell `c` (a re-anchored slot that came back to a
    /// cell it had left may be visited twice; callers only take minima, so that is harmless).
    #[inline(always)]
    pub fn for_each_in_cell(&self, c: u32, mut f: impl FnMut(u32)) {
        let (s, e) = (self.start[c as usize], self.start[c as usize + 1]);
        for k in s..e {
            if self.cell_of[k as usize] == c {
                f(k);
            }
        }
        let mut node = self.extra_head[c as usize];
        while node != NONE {
            let (slot, next) = self.extra_nodes[node as usize];
            if self.cell_of[slot as usize] == c {
                f(slot);
            }
            node = next;
        }
    }

    /// Calls `f(slot)` for every slot that may be within the 27-cell neighbourhood of cell `c`:
    /// the 9 row ranges binned there at the last rebuild, plus the re-anchored arrivals of the
    /// 27 cells. A slot that has since left is visited too (and an arrival may be visited
    /// twice); a pair time is exact for any pair, so such extra candidates are harmless.
    #[inline(always)]
    pub fn for_each_candidate(&self, c: u32, mut f: impl FnMut(u32)) {
        let xyz = self.coords(c);
        for &(s, e) in self.neighbour_ranges(xyz).as_slice() {
            for k in s..e {
                f(k);
            }
        }
        if self.extra_nodes.is_empty() {
            return;
        }
        let (cells, count) = self.neighbours_at(xyz);
        for &cc in &cells[..count] {
            if self.extra_bits[cc as usize / 64] & (1 << (cc % 64)) == 0 {
                continue;
            }
            let mut node = self.extra_head[cc as usize];
            while node != NONE {
                let (slot, next) = self.extra_nodes[node as usize];
                if self.cell_of[slot as usize] == cc {
                    f(slot);
                }
                node = next;
            }
        }
    }

    /// Coordinates of cell `c`.
    #[inline(always)]
    pub fn coords(&self, c: u32) -> [usize; 3] {
        let d = self.dims;
        let c = c as usize;
        [c % d, (c / d) % d, c / (d * d)]
    }

    /// The 27 cells around the cell at `xyz` (just that cell when dims == 1), in base-3 order
    /// of the offsets (dx, dy, dz) in {-1, 0, 1}, dx fastest; the centre is entry 13, and the
    /// entries 14..27 are the 13 "forward" neighbours (half shell): every unordered pair of
    /// neighbouring cells is (c, forward neighbour of c) for exactly one c.
    #[inline(always)]
    pub fn neighbours_at(&self, xyz: [usize; 3]) -> ([u32; 27], usize) {
        let d = self.dims;
        let mut out = [0u32; 27];
        if d == 1 {
            return (out, 1);
        }
        let axis = |x: usize| {
            [
                if x == 0 { d - 1 } else { x - 1 },
                x,
                if x + 1 == d { 0 } else { x + 1 },
            ]
        };
        let (xs, ys, zs) = (axis(xyz[0]), axis(xyz[1]), axis(xyz[2]));
        let mut k = 0;
        for z in zs {
            for y in ys {
                let row = (z * d + y) * d;
                for x in xs {
                    out[k] = (row + x) as u32;
                    k += 1;
                }
            }
        }
        (out, 27)
    }

    /// Slot ranges of the cells `x - 1 ..= x + 1` of row `(y, z)` as binned at the last rebuild:
    /// one range, or two where the row wraps. Three neighbouring cells of a row are contiguous
    /// slots, so a sweep loads 2 bounds per row instead of 6 (and stays in cache as x advances).
    #[inline(always)]
    fn row_ranges(&self, x: usize, y: usize, z: usize, out: &mut SlotRanges) {
        let d = self.dims;
        let base = (z * d + y) * d;
        let st = |k: usize| self.start[base + k];
        if x == 0 {
            out.push(st(0), st(2));
            out.push(st(d - 1), st(d));
        } else if x + 1 == d {
            out.push(st(d - 2), st(d));
            out.push(st(0), st(1));
        } else {
            out.push(st(x - 1), st(x + 2));
        }
    }

    /// The slots of the 13 forward neighbour cells of cell `(x, y, z)` (half shell), as ranges:
    /// cell x + 1 of the own row, row y + 1 of the own plane, and the 3 rows of plane z + 1.
    /// Empty when dims == 1.
    #[inline(always)]
    pub fn forward_ranges(&self, [x, y, z]: [usize; 3]) -> SlotRanges {
        let mut out = SlotRanges::default();
        let d = self.dims;
        if d == 1 {
            return out;
        }
        let base = (z * d + y) * d;
        let xp = if x + 1 == d { 0 } else { x + 1 };
        out.push(self.start[base + xp], self.start[base + xp + 1]);
        let (ym, yp) = (
            if y == 0 { d - 1 } else { y - 1 },
            if y + 1 == d { 0 } else { y + 1 },
        );
        let zp = if z + 1 == d { 0 } else { z + 1 };
        self.row_ranges(x, yp, z, &mut out);
        for yy in [ym, y, yp] {
            self.row_ranges(x, yy, zp, &mut out);
        }
        out
    }

    /// The slots of all 27 neighbour cells of cell `(x, y, z)` as binned at the last rebuild
    /// (the cell itself included), as ranges: 9 rows. The whole grid when dims == 1.
    #[inline(always)]
    pub fn neighbour_ranges(&self, [x, y, z]: [usize; 3]) -> SlotRanges {
        let mut out = SlotRanges::default();
        let d = self.dims;
        if d == 1 {
            out.push(self.start[0], self.start[1]);
            return out;
        }
        let (ym, yp) = (
            if y == 0 { d - 1 } else { y - 1 },
            if y + 1 == d { 0 } else { y + 1 },
        );
        let (zm, zp) = (
            if z == 0 { d - 1 } else { z - 1 },
            if z + 1 == d { 0 } else { z + 1 },
        );
        for zz in [zm, z, zp] {
            for yy in [ym, y, yp] {
                self.row_ranges(x, yy, zz, &mut out);
            }
        }
        out
    }

    /// [`Self::neighbours_at`] of cell `c`.
    #[inline(always)]
    pub fn neighbours(&self, c: u32) -> ([u32; 27], usize) {
        self.neighbours_at(self.coords(c))
    }
}

/// Up to 18 half-open slot ranges (9 rows, each split at most once by the periodic wrap).
#[derive(Clone, Copy, Debug, Default)]
pub struct SlotRanges {
    ranges: [(u32, u32); 18],
    len: usize,
}

impl SlotRanges {
    #[inline(always)]
    fn push(&mut self, start: u32, end: u32) {
        if start < end {
            self.ranges[self.len] = (start, end);
            self.len += 1;
        }
    }

    /// The non-empty ranges.
    #[inline(always)]
    pub fn as_slice(&self) -> &[(u32, u32)] {
        &self.ranges[..self.len]
    }
}

/// Smallest pair distance of a synchronised state, by a fresh unit-width cell list.
pub fn min_pair_distance(state: &State) -> f64 {
    let bbox = state.bbox;
    let mut grid = CellGrid::default();
    let (dims, _) = CellGrid::layout(&bbox, 0.5);
    let mut order = Vec::new();
    grid.rebuild(&bbox, dims, &state.pos, &mut order);
    let mut best = f64::INFINITY;
    for s in 0..state.len() as u32 {
        let i = order[s as usize] as usize;
        let (cells, count) = grid.neighbours(grid.cell_of[s as usize]);
        for &c in &cells[..count] {
            grid.for_each_in_cell(c, |t| {
                let j = order[t as usize] as usize;
                if j != i {
                    let d = bbox.min_image(crate::geometry::sub(state.pos[i], state.pos[j]));
                    best = best.min(crate::geometry::norm2(d));
                }
            });
        }
    }
    best.sqrt()
}
