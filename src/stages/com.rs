//! Centre-of-mass reset, CPU twin of `shaders/com.wgsl`, with a sum that does not depend on the
//! order of the slots, the thread count or the engine.
//!
//! Loop shape shared with the shader: (1) one fixed-point sum of v per block of slots (here
//! [`BLOCK`] slots per rayon task, on the GPU 256 per workgroup: integers, so the blocking does
//! not change the bits); (2) the block sums added (integers, any order) and the mean rounded
//! once; (3) the mean subtracted from every particle.
//!
//! **Fixed point.** Each component v_c becomes q(v_c) = a 2^48 + b, the pieces of
//! `split` (`src/stages/fixed.rs`) at scales 2^32 and 2^48: v_c in units of 2^-80, rounded to nearest, exact for
//! |v_c| >= 2^-28 (53-bit significands) and within 2^-81 below. For |v_c| < [`V_FAST`] = 2^16,
//! |a| <= 2^48 and |b| <= 2^47, so the 2^14 terms of a lane within a block fit an i64; blocks fold
//! into i128 totals T_c, |T_c| < N 2^96 < 2^127 for N < 2^31. The mean is
//! m_c = RN(RN(T_c) 2^-80 / N): within 2 rounding errors (2^-52 relative) of the exact mean of
//! the fixed-point values, which is within 2^-81 of the exact mean of the f64 velocities.
//!
//! **Range.** The scale 2^-80 serves when V, the largest |v_c| of the particles, lies in
//! [[`V_FINE`], [`V_FAST`]) = [2^-28, 2^16): below, 2^-80 would be coarser than f64 rounding at
//! V; at or above, the pieces could overflow. Outside (never in a heated run, where V is a few
//! thermal speeds and one kick alone is ~1e-2) the sum is redone at the scale 2^-(80 + k) with
//! V 2^k in [2^15, 2^16), as exact. V is a max, so which scale is used does not depend on the
//! order either. A velocity that is not finite, or V < 2^-1000, is an error, never a mean.

use super::fixed::{self, exponent_above, ldexp, pow2};
use crate::geometry::Vec3;
use anyhow::{Result, bail, ensure};
use rayon::prelude::*;

/// Particles per block (one rayon task, one fold of the i64 lanes into i128): 2^12, so a lane
/// takes at most 2^10 terms, well inside its 2^14.
pub const BLOCK: usize = 4096;

/// Upper end of the fast scale's range: every |v_c| < 2^16.
pub const V_FAST: f64 = 65_536.0;

/// Lower end of the fast scale's range for the largest |v_c|: 2^-28, where the 2^-80 resolution
/// equals f64 rounding (2^-53 relative).
pub const V_FINE: f64 = 1.0 / 268_435_456.0;

/// Fraction bits of the fast scale: v in units of 2^-80.
pub const FRACTION_BITS: i32 = 80;

/// The first piece's scale, 2^32.
pub(crate) const S1: f64 = 4_294_967_296.0;
/// The second piece's scale, 2^48.
pub(crate) const S2: f64 = 281_474_976_710_656.0;

/// Flat lanes of the accumulator: the 12 components of 4 particles, lane j holding component
/// j % 3 (12 f64 = 3 AVX2 or 6 SSE registers).
const FLAT: usize = 12;

/// An exact, order-independent sum of velocities (m = 1: the total momentum) in fixed point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ComSum {
    /// Sum over particles of q(v_c 2^shift), per component, in units of 2^-(80 + shift).
    pub total: [i128; 3],
    /// High 32 bits of the largest |v_c| seen (an integer max of the bits of |v_c|: a NaN or an
    /// infinity gives 0x7ff00000 or more): decides whether the scale was right.
    pub vmax_hi: u32,
    /// Particles summed.
    pub n: usize,
    /// Extra scale k: the velocities were multiplied by 2^k before the split (0: the fast
    /// scale).
    pub shift: i32,
}

impl ComSum {
    /// The empty sum at scale 2^-(80 + `shift`).
    pub fn zero(shift: i32) -> Self {
        Self {
            total: [0; 3],
            vmax_hi: 0,
            n: 0,
            shift,
        }
    }

    /// Add another sum at the same scale (exact: integer additions and a max).
    pub fn merge(&mut self, o: &ComSum) {
        assert_eq!(self.shift, o.shift, "COM sums at different scales");
        for c in 0..3 {
            self.total[c] += o.total[c];
        }
        self.vmax_hi = self.vmax_hi.max(o.vmax_hi);
        self.n += o.n;
    }

    /// The largest |v_c| with its low 32 bits cleared (NaN or infinite if a component was):
    /// exact enough for the range, whose ends are powers of two.
    pub fn vmax(&self) -> f64 {
        f64::from_bits((self.vmax_hi as u64) << 32)
    }

    /// Whether this sum's scale holds for its terms (module doc, "Range"); false also for a
    /// NaN or infinite component.
    pub fn in_range(&self) -> bool {
        let v = self.vmax();
        v == 0.0 || (v.is_finite() && (V_FINE..V_FAST).contains(&ldexp(v, self.shift)))
    }

    /// Mean velocity RN(RN(T_c) 2^-(80 + shift) / N); `[0; 3]` for no particles.
    pub fn mean(&self) -> Vec3 {
        if self.n == 0 {
            return [0.0; 3];
        }
        let n = self.n as f64;
        self.total
            .map(|t| ldexp(t as f64, -(FRACTION_BITS + self.shift)) / n)
    }
}

/// The lanes of one block's sum (i64 pieces, folded into a [`ComSum`] at the end of a block).
#[derive(Clone, Copy, Debug)]
pub struct ComLanes {
    a: [i64; FLAT],
    b: [i64; FLAT],
    hi: [u32; FLAT],
    n: usize,
    shift: i32,
    scale: f64,
}

impl ComLanes {
    /// Empty lanes at scale 2^-(80 + `shift`) (`shift` in -1000..=1000).
    #[inline(always)]
    pub fn new(shift: i32) -> Self {
        Self {
            a: [0; FLAT],
            b: [0; FLAT],
            hi: [0; FLAT],
            n: 0,
            shift,
            scale: pow2(shift),
        }
    }

    #[inline(always)]
    fn add_lane(&mut self, j: usize, v: f64) {
        let y = v * self.scale;
        let (a, b) = fixed::split(y, S1, S2);
        self.a[j] = self.a[j].wrapping_add(a);
        self.b[j] = self.b[j].wrapping_add(b);
        self.hi[j] = self.hi[j].max((v.abs().to_bits() >> 32) as u32);
    }

    /// Add four particles' velocities, flattened (12 components). At most 2^14 calls per block.
    #[inline(always)]
    pub fn add4(&mut self, v: &[f64; FLAT]) {
        for (j, &x) in v.iter().enumerate() {
            self.add_lane(j, x);
        }
        self.n += 4;
    }

    /// Add one particle (lanes 0, 1, 2).
    #[inline(always)]
    pub fn add1(&mut self, v: &Vec3) {
        for (c, &x) in v.iter().enumerate() {
            self.add_lane(c, x);
        }
        self.n += 1;
    }

    /// The block's exact sum: each lane's a 2^48 + b added to its component.
    pub fn fold(&self) -> ComSum {
        let mut s = ComSum::zero(self.shift);
        for j in 0..FLAT {
            s.total[j % 3] += ((self.a[j] as i128) << 48) + self.b[j] as i128;
            s.vmax_hi = s.vmax_hi.max(self.hi[j]);
        }
        s.n = self.n;
        s
    }
}

/// Fixed-point sum of a block of at most [`BLOCK`] particles at scale 2^-(80 + shift), in slot
/// order (the order does not matter for the result); through an AVX2 build of the same loop
/// where the processor has it (the same operations, the same bits).
pub fn block_sum(vel: &[Vec3], shift: i32) -> ComSum {
    #[cfg(target_arch = "x86_64")]
    if shift == 0 && super::kick::uses_avx2() {
        // SAFETY: the processor has AVX2 and FMA (checked at run time just above).
        return unsafe { super::reduce_avx2::com_block_sum(vel) };
    }
    block_sum_portable(vel, shift)
}

/// The portable loop of [`block_sum`].
pub(crate) fn block_sum_portable(vel: &[Vec3], shift: i32) -> ComSum {
    debug_assert!(vel.len() <= BLOCK);
    let mut lanes = ComLanes::new(shift);
    let mut quads = vel.chunks_exact(4);
    for q in &mut quads {
        let flat: &[f64; FLAT] = q.as_flattened().try_into().expect("4 x 3 components");
        lanes.add4(flat);
    }
    for v in quads.remainder() {
        lanes.add1(v);
    }
    lanes.fold()
}

/// Fixed-point sum of all particles at scale 2^-(80 + shift), parallel over blocks of
/// [`BLOCK`] on the current rayon pool.
pub fn sum(vel: &[Vec3], shift: i32) -> ComSum {
    vel.par_chunks(BLOCK).map(|b| block_sum(b, shift)).reduce(
        || ComSum::zero(shift),
        |mut x, y| {
            x.merge(&y);
            x
        },
    )
}

/// The mean velocity of `vel` from its fast-scale sum `s` (`s = sum(vel, 0)`, or the fused
/// kick's): `s.mean()` when its scale holds, else the sum redone at the scale that fits V
/// (module doc). Errors for a non-finite velocity or V < 2^-1000.
pub fn finish(s: &ComSum, vel: &[Vec3]) -> Result<Vec3> {
    ensure!(
        s.n == vel.len(),
        "COM sum of {} particles for {}",
        s.n,
        vel.len()
    );
    let vmax = s.vmax();
    if !vmax.is_finite() {
        bail!(
            "centre-of-mass reset: a velocity component is not finite (NaN or infinite: the state \
             is broken; nothing was subtracted)"
        );
    }
    if s.in_range() {
        return Ok(s.mean());
    }
    if vmax < pow2(-1000) {
        bail!(
            "centre-of-mass reset: the largest velocity component is {vmax:e}, below the \
             fixed-point range (2^-1000)"
        );
    }
    let k = 16 - exponent_above(vmax);
    let redo = sum(vel, k);
    debug_assert!(redo.in_range());
    Ok(redo.mean())
}

/// Mean velocity (total momentum / N, m = 1), the same bits for any slot order and thread count;
/// `[0; 3]` if empty. Errors as [`finish`].
pub fn mean_velocity(vel: &[Vec3]) -> Result<Vec3> {
    finish(&sum(vel, 0), vel)
}

/// Subtract `m` from every particle's velocity (parallel; element-wise).
pub fn subtract(vel: &mut [Vec3], m: Vec3) {
    vel.par_chunks_mut(BLOCK).for_each(|vs| {
        for v in vs {
            for c in 0..3 {
                v[c] -= m[c];
            }
        }
    });
}

/// Subtract the mean velocity from every particle. Afterwards |sum v| / N is at most
/// 2^-53 max|v| (the subtraction's rounding) plus the mean's own 2^-52 |m| and 2^-81.
pub fn remove_com(vel: &mut [Vec3]) -> Result<()> {
    let m = mean_velocity(vel)?;
    subtract(vel, m);
    Ok(())
}

#[cfg(test)]
#[path = "com_tests.rs"]
mod tests;
