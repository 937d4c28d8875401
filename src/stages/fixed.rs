//! Fixed-point pieces of the order-independent reductions, CPU twin of `shaders/fixed.wgsl`.
//!
//! A real term y is turned into an integer at a power-of-two scale and summed in integers, so
//! any order of the terms and any split among threads (or workgroups) gives the same bits; the
//! sum is rounded to f64 once, at the end. The conversion is [`split`]: with scales 2^s1, 2^s2,
//!
//! - a = RN(y 2^s1), the nearest integer (ties to even), and r = y 2^s1 - a (exact, |r| <= 1/2);
//! - b = RN(r 2^s2);
//!
//! so that a 2^s2 + b is within 1/2 of y 2^(s1 + s2): y in units of 2^-(s1 + s2), rounded once.
//! Every step is exact in binary floating point (scaling by powers of two, Sterbenz for r) except
//! the two roundings to integers, which are the same function on every IEEE machine: CPU f64,
//! GPU f64 and GPU f32 (for an f32 y) give the same (a, b). Rounding to an integer is the
//! magic-number trick here (`y + 1.5 * 2^52`, vectorisable, valid for |y| <= 2^51) and WGSL's
//! `round` on the GPU.
//!
//! The centre-of-mass sum uses s1 = 32, s2 = 48 (v in units of 2^-80, see [`crate::stages::com`]),
//! the moments a scale set by the largest term (see [`crate::stages::moments`]).

/// 1.5 * 2^52: for |y| <= 2^51, `y + MAGIC` lies in [2^52, 2^53), where the spacing is 1, so it
/// is MAGIC + RN(y) exactly and its bits minus MAGIC's bits are RN(y) as an integer.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// The bits of MAGIC: `bits(y + MAGIC) - MAGIC_BITS` is RN(y) (for the vector kernels, which add
/// raw bits and take the offsets off once).
pub const MAGIC_BITS: u64 = 0x4338_0000_0000_0000;

/// RN(y), the integer nearest to y (ties to even), as f64 and as i64. Valid for |y| <= 2^51;
/// outside, the result is wrong (callers check their range first).
#[inline(always)]
pub fn round_int(y: f64) -> (f64, i64) {
    let t = y + MAGIC;
    (
        t - MAGIC,
        (t.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64),
    )
}

/// The pieces (a, b) of y at scales `s1` = 2^s1 and `s2` = 2^s2 (module doc):
/// a = RN(y s1), b = RN((y s1 - a) s2), with a 2^s2 + b = y 2^(s1 + s2) within 1/2.
/// Needs |y s1| <= 2^51 and s2 <= 2^52; both scales exact powers of two.
#[inline(always)]
pub fn split(y: f64, s1: f64, s2: f64) -> (i64, i64) {
    let hi = y * s1;
    let (af, a) = round_int(hi);
    let (_, b) = round_int((hi - af) * s2);
    (a, b)
}

/// 2^e as f64, for e in -1022..=1023 (a normal number). Panics outside.
#[inline]
pub fn pow2(e: i32) -> f64 {
    assert!((-1022..=1023).contains(&e), "2^{e} is not a normal f64");
    f64::from_bits(((1023 + e) as u64) << 52)
}

/// x 2^e, exact unless the result overflows or is subnormal (scaled in steps of at most 2^1000,
/// so that no factor itself leaves the normal range).
pub fn ldexp(mut x: f64, mut e: i32) -> f64 {
    while e > 1000 {
        x *= pow2(1000);
        e -= 1000;
    }
    while e < -1000 {
        x *= pow2(-1000);
        e += 1000;
    }
    x * pow2(e)
}

/// The exponent e with 2^(e - 1) <= y < 2^e, for a positive finite y (`frexp`'s exponent).
#[inline]
pub fn exponent_above(y: f64) -> i32 {
    debug_assert!(y.is_finite() && y > 0.0);
    if y < f64::MIN_POSITIVE {
        return exponent_above(y * pow2(600)) - 600;
    }
    ((y.to_bits() >> 52) & 0x7ff) as i32 - 1022
}

/// max(m, x) that keeps a NaN: once either is NaN the result is NaN (f64::max would drop it).
/// Commutative and associative on the NaN-ness, exact on numbers, so any order of a max
/// reduction gives the same answer to "is it finite, and how large".
#[inline(always)]
pub fn nan_max(m: f64, x: f64) -> f64 {
    if x > m || x.is_nan() { x } else { m }
}

/// y 2^s as an i128 rounded to nearest (ties to even), from the bits of y: an independent
/// definition (integer shifts only) for the tests. Needs |y 2^s| < 2^126.
#[cfg(test)]
pub(crate) fn exact_fixed(y: f64, s: i32) -> i128 {
    if y == 0.0 {
        return 0;
    }
    let bits = y.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i32;
    let m = (bits & ((1 << 52) - 1)) | if e == 0 { 0 } else { 1 << 52 };
    let shift = e.max(1) - 1075 + s; // y = m 2^(e - 1075)
    let q = if shift >= 0 {
        (m as i128) << shift
    } else if shift < -60 {
        0
    } else {
        let d = -shift as u32;
        let (q, rem) = ((m >> d) as i128, m & ((1u64 << d) - 1));
        let half = 1u64 << (d - 1);
        q + i128::from(rem > half || (rem == half && q & 1 == 1))
    };
    if y < 0.0 { -q } else { q }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::philox::{PhiloxRng, Stream};
    use rand::RngCore;

    #[test]
    fn round_int_is_round_ties_even() {
        assert_eq!(MAGIC.to_bits(), MAGIC_BITS);
        for y in [
            0.5,
            1.5,
            2.5,
            -0.5,
            -1.5,
            3.49,
            -7.51,
            2f64.powi(51),
            -(2f64.powi(51)),
            0.0,
        ] {
            let (f, i) = round_int(y);
            assert_eq!(f, y.round_ties_even(), "{y}");
            assert_eq!(i, y.round_ties_even() as i64, "{y}");
        }
    }

    /// The two pieces against the exact rounding of y 2^80 (the COM scale): equal where y 2^80
    /// needs no rounding (|y| >= 2^-28), within 1/2 unit (and at most one unit from the exact
    /// rounding) below.
    #[test]
    fn split_is_the_rounded_fixed_point_value() {
        let mut rng = PhiloxRng::new(3, Stream::Test);
        let (s1, s2) = (pow2(32), pow2(48));
        for i in 0..200_000 {
            let mag = pow2(i % 50 - 34); // 2^-34 .. 2^15
            let u = rng.next_u64() as f64 / 18_446_744_073_709_551_616.0;
            let y = if i % 2 == 0 {
                mag * (1.0 + u)
            } else {
                -mag * (1.0 + u)
            };
            let (a, b) = split(y, s1, s2);
            let got = ((a as i128) << 48) + b as i128;
            let want = exact_fixed(y, 80);
            if y.abs() >= pow2(-28) {
                assert_eq!(got, want, "y = {y:e}");
            } else {
                assert!((got - want).abs() <= 1, "y = {y:e}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn exponent_and_ldexp() {
        for y in [1.0, 0.75, 1e-300, 3e300, 2f64.powi(-1022), 5e-324, 1e-310] {
            let e = exponent_above(y);
            assert!(ldexp(1.0, e - 1) <= y && y < ldexp(1.0, e), "{y:e}: {e}");
        }
        assert_eq!(ldexp(3.0, -1073), f64::from_bits(6)); // 6 * 2^-1074, subnormal
        assert_eq!(ldexp(1.5 * pow2(-1000), 1500), 1.5 * pow2(500));
    }

    #[test]
    fn nan_max_keeps_nan() {
        assert!(nan_max(1.0, f64::NAN).is_nan());
        assert!(nan_max(f64::NAN, 2.0).is_nan());
        assert_eq!(nan_max(1.0, 2.0), 2.0);
        assert_eq!(nan_max(3.0, 2.0), 3.0);
    }
}
