//! The checks every event-driven engine passes, written once against the
//! [`Dynamics`](granular::dynamics::Dynamics) trait and run for the synchronised, swept-box
//! and free-flight engines (`common::engines::every_engine`); each engine's own tests (its
//! regimes, cells, columns, fallbacks) stay in its file. The DSMC's checks: tests/dsmc.rs.

mod common;

use common::engines::{
    assert_same_log, check_collapse_detected, check_elastic_invariants, check_enskog_rate,
    every_engine, gas, small_box_reference_run,
};
use granular::dsmc::{Dsmc, DsmcConfig};
use granular::dynamics::Dynamics;
use granular::engine::Physics;
use granular::init::VelocityLaw;
use granular::philox::Stream;

/// No engine may hand its calls to another on the boxes of these checks.
fn assert_own_grid(name: &str, engine: &dyn Dynamics) {
    let fallbacks = engine.counters().fallback_calls.unwrap_or(0);
    assert_eq!(fallbacks, 0, "{name}: the box must use its own grid");
}

/// 1e6 elastic collisions: exact invariants (`common::engines`).
#[test]
fn elastic_invariants_over_a_million_collisions() {
    for (name, mut engine) in every_engine(1.0) {
        check_elastic_invariants(&mut *engine);
        assert_own_grid(name, &*engine);
    }
}

/// Elastic gas at n = 0.02: the collision rate against Enskog (`common::engines`).
#[test]
fn elastic_collision_rate_matches_enskog() {
    for (name, mut engine) in every_engine(1.0) {
        check_enskog_rate(&mut *engine);
        assert_own_grid(name, &*engine);
    }
}

/// A dense gas (packing 0.31) at e = 0.1 collapses: the guard stops the call with its error,
/// leaving a synchronised state without overlap (the scene of tests/stress.rs).
#[test]
fn inelastic_collapse_is_detected() {
    for (name, mut engine) in every_engine(0.1) {
        check_collapse_detected(&mut *engine);
        assert_own_grid(name, &*engine);
    }
}

/// A box of ~4.6 diameters, too small for the swept-box and free-flight engines' grids: the
/// reference's sequence, through their fallback to the synchronised engine.
#[test]
fn small_box_gives_the_reference_sequence() {
    for (name, mut engine) in every_engine(0.9) {
        let (length, reference) = small_box_reference_run(&mut *engine);
        assert!(length < 5.0 * 1.2);
        if let Some(fallbacks) = engine.counters().fallback_calls {
            assert_eq!(fallbacks, 20, "{name}");
        }
        let log = engine.take_log();
        assert!(log.len() > 50, "{name}");
        assert_same_log(name, &log, &reference);
    }
}

/// `advance_shifted(h, shift)` is `com::subtract(shift)` then `advance(h)`, bit for bit, for
/// every engine and the DSMC; the common counters count the same collisions as the state.
#[test]
fn shifted_advance_is_subtract_then_advance() {
    let shift = [0.01, -0.02, 0.005];
    let dsmc = |e| -> Box<dyn Dynamics> {
        Box::new(Dsmc::new(DsmcConfig {
            physics: Physics::new(e),
            density: 0.02,
            key: 5,
            stream: Stream::Dsmc,
            diffusion: None,
        }))
    };
    let pairs = every_engine(0.8)
        .into_iter()
        .zip(every_engine(0.8))
        .map(|((name, a), (_, b))| (name, a, b))
        .chain([("dsmc", dsmc(0.8), dsmc(0.8))]);
    for (name, mut folded, mut apart) in pairs {
        let (mut s, mut t) = {
            let g = gas(500, VelocityLaw::Gaussian { temperature: 1.0 }, 21);
            (g.clone(), g)
        };
        for _ in 0..5 {
            folded.advance_shifted(&mut s, 3.0, shift).unwrap();
            granular::stages::com::subtract(&mut t.vel, shift);
            apart.advance(&mut t, 3.0).unwrap();
        }
        assert!(s == t, "{name}: the states differ");
        assert!(s.collisions > 0, "{name}");
        assert_eq!(folded.counters().collisions, s.collisions, "{name}");
        assert_eq!(folded.physics().restitution, 0.8, "{name}");
    }
}
