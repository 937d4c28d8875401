//! Midpoint anchors: in a call's first substep, a particle fast enough to leave its skin is
//! binned where it will be half-way through the substep.
//!
//! Anchored where it starts, a particle with |v| h > D reaches the edge of its skin before the
//! substep's end, and its escape then re-anchors it with a search of the grid's 9 columns around
//! its new anchor: at N = 5e5 their keys and records are in memory, not in cache. In a kicked
//! run ~0.7% of the particles are that fast, and nearly all escapes were theirs (`granular
//! bench engine --n 500000 --kick-dt 1.0 --work 1e7`: 64026 escapes in 20 steps before this,
//! 259 after; the events 13.4 -> 8.7 ns per particle-step). Anchored at its free-flight midpoint `r + v h / 2`, it stays within |v| h / 2 of its
//! anchor during the substep, so for |v| h <= 2 D within the skin: it escapes only if a
//! collision speeds it up.
//!
//! What that changes elsewhere: such a slot's near pairs (listed by the sweep from where the
//! slots are, not from its anchor) do not hold, so it predicts from the grid, as a re-anchored
//! slot does; and it joins its column's arrivals from the start, so that the predictions of
//! the others, which read their near lists and the arrivals around them, find it.

use crate::geometry::{Vec3, axpy, norm2, sub};

/// Whether a slot with speed squared `v2` is anchored at its midpoint in a substep of length
/// `h` and skin `skin`: it would leave the skin of its start (|v| h > D) and stays within that
/// of its midpoint (|v| h / 2 <= D, less a relative 1e-6, far above the round-off of the
/// anchor's position).
#[inline(always)]
pub fn is_midpoint(v2: f64, h: f64, skin: f64) -> bool {
    let travel2 = v2 * (h * h);
    travel2 > skin * skin && travel2 <= 4.0 * (skin * skin) * (1.0 - 1e-6)
}

/// The midpoint anchor of a slot at `pos` with velocity `vel`: `pos + vel h / 2`.
#[inline(always)]
pub fn midpoint(pos: Vec3, vel: Vec3, half: f64) -> Vec3 {
    axpy(pos, vel, half)
}

/// The first event of a midpoint slot before any pair test: its escape from the skin of its
/// midpoint if it reaches it before `end` (only where round-off puts it at the edge), else
/// nothing.
#[inline(always)]
pub fn midpoint_escape(pos: Vec3, vel: Vec3, (now, end): (f64, f64), skin: f64) -> Option<f64> {
    let d = sub(pos, midpoint(pos, vel, 0.5 * (end - now)));
    let te = now + crate::collision::escape_time(d, vel, skin);
    (te < end).then_some(te)
}

/// The midpoint slots of a call's first substep, found without a second pass over the
/// velocities: the plan's pass (which reads them for the rms speed) collects the slots faster
/// than [`Self::bound`], a little below the last first substep's threshold, with their
/// velocities, and [`Self::mark`] keeps those that pass the exact test. Where the threshold
/// fell below the bound (the gas heated by more than 10% in one call), or at the first call,
/// it tests them all instead: the set is always exact. The rebuild then reads the members'
/// velocities here, in cache, rather than from the state's arrays (one miss each).
#[derive(Debug, Default)]
pub struct MidpointSet {
    /// The last first substep's threshold on v^2, `(D / h)^2`; 0 before the first.
    last_threshold: f64,
    /// The plan's candidates: (state index, ascending; velocity).
    pub candidates: Vec<(u32, Vec3)>,
    /// The members: (state index, ascending; velocity).
    members: Vec<(u32, Vec3)>,
}

impl MidpointSet {
    /// The speed squared above which the plan collects candidates: 0.8 of the last threshold
    /// (none before the first).
    pub fn bound(&self) -> f64 {
        if self.last_threshold > 0.0 {
            0.8 * self.last_threshold
        } else {
            f64::INFINITY
        }
    }

    /// Find the midpoint slots ([`is_midpoint`]) among `vel` for a first substep of length
    /// `h` and skin `skin`, from the plan's candidates when they hold all of them.
    /// The velocities are `vel` less the uniform `shift` (see `Engine::advance_shifted`); the
    /// candidates are already shifted.
    pub fn mark(&mut self, vel: &[Vec3], shift: Vec3, h: f64, skin: f64) {
        let threshold = (skin / h) * (skin / h);
        // A midpoint slot has v^2 > threshold (1 - round-off), above a bound <= 0.9 of it.
        let from_candidates = self.bound() <= 0.9 * threshold;
        self.members.clear();
        if from_candidates {
            let kept = self
                .candidates
                .iter()
                .filter(|(_, v)| is_midpoint(norm2(*v), h, skin));
            self.members.extend(kept);
        } else {
            let all = vel
                .iter()
                .enumerate()
                .map(|(k, v)| (k as u32, sub(*v, shift)));
            self.members
                .extend(all.filter(|(_, v)| is_midpoint(norm2(*v), h, skin)));
        }
        self.last_threshold = if threshold.is_finite() {
            threshold
        } else {
            0.0
        };
        self.candidates.clear();
    }

    /// The members: (state index, ascending; velocity), as [`super::columns::Anchors`] takes
    /// them.
    pub fn members(&self) -> &[(u32, Vec3)] {
        &self.members
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::philox::{PhiloxRng, Stream};
    use rand::Rng;

    /// What the plan's pass collects: the slots with v^2 above the bound.
    fn collect(set: &mut MidpointSet, vel: &[Vec3]) {
        let bound = set.bound();
        set.candidates.clear();
        let above = vel.iter().enumerate().filter(|(_, v)| norm2(**v) > bound);
        set.candidates.extend(above.map(|(k, v)| (k as u32, *v)));
    }

    fn exact(vel: &[Vec3], h: f64, skin: f64) -> Vec<(u32, Vec3)> {
        let all = vel.iter().enumerate().map(|(k, v)| (k as u32, *v));
        all.filter(|(_, v)| is_midpoint(norm2(*v), h, skin))
            .collect()
    }

    /// The set from the plan's candidates is the exact set, call after call, whether the gas
    /// cools (the candidates suffice) or heats past the bound (it falls back to all slots).
    #[test]
    fn the_set_is_exact_from_candidates_and_after_heating() {
        // A Maxwellian at T = 1 (Box-Muller): v_rms^2 = 3.
        let mut rng = PhiloxRng::new(3, Stream::Test);
        let mut normal = || {
            let (u, w): (f64, f64) = (rng.random(), rng.random());
            (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * w).cos()
        };
        let vel: Vec<Vec3> = (0..40000)
            .map(|_| std::array::from_fn(|_| normal()))
            .collect();
        let mut set = MidpointSet::default();
        // Thresholds (D / h)^2 of 12 (two rms speeds; the first call: all tested), 11.4
        // (cooler: from the candidates) and 6 (heated past the bound: all tested).
        let s = 12f64.sqrt();
        for (h, skin, enough) in [
            (1.0, s, false),
            (1.0, 0.95f64.sqrt() * s, true),
            (2.0, 2.0 * 0.5f64.sqrt() * s, false),
        ] {
            collect(&mut set, &vel);
            let candidates = set.candidates.clone();
            set.mark(&vel, [0.0; 3], h, skin);
            let members = exact(&vel, h, skin);
            assert!(
                members.len() > 100,
                "h = {h}: too few members to test anything"
            );
            assert_eq!(set.members(), &members[..], "h = {h}");
            // The candidates hold every member only where the set could be built from them.
            let held = members.iter().all(|m| candidates.contains(m));
            assert_eq!(held, enough, "h = {h}: {} candidates", candidates.len());
            assert!(
                candidates.len() < vel.len() / 2,
                "h = {h}: the bound let everything in"
            );
        }
    }
}
