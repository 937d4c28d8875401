//! The random words of the DSMC: Philox keys every batch of [`PER_BATCH`] attempts, a fast
//! generator expands it.
//!
//! Batch b of a run's attempts is a pure function of `(key, stream, b)`: one eight-lane Philox
//! draw `draw(key, stream, b, l)`, l = 0..8, gives the 32 words that seed four xoshiro256++
//! states (Blackman-Vigna; lane l of state word c is the 64-bit pair of words 8c + 2l, +1), and
//! 32 steps of the four lanes give the 128 64-bit outputs `x[4 s + l]`: attempt k of the batch
//! uses `x[k]` (waiting time from the high word, i from the low) and `x[64 + k]` (j from the
//! high word, the acceptance uniform from the low); the tiers (`tiers.rs`), which time no
//! attempt, take 16 more steps for `x[128 + k]`, the scattering words (z from the low word, the
//! azimuth from the high) of an accepted attempt; with the continuum thermostat, 48 more steps
//! give the six unit normals of the two Wiener increments of each attempt's pair: three
//! Box-Muller pairs `(rho cos, rho sin)`, pair r of attempt k from `x[(2 + r) 64 + k]` (U of
//! `rho = sqrt(-2 ln U)` from the low word, the angle's uniform from the high, the kicks'
//! conversions), particle 0 taking pair 0 and the first of pair 1, particle 1 the second of
//! pair 1 and pair 2 (each pair's two normals are independent). A resumed run regenerates the
//! batch of its attempt counter and starts inside it, so the counters stay the whole generator
//! state. The scattering direction of an accepted attempt k uses words 0 and 1 of
//! `draw(key, DsmcScatter, b, k)`, drawn eight accepted attempts at a time.

use super::{Batch, DsmcConfig, PER_BATCH, PairRule, open_unit_f32, pick, prefetch, unit};
use crate::philox::{self, Stream};
use crate::stages::kick::centered_uniform_f32;
use crate::stages::normal::{ln_unit, sincos_turns};

const B: usize = PER_BATCH as usize;

/// Eight Philox lanes at one `(key, stream, step)`: AVX2 where the processor has it, else the
/// portable lanes (the same bits).
pub(super) struct Lanes {
    key: u64,
    stream: Stream,
    step: u64,
    #[cfg(target_arch = "x86_64")]
    avx2: Option<philox::avx2::Philox8>,
}

impl Lanes {
    #[inline(always)]
    pub(super) fn new(key: u64, stream: Stream, step: u64) -> Self {
        Self {
            key,
            stream,
            step,
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the processor has AVX2 (checked at run time in the same expression).
            avx2: crate::stages::kick::uses_avx2()
                .then(|| unsafe { philox::avx2::Philox8::new(key, stream, step) }),
        }
    }

    /// `out[w][l] == philox::draw(key, stream, step, ids[l])[w]`.
    #[inline(always)]
    pub(super) fn draw(&self, ids: &[u32; 8]) -> [[u32; 8]; 4] {
        #[cfg(target_arch = "x86_64")]
        if let Some(p) = &self.avx2 {
            // SAFETY: `avx2` exists only where the processor has AVX2.
            return unsafe { p.draw_array(ids) };
        }
        philox::draw_lanes(self.key, self.stream, self.step, ids)
    }
}

/// One step of four xoshiro256++ lanes (state word c of lane l in `s[c][l]`).
#[inline(always)]
fn xoshiro_step(s: &mut [[u64; 4]; 4]) -> [u64; 4] {
    let mut out = [0u64; 4];
    for l in 0..4 {
        out[l] = s[0][l]
            .wrapping_add(s[3][l])
            .rotate_left(23)
            .wrapping_add(s[0][l]);
        let t = s[1][l] << 17;
        s[2][l] ^= s[0][l];
        s[3][l] ^= s[1][l];
        s[1][l] ^= s[2][l];
        s[0][l] ^= s[3][l];
        s[2][l] ^= t;
        s[3][l] = s[3][l].rotate_left(45);
    }
    out
}

/// Draw and decode the attempts of `batch` into `b` (module doc), their pairs by `rule` over
/// the slots of `vel`, and prefetch their pairs' velocities.
#[inline(always)]
pub(super) fn decode<T>(config: &DsmcConfig, batch: u64, vel: &[T], rule: PairRule, b: &mut Batch) {
    decode_with(
        config,
        batch,
        vel,
        rule,
        b,
        crate::stages::kick::uses_avx2(),
    );
}

/// [`decode`] through the AVX2 kernels (`words_avx2.rs`) or the portable loops: the same bits
/// (the unit tests compare them).
#[inline(always)]
pub(super) fn decode_with<T>(
    config: &DsmcConfig,
    batch: u64,
    vel: &[T],
    rule: PairRule,
    b: &mut Batch,
    avx2: bool,
) {
    let seed = Lanes::new(config.key, config.stream, batch).draw(&[0, 1, 2, 3, 4, 5, 6, 7]);
    let mut s = [[0u64; 4]; 4];
    for (c, sc) in s.iter_mut().enumerate() {
        for (l, x) in sc.iter_mut().enumerate() {
            // Words 8c + 2l and 8c + 2l + 1 of the 32 (word w is word w % 4 of lane w / 4).
            let w = |m: usize| u64::from(seed[m % 4][m / 4]);
            *x = w(8 * c + 2 * l) | (w(8 * c + 2 * l + 1) << 32);
        }
    }
    // The all-zero state is xoshiro's one fixed point (a 2^-256 chance).
    let zero: [bool; 4] = std::array::from_fn(|l| s.iter().all(|c| c[l] == 0));
    for (l, z) in zero.into_iter().enumerate() {
        if z {
            s[0][l] = 1;
        }
    }
    // Two outputs per attempt, three more with the continuum thermostat.
    let x = &mut b.words;
    // Two outputs per attempt; three more with the continuum thermostat; one more for the
    // tiers' scattering words (`tiers::scatter_words`).
    let used = if config.diffusion.is_some() {
        5 * B
    } else if !rule.timed {
        3 * B
    } else {
        2 * B
    };
    let avx2 = avx2 && cfg!(target_arch = "x86_64");
    if avx2 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe {
            super::words_avx2::xoshiro_steps(&mut s, &mut x[..used])
        };
    } else {
        for chunk in x[..used].chunks_exact_mut(4) {
            chunk.copy_from_slice(&xoshiro_step(&mut s));
        }
    }
    if config.diffusion.is_some() {
        if avx2 {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the processor has AVX2 and FMA (`uses_avx2` checks both).
            unsafe {
                super::words_avx2::wiener_normals(&x[2 * B..5 * B], &mut b.noise)
            };
        } else {
            for k in 0..B {
                let z = [0, 1, 2].map(|r| normal_pair(x[(2 + r) * B + k]));
                b.noise[k] = [[z[0][0], z[0][1], z[1][0]], [z[1][1], z[2][0], z[2][1]]];
            }
        }
    }
    if avx2 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the processor has AVX2 and FMA (`uses_avx2` checks both).
        unsafe {
            use super::words_avx2::{pairs, waits_and_accepts};
            if rule.timed {
                waits_and_accepts::<true>(&x[..B], &x[B..2 * B], &mut b.wait, &mut b.accept);
            } else {
                waits_and_accepts::<false>(&x[..B], &x[B..2 * B], &mut b.wait, &mut b.accept);
            }
            pairs(&x[..B], &x[B..2 * B], rule, &mut b.pi, &mut b.pj);
        }
        // Without a branch: a null attempt's slot `u32::MAX` gives an address outside `vel`,
        // which a prefetch ignores (it never faults).
        let base = vel.as_ptr();
        for (&i, &j) in b.pi.iter().zip(&b.pj) {
            prefetch_any(base.wrapping_add(i as usize));
            prefetch_any(base.wrapping_add(j as usize));
        }
        return;
    }
    // Element-wise loops, so that they vectorise.
    for (w, &u) in b.wait.iter_mut().zip(&x[..B]).filter(|_| rule.timed) {
        *w = -f64::from(ln_unit(open_unit_f32((u >> 32) as u32)));
    }
    for (a, &u) in b.accept.iter_mut().zip(&x[B..]) {
        *a = unit(u as u32);
    }
    for k in 0..B {
        let (i, ok_i) = pick(x[k] as u32, rule.n_i);
        let i = rule.slot(i);
        let (j, ok_j) = pick((x[B + k] >> 32) as u32, rule.n_j);
        let j = j + usize::from(j >= i);
        (b.pi[k], b.pj[k]) = if ok_i & ok_j {
            prefetch(vel, i);
            prefetch(vel, j);
            (i as u32, j as u32)
        } else {
            (u32::MAX, u32::MAX)
        };
    }
}

/// The Box-Muller pair `(rho cos, rho sin)` of a xoshiro output: `rho = sqrt(-2 ln U)`, U
/// from the low word, the angle `2 pi C`, C from the high word (the first two normals of
/// [`crate::stages::normal::box_muller`]).
#[inline(always)]
fn normal_pair(w: u64) -> [f32; 2] {
    let rho = (-2.0 * ln_unit(open_unit_f32(w as u32))).sqrt();
    let (s, c) = sincos_turns(centered_uniform_f32((w >> 32) as u32));
    [rho * c, rho * s]
}

/// The scattering words (z, azimuth) of a batch's accepted attempts, by attempt.
pub(super) struct ScatterWords {
    lanes: Lanes,
    words: [[u32; 2]; B],
    /// Attempts whose words are in `words`.
    valid: u64,
}

impl ScatterWords {
    #[inline(always)]
    pub(super) fn new(key: u64, batch: u64) -> Self {
        Self {
            lanes: Lanes::new(key, Stream::DsmcScatter, batch),
            words: [[0; 2]; B],
            valid: 0,
        }
    }

    /// Draw the words of the attempts in `mask`, eight lanes at a time.
    #[inline(always)]
    pub(super) fn draw(&mut self, mask: u64) {
        let mut rest = mask & !self.valid;
        while rest != 0 {
            let mut ids = [0u32; 8];
            let mut used = 0;
            while rest != 0 && used < 8 {
                ids[used] = rest.trailing_zeros();
                rest &= rest - 1;
                used += 1;
            }
            for l in used..8 {
                ids[l] = ids[0];
            }
            let w = self.lanes.draw(&ids);
            for l in 0..used {
                self.words[ids[l] as usize] = [w[0][l], w[1][l]];
                self.valid |= 1 << ids[l];
            }
        }
    }

    /// The words of attempt k (drawn now if they were not).
    #[inline(always)]
    pub(super) fn get(&mut self, k: usize) -> [u32; 2] {
        if self.valid & (1 << k) == 0 {
            self.draw(1 << k);
        }
        self.words[k]
    }
}

/// Ask for the cache lines of the velocity (or record) at `p`: the line of its first and, unless
/// it is aligned to its size (a 32-byte record never straddles two lines), of its last byte.
/// `p` need not point into the slice: a prefetch never faults.
#[inline(always)]
fn prefetch_any<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = p.cast::<i8>();
        // SAFETY: prefetches never fault, whatever the address.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            if align_of::<T>() < size_of::<T>() {
                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(size_of::<T>() - 1));
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
