//! The DSMC advance without the continuum thermostat, a batch of attempts at a time.
//!
//! The same attempts, decisions and collisions as the sequential loop of
//! [`Dsmc::advance`] (bit for bit: the same words, the same arithmetic, in the same order), but
//! the work is split by kind over the [`PER_BATCH`] attempts of a batch: first the attempt
//! times (the running sum `t += w / Lambda`, in attempt order) and where the advance ends,
//! then, a window of [`WINDOW`] attempts at a time, every attempt's acceptance
//! `(u B)^2 < g^2` into a bit mask without a branch, the scattering words of the accepted ones
//! drawn eight Philox lanes at a time, and the accepted attempts in order. A decision stays
//! valid until a collision changes one of its two velocities or the bound: after each
//! collision the later attempts of the window are checked for either particle (a vectorised
//! scan), and on a hit or a bound raise the later decisions (and, for a raise, the times) are
//! recomputed from the current velocities. The continuum thermostat, which changes both
//! velocities at every attempt, has its own windows (`continuum.rs`).

use super::words::ScatterWords;
use super::{Batch, Dsmc, Majorant, PER_BATCH, PairRule, collision_g, scatter};
use crate::geometry::norm2;
use crate::state::State;

const B: usize = PER_BATCH as usize;

/// Attempts decided at once: a collision's check of the later decisions scans at most this many.
pub(super) const WINDOW: usize = 32;

/// Attempt times from `start` on, `t += wait[k] * inv_rate` in order, into `times`; returns the
/// first attempt past `t_end` (or whose time is NaN: it is discarded, the advance ends), or
/// [`B`] if the batch ends first. Not inlined: inside the advance's loops the running time
/// was kept on the stack, a store and a load on every attempt's dependency chain.
#[inline(never)]
pub(super) fn times_from(
    wait: &[f64; B],
    start: usize,
    mut t: f64,
    inv_rate: f64,
    t_end: f64,
    times: &mut [f64; B],
) -> usize {
    for k in start..B {
        t += wait[k] * inv_rate;
        times[k] = t;
        if t.is_nan() || t > t_end {
            return k;
        }
    }
    B
}

/// The accepted attempts among `start..end` at bound `bound`, as bits: attempt k is accepted
/// unless `(accept_k bound)^2 >= g^2` (null attempts never are).
#[inline(always)]
pub(super) fn decide(
    b: &Batch,
    vel: &[crate::geometry::Vec3],
    start: usize,
    end: usize,
    bound: f64,
) -> u64 {
    let mut mask = 0u64;
    for k in start..end {
        let i = b.pi[k];
        if i == u32::MAX {
            continue;
        }
        let g2 = norm2(collision_g(vel, i as usize, b.pj[k] as usize));
        let u = b.accept[k] * bound;
        // `!(u * u >= g2)`, as the sequential loop: a NaN g2 is accepted (and caught next advance).
        mask |= u64::from((u * u < g2) | g2.is_nan()) << k;
    }
    mask
}

/// Whether an attempt of `from..end` involves particle i or j.
#[inline(always)]
fn touches(b: &Batch, from: usize, end: usize, i: usize, j: usize) -> bool {
    let (i, j) = (i as u32, j as u32);
    let mut hit = false;
    for (&x, &y) in b.pi[from..end].iter().zip(&b.pj[from..end]) {
        hit |= (x == i) | (x == j) | (y == i) | (y == j);
    }
    hit
}

impl Dsmc {
    /// Count the attempts `start..` of the current batch as drawn: through `end` where it fell
    /// past the end of the advance (`end < B`: drawn and discarded; returns true, the advance
    /// ends), else to the batch's end.
    #[inline(always)]
    pub(super) fn count_batch(&mut self, start: usize, end: usize) -> bool {
        let over = end < B;
        let used = (if over { end + 1 } else { B } - start) as u64;
        self.counters.attempts += used;
        self.stats.attempts += used;
        over
    }

    /// Advance to `t_end` without the continuum thermostat, from the largest speed squared
    /// `v2` (the module doc's bound), at `per_bound` attempts per unit time and unit bound.
    #[inline(always)]
    pub(super) fn advance_batched(
        &mut self,
        state: &mut State,
        t_end: f64,
        per_bound: f64,
        v2: f64,
    ) {
        let e = self.config.physics.restitution;
        let key = self.config.key;
        let mut m = Majorant::new(v2.sqrt(), per_bound);
        let mut t = state.time;
        let mut times = [0.0f64; B];
        loop {
            let (batch, start) = self.next_attempt(&state.vel, PairRule::uniform(state.vel.len()));
            let b = &*self.batch;
            let vel = &mut state.vel;
            let mut end = times_from(&b.wait, start, t, m.inv_rate, t_end, &mut times);
            let mut scatter_words = ScatterWords::new(key, batch);
            let mut w0 = start;
            while w0 < end {
                let mut w1 = (w0 + WINDOW).min(end);
                let mut mask = decide(b, vel, w0, w1, m.b);
                scatter_words.draw(mask);
                while mask != 0 {
                    let k = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let (i, j) = (b.pi[k] as usize, b.pj[k] as usize);
                    let g = collision_g(vel, i, j);
                    let g2 = norm2(g);
                    let ws = scatter_words.get(k);
                    let [si, sj] = scatter(vel, i, j, g, g2, ws, e, &mut state.energy_dissipated);
                    let s = si.max(sj);
                    state.collisions += 1;
                    self.stats.accepted += 1;
                    if s > m.v * m.v {
                        m.raise(s.sqrt());
                        self.stats.bound_raises += 1;
                        end = times_from(&b.wait, k + 1, times[k], m.inv_rate, t_end, &mut times);
                        w1 = (w0 + WINDOW).min(end);
                        mask = decide(b, vel, k + 1, w1, m.b);
                    } else if touches(b, k + 1, w1, i, j) {
                        mask = decide(b, vel, k + 1, w1, m.b);
                    }
                }
                w0 = w1;
            }
            if self.count_batch(start, end) {
                break;
            }
            t = times[B - 1];
        }
        state.time = t_end;
    }
}
