//! The fast engine's sweep regime (tests/near_list.rs has the near-list regime's) against
//! the brute-force reference: the same collision sequence, pair for
//! pair, for the first >= 2000 collisions, elastic and inelastic, with and without velocity
//! changes at step boundaries, for steps much shorter and much longer than the mean free time.

use granular::engine::{Engine, EngineConfig, Physics, Regime, SyncTuning};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::philox::{Stream, centered_uniform, draw};
use granular::reference::ReferenceEngine;
use granular::state::State;
use granular::theory::omega_maxwell;

const MIN_COLLISIONS: usize = 2000;

/// A velocity change at every step boundary that depends on the particle's id only (not on
/// its slot), so both engines apply the same numbers whatever order they keep the slots in.
fn perturb(state: &mut State, step: u64) {
    for (v, &id) in state.vel.iter_mut().zip(&state.id) {
        let w = draw(7, Stream::Test, step, id);
        for k in 0..3 {
            v[k] += 0.2 * centered_uniform(w[k]);
        }
    }
}

fn compare(n: usize, e: f64, steps_per_free_time: f64, kicked: bool, seed: u64) {
    let cfg = InitConfig {
        n,
        density: 0.02,
        velocities: VelocityLaw::Gaussian { temperature: 1.0 },
        placement: Placement::Random,
        seed,
    };
    let change = |s: &mut State, step| {
        if kicked {
            perturb(s, step)
        }
    };
    compare_from(
        initial_state(&cfg).unwrap(),
        e,
        steps_per_free_time,
        kicked,
        change,
    );
}

/// [`compare`] from a given state, with `change` applied to both engines' states before every
/// step; returns the fast engine's counters.
fn compare_from(
    start: State,
    e: f64,
    steps_per_free_time: f64,
    kicked: bool,
    change: impl Fn(&mut State, u64),
) -> granular::engine::EngineStats {
    let n = start.len();
    let free_time = 1.0 / omega_maxwell(0.02, 1.0);
    let h = free_time / steps_per_free_time;
    let mut fast_state = start.clone();
    let mut ref_state = start;
    let mut fast = Engine::with_tuning(
        EngineConfig {
            physics: Physics::new(e),
            record_collisions: true,
            ..Default::default()
        },
        SyncTuning::with_regime(Regime::Sweep),
    );
    let mut reference = ReferenceEngine::new(e);
    let mut step = 0;
    while reference.log.len() < MIN_COLLISIONS {
        change(&mut fast_state, step);
        change(&mut ref_state, step);
        fast.advance(&mut fast_state, h).unwrap();
        reference.advance(&mut ref_state, h);
        step += 1;
        assert!(step < 1_000_000, "no progress");
    }
    let label = format!("N={n} e={e} h={h:.4} kicked={kicked}");
    assert_eq!(
        fast.log.len(),
        reference.log.len(),
        "{label}: collision counts differ"
    );
    for (k, (a, b)) in fast.log.iter().zip(&reference.log).enumerate() {
        assert_eq!(a.ids, b.ids, "{label}: collision {k} pairs differ");
        assert!(
            (a.time - b.time).abs() < 1e-9,
            "{label}: collision {k} times differ: {} vs {}",
            a.time,
            b.time
        );
    }
    assert!(
        fast_state.min_pair_distance() > 1.0 - 1e-9,
        "{label}: overlap"
    );
    fast.stats
}

#[test]
fn elastic_short_steps() {
    compare(64, 1.0, 50.0, false, 1);
    compare(256, 1.0, 50.0, true, 2);
}

#[test]
fn elastic_long_steps() {
    compare(128, 1.0, 0.2, false, 3);
    compare(200, 1.0, 0.1, true, 4);
}

#[test]
fn inelastic_short_steps() {
    compare(128, 0.8, 50.0, false, 5);
    compare(64, 0.8, 40.0, true, 6);
}

#[test]
fn inelastic_long_steps() {
    compare(256, 0.8, 0.25, false, 7);
    compare(100, 0.8, 0.2, true, 8);
}

/// Every tenth particle (by id) set to speed 5.5 before every step, the others (from a
/// Gaussian at T = 1) capped at speed 2: the rms speed stays within 1.74..2.57, so the skin is
/// set by it (two rms speeds times h = 0.15, between the 0.5 floor and the 1-diameter cap) and
/// the fast ones, above two rms speeds and below four, would leave a skin centred where they
/// start. They are anchored at their midpoints, predict from the grid and
/// join the arrivals. The sequence is still the reference's, and they seldom escape.
#[test]
fn fast_particles_anchored_at_midpoints() {
    let boost = |s: &mut State, _step| {
        for (v, &id) in s.vel.iter_mut().zip(&s.id) {
            let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let target = if id % 10 == 0 { 5.5 } else { speed.min(2.0) };
            if speed > 0.0 {
                *v = v.map(|c| c * (target / speed));
            }
        }
    };
    for (n, e, seed) in [(256, 1.0, 11), (200, 0.8, 12)] {
        let cfg = InitConfig {
            n,
            density: 0.02,
            velocities: VelocityLaw::Gaussian { temperature: 1.0 },
            placement: Placement::Random,
            seed,
        };
        // h = 0.15: the free time at T = 1 is ~6.7, so ~45 steps per free time.
        let free_time = 1.0 / omega_maxwell(0.02, 1.0);
        let stats = compare_from(
            initial_state(&cfg).unwrap(),
            e,
            free_time / 0.15,
            true,
            boost,
        );
        assert!(
            stats.midpoints > 5 * stats.substeps,
            "N = {n}: {} midpoint slots in {} substeps",
            stats.midpoints,
            stats.substeps
        );
        assert!(
            stats.escapes < stats.midpoints / 20,
            "N = {n}: {} escapes for {} midpoint slots",
            stats.escapes,
            stats.midpoints
        );
    }
}

/// The case the arrivals are for: a slow particle j, hit by k at t = 0.11, then meets a fast one
/// i whose position was beyond j's near-list reach (the column width 2) at the rebuild,
/// though its midpoint anchor was within it. j's near list lacks i; only the arrivals around
/// j (where i is listed from the start) show it to j's prediction. 37 particles at rest far
/// away set the rms speed, so that the skin is the 0.5 floor and i (speed 0.9, h = 1) is a
/// midpoint slot. Without the arrivals j and i would pass through each other.
#[test]
fn a_slow_slot_finds_a_midpoint_slot_its_near_list_lacks() {
    let bbox = granular::geometry::PeriodicBox::new(20.0);
    let mut pos = vec![[5.0, 10.0, 10.0], [6.05, 10.0, 10.0], [8.25, 10.0, 10.0]];
    let mut vel = vec![[0.45, 0.0, 0.0], [0.0; 3], [-0.9, 0.0, 0.0]];
    for k in 0..37 {
        pos.push([1.0 + 2.5 * (k % 7) as f64, 2.0, 1.0 + 2.5 * (k / 7) as f64]);
        vel.push([0.0; 3]);
    }
    let start = State::new(bbox, pos, vel);
    let (mut fast_state, mut ref_state) = (start.clone(), start);
    let mut fast = Engine::with_tuning(
        EngineConfig {
            record_collisions: true,
            ..Default::default()
        },
        SyncTuning::with_regime(Regime::Sweep),
    );
    let mut reference = ReferenceEngine::new(1.0);
    fast.advance(&mut fast_state, 1.0).unwrap();
    reference.advance(&mut ref_state, 1.0);
    let ids: Vec<_> = reference.log.iter().map(|c| c.ids).collect();
    assert_eq!(ids, [(0, 1), (1, 2)], "the scene is not the one meant");
    assert_eq!(fast.stats.midpoints, 1, "particle 2 is not a midpoint slot");
    assert_eq!(fast.log.len(), 2, "{:?}", fast.log);
    for (a, b) in fast.log.iter().zip(&reference.log) {
        assert_eq!(a.ids, b.ids);
        assert!((a.time - b.time).abs() < 1e-9);
    }
}

/// N particles at n = 0.02 with uniform velocities (seed 9), kicked by `perturb` and advanced
/// by h each of `steps` steps by the synchronised engine in `regime` on `threads` threads:
/// the engine (its log and counters) and the final state.
fn kicked_run(n: usize, steps: u64, h: f64, threads: usize, regime: Regime) -> (Engine, State) {
    let mut s = initial_state(&InitConfig {
        n,
        density: 0.02,
        velocities: VelocityLaw::Uniform { half_width: 1.0 },
        placement: Placement::Random,
        seed: 9,
    })
    .unwrap();
    let mut eng = Engine::with_tuning(
        EngineConfig {
            physics: Physics::new(0.9),
            threads,
            record_collisions: true,
        },
        SyncTuning::with_regime(regime),
    );
    for step in 0..steps {
        perturb(&mut s, step);
        eng.advance(&mut s, h).unwrap();
    }
    (eng, s)
}

/// 2 threads give the 1-thread collision sequence and final state bit for bit: at N = 3000
/// (the parallel sweep, one substep per call), and at N = 40000 (also the parallel rebuild and
/// write-back, from `granular::engine::PARALLEL_MIN_SLOTS` = 32768 slots), with
/// several substeps per call.
#[test]
fn multithreaded_sweep_gives_the_same_sequence() {
    let big = granular::engine::PARALLEL_MIN_SLOTS + 7232;
    for (n, steps, h, substeps) in [(3000, 150, 0.3, 1), (big, 4, 3.0, 3)] {
        let run = |threads| {
            let (eng, s) = kicked_run(n, steps, h, threads, Regime::Sweep);
            (eng.log, eng.stats, s)
        };
        let (log1, stats1, s1) = run(1);
        let (log2, stats2, s2) = run(2);
        assert!(log1.len() > 4000, "N = {n}: {} collisions", log1.len());
        assert!(
            stats1.substeps >= substeps * steps,
            "N = {n}: too few substeps"
        );
        assert!(stats1.midpoints > 0, "N = {n}: no midpoint slots");
        assert_eq!(log1, log2, "N = {n}");
        assert_eq!(stats1, stats2, "N = {n}");
        assert_eq!(s1, s2, "N = {n}");
    }
}

/// The swept-box regime runs the swept-box engine on the synchronised engine's own threads:
/// 2 threads give the 1-thread collision sequence and final state bit for bit at N = 40000
/// (the parallel fills and write-back), and both give the sweep regime's.
#[test]
fn multithreaded_swept_boxes_regime_gives_the_same_sequence() {
    let n = granular::engine::PARALLEL_MIN_SLOTS + 7232;
    let run = |threads, regime| {
        let (eng, s) = kicked_run(n, 4, 3.0, threads, regime);
        assert_eq!(eng.last_regime(), regime, "{threads} threads");
        (eng.log, eng.stats.collisions, s)
    };
    let one = run(1, Regime::SweptBoxes);
    let two = run(2, Regime::SweptBoxes);
    let sweep = run(1, Regime::Sweep);
    assert!(one.0.len() > 4000, "{} collisions", one.0.len());
    assert_eq!(
        one.1,
        one.0.len() as u64,
        "the regime counts its collisions"
    );
    assert_eq!(one, two, "1 and 2 threads");
    assert_eq!(one.0, sweep.0, "swept boxes and sweep: collisions");
    // The regimes order their slots differently (both by column, on different grids).
    let by_id = |s: &State| {
        let mut v: Vec<_> = (0..s.len())
            .map(|k| (s.id[k], s.pos[k], s.vel[k]))
            .collect();
        v.sort_by_key(|x| x.0);
        v
    };
    assert_eq!(
        by_id(&one.2),
        by_id(&sweep.2),
        "swept boxes and sweep: final state"
    );
    assert_eq!(
        one.2.time.to_bits(),
        sweep.2.time.to_bits(),
        "swept boxes and sweep: time"
    );
}
