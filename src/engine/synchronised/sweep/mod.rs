//! The half-shell sweep: every slot's earliest collision before the substep's end, each
//! unordered candidate pair tested once.
//!
//! Two passes per column, so that the pair tests run in a long loop without data-dependent
//! branches (a window holds ~0.5 slots on average, and a loop over it would mispredict its exit
//! every time): first the candidate pairs are listed, as slot ranges found in the x-bin tables
//! (`ColumnGrid::plane_bin_table`) and copied two pairs at a time (one 16-byte store, kept as
//! many as the range holds); then they are tested (the kernel's `prefilter.rs`). A slot's
//! candidates are those after it in its own column within the window, and the windows of the 4
//! forward columns (`ColumnGrid::forward_columns`).

use super::columns::{BINS_PER_WIDTH, ColumnGrid};
use crate::engine::kernel::record::Record;
use crate::geometry::PeriodicBox;

/// Pairs listed before they are tested (a few kB: stays in L1).
const BATCH: usize = 512;
/// Ranges up to this long are copied without a loop (a window holds ~0.5 slots; measured
/// at N = 5e5: 2 is 6% faster than 4, and 1 no faster than 2).
const UNROLL: usize = 2;
/// Room past a batch for one slot's unrolled copies (at most 9 ranges).
const SLACK: usize = 10 * UNROLL;

mod pair_tests;
mod parallel;
#[cfg(test)]
mod tests;

use crate::engine::kernel::prefilter::Filter;
pub use pair_tests::escape_or_end;
use pair_tests::{Best, PairTests, Recs, earlier};
pub use pair_tests::{Gather, NearPairs};
pub use parallel::half_shell_parallel;

/// Reusable buffers of the sweep.
#[derive(Debug, Default)]
pub struct Scratch {
    /// Bin tables of planes z and z + 1.
    pub(super) here: Vec<u32>,
    pub(super) next: Vec<u32>,
    pub(super) pairs: Vec<(u32, u32)>,
    pub(super) filter: Filter,
    /// The near pairs this sweep listed (when asked to collect them).
    pub near: NearPairs,
    /// A parallel sweep's results for the plane after its own (see [`half_shell_parallel`]).
    pub(super) spill_t: Vec<f64>,
    pub(super) spill_p: Vec<u32>,
}

const _: () = assert!(
    std::mem::size_of::<(u32, u32)>() == 8
        && std::mem::offset_of!((u32, u32), 0) == 0
        && std::mem::offset_of!((u32, u32), 1) == 4
);

/// The listed pairs of one batch, owned by the listing while it runs (a local, so that the
/// buffer's address and length stay in registers: held through a `&mut Vec`, every 16-byte
/// store below made the compiler reload them, and spill). `items.len() >= len + SLACK` at
/// the start of every slot's ranges (`len < BATCH` there, and a long range makes room for
/// itself and the slot's other ranges): every unrolled copy lands inside `items`.
struct PairList {
    items: Vec<(u32, u32)>,
    len: usize,
}

impl PairList {
    /// Append (a, b) for b in lo..hi.
    #[inline(always)]
    fn push_range(&mut self, a: usize, lo: usize, hi: usize) {
        let count = hi - lo;
        if count <= UNROLL {
            // Copy UNROLL pairs whatever the count and keep `count` of them: no branch on it.
            debug_assert!(self.len + UNROLL <= self.items.len());
            // SAFETY: `len + UNROLL <= items.len()` (the invariant in the type's docs).
            let dst = unsafe { self.items.as_mut_ptr().add(self.len) };
            #[cfg(target_arch = "x86_64")]
            {
                use std::arch::x86_64::*;
                const _: () = assert!(UNROLL == 2);
                // SAFETY: SSE2 is part of x86-64; `dst` has room for two pairs (16 bytes),
                // whose layout is (first, second), 4 bytes each (asserted), so each pair is
                // the little-endian u64 `first | second << 32`: the two are
                // (a | lo << 32, a | (lo + 1) << 32), one add of lo << 32 to a per-slot base.
                unsafe {
                    let base = _mm_set_epi64x((a as u64 | 1 << 32) as i64, a as i64);
                    let v = _mm_add_epi64(base, _mm_set1_epi64x(((lo as u64) << 32) as i64));
                    _mm_storeu_si128(dst.cast(), v);
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            for k in 0..UNROLL {
                // SAFETY: as above.
                unsafe { dst.add(k).write((a as u32, (lo + k) as u32)) };
            }
            self.len += count;
        } else {
            self.push_long(a, lo, hi);
        }
    }

    /// [`Self::push_range`] for a range longer than [`UNROLL`]: the copies in a loop, with room
    /// kept for the unrolled copies of this slot's other ranges.
    #[inline(never)]
    fn push_long(&mut self, a: usize, lo: usize, hi: usize) {
        let count = hi - lo;
        let need = self.len + count + SLACK;
        if need > self.items.len() {
            self.items.resize(need, (0, 0));
        }
        for (k, b) in (lo..hi).enumerate() {
            self.items[self.len + k] = (a as u32, b as u32);
        }
        self.len += count;
    }
}

/// Fold into `best_t`/`best_p` the earliest collision of every slot with a candidate before
/// the horizon already there (at most `end`); returns the number of pair tests. `synced`:
/// every record's local time is `now` (the first substep of a call), so that the cheaper
/// synchronised pair time applies. With `gather`, the records (and the slots' escapes in
/// `best`) are filled plane by plane just before the listing first reads them (see [`Gather`]);
/// else `recs` and `best` must be filled already. `near` (synchronised only): collect the
/// near pairs in `scratch.near`.
#[allow(clippy::too_many_arguments)]
pub fn half_shell(
    grid: &ColumnGrid,
    bbox: PeriodicBox,
    recs: &mut [Record],
    gather: Option<Gather<'_>>,
    synced: bool,
    near: bool,
    (now, end): (f64, f64),
    (best_t, best_p): (&mut [f64], &mut [u32]),
    scratch: &mut Scratch,
) -> u64 {
    let best = Best {
        own_lo: 0,
        own_t: best_t,
        own_p: best_p,
        spill_lo: 0,
        spill_t: &mut [],
        spill_p: &mut [],
    };
    let tests = PairTests::new(
        (bbox, grid.width),
        (now, end),
        synced,
        Recs::Own(recs),
        gather,
        best,
    );
    sweep_planes(grid, 0..grid.dims.max(1), scratch, tests, near && synced)
}

/// Run `tests` over the pairs whose first slot lies in `planes`; returns the pairs tested. The
/// one sweep of both [`half_shell`] and each thread of [`half_shell_parallel`]: the filter and
/// the near pairs (emptied; filled only if `near`) are `scratch`'s, lent to the tests.
fn sweep_planes(
    grid: &ColumnGrid,
    planes: std::ops::Range<usize>,
    scratch: &mut Scratch,
    mut tests: PairTests<'_>,
    near: bool,
) -> u64 {
    scratch.near.len = 0;
    tests.filter = std::mem::take(&mut scratch.filter);
    if near {
        tests.near = Some(std::mem::take(&mut scratch.near));
    }
    list_pairs(grid, planes, scratch, &mut tests);
    scratch.filter = tests.filter;
    if let Some(pairs) = tests.near {
        scratch.near = pairs;
    }
    tests.tests
}

/// What [`list_pairs`] hands its work to, in this order for each plane z: `ready` for the slots
/// of plane z + 1 (and of the first plane, before it), `ahead` for each column's, then the
/// batches of pairs whose first slot lies in plane z.
pub trait Sink {
    /// The listing is about to read `slots` (one plane) for the first time.
    fn ready(&mut self, slots: std::ops::Range<usize>);
    /// `slots` (one column of the next plane) will be read by the coming batches: a hint.
    fn ahead(&mut self, slots: std::ops::Range<usize>);
    /// A batch of listed pairs.
    fn batch(&mut self, pairs: &[(u32, u32)]);
}

/// Every unordered pair of slots whose anchors may be within `reach` (the column width) and the
/// first of which lies in the given planes, each once, handed to `sink` in batches.
///
/// `sink.ahead` is called with the slots of column (y + 1, z + 1) as column (y, z) is
/// listed: the first column of the next plane that this column's pairs reach, so the sink
/// can have their data loaded while the batch fills (the slots of plane z were loaded as
/// partners of plane z - 1).
pub fn list_pairs(
    grid: &ColumnGrid,
    planes: std::ops::Range<usize>,
    scratch: &mut Scratch,
    sink: &mut impl Sink,
) {
    let d = grid.dims;
    let n = grid.key.len();
    if d == 1 {
        sink.ready(0..n);
        let mut batch = Vec::with_capacity(n);
        for a in 0..n as u32 {
            batch.clear();
            batch.extend((a + 1..n as u32).map(|b| (a, b)));
            sink.batch(&batch);
        }
        return;
    }
    let plane = |z: usize| grid.start[z * d] as usize..grid.start[(z + 1) * d] as usize;
    let Scratch {
        here, next, pairs, ..
    } = scratch;
    if pairs.len() < BATCH + SLACK {
        pairs.resize(BATCH + SLACK, (0, 0));
    }
    let mut list = PairList {
        items: std::mem::take(pairs),
        len: 0,
    };
    let (nb, w) = (grid.bins(), BINS_PER_WIDTH);
    let stride = nb + 1;
    grid.plane_bin_table(planes.start, here);
    sink.ready(plane(planes.start));
    for z in planes {
        let zp = if z + 1 == d { 0 } else { z + 1 };
        grid.plane_bin_table(zp, next);
        sink.ready(plane(zp));
        for y in 0..d {
            let (hs, he) = grid.range(zp * d + (y + 1) % d);
            sink.ahead(hs..he);
            let (s, e) = grid.range(z * d + y);
            if s == e {
                continue;
            }
            let own = &here[y * stride..(y + 1) * stride];
            // Forward columns (see ColumnGrid::forward_columns): (y+1, z), then plane z + 1.
            let f = grid.forward_columns(y, z);
            let tables = [
                &here[(f[0] % d) * stride..][..stride],
                &next[(f[1] % d) * stride..][..stride],
                &next[(f[2] % d) * stride..][..stride],
                &next[(f[3] % d) * stride..][..stride],
            ];
            for a in s..e {
                let ix = grid.bin[a] as usize;
                // Own column: the slots after a up to bin ix + w, then past L from the start.
                if ix + w < nb {
                    list.push_range(a, a + 1, own[ix + w + 1] as usize);
                } else {
                    list.push_range(a, a + 1, e);
                    list.push_range(a, s, own[ix + w + 1 - nb] as usize);
                }
                // Forward columns: bins ix - w ..= ix + w, periodic.
                for t in tables {
                    if ix >= w && ix + w < nb {
                        list.push_range(a, t[ix - w] as usize, t[ix + w + 1] as usize);
                    } else if ix < w {
                        list.push_range(a, t[0] as usize, t[ix + w + 1] as usize);
                        list.push_range(a, t[ix + nb - w] as usize, t[nb] as usize);
                    } else {
                        list.push_range(a, t[ix - w] as usize, t[nb] as usize);
                        list.push_range(a, t[0] as usize, t[ix + w + 1 - nb] as usize);
                    }
                }
                if list.len >= BATCH {
                    sink.batch(&list.items[..list.len]);
                    list.len = 0;
                }
            }
        }
        std::mem::swap(here, next);
    }
    sink.batch(&list.items[..list.len]);
    *pairs = list.items;
}
