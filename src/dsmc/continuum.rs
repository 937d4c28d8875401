//! The DSMC advance with the continuum thermostat, a window of attempts at a time.
//!
//! The same attempts, Wiener increments, decisions, collisions and counters as the sequential
//! loop of [`Dsmc::advance`] (bit for bit: the same words, the same arithmetic per particle, in
//! the same order). Every attempt changes both its velocities (the increment since each was
//! last touched), so a decision depends on everything the earlier attempts did to its two
//! particles; within a run of attempts whose particles are all distinct it depends on them only
//! through the bound. A batch is handled so:
//!
//! 1. the attempt times, `t += w / Lambda` in attempt order ([`times_from`]);
//! 2. a window of at most [`WINDOW`] attempts, cut before the first attempt that shares a
//!    particle with an earlier one of the window ([`distinct_run`]; a cut window is counted in
//!    `Dsmc::cut_windows`), gets, without a branch, each attempt's two incremented velocities
//!    (not yet stored), their pair's `g^2`, the acceptance at the window's bound as a bit mask,
//!    the `bound_exceeded` test, and a mask of the attempts whose speeds may exceed `v_bound`
//!    (squared speed above `v_bound^2 (1 - 2^-40)`: below it the exactly rounded `sqrt` cannot
//!    exceed `v_bound`, so the exact test is only made for those);
//! 3. the window's attempts are then stored in order, the accepted ones collided (their
//!    particles occur nowhere else in the window, so the later attempts' values stay valid), and
//!    at the first attempt that raises the bound (by its increment or its collision) the window
//!    ends there: the times from the next attempt on are recomputed at the new rate and the next
//!    window starts after it.
//!
//! The end of the advance (the attempt past `t_end` is discarded) and the counters are those of
//! the batched elastic path (`batched.rs`); the sync stays in [`Dsmc::advance`].

use super::batched::times_from;
use super::words::ScatterWords;
use super::{Batch, Dsmc, Majorant, PER_BATCH, PairRule, collision_g, scatter, wiener};
use crate::geometry::{Vec3, norm2, sub};
use crate::state::State;

const B: usize = PER_BATCH as usize;

/// Attempts prepared at once (at most 64, the width of the masks).
pub(super) const WINDOW: usize = 32;
const _: () = assert!(WINDOW <= 64);

/// Slots of the table of [`distinct_run`] (a power of two; 16 KiB of stamps stay in L1).
const SEEN: usize = 8192;

/// The particles of the current window, hashed (`p % SEEN`): a slot holds the window's stamp
/// if some particle of that hash occurs in it.
#[derive(Clone, Debug)]
pub(super) struct Seen {
    stamp: Vec<u16>,
    epoch: u16,
}

impl Seen {
    pub(super) fn new() -> Self {
        Self {
            stamp: Vec::new(),
            epoch: 0,
        }
    }
}

/// Whether attempt k's particles occur among the attempts `w0..k`.
#[inline(never)]
fn repeats(b: &Batch, w0: usize, k: usize) -> bool {
    let (i, j) = (b.pi[k], b.pj[k]);
    let mut hit = false;
    for (&x, &y) in b.pi[w0..k].iter().zip(&b.pj[w0..k]) {
        hit |= (x == i) | (x == j) | (y == i) | (y == j);
    }
    hit
}

/// The end of a run of attempts from `w0` (to at most `w1`) whose particles are all distinct:
/// the first attempt one of whose particles occurs earlier in `w0..` (found by hash, then
/// checked exactly), or `w1`. The run holds at
/// least attempt `w0`. Null attempts (`u32::MAX`) touch nothing and never cut the run.
#[inline(always)]
fn distinct_run(b: &Batch, w0: usize, w1: usize, seen: &mut Seen) -> usize {
    if seen.stamp.len() != SEEN {
        seen.stamp = vec![0; SEEN];
        seen.epoch = 0;
    }
    seen.epoch = seen.epoch.wrapping_add(1);
    if seen.epoch == 0 {
        seen.stamp.fill(0);
        seen.epoch = 1;
    }
    let (stamp, epoch) = (&mut seen.stamp[..SEEN], seen.epoch);
    for k in w0..w1 {
        let (i, j) = (b.pi[k], b.pj[k]);
        if i == u32::MAX {
            continue;
        }
        let (hi, hj) = (i as usize % SEEN, j as usize % SEEN);
        // Tested before either is stamped: i and j of one attempt may share a hash. A hit is
        // checked exactly (with 64 particles in 8192 slots about one window in five has a
        // hash shared by two distinct particles).
        if ((stamp[hi] == epoch) | (stamp[hj] == epoch)) && repeats(b, w0, k) {
            return k;
        }
        stamp[hi] = epoch;
        stamp[hj] = epoch;
    }
    w1
}

/// A window's prepared attempts (index m is attempt `w0 + m`).
pub(super) struct Prepared {
    /// The two velocities after their increments: component c of particle q in `v[q][c][m]`.
    pub(super) v: [[[f64; WINDOW]; 3]; 2],
    /// Accepted at the window's bound (the null attempts never are).
    pub(super) accept: u64,
    /// `g^2` above the window's bound squared (`bound_exceeded`).
    pub(super) exceeded: u64,
    /// A speed may exceed `v_bound`: the exact test is made in order.
    pub(super) near: u64,
}

/// What a window's preparation compares with: fixed over the window.
#[derive(Clone, Copy, Debug)]
pub(super) struct Limits {
    /// The variance rate D of the Wiener increments.
    pub(super) d: f64,
    /// A squared speed above it may exceed `v_bound`: the exact test is then made in order.
    pub(super) lim2: f64,
    /// The window's pair bound B (acceptances `u B`), and B^2 (`bound_exceeded`).
    pub(super) bound: f64,
    pub(super) b2: f64,
}

/// Step 2 of the module doc for attempts `w0..w1` (distinct particles), from the current
/// velocities and touch times, at bound `bound = 2 v_bound`: four attempts at a time on AVX2
/// (`continuum_avx2.rs`, the same operations), the rest one at a time.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn prepare(
    b: &Batch,
    vel: &[Vec3],
    touched: &[f64],
    times: &[f64; B],
    w0: usize,
    w1: usize,
    d: f64,
    v_bound: f64,
    bound: f64,
    out: &mut Prepared,
) {
    // Below `lim2` a squared speed's exactly rounded sqrt is at most v_bound (the factor is far
    // above the rounding of v_bound^2); a tiny v_bound (v_bound^2 inexact) checks every speed.
    let lim2 = if v_bound > 1e-100 {
        v_bound * v_bound * (1.0 - 1.0 / (1u64 << 40) as f64)
    } else {
        0.0
    };
    let lim = Limits {
        d,
        lim2,
        bound,
        b2: bound * bound,
    };
    (out.accept, out.exceeded, out.near) = (0, 0, 0);
    let mut k = w0;
    #[cfg(target_arch = "x86_64")]
    if crate::stages::kick::uses_avx2() {
        while k + 4 <= w1 {
            // SAFETY: the processor has AVX2 (checked just above); `k + 4 <= w1 <= B`, and the
            // non-null indices of the batch are slots of `vel` and `touched` (as long).
            unsafe {
                super::continuum_avx2::prepare4(b, vel, touched, times, k, k - w0, &lim, out)
            };
            k += 4;
        }
    }
    for k in k..w1 {
        prepare_one(b, vel, touched, times, k, k - w0, &lim, out);
    }
}

/// [`prepare`] of attempt k (window index m).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn prepare_one(
    b: &Batch,
    vel: &[Vec3],
    touched: &[f64],
    times: &[f64; B],
    k: usize,
    m: usize,
    lim: &Limits,
    out: &mut Prepared,
) {
    let Limits { d, lim2, bound, b2 } = *lim;
    let null = b.pi[k] == u32::MAX;
    // A null attempt reads slot 0 and its bits are cleared.
    let pq = if null {
        [0, 0]
    } else {
        [b.pi[k] as usize, b.pj[k] as usize]
    };
    let t = times[k];
    let mut s2 = [0.0; 2];
    let mut nv = [[0.0; 3]; 2];
    for q in 0..2 {
        let p = pq[q];
        let sd = (d * (t - touched[p])).sqrt();
        let mut v = vel[p];
        wiener(&mut v, sd, b.noise[k][q]);
        for (o, x) in out.v[q].iter_mut().zip(v) {
            o[m] = x;
        }
        nv[q] = v;
        s2[q] = norm2(v);
    }
    let g2 = norm2(sub(nv[0], nv[1]));
    let u = b.accept[k] * bound;
    let real = u64::from(!null);
    // `!(u * u >= g2)`, as the sequential loop: a NaN g2 is accepted.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let accepted = !(u * u >= g2);
    out.accept |= (u64::from(accepted) & real) << m;
    out.exceeded |= (u64::from(g2 > b2) & real) << m;
    out.near |= (u64::from((s2[0] > lim2) | (s2[1] > lim2)) & real) << m;
}

impl Dsmc {
    /// Advance to `t_end` with the continuum thermostat of variance rate `d`, from the bound
    /// `v_bound` (largest speed plus the margin), at `per_bound` attempts per unit time and unit
    /// bound; every `touched` is the advance's start. The sync is the caller's.
    #[inline(always)]
    pub(super) fn advance_continuum(
        &mut self,
        state: &mut State,
        t_end: f64,
        per_bound: f64,
        v_bound: f64,
        d: f64,
    ) {
        let e = self.config.physics.restitution;
        let key = self.config.key;
        let mut mj = Majorant::new(v_bound, per_bound);
        let mut t = state.time;
        let mut times = [0.0f64; B];
        let mut prep = Prepared {
            v: [[[0.0; WINDOW]; 3]; 2],
            accept: 0,
            exceeded: 0,
            near: 0,
        };
        loop {
            let (batch, start) = self.next_attempt(&state.vel, PairRule::uniform(state.vel.len()));
            let b = &*self.batch;
            let vel = &mut state.vel;
            let touched = &mut self.touched;
            let mut end = times_from(&b.wait, start, t, mj.inv_rate, t_end, &mut times);
            let mut scatter_words = ScatterWords::new(key, batch);
            let mut w0 = start;
            while w0 < end {
                let full = (w0 + WINDOW).min(end);
                let w1 = distinct_run(b, w0, full, &mut self.seen);
                self.cut_windows += u64::from(w1 < full);
                prepare(b, vel, touched, &times, w0, w1, d, mj.v, mj.b, &mut prep);
                scatter_words.draw(prep.accept << w0);
                // Attempts `w0..next` are stored; `stop`: the window ends before it.
                let mut next = w0;
                let mut stop = w1;
                let mut events = prep.accept | prep.near;
                while events != 0 {
                    let m = events.trailing_zeros() as usize;
                    events &= events - 1;
                    let k = w0 + m;
                    for c in next..=k {
                        store(b, vel, touched, &times, &prep, c - w0, c);
                    }
                    next = k + 1;
                    let (i, j) = (b.pi[k] as usize, b.pj[k] as usize);
                    let mut raised = false;
                    if prep.near & (1 << m) != 0 {
                        // The sequential loop's test, particle i then j.
                        for p in [i, j] {
                            let s = norm2(vel[p]).sqrt();
                            if s > mj.v {
                                mj.raise(s);
                                raised = true;
                            }
                        }
                        self.stats.bound_raises += u64::from(raised);
                    }
                    if prep.accept & (1 << m) != 0 {
                        let g = collision_g(vel, i, j);
                        let g2 = norm2(g);
                        let ws = scatter_words.get(k);
                        let [si, sj] =
                            scatter(vel, i, j, g, g2, ws, e, &mut state.energy_dissipated);
                        let s = si.max(sj);
                        if s > mj.v * mj.v {
                            mj.raise(s.sqrt());
                            self.stats.bound_raises += 1;
                            raised = true;
                        }
                        state.collisions += 1;
                        self.stats.accepted += 1;
                    }
                    if raised {
                        stop = k + 1;
                        end = times_from(&b.wait, stop, times[k], mj.inv_rate, t_end, &mut times);
                        break;
                    }
                }
                for c in next..stop {
                    store(b, vel, touched, &times, &prep, c - w0, c);
                }
                let done = u64::MAX >> (64 - (stop - w0));
                self.stats.bound_exceeded += u64::from((prep.exceeded & done).count_ones());
                w0 = stop;
            }
            if self.count_batch(start, end) {
                break;
            }
            t = times[B - 1];
        }
    }
}

/// Store attempt `k`'s (window index m) incremented velocities and touch times (nothing for a
/// null attempt).
#[inline(always)]
fn store(
    b: &Batch,
    vel: &mut [Vec3],
    touched: &mut [f64],
    times: &[f64; B],
    prep: &Prepared,
    m: usize,
    k: usize,
) {
    let i = b.pi[k];
    if i == u32::MAX {
        return;
    }
    let (i, j) = (i as usize, b.pj[k] as usize);
    vel[i] = std::array::from_fn(|c| prep.v[0][c][m]);
    vel[j] = std::array::from_fn(|c| prep.v[1][c][m]);
    touched[i] = times[k];
    touched[j] = times[k];
}
