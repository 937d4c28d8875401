//! Observables of the velocity distribution: temperature, Sonine coefficients, f(v_x).
//!
//! Everything here is a pure function of sums over particles (docs/physics.md, "Observables and
//! estimators"). Units: m = 1, sigma = 1, d = 3.
//!
//! The stage implementations (`src/stages/`) produce a [`Moments`] (raw power sums of v^2); this
//! module turns it into T and a2..a5. The sums are f64 because the Sonine coefficients subtract
//! numbers of order 1 to get numbers of order 1e-3.

#![warn(missing_docs)]

use crate::geometry::Vec3;
use serde::{Deserialize, Serialize};

/// Dimension d of the gas.
pub const DIM: f64 = 3.0;

/// Highest power k of v^2 accumulated: a5 needs <c^10> = <(c^2)^5>.
pub const MAX_POWER: usize = 5;

/// Maxwell-Boltzmann moments <c^(2k)>_MB = Gamma(k + 3/2) / Gamma(3/2) for k = 1..5
/// (index k - 1): 3/2, 15/4, 105/8, 945/16, 10395/32.
pub const MB_C2K: [f64; MAX_POWER] = [1.5, 3.75, 13.125, 59.0625, 324.84375];

/// Raw power sums of the squared speed over a set of particles.
///
/// `sum_v2k[k - 1]` = sum over particles of (v^2)^k, k = 1..5 (units of velocity^(2k)), accumulated
/// in f64. `n` is the number of particles summed. Two `Moments` of disjoint sets (or of
/// successive snapshots, for a time average) combine with [`Moments::merge`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    /// Number of particles in the sums.
    pub n: u64,
    /// Sum of (v^2)^k for k = 1..=5, at index k - 1.
    pub sum_v2k: [f64; MAX_POWER],
}

/// Sonine coefficients a2..a5 of the expansion f(c) = f_MB(c) (1 + sum_k a_k S_k(c^2)), where
/// S_k is the associated Laguerre polynomial L_k^(1/2); a1 = 0 by construction (c = v / v0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sonine {
    /// a2 (dimensionless).
    pub a2: f64,
    /// a3 (dimensionless).
    pub a3: f64,
    /// a4 (dimensionless).
    pub a4: f64,
    /// a5 (dimensionless).
    pub a5: f64,
}

impl Moments {
    /// The moments of a velocity slice, summed sequentially in index order (the reference
    /// definition; the stages, `src/stages/`, compute the same sums in parallel with a fixed reduction order).
    pub fn of(vel: &[Vec3]) -> Self {
        let mut m = Moments {
            n: vel.len() as u64,
            sum_v2k: [0.0; MAX_POWER],
        };
        for v in vel {
            m.add_speed2(crate::geometry::norm2(*v));
        }
        m
    }

    /// Add one particle with squared speed `v2` (no change to the order of earlier additions).
    #[inline]
    pub fn add_speed2(&mut self, v2: f64) {
        let mut p = v2;
        for s in self.sum_v2k.iter_mut() {
            *s += p;
            p *= v2;
        }
    }

    /// Combine with the moments of another set (disjoint particles or another snapshot).
    pub fn merge(&mut self, other: &Moments) {
        self.n += other.n;
        for (a, b) in self.sum_v2k.iter_mut().zip(other.sum_v2k.iter()) {
            *a += *b;
        }
    }

    /// Mean <v^(2k)> over the particles, k = 1..=5. Panics if k is out of range.
    pub fn mean_v2k(&self, k: usize) -> f64 {
        assert!((1..=MAX_POWER).contains(&k), "k = {k} outside 1..=5");
        self.sum_v2k[k - 1] / self.n as f64
    }

    /// Granular temperature T = <v^2> / d (m = 1).
    pub fn temperature(&self) -> f64 {
        self.mean_v2k(1) / DIM
    }

    /// Reduced moments <c^(2k)> with c = v / v0, v0^2 = 2 <v^2> / d, k = 1..=5 (index k - 1).
    /// `<c^2>` is 3/2 up to rounding, by construction.
    pub fn reduced(&self) -> [f64; MAX_POWER] {
        let v0sq = 2.0 * self.mean_v2k(1) / DIM;
        let mut out = [0.0; MAX_POWER];
        let mut scale = 1.0;
        for (k, o) in out.iter_mut().enumerate() {
            scale *= v0sq;
            *o = self.mean_v2k(k + 1) / scale;
        }
        out
    }

    /// Sonine coefficients a2..a5 by the exact identities of physics.md.
    pub fn sonine(&self) -> Sonine {
        sonine_from_reduced(&self.reduced())
    }
}

/// Sonine coefficients from reduced moments `c2k[k - 1]` = <c^(2k)>, k = 1..=5:
/// a2 = <c^4>/<c^4>_MB - 1, a3 = 1 + 3 a2 - <c^6>/<c^6>_MB,
/// a4 = -1 - 6 a2 + 4 a3 + <c^8>/<c^8>_MB, a5 = 1 + 10 a2 - 10 a3 + 5 a4 - <c^10>/<c^10>_MB.
pub fn sonine_from_reduced(c2k: &[f64; MAX_POWER]) -> Sonine {
    let r = |k: usize| c2k[k - 1] / MB_C2K[k - 1];
    let a2 = r(2) - 1.0;
    let a3 = 1.0 + 3.0 * a2 - r(3);
    let a4 = -1.0 - 6.0 * a2 + 4.0 * a3 + r(4);
    let a5 = 1.0 + 10.0 * a2 - 10.0 * a3 + 5.0 * a4 - r(5);
    Sonine { a2, a3, a4, a5 }
}

/// Histogram of one velocity component, f(v_x), with all three components pooled.
///
/// Bins are uniform on `[-v_max, v_max)`; values outside are counted in `outside` (so the
/// normalisation stays exact). `v_max` is in velocity units; choose ~5 sqrt(T) to cover the
/// Maxwellian to 1e-6 of its mass.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VelocityHistogram {
    /// Half-width of the binned range (velocity units).
    pub v_max: f64,
    /// Counts per bin, bin i covering [-v_max + i w, -v_max + (i + 1) w), w = 2 v_max / bins.
    pub counts: Vec<u64>,
    /// Number of pooled components outside [-v_max, v_max).
    pub outside: u64,
    /// Total pooled components (3 per particle per snapshot added).
    pub total: u64,
}

impl VelocityHistogram {
    /// An empty histogram with `bins` bins on [-v_max, v_max). Panics on a zero bin count or a
    /// non-positive range.
    pub fn new(v_max: f64, bins: usize) -> Self {
        assert!(bins > 0 && v_max > 0.0 && v_max.is_finite());
        Self {
            v_max,
            counts: vec![0; bins],
            outside: 0,
            total: 0,
        }
    }

    /// Bin width w = 2 v_max / bins.
    pub fn bin_width(&self) -> f64 {
        2.0 * self.v_max / self.counts.len() as f64
    }

    /// Centre of bin `i`.
    pub fn bin_center(&self, i: usize) -> f64 {
        -self.v_max + (i as f64 + 0.5) * self.bin_width()
    }

    /// Add all three components of every velocity (one snapshot).
    pub fn add(&mut self, vel: &[Vec3]) {
        self.add_scaled(vel, 1.0);
    }

    /// Add all three components of every velocity times `scale` (e.g. `1 / sqrt(T)`, to pool
    /// snapshots of different temperatures on the scaled axis x = v_x / sqrt(T)).
    pub fn add_scaled(&mut self, vel: &[Vec3], scale: f64) {
        let inv_w = 1.0 / self.bin_width();
        let bins = self.counts.len();
        for v in vel {
            for &x in v {
                let x = x * scale;
                self.total += 1;
                let b = ((x + self.v_max) * inv_w).floor();
                if b >= 0.0 && (b as usize) < bins {
                    self.counts[b as usize] += 1;
                } else {
                    self.outside += 1;
                }
            }
        }
    }

    /// Estimated density f(v_x) in bin `i`: counts / (total w); integrates to 1 over all v_x.
    pub fn density(&self, i: usize) -> f64 {
        self.counts[i] as f64 / (self.total as f64 * self.bin_width())
    }

    /// Statistical (Poisson) standard error of [`Self::density`] in bin `i`.
    pub fn density_error(&self, i: usize) -> f64 {
        (self.counts[i] as f64).sqrt() / (self.total as f64 * self.bin_width())
    }
}

/// The Maxwellian f(v_x) = exp(-v_x^2 / (2 T)) / sqrt(2 pi T) with the same temperature T (m = 1).
pub fn maxwellian_vx(vx: f64, temperature: f64) -> f64 {
    (-vx * vx / (2.0 * temperature)).exp() / (2.0 * std::f64::consts::PI * temperature).sqrt()
}

/// One sample of the observables: heated runs take it in the middle of a step, after its kick
/// (the time average of the kick sawtooth); unheated runs at a step boundary.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The task's step counter at the sample.
    pub step: u64,
    /// Time since the switch (physical units, also across free-cooling rescales).
    pub t: f64,
    /// Collisions per particle since the switch.
    pub tau: f64,
    /// Granular temperature (physical units).
    pub temperature: f64,
    /// a2, a3, a4, a5.
    pub a: [f64; 4],
    /// Collisions since the switch (the state's counter: tau = 2 collisions / N).
    pub collisions: u64,
}

#[cfg(test)]
#[path = "observables_tests.rs"]
mod tests;
