//! A column's entry of a swept box, and the branch-free filters on entries: the periodic
//! overlap of two ranges and the first-common-column rule (see [`super::boxes`]).

use super::boxes::SweptBox;

/// Tag bit: this column is the first of the box's y range.
pub(super) const FIRST_Y: u32 = 1 << 31;
/// Tag bit: this column is the first of the box's z range.
pub(super) const FIRST_Z: u32 = 1 << 30;
/// Tag bit of a registered box's entry: this cell is the first of the box's x range.
pub(super) const FIRST_X: u32 = 1 << 29;
/// The slot part of a tag.
pub const SLOT_MASK: u32 = (1 << 29) - 1;

/// Whether `[a, a + ea]` and `[b, b + eb]` overlap on a circle of length `length` (`inv` its
/// inverse): their centres' nearest-image distance is at most the half sum of the extents
/// (each arc is shorter than half the circle). No branch: the filters run on streams of
/// entries where a branch would mispredict half the time.
#[inline(always)]
pub(super) fn arcs_overlap(a: f64, ea: f64, b: f64, eb: f64, length: f64, inv: f64) -> bool {
    let c = (b - a) + 0.5 * (eb - ea);
    let c = c - length * (c * inv).round_ties_even();
    c.abs() <= 0.5 * (ea + eb)
}

/// One entry of a column: the box's lower x (in `[0, L)`), its x extent (f32, rounded up),
/// the tag (slot and first-column flags), and its y and z ranges in f32 (widened by
/// [`YZ_MARGIN`] on each side) relative to the column's corner, so that the pair filters
/// read the column alone and compare plain intervals: every box of a column lies within
/// `L - width` of its corner (a box spans at most half the columns), so two of them overlap
/// periodically iff their relative ranges overlap.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub struct ColumnEntry {
    pub lo_x: f64,
    pub ext_x: f32,
    pub tag: u32,
    /// `[lo_y, lo_z, hi_y, hi_z]`, relative to the column's corner.
    pub yz: [f32; 4],
}

/// A box's entry before its column is known: its y and z ranges in f64, widened.
#[derive(Clone, Copy, Debug)]
pub(super) struct EntryBase {
    lo_x: f64,
    ext_x: f32,
    slot: u32,
    /// `[lo_y, lo_z, hi_y, hi_z]` in the box's frame.
    yz: [f64; 4],
}

impl EntryBase {
    /// The entry base of slot `s`'s box.
    #[inline(always)]
    pub(super) fn new(s: usize, b: &SweptBox, length: f64) -> Self {
        let m = YZ_MARGIN * length;
        Self {
            lo_x: b.lo[0],
            ext_x: x_extent(b.ext[0]),
            slot: s as u32,
            yz: [
                b.lo[1] - m,
                b.lo[2] - m,
                b.lo[1] + b.ext[1] + m,
                b.lo[2] + b.ext[2] + m,
            ],
        }
    }

    /// The entry in the column whose corner is at `corner` (y, z; in the box's frame) with
    /// the tag bits `flags`.
    #[inline(always)]
    pub(super) fn at(&self, flags: u32, corner: [f64; 2]) -> ColumnEntry {
        let [cy, cz] = corner;
        ColumnEntry {
            lo_x: self.lo_x,
            ext_x: self.ext_x,
            tag: self.slot | flags,
            yz: [
                (self.yz[0] - cy) as f32,
                (self.yz[1] - cz) as f32,
                (self.yz[2] - cy) as f32,
                (self.yz[3] - cz) as f32,
            ],
        }
    }
}

/// The widening of an entry's f32 y and z ranges, relative to the box length: far above
/// the f32 round-off of coordinates up to a box length (~1e-7 of L), so the ranges always
/// contain the exact ones.
const YZ_MARGIN: f64 = 1e-5;

impl ColumnEntry {
    /// Whether the y and z ranges of two entries of one column overlap, without a branch.
    #[inline(always)]
    pub(super) fn overlaps_yz(&self, other: &Self) -> bool {
        let (a, b) = (&self.yz, &other.yz);
        (a[0] <= b[2]) & (a[1] <= b[3]) & (b[0] <= a[2]) & (b[1] <= a[3])
    }

    /// Whether two entries of one column are a pair to test there: first common column, and
    /// overlapping y and z ranges. No branch.
    #[inline(always)]
    pub(super) fn pairs_with(&self, other: &Self) -> bool {
        first_common(self.tag, other.tag) & self.overlaps_yz(other)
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

/// An x extent as the f32 of an entry, never smaller than the f64.
#[inline(always)]
fn x_extent(ext: f64) -> f32 {
    (ext * (1.0 + 1e-6)) as f32
}
