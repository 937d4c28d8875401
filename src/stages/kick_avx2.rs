//! The kick of one block, and its fused COM sum, on AVX2 + FMA (x86-64): bit for bit the
//! portable loop of [`super::kick`].
//!
//! Eight slots at a time: [`Philox8`] draws their words, the uniform law turns words 0..2 into
//! A xi_c = RN(i (A 2^-32)) with i = w ^ 2^31 read as an i32 (the same number as
//! RN(A centered_uniform(w)): A 2^-32 is exact), interleaved into the velocities' order
//! (x0 y0 z0 x1 | y1 z1 x2 y2 | ...) by `vpermd` before the conversion; the Gaussian law goes
//! through the scalar [`gaussian_xi`] lane by lane. The sum is [`ComLanes4`]'s, on the kicked
//! velocities while they are in registers.

use super::com::{ComLanes, ComSum};
use super::kick::gaussian_xi;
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

/// The deltas A xi of the Gaussian law, lane by lane through the scalar Box-Muller.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn gaussian_deltas(w: &[__m256i; 4], amplitude: f64) -> [__m256d; 6] {
    let mut words = [[0u32; 8]; 4];
    for (o, x) in words.iter_mut().zip(w) {
        // SAFETY: `o` is 32 writable bytes; storeu has no alignment requirement.
        unsafe { _mm256_storeu_si256(o.as_mut_ptr().cast(), *x) };
    }
    let mut d = [0.0f64; 24];
    for l in 0..8 {
        let x = gaussian_xi([words[0][l], words[1][l], words[2][l], words[3][l]]);
        for c in 0..3 {
            d[3 * l + c] = amplitude * x[c];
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
