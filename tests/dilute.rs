//! The dilute heated gas, where `granular bench density` first measured an a2 at K = 40 kicks
//! per mean free time about 1e-3 above the DSMC's (docs/density.md): the synchronised engine
//! there against the brute-force reference and its regimes against each other, with the
//! matched Gaussian kick and the run's COM reset. At n = 0.01 and K = 40 the sweep would cut a
//! call into two substeps (the rms flight per step is 0.6 diameters), at n = 0.005 into three
//! (1.2 diameters), at 0.0025 into five: the engine hands those calls to the swept boxes. Both
//! give the same collisions bit for bit, so the engine is not where a K-dependence of a2 comes
//! from.

mod common;

use common::engines::{assert_same_log, by_id, synchronised};
use granular::dynamics::Dynamics;
use granular::engine::Regime;
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::reference::ReferenceEngine;
use granular::stages::{KickParams, NoiseLaw, com, kick};
use granular::state::State;
use granular::theory::{heating_rate, omega_maxwell, steady_temperature};

const E: f64 = 0.8;
const R: f64 = 0.001;

/// The matched kick of step `step` keyed by id, then the COM reset (fixed-point mean: the
/// same bits in any slot order, so every engine sees the same velocities).
fn kick_and_reset(state: &mut State, step: u64, amplitude: f64) {
    let p = KickParams {
        seed: 17,
        step,
        amplitude,
        noise: NoiseLaw::Matched,
    }
    .kernel_form();
    let sum = kick::kick_sum(&mut state.vel, &state.id, &p);
    let mean = com::finish(&sum, &state.vel).unwrap();
    com::subtract(&mut state.vel, mean);
}

/// N particles at density n, Maxwellian at the steady temperature of e = 0.8, r = 0.001
/// (with the hierarchy's a2, a3), and the step dt of `k` kicks per mean free time.
fn dilute_gas(n: usize, density: f64, k: f64) -> (State, f64, f64) {
    let heating = heating_rate(R, n, NoiseLaw::Matched);
    let t = steady_temperature(density, E, heating, -0.00946, -0.00345);
    let dt = 1.0 / (k * omega_maxwell(density, t));
    let s = initial_state(&InitConfig {
        n,
        density,
        velocities: VelocityLaw::Gaussian { temperature: t },
        placement: Placement::Random,
        seed: 5,
    })
    .unwrap();
    (s, dt, KickParams::amplitude_for(R, dt))
}

/// The synchronised engine in `regime` against the reference until the reference has
/// `collisions`; returns the regime of its last call. The sweep, forced, takes two or more
/// substeps a call here.
fn against_reference(n: usize, density: f64, collisions: usize, regime: Regime) -> Regime {
    let (start, dt, amplitude) = dilute_gas(n, density, 40.0);
    let (mut a, mut b) = (start.clone(), start);
    let mut fast = synchronised(E, regime);
    let mut reference = ReferenceEngine::new(E);
    let mut step = 0;
    while reference.log.len() < collisions {
        kick_and_reset(&mut a, step, amplitude);
        kick_and_reset(&mut b, step, amplitude);
        fast.advance(&mut a, dt).unwrap();
        reference.advance(&mut b, dt);
        step += 1;
    }
    let label = format!("{regime:?}, n = {density}, N = {n}, dt = {dt:.3}");
    if regime == Regime::Sweep {
        assert!(
            fast.counters().substeps.unwrap() >= 2 * step,
            "{label}: one substep a call"
        );
    }
    assert_same_log(&label, &fast.log, &reference.log);
    assert_eq!(by_id(&a), by_id(&b), "{label}: states differ");
    fast.last_regime()
}

/// The engine's own choice where the sweep would need several substeps a call is the
/// swept-box regime; both it and the sweep forced give the reference's collisions.
#[test]
fn dilute_kicked_gas_matches_the_reference() {
    for density in [0.01, 0.005, 0.0025] {
        assert_eq!(
            against_reference(400, density, 4000, Regime::Auto),
            Regime::SweptBoxes,
            "n = {density}"
        );
        against_reference(400, density, 4000, Regime::Sweep);
    }
}

/// The long form (`cargo test --release --test dilute -- --ignored`, ~10 min): N = 1000 for
/// 30000 collisions at each density, and the two regimes forced at N = 1e4, n = 0.01 over
/// 3e5 collisions (60 per particle).
#[test]
#[ignore]
fn dilute_kicked_gas_matches_the_reference_long() {
    for density in [0.01, 0.005] {
        for regime in [Regime::Auto, Regime::Sweep] {
            against_reference(1000, density, 30_000, regime);
        }
    }
    let (start, dt, amplitude) = dilute_gas(10_000, 0.01, 40.0);
    let (mut a, mut b) = (start.clone(), start);
    let (mut sweep, mut near) = (
        synchronised(E, Regime::Sweep),
        synchronised(E, Regime::NearList),
    );
    let mut step = 0;
    while a.collisions < 300_000 {
        kick_and_reset(&mut a, step, amplitude);
        kick_and_reset(&mut b, step, amplitude);
        sweep.advance(&mut a, dt).unwrap();
        near.advance(&mut b, dt).unwrap();
        step += 1;
    }
    assert_eq!(near.last_regime(), Regime::NearList);
    assert_same_log("sweep against near list", &sweep.log, &near.log);
    assert_eq!(by_id(&a), by_id(&b), "states differ");
}
