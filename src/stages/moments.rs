//! Moments stage, CPU twin of `shaders/moments.wgsl`: sums of (v^2)^k, k = 1..5, the same bits
//! for any slot order, thread count or engine.
//!
//! Loop shape shared with the shader: (1) the largest x = v^2 over the particles, M (a max:
//! exact in any order); (2) from M the scale of each power; (3) one fixed-point partial sum per
//! block of slots ([`BLOCK`] per rayon task here, 256 per workgroup on the GPU: integers, so the
//! blocking does not change the bits); (4) the partials added in integers, each sum rounded to
//! f64 once.
//!
//! **Fixed point at the largest term's scale.** Let e_k be the exponent with
//! 2^(e_k - 1) <= M^k < 2^e_k, where M^k is computed in the terms' own arithmetic (x, x x,
//! (x x) x, ..., as [`Moments::add_speed2`]), so that every term t = x^k <= M^k (rounding is
//! monotonic). Each term becomes (a, b) = [`fixed::split`](t, 2^(50 - e_k), 2^50) (the first scale
//! applied as two exact factors, [`Scales::factors`]): t in units of
//! 2^(e_k - 100), |error| <= 2^(e_k - 101) <= 2^-100 M^k, with 0 <= a <= 2^50 and |b| <= 2^49, so
//! a block's lanes sum in i64 and the totals T_k in i128 (< N 2^100 < 2^127 for N < 2^27). The
//! result S_k = RN(T_k) 2^(e_k - 100) has relative error <= 2^-53 + N 2^-100 against the exact
//! sum of the f64 terms (S_k >= M^k >= 2^(e_k - 1)): f64 rounding of the exact sum, nothing more
//! (the blocked f64 sums it replaces erred by up to (256 + N / 256) 2^-53).
//!
//! **Range.** The scales must be normal numbers: every e_k in [-973, 1024], i.e. M^5 >= 2^-974 and
//! M^5 finite (M between ~2^-194 and ~2^204; a gas has M of order 10 T). M = 0 gives zero sums.
//! A NaN or infinite velocity, or M outside that range, is an error, never a sum.

use super::fixed::{self, exponent_above, ldexp, nan_max, pow2};
use crate::geometry::{Vec3, norm2};
use crate::observables::{MAX_POWER, Moments};
use anyhow::{Result, bail};
use rayon::prelude::*;

/// Particles per block (one rayon task, one fold of the i64 lanes into i128): 2^12, 2^10 terms
/// per lane, each <= 2^50.
pub const BLOCK: usize = 4096;

/// Lanes (particles at a time) of a block's sums.
const LANES: usize = 4;

/// Fraction bits below the largest term's power of two: t in units of 2^(e_k - 100).
pub const FRACTION_BITS: i32 = 100;

/// The second piece's scale, 2^50.
pub(crate) const S2: f64 = 1_125_899_906_842_624.0;

/// The scale of each power, from the largest x = v^2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scales {
    /// e_k, index k - 1: 2^(e_k - 1) <= M^k < 2^e_k.
    pub exponent: [i32; MAX_POWER],
    /// The first piece's scale 2^(50 - e_k) as two exact factors 2^h1, 2^h2 with h1 = h / 2
    /// (towards zero) and h2 = h - h1, h = 50 - e_k: the terms are scaled by both in turn, so that
    /// neither factor leaves the normal range of f32 on the GPU (the product is the same).
    pub factors: [[f64; 2]; MAX_POWER],
}

/// The two factors of 2^(50 - e) (see [`Scales::factors`]).
pub fn factors(e: i32) -> [f64; 2] {
    let h = 50 - e;
    [pow2(h / 2), pow2(h - h / 2)]
}

/// The scales for the largest x = `m` (module doc); `Ok(None)` for m = 0 (all sums are zero).
pub fn scales(m: f64) -> Result<Option<Scales>> {
    if !m.is_finite() {
        bail!("moments: the largest v^2 is {m} (a velocity is not finite; the state is broken)");
    }
    if m == 0.0 {
        return Ok(None);
    }
    let mut exponent = [0; MAX_POWER];
    let mut p = m;
    for (k, e) in exponent.iter_mut().enumerate() {
        if k > 0 {
            p *= m;
        }
        if !(p.is_finite() && p >= pow2(-974)) {
            bail!(
                "moments: the largest v^2 is {m:e}; its powers up to 5 leave the fixed-point range \
                 (M^5 in [2^-974, 2^1024), about 1e-58 <= M <= 1e61)"
            );
        }
        *e = exponent_above(p);
    }
    Ok(Some(Scales {
        exponent,
        factors: exponent.map(factors),
    }))
}

/// The largest x = v^2 (NaN if a velocity is NaN), parallel; 0 for no particles.
pub fn max_speed2(vel: &[Vec3]) -> f64 {
    vel.par_chunks(BLOCK).map(block_max).reduce(|| 0.0, nan_max)
}

/// The largest x = v^2 of a block (NaN if a velocity is NaN), through AVX2 where the processor
/// has it (a max: the same answer).
fn block_max(vel: &[Vec3]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if super::kick::uses_avx2() {
        // SAFETY: the processor has AVX2 and FMA (checked at run time just above).
        return unsafe { super::reduce_avx2::max_speed2(vel) };
    }
    vel.iter().fold(0.0, |m, v| nan_max(m, norm2(*v)))
}

/// Integer power sums: `total[k - 1]` = sum of t_k in units of 2^(e_k - 100), and the count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MomentSums {
    /// T_k, index k - 1.
    pub total: [i128; MAX_POWER],
    /// Particles summed.
    pub n: u64,
}

impl MomentSums {
    /// Add another block's sums (exact).
    pub fn merge(&mut self, o: &MomentSums) {
        for k in 0..MAX_POWER {
            self.total[k] += o.total[k];
        }
        self.n += o.n;
    }

    /// The f64 sums S_k = RN(T_k) 2^(e_k - 100).
    pub fn finish(&self, s: &Scales) -> Moments {
        let mut m = Moments {
            n: self.n,
            ..Default::default()
        };
        for k in 0..MAX_POWER {
            m.sum_v2k[k] = ldexp(self.total[k] as f64, s.exponent[k] - FRACTION_BITS);
        }
        m
    }
}

/// The five powers of x = v^2 in [`Moments::add_speed2`]'s order.
#[inline(always)]
fn powers(v: &Vec3) -> [f64; MAX_POWER] {
    let x = norm2(*v);
    let mut t = [x; MAX_POWER];
    for k in 1..MAX_POWER {
        t[k] = t[k - 1] * x;
    }
    t
}

/// Fixed-point sums of one block of at most [`BLOCK`] particles (through an AVX2 build of the
/// same loop where the processor has it: the same operations, the same bits).
pub fn block_sums(vel: &[Vec3], s: &Scales) -> MomentSums {
    #[cfg(target_arch = "x86_64")]
    if super::kick::uses_avx2() {
        // SAFETY: the processor has AVX2 and FMA (checked at run time just above).
        return unsafe { super::reduce_avx2::moment_sums(vel, s) };
    }
    block_sums_portable(vel, s)
}

/// The portable loop of [`block_sums`].
pub(crate) fn block_sums_portable(vel: &[Vec3], s: &Scales) -> MomentSums {
    debug_assert!(vel.len() <= BLOCK);
    let mut a = [[0i64; LANES]; MAX_POWER];
    let mut b = [[0i64; LANES]; MAX_POWER];
    let mut quads = vel.chunks_exact(LANES);
    for q in &mut quads {
        let x: [f64; LANES] = std::array::from_fn(|l| norm2(q[l]));
        let mut t = x;
        for k in 0..MAX_POWER {
            if k > 0 {
                for l in 0..LANES {
                    t[l] *= x[l];
                }
            }
            let [f1, f2] = s.factors[k];
            for l in 0..LANES {
                let (pa, pb) = fixed::split(t[l] * f1, f2, S2);
                a[k][l] = a[k][l].wrapping_add(pa);
                b[k][l] = b[k][l].wrapping_add(pb);
            }
        }
    }
    for v in quads.remainder() {
        let t = powers(v);
        for k in 0..MAX_POWER {
            let [f1, f2] = s.factors[k];
            let (pa, pb) = fixed::split(t[k] * f1, f2, S2);
            a[k][0] = a[k][0].wrapping_add(pa);
            b[k][0] = b[k][0].wrapping_add(pb);
        }
    }
    let mut out = MomentSums {
        n: vel.len() as u64,
        ..Default::default()
    };
    for k in 0..MAX_POWER {
        for l in 0..LANES {
            out.total[k] += ((a[k][l] as i128) << 50) + b[k][l] as i128;
        }
    }
    out
}

/// Moments of all particles (module doc): the same bits for any order and thread count.
pub fn moments(vel: &[Vec3]) -> Result<Moments> {
    if vel.len() >= 1 << 27 {
        bail!(
            "moments: N = {} exceeds the fixed-point sums' 2^27",
            vel.len()
        );
    }
    let Some(s) = scales(max_speed2(vel))? else {
        return Ok(Moments {
            n: vel.len() as u64,
            ..Default::default()
        });
    };
    let sums =
        vel.par_chunks(BLOCK)
            .map(|b| block_sums(b, &s))
            .reduce(MomentSums::default, |mut x, y| {
                x.merge(&y);
                x
            });
    Ok(sums.finish(&s))
}

#[cfg(test)]
#[path = "moments_tests.rs"]
mod tests;
