//! The column grid's searches after the sweep: the arrivals (slots anchored since the
//! rebuild, or binned at shifted anchors) and the windows of the 9 columns around an anchor
//! (see [`ColumnGrid::for_each_candidate`]).

use super::{BINS_PER_WIDTH, ColumnGrid, NONE, bin_index};

/// A node of a column's list of arrivals: the slot, its anchor's x-bin, the next node.
#[derive(Clone, Copy, Debug)]
pub(super) struct Arrival {
    slot: u32,
    bin: u32,
    next: u32,
}

impl ColumnGrid {
    /// Record that `slot` was (re-)anchored into column `col` at an anchor of x-bin `bin`.
    pub fn arrive(&mut self, slot: u32, col: u32, bin: u16) {
        self.col_of[slot as usize] = col;
        let head = self.arrival_head[col as usize];
        if head == NONE {
            self.touched.push(col);
        }
        self.arrivals.push(Arrival {
            slot,
            bin: bin as u32,
            next: head,
        });
        self.arrival_head[col as usize] = (self.arrivals.len() - 1) as u32;
    }

    /// Make every slot binned at a shifted anchor at the last rebuild an arrival of its
    /// column, in slot order.
    pub fn arrive_shifted(&mut self) {
        let list = std::mem::take(&mut self.shifted_slots);
        for &(slot, col, bin) in &list {
            self.arrive(slot, col, bin);
        }
        self.shifted_slots = list;
    }

    /// The x-bin of an x in `[0, L)` (the bins of `bin` and of the sweep's tables).
    #[inline(always)]
    pub fn bin_of(&self, x: f64) -> u16 {
        bin_index(x, self.inv_bin, self.bins() - 1)
    }

    /// The 9 columns around column c (just c when dims == 1).
    #[inline(always)]
    pub fn neighbour_columns(&self, c: u32) -> ([usize; 9], usize) {
        let mut out = [0; 9];
        if self.dims == 1 {
            return (out, 1);
        }
        let (y, z) = (c as usize % self.dims, c as usize / self.dims);
        let mut k = 0;
        for dz in -1..=1 {
            for dy in -1..=1 {
                out[k] = self.offset(y, z, dy, dz);
                k += 1;
            }
        }
        (out, 9)
    }

    /// Hint the loads of [`Self::for_each_candidate`] around column c: the sorted keys of
    /// the 9 columns (a few cache lines each), so that their binary searches do not wait on
    /// one miss after another.
    #[inline(always)]
    pub fn prefetch_candidates(&self, c: u32) {
        if self.dims == 1 {
            return;
        }
        let (cols, _) = self.neighbour_columns(c);
        for cc in cols {
            let (s, e) = self.range(cc);
            // One hint per 8 keys (a 64-byte line), and one for the last.
            for k in (s..e).step_by(8).chain((e > s).then_some(e - 1)) {
                crate::engine::kernel::prefetch::prefetch_line(&self.key[k]);
            }
        }
    }

    /// Calls `f(slot)` for every slot whose anchor may be within `reach` of an anchor at x
    /// (wrapped into the box) in the 9 columns around column c: the window `[x - reach, x +
    /// reach]` (periodic) of each sorted list, plus the arrivals of the 9 columns within the
    /// x-bins around x's (see [`Self::for_each_arrival`]). A slot that has since left is
    /// visited too (and an arrival may be visited twice); harmless, see the module docs.
    #[inline(always)]
    pub fn for_each_candidate(&self, c: u32, x: f64, mut f: impl FnMut(u32)) {
        let (cols, count) = self.neighbour_columns(c);
        let ix = self.bin_of(x);
        for &cc in &cols[..count] {
            let (s, e) = self.range(cc);
            if self.dims == 1 {
                (s as u32..e as u32).for_each(&mut f);
            } else {
                for (a, b) in self.window(s, e, x) {
                    (a as u32..b as u32).for_each(&mut f);
                }
            }
            self.arrivals_of(cc, ix, &mut f);
        }
    }

    /// Calls `f(slot)` for every slot (re-)anchored since the last rebuild into one of the 9
    /// columns around column c (and still there) whose anchor's x-bin is within
    /// [`BINS_PER_WIDTH`] of `ix` (periodic): those whose anchor may be within `reach` of an
    /// anchor of bin `ix`, as in the sweep's windows.
    #[inline(always)]
    pub fn for_each_arrival(&self, c: u32, ix: u16, mut f: impl FnMut(u32)) {
        let (cols, count) = self.neighbour_columns(c);
        for &cc in &cols[..count] {
            self.arrivals_of(cc, ix, &mut f);
        }
    }

    /// The arrivals of column cc that are still there, with anchors' x-bins near `ix`.
    #[inline(always)]
    fn arrivals_of(&self, cc: usize, ix: u16, f: &mut impl FnMut(u32)) {
        let nb = self.bins() as u32;
        let mut node = self.arrival_head[cc];
        while node != NONE {
            let a = self.arrivals[node as usize];
            // The bins' periodic distance, without a division: (bin - ix) mod nb.
            let ahead = if a.bin >= ix as u32 {
                a.bin - ix as u32
            } else {
                a.bin + nb - ix as u32
            };
            let near = ahead <= BINS_PER_WIDTH as u32 || ahead + BINS_PER_WIDTH as u32 >= nb;
            if near && self.col_of[a.slot as usize] == cc as u32 {
                f(a.slot);
            }
            node = a.next;
        }
    }

    /// The slots of `s..e` (one sorted column) with key within `reach` of x, periodic: up to
    /// two ranges (the second where the window wraps round the box).
    #[inline(always)]
    fn window(&self, s: usize, e: usize, x: f64) -> [(usize, usize); 2] {
        let keys = &self.key[s..e];
        let (lo, hi) = (x - self.width, x + self.width);
        let first = |limit: f64| s + keys.partition_point(|&k| k < limit);
        let after = |limit: f64| s + keys.partition_point(|&k| k <= limit);
        let main = (first(lo), after(hi));
        let wrapped = if lo < 0.0 {
            (first(lo + self.length), e)
        } else if hi >= self.length {
            (s, after(hi - self.length))
        } else {
            (s, s)
        };
        [main, wrapped]
    }
}
