//! The attempt words of a batch on AVX2 + FMA (x86-64): bit for bit the portable loops of
//! [`super::words::decode`].
//!
//! The four xoshiro256++ lanes are one 256-bit vector per state word (a step gives the four
//! outputs `x[4 s .. 4 s + 4]` in one store), and each attempt's decode runs on eight (waiting
//! times, acceptance uniforms) or four (indices) attempts at once: the waiting time's `ln` is the
//! kicks' eight-lane [`ln_unit8`], the index rule [`super::pick`] is a 32 x 32 -> 64-bit multiply
//! per lane (`vpmuludq`) with its exactness test on the low word. Decoding was two thirds of the
//! time per attempt as scalar code (perf: the scalar `ln` and the rotates).

use std::arch::x86_64::*;

use super::PairRule;
use crate::stages::kick_avx2::{ln_unit8, normal_pairs8, open_unit8};

/// `a.rotate_left(K)` on four u64 lanes (`L = 64 - K`: stable Rust cannot compute it).
#[inline]
#[target_feature(enable = "avx2")]
fn rotl<const K: i32, const L: i32>(a: __m256i) -> __m256i {
    _mm256_or_si256(_mm256_slli_epi64::<K>(a), _mm256_srli_epi64::<L>(a))
}

/// `steps` steps of the four xoshiro256++ lanes `s` (state word c of lane l in `s[c][l]`),
/// output of step k lane l into `out[4 k + l]`: [`super::words`]'s scalar step on four lanes.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn xoshiro_steps(s: &mut [[u64; 4]; 4], out: &mut [u64]) {
    let ld = |r: &[u64; 4]| {
        // SAFETY: `r` is 32 readable bytes; loadu has no alignment requirement.
        unsafe { _mm256_loadu_si256(r.as_ptr().cast()) }
    };
    let (mut s0, mut s1, mut s2, mut s3) = (ld(&s[0]), ld(&s[1]), ld(&s[2]), ld(&s[3]));
    for o in out.chunks_exact_mut(4) {
        let r = _mm256_add_epi64(rotl::<23, 41>(_mm256_add_epi64(s0, s3)), s0);
        // SAFETY: `o` is 32 writable bytes.
        unsafe { _mm256_storeu_si256(o.as_mut_ptr().cast(), r) };
        let t = _mm256_slli_epi64::<17>(s1);
        s2 = _mm256_xor_si256(s2, s0);
        s3 = _mm256_xor_si256(s3, s1);
        s1 = _mm256_xor_si256(s1, s2);
        s0 = _mm256_xor_si256(s0, s3);
        s2 = _mm256_xor_si256(s2, t);
        s3 = rotl::<45, 19>(s3);
    }
    for (r, v) in s.iter_mut().zip([s0, s1, s2, s3]) {
        // SAFETY: `r` is 32 writable bytes.
        unsafe { _mm256_storeu_si256(r.as_mut_ptr().cast(), v) };
    }
}

/// The high (`HI`) or low 32-bit words of the eight u64 `x[0..8]`, in order.
#[inline]
#[target_feature(enable = "avx2")]
fn halves<const HI: bool>(x: &[u64]) -> __m256i {
    // SAFETY: the caller passes at least eight u64 (two 32-byte loads).
    let (a, b) = unsafe {
        (
            _mm256_castsi256_ps(_mm256_loadu_si256(x.as_ptr().cast())),
            _mm256_castsi256_ps(_mm256_loadu_si256(x.as_ptr().add(4).cast())),
        )
    };
    // Within each 128-bit half: [a0, a1, b0, b1] of the chosen dwords; then the halves in order.
    let s = if HI {
        _mm256_shuffle_ps::<0b11_01_11_01>(a, b)
    } else {
        _mm256_shuffle_ps::<0b10_00_10_00>(a, b)
    };
    _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_castps_si256(s))
}

/// Waiting times `-ln U` (U = `open_unit_f32` of the high word of `x[k]`; only where `WAITS`:
/// the tiers count their attempts instead) and acceptance uniforms (the low word of `xa[k]`
/// times 2^-32, exact) of `wait.len()` attempts, eight at a time: [`super::words::decode`]'s
/// element-wise loops.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(super) fn waits_and_accepts<const WAITS: bool>(
    x: &[u64],
    xa: &[u64],
    wait: &mut [f64],
    accept: &mut [f64],
) {
    let bias = _mm256_set1_epi32(i32::MIN);
    let two31 = _mm256_set1_pd(2_147_483_648.0);
    let scale = _mm256_set1_pd(1.0 / 4_294_967_296.0);
    for (k, (w8, a8)) in wait
        .chunks_exact_mut(8)
        .zip(accept.chunks_exact_mut(8))
        .enumerate()
    {
        if WAITS {
            let l = ln_unit8(open_unit8(halves::<true>(&x[8 * k..])));
            let neg = _mm256_set1_ps(-0.0);
            let l = _mm256_xor_ps(l, neg);
            let lo = _mm256_cvtps_pd(_mm256_castps256_ps128(l));
            let hi = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(l));
            // SAFETY: `w8` is eight writable f64.
            unsafe {
                _mm256_storeu_pd(w8.as_mut_ptr(), lo);
                _mm256_storeu_pd(w8.as_mut_ptr().add(4), hi);
            }
        }
        // u as f64 exactly: (u - 2^31 as i32) + 2^31, both steps exact in f64.
        let u = _mm256_xor_si256(halves::<false>(&xa[8 * k..]), bias);
        let ulo = _mm256_add_pd(_mm256_cvtepi32_pd(_mm256_castsi256_si128(u)), two31);
        let uhi = _mm256_add_pd(_mm256_cvtepi32_pd(_mm256_extracti128_si256::<1>(u)), two31);
        // SAFETY: `a8` is eight writable f64.
        unsafe {
            _mm256_storeu_pd(a8.as_mut_ptr(), _mm256_mul_pd(ulo, scale));
            _mm256_storeu_pd(a8.as_mut_ptr().add(4), _mm256_mul_pd(uhi, scale));
        }
    }
}

/// The pairs of `pi.len()` attempts by `rule`, four at a time: i by [`super::pick`] over
/// `0..rule.n_i` from the low word of `xi[k]`, mapped by [`PairRule::slot`], j over
/// `0..rule.n_j` from the high word of `xj[k]`, moved past i (`j + (j >= i)`); both `u32::MAX`
/// unless both words are in the exact share.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn pairs(xi: &[u64], xj: &[u64], rule: PairRule, pi: &mut [u32], pj: &mut [u32]) {
    let ni = _mm256_set1_epi64x(rule.n_i as i64);
    let nj = _mm256_set1_epi64x(rule.n_j as i64);
    let ti = _mm256_set1_epi64x(((1u64 << 32) % rule.n_i as u64) as i64);
    let tj = _mm256_set1_epi64x(((1u64 << 32) % rule.n_j as u64) as i64);
    let split = _mm256_set1_epi64x(rule.split as i64);
    let below = _mm256_set1_epi64x(rule.split as i64 - 1);
    let low = _mm256_set1_epi64x(0xffff_ffff);
    let one = _mm256_set1_epi64x(1);
    let pack = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    for (k, (oi, oj)) in pi
        .chunks_exact_mut(4)
        .zip(pj.chunks_exact_mut(4))
        .enumerate()
    {
        // SAFETY: the caller passes four u64 per chunk of `pi`.
        let (a, b) = unsafe {
            (
                _mm256_loadu_si256(xi.as_ptr().add(4 * k).cast()),
                _mm256_loadu_si256(xj.as_ptr().add(4 * k).cast()),
            )
        };
        let mi = _mm256_mul_epu32(a, ni);
        let mj = _mm256_mul_epu32(_mm256_srli_epi64::<32>(b), nj);
        let v = _mm256_srli_epi64::<32>(mi);
        // `PairRule::slot`: `split + (v - split) / 2` where `v >= split` (`v > split - 1`).
        let halved = _mm256_add_epi64(split, _mm256_srli_epi64::<1>(_mm256_sub_epi64(v, split)));
        let i = _mm256_blendv_epi8(v, halved, _mm256_cmpgt_epi64(v, below));
        let j = _mm256_srli_epi64::<32>(mj);
        // j >= i  <=>  !(i > j), as 64-bit lanes holding values below 2^32.
        let j = _mm256_add_epi64(j, _mm256_andnot_si256(_mm256_cmpgt_epi64(i, j), one));
        // Rejected where the low word of the product is below the threshold.
        let bad = _mm256_or_si256(
            _mm256_cmpgt_epi64(ti, _mm256_and_si256(mi, low)),
            _mm256_cmpgt_epi64(tj, _mm256_and_si256(mj, low)),
        );
        let i = _mm256_or_si256(i, bad);
        let j = _mm256_or_si256(j, bad);
        let i = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(i, pack));
        let j = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(j, pack));
        // SAFETY: `oi` and `oj` are four writable u32 each.
        unsafe {
            _mm_storeu_si128(oi.as_mut_ptr().cast(), i);
            _mm_storeu_si128(oj.as_mut_ptr().cast(), j);
        }
    }
}

/// The six unit normals of each attempt's Wiener increments (`noise[k]`) from its three
/// xoshiro outputs `x[r B + k]`, r = 0, 1, 2 (B = `noise.len()`): [`normal_pairs8`] of eight
/// attempts at a time, the portable loop's bits (`super::words`).
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(super) fn wiener_normals(x: &[u64], noise: &mut [[[f32; 3]; 2]]) {
    let b = noise.len();
    for k0 in (0..b).step_by(8) {
        let mut z = [[[0.0f32; 8]; 2]; 3];
        for (r, zr) in z.iter_mut().enumerate() {
            let (mut u, mut c) = ([0u32; 8], [0u32; 8]);
            for l in 0..8 {
                let w = x[r * b + k0 + l];
                (u[l], c[l]) = (w as u32, (w >> 32) as u32);
            }
            // SAFETY: each array is 32 readable bytes; loadu has no alignment requirement.
            *zr = unsafe {
                normal_pairs8(
                    _mm256_loadu_si256(u.as_ptr().cast()),
                    _mm256_loadu_si256(c.as_ptr().cast()),
                )
            };
        }
        for l in 0..8 {
            noise[k0 + l] = [
                [z[0][0][l], z[0][1][l], z[1][0][l]],
                [z[1][1][l], z[2][0][l], z[2][1][l]],
            ];
        }
    }
}
