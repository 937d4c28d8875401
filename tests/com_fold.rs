//! The folded centre-of-mass reset (issue 17 item 3): the kick's COM mean handed to
//! `Engine::advance_shifted`, which subtracts it as it first reads each velocity, gives the
//! study's per-step reset (`Stages::step`, then `Engine::advance`) bit for bit: the same
//! collisions, positions and velocities by id after every step, in both regimes, for a kick
//! every ~1/1000 of a mean free time (dt = 0.04), every ~1/40 (dt = 1) and a step of several
//! substeps (dt = 8, where only the first substep reads the state), and in the swept-box
//! regime (forced at dt = 1, the engine's own choice at dt = 8).

mod common;

use common::engines::{by_id, gas};
use granular::engine::{Engine, EngineConfig, Physics, Regime, SyncTuning};
use granular::init::VelocityLaw;
use granular::stages::{CpuStages, KickParams, NoiseLaw, Stages};

fn engine(regime: Regime) -> Engine {
    Engine::with_tuning(
        EngineConfig {
            physics: Physics::new(0.8),
            ..Default::default()
        },
        SyncTuning::with_regime(regime),
    )
}

#[test]
fn folded_com_reset_is_the_per_step_reset_bit_for_bit() {
    let r = 0.001;
    // The study's steady temperature at e = 0.8, r = 0.001.
    let t_ss = 0.02837;
    for (regime, dt) in [
        (Regime::NearList, 0.04),
        (Regime::Sweep, 0.04),
        (Regime::Sweep, 1.0),
        (Regime::Auto, 1.0),
        (Regime::Sweep, 8.0),
        (Regime::SweptBoxes, 1.0),
        (Regime::Auto, 8.0),
    ] {
        let start = gas(3000, VelocityLaw::Gaussian { temperature: t_ss }, 17);
        let (mut a, mut b) = (start.clone(), start);
        let (mut ea, mut eb) = (engine(regime), engine(regime));
        let mut stages = CpuStages::new(Some(1)).unwrap();
        let mut shifts = 0;
        for step in 0..40 {
            let kick = KickParams {
                seed: 5,
                step,
                amplitude: KickParams::amplitude_for(r, dt),
                noise: NoiseLaw::Matched,
            };
            stages.step(&mut a.vel, &a.id, Some(&kick), false).unwrap();
            ea.advance(&mut a, dt).unwrap();
            let (_, shift) = stages
                .step_folded(&mut b.vel, &b.id, Some(&kick), false)
                .unwrap();
            shifts += (shift != [0.0; 3]) as u32;
            eb.advance_shifted(&mut b, dt, shift).unwrap();
            let label = format!("{regime:?}, dt = {dt}, step {step}");
            assert_eq!(a.collisions, b.collisions, "{label}: collisions");
            assert_eq!(a.time.to_bits(), b.time.to_bits(), "{label}: time");
            assert!(by_id(&a) == by_id(&b), "{label}: states by id differ");
        }
        // The kicks leave a nonzero mean at every step: the fold is exercised, not skipped.
        assert_eq!(shifts, 40, "{regime:?}, dt = {dt}");
        assert!(a.collisions > 0, "{regime:?}, dt = {dt}: no collision");
    }
}
