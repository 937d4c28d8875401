//! DSMC: direct simulation Monte Carlo of the homogeneous Enskog-Boltzmann equation of the same
//! model (`method = "dsmc"`, docs/physics.md "DSMC").
//!
//! Only velocities matter: the gas is homogeneous, positions are never moved. Collisions are a
//! Poisson process over the N (N - 1) / 2 pairs, pair (i, j) colliding at the rate
//! `pi chi g_ij / V` (V = N / n, sigma = 1, chi = Carnahan-Starling's contact value at the
//! scene's density), so that the collision frequency per particle is
//! `omega = 4 sqrt(pi) n chi sqrt(T) (1 - a2/16 ...)`, the Enskog frequency the program prints
//! and that MD has at the same density: the time unit, T_ss and tau are those of the MD and of
//! the printed energy balance. chi only sets the time scale (the homogeneous Enskog operator is
//! chi times Boltzmann's); the a_k are Boltzmann values.
//!
//! The majorant (null-collision) method, exact in continuous time: attempts come at the total
//! rate `Lambda = (N - 1) pi n chi B / 2` (exponential waiting times), each picks a uniform pair and
//! is accepted with probability `g_ij / B`, with `B = 2 v_bound >= |v_i| + |v_j| >= g_ij`. The
//! accepted pair collides with an impact direction n_hat of density `|g . n_hat|` on the sphere
//! (the hard-sphere kernel), drawn through its elastic image: the elastically scattered relative
//! velocity `g omega_hat` is uniform on the sphere of radius g, and n_hat is along
//! `g - g omega_hat`; the velocities then change by [`collision::collide`], the MD's own
//! restitution rule. `v_bound` is the exact largest speed at the start of each
//! [`Dsmc::advance`] and is raised whenever a collision (or a Wiener increment) makes a faster
//! particle; raising the attempt rate whenever the bound rises keeps the thinning exact (a
//! majorant may depend on the past, it only has to bound the rates at every instant).
//!
//! Continuum thermostat (`thermostat.dt = 0`): each velocity component gets the Wiener increment
//! of variance `D s` over a time s, `D = r Var(xi)` (the discrete kicks' heating rate per
//! component, [`crate::theory::heating_rate`]). A particle is brought up to date when it is
//! touched (picked for an attempt) and at the end of every advance (the sync), with Gaussian
//! increments over the time since it was last touched, then the centre-of-mass velocity is
//! removed ([`crate::stages::com::remove_com`]), as the kicks' COM reset does in the limit
//! dt -> 0. Between touches the true velocities would diffuse, so `v_bound` gets a margin of 6
//! standard deviations of the norm of the increment over the advance; an attempt whose relative
//! speed still exceeds B (the thinning would then be inexact) is counted in
//! [`DsmcStats::bound_exceeded`], which the runs report.
//!
//! Random numbers: Philox keyed by the task key, attempt a uses the eight words of lanes
//! `2 (a % 4)` and `2 (a % 4) + 1` of `draw_lanes(key, stream, a / 4, 0..8)`; the Wiener
//! increments use their own streams ([`Stream::DsmcNoise`], [`Stream::DsmcSync`]). The attempt
//! that would fall past the end of an advance is discarded (memoryless waiting times), so the
//! whole generator state is [`DsmcCounters`], and a checkpoint holding it resumes bit for bit.

pub mod bench;

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::collision;
use crate::geometry::{Vec3, norm2};
use crate::philox::{self, Stream};
use crate::stages::kick::{centered_uniform_f32, gaussian_xi, open_unit_f32};
use crate::stages::normal::{ln_unit, sincos_turns};
use crate::state::State;
use crate::theory::chi_carnahan_starling;

/// Attempts per Philox batch: 32 words of eight lanes, eight words an attempt.
const PER_BATCH: u64 = 4;

/// Parameters of a DSMC run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DsmcConfig {
    /// Normal coefficient of restitution e.
    pub restitution: f64,
    /// Number density n (sigma^-3): with chi(n) it sets the time unit (module doc).
    pub density: f64,
    /// Philox key of the attempts and Wiener increments (the task's kick seed, or the seed for
    /// the relaxation).
    pub key: u64,
    /// The stream of the attempts: [`Stream::Dsmc`] for tasks, [`Stream::DsmcRelax`] for the
    /// relaxation.
    pub stream: Stream,
    /// Continuum thermostat: the variance per component and unit time `D = r Var(xi)` of the
    /// Wiener increments (`None`: no continuum heating; discrete kicks are the stages').
    pub diffusion: Option<f64>,
}

/// The generator state of a DSMC run: what a checkpoint must hold to resume bit for bit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DsmcCounters {
    /// Collision attempts drawn so far (including each advance's discarded last one).
    pub attempts: u64,
    /// Syncs of the continuum thermostat so far (one per advance with `diffusion`).
    pub syncs: u64,
}

/// Work counters (not part of the results, reported in run.json).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct DsmcStats {
    /// Attempts drawn (this process, not across resumes).
    pub attempts: u64,
    /// Attempts accepted (collisions).
    pub accepted: u64,
    /// Times the bound rose within an advance (a collision or increment made a faster particle).
    pub bound_raises: u64,
    /// Attempts whose relative speed exceeded the bound in force (continuum thermostat only;
    /// 0 means the thinning was exact).
    pub bound_exceeded: u64,
}

/// A velocity that is not finite: the run cannot go on.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error(
    "DSMC: a velocity is not finite (largest speed {speed}); check thermostat.r and the initial velocities"
)]
pub struct DsmcError {
    /// The largest speed found (NaN or infinite).
    pub speed: f64,
}

/// The DSMC engine: advances the velocities of a [`State`] by collisions (and the continuum
/// thermostat), keeping its counters.
#[derive(Clone, Debug)]
pub struct Dsmc {
    /// The run's parameters.
    pub config: DsmcConfig,
    /// The generator state (checkpointed).
    pub counters: DsmcCounters,
    /// Work counters.
    pub stats: DsmcStats,
    /// Time each particle was last brought up to date (continuum thermostat), by slot.
    touched: Vec<f64>,
    /// Words of batch `batch_of`.
    words: [[u32; 8]; 4],
    batch_of: u64,
}

/// Uniform index in `0..n` from a 64-bit word pair (multiply-shift: bias below n 2^-64).
#[inline(always)]
fn pick(lo: u32, hi: u32, n: usize) -> usize {
    let u = ((hi as u64) << 32) | lo as u64;
    ((u as u128 * n as u128) >> 64) as usize
}

/// Uniform in [0, 1) from a word, exact in f64.
#[inline(always)]
fn unit(u: u32) -> f64 {
    u as f64 * (1.0 / 4_294_967_296.0)
}

/// The largest speed squared (NaN if a component is NaN, infinite if one is infinite).
fn max_speed2(vel: &[Vec3]) -> f64 {
    vel.iter()
        .map(|v| norm2(*v))
        .fold(0.0, |m, s| if s > m || s.is_nan() { s } else { m })
}

/// Add the Wiener increment `sd xi` (xi three unit normals of words `w`) to `v`.
#[inline(always)]
fn wiener(v: &mut Vec3, sd: f64, w: [u32; 4]) {
    let xi = gaussian_xi(w);
    for c in 0..3 {
        v[c] += sd * xi[c];
    }
}

impl Dsmc {
    /// A DSMC engine at counter zero.
    pub fn new(config: DsmcConfig) -> Self {
        Self {
            config,
            counters: DsmcCounters::default(),
            stats: DsmcStats::default(),
            touched: Vec::new(),
            words: [[0; 8]; 4],
            batch_of: u64::MAX,
        }
    }

    /// Collision attempts per unit time and unit bound B for N particles:
    /// `(N - 1) pi n chi / 2`, the N (N - 1) / 2 pairs times the pair rate `pi chi B / V`.
    pub fn attempt_rate_per_bound(&self, n: usize) -> f64 {
        let d = self.config.density;
        0.5 * (n as f64 - 1.0) * PI * d * chi_carnahan_starling(d)
    }

    /// The eight words of attempt `a`.
    #[inline(always)]
    fn attempt_words(&mut self, a: u64) -> [u32; 8] {
        let batch = a / PER_BATCH;
        if batch != self.batch_of {
            const LANES: [u32; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
            let w = philox::draw_lanes(self.config.key, self.config.stream, batch, &LANES);
            for k in 0..PER_BATCH as usize {
                for (q, word) in w.iter().enumerate() {
                    self.words[k][q] = word[2 * k];
                    self.words[k][4 + q] = word[2 * k + 1];
                }
            }
            self.batch_of = batch;
        }
        self.words[(a % PER_BATCH) as usize]
    }

    /// Advance the velocities of `state` by a time `h` (`state.time` moves by `h`; positions
    /// stay), counting collisions and dissipated energy in `state`.
    pub fn advance(&mut self, state: &mut State, h: f64) -> Result<(), DsmcError> {
        let n = state.len();
        let t0 = state.time;
        let t_end = t0 + h;
        let e = self.config.restitution;
        let per_bound = self.attempt_rate_per_bound(n);
        let v2 = max_speed2(&state.vel);
        if !v2.is_finite() {
            return Err(DsmcError { speed: v2.sqrt() });
        }
        // Continuum thermostat: every particle is up to date at t0 (synced at the last end).
        let margin = match self.config.diffusion {
            Some(d) => {
                self.touched.clear();
                self.touched.resize(n, t0);
                6.0 * (3.0 * d * h).sqrt()
            }
            None => 0.0,
        };
        let mut v_bound = v2.sqrt() + margin;
        let mut bound = 2.0 * v_bound;
        let mut rate = per_bound * bound;
        let mut t = t0;
        let vel = &mut state.vel;
        loop {
            let a = self.counters.attempts;
            let w = self.attempt_words(a);
            self.counters.attempts += 1;
            self.stats.attempts += 1;
            t += -f64::from(ln_unit(open_unit_f32(w[0]))) / rate;
            if !(t <= t_end) || rate == 0.0 {
                break;
            }
            // The bound this attempt was drawn under: its acceptance is g / b_gen.
            let b_gen = bound;
            let i = pick(w[1], w[2], n);
            let mut j = pick(w[3], w[4], n - 1);
            j += usize::from(j >= i);
            if let Some(d) = self.config.diffusion {
                let mut raised = false;
                for (k, p) in [i, j].into_iter().enumerate() {
                    let sd = (d * (t - self.touched[p])).sqrt();
                    wiener(
                        &mut vel[p],
                        sd,
                        philox::draw(self.config.key, Stream::DsmcNoise, a, k as u32),
                    );
                    self.touched[p] = t;
                    let s = norm2(vel[p]).sqrt();
                    if s > v_bound {
                        v_bound = s;
                        raised = true;
                    }
                }
                let g2 = norm2(collision_g(vel, i, j));
                if g2 > b_gen * b_gen {
                    self.stats.bound_exceeded += 1;
                }
                if raised {
                    self.stats.bound_raises += 1;
                    bound = 2.0 * v_bound;
                    rate = per_bound * bound;
                }
            }
            let g = collision_g(vel, i, j);
            let g2 = norm2(g);
            let u = unit(w[5]) * b_gen;
            if u * u >= g2 {
                continue;
            }
            // omega_hat uniform on the sphere: z uniform in [-1, 1), azimuth 2 pi C.
            let z = 2.0 * philox::centered_uniform(w[6]);
            let (s, c) = sincos_turns(centered_uniform_f32(w[7]));
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let gm = g2.sqrt();
            let omega = [rho * f64::from(c), rho * f64::from(s), z];
            let dr = [
                g[0] - gm * omega[0],
                g[1] - gm * omega[1],
                g[2] - gm * omega[2],
            ];
            if norm2(dr) > 0.0 {
                let (lo, hi) = if i < j { (i, j) } else { (j, i) };
                let (a_lo, a_hi) = vel.split_at_mut(hi);
                let (vi, vj) = if i < j {
                    (&mut a_lo[lo], &mut a_hi[0])
                } else {
                    (&mut a_hi[0], &mut a_lo[lo])
                };
                state.energy_dissipated += collision::collide(vi, vj, dr, e);
                let s = norm2(*vi).max(norm2(*vj));
                if s > v_bound * v_bound {
                    v_bound = s.sqrt();
                    bound = 2.0 * v_bound;
                    rate = per_bound * bound;
                    self.stats.bound_raises += 1;
                }
            }
            state.collisions += 1;
            self.stats.accepted += 1;
        }
        state.time = t_end;
        if let Some(d) = self.config.diffusion {
            let s = self.counters.syncs;
            for (p, v) in state.vel.iter_mut().enumerate() {
                let sd = (d * (t_end - self.touched[p])).sqrt();
                wiener(
                    v,
                    sd,
                    philox::draw(self.config.key, Stream::DsmcSync, s, state.id[p]),
                );
            }
            self.counters.syncs += 1;
            crate::stages::com::remove_com(&mut state.vel).map_err(|_| DsmcError {
                speed: max_speed2(&state.vel).sqrt(),
            })?;
        }
        Ok(())
    }
}

/// `v_i - v_j`.
#[inline(always)]
fn collision_g(vel: &[Vec3], i: usize, j: usize) -> Vec3 {
    crate::geometry::sub(vel[i], vel[j])
}

#[cfg(test)]
#[path = "tests.rs"]
mod tests;
