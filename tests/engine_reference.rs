//! The fast engine against the brute-force reference: the same collision sequence, pair for
//! pair, for the first >= 2000 collisions, elastic and inelastic, with and without velocity
//! changes at step boundaries, for steps much shorter and much longer than the mean free time.

use granular::engine::{Engine, EngineConfig};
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
    let start = initial_state(&cfg).unwrap();
    let free_time = 1.0 / omega_maxwell(0.02, 1.0);
    let h = free_time / steps_per_free_time;
    let mut fast_state = start.clone();
    let mut ref_state = start;
    let mut fast = Engine::new(EngineConfig {
        restitution: e,
        record_collisions: true,
        ..Default::default()
    });
    let mut reference = ReferenceEngine::new(e);
    let mut step = 0;
    while reference.log.len() < MIN_COLLISIONS {
        if kicked {
            perturb(&mut fast_state, step);
            perturb(&mut ref_state, step);
        }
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

/// 2 threads give the 1-thread collision sequence and final state bit for bit: at N = 3000
/// (the parallel sweep, one substep per call), and at N = 40000 (also the parallel rebuild and
/// write-back, from `granular::engine::PARALLEL_MIN_SLOTS` = 32768 slots), with
/// several substeps per call.
#[test]
fn multithreaded_sweep_gives_the_same_sequence() {
    let big = granular::engine::PARALLEL_MIN_SLOTS + 7232;
    for (n, steps, h, substeps) in [(3000, 150, 0.3, 1), (big, 4, 3.0, 3)] {
        let cfg = InitConfig {
            n,
            density: 0.02,
            velocities: VelocityLaw::Uniform { half_width: 1.0 },
            placement: Placement::Random,
            seed: 9,
        };
        let start = initial_state(&cfg).unwrap();
        let run = |threads| {
            let mut s = start.clone();
            let mut eng = Engine::new(EngineConfig {
                restitution: 0.9,
                threads,
                record_collisions: true,
                ..Default::default()
            });
            for step in 0..steps {
                perturb(&mut s, step);
                eng.advance(&mut s, h).unwrap();
            }
            (eng.log, eng.stats, s)
        };
        let (log1, stats1, s1) = run(1);
        let (log2, stats2, s2) = run(2);
        assert!(log1.len() > 4000, "N = {n}: {} collisions", log1.len());
        assert!(
            stats1.substeps >= substeps * steps,
            "N = {n}: too few substeps"
        );
        assert_eq!(log1, log2, "N = {n}");
        assert_eq!(stats1, stats2, "N = {n}");
        assert_eq!(s1, s2, "N = {n}");
    }
}
