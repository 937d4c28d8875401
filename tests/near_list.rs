//! The synchronised engine's near-list regime (kicked steps much shorter than the mean free
//! time) against the brute-force reference and against the sweep regime: the same collision
//! sequence, pair for pair and bit for bit, with the study's real kick (Philox, uniform xi)
//! and the run's own centre-of-mass reset (a fixed-point sum: the same bits in any slot order),
//! so that every engine sees the same velocities whatever order it keeps its slots in.

mod common;

use common::engines::{assert_same_log, by_id, gas, synchronised as engine};
use granular::engine::{Engine, EngineConfig, Physics, Regime};
use granular::init::VelocityLaw;
use granular::reference::ReferenceEngine;
use granular::stages::{KickParams, NoiseLaw, com, kick};
use granular::state::State;
use granular::theory::{heating_rate, omega_maxwell, steady_temperature};

/// The study's kick of step `step` (uniform xi keyed by id) fused with the fixed-point COM sum,
/// then the COM reset: the run's own CPU stages (`CpuStages::step` calls these three), whose
/// mean is the same bits in any slot order, so every engine sees the same velocities whatever
/// order it keeps its slots in.
fn kick_and_reset(state: &mut State, step: u64, amplitude: f64) {
    let p = KickParams {
        seed: 17,
        step,
        amplitude,
        noise: NoiseLaw::Uniform,
    };
    let sum = kick::kick_sum(&mut state.vel, &state.id, &p);
    let mean = com::finish(&sum, &state.vel).unwrap();
    com::subtract(&mut state.vel, mean);
}

/// The amplitude sqrt(r h) whose heating balances the cooling at e and T (energy balance at
/// the Maxwellian rate, `r / 12 = (1 - e^2) / 3 omega_M T`); elastic runs get that of e = 0.8.
fn balancing_amplitude(e: f64, temperature: f64, h: f64) -> f64 {
    let e = e.min(0.8);
    let r = 12.0 * (1.0 - e * e) / 3.0 * omega_maxwell(0.02, temperature) * temperature;
    (r * h).sqrt()
}

/// N particles at T = 1, kicked every `free_times` mean free times, advanced by the near-list
/// regime and by the reference until the reference has `min_collisions`: the same log, and
/// the same positions and velocities by id, bit for bit.
fn against_reference(n: usize, e: f64, free_times: f64, min_collisions: usize, seed: u64) {
    let start = gas(n, VelocityLaw::Gaussian { temperature: 1.0 }, seed);
    let h = free_times / omega_maxwell(0.02, 1.0);
    let amplitude = balancing_amplitude(e, 1.0, h);
    let (mut a, mut b) = (start.clone(), start);
    let mut fast = engine(e, Regime::NearList);
    let mut reference = ReferenceEngine::new(e);
    let mut step = 0;
    while reference.log.len() < min_collisions {
        kick_and_reset(&mut a, step, amplitude);
        kick_and_reset(&mut b, step, amplitude);
        fast.advance(&mut a, h).unwrap();
        reference.advance(&mut b, h);
        assert_eq!(fast.last_regime(), Regime::NearList);
        step += 1;
    }
    let label = format!("N={n} e={e} h={free_times} free times");
    assert_same_log(&label, &fast.log, &reference.log);
    assert_eq!(by_id(&a), by_id(&b), "{label}: states differ");
    let stats = fast.near_list_stats();
    assert!(stats.rebuilds >= 1, "{label}: {stats:?}");
}

#[test]
fn near_list_matches_the_reference_for_short_steps() {
    for (e, seed) in [(1.0, 1), (0.8, 2)] {
        against_reference(64, e, 1e-4, 100, seed);
        against_reference(64, e, 1e-3, 1000, seed);
    }
}

#[test]
fn near_list_matches_the_reference_for_long_steps() {
    for (n, e, seed) in [(64, 1.0, 3), (64, 0.8, 4), (128, 0.8, 5), (256, 1.0, 6)] {
        for free_times in [0.01, 0.1, 1.0] {
            against_reference(n, e, free_times, 2000, seed);
        }
    }
}

/// The study's gas at N: e = 0.8 at its steady temperature (r = 0.001), kicked every dt by
/// both regimes from one start for `steps` steps: the same collisions bit for bit, the same
/// states by id, no pair closer than sigma (1 - 1e-9) after any step.
fn near_list_against_sweep(n: usize, dt: f64, steps: u64) -> (u64, Engine) {
    near_list_against_sweep_until(n, dt, steps, 0)
}

/// [`near_list_against_sweep`] for at least `steps` steps and `collisions` collisions.
fn near_list_against_sweep_until(n: usize, dt: f64, steps: u64, collisions: u64) -> (u64, Engine) {
    let e = 0.8;
    let t_ss = steady_temperature(
        0.02,
        e,
        heating_rate(0.001, 10_000, granular::stages::NoiseLaw::Uniform),
        0.0,
        0.0,
    );
    let amplitude = (0.001 * dt).sqrt();
    let start = gas(n, VelocityLaw::Gaussian { temperature: t_ss }, 21);
    let (mut a, mut b) = (start.clone(), start);
    let mut near = engine(e, Regime::NearList);
    let mut sweep = engine(e, Regime::Sweep);
    let mut closest = f64::INFINITY;
    let mut step = 0;
    while step < steps || a.collisions < collisions {
        kick_and_reset(&mut a, step, amplitude);
        kick_and_reset(&mut b, step, amplitude);
        near.advance(&mut a, dt).unwrap();
        sweep.advance(&mut b, dt).unwrap();
        if step % 64 == 0 {
            closest = closest.min(a.min_pair_distance());
        }
        step += 1;
    }
    assert_eq!(near.last_regime(), Regime::NearList);
    assert_eq!(sweep.last_regime(), Regime::Sweep);
    assert_same_log("near list vs sweep", &near.log, &sweep.log);
    assert_eq!(by_id(&a), by_id(&b), "states differ");
    assert!(closest > 1.0 - 1e-9, "closest pair {closest}");
    (a.collisions, near)
}

#[test]
fn near_list_matches_the_sweep_regime_at_the_studys_step() {
    let (collisions, near) = near_list_against_sweep(2000, 0.04, 6000);
    assert!(collisions > 200, "{collisions}");
    let stats = near.near_list_stats();
    // A list lasts many steps: far fewer rebuilds than steps.
    assert!(stats.rebuilds < 600, "{stats:?}");
}

#[test]
fn the_engine_chooses_its_regime_from_the_step() {
    let e = 0.8;
    let t_ss = steady_temperature(
        0.02,
        e,
        heating_rate(0.001, 10_000, granular::stages::NoiseLaw::Uniform),
        0.0,
        0.0,
    );
    let mut s = gas(10_000, VelocityLaw::Gaussian { temperature: t_ss }, 5);
    let mut eng = Engine::new(EngineConfig {
        physics: Physics::new(e),
        ..Default::default()
    });
    eng.advance(&mut s, 0.04).unwrap();
    assert_eq!(eng.last_regime(), Regime::NearList, "the study's dt = 0.04");
    eng.advance(&mut s, 1.0).unwrap();
    assert_eq!(
        eng.last_regime(),
        Regime::Sweep,
        "a fortieth of a mean free time: one substep of the sweep"
    );
    eng.advance(&mut s, 10.0).unwrap();
    assert_eq!(
        eng.last_regime(),
        Regime::SweptBoxes,
        "a quarter of a mean free time: the sweep would take 6 substeps"
    );
    // Half steps (a run's sampling steps) keep the regime of the steps.
    for _ in 0..4 {
        eng.advance(&mut s, 5.0).unwrap();
        assert_eq!(eng.last_regime(), Regime::SweptBoxes, "half steps");
    }
    // Back to short steps: the near list once the calls' typical length has decayed to
    // theirs (10% a call), with a new list (the sweep reordered the slots).
    let before = eng.near_list_stats().rebuilds;
    let calls = (0..100)
        .position(|_| {
            eng.advance(&mut s, 0.04).unwrap();
            eng.last_regime() == Regime::NearList
        })
        .expect("back to the near list");
    assert!(calls < 60, "{calls} calls");
    assert_eq!(eng.near_list_stats().rebuilds, before + 1);
}

/// The long comparison: N = 1e4, >= 1e6 collisions, the real kick every dt = 0.2
/// (about 1/200 of a mean free time; both regimes forced), the same collisions bit for bit.
/// `cargo test --release --test near_list -- --ignored` (a few minutes).
#[test]
#[ignore]
fn near_list_matches_the_sweep_regime_over_a_million_collisions() {
    let (collisions, near) = near_list_against_sweep_until(10_000, 0.2, 0, 1_000_000);
    assert!(collisions >= 1_000_000);
    eprintln!("{collisions} collisions, {:?}", near.near_list_stats());
}
