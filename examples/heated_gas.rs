//! A heated gas driven from Rust without the CLI (README "The engine from Rust"):
//! `cargo run --release --example heated_gas`. The stages kick (Philox, uniform xi) and reset
//! the centre of mass, the engine advances the collisions; the moments are taken every 40 steps.

use granular::engine::{Engine, EngineConfig, Physics};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::stages::{CpuStages, KickParams, NoiseLaw, Stages};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (r, dt) = (0.001, 1.0);
    let mut s = initial_state(&InitConfig {
        n: 10_000,
        density: 0.02,
        velocities: VelocityLaw::Gaussian {
            temperature: 0.02837,
        },
        placement: Placement::Random,
        seed: 1,
    })?;
    let mut engine = Engine::new(EngineConfig {
        physics: Physics::new(0.8),
        ..EngineConfig::default()
    });
    let mut stages = CpuStages::new(Some(1))?;
    for step in 0..4000 {
        let kick = KickParams {
            seed: 1,
            step,
            amplitude: KickParams::amplitude_for(r, dt),
            noise: NoiseLaw::Uniform,
        };
        // Moments of the incoming velocities every 40 steps, then the kick and the COM reset.
        let m = stages.step(&mut s.vel, &s.id, Some(&kick), step % 40 == 0)?;
        engine.advance(&mut s, dt)?;
        if let Some(m) = m {
            println!(
                "t = {}: T = {}, a2 = {}",
                step as f64 * dt,
                m.temperature(),
                m.sonine().a2
            );
        }
    }
    println!("{} collisions", s.collisions);
    Ok(())
}
