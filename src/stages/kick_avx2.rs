//! The kick of one block, and its fused COM sum, on AVX2 + FMA (x86-64): bit for bit the
//! portable loop of [`super::kick`].
//!
//! Eight slots at a time: [`Philox8`] draws their words, the uniform law turns words 0..2 into
//! A xi_c = RN(i (A 2^-32)) with i = w ^ 2^31 read as an i32 (the same number as
//! RN(A centered_uniform(w)): A 2^-32 is exact), interleaved into the velocities' order
//! (x0 y0 z0 x1 | y1 z1 x2 y2 | ...) by `vpermd` before the conversion; the Gaussian law runs
//! [`normal::box_muller`]'s operations on eight f32 lanes. The sum is [`ComLanes4`]'s, on the kicked
//! velocities while they are in registers.

use super::com::{ComLanes, ComSum};
use super::normal;
use super::reduce_avx2::{ComLanes4, load_pd, load_si, store_pd};
use super::{KickParams, NoiseLaw};
use crate::geometry::Vec3;
use crate::philox::avx2::Philox8;
use crate::philox::{self, Stream};
use std::arch::x86_64::*;

/// Whether this processor runs the kernel (AVX2 and FMA).
pub fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Interleave words 0..2 of eight lanes (a, b, c) into the velocities' component order and
/// convert: six vectors of four f64, `out[j]` = flat components 4j..4j + 4 of the 8 particles.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn uniform_deltas(w: &[__m256i; 4], scale: __m256d) -> [__m256d; 6] {
    let flip = _mm256_set1_epi32(i32::MIN);
    let (a, b, c) = (
        _mm256_xor_si256(w[0], flip),
        _mm256_xor_si256(w[1], flip),
        _mm256_xor_si256(w[2], flip),
    );
    // Output u32 j of group g is component (8g + j) % 3 of particle (8g + j) / 3.
    let group = |idx: __m256i| {
        (
            _mm256_permutevar8x32_epi32(a, idx),
            _mm256_permutevar8x32_epi32(b, idx),
            _mm256_permutevar8x32_epi32(c, idx),
        )
    };
    let (pa, pb, pc) = group(_mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2));
    let o0 = _mm256_blend_epi32::<0b0010_0100>(_mm256_blend_epi32::<0b1001_0010>(pa, pb), pc);
    let (pa, pb, pc) = group(_mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5));
    let o1 = _mm256_blend_epi32::<0b0010_0100>(_mm256_blend_epi32::<0b1001_0010>(pc, pa), pb);
    let (pa, pb, pc) = group(_mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7));
    let o2 = _mm256_blend_epi32::<0b1001_0010>(_mm256_blend_epi32::<0b0100_1001>(pa, pb), pc);
    let cvt = |o: __m256i| {
        (
            _mm256_mul_pd(_mm256_cvtepi32_pd(_mm256_castsi256_si128(o)), scale),
            _mm256_mul_pd(_mm256_cvtepi32_pd(_mm256_extracti128_si256::<1>(o)), scale),
        )
    };
    let (d0, d1) = cvt(o0);
    let (d2, d3) = cvt(o1);
    let (d4, d5) = cvt(o2);
    [d0, d1, d2, d3, d4, d5]
}

/// `ln_unit` of eight lanes: [`normal::ln_unit`]'s operations, lane by lane the same bits.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn ln_unit8(x: __m256) -> __m256 {
    let bits = _mm256_castps_si256(x);
    let e = _mm256_cvtepi32_ps(_mm256_sub_epi32(
        _mm256_srli_epi32::<23>(bits),
        _mm256_set1_epi32(126),
    ));
    let m0 = _mm256_castsi256_ps(_mm256_or_si256(
        _mm256_and_si256(bits, _mm256_set1_epi32(0x007f_ffff)),
        _mm256_set1_epi32(0x3f00_0000),
    ));
    let one = _mm256_set1_ps(1.0);
    let small = _mm256_cmp_ps::<_CMP_LT_OQ>(m0, _mm256_set1_ps(normal::SQRT_HALF));
    // e - 1 where small, e - 0 (the same bits) elsewhere.
    let e = _mm256_sub_ps(e, _mm256_and_ps(small, one));
    let m = _mm256_blendv_ps(
        _mm256_sub_ps(m0, one),
        _mm256_sub_ps(_mm256_add_ps(m0, m0), one),
        small,
    );
    let z = _mm256_mul_ps(m, m);
    let mut p = _mm256_set1_ps(normal::LOG_P[0]);
    for &c in &normal::LOG_P[1..] {
        p = _mm256_fmadd_ps(p, m, _mm256_set1_ps(c));
    }
    let mut y = _mm256_mul_ps(_mm256_mul_ps(p, m), z);
    y = _mm256_fmadd_ps(e, _mm256_set1_ps(normal::LN2_LO), y);
    y = _mm256_fmadd_ps(_mm256_set1_ps(-0.5), z, y);
    _mm256_fmadd_ps(e, _mm256_set1_ps(normal::LN2_HI), _mm256_add_ps(m, y))
}

/// `sincos_turns` of eight lanes: [`normal::sincos_turns`]'s operations, the same bits.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn sincos_turns8(c: __m256) -> (__m256, __m256) {
    let q = _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm256_mul_ps(
        _mm256_set1_ps(4.0),
        c,
    ));
    let r = _mm256_sub_ps(c, _mm256_mul_ps(_mm256_set1_ps(0.25), q));
    let x = _mm256_mul_ps(_mm256_set1_ps(std::f32::consts::TAU), r);
    let z = _mm256_mul_ps(x, x);
    let k = |c: &[f32; 3]| {
        _mm256_fmadd_ps(
            _mm256_fmadd_ps(_mm256_set1_ps(c[0]), z, _mm256_set1_ps(c[1])),
            z,
            _mm256_set1_ps(c[2]),
        )
    };
    let s = _mm256_fmadd_ps(_mm256_mul_ps(k(&normal::SIN_P), z), x, x);
    let co = _mm256_fmadd_ps(
        _mm256_mul_ps(k(&normal::COS_P), z),
        z,
        _mm256_fmadd_ps(_mm256_set1_ps(-0.5), z, _mm256_set1_ps(1.0)),
    );
    // Quadrant q & 3: 0 (s, c), 1 (c, -s), 2 (-s, -c), 3 (-c, s).
    let qi = _mm256_cvtps_epi32(q);
    let bit = |v: __m256i, b: i32| {
        let m = _mm256_and_si256(v, _mm256_set1_epi32(b));
        _mm256_castsi256_ps(_mm256_cmpeq_epi32(m, _mm256_set1_epi32(b)))
    };
    let swap = bit(qi, 1);
    let sin_neg = bit(qi, 2);
    let cos_neg = bit(_mm256_add_epi32(qi, _mm256_set1_epi32(1)), 2);
    let sign = _mm256_set1_ps(-0.0);
    let sin = _mm256_xor_ps(_mm256_blendv_ps(s, co, swap), _mm256_and_ps(sin_neg, sign));
    let cos = _mm256_xor_ps(_mm256_blendv_ps(co, s, swap), _mm256_and_ps(cos_neg, sign));
    (sin, cos)
}

/// [`super::kick::open_unit_f32`] of eight words: RN(u) as hi 2^16 + lo (both exact, one
/// rounding in the sum, as the scalar conversion), then (RN(u) + 1) 2^-32.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn open_unit8(w: __m256i) -> __m256 {
    let hi = _mm256_cvtepi32_ps(_mm256_srli_epi32::<16>(w));
    let lo = _mm256_cvtepi32_ps(_mm256_and_si256(w, _mm256_set1_epi32(0xffff)));
    let u = _mm256_fmadd_ps(hi, _mm256_set1_ps(65536.0), lo);
    _mm256_mul_ps(
        _mm256_add_ps(u, _mm256_set1_ps(1.0)),
        _mm256_set1_ps(1.0 / 4_294_967_296.0),
    )
}

/// [`super::kick::centered_uniform_f32`] of eight words.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn centered8(w: __m256i) -> __m256 {
    _mm256_mul_ps(
        _mm256_cvtepi32_ps(_mm256_xor_si256(w, _mm256_set1_epi32(i32::MIN))),
        _mm256_set1_ps(1.0 / 4_294_967_296.0),
    )
}

/// The three unit normals of each of eight lanes of words `w` (`xs[c][l]`): [`normal::box_muller`]
/// on eight lanes at once, the same bits (also the DSMC's Wiener increments).
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn normals8(w: &[__m256i; 4]) -> [[f32; 8]; 3] {
    let m2 = _mm256_set1_ps(-2.0);
    let rho = _mm256_sqrt_ps(_mm256_mul_ps(m2, ln_unit8(open_unit8(w[0]))));
    let (s, c) = sincos_turns8(centered8(w[1]));
    let rho2 = _mm256_sqrt_ps(_mm256_mul_ps(m2, ln_unit8(open_unit8(w[2]))));
    let (_, c2) = sincos_turns8(centered8(w[3]));
    let mut xs = [[0.0f32; 8]; 3];
    for (o, v) in xs.iter_mut().zip([
        _mm256_mul_ps(rho, c),
        _mm256_mul_ps(rho, s),
        _mm256_mul_ps(rho2, c2),
    ]) {
        // SAFETY: `o` is 32 writable bytes; storeu has no alignment requirement.
        unsafe { _mm256_storeu_ps(o.as_mut_ptr(), v) };
    }
    xs
}

/// Box-Muller pairs of eight lanes: `(rho cos, rho sin)` with `rho = sqrt(-2 ln U)` of word
/// `u[l]` and the angle `2 pi C` of word `c[l]`, `out[0][l]`, `out[1][l]`: the first two
/// normals of [`normal::box_muller`], lane by lane the same bits (the DSMC's Wiener increments,
/// `src/dsmc/words.rs`).
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn normal_pairs8(u: __m256i, c: __m256i) -> [[f32; 8]; 2] {
    let rho = _mm256_sqrt_ps(_mm256_mul_ps(_mm256_set1_ps(-2.0), ln_unit8(open_unit8(u))));
    let (s, co) = sincos_turns8(centered8(c));
    let mut out = [[0.0f32; 8]; 2];
    // SAFETY: each row is 32 writable bytes; storeu has no alignment requirement.
    unsafe {
        _mm256_storeu_ps(out[0].as_mut_ptr(), _mm256_mul_ps(rho, co));
        _mm256_storeu_ps(out[1].as_mut_ptr(), _mm256_mul_ps(rho, s));
    }
    out
}

/// The deltas A xi of the Gaussian law: [`normal::box_muller`] on eight lanes at once (the
/// same bits as the scalar [`super::kick::gaussian_xi`]), then A (xi as f64) in the
/// velocities' order.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn gaussian_deltas(w: &[__m256i; 4], amplitude: f64) -> [__m256d; 6] {
    let xs = normals8(w);
    let mut d = [0.0f64; 24];
    for l in 0..8 {
        for c in 0..3 {
            d[3 * l + c] = amplitude * xs[c][l] as f64;
        }
    }
    // SAFETY: `d` holds 24 f64, read in six groups of four.
    std::array::from_fn(|j| unsafe { _mm256_loadu_pd(d.as_ptr().add(4 * j)) })
}

/// Kick one block of at most [`super::com::BLOCK`] slots; with `SUM`, return the fixed-point
/// sum of the kicked velocities (else an empty sum).
#[target_feature(enable = "avx2,fma")]
pub fn block<const SUM: bool>(vel: &mut [Vec3], ids: &[u32], p: &KickParams) -> ComSum {
    assert_eq!(vel.len(), ids.len(), "ids and velocities differ in length");
    debug_assert!(vel.len() <= super::com::BLOCK);
    let ph = Philox8::new(p.seed, Stream::Kick, p.step);
    let scale = p.amplitude * (1.0 / 4_294_967_296.0);
    let exact = scale * 4_294_967_296.0 == p.amplitude;
    let uniform = p.noise == NoiseLaw::Uniform && exact;
    let scale_v = _mm256_set1_pd(scale);
    let mut lanes = ComLanes4::new();
    let batches = vel.len() / 8;
    let base = vel.as_mut_ptr().cast::<f64>();
    // Two batches at a time (their Philox rounds interleaved); a last odd one is drawn twice.
    let mut k = 0;
    while k < batches {
        let two = k + 1 < batches;
        // SAFETY: slots 8k..8k + 8 (and 8k + 8..8k + 16 if `two`) exist: 8 (16) ids.
        let ia = unsafe { load_si(ids.as_ptr().add(8 * k)) };
        let ib = if two {
            unsafe { load_si(ids.as_ptr().add(8 * k + 8)) }
        } else {
            ia
        };
        let ws = ph.draw2(ia, ib);
        for (i, w) in ws.iter().enumerate().take(1 + usize::from(two)) {
            let d = if uniform {
                uniform_deltas(w, scale_v)
            } else {
                gaussian_like(w, p)
            };
            for (j, dj) in d.iter().enumerate() {
                // SAFETY: slot batch k + i exists: 24 f64 from base + 24 (k + i).
                let ptr = unsafe { base.add(24 * (k + i) + 4 * j) };
                let v = _mm256_add_pd(unsafe { load_pd(ptr) }, *dj);
                unsafe { store_pd(ptr, v) };
                if SUM {
                    lanes.add(j % 3, v);
                }
            }
            lanes.terms += 2;
        }
        k += 1 + usize::from(two);
    }
    let mut s = ComSum::zero(0);
    if SUM {
        lanes.fold(&mut s);
        s.n = 8 * batches;
    }
    // The last len % 8 slots, one scalar draw each.
    let mut rest = ComLanes::new(0);
    for (v, &id) in vel[8 * batches..].iter_mut().zip(&ids[8 * batches..]) {
        let x = super::kick::law_xi(p.noise, philox::draw(p.seed, Stream::Kick, p.step, id));
        for c in 0..3 {
            v[c] += p.amplitude * x[c];
        }
        if SUM {
            rest.add1(v);
        }
    }
    if SUM {
        s.merge(&rest.fold());
    }
    s
}

/// The deltas of a law other than the fast uniform one (the Gaussian; or the uniform one with an
/// amplitude so small that A 2^-32 is not exact), lane by lane through the scalar xi.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn gaussian_like(w: &[__m256i; 4], p: &KickParams) -> [__m256d; 6] {
    match p.noise {
        // (Matched arrives here as Gaussian: kick::dispatch runs KickParams::kernel_form.)
        NoiseLaw::Gaussian | NoiseLaw::Matched => gaussian_deltas(w, p.amplitude),
        NoiseLaw::Uniform => {
            let mut words = [[0u32; 8]; 4];
            for (o, x) in words.iter_mut().zip(w) {
                // SAFETY: `o` is 32 writable bytes.
                unsafe { _mm256_storeu_si256(o.as_mut_ptr().cast(), *x) };
            }
            let mut d = [0.0f64; 24];
            for l in 0..8 {
                let x = super::kick::uniform_xi([words[0][l], words[1][l], words[2][l], 0]);
                for c in 0..3 {
                    d[3 * l + c] = p.amplitude * x[c];
                }
            }
            // SAFETY: `d` holds 24 f64.
            std::array::from_fn(|j| unsafe { _mm256_loadu_pd(d.as_ptr().add(4 * j)) })
        }
    }
}
