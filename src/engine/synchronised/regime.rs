//! Which regime of the synchronised engine advances a call, chosen by the engine from the step
//! h, the largest speed and the density.
//!
//! - The *swept-box* regime hands the call to the swept-box engine ([`SweptEngine`]), one
//!   substep of per-particle swept boxes as long as the call. The engine takes it wherever the
//!   sweep would cut the call into more than one substep (the rms flight of a call above half
//!   the skin bound, `skin_speeds v_rms h > max_skin`: a dilute gas, or long kicks): a sweep
//!   substep costs about the same per particle whatever its length, the swept boxes' cost grows
//!   only with their candidates. Side by side (`granular bench engine --n 100000 --density n
//!   --kick-dt dt --versus regime=sweep`, one thread), the sweep costs 3.3 times the swept boxes
//!   at n = 0.0025 and K = 40 kicks per mean free time (five substeps a call), 2.1 at n = 0.005
//!   (three), 1.4 at n = 0.01 (two) and 2.2 at n = 0.02 with K = 10 (three); where the sweep
//!   takes one substep it is the faster (n = 0.02, K = 40: 64 against 96 ns per particle-step).
//!
//! - The *sweep* regime rebuilds its column grid and predicts every particle at every call
//!   (and every substep of a long call): its cost per particle-step is about [`SWEEP_NS`]
//!   whatever h is.
//! - The *near-list* regime ([`super::near_list`]) keeps the pairs within `sigma + D` across
//!   calls and rebuilds them only when the skin D is used up, after about
//!   `K = D / (2 v_max h)` calls. Per particle-step it costs a list rebuild spread over K calls;
//!   the listed pairs' checks (`n (2 pi / 3) (1 + D)^3` per particle), of which those that may
//!   close their gap within the call are tested exactly (a share that grows with the reach
//!   `v_max h` and saturates once the reach spans the list's typical gaps, ~0.1 diameters);
//!   the call's collisions, each re-predicting both partners over their lists; and two passes
//!   over the particles (the largest speed, the streaming to the call's end).
//!
//! The engine takes the skin that minimises the near-list cost model below and the near-list
//! regime wherever that cost is below the sweep's. The constants are one-thread figures at
//! n = 0.02 and the study's T_ss (N = 1e5, 5e5): `granular bench engine --n 100000,500000
//! --kick-dt 0.2,0.3,0.45,0.7,1 --regime near-list --versus regime=sweep` (the two regimes side
//! by side: their ratio), with the per-phase split of `--regime near-list` alone, in units
//! where a sweep-regime step costs [`SWEEP_NS`]. The model switches at dt = 0.27 (150 kicks per
//! mean free time). Measured after the sweep's AVX2 prefilter (the same command, `--work 1e8`
//! at N = 5e5 and `5e7` at 1e5, an idle machine): near list / sweep = 0.84 and 1.28 at dt = 0.2
//! and 0.3 for N = 5e5 (crossover ~0.24), 0.72 and 1.08 for N = 1e5 (crossover ~0.28), 1.72 at
//! dt = 0.45 (N = 5e5): the model's switch lies between the two N, where either regime is within
//! ~15% of the other; below it the near list wins by up to 7x (dt = 0.01), above it the sweep by
//! up to 3x (dt = 1).

use super::Engine;
use super::near_list::{self, cells_per_side};
use crate::engine::kernel::EngineError;
use crate::engine::swept::{SweptEngine, default_reach};
use crate::geometry::{Vec3, norm2, sub};
use crate::state::State;

/// Cost of a sweep-regime call per particle (ns), for calls shorter than its substep: 80 at
/// N = 5e5, dt = 1 (`granular bench engine --n 500000 --kick-dt 1`, the engine alone).
pub const SWEEP_NS: f64 = 80.0;
/// Cost of a near-list rebuild per particle (ns): cell sort, slot reorder, pair search.
pub const REBUILD_NS: f64 = 210.0;
/// Cost of one listed pair's check per call (ns).
pub const PAIR_NS: f64 = 4.0;
/// Extra cost of a listed pair's exact test (ns), times the share of pairs tested.
pub const PAIR_TEST_NS: f64 = 17.0;
/// The reach `v_max h` (diameters) over which the share of listed pairs tested saturates:
/// `1 - exp(-v_max h / PAIR_TEST_REACH)`.
pub const PAIR_TEST_REACH: f64 = 0.1;
/// Cost of one collision per particle (ns): the event and both partners' re-predictions.
pub const COLLISION_NS: f64 = 500.0;
/// Cost of the near-list regime's passes over all particles per call (ns).
pub const PASSES_NS: f64 = 5.0;
/// Smallest skin the near-list regime builds (diameters): below it the list's rebuilds
/// outweigh anything its shorter pair list saves.
pub const MIN_SKIN: f64 = 0.05;

/// Which regime advances a call of [`Engine::advance`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    /// The engine chooses per call (the cost model of this module).
    #[default]
    Auto,
    /// Column grid and full prediction at every call.
    Sweep,
    /// Near pairs kept across calls (where the box holds at least 3 cells of `sigma + D`;
    /// elsewhere the sweep).
    NearList,
    /// The call handed to the swept-box engine, one substep of per-particle swept boxes
    /// (where its columns fit the box; elsewhere the sweep). Auto takes it where the sweep
    /// would need more than one substep: a dilute gas or long kicks (module doc).
    SweptBoxes,
}

/// What one pass over a call's incoming velocities finds: the largest speed (the regime's
/// choice, the near list's bound) and the sum of v^2 (the first substep's plan).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct VelocityScan {
    pub v_max: f64,
    pub sum_v2: f64,
}

/// One pass over `vel` less the uniform `shift` (each velocity `v - shift`, the same bits as
/// [`crate::stages::com::subtract`] gives): the largest speed and the sum of v^2, with every
/// slot whose v^2 exceeds `bound` listed in `above` (slot, shifted velocity; ascending).
/// Refuses a non-finite velocity (the error names its slot). Four independent accumulators
/// (the sum and the max are latency-bound chains otherwise: 2.9 ns per particle-step for two
/// separate passes at N = 5e5); the sum's order is fixed, so its bits are too.
pub(super) fn scan_velocities(
    vel: &[Vec3],
    shift: Vec3,
    bound: f64,
    above: &mut Vec<(u32, Vec3)>,
) -> Result<VelocityScan, EngineError> {
    above.clear();
    let (mut sum, mut max) = ([0.0f64; 4], [0.0f64; 4]);
    let mut visit = |lane: usize, slot: usize, v: &Vec3| {
        let w = sub(*v, shift);
        let v2 = norm2(w);
        sum[lane] += v2;
        max[lane] = max[lane].max(v2);
        if v2 > bound {
            above.push((slot as u32, w));
        }
    };
    let quads = vel.chunks_exact(4);
    let (tail, first_tail) = (quads.remainder(), vel.len() / 4 * 4);
    for (q, quad) in quads.enumerate() {
        for (lane, v) in quad.iter().enumerate() {
            visit(lane, 4 * q + lane, v);
        }
    }
    for (lane, v) in tail.iter().enumerate() {
        visit(lane, first_tail + lane, v);
    }
    let sum_v2 = (sum[0] + sum[1]) + (sum[2] + sum[3]);
    // A NaN or an infinity makes the sum non-finite (max ignores a NaN).
    if !sum_v2.is_finite() {
        let slot = vel
            .iter()
            .position(|v| !norm2(sub(*v, shift)).is_finite())
            .unwrap_or(0);
        return Err(EngineError::NonFiniteVelocity { slot });
    }
    let max_v2 = max[0].max(max[1]).max(max[2].max(max[3]));
    Ok(VelocityScan {
        v_max: max_v2.sqrt(),
        sum_v2,
    })
}

/// What the near-list cost model takes of a call: its reach `v_max h` (diameters), the
/// collisions per particle it holds (`omega h`, omega the Enskog collision frequency at the
/// gas's temperature) and the density n.
#[derive(Clone, Copy, Debug)]
pub struct CallShape {
    pub v_max_h: f64,
    pub collisions_per_particle: f64,
    pub density: f64,
}

/// The near-list regime's modelled cost per particle-step (ns) with skin D (module doc).
pub fn near_list_cost(skin: f64, call: CallShape) -> f64 {
    let pairs = call.density * (2.0 * std::f64::consts::PI / 3.0) * (1.0 + skin).powi(3);
    let tested = 1.0 - (-call.v_max_h / PAIR_TEST_REACH).exp();
    REBUILD_NS * 2.0 * call.v_max_h / skin
        + pairs * (PAIR_NS + PAIR_TEST_NS * tested)
        + COLLISION_NS * call.collisions_per_particle
        + PASSES_NS
}

/// The skin that minimises [`near_list_cost`] on `[lo, hi]` (the cost is convex in D: a
/// golden-section search) and its cost.
pub fn best_skin(call: CallShape, lo: f64, hi: f64) -> (f64, f64) {
    let f = |d: f64| near_list_cost(d, call);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    for _ in 0..60 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if f(c) < f(d) { b = d } else { a = c }
    }
    let d = 0.5 * (a + b);
    (d, f(d))
}

impl Engine {
    /// The skin of the near-list regime for this call, or `None` for the sweep regime.
    ///
    /// The choice follows the calls' typical length, the largest of the recent ones (each
    /// call's length, decayed by 10% a call), not the call's own: a run's sampling steps are
    /// cut in two halves, which should not switch the regime (each switch costs a rebuild).
    pub(super) fn near_list_skin(
        &mut self,
        state: &State,
        h: f64,
        scan: VelocityScan,
    ) -> Option<f64> {
        self.typical_h = h.max(0.9 * self.typical_h);
        let h = self.typical_h;
        // The largest skin whose cells still fit 3 to the box side.
        let hi = state.bbox.length / near_list::MIN_CELLS as f64 - 1.0 - 1e-9;
        let lo = MIN_SKIN;
        if hi <= lo || cells_per_side(&state.bbox, lo) == 0 {
            return None;
        }
        let n = state.len().max(1) as f64;
        let temperature = scan.sum_v2 / (3.0 * n);
        let call = CallShape {
            v_max_h: scan.v_max * h,
            collisions_per_particle: crate::theory::omega_maxwell(state.density(), temperature) * h,
            density: state.density(),
        };
        let (skin, cost) = best_skin(call, lo, hi);
        match self.tuning.regime {
            Regime::Sweep | Regime::SweptBoxes => None,
            Regime::NearList => Some(skin),
            Regime::Auto => (cost < SWEEP_NS).then_some(skin),
        }
    }

    /// The reach of the swept-box regime for this call, or `None` for the sweep regime: in
    /// [`Regime::Auto`] where the sweep would cut the call into more than one substep (module
    /// doc). The reach is the swept-box engine's own at the density, or the call's length at
    /// the rms speed where that is longer: the call in one substep as far as its boxes allow.
    pub(super) fn swept_boxes_reach(
        &self,
        state: &State,
        h: f64,
        scan: VelocityScan,
    ) -> Option<f64> {
        let n = state.len();
        if !SweptEngine::takes(n, state.bbox.length, h) {
            return None;
        }
        let v_rms = (scan.sum_v2 / n as f64).sqrt();
        // A hair above the call's flight: the swept-box engine's own sum of v^2 (in its slot
        // order) may differ in its last bits, and must not cut the call in two.
        let reach = default_reach(state.density()).max(v_rms * h * (1.0 + 1e-9));
        let several = self.tuning.skin_speeds * v_rms * h > self.skin_cap(&state.bbox);
        match self.tuning.regime {
            Regime::SweptBoxes => Some(reach),
            Regime::Auto => several.then_some(reach),
            Regime::Sweep | Regime::NearList => None,
        }
    }

    /// One call in the swept-box regime: the swept-box engine (on this engine's threads) from
    /// the records of the state, its counters added to this engine's. `state`'s velocities have
    /// passed this call's scan ([`scan_velocities`]: none is non-finite).
    pub(super) fn advance_swept_boxes(
        &mut self,
        state: &mut State,
        h: f64,
        reach: f64,
    ) -> Result<(), EngineError> {
        self.last_regime = Regime::SweptBoxes;
        self.near.invalidate();
        if self.boxes.is_none() {
            let (config, pool) = (self.config.clone(), self.pool.clone());
            self.boxes = Some(Box::new(SweptEngine::with_pool(config, pool)));
        }
        let boxes = self.boxes.as_mut().expect("made above");
        boxes.reach = Some(reach);
        let (stats, phases) = (boxes.stats, boxes.phases);
        // Already on the pool, with the velocities checked by this call's scan.
        let result = boxes.advance_checked(state, h);
        self.stats.collisions += boxes.stats.collisions - stats.collisions;
        self.stats.pair_tests += boxes.stats.pair_tests - stats.pair_tests;
        self.stats.substeps += boxes.stats.substeps - stats.substeps;
        self.stats.stale_events += boxes.stats.stale_events - stats.stale_events;
        self.phases.add(&boxes.phases.since(&phases, 1.0));
        self.log.append(&mut boxes.log);
        result
    }

    /// One call in the near-list regime.
    pub(super) fn advance_near_list(
        &mut self,
        state: &mut State,
        h: f64,
        v_max: f64,
        skin: f64,
    ) -> Result<(), EngineError> {
        self.last_regime = Regime::NearList;
        let call = near_list::Call {
            skin,
            restitution: self.config.physics.restitution,
            v_max,
            collapse_limit: self.config.physics.collapse_limit,
            record: self.config.record_collisions,
        };
        let c0 = state.collisions;
        let result = self
            .near
            .advance(state, h, call, &mut self.log, &mut self.phases);
        self.stats.collisions += state.collisions - c0;
        self.stats.substeps += 1;
        result
    }

    /// The regime of the last call ([`Regime::Auto`] before the first).
    pub fn last_regime(&self) -> Regime {
        self.last_regime
    }

    /// The near-list regime's counters.
    pub fn near_list_stats(&self) -> near_list::NearListStats {
        self.near.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::omega_maxwell;

    /// The model's crossover at the study's gas (n = 0.02, T_ss = 0.02837, a largest speed of
    /// 5.4 thermal speeds at N = 5e5) is where the side-by-side benchmark puts it (dt = 0.3,
    /// 136 kicks per mean free time; module doc), within the benchmark's own scatter (the
    /// ratio near list / sweep reads 0.92-1.19 between dt = 0.2 and 0.3): between 110 and
    /// 210 kicks per mean free time. And the model's cost rises with dt.
    #[test]
    fn the_model_switches_where_the_benchmark_does() {
        let (n, t) = (0.02, 0.02837);
        let omega = omega_maxwell(n, t);
        let v_max = 5.4 * t.sqrt();
        let cost = |dt: f64| {
            let call = CallShape {
                v_max_h: v_max * dt,
                collisions_per_particle: omega * dt,
                density: n,
            };
            best_skin(call, MIN_SKIN, 90.0).1
        };
        let dts: Vec<f64> = (1..=400).map(|k| k as f64 * 0.0025).collect();
        assert!(dts.windows(2).all(|w| cost(w[1]) > cost(w[0])));
        let switch = dts
            .iter()
            .find(|&&dt| cost(dt) >= SWEEP_NS)
            .copied()
            .unwrap();
        let kicks = 1.0 / (omega * switch);
        assert!(
            (110.0..210.0).contains(&kicks),
            "switch at dt = {switch}: {kicks} kicks"
        );
    }
}
