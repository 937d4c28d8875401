//! Molecular chaos, measured: what a run's collisions do to the moments against what the
//! Boltzmann collision operator does to the same velocities.
//!
//! The Boltzmann equation (and the DSMC, which samples it) assumes that two particles about to
//! collide are uncorrelated: a pair (v1, v2) collides at the rate `pi chi |g| / V` (g = v1 - v2,
//! sigma = 1) with the impact direction n drawn with density proportional to g . n on the
//! hemisphere g . n > 0. Molecular dynamics at a finite density need not obey it: its
//! colliding pairs carry the velocity correlations that the collisions themselves build. This
//! module measures the difference where it matters for the Sonine coefficients, in the
//! change of the power sums `S_k = sum_i |v_i|^(2k)` (k = 1, 2, 3) per collision:
//!
//! - *observed*: the change of `S_k` over an advance (between two kicks only collisions change
//!   the velocities), over the number of collisions it made;
//! - *predicted*: the average of the same change over random pairs of the velocities at hand
//!   weighted by |g| (the collision rate), each pair's change averaged over n exactly
//!   ([`pair_change`]), at the advance's start and end (the trapezoid removes the first-order
//!   drift of the velocities within the advance).
//!
//! Their ratio `R_k` is 1 under molecular chaos, and so is the ratio of the collisions made to
//! the Enskog number (chi of Carnahan-Starling). In a steady state heated by white noise the
//! energy balance makes T_ss / T_Enskog = `(rate R_1)^(-2/3)` exactly; the Sonine a_k answer
//! every moment's ratio at once (the hierarchy with each collisional moment scaled,
//! [`crate::theory::sonine_hierarchy_scaled`], moves a2 by +0.43, -0.63, +0.36, -0.25, ...
//! per unit eps_p at e = 0.8: an alternating series), so R_1..R_3 alone do not fix a2's
//! shift (docs/density.md, "Molecular chaos, measured").

use rand::Rng;

use crate::dynamics::{Dynamics, DynamicsError};
use crate::geometry::{Vec3, dot, norm2};
use crate::state::State;

/// Power sums `[sum |v|^2, sum |v|^4, sum |v|^6]` of a set of velocities.
pub fn power_sums(vel: &[Vec3]) -> [f64; 3] {
    vel.iter().fold([0.0; 3], |s, v| {
        let v2 = norm2(*v);
        [s[0] + v2, s[1] + v2 * v2, s[2] + v2 * v2 * v2]
    })
}

/// The change of `|v1|^(2k) + |v2|^(2k)` (k = 1, 2, 3) in one collision of restitution `e`,
/// averaged over the impact direction n with density proportional to g . n on the hemisphere
/// g . n > 0 (the hard-sphere kernel at given v1, v2).
///
/// With G = (v1 + v2)/2, A = G^2 + g^2/4, B = G . g, the sums are 2A, 2A^2 + 2B^2 and
/// 2A^3 + 6 A B^2; a collision keeps G and makes A' = A - q a^2, B' = B - p a b with a = g . n,
/// b = G . n, q = (1 - e^2)/4, p = 1 + e. Writing n = c g_hat + s u (u a unit vector normal to
/// g, uniform in its angle), c has density 2c on [0, 1], so E[c^k] = 2/(k + 2), and the angle
/// averages are E[b | c] = c G_par and E[b^2 | c] = c^2 G_par^2 + s^2 G_perp^2 / 2.
pub fn pair_change(v1: Vec3, v2: Vec3, e: f64) -> [f64; 3] {
    let g = [v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]];
    let gc = [
        0.5 * (v1[0] + v2[0]),
        0.5 * (v1[1] + v2[1]),
        0.5 * (v1[2] + v2[2]),
    ];
    let g2 = norm2(g);
    if g2 == 0.0 {
        return [0.0; 3];
    }
    let big2 = norm2(gc);
    let a = big2 + 0.25 * g2;
    let b = dot(gc, g);
    let (q, p) = (0.25 * (1.0 - e * e), 1.0 + e);
    let par2 = b * b / g2;
    let perp2 = (big2 - par2).max(0.0);
    // Moments of a = g . n and b = G . n over the impact directions.
    let e_a2 = g2 / 2.0;
    let e_a4 = g2 * g2 / 3.0;
    let e_a6 = g2 * g2 * g2 / 4.0;
    let e_ab = b / 2.0;
    let e_a3b = g2 * b / 3.0;
    let e_a2b2 = g2 * (par2 / 3.0 + perp2 / 12.0);
    let e_a4b2 = g2 * g2 * (par2 / 4.0 + perp2 / 24.0);
    let d2 = -2.0 * q * e_a2;
    let d4 =
        2.0 * (-2.0 * a * q * e_a2 + q * q * e_a4) + 2.0 * (-2.0 * b * p * e_ab + p * p * e_a2b2);
    let d_a3 = -3.0 * a * a * q * e_a2 + 3.0 * a * q * q * e_a4 - q * q * q * e_a6;
    let d_ab2 = -2.0 * p * a * b * e_ab + p * p * a * e_a2b2 - q * b * b * e_a2
        + 2.0 * p * q * b * e_a3b
        - p * p * q * e_a4b2;
    [d2, d4, 2.0 * d_a3 + 6.0 * d_ab2]
}

/// The Boltzmann collision operator's view of a set of velocities, from random pairs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairAverages {
    /// Mean |g| over the pairs: the collision rate per pair is `pi chi <|g|> / V`.
    pub mean_g: f64,
    /// Mean change of `|v1|^(2k) + |v2|^(2k)` per collision (k = 1, 2, 3): the pairs'
    /// [`pair_change`] weighted by |g|.
    pub per_collision: [f64; 3],
}

/// [`PairAverages`] of `vel` over `pairs` pairs (i != j) drawn uniformly with `rng`.
pub fn pair_averages(vel: &[Vec3], e: f64, pairs: usize, rng: &mut impl Rng) -> PairAverages {
    let n = vel.len();
    assert!(
        n >= 2 && pairs > 0,
        "pair averages need two particles and a pair"
    );
    let (mut w, mut d) = (0.0, [0.0; 3]);
    for _ in 0..pairs {
        let i = rng.random_range(0..n);
        let j = (i + rng.random_range(1..n)) % n;
        let gw = norm2([
            vel[i][0] - vel[j][0],
            vel[i][1] - vel[j][1],
            vel[i][2] - vel[j][2],
        ])
        .sqrt();
        let c = pair_change(vel[i], vel[j], e);
        w += gw;
        for (dk, ck) in d.iter_mut().zip(c) {
            *dk += gw * ck;
        }
    }
    PairAverages {
        mean_g: w / pairs as f64,
        per_collision: d.map(|x| x / w),
    }
}

/// Observed against predicted changes, summed over advances.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ChaosTally {
    /// Collisions made.
    pub collisions: f64,
    /// Collisions the Boltzmann rate predicts (trapezoid over each advance).
    pub expected_collisions: f64,
    /// Observed change of the power sums (k = 1, 2, 3), summed.
    pub observed: [f64; 3],
    /// Predicted change: each advance's collisions times its trapezoid per-collision change.
    pub predicted: [f64; 3],
}

impl ChaosTally {
    /// Adds one advance of length `h`: the pair averages at its start and end, the observed
    /// change of the power sums, the collisions it made, and `rate_factor` = `pi chi N (N - 1)
    /// / (2 V)`, so that `rate_factor <|g|> h` is the Boltzmann number of collisions.
    pub fn add(
        &mut self,
        start: &PairAverages,
        end: &PairAverages,
        observed: [f64; 3],
        collisions: u64,
        rate_factor: f64,
        h: f64,
    ) {
        let c = collisions as f64;
        self.collisions += c;
        self.expected_collisions += rate_factor * 0.5 * (start.mean_g + end.mean_g) * h;
        for (k, o) in observed.iter().enumerate() {
            self.observed[k] += o;
            self.predicted[k] += c * 0.5 * (start.per_collision[k] + end.per_collision[k]);
        }
    }

    /// `R_k = observed / predicted` (k = 1, 2, 3) and the collision-rate ratio, all 1 under
    /// molecular chaos (the rate ratio at the Enskog chi given to `add`).
    pub fn ratios(&self) -> ([f64; 3], f64) {
        let r = std::array::from_fn(|k| self.observed[k] / self.predicted[k]);
        (r, self.collisions / self.expected_collisions)
    }
}

/// The probe a run drives: it measures every advance it is handed, between the caller's kicks.
///
/// ```no_run
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// use granular::chaos::Probe;
/// use granular::dynamics::Dynamics;
/// # let (mut state, mut engine): (granular::state::State, Box<dyn Dynamics>) = todo!();
/// let mut probe = Probe::new(0.8, 0.005, state.len(), 5000, 1);
/// for _step in 0..1000 {
///     // ... the caller's kick and centre-of-mass reset here ...
///     probe.advance(engine.as_mut(), &mut state, 0.5)?;
/// }
/// let (r, rate) = probe.tally.ratios();
/// # Ok(())
/// # }
/// ```
#[derive(Clone, Debug)]
pub struct Probe {
    /// Restitution e of the collisions measured.
    pub e: f64,
    /// Random pairs per prediction (two predictions an advance).
    pub pairs: usize,
    /// `pi chi N (N - 1) / (2 V)` with chi of Carnahan-Starling: the Enskog rate per unit <|g|>.
    pub rate_factor: f64,
    /// Observed against predicted, summed over the advances measured.
    pub tally: ChaosTally,
    /// Sums over the snapshots (each advance's start and end) of a2 and of T, and their count.
    pub snapshots: [f64; 3],
    rng: rand::rngs::StdRng,
}

impl Probe {
    /// A probe for N particles at number density n (sigma^-3), drawing its pairs from `seed`.
    pub fn new(e: f64, density: f64, n: usize, pairs: usize, seed: u64) -> Self {
        Probe {
            e,
            pairs,
            rate_factor: crate::theory::enskog_pair_rate(n, density),
            tally: ChaosTally::default(),
            snapshots: [0.0; 3],
            rng: rand::SeedableRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15),
        }
    }

    /// Advance `state` by `h` with `dynamics`, measuring the collisions' change of the power
    /// sums against the Boltzmann prediction at the advance's start and end.
    pub fn advance(
        &mut self,
        dynamics: &mut dyn Dynamics,
        state: &mut State,
        h: f64,
    ) -> Result<(), DynamicsError> {
        let p0 = power_sums(&state.vel);
        let start = pair_averages(&state.vel, self.e, self.pairs, &mut self.rng);
        let c0 = dynamics.counters().collisions;
        dynamics.advance(state, h)?;
        let p1 = power_sums(&state.vel);
        let stop = pair_averages(&state.vel, self.e, self.pairs, &mut self.rng);
        let observed = std::array::from_fn(|k| p1[k] - p0[k]);
        let collisions = dynamics.counters().collisions - c0;
        self.tally
            .add(&start, &stop, observed, collisions, self.rate_factor, h);
        let n = state.len() as f64;
        for p in [p0, p1] {
            self.snapshots[0] += 0.6 * p[1] * n / (p[0] * p[0]) - 1.0;
            self.snapshots[1] += p[0] / (3.0 * n);
            self.snapshots[2] += 1.0;
        }
        Ok(())
    }

    /// Mean a2 and mean T of the snapshots measured.
    pub fn snapshot_means(&self) -> (f64, f64) {
        (
            self.snapshots[0] / self.snapshots[2],
            self.snapshots[1] / self.snapshots[2],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::collide;
    use rand::SeedableRng;

    fn normal(rng: &mut impl Rng) -> f64 {
        let (u, w): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * w).cos()
    }

    /// The closed form against collisions made by the crate's own rule, n drawn uniformly on
    /// the sphere and weighted by |g . n| (an independent route to the same average).
    #[test]
    fn pair_change_is_the_average_of_real_collisions() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for &e in &[0.8, 0.95, 0.3] {
            let v1 = [0.7, -0.2, 0.4];
            let v2 = [-0.3, 0.5, 0.1];
            let exact = pair_change(v1, v2, e);
            let (mut w, mut sum, mut sum2) = (0.0, [0.0; 3], [0.0; 3]);
            let m = 400_000;
            for _ in 0..m {
                let n = [normal(&mut rng), normal(&mut rng), normal(&mut rng)];
                let n = n.map(|x| x / norm2(n).sqrt());
                let gn = dot([v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]], n);
                // The rule collides an approaching pair: dr = r_i - r_j along -n for g . n > 0.
                let dr = n.map(|x| -x * gn.signum());
                let (mut a, mut b) = (v1, v2);
                collide(&mut a, &mut b, dr, e);
                let before = power_sums(&[v1, v2]);
                let after = power_sums(&[a, b]);
                w += gn.abs();
                for k in 0..3 {
                    let d = after[k] - before[k];
                    sum[k] += gn.abs() * d;
                    sum2[k] += gn.abs() * d * d;
                }
            }
            for k in 0..3 {
                let mean = sum[k] / w;
                let sd = (sum2[k] / w - mean * mean).sqrt() / (m as f64).sqrt();
                assert!(
                    (mean - exact[k]).abs() < 4.0 * sd + 1e-12,
                    "e = {e}, k = {}: Monte Carlo {mean} +- {sd} against {}",
                    k + 1,
                    exact[k]
                );
            }
        }
    }

    /// For Maxwellian velocities at temperature T the energy lost per collision is
    /// (1 - e^2) T (kinetic theory: <(g . n)^2> over collisions is 4T), i.e. S_1 changes by
    /// -2 (1 - e^2) T, and <|g|> = 4 sqrt(T / pi).
    #[test]
    fn pair_averages_of_a_maxwellian_match_kinetic_theory() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let t: f64 = 0.3;
        let vel: Vec<Vec3> = (0..200_000)
            .map(|_| [0; 3].map(|_| t.sqrt() * normal(&mut rng)))
            .collect();
        let e = 0.8;
        let p = pair_averages(&vel, e, 2_000_000, &mut rng);
        let d2 = -2.0 * (1.0 - e * e) * t;
        // Relative errors: the sample's own T (1 / sqrt(N) scale) and the pairs' noise.
        assert!(
            (p.per_collision[0] / d2 - 1.0).abs() < 0.01,
            "{p:?} against {d2}"
        );
        let g = 4.0 * (t / std::f64::consts::PI).sqrt();
        assert!((p.mean_g / g - 1.0).abs() < 0.005, "{p:?} against {g}");
    }
}
