//! The neighbour structure of the swept-box engine: every particle's *swept box* (the
//! axis-aligned box its sphere sweeps over the rest of the substep) entered into every column
//! along x that the box's y and z ranges overlap; within a column the entries are sorted by the
//! box's lower x.
//!
//! The guarantee: two spheres can touch in the substep only if their swept boxes overlap (the
//! contact point lies in both), and two boxes that overlap share a column. Each pair of boxes
//! is reported in exactly one column, the *first common column* of their y and z ranges: a
//! column c in both ranges is the first common one along an axis iff it is the first of one of
//! the two ranges (every range covers at most half the columns, so two ranges meet in one
//! run of columns). Entries carry that "first along y / z" flag.
//!
//! Boxes registered during a substep (after a collision changed a velocity) go to per-column
//! append-only lists (`extra`); the old entries of that particle stay (visiting them again is
//! harmless: the pair times are exact, and callers take minima).

use crate::geometry::Vec3;

/// Marks "no entry" in the extra lists.
const NONE: u32 = u32::MAX;
/// Tag bit: this column is the first of the box's y range.
const FIRST_Y: u32 = 1 << 31;
/// Tag bit: this column is the first of the box's z range.
const FIRST_Z: u32 = 1 << 30;
/// The slot part of a tag.
pub const SLOT_MASK: u32 = (1 << 30) - 1;

/// Round-off pad of a box (diameters): far above the error of its arithmetic at L ~ 1e3,
/// far below anything physical.
const PAD: f64 = 1e-9;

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

    /// Whether the y and z ranges of two boxes overlap (periodic).
    #[inline(always)]
    pub fn overlaps_yz(&self, other: &Self, length: f64) -> bool {
        arcs_overlap(self.lo[1], self.ext[1], other.lo[1], other.ext[1], length)
            && arcs_overlap(self.lo[2], self.ext[2], other.lo[2], other.ext[2], length)
    }
}

/// Whether `[a, a + ea]` and `[b, b + eb]` overlap on a circle of length `length`.
#[inline(always)]
fn arcs_overlap(a: f64, ea: f64, b: f64, eb: f64, length: f64) -> bool {
    let d = (b - a).rem_euclid(length);
    d <= ea || length - d <= eb
}

/// One entry of a column: the box's lower x (in `[0, L)`), its x extent (f32, rounded up) and
/// the tag (slot and first-column flags).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub struct ColumnEntry {
    pub lo_x: f64,
    pub ext_x: f32,
    pub tag: u32,
}

impl ColumnEntry {
    #[inline(always)]
    pub fn slot(&self) -> usize {
        (self.tag & SLOT_MASK) as usize
    }
}

/// Whether a column is the first common one of two boxes that are both in it (their tags).
#[inline(always)]
fn first_common(tag_a: u32, tag_b: u32) -> bool {
    let t = tag_a | tag_b;
    t & FIRST_Y != 0 && t & FIRST_Z != 0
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
    /// `start[c]..start[c + 1]`: the entries of column c, sorted by `lo_x`.
    start: Vec<u32>,
    entries: Vec<ColumnEntry>,
    /// Largest x extent of the sorted entries (the reach of a query's window).
    ext_x_max: f64,
    /// Heads of the per-column lists of boxes registered during the substep, into `extra`.
    extra_head: Vec<u32>,
    extra: Vec<(ColumnEntry, u32)>,
    /// Columns whose `extra_head` must be cleared.
    touched: Vec<u32>,
    /// The columns of a box being registered.
    scratch: Vec<(usize, u32)>,
}

impl BoxColumns {
    /// Set the layout: `dims` columns a side in a box of side `length`.
    pub fn layout(&mut self, dims: usize, length: f64) {
        self.dims = dims;
        self.length = length;
        self.width = length / dims as f64;
        self.inv_width = 1.0 / self.width;
    }

    /// Calls `f(column, tag bits)` for every column a box's y and z ranges overlap.
    #[inline(always)]
    fn for_each_column(&self, b: &SweptBox, f: impl FnMut(usize, u32)) {
        for_each_column(self.dims, self.inv_width, b, f)
    }

    /// Enter every slot's box (a counting sort by column, stable in slot order), sort each
    /// column by lower x, and empty the extra lists.
    pub fn fill(&mut self, boxes: &[SweptBox]) {
        let nc = self.dims * self.dims;
        if self.extra_head.len() != nc {
            self.extra_head.clear();
            self.extra_head.resize(nc, NONE);
        } else {
            for &c in &self.touched {
                self.extra_head[c as usize] = NONE;
            }
        }
        self.touched.clear();
        self.extra.clear();
        let mut start = std::mem::take(&mut self.start);
        start.clear();
        start.resize(nc + 1, 0);
        let mut ext_x_max: f64 = 0.0;
        for b in boxes {
            self.for_each_column(b, |c, _| start[c] += 1);
            ext_x_max = ext_x_max.max(b.ext[0]);
        }
        let mut sum = 0;
        for x in start.iter_mut() {
            sum += *x;
            *x = sum;
        }
        self.entries.resize(sum as usize, ColumnEntry::default());
        for (s, b) in boxes.iter().enumerate().rev() {
            let entry = ColumnEntry {
                lo_x: b.lo[0],
                ext_x: x_extent(b.ext[0]),
                tag: s as u32,
            };
            let entries = &mut self.entries;
            for_each_column(self.dims, self.inv_width, b, |c, flags| {
                start[c] -= 1;
                entries[start[c] as usize] = ColumnEntry {
                    tag: entry.tag | flags,
                    ..entry
                };
            });
        }
        for c in 0..nc {
            let (s, e) = (start[c] as usize, start[c + 1] as usize);
            sort_by_lo(&mut self.entries[s..e]);
        }
        self.start = start;
        self.ext_x_max = x_extent(ext_x_max) as f64;
    }

    /// Entries in the sorted lists (the fill's work).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Calls `f(i, j)` once for every pair of slots whose boxes overlap in x and share a
    /// first common column (the caller tests y and z).
    pub fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        let length = self.length;
        for c in 0..self.dims * self.dims {
            let col = &self.entries[self.start[c] as usize..self.start[c + 1] as usize];
            for (a, ea) in col.iter().enumerate() {
                let hi = ea.lo_x + ea.ext_x as f64;
                for eb in &col[a + 1..] {
                    if eb.lo_x > hi {
                        break;
                    }
                    if first_common(ea.tag, eb.tag) {
                        f(ea.slot(), eb.slot());
                    }
                }
                if hi >= length {
                    let hi = hi - length;
                    for eb in &col[..a] {
                        if eb.lo_x > hi {
                            break;
                        }
                        if first_common(ea.tag, eb.tag) {
                            f(ea.slot(), eb.slot());
                        }
                    }
                }
            }
        }
    }

    /// Enter slot `s`'s new box into the extra lists of its columns.
    pub fn register(&mut self, s: usize, b: &SweptBox) {
        let entry = ColumnEntry {
            lo_x: b.lo[0],
            ext_x: x_extent(b.ext[0]),
            tag: s as u32,
        };
        let mut cols = std::mem::take(&mut self.scratch);
        cols.clear();
        self.for_each_column(b, |c, flags| cols.push((c, flags)));
        for &(c, flags) in &cols {
            let head = self.extra_head[c];
            if head == NONE {
                self.touched.push(c as u32);
            }
            self.extra.push((
                ColumnEntry {
                    tag: entry.tag | flags,
                    ..entry
                },
                head,
            ));
            self.extra_head[c] = (self.extra.len() - 1) as u32;
        }
        self.scratch = cols;
    }

    /// Calls `f(slot)` for every entry whose box overlaps `q` in x and whose first common
    /// column with `q` is one of q's (sorted lists and extra lists); the caller tests y and z.
    /// A slot may come more than once (its old entries), and `q`'s own slot too.
    #[inline(always)]
    pub fn query(&self, q: &SweptBox, mut f: impl FnMut(usize)) {
        let length = self.length;
        let (qlo, qext) = (q.lo[0], q.ext[0]);
        let lo = qlo - self.ext_x_max;
        let hi = qlo + qext;
        let mut visit = |e: &ColumnEntry, qtag: u32| {
            if first_common(e.tag, qtag) && arcs_overlap(qlo, qext, e.lo_x, e.ext_x as f64, length)
            {
                f(e.slot());
            }
        };
        self.for_each_column(q, |c, qtag| {
            let col = &self.entries[self.start[c] as usize..self.start[c + 1] as usize];
            let first = |limit: f64| col.partition_point(|e| e.lo_x < limit);
            let after = |limit: f64| col.partition_point(|e| e.lo_x <= limit);
            let main = (first(lo.max(0.0)), after(hi.min(length)));
            let low_wrap = if lo < 0.0 {
                (first(lo + length), col.len())
            } else {
                (0, 0)
            };
            let high_wrap = if hi >= length {
                (0, after(hi - length))
            } else {
                (0, 0)
            };
            for (s, e) in [main, low_wrap, high_wrap] {
                for entry in &col[s..e] {
                    visit(entry, qtag);
                }
            }
            let mut node = self.extra_head[c];
            while node != NONE {
                let (entry, next) = &self.extra[node as usize];
                visit(entry, qtag);
                node = *next;
            }
        });
    }
}

/// Calls `f(column, tag bits)` for every column of `dims^2` (side `1 / inv_width`) that a
/// box's y and z ranges overlap.
#[inline(always)]
fn for_each_column(dims: usize, inv_width: f64, b: &SweptBox, mut f: impl FnMut(usize, u32)) {
    let d = dims as i64;
    let range = |a: usize| {
        let k0 = (b.lo[a] * inv_width).floor() as i64;
        let k1 = ((b.lo[a] + b.ext[a]) * inv_width).floor() as i64;
        (k0, k1)
    };
    let ((y0, y1), (z0, z1)) = (range(1), range(2));
    for z in z0..=z1 {
        let row = z.rem_euclid(d) * d;
        let fz = if z == z0 { FIRST_Z } else { 0 };
        for y in y0..=y1 {
            let fy = if y == y0 { FIRST_Y } else { 0 };
            f((row + y.rem_euclid(d)) as usize, fy | fz);
        }
    }
}

/// An x extent as the f32 of an entry, never smaller than the f64.
#[inline(always)]
fn x_extent(ext: f64) -> f32 {
    (ext * (1.0 + 1e-6)) as f32
}

/// Stable sort of one column's entries by lower x: insertion sort for short columns (the
/// entries come in slot order, which is nearly x order within each source column).
fn sort_by_lo(v: &mut [ColumnEntry]) {
    if v.len() > 64 {
        v.sort_by(|a, b| a.lo_x.total_cmp(&b.lo_x));
        return;
    }
    for i in 1..v.len() {
        if v[i - 1].lo_x <= v[i].lo_x {
            continue;
        }
        let item = v[i];
        let mut j = i;
        while j > 0 && v[j - 1].lo_x > item.lo_x {
            v[j] = v[j - 1];
            j -= 1;
        }
        v[j] = item;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random boxes: `for_each_pair` reports exactly the pairs whose boxes overlap in x and
    /// share a column, once each; `query` finds every box overlapping the query (brute force).
    #[test]
    fn pairs_and_queries_match_brute_force() {
        let length = 20.0;
        let mut x = 987654321u64;
        let mut rnd = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut boxes = Vec::new();
        for _ in 0..400 {
            let p = [0, 1, 2].map(|_| rnd() * length * 3.0 - length);
            let v = [0, 1, 2].map(|_| 4.0 * rnd() - 2.0);
            boxes.push(SweptBox::new(p, v, 1.0, length));
        }
        let mut cols = BoxColumns::default();
        cols.layout(8, length);
        cols.fill(&boxes);
        let overlap = |a: &SweptBox, b: &SweptBox| {
            (0..3).all(|k| arcs_overlap(a.lo[k], a.ext[k], b.lo[k], b.ext[k], length))
        };
        let mut found = std::collections::BTreeMap::new();
        cols.for_each_pair(|i, j| {
            if boxes[i].overlaps_yz(&boxes[j], length) {
                *found.entry((i.min(j), i.max(j))).or_insert(0) += 1;
            }
        });
        let mut expected = 0;
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if overlap(&boxes[i], &boxes[j]) {
                    expected += 1;
                    assert_eq!(found.get(&(i, j)), Some(&1), "pair {i} {j}");
                }
            }
        }
        assert_eq!(found.len(), expected);
        assert!(expected > 200, "{expected} pairs");
        // Queries, with half of the boxes re-registered as new boxes.
        for (s, b) in boxes.iter_mut().enumerate().filter(|(s, _)| s % 2 == 0) {
            let p = [0, 1, 2].map(|_| rnd() * length);
            *b = SweptBox::new(p, [1.0, -0.5, 0.3], 0.7, length);
            cols.register(s, b);
        }
        for i in 0..boxes.len() {
            let mut hits = std::collections::BTreeSet::new();
            cols.query(&boxes[i], |j| {
                if boxes[i].overlaps_yz(&boxes[j], length) {
                    hits.insert(j);
                }
            });
            for j in 0..boxes.len() {
                if j != i && overlap(&boxes[i], &boxes[j]) {
                    assert!(hits.contains(&j), "query {i} misses {j}");
                }
            }
        }
    }
}
