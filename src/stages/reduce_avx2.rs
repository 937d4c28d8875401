//! The reductions on AVX2 + FMA (x86-64), bit for bit their portable loops in
//! [`super::com`] and [`super::moments`]: the same exact operations and roundings to integers,
//! four f64 to a register.

use super::com::{ComSum, S1, S2};
use super::fixed::MAGIC_BITS;
use crate::geometry::Vec3;
use std::arch::x86_64::*;

// Unaligned 256-bit loads and stores as single instructions: the crate's x86-64-v2 tuning splits
// `_mm256_loadu_pd` into two 128-bit halves (measured: 2.4 against 1.45 ns per particle for the
// max pass at N = 1e4).

/// Load four f64 from `p` (any alignment).
///
/// # Safety
/// `p` must point to 4 readable f64.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn load_pd(p: *const f64) -> __m256d {
    let v: __m256d;
    // SAFETY: 32 readable bytes at p (the caller's promise); vmovupd has no alignment rule.
    unsafe {
        std::arch::asm!(
            "vmovupd {v}, ymmword ptr [{p}]",
            v = out(ymm_reg) v,
            p = in(reg) p,
            options(pure, readonly, nostack, preserves_flags)
        );
    }
    v
}

/// Store four f64 at `p` (any alignment).
///
/// # Safety
/// `p` must point to 4 writable f64.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn store_pd(p: *mut f64, v: __m256d) {
    // SAFETY: 32 writable bytes at p (the caller's promise); vmovupd has no alignment rule.
    unsafe {
        std::arch::asm!(
            "vmovupd ymmword ptr [{p}], {v}",
            p = in(reg) p,
            v = in(ymm_reg) v,
            options(nostack, preserves_flags)
        );
    }
}

/// Load eight u32 from `p` (any alignment).
///
/// # Safety
/// `p` must point to 8 readable u32.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn load_si(p: *const u32) -> __m256i {
    // SAFETY: the same 32 bytes (the caller's promise).
    _mm256_castpd_si256(unsafe { load_pd(p.cast()) })
}

/// Four-component lanes of the COM sum ([`super::com::ComLanes`] on AVX2): for flat components
/// 4j..4j + 4 of every 12 (j = 0, 1, 2), the raw bits of t = RN(v 2^32) + MAGIC and of
/// z = RN(r 2^48) + MAGIC (the MAGIC offsets come off once, at the fold) and the largest high
/// word of |v|. Both roundings are fused into `vfmadd`: v 2^32 and r 2^48 are exact products, so
/// the fused and the separate forms round the same sum once.
pub(crate) struct ComLanes4 {
    t: [__m256i; 3],
    z: [__m256i; 3],
    hi: [__m256i; 3],
    /// Terms added to each lane (the same for all).
    pub(crate) terms: i64,
}

impl ComLanes4 {
    /// Empty lanes.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub(crate) fn new() -> Self {
        let zero = _mm256_setzero_si256();
        Self {
            t: [zero; 3],
            z: [zero; 3],
            hi: [zero; 3],
            terms: 0,
        }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub(crate) fn add(&mut self, j: usize, v: __m256d) {
        let (s1, s2) = (_mm256_set1_pd(S1), _mm256_set1_pd(S2));
        let magic = _mm256_set1_pd(f64::from_bits(MAGIC_BITS));
        let t = _mm256_fmadd_pd(v, s1, magic); // RN(v 2^32) + MAGIC, exactly
        let af = _mm256_sub_pd(t, magic);
        let r = _mm256_fmsub_pd(v, s1, af); // v 2^32 - a, exact
        let z = _mm256_fmadd_pd(r, s2, magic);
        self.t[j] = _mm256_add_epi64(self.t[j], _mm256_castpd_si256(t));
        self.z[j] = _mm256_add_epi64(self.z[j], _mm256_castpd_si256(z));
        let abs = _mm256_and_si256(_mm256_castpd_si256(v), _mm256_set1_epi64x(i64::MAX));
        self.hi[j] = _mm256_max_epu32(self.hi[j], abs);
    }

    /// Add the lanes into `s` (component of flat lane 4j + i is (4j + i) % 3).
    #[target_feature(enable = "avx2,fma")]
    pub(crate) fn fold(&self, s: &mut ComSum) {
        for j in 0..3 {
            let (mut t, mut z, mut hi) = ([0i64; 4], [0i64; 4], [0u32; 8]);
            // SAFETY: each array is 32 writable bytes; storeu has no alignment requirement.
            unsafe {
                _mm256_storeu_si256(t.as_mut_ptr().cast(), self.t[j]);
                _mm256_storeu_si256(z.as_mut_ptr().cast(), self.z[j]);
                _mm256_storeu_si256(hi.as_mut_ptr().cast(), self.hi[j]);
            }
            let off = self.terms.wrapping_mul(MAGIC_BITS as i64);
            for i in 0..4 {
                let a = t[i].wrapping_sub(off) as i128;
                let b = z[i].wrapping_sub(off) as i128;
                s.total[(4 * j + i) % 3] += (a << 48) + b;
                s.vmax_hi = s.vmax_hi.max(hi[2 * i + 1]);
            }
        }
    }
}

/// The fast-scale COM sum of a block of at most [`super::com::BLOCK`] particles (shift 0).
#[target_feature(enable = "avx2,fma")]
pub(crate) fn com_block_sum(vel: &[Vec3]) -> ComSum {
    debug_assert!(vel.len() <= super::com::BLOCK);
    let mut lanes = ComLanes4::new();
    let quads = vel.len() / 4;
    let base = vel.as_ptr().cast::<f64>();
    for q in 0..quads {
        for j in 0..3 {
            // SAFETY: particles 4q..4q + 4 exist: 12 f64 from base + 12 q.
            let v = unsafe { load_pd(base.add(12 * q + 4 * j)) };
            lanes.add(j, v);
        }
        lanes.terms += 1;
    }
    let mut s = ComSum::zero(0);
    lanes.fold(&mut s);
    s.n = 4 * quads;
    s.merge(&super::com::block_sum_portable(&vel[4 * quads..], 0));
    s
}

/// x = v^2 of the four particles at `p` (12 f64), as `norm2`: (v_x v_x + v_y v_y) + v_z v_z.
///
/// # Safety
/// `p` must point to 12 readable f64.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn speed2_4(p: *const f64) -> __m256d {
    // SAFETY: 12 readable f64 at p (the caller's promise).
    let (a, b, c) = unsafe {
        (
            load_pd(p),        // x0 y0 z0 x1
            load_pd(p.add(4)), // y1 z1 x2 y2
            load_pd(p.add(8)), // z2 x3 y3 z3
        )
    };
    let x = _mm256_blend_pd::<0b0010>(_mm256_blend_pd::<0b0100>(a, b), c); // x0 x3 x2 x1
    let x = _mm256_permute4x64_pd::<0b01_10_11_00>(x);
    let y = _mm256_blend_pd::<0b0100>(_mm256_blend_pd::<0b1001>(a, b), c); // y1 y0 y3 y2
    let y = _mm256_permute_pd::<0b0101>(y);
    let z = _mm256_blend_pd::<0b1001>(_mm256_blend_pd::<0b0010>(a, b), c); // z2 z1 z0 z3
    let z = _mm256_permute4x64_pd::<0b11_00_01_10>(z);
    let xy = _mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y));
    _mm256_add_pd(xy, _mm256_mul_pd(z, z))
}

/// The largest x = v^2 of a block and whether some x was NaN (the portable max keeps NaN; here a
/// separate unordered compare does).
#[target_feature(enable = "avx2,fma")]
pub(crate) fn max_speed2(vel: &[Vec3]) -> f64 {
    let quads = vel.len() / 4;
    let base = vel.as_ptr().cast::<f64>();
    let (mut m, mut nan) = (_mm256_setzero_pd(), _mm256_setzero_pd());
    for q in 0..quads {
        // SAFETY: particles 4q..4q + 4 exist: 12 f64 from base + 12 q.
        let x = unsafe { speed2_4(base.add(12 * q)) };
        m = _mm256_max_pd(m, x);
        nan = _mm256_or_pd(nan, _mm256_cmp_pd::<_CMP_UNORD_Q>(x, x));
    }
    let (mut lanes, mut flags) = ([0.0f64; 4], [0.0f64; 4]);
    // SAFETY: 4 writable f64 each.
    unsafe {
        _mm256_storeu_pd(lanes.as_mut_ptr(), m);
        _mm256_storeu_pd(flags.as_mut_ptr(), nan);
    }
    let rest = vel[4 * quads..].iter().fold(0.0, |a, v| {
        super::fixed::nan_max(a, crate::geometry::norm2(*v))
    });
    let mut out = lanes.iter().fold(rest, |a, &x| super::fixed::nan_max(a, x));
    if flags.iter().any(|f| f.to_bits() != 0) {
        out = f64::NAN;
    }
    out
}

/// [`max_speed2`] of each block of eight particles into `out` (the last block may be shorter;
/// `out` is cleared first), and of all: the DSMC's piece boundaries (`src/dsmc/pieces.rs`).
#[target_feature(enable = "avx2,fma")]
pub(crate) fn max_speed2_by_8(vel: &[Vec3], out: &mut Vec<f64>) -> f64 {
    out.clear();
    let octs = vel.len() / 8;
    let base = vel.as_ptr().cast::<f64>();
    let (mut all, mut nan) = (_mm256_setzero_pd(), _mm256_setzero_pd());
    for o in 0..octs {
        // SAFETY: particles 8o..8o + 8 exist: 24 f64 from base + 24 o.
        let (x0, x1) = unsafe { (speed2_4(base.add(24 * o)), speed2_4(base.add(24 * o + 12))) };
        // maxpd drops a NaN of its first operand: the unordered compare of both keeps it.
        let m = _mm256_max_pd(x0, x1);
        nan = _mm256_or_pd(nan, _mm256_cmp_pd::<_CMP_UNORD_Q>(x0, x1));
        all = _mm256_max_pd(all, m);
        let h = _mm_max_pd(_mm256_castpd256_pd128(m), _mm256_extractf128_pd::<1>(m));
        out.push(_mm_cvtsd_f64(_mm_max_sd(h, _mm_unpackhi_pd(h, h))));
    }
    let (mut lanes, mut flags) = ([0.0f64; 4], [0.0f64; 4]);
    // SAFETY: 4 writable f64 each.
    unsafe {
        _mm256_storeu_pd(lanes.as_mut_ptr(), all);
        _mm256_storeu_pd(flags.as_mut_ptr(), nan);
    }
    let mut out_all = lanes.iter().fold(0.0, |a, &x| super::fixed::nan_max(a, x));
    if 8 * octs < vel.len() {
        let rest = vel[8 * octs..].iter().fold(0.0, |a, v| {
            super::fixed::nan_max(a, crate::geometry::norm2(*v))
        });
        out.push(rest);
        out_all = super::fixed::nan_max(out_all, rest);
    }
    if flags.iter().any(|f| f.to_bits() != 0) {
        out_all = f64::NAN;
    }
    out_all
}

/// The moments' fixed-point sums of a block (see [`super::moments::block_sums`]).
#[target_feature(enable = "avx2,fma")]
pub(crate) fn moment_sums(vel: &[Vec3], s: &super::moments::Scales) -> super::moments::MomentSums {
    use crate::observables::MAX_POWER;
    let quads = vel.len() / 4;
    let base = vel.as_ptr().cast::<f64>();
    let magic = _mm256_set1_pd(f64::from_bits(MAGIC_BITS));
    let s2 = _mm256_set1_pd(super::moments::S2);
    let f1: [__m256d; MAX_POWER] = std::array::from_fn(|k| _mm256_set1_pd(s.factors[k][0]));
    let f2: [__m256d; MAX_POWER] = std::array::from_fn(|k| _mm256_set1_pd(s.factors[k][1]));
    let zero = _mm256_setzero_si256();
    let (mut ta, mut tb) = ([zero; MAX_POWER], [zero; MAX_POWER]);
    for q in 0..quads {
        // SAFETY: particles 4q..4q + 4 exist: 12 f64 from base + 12 q.
        let x = unsafe { speed2_4(base.add(12 * q)) };
        let mut t = x;
        for k in 0..MAX_POWER {
            if k > 0 {
                t = _mm256_mul_pd(t, x);
            }
            let tf = _mm256_mul_pd(t, f1[k]);
            let a = _mm256_fmadd_pd(tf, f2[k], magic); // RN(t f1 f2) + MAGIC, exactly
            let r = _mm256_fmsub_pd(tf, f2[k], _mm256_sub_pd(a, magic)); // exact
            let b = _mm256_fmadd_pd(r, s2, magic);
            ta[k] = _mm256_add_epi64(ta[k], _mm256_castpd_si256(a));
            tb[k] = _mm256_add_epi64(tb[k], _mm256_castpd_si256(b));
        }
    }
    let mut out = super::moments::block_sums_portable(&vel[4 * quads..], s);
    let off = (quads as i64).wrapping_mul(MAGIC_BITS as i64);
    for k in 0..MAX_POWER {
        let (mut a, mut b) = ([0i64; 4], [0i64; 4]);
        // SAFETY: 4 writable i64 each.
        unsafe {
            _mm256_storeu_si256(a.as_mut_ptr().cast(), ta[k]);
            _mm256_storeu_si256(b.as_mut_ptr().cast(), tb[k]);
        }
        for l in 0..4 {
            let (a, b) = (a[l].wrapping_sub(off), b[l].wrapping_sub(off));
            out.total[k] += ((a as i128) << 50) + b as i128;
        }
    }
    out.n = vel.len() as u64;
    out
}
