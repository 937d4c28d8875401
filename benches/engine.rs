//! Criterion benchmark of the event-driven core: one kicked step in the study's regime (e = 0.8
//! at the steady temperature of r = 0.001; the real CPU stages, then the exact advance; dt =
//! 0.04, the study's, and 1) and stretches of elastic collisions, at
//! N = 1e4 and 1e5 (set GRANULAR_BENCH_N to choose). `granular bench engine` gives the figures
//! per collision and per particle-step as JSON lines.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use granular::bench::{DENSITY, Thermostat};
use granular::engine::{Engine, EngineConfig, Physics, SweptEngine};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::theory::{heating_rate, omega_maxwell, steady_temperature, white_noise_sonine};

fn sizes() -> Vec<usize> {
    std::env::var("GRANULAR_BENCH_N")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![10_000, 100_000])
}

fn gas(n: usize, temperature: f64) -> granular::state::State {
    initial_state(&InitConfig {
        n,
        density: DENSITY,
        velocities: VelocityLaw::Gaussian { temperature },
        placement: Placement::Random,
        seed: 1,
    })
    .unwrap()
}

fn engine(c: &mut Criterion) {
    let mut g = c.benchmark_group("engine");
    g.sample_size(10);
    for n in sizes() {
        // Kicked: the study's gas at e = 0.8, T_ss of r = 0.001.
        let (e, r) = (0.8, 0.001);
        let a = white_noise_sonine(e);
        let t = steady_temperature(
            DENSITY,
            e,
            heating_rate(r, n, granular::stages::NoiseLaw::Uniform),
            a[0],
            a[1],
        );
        for dt in [0.04, 1.0] {
            let mut s = gas(n, t);
            let mut eng = Engine::new(EngineConfig {
                physics: Physics::new(e),
                ..Default::default()
            });
            let mut thermostat = Thermostat::new(1, (r * dt).sqrt());
            let mut step = 0;
            let id = BenchmarkId::new(format!("kicked_step_dt{dt}"), n);
            g.bench_with_input(id, &n, |b, _| {
                b.iter(|| {
                    let shift = thermostat.kick(&mut s, step);
                    eng.advance_shifted(&mut s, dt, shift).unwrap();
                    step += 1;
                })
            });
        }
        // Elastic: a stretch of 0.1 collisions per particle at T = 1 (synchronised engine),
        // and of 4 (the swept-box engine, as unheated runs call it).
        let mut s = gas(n, 1.0);
        let mut eng = Engine::new(EngineConfig::default());
        let h = 0.1 / omega_maxwell(DENSITY, 1.0);
        g.bench_with_input(
            BenchmarkId::new("elastic_0.1_collisions_per_particle", n),
            &n,
            |b, _| b.iter(|| eng.advance(&mut s, h).unwrap()),
        );
        let mut s = gas(n, 1.0);
        let mut eng = SweptEngine::new(EngineConfig::default());
        let h = 4.0 / omega_maxwell(DENSITY, 1.0);
        g.bench_with_input(
            BenchmarkId::new("elastic_swept_4_collisions_per_particle", n),
            &n,
            |b, _| b.iter(|| eng.advance(&mut s, h).unwrap()),
        );
    }
    g.finish();
}

criterion_group!(benches, engine);
criterion_main!(benches);
