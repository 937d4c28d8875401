//! The continuum thermostat's advance in pieces, each with its own bound.
//!
//! Between touches a velocity diffuses, so the bound `v_bound` of the majorant needs a margin
//! over the largest stored speed. A margin of 6 standard deviations of an increment over the
//! whole advance (`6 sqrt(3 D h)`, a third of the bound at N = 1e5 and half a mean free time)
//! made ~7 attempts per collision against the elastic 4.9. The advance is therefore cut into
//! `K` pieces of equal length, and piece p (`t_p..t_q`) is run by the attempt loops (batched or
//! sequential, the same either way) at the bound
//!
//! `V = M + m(t_q - t_p)`, `m(s) = 6 sqrt(3 D s)`,
//!
//! with M the largest stored speed at `t_p`. That covers every particle whose stored speed s
//! and last touch tau satisfy `s + m(t_q - tau) <= V`: its increment up to the end of the
//! piece stays within the same 6 standard deviations as before. A particle that fails the test
//! (a fast one untouched for long: a few per piece) is brought up to date at `t_p` first (a
//! Wiener increment over `t_p - tau` from `philox(key, DsmcPiece, (sync << 8) | p, id)`, which
//! is exact: increments over disjoint times are independent), after which its own margin is
//! `m(t_q - t_p)` and V is raised to its new speed plus that where needed. The attempt that
//! would fall past `t_q` is discarded (memoryless waiting times) and the next piece starts at
//! `t_q` at its own rate: a piecewise-constant majorant, chosen from the past only, so the
//! thinning stays exact wherever the bound holds, and the loops' raise and `bound_exceeded`
//! paths handle an excursion within a piece as before. Piece 0 starts right after a sync
//! (every particle touched at `t_0`), so its V is the advance's largest speed plus
//! `m(t_1 - t_0)` with no pass.

use super::{Dsmc, DsmcError, normals, wiener};
use crate::geometry::{Vec3, norm2};
use crate::philox::{self, Stream};
use crate::state::State;

/// At most this many pieces (the piece index has 8 bits of the resync's Philox step).
const MAX_PIECES: u32 = 64;

/// Slots per chunk of the boundary's pass: the largest speed of each chunk, then an exact
/// test only in the chunks that may hold a particle to bring up to date.
const CHUNK: usize = 8;

/// What a piece boundary costs, in attempts per particle (the cost model of [`pieces`]): its
/// pass over the velocities runs at memory speed, about 70 us at N = 1e5 against ~60 ns an
/// attempt; 0.02 puts the benchmark's advance (N = 1e5, half a mean free time) at K = 6, where
/// K = 4..10 measured alike (docs/dsmc.md, "What the cost rests on", the continuum thermostat).
const BOUNDARY_ATTEMPTS_PER_PARTICLE: f64 = 0.02;

/// The margin `m(s) = 6 sqrt(3 D s)`: 6 standard deviations of the norm of a Wiener increment
/// over a time s.
#[inline(always)]
pub(super) fn margin(d: f64, s: f64) -> f64 {
    6.0 * (3.0 * d * s).sqrt()
}

/// The number of pieces K of an advance of length h for n particles at `per_bound` attempts
/// per unit time and unit pair bound and variance rate d. The whole margin `mu = m(h)` costs
/// about `2 per_bound mu h` attempts (the pair bound is twice the speed bound); K pieces cut
/// that to about `1 / sqrt(K)` of it (a piece's margin) and add `K - 1` boundaries of `c n`
/// attempts' worth ([`BOUNDARY_ATTEMPTS_PER_PARTICLE`]): the cost is least at
/// `K^(3/2) = per_bound mu h / (c n)`. A function of the advance alone, so a resumed run cuts
/// its advances as the first did.
pub(super) fn pieces(n: usize, h: f64, per_bound: f64, d: f64) -> u32 {
    let extra = 2.0 * per_bound * margin(d, h) * h;
    let k = (0.5 * extra / (BOUNDARY_ATTEMPTS_PER_PARTICLE * n as f64)).powf(2.0 / 3.0);
    if k.is_finite() {
        (k.round() as u32).clamp(1, MAX_PIECES)
    } else {
        1
    }
}

/// The largest speed squared of each chunk of [`CHUNK`] slots into `out`, and of all (NaN if
/// a speed is NaN): the moments' AVX2 kernel where the processor has it, else a fold (the same
/// values: a largest value is exact).
fn max_speed2_by_chunk(vel: &[Vec3], out: &mut Vec<f64>) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::stages::kick::uses_avx2() {
        // SAFETY: the processor has AVX2 and FMA (checked just above).
        return unsafe { crate::stages::reduce_avx2::max_speed2_by_8(vel, out) };
    }
    out.clear();
    out.extend(
        vel.chunks(CHUNK)
            .map(|c| c.iter().fold(0.0, |m, v| nan_max(m, norm2(*v)))),
    );
    out.iter().fold(0.0, |m, &s| nan_max(m, s))
}

/// The larger of m and s, or s if it is NaN.
#[inline(always)]
fn nan_max(m: f64, s: f64) -> f64 {
    if s > m || s.is_nan() { s } else { m }
}

impl Dsmc {
    /// Advance `state` (every particle up to date at its time t0) by h in pieces (module doc),
    /// from the largest speed squared `v2`, at `per_bound` attempts per unit time and unit
    /// bound and variance rate d; `state.time` ends at `t0 + h`. The sync is the caller's.
    #[inline(always)]
    pub(super) fn advance_pieces(
        &mut self,
        state: &mut State,
        h: f64,
        per_bound: f64,
        v2: f64,
        d: f64,
    ) -> Result<(), DsmcError> {
        let (t0, t_end) = (state.time, state.time + h);
        let k = pieces(state.len(), h, per_bound, d);
        for p in 0..k {
            let tp = state.time;
            let tq = if p + 1 == k {
                t_end
            } else {
                t0 + h * f64::from(p + 1) / f64::from(k)
            };
            let v_bound = if p == 0 {
                v2.sqrt() + margin(d, tq - tp)
            } else {
                self.piece_bound(&mut state.vel, &state.id, p, t0, tp, tq, d)?
            };
            if self.sequential {
                self.advance_sequential(state, tq, per_bound, v_bound);
            } else {
                self.advance_continuum(state, tq, per_bound, v_bound, d);
            }
            state.time = tq;
        }
        Ok(())
    }

    /// The bound of piece `p >= 1`, from `tp` to `tq` (module doc), bringing up to date at `tp`
    /// the particles its margin would not cover; `t0` is the advance's start, d the variance
    /// rate.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn piece_bound(
        &mut self,
        vel: &mut [Vec3],
        ids: &[u32],
        p: u32,
        t0: f64,
        tp: f64,
        tq: f64,
        d: f64,
    ) -> Result<f64, DsmcError> {
        let piece = margin(d, tq - tp);
        let reach = margin(d, tq - t0);
        // The largest speed squared of each chunk of slots, and of all (NaN if one is NaN).
        let m2 = max_speed2_by_chunk(vel, &mut self.chunk_max);
        if !m2.is_finite() {
            return Err(DsmcError { speed: m2.sqrt() });
        }
        let v0 = m2.sqrt() + piece;
        // Every touch lies in t0..=tp, so a speed up to `v0 - m(tq - t0)` passes the test
        // whatever its touch time: only the chunks that may hold a faster one are tested
        // exactly.
        let lo = (v0 - reach).max(0.0);
        let lo2 = lo * lo;
        let step = (self.counters.syncs << 8) | u64::from(p);
        let mut v = v0;
        for c in 0..self.chunk_max.len() {
            if self.chunk_max[c] <= lo2 {
                continue;
            }
            for i in c * CHUNK..((c + 1) * CHUNK).min(vel.len()) {
                let x = &mut vel[i];
                let s2 = norm2(*x);
                let tau = self.touched[i];
                if s2 <= lo2 || s2.sqrt() + margin(d, tq - tau) <= v0 {
                    continue;
                }
                let w = philox::draw(self.config.key, Stream::DsmcPiece, step, ids[i]);
                wiener(x, (d * (tp - tau)).sqrt(), normals(w));
                self.touched[i] = tp;
                self.resyncs += 1;
                v = v.max(norm2(*x).sqrt() + piece);
            }
        }
        Ok(v)
    }
}
