//! Box-Muller normals in f32 from our own `ln` and `sincos`, identical bit for bit in the scalar
//! code here and in its eight-lane AVX2 twin (`normal_avx2`), so the Gaussian kick is the same on
//! every x86-64 processor and every build, and costs a few nanoseconds a particle instead of
//! three libm calls per lane.
//!
//! Both twins run the same IEEE f32 operations in the same order: additions, multiplications,
//! fused multiply-adds (`f32::mul_add` here, `vfmadd` there, both exactly rounded once),
//! `sqrt`, round to nearest even, and exact bit manipulations. Rust never contracts `a * b + c`
//! into an FMA by itself, so every fused operation is written out.
//!
//! Accuracy (tested against f64 `ln`, `sin`, `cos`): `ln_unit` within 2 ulp plus 2^-24
//! absolute on (0, 1]; `sincos_turns` within 2^-23 absolute on [-1/2, 1/2]. The coefficients
//! are Cephes' single-precision minimax polynomials (S. Moshier), with the range reduction done
//! in turns (theta = 2 pi c), where it is exact.

/// sqrt(1/2): mantissas below it are doubled, so that m - 1 lies in [sqrt(1/2) - 1, sqrt(2) - 1).
pub(crate) const SQRT_HALF: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// ln 2 = LN2_HI + LN2_LO, LN2_HI with few bits so that e LN2_HI is exact for |e| < 2^9.
pub(crate) const LN2_HI: f32 = 0.693_359_4;
pub(crate) const LN2_LO: f32 = -2.121_944_4e-4;
/// Cephes `logf`: ln(1 + x) = x - x^2 / 2 + x^3 P(x), x in [sqrt(1/2) - 1, sqrt(2) - 1).
pub(crate) const LOG_P: [f32; 9] = [
    7.037_683_6e-2,
    -1.151_461e-1,
    1.167_699_9e-1,
    -1.242_014_1e-1,
    1.424_932_3e-1,
    -1.666_805_8e-1,
    2.000_071_5e-1,
    -2.499_999_4e-1,
    3.333_333e-1,
];
/// Cephes `sinf` and `cosf` on [-pi/4, pi/4].
pub(crate) const SIN_P: [f32; 3] = [-1.951_529_6e-4, 8.332_161e-3, -1.666_665_5e-1];
pub(crate) const COS_P: [f32; 3] = [2.443_315_7e-5, -1.388_731_6e-3, 4.166_664_6e-2];

/// ln x for x in (0, 1], x normal (the kick's U is at least 2^-32).
#[inline]
pub fn ln_unit(x: f32) -> f32 {
    let bits = x.to_bits();
    // x = m 2^e with m in [1/2, 1).
    let mut e = ((bits >> 23) as i32 - 126) as f32;
    let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000);
    if m < SQRT_HALF {
        e -= 1.0;
        m = (m + m) - 1.0;
    } else {
        m -= 1.0;
    }
    let z = m * m;
    let mut p = LOG_P[0];
    for &c in &LOG_P[1..] {
        p = p.mul_add(m, c);
    }
    let mut y = (p * m) * z;
    y = e.mul_add(LN2_LO, y);
    y = (-0.5f32).mul_add(z, y);
    e.mul_add(LN2_HI, m + y)
}

/// (sin, cos) of theta = 2 pi c for c in [-1/2, 1/2]: c = q / 4 + r with q = round(4 c) and
/// |r| <= 1/8 (both exact), the polynomials at x = 2 pi r in [-pi/4, pi/4], then the quadrant.
#[inline(always)]
pub fn sincos_turns(c: f32) -> (f32, f32) {
    let q = (4.0 * c).round_ties_even();
    let r = c - 0.25 * q;
    let x = std::f32::consts::TAU * r;
    let z = x * x;
    let ps = SIN_P[0].mul_add(z, SIN_P[1]).mul_add(z, SIN_P[2]);
    let s = (ps * z).mul_add(x, x);
    let pc = COS_P[0].mul_add(z, COS_P[1]).mul_add(z, COS_P[2]);
    let co = (pc * z).mul_add(z, (-0.5f32).mul_add(z, 1.0));
    // Quadrant q & 3: 0 (s, c), 1 (c, -s), 2 (-s, -c), 3 (-c, s), chosen without a branch
    // (as `kick_avx2::sincos_turns8`): a `match` compiled to a jump table on a random
    // quadrant, mispredicted three times in four (the DSMC's collisions call this once each).
    // The swap by masks, the signs by flipping the sign bit, which is what `-x` does: the same
    // bits as the `match`.
    let qi = q as i32 as u32;
    let swap = 0u32.wrapping_sub(qi & 1);
    let (sb, cb) = (s.to_bits(), co.to_bits());
    let sin = (sb & !swap) | (cb & swap);
    let cos = (cb & !swap) | (sb & swap);
    (
        f32::from_bits(sin ^ ((qi & 2) << 30)),
        f32::from_bits(cos ^ ((qi.wrapping_add(1) & 2) << 30)),
    )
}

/// The three normals of Philox words `(u0, c1, u2, c3)` given as U0 = open unit of word 0,
/// C1 = centred uniform of word 1, and so on: rho = sqrt(-2 ln U0), (rho cos, rho sin) of
/// 2 pi C1, and rho' cos(2 pi C3) with rho' = sqrt(-2 ln U2).
#[inline]
pub fn box_muller(u0: f32, c1: f32, u2: f32, c3: f32) -> [f32; 3] {
    let rho = (-2.0 * ln_unit(u0)).sqrt();
    let (s, c) = sincos_turns(c1);
    let rho2 = (-2.0 * ln_unit(u2)).sqrt();
    let (_, c2) = sincos_turns(c3);
    [rho * c, rho * s, rho2 * c2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::philox::{PhiloxRng, Stream};
    use rand::RngCore;

    fn ulp(x: f64) -> f64 {
        let f = x.abs() as f32;
        (f32::from_bits(f.to_bits() + 1) - f) as f64
    }

    #[test]
    fn ln_unit_is_within_2_ulp_on_the_unit_interval() {
        let mut rng = PhiloxRng::new(11, Stream::Test);
        let mut worst = 0.0f64;
        let specials = [
            1.0f32,
            0.5,
            SQRT_HALF,
            0.999_999_9,
            2.328_306_4e-10,
            0.75,
            0.25,
        ];
        let draws = (0..1_000_000).map(|_| ((rng.next_u64() >> 32) as f32 + 1.0) * 2.328_306_4e-10);
        for x in specials.into_iter().chain(draws) {
            let want = (x as f64).ln();
            let got = ln_unit(x) as f64;
            let err = (got - want).abs() / (2.0 * ulp(want) + 2f64.powi(-24));
            worst = worst.max(err);
            assert!(err <= 1.0, "ln({x:e}) = {got:e}, want {want:e}");
        }
        assert_eq!(ln_unit(1.0), 0.0);
        eprintln!("ln_unit: worst error {worst:.3} of the bound");
    }

    /// The branch-free quadrant choice gives the bits of the `match` it replaced, sign of zero
    /// included, in every quadrant and on its edges.
    #[test]
    fn sincos_turns_quadrants_are_the_match_bit_for_bit() {
        let by_match = |c: f32| {
            let q = (4.0 * c).round_ties_even();
            let x = std::f32::consts::TAU * (c - 0.25 * q);
            let z = x * x;
            let ps = SIN_P[0].mul_add(z, SIN_P[1]).mul_add(z, SIN_P[2]);
            let s = (ps * z).mul_add(x, x);
            let pc = COS_P[0].mul_add(z, COS_P[1]).mul_add(z, COS_P[2]);
            let co = (pc * z).mul_add(z, (-0.5f32).mul_add(z, 1.0));
            match (q as i32) & 3 {
                0 => (s, co),
                1 => (co, -s),
                2 => (-s, -co),
                _ => (-co, s),
            }
        };
        let mut rng = PhiloxRng::new(13, Stream::Test);
        let edges = [
            -0.5f32, -0.375, -0.25, -0.125, -0.0, 0.0, 0.125, 0.25, 0.375, 0.5,
        ];
        let near = edges.iter().flat_map(|&c| {
            [
                c,
                f32::from_bits(c.to_bits() + 1),
                f32::from_bits(c.to_bits().max(1) - 1),
            ]
        });
        let draws = (0..200_000)
            .map(|_| ((rng.next_u64() >> 32) as u32 ^ 0x8000_0000) as i32 as f32 * 2.328_306_4e-10);
        let mut quadrants = [0u32; 4];
        for c in near.filter(|c| c.abs() <= 0.5).chain(draws) {
            let (s, co) = sincos_turns(c);
            let (ws, wc) = by_match(c);
            assert_eq!(
                (s.to_bits(), co.to_bits()),
                (ws.to_bits(), wc.to_bits()),
                "c = {c:e}"
            );
            quadrants[((4.0 * c).round_ties_even() as i32 & 3) as usize] += 1;
        }
        assert!(quadrants.iter().all(|&n| n > 40_000), "{quadrants:?}");
    }

    #[test]
    fn sincos_turns_is_within_2_to_minus_23() {
        let mut rng = PhiloxRng::new(12, Stream::Test);
        let specials = [
            0.0f32, 0.5, -0.5, 0.25, -0.25, 0.125, -0.125, 0.375, 1e-9, -1e-9,
        ];
        let draws = (0..1_000_000)
            .map(|_| ((rng.next_u64() >> 32) as u32 ^ 0x8000_0000) as i32 as f32 * 2.328_306_4e-10);
        for c in specials.into_iter().chain(draws) {
            let theta = std::f64::consts::TAU * c as f64;
            let (s, co) = sincos_turns(c);
            let tol = 2f64.powi(-23);
            assert!(
                (s as f64 - theta.sin()).abs() <= tol,
                "sin at c = {c:e}: {s:e}"
            );
            assert!(
                (co as f64 - theta.cos()).abs() <= tol,
                "cos at c = {c:e}: {co:e}"
            );
        }
    }
}
