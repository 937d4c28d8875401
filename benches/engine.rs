//! Criterion benchmark of the event-driven core: one kicked step (e = 0.9, dt = 1/40 of the
//! mean free time, kick + COM reset + exact advance) and stretches of elastic collisions, at
//! N = 1e4 and 1e5 (set GRANULAR_BENCH_N to choose). `granular bench engine` gives the figures
//! per collision and per particle-step as JSON lines.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use granular::bench::{DENSITY, kick_uniform};
use granular::engine::{Engine, EngineConfig, SweptEngine};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::theory::omega_maxwell;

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
        // Kicked: T such that dt = 1 is 1/40 of the mean free time; r holds it steady.
        let dt = 1.0;
        let sqrt_t = 1.0 / (40.0 * dt * omega_maxwell(DENSITY, 1.0));
        let t = sqrt_t * sqrt_t;
        let r = 12.0 * (1.0 - 0.81) / 3.0 * omega_maxwell(DENSITY, t) * t;
        let mut s = gas(n, t);
        let mut eng = Engine::new(EngineConfig {
            restitution: 0.9,
            ..Default::default()
        });
        let mut step = 0;
        g.bench_with_input(BenchmarkId::new("kicked_step", n), &n, |b, _| {
            b.iter(|| {
                kick_uniform(&mut s, 1, step, (r * dt).sqrt());
                eng.advance(&mut s, dt).unwrap();
                step += 1;
            })
        });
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
