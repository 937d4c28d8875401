//! The engine driven with your own kick and your own observable, without the program's stages:
//! `cargo run --release --example custom_kick`.
//!
//! The kick here heats only the x components (an anisotropic thermostat, v_x += sqrt(r dt) g
//! with g standard normal, by Box-Muller from `rand`'s uniforms), and the observable is the anisotropy <v_x^2> / <v_z^2>,
//! which the collisions pull towards 1. The engine only needs the velocities changed between
//! calls of `advance`; it predicts every collision anew from them (no missed collision for any
//! step length).

use granular::engine::{Engine, EngineConfig, Physics};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (n, e, r, dt): (usize, f64, f64, f64) = (5_000, 0.9, 0.003, 0.5);
    let mut state = initial_state(&InitConfig {
        n,
        density: 0.02,
        velocities: VelocityLaw::Gaussian { temperature: 0.05 },
        placement: Placement::Random,
        seed: 7,
    })?;
    let mut engine = Engine::new(EngineConfig {
        physics: Physics::new(e),
        ..EngineConfig::default()
    });
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let amplitude = (r * dt).sqrt();
    let mut normal = move || {
        let (u, w): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * w).cos()
    };
    for step in 1..=2000 {
        // Our kick: x only, then our own centre-of-mass reset of v_x.
        for v in &mut state.vel {
            v[0] += amplitude * normal();
        }
        let mean_x = state.vel.iter().map(|v| v[0]).sum::<f64>() / n as f64;
        state.vel.iter_mut().for_each(|v| v[0] -= mean_x);
        engine.advance(&mut state, dt)?;
        // Our observable: the temperature anisotropy.
        if step % 250 == 0 {
            let mean_sq = |k: usize| state.vel.iter().map(|v| v[k] * v[k]).sum::<f64>() / n as f64;
            println!(
                "t = {:7.1}  tau = {:6.2}  <vx^2> / <vz^2> = {:.4}",
                state.time,
                state.tau(),
                mean_sq(0) / mean_sq(2)
            );
        }
    }
    Ok(())
}
