use granular::engine::{Engine, EngineConfig};
use granular::init::*;
use std::time::Instant;
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(10000);
    let skin: f64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let cfg = InitConfig {
        n,
        density: 0.02,
        velocities: VelocityLaw::Gaussian { temperature: 1.0 },
        placement: Placement::Random,
        seed: 1,
    };
    let t0 = Instant::now();
    let mut s = initial_state(&cfg).unwrap();
    println!(
        "init {:.3}s T={}",
        t0.elapsed().as_secs_f64(),
        s.temperature()
    );
    let mut eng = Engine::new(EngineConfig {
        max_skin: skin,
        ..Default::default()
    });
    let e0 = s.kinetic_energy();
    let t0 = Instant::now();
    eng.advance(&mut s, 20.0).unwrap();
    let w = t0.elapsed().as_secs_f64();
    let rate = 2.0 * s.collisions as f64 / n as f64 / s.time;
    let th = granular::theory::omega_maxwell(0.02, s.temperature());
    println!(
        "coll {} tau {:.3} rate {:.5} theory {:.5} ratio {:.4} dE/E {:.2e} us/coll {:.3} minsep {:.12}",
        s.collisions,
        s.tau(),
        rate,
        th,
        rate / th,
        (s.kinetic_energy() - e0) / e0,
        w * 1e6 / s.collisions as f64,
        s.min_pair_distance()
    );
    println!("{:?}", eng.stats);
}
