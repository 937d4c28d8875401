//! The synchronised prefilter four pairs at a time on AVX2 (x86-64, detected at run time): the
//! operations of `SyncedTest::marks` in the same order, no FMA, so the same marks bit for bit.
//!
//! Each record's position and first velocity component are one aligned 32-byte load, its other
//! two velocity components one aligned 16-byte load. The four pairs' differences
//! `(dx, dy, dz, wx)` are transposed into x, y, z, wx lanes (two unpacks and two lane
//! permutes per pair of outputs), their `(wy, wz)` halves paired into 256-bit registers before
//! the subtraction and unpacked into wy, wz lanes. On this crate's 2-lane SSE4.1 kernel the
//! arithmetic and the transposes cost about as much as each other per pair; four lanes halve
//! the arithmetic.

use super::prefilter::SyncedTest;
use super::record::Record;
use std::arch::x86_64::*;

/// Whether this processor runs [`mark_quads`].
#[inline]
pub(super) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// Bits of a 4-bit mask as four bools.
const BOOLS: [[bool; 4]; 16] = {
    let mut t = [[false; 4]; 16];
    let mut m = 0;
    while m < 16 {
        let mut k = 0;
        while k < 4 {
            t[m][k] = m & (1 << k) != 0;
            k += 1;
        }
        m += 1;
    }
    t
};

/// `SyncedTest::marks` of every pair of `batch` (a multiple of 4 long) into `keep` and `near`.
///
/// # Safety
/// Needs AVX2 ([`available`]).
#[target_feature(enable = "avx2")]
pub(super) unsafe fn mark_quads(
    c: &SyncedTest,
    recs: &[Record],
    batch: &[(u32, u32)],
    keep: &mut [bool],
    near: &mut [bool],
) {
    debug_assert!(
        batch.len().is_multiple_of(4) && keep.len() == batch.len() && near.len() == batch.len()
    );
    const _: () =
        assert!(std::mem::offset_of!(Record, pos) == 0 && std::mem::offset_of!(Record, vel) == 24);
    /// A record's (px, py, pz, vx) and (vy, vz).
    #[inline(always)]
    unsafe fn lanes(r: &Record) -> (__m256d, __m128d) {
        let p = (r as *const Record).cast::<f64>();
        // SAFETY: `Record` is repr(C) and 64-byte aligned, pos at byte 0 and vel at 24: the
        // loads at bytes 0 (32 bytes) and 32 (16 bytes) are aligned and inside it.
        unsafe { (_mm256_load_pd(p), _mm_load_pd(p.add(4))) }
    }
    let (l, il, hl) = (
        _mm256_set1_pd(c.l),
        _mm256_set1_pd(c.il),
        _mm256_set1_pd(c.hl),
    );
    let (one, zero) = (_mm256_set1_pd(1.0), _mm256_setzero_pd());
    let hl2 = _mm256_set1_pd(c.hl * c.hl);
    let near_gap = _mm256_set1_pd(c.near_gap);
    let outs = keep.chunks_exact_mut(4).zip(near.chunks_exact_mut(4));
    for (quad, (keep, near)) in batch.chunks_exact(4).zip(outs) {
        let rec = |k: usize| -> (&Record, &Record) {
            (&recs[quad[k].0 as usize], &recs[quad[k].1 as usize])
        };
        let ((a0, b0), (a1, b1), (a2, b2), (a3, b3)) = (rec(0), rec(1), rec(2), rec(3));
        // SAFETY: the loads read inside the records (see `lanes`); AVX2 is enabled.
        unsafe {
            let ((pa0, ea0), (pb0, eb0)) = (lanes(a0), lanes(b0));
            let ((pa1, ea1), (pb1, eb1)) = (lanes(a1), lanes(b1));
            let ((pa2, ea2), (pb2, eb2)) = (lanes(a2), lanes(b2));
            let ((pa3, ea3), (pb3, eb3)) = (lanes(a3), lanes(b3));
            // Pair k's (dx, dy, dz, wx).
            let d0 = _mm256_sub_pd(pa0, pb0);
            let d1 = _mm256_sub_pd(pa1, pb1);
            let d2 = _mm256_sub_pd(pa2, pb2);
            let d3 = _mm256_sub_pd(pa3, pb3);
            // Pairs 0 and 2's (wy, wz), then 1 and 3's.
            let e02 = _mm256_sub_pd(_mm256_set_m128d(ea2, ea0), _mm256_set_m128d(eb2, eb0));
            let e13 = _mm256_sub_pd(_mm256_set_m128d(ea3, ea1), _mm256_set_m128d(eb3, eb1));
            let (t0, t1) = (_mm256_unpacklo_pd(d0, d1), _mm256_unpackhi_pd(d0, d1));
            let (t2, t3) = (_mm256_unpacklo_pd(d2, d3), _mm256_unpackhi_pd(d2, d3));
            let image = |d: __m256d| {
                let k = _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
                    _mm256_mul_pd(d, il),
                );
                _mm256_sub_pd(d, _mm256_mul_pd(l, k))
            };
            let x = image(_mm256_permute2f128_pd::<0x20>(t0, t2));
            let z = image(_mm256_permute2f128_pd::<0x31>(t0, t2));
            let y = image(_mm256_permute2f128_pd::<0x20>(t1, t3));
            let wx = _mm256_permute2f128_pd::<0x31>(t1, t3);
            let (wy, wz) = (_mm256_unpacklo_pd(e02, e13), _mm256_unpackhi_pd(e02, e13));
            let dot = |a: [__m256d; 3], b: [__m256d; 3]| {
                _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(a[0], b[0]), _mm256_mul_pd(a[1], b[1])),
                    _mm256_mul_pd(a[2], b[2]),
                )
            };
            let b = dot([x, y, z], [wx, wy, wz]);
            let gap = _mm256_sub_pd(dot([x, y, z], [x, y, z]), one);
            let w2 = dot([wx, wy, wz], [wx, wy, wz]);
            let disc = _mm256_sub_pd(_mm256_mul_pd(b, b), _mm256_mul_pd(w2, gap));
            let q = _mm256_add_pd(gap, _mm256_mul_pd(hl, b));
            let within = _mm256_or_pd(
                _mm256_cmp_pd::<_CMP_LE_OQ>(q, zero),
                _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_mul_pd(q, q), _mm256_mul_pd(hl2, disc)),
            );
            let kept = _mm256_and_pd(
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_LT_OQ>(b, zero),
                    _mm256_cmp_pd::<_CMP_GE_OQ>(disc, zero),
                ),
                within,
            );
            let k = _mm256_movemask_pd(kept) as usize;
            let m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(gap, near_gap)) as usize;
            keep.copy_from_slice(&BOOLS[k]);
            near.copy_from_slice(&BOOLS[m]);
        }
    }
}
