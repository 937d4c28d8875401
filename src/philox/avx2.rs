//! Philox4x32-10 on eight lanes of AVX2 registers (x86-64), bit for bit [`super::draw`] lane by
//! lane.
//!
//! A kick draws `(seed, Stream::Kick, step, id)` for many ids: only counter word 0 differs between
//! lanes. [`Philox8::new`] keeps the ten round keys as vectors, and the products of the first two
//! rounds that do not depend on the id (round 1's M1 c2 and round 2's M0 c0 are the same in every
//! lane), so a batch costs 18 of the 20 lane-wise 32x32 -> 64 products, each `vpmuludq` on four
//! lanes (even and odd lanes separately).
//!
//! Every function here needs AVX2: call them only after `is_x86_feature_detected!("avx2")`.

use super::{M0, M1, Stream, W0, W1};
use std::arch::x86_64::*;

/// Per-lane (hi, lo) words of the 64-bit products m * a (m broadcast in the low word of each
/// 64-bit lane).
#[inline]
#[target_feature(enable = "avx2")]
fn mulhilo(a: __m256i, m: __m256i) -> (__m256i, __m256i) {
    // vpmuludq reads the low word of each 64-bit lane: the even lanes as they are, the odd ones
    // shifted down. One of the three moves is a word shuffle (vpshufd, port 5), the others shifts
    // (ports 0 and 1, with the products), to spread the work over the ports.
    const ODD_DOWN: i32 = 0b11_11_01_01; // words (1, 1, 3, 3) of each half
    let even = _mm256_mul_epu32(a, m); // lanes 0, 2, 4, 6
    let odd = _mm256_mul_epu32(_mm256_srli_epi64::<32>(a), m); // lanes 1, 3, 5, 7
    let hi = _mm256_blend_epi32::<0b1010_1010>(_mm256_shuffle_epi32::<ODD_DOWN>(even), odd);
    let lo = _mm256_blend_epi32::<0b1010_1010>(even, _mm256_slli_epi64::<32>(odd));
    (hi, lo)
}

/// The counter-independent part of a batch of draws at one `(seed, stream, step)`.
#[derive(Clone, Copy, Debug)]
pub struct Philox8 {
    /// Round keys (words 0 and 1) of rounds 3..=10, broadcast.
    keys: [[__m256i; 2]; 8],
    /// Round 1, word 2 before the product: stream ^ k1 of round 1.
    r1_xor: __m256i,
    /// Round 2, word 0 after the product: (round 1's word 1) ^ k0 of round 2.
    r2_xor0: __m256i,
    /// Round 2, word 2 after the product: hi(M0 (round 1's word 0)) ^ k1 of round 2.
    r2_xor2: __m256i,
    /// Round 2, word 3: lo(M0 (round 1's word 0)).
    r2_lo: __m256i,
    m0: __m256i,
    m1: __m256i,
}

impl Philox8 {
    /// Precompute the keys and the lane-invariant products for `(seed, stream, step)`.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[target_feature(enable = "avx2")]
    pub fn new(seed: u64, stream: Stream, step: u64) -> Self {
        let (mut k0, mut k1) = (seed as u32, (seed >> 32) as u32);
        let mut scalar = [[0u32; 2]; 10];
        for kr in &mut scalar {
            *kr = [k0, k1];
            k0 = k0.wrapping_add(W0);
            k1 = k1.wrapping_add(W1);
        }
        let (c1, c2) = (step as u32, (step >> 32) as u32);
        // Round 1: p1 = M1 c2 is the same in every lane, so are output words 0 and 1.
        let p1 = (M1 as u64) * (c2 as u64);
        let r1 = [((p1 >> 32) as u32) ^ c1 ^ scalar[0][0], p1 as u32];
        // Round 2: p0 = M0 (round 1's word 0), the same in every lane.
        let p0 = (M0 as u64) * (r1[0] as u64);
        let b = |x: u32| _mm256_set1_epi32(x as i32);
        Self {
            keys: std::array::from_fn(|r| [b(scalar[r + 2][0]), b(scalar[r + 2][1])]),
            r1_xor: b(stream as u32 ^ scalar[0][1]),
            r2_xor0: b(r1[1] ^ scalar[1][0]),
            r2_xor2: b(((p0 >> 32) as u32) ^ scalar[1][1]),
            r2_lo: b(p0 as u32),
            m0: _mm256_set1_epi64x(M0 as i64),
            m1: _mm256_set1_epi64x(M1 as i64),
        }
    }

    /// The four words of eight lanes with counter word 0 = `ids` (the other counter words and the
    /// key as given to [`Philox8::new`]): `out[w]` holds word w of lanes 0..8.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn draw(&self, ids: __m256i) -> [__m256i; 4] {
        let mut c = self.first_two(ids);
        for kr in &self.keys {
            let (hi0, lo0) = mulhilo(c[0], self.m0);
            let (hi1, lo1) = mulhilo(c[2], self.m1);
            c = [
                _mm256_xor_si256(_mm256_xor_si256(hi1, c[1]), kr[0]),
                lo1,
                _mm256_xor_si256(_mm256_xor_si256(hi0, c[3]), kr[1]),
                lo0,
            ];
        }
        c
    }

    /// Rounds 1 and 2, with their lane-invariant products precomputed.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn first_two(&self, ids: __m256i) -> [__m256i; 4] {
        // Round 1: c = (id, step_lo, step_hi, stream).
        let (hi0, lo0) = mulhilo(ids, self.m0);
        let w2 = _mm256_xor_si256(hi0, self.r1_xor);
        // Round 2: c = (invariant, invariant, w2, lo0).
        let (hi1, lo1) = mulhilo(w2, self.m1);
        [
            _mm256_xor_si256(hi1, self.r2_xor0),
            lo1,
            _mm256_xor_si256(lo0, self.r2_xor2),
            self.r2_lo,
        ]
    }

    /// [`Philox8::draw`] on two independent sets of eight ids, rounds interleaved: one batch is
    /// a chain of ten dependent rounds (~9 cycles each), so two in flight nearly double the
    /// throughput.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn draw2(&self, ids_a: __m256i, ids_b: __m256i) -> [[__m256i; 4]; 2] {
        let mut c = [self.first_two(ids_a), self.first_two(ids_b)];
        for kr in &self.keys {
            for cb in &mut c {
                let (hi0, lo0) = mulhilo(cb[0], self.m0);
                let (hi1, lo1) = mulhilo(cb[2], self.m1);
                *cb = [
                    _mm256_xor_si256(_mm256_xor_si256(hi1, cb[1]), kr[0]),
                    lo1,
                    _mm256_xor_si256(_mm256_xor_si256(hi0, cb[3]), kr[1]),
                    lo0,
                ];
            }
        }
        c
    }

    /// [`Philox8::draw`] on eight ids in memory, the words stored lane by lane:
    /// `out[w][l] == draw(seed, stream, step, ids[l])[w]`.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[target_feature(enable = "avx2")]
    pub fn draw_array(&self, ids: &[u32; 8]) -> [[u32; 8]; 4] {
        // SAFETY: `ids` is 32 readable bytes; loadu has no alignment requirement.
        let v = unsafe { _mm256_loadu_si256(ids.as_ptr().cast()) };
        let w = self.draw(v);
        let mut out = [[0u32; 8]; 4];
        for (o, x) in out.iter_mut().zip(w) {
            // SAFETY: `o` is 32 writable bytes; storeu has no alignment requirement.
            unsafe { _mm256_storeu_si256(o.as_mut_ptr().cast(), x) };
        }
        out
    }
}
