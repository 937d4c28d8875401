//! Periodic cubic box and small vector helpers.
//!
//! Positions are kept wrapped into `[0, L)` at every step boundary; between boundaries a
//! particle may stray outside by at most the engine's displacement bound, which the minimum
//! image below handles exactly. With L ~ 300 an f64 position carries ~5e-14 absolute precision.

/// A 3-vector of f64, plain data.
pub type Vec3 = [f64; 3];

#[inline(always)]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub fn norm2(a: Vec3) -> f64 {
    dot(a, a)
}

#[inline(always)]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a + b * s`
#[inline(always)]
pub fn axpy(a: Vec3, b: Vec3, s: f64) -> Vec3 {
    [a[0] + b[0] * s, a[1] + b[1] * s, a[2] + b[2] * s]
}

/// A cubic periodic box of side `length` (symbol L, in diameters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicBox {
    /// Side L of the cube, in particle diameters.
    pub length: f64,
    /// 1 / L, cached.
    pub inv_length: f64,
}

impl PeriodicBox {
    pub fn new(length: f64) -> Self {
        assert!(
            length > 0.0 && length.is_finite(),
            "box length must be positive and finite"
        );
        Self {
            length,
            inv_length: 1.0 / length,
        }
    }

    /// The box holding `n_particles` at number density `density` (L = (N / n)^(1/3)).
    pub fn for_density(n_particles: usize, density: f64) -> Self {
        Self::new((n_particles as f64 / density).cbrt())
    }

    pub fn volume(&self) -> f64 {
        self.length.powi(3)
    }

    /// Minimum-image displacement of `d` (exact for |d| up to many box lengths).
    #[inline(always)]
    pub fn min_image(&self, d: Vec3) -> Vec3 {
        self.shift_image(d, self.nearest_image(d))
    }

    /// The integer image shifts `round(d / L)` that take `d` to its minimum image (ties, at
    /// exactly L/2, go to even; either image is a minimum there).
    #[inline(always)]
    pub fn nearest_image(&self, d: Vec3) -> Vec3 {
        let il = self.inv_length;
        [
            (d[0] * il).round_ties_even(),
            (d[1] * il).round_ties_even(),
            (d[2] * il).round_ties_even(),
        ]
    }

    /// `d - L k` for integer shifts `k`: with `k = nearest_image(d)`, the same bits as
    /// [`Self::min_image`].
    #[inline(always)]
    pub fn shift_image(&self, d: Vec3, k: Vec3) -> Vec3 {
        let l = self.length;
        [d[0] - l * k[0], d[1] - l * k[1], d[2] - l * k[2]]
    }

    /// Wrap a coordinate into `[0, L)`. One already there (nearly every coordinate at a step
    /// boundary) is returned as it is, without the division's arithmetic.
    #[inline(always)]
    pub fn wrap_coord(&self, x: f64) -> f64 {
        if x >= 0.0 && x < self.length {
            return x;
        }
        let mut y = x - self.length * (x * self.inv_length).floor();
        // floor() can leave y == L by rounding when x is a tiny negative number.
        if y >= self.length {
            y -= self.length;
        }
        if y < 0.0 {
            y = 0.0;
        }
        y
    }

    #[inline(always)]
    pub fn wrap(&self, r: Vec3) -> Vec3 {
        [
            self.wrap_coord(r[0]),
            self.wrap_coord(r[1]),
            self.wrap_coord(r[2]),
        ]
    }
}

/// `(x as usize).min(last)` for every x below 2^63 (NaN and negative x give 0, as `as` does),
/// in one truncating conversion and two selects: `as` saturates with a longer sequence of
/// compares and fix-ups (the synchronised engine's rebuild, which bins every particle, costs
/// ~15% less: `granular bench engine --n 500000 --kick-dt 1.0`).
#[inline(always)]
pub fn truncate_to_index(x: f64, last: usize) -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvttsd_si64, _mm_set_sd};
        // SAFETY: SSE2 is part of x86-64. The conversion gives i64::MIN for NaN and for
        // |x| >= 2^63, which the first select maps to 0.
        let k = unsafe { _mm_cvttsd_si64(_mm_set_sd(x)) };
        (k.max(0) as usize).min(last)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        (x as usize).min(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_image_picks_nearest_copy() {
        let b = PeriodicBox::new(10.0);
        assert_eq!(b.min_image([9.0, -9.0, 4.0]), [-1.0, 1.0, 4.0]);
        assert_eq!(b.min_image([21.0, 0.0, 0.0]), [1.0, 0.0, 0.0]);
    }

    #[test]
    fn wrap_stays_in_half_open_box() {
        let b = PeriodicBox::new(292.4);
        for x in [-1e-17, -292.4, 292.4, 584.8 + 1e-13, 1.5] {
            let y = b.wrap_coord(x);
            assert!((0.0..292.4).contains(&y), "{x} -> {y}");
        }
    }

    #[test]
    fn truncate_to_index_is_a_clamped_cast() {
        let xs = [
            -3.5,
            -1.0,
            -0.7,
            -0.0,
            0.0,
            0.3,
            1.0,
            1.999,
            2.0,
            6.5,
            7.0,
            7.2,
            1e9,
            2f64.powi(62),
            -1e300,
            f64::NAN,
            f64::MIN_POSITIVE,
        ];
        for x in xs {
            for last in [0, 1, 6, 7, usize::MAX] {
                assert_eq!(
                    truncate_to_index(x, last),
                    (x as usize).min(last),
                    "{x} {last}"
                );
            }
        }
    }
}
