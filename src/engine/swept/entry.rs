//! A column's entry of a swept box, and the branch-free filters on entries: the periodic
//! overlap of two quantised ranges and the first-common-column rule (see [`super::boxes`]).
//!
//! An entry holds its box's three ranges on a grid of 2^16 steps per box length: each range
//! as its first step and its length in steps, both rounded outward, so that it contains the
//! exact range. Coordinates then wrap with the grid (u16 arithmetic is modulo the box
//! length), two ranges overlap periodically iff one's start lies within the other, and an
//! entry is 16 bytes (half the f64/f32 one it replaced; the fill writes, sorts and sweeps
//! them, the queries read them). The filters built on it are conservative: two boxes that
//! overlap always pass; boxes a grid step apart may pass too (at N = 1e5, L = 171 diameters,
//! a step is 0.0026 diameters), and their exact pair time then says they do not meet.

use super::boxes::{PAD, SweptBox};
use crate::geometry::Vec3;

/// Tag bit: this column is the first of the box's y range.
pub(super) const FIRST_Y: u32 = 1 << 31;
/// Tag bit: this column is the first of the box's z range.
pub(super) const FIRST_Z: u32 = 1 << 30;
/// Tag bit of a registered box's entry: this cell is the first of the box's x range.
pub(super) const FIRST_X: u32 = 1 << 29;
/// The slot part of a tag.
pub const SLOT_MASK: u32 = (1 << 29) - 1;

/// Grid steps per box length.
pub(super) const GRID_STEPS: f64 = 65536.0;

/// Whether the quantised ranges `a .. a + ea` and `b .. b + eb` overlap on the grid's
/// circle: one starts within the other (exact for closed arcs with integer ends). No branch:
/// the filters run on streams of entries where a branch would mispredict half the time.
#[inline(always)]
pub(super) fn arcs_overlap(a: u16, ea: u16, b: u16, eb: u16) -> bool {
    (b.wrapping_sub(a) <= ea) | (a.wrapping_sub(b) <= eb)
}

/// One entry of a column: the box's x, y and z ranges on the grid (start, length), and the
/// tag (slot and first-column flags).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(16))]
pub struct ColumnEntry {
    /// `[x, y, z]`: each range's first grid step (modulo 2^16).
    pub lo: [u16; 3],
    /// `[x, y, z]`: each range's length in grid steps (rounded up; below 2^15).
    pub ext: [u16; 3],
    pub tag: u32,
}

/// The grid of a box length (steps per unit length), and the columns cut on it: column k
/// along y or z holds the grid steps g with `floor(g dims / 2^16) = k`, so that a range's
/// columns follow from its grid steps alone, and two ranges that share a step share its
/// column.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Grid {
    scale: f64,
    dims: u64,
}

impl Grid {
    /// The grid of a box of side `length` with `dims` columns a side.
    pub(super) fn new(length: f64, dims: usize) -> Self {
        Self {
            scale: GRID_STEPS / length,
            dims: dims as u64,
        }
    }

    /// Slot `s`'s entry for the box its sphere sweeps from `p` (any image: the grid wraps)
    /// with velocity `v` over a time `h`: the ranges of [`SweptBox::new`], rounded outward
    /// onto the grid, without the wrap into the box (the fill's form of
    /// [`Self::entry`]).
    #[inline(always)]
    pub(super) fn entry_of_motion(&self, s: usize, p: Vec3, v: Vec3, h: f64) -> ColumnEntry {
        self.entry_of_ranges(s, |a| {
            let d = v[a] * h;
            let low = p[a] + d.min(0.0) - 0.5 - PAD;
            (low, d.abs() + 1.0 + 2.0 * PAD)
        })
    }

    /// The columns (y first and last, z first and last; each in `0..2 dims`, to be wrapped)
    /// of an entry's y and z ranges.
    #[inline(always)]
    pub(super) fn span(&self, e: &ColumnEntry) -> [i32; 4] {
        let column = |g: u32| ((g as u64 * self.dims) >> 16) as i32;
        let (y, z) = (e.lo[1] as u32, e.lo[2] as u32);
        [
            column(y),
            column(y + e.ext[1] as u32),
            column(z),
            column(z + e.ext[2] as u32),
        ]
    }

    /// Slot `s`'s entry for box `b`, without column flags. Each range's start is rounded
    /// down and its end up (the box's round-off pad is far above the f64 error of the
    /// products), so the grid range contains the exact one.
    #[inline(always)]
    pub(super) fn entry(&self, s: usize, b: &SweptBox) -> ColumnEntry {
        self.entry_of_ranges(s, |a| (b.lo[a], b.ext[a]))
    }

    /// Slot `s`'s entry for the ranges `range(a) = (low, extent)` along the axes a.
    #[inline(always)]
    fn entry_of_ranges(&self, s: usize, range: impl Fn(usize) -> (f64, f64)) -> ColumnEntry {
        let mut lo = [0u16; 3];
        let mut ext = [0u16; 3];
        for a in 0..3 {
            let (low, extent) = range(a);
            let first = (low * self.scale).floor();
            let last = ((low + extent) * self.scale).ceil();
            // Truncating the i64 to u16 takes it modulo the grid: a periodic coordinate.
            lo[a] = first as i64 as u16;
            ext[a] = (last - first) as u16;
        }
        ColumnEntry {
            lo,
            ext,
            tag: s as u32,
        }
    }
}

impl ColumnEntry {
    /// The entry in a column whose tag bits are `flags`.
    #[inline(always)]
    pub(super) fn at(&self, flags: u32) -> Self {
        // As four words, so that the entry moves as one 16-byte value (field by field, its
        // 6-byte arrays went through the stack in pieces that the store could not forward:
        // a fifth of the fill's time at N = 1e5).
        let mut words: [u32; 4] = bytemuck::cast(*self);
        words[3] |= flags;
        bytemuck::cast(words)
    }

    /// The end of the x range, unwrapped (it may pass 2^16).
    #[inline(always)]
    pub(super) fn hi_x(&self) -> u32 {
        self.lo[0] as u32 + self.ext[0] as u32
    }

    /// Whether the y and z ranges of two entries overlap, without a branch.
    #[inline(always)]
    pub(super) fn overlaps_yz(&self, o: &Self) -> bool {
        arcs_overlap(self.lo[1], self.ext[1], o.lo[1], o.ext[1])
            & arcs_overlap(self.lo[2], self.ext[2], o.lo[2], o.ext[2])
    }

    /// Whether all three ranges of two entries overlap, without a branch: the scalar test
    /// (`overlaps_scalar`), on x86-64 as one SSE2 test of the three axes at once (the entry is eight u16 lanes:
    /// lows in lanes 0-2, extents in 3-5), about a third of the scalar test's instructions.
    /// The queries use it (their events phase -13%, alternating builds at N = 1e5); the
    /// sweep's pairs, whose x ranges overlap by their order, keep the scalar y and z test
    /// (the three-axis one measured 1-3% slower there).
    #[inline(always)]
    pub(super) fn overlaps(&self, o: &Self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            overlaps_sse2(self, o)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self.overlaps_scalar(o)
        }
    }

    /// Whether all three ranges of two entries overlap, one axis at a time.
    #[cfg(any(test, not(target_arch = "x86_64")))]
    #[inline(always)]
    pub(super) fn overlaps_scalar(&self, o: &Self) -> bool {
        arcs_overlap(self.lo[0], self.ext[0], o.lo[0], o.ext[0]) & self.overlaps_yz(o)
    }

    /// Whether two entries of one column are a pair to test there: first common column, and
    /// overlapping y and z ranges. No branch.
    #[inline(always)]
    pub(super) fn pairs_with(&self, other: &Self) -> bool {
        first_common(self.tag, other.tag) & self.overlaps_yz(other)
    }
}

/// [`arcs_overlap`] on the three axes at once: with the lanes' wrapping differences
/// `b - a` and `a - b`, `d <= e` (unsigned) is `saturating(d - e) == 0`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn overlaps_sse2(a: &ColumnEntry, b: &ColumnEntry) -> bool {
    use std::arch::x86_64::*;
    // SAFETY: an entry is 16 bytes aligned to 16 (its repr), so each pointer is a valid
    // aligned 128-bit load; SSE2 is part of every x86-64 target.
    unsafe {
        let va = _mm_load_si128((a as *const ColumnEntry).cast());
        let vb = _mm_load_si128((b as *const ColumnEntry).cast());
        let zero = _mm_setzero_si128();
        // Lanes 0-2: b starts within a, or a within b.
        let b_in_a = _mm_subs_epu16(_mm_sub_epi16(vb, va), _mm_srli_si128::<6>(va));
        let a_in_b = _mm_subs_epu16(_mm_sub_epi16(va, vb), _mm_srli_si128::<6>(vb));
        let hit = _mm_or_si128(_mm_cmpeq_epi16(b_in_a, zero), _mm_cmpeq_epi16(a_in_b, zero));
        _mm_movemask_epi8(hit) & 0x3f == 0x3f
    }
}

/// Whether a column is the first common one of two boxes that are both in it (their tags).
#[inline(always)]
pub(super) fn first_common(tag_a: u32, tag_b: u32) -> bool {
    let t = tag_a | tag_b;
    (t & FIRST_Y != 0) & (t & FIRST_Z != 0)
}

/// Append `slot(e)` to `out` for every entry e of `entries` that `keep(e)` accepts, with no
/// branch on the outcome (each is written, the accepted ones kept).
#[inline(always)]
pub(super) fn compact_into(
    out: &mut Vec<u32>,
    entries: &[ColumnEntry],
    keep: impl Fn(&ColumnEntry) -> bool,
) {
    let base = out.len();
    out.resize(base + entries.len(), 0);
    let mut k = base;
    for e in entries {
        out[k] = e.tag & SLOT_MASK;
        k += keep(e) as usize;
    }
    out.truncate(k);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The three-axis test against the scalar one, lane by lane: random entries whose ranges
    /// are near each other on each axis (some wrapping past 2^16), each axis overlapping or
    /// not independently, and with the extents' full range.
    #[test]
    fn three_axis_test_equals_the_scalar_one() {
        let mut draw = super::super::xorshift(0x9e37_79b9_7f4a_7c15);
        let mut hits = [0usize; 2];
        for _ in 0..200_000 {
            let r = draw();
            let a = ColumnEntry {
                lo: [r as u16, (r >> 16) as u16, (r >> 32) as u16],
                ext: [0, 1, 2].map(|k| ((draw() >> (16 * k)) as u16) >> (r >> 60)),
                tag: r as u32,
            };
            let mut b = a;
            for k in 0..3 {
                let d = draw();
                b.lo[k] = a.lo[k].wrapping_add((d as u16) >> (d >> 60));
                b.ext[k] = ((d >> 16) as u16) >> ((d >> 56) & 15);
            }
            let scalar = a.overlaps_scalar(&b);
            assert_eq!(a.overlaps(&b), scalar, "{a:?} {b:?}");
            assert_eq!(b.overlaps(&a), scalar, "{b:?} {a:?}");
            hits[scalar as usize] += 1;
        }
        assert!(hits[0] > 10_000 && hits[1] > 10_000, "{hits:?}");
    }

    /// The grid arcs against the exact periodic overlap of the f64 ranges they round: every
    /// pair of ranges that overlaps passes, and a pair that passes lies within two grid steps
    /// of overlapping (random ranges, some wrapping, some touching to within round-off).
    #[test]
    fn grid_arcs_contain_the_exact_ranges() {
        let length = 37.5;
        let grid = Grid::new(length, 6);
        let step = length / GRID_STEPS;
        let mut next = super::super::xorshift(0x2545_f491_4f6c_dd1d);
        let mut draw = || (next() >> 11) as f64 / (1u64 << 53) as f64;
        // Some periodic image of one range meets the other (independent of the grid).
        let gap = |a: f64, ea: f64, b: f64, eb: f64| {
            (-3..=3)
                .map(|k| {
                    let b = b + k as f64 * length;
                    (b - (a + ea)).max(a - (b + eb))
                })
                .fold(f64::INFINITY, f64::min)
        };
        let (mut overlapping, mut near) = (0, 0);
        for k in 0..200_000 {
            let a = draw() * 3.0 * length - length;
            let ea = draw() * 0.4 * length;
            let mut b = draw() * 3.0 * length - length;
            let eb = draw() * 0.4 * length;
            if k % 4 == 0 {
                // b starts where a ends, to within a grid step.
                b = a + ea + (draw() - 0.5) * 2.0 * step;
            }
            let boxes = [(a, ea), (b, eb)].map(|(lo, e)| SweptBox {
                lo: [lo, lo, lo],
                ext: [e, e, e],
            });
            let [qa, qb] = [0, 1].map(|k| grid.entry(k, &boxes[k]));
            let passes = arcs_overlap(qa.lo[0], qa.ext[0], qb.lo[0], qb.ext[0]);
            let g = gap(a, ea, b, eb);
            if g <= 0.0 {
                overlapping += 1;
                assert!(passes, "overlapping {a} {ea} / {b} {eb} missed");
            } else if passes {
                near += 1;
                assert!(g < 2.0 * step, "{a} {ea} / {b} {eb} {g} apart passed");
            }
            assert_eq!(qa.overlaps(&qb), passes);
            assert_eq!(qa.overlaps_scalar(&qb), passes);
        }
        assert!(overlapping > 10_000 && near > 100, "{overlapping} {near}");
    }
}
