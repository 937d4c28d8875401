//! A checkpoint written under one regime of the synchronised engine resumes under another,
//! with the run's real CPU stages (Philox kick, fixed-point COM reset and moments, which do not
//! depend on the slot order): the resumed runs give the uninterrupted runs' collisions, states
//! and moments bit for bit. The near-list regime reorders its slots by cell, the sweep and the
//! swept boxes by column, so the checkpoints hold the particles in different orders; that
//! changes nothing that comes out.

mod common;

use std::path::PathBuf;

use common::engines::{by_id, gas};
use granular::engine::{Engine, EngineConfig, Physics, Regime, SyncTuning};
use granular::init::VelocityLaw;
use granular::observables::Moments;
use granular::run::checkpoint;
use granular::stages::{CpuStages, KickParams, NoiseLaw, Stages};
use granular::state::State;
use granular::theory::{heating_rate, steady_temperature};

const E: f64 = 0.8;
/// The study's kick interval, ~1/1000 of a mean free time at e = 0.8: the near-list regime's
/// ground, and the sweep regime's when forced.
const DT: f64 = 0.04;

fn engine(regime: Regime) -> Engine {
    Engine::with_tuning(
        EngineConfig {
            physics: Physics::new(E),
            ..Default::default()
        },
        SyncTuning::with_regime(regime),
    )
}

/// Steps `from..to` of the study's loop: kick (uniform xi keyed by id) and COM reset, then the
/// engine over dt; the moments of the last step.
fn steps(state: &mut State, engine: &mut Engine, from: u64, to: u64) -> Moments {
    let mut stages = CpuStages::new(Some(1)).unwrap();
    let mut moments = Moments::default();
    for step in from..to {
        let kick = KickParams {
            seed: 99,
            step,
            amplitude: KickParams::amplitude_for(0.001, DT),
            noise: NoiseLaw::Uniform,
        };
        stages
            .step(&mut state.vel, &state.id, Some(&kick), false)
            .unwrap();
        engine.advance(state, DT).unwrap();
        moments = stages
            .step(&mut state.vel, &state.id, None, true)
            .unwrap()
            .unwrap();
    }
    moments
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "granular-regime-resume-{}-{name}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_checkpoint_of_either_regime_resumes_in_the_other_bit_for_bit() {
    let (n, half) = (2000, 1500);
    let t_ss = steady_temperature(0.02, E, heating_rate(0.001, n, NoiseLaw::Uniform), 0.0, 0.0);
    let start = gas(n, VelocityLaw::Gaussian { temperature: t_ss }, 33);
    // The uninterrupted runs, one per regime.
    let mut whole = Vec::new();
    for regime in [Regime::NearList, Regime::Sweep, Regime::SweptBoxes] {
        let mut s = start.clone();
        let mut eng = engine(regime);
        let m = steps(&mut s, &mut eng, 0, 2 * half);
        assert_eq!(eng.last_regime(), regime);
        whole.push((s, m));
    }
    assert!(
        whole[0].0.collisions > 300,
        "{} collisions",
        whole[0].0.collisions
    );
    for (other, regime) in whole[1..].iter().zip(["sweep", "swept boxes"]) {
        assert_eq!(
            by_id(&whole[0].0),
            by_id(&other.0),
            "the near list and the {regime} differ"
        );
        assert_eq!(
            whole[0].1, other.1,
            "moments of the near list and the {regime}"
        );
    }
    let dir = scratch("ckpt");
    for (first, second) in [
        (Regime::NearList, Regime::Sweep),
        (Regime::Sweep, Regime::NearList),
        (Regime::SweptBoxes, Regime::Sweep),
        (Regime::NearList, Regime::SweptBoxes),
    ] {
        let mut s = start.clone();
        steps(&mut s, &mut engine(first), 0, half);
        let path = dir.join(format!("{first:?}.ckpt"));
        checkpoint::save(&path, "scene", &s, &half).unwrap();
        let (mut resumed, at): (State, u64) = checkpoint::load(&path, "scene").unwrap();
        assert_eq!(at, half);
        assert_eq!(resumed.id, s.id, "the checkpoint keeps the slot order");
        let mut eng = engine(second);
        let m = steps(&mut resumed, &mut eng, half, 2 * half);
        assert_eq!(eng.last_regime(), second);
        let label = format!("written under {first:?}, resumed under {second:?}");
        assert_eq!(
            resumed.collisions, whole[0].0.collisions,
            "{label}: collisions"
        );
        assert_eq!(
            resumed.time.to_bits(),
            whole[0].0.time.to_bits(),
            "{label}: time"
        );
        assert_eq!(by_id(&resumed), by_id(&whole[0].0), "{label}: state");
        assert_eq!(m, whole[0].1, "{label}: moments");
        assert_eq!(
            resumed.energy_dissipated.to_bits(),
            whole[0].0.energy_dissipated.to_bits(),
            "{label}: energy dissipated"
        );
    }
    std::fs::remove_dir_all(dir).ok();
}
