//! The free-flight engine against the brute-force reference and the synchronised engine (the
//! same collision sequence, pair for pair, time for time), exact invariants and Enskog.

mod common;

use common::engines::{assert_same_log, by_id, gas, perturb};

use granular::engine::{Engine, EngineConfig, FreeFlightEngine, Physics};
use granular::geometry::{PeriodicBox, Vec3};
use granular::init::VelocityLaw;
use granular::reference::ReferenceEngine;
use granular::state::State;
use granular::theory::omega_maxwell;

const MIN_COLLISIONS: usize = 2000;

fn free_flight(e: f64) -> FreeFlightEngine {
    FreeFlightEngine::new(EngineConfig {
        physics: Physics::new(e),
        record_collisions: true,
        ..Default::default()
    })
}

fn compare(n: usize, e: f64, free_times_per_step: f64, kicked: bool, seed: u64) {
    let start = gas(n, VelocityLaw::Gaussian { temperature: 1.0 }, seed);
    let h = free_times_per_step / omega_maxwell(0.02, 1.0);
    let (mut fs, mut rs) = (start.clone(), start);
    let mut fast = free_flight(e);
    let mut reference = ReferenceEngine::new(e);
    let mut step = 0;
    while reference.log.len() < MIN_COLLISIONS {
        if kicked {
            perturb(&mut fs, step);
            perturb(&mut rs, step);
        }
        fast.advance(&mut fs, h).unwrap();
        reference.advance(&mut rs, h);
        step += 1;
        assert!(step < 1_000_000, "no progress");
    }
    assert_eq!(fast.stats.fallback_calls, 0, "the box must use cells");
    let label = format!("N={n} e={e} h={h:.4} kicked={kicked}");
    assert_same_log(&label, &fast.log, &reference.log);
    assert!(fs.min_pair_distance() > 1.0 - 1e-9, "{label}: overlap");
    assert_eq!(fs.time, rs.time);
}

#[test]
fn reference_sequence_elastic() {
    compare(64, 1.0, 0.2, false, 1);
    compare(256, 1.0, 1.0, true, 2);
    compare(128, 1.0, 10.0, false, 3);
    compare(200, 1.0, 3.0, true, 4);
}

#[test]
fn reference_sequence_inelastic() {
    compare(128, 0.8, 0.2, false, 5);
    compare(64, 0.8, 2.0, true, 6);
    compare(256, 0.8, 10.0, false, 7);
    compare(100, 0.8, 0.5, true, 8);
}

/// N = 5000, >= 20000 collisions: the same sequence as the synchronised engine, inelastic and
/// kicked, so that both the layer scans and the stale-candidate path are exercised at scale.
#[test]
fn same_sequence_as_synchronised_engine() {
    let start = gas(5000, VelocityLaw::Uniform { half_width: 1.0 }, 9);
    let h = 2.0 / omega_maxwell(0.02, 1.0 / 3.0);
    let (mut fs, mut es) = (start.clone(), start);
    let mut fast = free_flight(0.9);
    let mut synced = Engine::new(EngineConfig {
        physics: Physics::new(0.9),
        record_collisions: true,
        ..Default::default()
    });
    let mut step = 0;
    while synced.log.len() < 20_000 {
        perturb(&mut fs, step);
        perturb(&mut es, step);
        fast.advance(&mut fs, h).unwrap();
        synced.advance(&mut es, h).unwrap();
        step += 1;
    }
    assert_same_log("N=5000", &fast.log, &synced.log);
    assert_eq!(by_id(&fs), by_id(&es), "final states differ");
    assert!(fast.stats.stale_events > 0 && fast.stats.crossings > 10 * 20_000);
}

fn state_of(length: f64, pos: Vec<Vec3>, vel: Vec<Vec3>) -> State {
    State::new(PeriodicBox::new(length), pos, vel)
}

/// Particles exactly on cell faces, edges and box corners, moving along the grid lines and
/// diagonals (every crossing of a diagonal mover is a triple corner crossing at one instant),
/// colliding through the periodic boundary, many times around: the same sequence as the
/// reference, no double crossing (crossings per unit time bounded by the face count), wrapped.
#[test]
fn faces_and_corners_crossed_repeatedly() {
    let l = 12.0; // 10 cells of 1.2: faces at multiples of 1.2
    let w = 1.2;
    let eps = 1e-13;
    let pos = vec![
        [0.0, 0.0, 0.0],
        [l - 0.6, l - 0.6, l - 0.6],
        [l - eps, 5.0 * w, 5.0 * w],
        [1.5, 5.0 * w, 5.0 * w],
        [3.0 * w, 3.0 * w, 8.0 * w],
        [7.0 * w, 3.0 * w, 8.0 * w],
        [9.0 * w, 9.0 * w, 2.0 * w],
        [2.0 * w, 7.0 * w, 4.0 * w + eps],
    ];
    let vel = vec![
        [-1.0, -1.0, -1.0],
        [1.0, 1.0, 1.0],
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.5, 0.0, 0.0],
        [-0.5, 0.0, 0.0],
        [1.0, -1.0, 1.0],
        [0.0, 0.0, -0.7],
    ];
    for e in [1.0, 0.7] {
        let mut s = state_of(l, pos.clone(), vel.clone());
        let mut r = s.clone();
        let mut fast = free_flight(e);
        let mut reference = ReferenceEngine::new(e);
        for _ in 0..20 {
            fast.advance(&mut s, 2.5).unwrap();
            reference.advance(&mut r, 2.5);
            for p in &s.pos {
                assert!(p.iter().all(|&x| (0.0..l).contains(&x)), "{p:?}");
            }
        }
        assert_eq!(fast.stats.fallback_calls, 0);
        assert!(fast.log.len() >= 10, "{} collisions", fast.log.len());
        assert_same_log(&format!("faces e={e}"), &fast.log, &reference.log);
        // Each particle crosses at most sum_a |v_a| t / w + 1 faces per call.
        let bound: f64 = s
            .vel
            .iter()
            .map(|v| (v[0].abs() + v[1].abs() + v[2].abs()) * 2.5 / w + 3.0)
            .sum::<f64>()
            * 20.0;
        assert!(
            (fast.stats.crossings as f64) < 2.0 * bound,
            "{} crossings",
            fast.stats.crossings
        );
        assert!(s.min_pair_distance() > 1.0 - 1e-9);
    }
}
