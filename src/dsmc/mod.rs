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
//! `g - g omega_hat`; the velocities then change by [`crate::collision::collide`], the MD's own
//! restitution rule (in closed form, `scatter`). `v_bound` is the exact largest speed at the
//! start of each [`Dsmc::advance`] and is raised whenever a collision (or a Wiener increment)
//! makes a faster particle; raising the attempt rate whenever the bound rises keeps the
//! thinning exact (a majorant may depend on the past, it only has to bound the rates at every
//! instant). A long advance without the continuum thermostat (the relaxation, the elastic
//! benchmark's calls) takes a tighter majorant instead, two tiers of slots with bounds V/2 and V
//! (`tiers.rs`: 2.7 attempts per collision at N = 1e5 against 4.9), whose attempts are counted
//! by Poisson draws rather than timed.
//!
//! Continuum thermostat (`thermostat.dt = 0`): each velocity component gets the Wiener increment
//! of variance `D s` over a time s, `D = r Var(xi)` (the discrete kicks' heating rate per
//! component, [`crate::theory::heating_rate`]). A particle is brought up to date when it is
//! touched (picked for an attempt) and at the end of every advance (the sync), with Gaussian
//! increments over the time since it was last touched, then the centre-of-mass velocity is
//! removed ([`crate::stages::com::remove_com`]), as the kicks' COM reset does in the limit
//! dt -> 0. Between touches the true velocities would diffuse, so `v_bound` gets a margin of 6
//! standard deviations of the norm of an increment; the advance runs in pieces, each with the
//! margin over the piece alone, the particles it would not cover brought up to date at the
//! piece's start (`pieces.rs`). An attempt whose relative speed still exceeds B (the thinning
//! would then be inexact) is counted in [`DsmcStats::bound_exceeded`], which the runs report.
//!
//! Random numbers (`words.rs`): Philox keyed by the task key seeds each batch of 64 attempts
//! (four xoshiro256++ lanes from `draw(key, stream, a / 64, 0..8)`), which give attempt a its
//! waiting time, i, j, acceptance and, with the continuum thermostat, the two Wiener increments
//! of its pair; an accepted one takes the words of `draw(key, DsmcScatter, a / 64, a % 64)` for
//! omega_hat; the syncs use [`Stream::DsmcSync`], the pieces' updates [`Stream::DsmcPiece`],
//! the tiers' attempt counts [`Stream::DsmcSegment`]. The attempts are handled a batch at a
//! time (`batched.rs` without the continuum thermostat, `continuum.rs` with it, `tiers.rs` for
//! the long advances), with the result of the attempt-by-attempt loop (`Dsmc::advance_sequential`, the unit tests' reference). The
//! attempt that would fall past the end of an advance is discarded (memoryless waiting times),
//! so the whole generator state is [`DsmcCounters`], and a checkpoint holding it resumes bit for
//! bit.

mod batched;
pub mod bench;
mod continuum;
#[cfg(target_arch = "x86_64")]
mod continuum_avx2;
mod pieces;
mod scatter;
mod sequential;
mod tier_layout;
mod tiers;
mod words;
#[cfg(target_arch = "x86_64")]
mod words_avx2;

use scatter::{Slot, collision_g, scatter};
use words::decode;

use serde::{Deserialize, Serialize};

use crate::geometry::{Vec3, norm2};
use crate::philox::Stream;
use crate::stages::kick::{centered_uniform_f32, open_unit_f32};
use crate::state::State;

/// Attempts per batch: one eight-lane Philox draw at step word `attempt / 64` seeds its words
/// (`words.rs`).
const PER_BATCH: u64 = 64;

/// Parameters of a DSMC run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DsmcConfig {
    /// Restitution e (the DSMC ignores the collapse guard: the Boltzmann limit has no collapse).
    pub physics: crate::collision::Physics,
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
    /// The attempts of batch `batch_of.0`, decoded by the pair rule `batch_of.1`.
    batch: Box<Batch>,
    batch_of: (u64, PairRule),
    /// The attempts of batch `next_of.0` by the pair rule `next_of.1`, decoded one batch ahead
    /// so that their velocities' prefetches have a batch's time to arrive.
    next: Box<Batch>,
    next_of: (u64, PairRule),
    /// Take the attempt-by-attempt loop even without the continuum thermostat (the unit tests'
    /// reference for the batched ones).
    sequential: bool,
    /// Windows of the batched continuum path cut short by a particle occurring twice
    /// (`continuum.rs`; the unit tests check that the cut is exercised).
    cut_windows: u64,
    /// The continuum path's table of the particles of a window.
    seen: continuum::Seen,
    /// Particles brought up to date at the start of a piece (`pieces.rs`; the unit tests check
    /// that the resync is exercised).
    resyncs: u64,
    /// The largest speed squared of each chunk of slots at a piece's start (`pieces.rs`).
    chunk_max: Vec<f64>,
    /// The two-tier layout of a long advance's velocities (`tiers.rs`).
    tiers: tier_layout::Tiers,
    /// Spare slots per tier instead of [`tier_layout::slack`]'s (the unit tests make the tiers fill,
    /// so that their rebuild is exercised).
    tier_slack: Option<usize>,
    /// Expected uniform attempts per particle from which an advance takes the tiers
    /// ([`tiers::TIERS_FROM`]; the unit tests force or forbid them).
    tiers_from: f64,
    /// Layouts rebuilt within an advance (the unit tests check that it is exercised).
    tier_rebuilds: u64,
    /// Each slot's last attempt in the tiers' current window (`tiers::SlotStamps`).
    stamps: tiers::SlotStamps,
    /// Collisions of the tiers' loops whose particles a later attempt of the window involves
    /// (the unit tests check that this path is exercised, and the same in both loops).
    tier_touches: u64,
}

/// The majorant in force during an advance: the speed bound `v`, the pair bound `b = 2 v` that
/// acceptances are drawn against, and `inv_rate = 1 / (per_bound b)`, the attempt rate's inverse
/// (a waiting time is a unit exponential times it).
#[derive(Clone, Copy, Debug)]
struct Majorant {
    v: f64,
    b: f64,
    inv_rate: f64,
    per_bound: f64,
}

impl Majorant {
    #[inline(always)]
    fn new(v: f64, per_bound: f64) -> Self {
        let b = 2.0 * v;
        Self {
            v,
            b,
            inv_rate: 1.0 / (per_bound * b),
            per_bound,
        }
    }

    /// Raise the speed bound to `v` (a speed above the bound in force): the pair bound and the
    /// attempt rate follow, which keeps the thinning exact (module doc).
    #[inline(always)]
    fn raise(&mut self, v: f64) {
        *self = Self::new(v, self.per_bound);
    }
}

/// Index in `0..n` from a word by multiply-shift, and whether it is exactly uniform: Lemire's
/// rule, the index is uniform given that the low word of `u n` is at least `2^32 mod n`
/// ([`reject_share`]). A DSMC attempt whose index fails it is a null event, and the attempt
/// rate is raised by the inverse of the share kept, so the thinning stays exact.
#[inline(always)]
fn pick(u: u32, n: usize) -> (usize, bool) {
    let m = u as u64 * n as u64;
    let threshold = ((1u64 << 32) % n as u64) as u32;
    ((m >> 32) as usize, (m as u32) >= threshold)
}

/// The share of words for which [`pick`] over `0..n` is rejected: `(2^32 mod n) / 2^32`.
fn reject_share(n: usize) -> f64 {
    ((1u64 << 32) % n as u64) as f64 / 4_294_967_296.0
}

/// How an attempt's two words become its pair of slots: i by [`pick`] over `0..n_i`, then
/// mapped by [`PairRule::slot`] (slots below `split` weigh 1, the others 2: a virtual index
/// below `split` is the slot itself, above it two virtual indices share a slot); j by [`pick`]
/// over `0..n_j`, moved past i. The uniform rule over N slots is `n_i = split = N`,
/// `n_j = N - 1`; the tiers' rule (`tiers.rs`) weighs the fast tier's slots twice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PairRule {
    n_i: usize,
    split: usize,
    n_j: usize,
    /// Whether the attempts' waiting times are decoded (the tiers count their attempts).
    timed: bool,
}

impl PairRule {
    /// No rule: the key of a batch not decoded yet.
    const NONE: PairRule = PairRule {
        n_i: 0,
        split: 0,
        n_j: 0,
        timed: true,
    };

    /// Every pair of `0..n` alike.
    fn uniform(n: usize) -> Self {
        Self {
            n_i: n,
            split: n,
            n_j: n - 1,
            timed: true,
        }
    }

    /// The slot of a virtual index `v < n_i`.
    #[inline(always)]
    fn slot(self, v: usize) -> usize {
        if v < self.split {
            v
        } else {
            self.split + ((v - self.split) >> 1)
        }
    }

    /// The share of attempts whose two words are both in [`pick`]'s exact share.
    fn kept(self) -> f64 {
        (1.0 - reject_share(self.n_i)) * (1.0 - reject_share(self.n_j))
    }
}

/// The attempts of one Philox batch, decoded.
#[derive(Clone, Debug)]
struct Batch {
    /// Unit exponential waiting times (`-ln U`, U = [`open_unit_f32`] of a word, in f32).
    wait: [f64; PER_BATCH as usize],
    /// The first index i of the pair, from a word by [`pick`]; `u32::MAX` for a null attempt (an index
    /// outside [`pick`]'s exact share).
    pi: [u32; PER_BATCH as usize],
    /// The second index j != i, from another word; `u32::MAX` for a null attempt.
    pj: [u32; PER_BATCH as usize],
    /// Acceptance uniform in [0, 1).
    accept: [f64; PER_BATCH as usize],
    /// The unit normals of the Wiener increments of the pair's two particles (continuum
    /// thermostat only).
    noise: [[[f32; 3]; 2]; PER_BATCH as usize],
    /// The xoshiro outputs the fields above are decoded from (scratch of [`words::decode`],
    /// kept here so that a batch's decode writes them without clearing 2.5 KB first).
    words: [u64; 5 * PER_BATCH as usize],
}

impl Batch {
    const EMPTY: Batch = Batch {
        wait: [0.0; PER_BATCH as usize],
        pi: [0; PER_BATCH as usize],
        pj: [0; PER_BATCH as usize],
        accept: [0.0; PER_BATCH as usize],
        noise: [[[0.0; 3]; 2]; PER_BATCH as usize],
        words: [0; 5 * PER_BATCH as usize],
    };
}

/// Uniform in [0, 1) from a word, exact in f64.
#[inline(always)]
fn unit(u: u32) -> f64 {
    u as f64 * (1.0 / 4_294_967_296.0)
}

/// The largest speed squared (NaN if a component is NaN, infinite if one is infinite), on one
/// core: the moments' AVX2 pass where the processor has it (it runs after every kick, and was a
/// third of the DSMC's time at dt = 1 as a scalar loop), else a branch-free pass, the ordered
/// fold only where a speed is not finite.
#[inline(always)]
fn max_speed2(vel: &[Vec3]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::stages::kick::uses_avx2() {
        // SAFETY: the processor has AVX2 and FMA (checked just above).
        return unsafe { crate::stages::reduce_avx2::max_speed2(vel) };
    }
    let (mut m, mut finite) = (0.0f64, true);
    for v in vel {
        let s = norm2(*v);
        m = if s > m { s } else { m };
        finite &= s.is_finite();
    }
    if finite {
        return m;
    }
    vel.iter()
        .map(|v| norm2(*v))
        .fold(0.0, |m, s| if s > m || s.is_nan() { s } else { m })
}

/// Add the Wiener increment `sd xi` (xi three unit normals) to `v`.
#[inline(always)]
fn wiener(v: &mut Vec3, sd: f64, xi: [f32; 3]) {
    for c in 0..3 {
        v[c] += sd * f64::from(xi[c]);
    }
}

/// The three unit normals of Philox or xoshiro words `w` ([`crate::stages::kick::gaussian_xi`]'s
/// Box-Muller, inlined so that it fuses its multiply-adds where the caller has FMA).
#[inline(always)]
fn normals(w: [u32; 4]) -> [f32; 3] {
    crate::stages::normal::box_muller(
        open_unit_f32(w[0]),
        centered_uniform_f32(w[1]),
        open_unit_f32(w[2]),
        centered_uniform_f32(w[3]),
    )
}

/// [`normals`] of eight lanes of words (`w[c][l]`: word c of lane l), as `xi[l]`: on AVX2 the
/// kicks' eight-lane Box-Muller (the same bits), else lane by lane.
#[inline(always)]
fn normals_lanes(w: &[[u32; 8]; 4]) -> [[f32; 3]; 8] {
    #[cfg(target_arch = "x86_64")]
    if crate::stages::kick::uses_avx2() {
        use std::arch::x86_64::{__m256i, _mm256_loadu_si256};
        // SAFETY: the processor has AVX2 and FMA (checked just above); each row is 32 bytes.
        let xs = unsafe {
            let v = w.map(|r| _mm256_loadu_si256(r.as_ptr().cast::<__m256i>()));
            crate::stages::kick_avx2::normals8(&v)
        };
        return std::array::from_fn(|l| [xs[0][l], xs[1][l], xs[2][l]]);
    }
    std::array::from_fn(|l| normals([w[0][l], w[1][l], w[2][l], w[3][l]]))
}

impl Dsmc {
    /// A DSMC engine at counter zero.
    pub fn new(config: DsmcConfig) -> Self {
        Self {
            config,
            counters: DsmcCounters::default(),
            stats: DsmcStats::default(),
            touched: Vec::new(),
            batch: Box::new(Batch::EMPTY),
            batch_of: (u64::MAX, PairRule::NONE),
            next: Box::new(Batch::EMPTY),
            next_of: (u64::MAX, PairRule::NONE),
            sequential: false,
            cut_windows: 0,
            seen: continuum::Seen::new(),
            resyncs: 0,
            chunk_max: Vec::new(),
            tiers: tier_layout::Tiers::default(),
            tier_slack: None,
            tiers_from: tiers::TIERS_FROM,
            tier_rebuilds: 0,
            stamps: tiers::SlotStamps::default(),
            tier_touches: 0,
        }
    }

    /// The uniform majorant's attempts per unit time and unit bound for N particles: attempts
    /// with a biased index are null events, so the rate is raised by the share kept.
    fn uniform_per_bound(&self, n: usize) -> f64 {
        self.attempt_rate_per_bound(n) / PairRule::uniform(n).kept()
    }

    /// Collision attempts per unit time and unit bound B for N particles:
    /// `(N - 1) pi n chi / 2`, the N (N - 1) / 2 pairs times the pair rate `pi chi B / V`.
    pub fn attempt_rate_per_bound(&self, n: usize) -> f64 {
        crate::theory::enskog_pair_rate(n, self.config.density)
    }

    /// The batch of the next attempt, made current, and the attempt's index within it.
    #[inline(always)]
    fn next_attempt<T>(&mut self, vel: &[T], rule: PairRule) -> (u64, usize) {
        let a = self.counters.attempts;
        let batch = a / PER_BATCH;
        if (batch, rule) != self.batch_of {
            self.fill(batch, vel, rule);
        }
        (batch, (a % PER_BATCH) as usize)
    }

    /// Make `batch` the current batch (decoded one batch ahead where it was the next one), then
    /// decode the one after it and prefetch its pairs' velocities.
    #[inline(always)]
    fn fill<T>(&mut self, batch: u64, vel: &[T], rule: PairRule) {
        let n = vel.len();
        if self.next_of == (batch, rule) {
            std::mem::swap(&mut self.batch, &mut self.next);
        } else {
            decode(&self.config, batch, vel, rule, &mut self.batch);
        }
        self.batch_of = (batch, rule);
        decode(&self.config, batch + 1, vel, rule, &mut self.next);
        self.next_of = (batch + 1, rule);
        if self.touched.len() == n {
            for (&i, &j) in self.next.pi.iter().zip(&self.next.pj) {
                if i != u32::MAX {
                    prefetch(&self.touched, i as usize);
                    prefetch(&self.touched, j as usize);
                }
            }
        }
    }

    /// Advance the velocities of `state` by a time `h` (`state.time` moves by `h`; positions
    /// stay), counting collisions and dissipated energy in `state`. Built twice, for AVX2 + FMA
    /// where the processor has them (the f32 `ln` and `sincos` fuse their multiply-adds in
    /// hardware instead of calling `fmaf`) and portably: the same operations, so the same bits.
    pub fn advance(&mut self, state: &mut State, h: f64) -> Result<(), DsmcError> {
        #[cfg(target_arch = "x86_64")]
        if crate::stages::kick::uses_avx2() {
            // SAFETY: the processor has AVX2 and FMA (checked at run time just above).
            return unsafe { self.advance_fma(state, h) };
        }
        self.advance_body(state, h)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn advance_fma(&mut self, state: &mut State, h: f64) -> Result<(), DsmcError> {
        self.advance_body(state, h)
    }

    #[inline(always)]
    fn advance_body(&mut self, state: &mut State, h: f64) -> Result<(), DsmcError> {
        let n = state.len();
        let t0 = state.time;
        let t_end = t0 + h;
        let per_bound = self.uniform_per_bound(n);
        let Some(d) = self.config.diffusion else {
            let v2 = max_speed2(&state.vel);
            if !v2.is_finite() {
                return Err(DsmcError { speed: v2.sqrt() });
            }
            if self.takes_tiers(n, h, per_bound, v2) {
                if self.sequential {
                    self.advance_tiers_sequential(state, t_end, v2);
                } else {
                    self.advance_tiers(state, t_end, v2);
                }
                return Ok(());
            }
            if self.sequential {
                // The reference loop of the batched path (unit tests).
                self.advance_sequential(state, t_end, per_bound, v2.sqrt());
                state.time = t_end;
            } else {
                self.advance_batched(state, t_end, per_bound, v2);
            }
            return Ok(());
        };
        // Continuum thermostat: every particle is up to date at t0 (synced at the last end).
        let v2 = max_speed2(&state.vel);
        if !v2.is_finite() {
            return Err(DsmcError { speed: v2.sqrt() });
        }
        self.touched.clear();
        self.touched.resize(n, t0);
        self.advance_pieces(state, h, per_bound, v2, d)?;
        let lanes = words::Lanes::new(self.config.key, Stream::DsmcSync, self.counters.syncs);
        for (c, (vs, ids)) in state.vel.chunks_mut(8).zip(state.id.chunks(8)).enumerate() {
            let mut id8 = [ids[0]; 8];
            id8[..ids.len()].copy_from_slice(ids);
            let w = lanes.draw(&id8);
            let xi = normals_lanes(&w);
            for (l, v) in vs.iter_mut().enumerate() {
                let sd = (d * (t_end - self.touched[8 * c + l])).sqrt();
                wiener(v, sd, xi[l]);
            }
        }
        self.counters.syncs += 1;
        crate::stages::com::remove_com(&mut state.vel).map_err(|_| DsmcError {
            speed: max_speed2(&state.vel).sqrt(),
        })?;
        Ok(())
    }
}

/// Ask for the cache lines of `vel[i]` (at most 24 bytes, at most two lines) if `i` is a slot.
#[inline(always)]
fn prefetch<T>(vel: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(v) = vel.get(i) {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = (v as *const T).cast::<i8>();
        // SAFETY: prefetches never fault; the addresses lie within `v` (the second one is only
        // asked for where `v` is wider than 16 bytes).
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            if size_of::<T>() > 16 {
                _mm_prefetch::<_MM_HINT_T0>(p.add(16));
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (vel, i);
}

#[cfg(test)]
#[path = "tests.rs"]
mod tests;
