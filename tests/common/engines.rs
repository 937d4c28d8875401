//! Checks shared by the engines' tests, written against the [`Dynamics`] trait
//! (tests/engines.rs runs them for every engine), and the helpers of the engine tests.

use granular::dynamics::{Dynamics, DynamicsError};
use granular::engine::{
    CollisionRecord, Engine, EngineConfig, EngineError, FreeFlightEngine, Physics, Regime,
    SweptEngine, SyncTuning,
};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::philox::{Stream, centered_uniform, draw};
use granular::reference::ReferenceEngine;
use granular::state::State;
use granular::theory::{collision_frequency, omega_maxwell};

/// Random placement at n = 0.02.
pub fn gas(n: usize, velocities: VelocityLaw, seed: u64) -> State {
    initial_state(&InitConfig {
        n,
        density: 0.02,
        velocities,
        placement: Placement::Random,
        seed,
    })
    .unwrap()
}

/// A velocity change at every step boundary that depends on the particle's id only.
pub fn perturb(state: &mut State, step: u64) {
    for (v, &id) in state.vel.iter_mut().zip(&state.id) {
        let w = draw(7, Stream::Test, step, id);
        for k in 0..3 {
            v[k] += 0.2 * centered_uniform(w[k]);
        }
    }
}

/// Same ids and bit-identical times.
pub fn assert_same_log(label: &str, a: &[CollisionRecord], b: &[CollisionRecord]) {
    assert_eq!(a.len(), b.len(), "{label}: collision counts differ");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x.ids, y.ids, "{label}: collision {k} pairs differ");
        assert_eq!(x.time, y.time, "{label}: collision {k} times differ");
    }
}

/// The state's (id, position, velocity) sorted by id: slot orders differ between engines.
pub fn by_id(s: &State) -> Vec<(u32, [f64; 3], [f64; 3])> {
    let mut v: Vec<_> = (0..s.len())
        .map(|k| (s.id[k], s.pos[k], s.vel[k]))
        .collect();
    v.sort_by_key(|x| x.0);
    v
}

/// 1e6 elastic collisions of N = 2000 in steps of 5 mean free times: momentum stays at
/// round-off, energy drifts by less than 1e-11 relative, and after every step no pair is
/// closer than sigma (1 - 1e-9).
pub fn check_elastic_invariants(engine: &mut dyn Dynamics) {
    let mut s = gas(2000, VelocityLaw::Gaussian { temperature: 1.0 }, 11);
    let e0 = s.kinetic_energy();
    let mut worst_gap = f64::INFINITY;
    let h = 5.0 / omega_maxwell(0.02, 1.0);
    while s.collisions < 1_000_000 {
        engine.advance(&mut s, h).unwrap();
        worst_gap = worst_gap.min(s.min_pair_distance());
    }
    let p = s.momentum();
    let pn = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() / s.len() as f64;
    let drift = (s.kinetic_energy() - e0).abs() / e0;
    assert!(pn < 1e-12, "|sum v| / N = {pn:e}");
    assert!(drift < 1e-11, "energy drift {drift:e}");
    assert!(worst_gap > 1.0 - 1e-9, "closest pair {worst_gap}");
}

/// Elastic gas at n = 0.02, N = 2e4: collisions per particle per unit time against Enskog's
/// 4 sqrt(pi) n chi sqrt(T). With C collisions counted the relative statistical error is about
/// 1/sqrt(C) (collision counts are nearly Poissonian): C ~ 7e5 gives 0.12%, so a 1% tolerance
/// is 8 standard errors of room for the (small) beyond-Enskog correlations at phi = 0.01.
pub fn check_enskog_rate(engine: &mut dyn Dynamics) {
    let mut s = gas(20_000, VelocityLaw::Gaussian { temperature: 1.0 }, 13);
    // Let the uniform-in-space start lose its (tiny) positional memory first.
    engine.advance(&mut s, 10.0).unwrap();
    s.collisions = 0;
    let t0 = s.time;
    for _ in 0..50 {
        engine.advance(&mut s, 10.0).unwrap();
    }
    let rate = 2.0 * s.collisions as f64 / s.len() as f64 / (s.time - t0);
    let theory = collision_frequency(0.02, s.temperature(), 0.0);
    let rel = rate / theory - 1.0;
    assert!(
        1.0 / (s.collisions as f64).sqrt() < 0.002,
        "too few collisions"
    );
    assert!(
        rel.abs() < 0.01,
        "rate {rate} vs Enskog {theory}: {:.3}%",
        100.0 * rel
    );
}

/// A dense gas (packing 0.31, N = 1000) driven to collapse with `advance` (an engine at
/// e = 0.1): the guard's error, with the state synchronised at the failure, wrapped, without
/// overlap.
pub fn check_collapse_detected(engine: &mut dyn Dynamics) {
    let mut s = initial_state(&InitConfig {
        n: 1000,
        density: 0.6,
        velocities: VelocityLaw::Gaussian { temperature: 1.0 },
        placement: Placement::Lattice,
        seed: 9,
    })
    .unwrap();
    let err = super::drive_to_collapse(&mut s, 0.6, |s, h| engine.advance(s, h));
    let DynamicsError::Engine(err) = err else {
        panic!("{err:?}")
    };
    assert!(
        matches!(err, EngineError::InelasticCollapse { n: 1000, .. }),
        "{err:?}"
    );
    let EngineError::InelasticCollapse { time, .. } = err else {
        unreachable!()
    };
    assert_eq!(s.time, time, "state synchronised at the failure");
    assert!(
        s.min_pair_distance() > 1.0 - 1e-6,
        "{}",
        s.min_pair_distance()
    );
    for p in &s.pos {
        assert!(p.iter().all(|&x| (0.0..s.bbox.length).contains(&x)));
    }
}

/// A gas of 20 at density 0.2 (a box of ~4.6 diameters, too small for an engine's own
/// neighbour structure), 20 calls of length 1 from it by `advance` and by the brute-force
/// reference (e = 0.9): the box's length and the reference's collision log.
pub fn small_box_reference_run(engine: &mut dyn Dynamics) -> (f64, Vec<CollisionRecord>) {
    let start = initial_state(&InitConfig {
        n: 20,
        density: 0.2,
        velocities: VelocityLaw::Gaussian { temperature: 1.0 },
        placement: Placement::Random,
        seed: 3,
    })
    .unwrap();
    let (mut a, mut b) = (start.clone(), start);
    let mut reference = ReferenceEngine::new(0.9);
    for _ in 0..20 {
        engine.advance(&mut a, 1.0).unwrap();
        reference.advance(&mut b, 1.0);
    }
    (a.bbox.length, reference.log)
}

/// The three event-driven engines at restitution `e`, recording their collisions, by name.
pub fn every_engine(e: f64) -> Vec<(&'static str, Box<dyn Dynamics>)> {
    let config = EngineConfig {
        physics: Physics::new(e),
        record_collisions: true,
        ..EngineConfig::default()
    };
    vec![
        ("synchronised", Box::new(Engine::new(config.clone()))),
        ("swept-box", Box::new(SweptEngine::new(config.clone()))),
        ("free-flight", Box::new(FreeFlightEngine::new(config))),
    ]
}

/// The synchronised engine at restitution `e` in `regime`, recording its collisions.
pub fn synchronised(e: f64, regime: Regime) -> Engine {
    Engine::with_tuning(
        EngineConfig {
            physics: Physics::new(e),
            record_collisions: true,
            ..Default::default()
        },
        SyncTuning::with_regime(regime),
    )
}
