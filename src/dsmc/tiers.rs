//! The two-tier majorant of a long advance without the continuum thermostat.
//!
//! The uniform majorant draws every pair against `B = 2 V` (V the largest speed), while the
//! mean relative speed of a Maxwellian is `<g> = 4 sqrt(T / pi)`: at N = 1e5 (V near 5.3
//! sqrt(T)) 4.9 attempts per collision. Here the velocities are copied for the advance into a
//! layout of two tiers: the slow tier, slots `0..s_cap`, holds particles of speed at most
//! `c = V / 2`, the fast tier, slots `s_cap..`, those above it (and any that slowed since).
//! A slot's bound is `c_k = c` (slow) or `2 c = V` (fast), and pair (k, l) is drawn against
//! `b_kl = c_k + c_l >= |v_k| + |v_l| >= g_kl`: an attempt takes k in proportion to `c_k` (a
//! virtual index over `0..M`, `M = s_cap + 2 f_cap`, [`PairRule::slot`]) and l uniform among the
//! other `T - 1` slots, and is accepted with probability `g_kl / b_kl`. The unordered pair is
//! then drawn with probability `(c_k + c_l) / (c M (T - 1))` per attempt, so at the attempt
//! rate `Lambda = pi n chi c M (T - 1) / N` (times the pick rule's kept share) it collides at
//! `pi n chi g_kl / N`, the uniform majorant's rate: the same process. About 7% of a
//! Maxwellian is above `V / 2`, so the mean bound is about `(1.07 / 2) B` and the attempts per
//! collision about 2.5 (2.7 measured at N = 1e5: the spare slots, and V rising in an advance).
//!
//! Each tier has spare slots (a spare slot holds NaN: an attempt on it is null). A collided
//! particle is put in its tier at the end of its window of [`WINDOW`] attempts, or before a
//! later attempt of the window that involves it, whichever comes first (until then no
//! attempt uses its bound): a slow particle faster than c moves to a spare fast slot, a fast
//! one at most c to a spare slow slot if there is one. Placing it on the collision's chain of
//! latencies cost a mispredicted branch at every move, and with it the next collisions' work.
//! Where a slow particle must move and the fast tier has no spare slot, the layout is rebuilt
//! from the velocities (V then the exact largest speed).
//!
//! The attempts are counted, not timed: a segment of the advance at one rate draws its number
//! of attempts K from the Poisson law of mean `Lambda (t_end - t_start)`; a rate change after
//! its q-th attempt (a collision raised V, and c with it, or the layout was rebuilt) ends it at
//! that attempt's time, `t_start + (t_end - t_start) Beta(q, K - q + 1)` (given K the times are
//! uniform order statistics, independent of the attempts' outcomes), and the next segment
//! starts there at the new rate. A segment's start moves the attempt counter to the next batch
//! boundary, keys its generator by that batch ([`Stream::DsmcSegment`]) and starts its
//! attempts at the batch after it, so the counters stay the whole generator state.
//!
//! The layout is built at the start of each such advance from the state, in slot order, and
//! written back at its end: a function of the state alone, so a resumed run builds the same
//! one. [`advance_tiers`](Dsmc::advance_tiers) decides a window of attempts at a time as
//! `batched.rs`; [`advance_tiers_sequential`](Dsmc::advance_tiers_sequential) is its
//! attempt-by-attempt reference (the unit tests compare them bit for bit).

use super::batched::WINDOW;
use super::tier_layout::{Rec, Tiers};
use super::{Batch, Dsmc, Majorant, PER_BATCH, max_speed2, scatter};
use crate::geometry::{Vec3, norm2, sub};
use crate::philox::PhiloxRng;
use crate::philox::Stream;
use crate::state::State;
use rand_distr::{Beta, Distribution, Poisson};

const B: usize = PER_BATCH as usize;

/// Expected uniform attempts per particle from which an advance takes the tiers: the layout's
/// copy in and out costs a few attempts' worth per particle (the elastic benchmark's and the
/// relaxation's calls of 4 mean free times are ~10 attempts per particle; a kicked call at
/// the study's dt = 1 is 0.06, and keeps the uniform majorant).
pub(super) const TIERS_FROM: f64 = 4.0;

/// `v_i - v_j` of two records.
#[inline(always)]
fn rel(vel: &[Rec], i: usize, j: usize) -> Vec3 {
    sub(vel[i].v, vel[j].v)
}

/// The slow tier's bound `c = V / 2` of the majorant in force (its speed bound V is the fast
/// tier's).
#[inline(always)]
fn slow_bound(m: &Majorant) -> f64 {
    0.5 * m.v
}

/// The bound `c_k + c_l` of slots k and l of a layout whose fast tier starts at `s_cap`.
#[inline(always)]
fn pair_bound(m: &Majorant, k: usize, l: usize, s_cap: usize) -> f64 {
    slow_bound(m) * f64::from(2 + u32::from(k >= s_cap) + u32::from(l >= s_cap))
}

/// The slow bound squared, against which [`Tiers::flush`] places particles.
#[inline(always)]
fn slow2(m: &Majorant) -> f64 {
    let c = slow_bound(m);
    c * c
}

/// Raise the bound if one of a collision's new speeds squared `s` is above it; returns whether
/// it rose.
#[inline(always)]
fn raise(m: &mut Majorant, stats: &mut super::DsmcStats, s: [f64; 2]) -> bool {
    let top = s[0].max(s[1]);
    let raised = top > m.v * m.v;
    if raised {
        m.raise(top.sqrt());
        stats.bound_raises += 1;
    }
    raised
}

/// The scattering words (z, azimuth) of attempt k: the low and high words of its third xoshiro
/// output, `x[2 B + k]` (the tiers decode it; the uniform loops draw Philox words per accepted
/// attempt instead, eight lanes at a time, which cost more than an output per attempt here,
/// where more than a third of the attempts are accepted).
#[inline(always)]
fn scatter_words(b: &Batch, k: usize) -> [u32; 2] {
    let x = b.words[2 * B + k];
    [x as u32, (x >> 32) as u32]
}

/// The end of the window of [`WINDOW`] attempts that holds attempt k of a batch.
#[inline(always)]
fn window_end(k: usize) -> usize {
    ((k / WINDOW + 1) * WINDOW).min(B)
}

/// Whether an attempt after k in k's window (`k + 1..window_end(k)`) involves slot i or j:
/// the window's 32 attempts compared at once (a fixed-length loop, which vectorises), the bits
/// up to k dropped.
#[inline(always)]
fn touches_after(b: &Batch, k: usize, i: usize, j: usize) -> bool {
    let base = window_end(k) - WINDOW;
    let (i, j) = (i as u32, j as u32);
    let (pi, pj) = (&b.pi[base..base + WINDOW], &b.pj[base..base + WINDOW]);
    let mut m = 0u64;
    for q in 0..WINDOW {
        let hit = (pi[q] == i) | (pi[q] == j) | (pj[q] == i) | (pj[q] == j);
        m |= u64::from(hit) << q;
    }
    (m >> (k + 1 - base)) != 0
}

/// [`touches_after`] for the windowed loop, by stamps: on entering a window, each slot records
/// in its record the stamp of the window's last attempt on it (attempt q of the window at
/// `epoch + q - base`), so that an attempt after k involves slot i exactly where slot i's stamp
/// exceeds k's. A collided slot's stamp always comes from the current window (the collision's
/// own attempt wrote it, or a later one), so the stamps of earlier windows and layouts never
/// count and are never cleared, and the epochs only have to rise within a window. The fill
/// costs a store per particle of an attempt, into the line the decision loads next, and the
/// test two loads from the lines the collision has just written, where comparing the window's
/// 32 attempts after every collision had taken the elastic collision 1/0.87 of the time
/// (docs/dsmc.md, "What the cost rests on").
#[derive(Clone, Debug, Default)]
pub(super) struct SlotStamps {
    /// The next window's epoch (back to 0 before a window's stamps would overflow).
    next: u32,
}

impl SlotStamps {
    /// Stamps a few windows short of their wrap (the unit tests exercise it).
    #[cfg(test)]
    pub(super) fn near_overflow() -> Self {
        Self {
            next: u32::MAX - 5 * WINDOW as u32,
        }
    }

    /// Enter the window `base..wend` of batch `b` from attempt `w0` on, over the layout's
    /// records `vel`; returns its epoch.
    #[inline(always)]
    fn enter(&mut self, b: &Batch, w0: usize, wend: usize, vel: &mut [Rec]) -> u32 {
        let epoch = if self.next > u32::MAX - WINDOW as u32 {
            0
        } else {
            self.next
        };
        self.next = epoch + WINDOW as u32;
        let base = wend - WINDOW;
        for q in w0..wend {
            let (i, j) = (b.pi[q], b.pj[q]);
            if i != u32::MAX {
                let stamp = epoch + (q - base) as u32;
                vel[i as usize].stamp = stamp;
                vel[j as usize].stamp = stamp;
            }
        }
        epoch
    }

    /// Whether an attempt after k of the window entered at `epoch` (base `base`) involves
    /// slot i or j: [`touches_after`]'s answer.
    #[inline(always)]
    fn touches_after(epoch: u32, base: usize, k: usize, vel: &[Rec], i: usize, j: usize) -> bool {
        let at = epoch + (k - base) as u32;
        (vel[i].stamp > at) | (vel[j].stamp > at)
    }
}

/// The accepted attempts among `start..end`, as bits: attempt k is accepted where
/// `(accept_k b_kl)^2 < g^2` (never on a null attempt or a spare slot).
#[inline(always)]
fn decide(b: &Batch, vel: &[Rec], start: usize, end: usize, m: &Majorant, s_cap: usize) -> u64 {
    let mut mask = 0u64;
    for k in start..end {
        let i = b.pi[k];
        if i == u32::MAX {
            continue;
        }
        let (i, j) = (i as usize, b.pj[k] as usize);
        let g2 = norm2(rel(vel, i, j));
        let u = b.accept[k] * pair_bound(m, i, j, s_cap);
        mask |= u64::from(u * u < g2) << k;
    }
    mask
}

impl Dsmc {
    /// Whether an advance of `h` from the largest speed squared `v2` at `per_bound` uniform
    /// attempts per unit time and unit bound takes the tiers ([`TIERS_FROM`]).
    pub(super) fn takes_tiers(&self, n: usize, h: f64, per_bound: f64, v2: f64) -> bool {
        n >= 2 && per_bound * 2.0 * v2.sqrt() * h >= self.tiers_from * n as f64
    }

    /// Lay out `vel` for the largest speed squared `v2`; returns the rate of the new layout.
    fn lay_out(&mut self, vel: &[Vec3], v2: f64) -> Majorant {
        let v = v2.sqrt();
        self.tiers.build(vel, 0.25 * v * v, self.tier_slack);
        let n = vel.len() as f64;
        let rule = self.tiers.rule();
        // pi n chi / N per pair and unit bound, times the sum of the pair bounds over c.
        let per_pair = 2.0 * self.attempt_rate_per_bound(vel.len()) / (n * (n - 1.0));
        // The rate `pi n chi c M (T - 1) / N`, over the pair bound `B = 2 V = 4 c`.
        let per_bound = 0.25 * per_pair * rule.n_i as f64 * rule.n_j as f64 / rule.kept();
        Majorant::new(v, per_bound)
    }

    /// Rebuild the layout from its velocities (where [`Tiers::place`] found the fast tier
    /// full).
    fn rebuild(&mut self, state: &mut State) -> Majorant {
        self.tiers.write_back(&mut state.vel);
        self.tier_rebuilds += 1;
        let v2 = max_speed2(&state.vel);
        self.lay_out(&state.vel, v2)
    }

    /// The index in its batch of the next attempt by the layout's pair rule (decoding the
    /// batch where it is not the current one).
    #[inline(always)]
    fn next_tier_attempt(&mut self) -> usize {
        let rule = self.tiers.rule();
        let vel = std::mem::take(&mut self.tiers.vel);
        let (_, k) = self.next_attempt(&vel, rule);
        self.tiers.vel = vel;
        k
    }

    /// Start a segment at time `t` at the rate of `m` (module doc): the counter moves to the
    /// next batch boundary, that batch keys the segment's generator, and the attempts start
    /// at the batch after it.
    fn segment(&mut self, t: f64, t_end: f64, m: &Majorant) -> Segment {
        let batch = self.counters.attempts.div_ceil(PER_BATCH);
        self.counters.attempts = (batch + 1) * PER_BATCH;
        let mut rng = PhiloxRng::from_block(self.config.key, Stream::DsmcSegment, batch << 16);
        let mean = (t_end - t) / m.inv_rate;
        let count = match Poisson::new(mean) {
            Ok(p) if mean > 0.0 => p.sample(&mut rng) as u64,
            _ => 0,
        };
        Segment {
            start: t,
            count,
            done: 0,
            rng,
        }
    }

    /// After a collision of slots i and j at attempt k that raised the bound, or where a
    /// flush found the fast tier full (`full`): the segment ends at attempt k's time, the
    /// pending particles are settled at the new bound (a full fast tier rebuilds the layout),
    /// and the next segment starts.
    fn next_segment(
        &mut self,
        state: &mut State,
        seg: &mut Segment,
        m: &mut Majorant,
        t_end: f64,
        full: bool,
    ) {
        let t = seg.last_time(t_end);
        if full || !self.tiers.flush(slow2(m)) {
            *m = self.rebuild(state);
        }
        *seg = self.segment(t, t_end, m);
    }

    /// Advance to `t_end` by the tiers, from the largest speed squared `v2` (finite), a window
    /// of decisions at a time (module doc).
    #[inline(always)]
    pub(super) fn advance_tiers(&mut self, state: &mut State, t_end: f64, v2: f64) {
        let e = self.config.physics.restitution;
        let mut m = self.lay_out(&state.vel, v2);
        let mut seg = self.segment(state.time, t_end, &m);
        while seg.done < seg.count {
            let start = self.next_tier_attempt();
            let s_cap = self.tiers.s_cap;
            let b = &*self.batch;
            // The segment's attempts left, as an end within the batch (past it: B).
            let left = start as u64 + (seg.count - seg.done);
            let end = left.min(B as u64) as usize;
            let mut w0 = start;
            // The attempt after which the segment ends, and whether for a full fast tier.
            let mut cut = None;
            'windows: while w0 < end {
                let wend = window_end(w0);
                let w1 = wend.min(end);
                let epoch = self.stamps.enter(b, w0, wend, &mut self.tiers.vel);
                let mut mask = decide(b, &self.tiers.vel, w0, w1, &m, s_cap);
                while mask != 0 {
                    let k = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let (i, j) = (b.pi[k] as usize, b.pj[k] as usize);
                    let vel = &mut self.tiers.vel;
                    let g = rel(vel, i, j);
                    let g2 = norm2(g);
                    let ws = scatter_words(b, k);
                    let lost = &mut state.energy_dissipated;
                    let s = scatter(vel, i, j, g, g2, ws, e, lost);
                    state.collisions += 1;
                    self.stats.accepted += 1;
                    self.tiers.pending.push(i, j, s);
                    if raise(&mut m, &mut self.stats, s) {
                        cut = Some((k, false));
                        break 'windows;
                    }
                    // A later attempt of the window on i or j: the tiers are settled first.
                    let vel = &self.tiers.vel;
                    if SlotStamps::touches_after(epoch, wend - WINDOW, k, vel, i, j) {
                        self.tier_touches += 1;
                        if !self.tiers.flush(slow2(&m)) {
                            cut = Some((k, true));
                            break 'windows;
                        }
                        mask = decide(b, &self.tiers.vel, k + 1, w1, &m, s_cap);
                    }
                }
                // A window's end with attempts of the segment after it.
                if w1 == wend && (w1 as u64) < left && !self.tiers.flush(slow2(&m)) {
                    cut = Some((w1 - 1, true));
                    break 'windows;
                }
                w0 = w1;
            }
            let last = cut.map_or(end - 1, |(k, _)| k);
            let used = (last + 1 - start) as u64;
            seg.done += used;
            self.counters.attempts += used;
            self.stats.attempts += used;
            if let Some((_, full)) = cut {
                self.next_segment(state, &mut seg, &mut m, t_end, full);
            }
        }
        self.tiers.write_back(&mut state.vel);
        state.time = t_end;
    }

    /// The attempt-by-attempt loop of the tiers to `t_end` from the largest speed squared `v2`
    /// (the reference of [`Dsmc::advance_tiers`]).
    pub(super) fn advance_tiers_sequential(&mut self, state: &mut State, t_end: f64, v2: f64) {
        let e = self.config.physics.restitution;
        let mut m = self.lay_out(&state.vel, v2);
        let mut seg = self.segment(state.time, t_end, &m);
        while seg.done < seg.count {
            let k = self.next_tier_attempt();
            // A window's end: its collided particles go to their tiers.
            if k.is_multiple_of(WINDOW) && !self.tiers.flush(slow2(&m)) {
                self.next_segment(state, &mut seg, &mut m, t_end, true);
                continue;
            }
            self.counters.attempts += 1;
            self.stats.attempts += 1;
            seg.done += 1;
            let (i, j) = (self.batch.pi[k], self.batch.pj[k]);
            if i == u32::MAX {
                continue;
            }
            let (i, j) = (i as usize, j as usize);
            let vel = &mut self.tiers.vel;
            let g = rel(vel, i, j);
            let g2 = norm2(g);
            let u = self.batch.accept[k] * pair_bound(&m, i, j, self.tiers.s_cap);
            // Accepted where `u^2 < g^2`: never where g^2 is NaN (a spare slot).
            let accepted = u * u < g2;
            if !accepted {
                continue;
            }
            let ws = scatter_words(&self.batch, k);
            let lost = &mut state.energy_dissipated;
            let s = scatter(vel, i, j, g, g2, ws, e, lost);
            state.collisions += 1;
            self.stats.accepted += 1;
            self.tiers.pending.push(i, j, s);
            if raise(&mut m, &mut self.stats, s) {
                self.next_segment(state, &mut seg, &mut m, t_end, false);
            } else if touches_after(&self.batch, k, i, j) {
                self.tier_touches += 1;
                if !self.tiers.flush(slow2(&m)) {
                    self.next_segment(state, &mut seg, &mut m, t_end, true);
                }
            }
        }
        self.tiers.write_back(&mut state.vel);
        state.time = t_end;
    }
}

/// A piece of an advance at one attempt rate (module doc): `count` attempts drawn for
/// `start..t_end`, `done` made.
struct Segment {
    start: f64,
    count: u64,
    done: u64,
    rng: PhiloxRng,
}

impl Segment {
    /// The time of the segment's last attempt made: given `count` attempts uniform over
    /// `start..t_end`, the `done`-th of them is at `start + (t_end - start) Beta(done,
    /// count - done + 1)` whatever the attempts' outcomes.
    fn last_time(&mut self, t_end: f64) -> f64 {
        let (a, b) = (self.done as f64, (self.count - self.done + 1) as f64);
        let x: f64 = Beta::new(a, b).map_or(1.0, |d| d.sample(&mut self.rng));
        self.start + (t_end - self.start) * x
    }
}

/// Wall ns per attempt of the tiers' batches on velocities `vel` laid out once, none of them
/// executed: `[decode, decode + decisions]` (decode: the words, acceptance uniforms, pairs by
/// the layout's rule and prefetches, `words::decode`; then the acceptance masks, windows of
/// 32). The velocities never change, so the decisions' loads are as cached as in the real
/// loop's.
pub(super) fn attempt_costs(config: &super::DsmcConfig, vel: &[Vec3]) -> [f64; 2] {
    use std::time::Instant;
    let v = max_speed2(vel).sqrt();
    let mut tiers = Tiers::default();
    tiers.build(vel, 0.25 * v * v, None);
    let rule = tiers.rule();
    let m = Majorant::new(v, 1.0);
    let batches = (2e7 / B as f64) as u64;
    let mut b = Box::new(Batch::EMPTY);
    let per = |t: Instant| t.elapsed().as_secs_f64() * 1e9 / (batches * B as u64) as f64;
    let mut keep = 0u64;
    let t = Instant::now();
    for k in 0..batches {
        super::words::decode(config, k, &tiers.vel, rule, &mut b);
        keep = keep.wrapping_add(u64::from(b.pi[k as usize % B]));
    }
    let decode = per(t);
    let t = Instant::now();
    for k in 0..batches {
        super::words::decode(config, k, &tiers.vel, rule, &mut b);
        for w0 in (0..B).step_by(WINDOW) {
            keep = keep.wrapping_add(decide(&b, &tiers.vel, w0, w0 + WINDOW, &m, tiers.s_cap));
        }
    }
    let decided = per(t);
    std::hint::black_box(keep);
    [decode, decided]
}
