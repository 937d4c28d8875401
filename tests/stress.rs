//! Numerical stress: geometry at the edges of the model, exact scale invariance, dense fluids,
//! inelastic collapse, extreme steps and tiny N. Each case asserts an invariant or an exact error.
//! Heavy cases are `#[ignore]`d; run them with `cargo test --release --test stress -- --ignored`.

mod common;

use granular::engine::{Engine, EngineConfig, EngineError, Physics};
use granular::geometry::{PeriodicBox, Vec3};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::reference::ReferenceEngine;
use granular::state::State;
use granular::theory::omega_maxwell;

fn state_of(length: f64, pos: Vec<Vec3>, vel: Vec<Vec3>) -> State {
    State::new(PeriodicBox::new(length), pos, vel)
}

/// A Maxwellian gas of temperature `t` (Philox seed `seed`).
fn gas(n: usize, density: f64, t: f64, placement: Placement, seed: u64) -> State {
    initial_state(&InitConfig {
        n,
        density,
        velocities: VelocityLaw::Gaussian { temperature: t },
        placement,
        seed,
    })
    .unwrap()
}

fn engine(e: f64) -> Engine {
    Engine::new(EngineConfig {
        physics: Physics::new(e),
        record_collisions: true,
        ..Default::default()
    })
}

fn momentum_norm(s: &State) -> f64 {
    let p = s.momentum();
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

/// Impact parameter just below and just above sigma: the first pair touches (with a normal
/// velocity ~1e-6 of the speed) and stays outside contact, the second passes untouched.
#[test]
fn grazing_pairs_touch_or_miss_exactly() {
    for (b, hits) in [(1.0 - 1e-12, 1), (1.0 + 1e-12, 0)] {
        let mut s = state_of(
            40.0,
            vec![[10.0, 10.0, 10.0], [20.0, 10.0 + b, 10.0]],
            vec![[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
        );
        let mut eng = engine(1.0);
        eng.advance(&mut s, 8.0).unwrap();
        assert_eq!(eng.log.len(), hits, "impact parameter 1 {:+e}", b - 1.0);
        let d = s.min_pair_distance();
        assert!(d >= 1.0 - 1e-12, "pair ended at distance {d}");
        assert!((s.kinetic_energy() - 1.0).abs() < 1e-15);
    }
}

/// A cubic lattice of pairs moving head on: every collision of a row happens at the same
/// instant. Energy, momentum and distances must survive the ties.
#[test]
fn exactly_simultaneous_collisions() {
    let (m, a) = (6usize, 4.0);
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    for x in 0..m {
        for y in 0..m {
            for z in 0..m {
                pos.push([a * x as f64 + 0.5, a * y as f64 + 0.5, a * z as f64 + 0.5]);
                vel.push([if x % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0]);
            }
        }
    }
    let mut s = state_of(a * m as f64, pos, vel);
    let e0 = s.kinetic_energy();
    let mut eng = engine(1.0);
    for _ in 0..50 {
        eng.advance(&mut s, 0.7).unwrap();
        assert!(s.min_pair_distance() > 1.0 - 1e-9);
    }
    assert!(eng.log.len() >= 1000, "{} collisions", eng.log.len());
    // Ties: most collisions share their time exactly with another.
    let same = eng
        .log
        .windows(2)
        .filter(|w| w[0].time == w[1].time)
        .count();
    assert!(same > eng.log.len() / 2, "only {same} simultaneous pairs");
    assert!((s.kinetic_energy() - e0).abs() / e0 < 1e-13);
    assert!(momentum_norm(&s) < 1e-12);
}

/// Particles on the faces, edges and corners of the box colliding through the boundary.
#[test]
fn collisions_across_faces_and_corners() {
    let l = 10.0;
    let eps = 1e-13;
    let pos = vec![
        [0.0, 0.0, 0.0],
        [l - 0.6, l - 0.6, l - 0.6],
        [l - eps, 5.0, 5.0],
        [1.5, 5.0, 5.0],
    ];
    let vel = vec![
        [-1.0, -1.0, -1.0],
        [1.0, 1.0, 1.0],
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
    ];
    let mut s = state_of(l, pos.clone(), vel.clone());
    let mut fast = engine(0.7);
    fast.advance(&mut s, 3.0).unwrap();
    let mut r = state_of(l, pos, vel);
    let mut reference = ReferenceEngine::new(0.7);
    reference.advance(&mut r, 3.0);
    assert!(fast.log.len() >= 2, "corner and face pairs must collide");
    assert_eq!(fast.log, reference.log);
    for p in &s.pos {
        assert!(
            p.iter().all(|&x| (0.0..l).contains(&x)),
            "position {p:?} not wrapped"
        );
    }
    assert!(s.min_pair_distance() > 1.0 - 1e-9);
}

/// Pairs started exactly at contact: approaching ones collide at once, receding ones never.
#[test]
fn pairs_started_at_contact() {
    let mut s = state_of(
        20.0,
        vec![[5.0, 5.0, 5.0], [6.0, 5.0, 5.0]],
        vec![[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
    );
    let mut eng = engine(1.0);
    eng.advance(&mut s, 1.0).unwrap();
    assert_eq!(eng.log.len(), 1);
    assert_eq!(eng.log[0].time, 0.0);
    let mut s = state_of(
        20.0,
        vec![[5.0, 5.0, 5.0], [6.0, 5.0, 5.0]],
        vec![[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
    );
    let mut eng = engine(1.0);
    eng.advance(&mut s, 1.0).unwrap();
    assert!(eng.log.is_empty());
}

/// Hard spheres have no time scale: velocities times 2^13 or 2^-13 (T0 ~ 1e8 and 1e-8) with
/// times divided by the same power of two give the same collision sequence, bit for bit, and
/// the same tau trajectory, because scaling by a power of two is exact in floating point.
#[test]
fn temperature_scale_invariance_is_exact() {
    let base = gas(1500, 0.05, 1.0, Placement::Random, 5);
    let run = |scale: f64| {
        let mut s = base.clone();
        s.scale_velocities(scale);
        let mut eng = engine(0.85);
        for _ in 0..40 {
            eng.advance(&mut s, 0.5 / scale).unwrap();
        }
        (eng.log, s)
    };
    let (log1, s1) = run(1.0);
    for scale in [8192.0, 1.0 / 8192.0] {
        let (log, s) = run(scale);
        assert!(log1.len() > 3000);
        assert_eq!(log.len(), log1.len(), "scale {scale}");
        for (a, b) in log.iter().zip(&log1) {
            assert_eq!(a.ids, b.ids);
            assert_eq!(a.time * scale, b.time);
        }
        assert_eq!(s.pos, s1.pos);
        assert!(
            (s.temperature() / (scale * scale) - s1.temperature()).abs()
                <= 1e-15 * s1.temperature()
        );
    }
}

/// Dense fluids from an FCC start: elastic energy and momentum conserved, no overlap; inelastic
/// energy books balance. Packing fractions 0.3 and 0.45.
#[test]
fn dense_fluids_from_a_lattice() {
    for phi in [0.3, 0.45] {
        for e in [1.0, 0.9] {
            let density = 6.0 * phi / std::f64::consts::PI;
            let mut s = initial_state(&InitConfig {
                n: 2048,
                density,
                velocities: VelocityLaw::Gaussian { temperature: 1.0 },
                placement: Placement::Lattice,
                seed: 3,
            })
            .unwrap();
            let e0 = s.kinetic_energy();
            let mut eng = engine(e);
            while s.tau() < 20.0 {
                eng.advance(&mut s, 0.05).unwrap();
                assert!(
                    s.min_pair_distance() > 1.0 - 1e-9,
                    "phi {phi} e {e}: overlap"
                );
            }
            let books = (e0 - s.kinetic_energy() - s.energy_dissipated).abs() / e0;
            assert!(books < 1e-11, "phi {phi} e {e}: books {books:e}");
            if e == 1.0 {
                assert!(s.energy_dissipated == 0.0);
            }
            assert!(momentum_norm(&s) / (s.len() as f64) < 1e-12);
        }
    }
}

/// Three collinear spheres with e = 0.02 < 7 - 4 sqrt(3): the middle one rattles between the
/// outer two ever faster (inelastic collapse: infinitely many collisions in finite time in exact
/// arithmetic). In floating point the gaps reach round-off, where the stable rule (approaching
/// overlapping pairs collide at once, receding ones never) ends the sequence with the three in
/// contact moving as one: a finite number of collisions, no overlap, momentum kept.
#[test]
fn three_body_collapse_ends_in_contact() {
    let mut s = state_of(
        60.0,
        vec![[10.0, 30.0, 30.0], [12.3, 30.0, 30.0], [14.0, 30.0, 30.0]],
        vec![[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
    );
    let mut eng = engine(0.02);
    eng.advance(&mut s, 10.0).unwrap();
    let xs: Vec<f64> = s.pos.iter().map(|p| p[0]).collect();
    eprintln!("{} collisions; x = {xs:?}", eng.log.len());
    assert!(
        eng.log.len() > 20,
        "no collapse sequence: {} collisions",
        eng.log.len()
    );
    assert!(s.min_pair_distance() > 1.0 - 1e-9);
    assert!(momentum_norm(&s) < 1e-14);
    let gaps = [xs[1] - xs[0], xs[2] - xs[1]];
    assert!(
        gaps.iter().all(|g| (g - 1.0).abs() < 1e-6),
        "not in contact: {gaps:?}"
    );
}

/// A dense gas (packing 0.31) at e = 0.1 collapses: more than 1000 collisions per particle in
/// one substep. The engine stops with its error, leaving a synchronised state without overlap.
#[test]
fn inelastic_collapse_is_detected() {
    let mut s = gas(1000, 0.6, 1.0, Placement::Lattice, 9);
    let mut eng = Engine::new(EngineConfig {
        physics: Physics::new(0.1),
        ..Default::default()
    });
    let err = common::drive_to_collapse(&mut s, 0.6, |s, h| eng.advance(s, h));
    assert!(
        matches!(err, EngineError::InelasticCollapse { n: 1000, .. }),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.starts_with("inelastic collapse at t = ") && text.ends_with(
            "(more than 1000 per particle); raise the restitution coefficient, lower the density, or enable a collapse guard"
        ),
        "{text}"
    );
    assert!(
        s.min_pair_distance() > 1.0 - 1e-6,
        "{}",
        s.min_pair_distance()
    );
}

/// Low e free cooling in a dense gas ends in a clear collapse error or finishes: never a hang.
#[test]
fn low_restitution_free_cooling_never_hangs() {
    for e in [0.1, 0.3, 0.5] {
        let mut s = gas(1000, 0.6, 1.0, Placement::Lattice, 9);
        let mut eng = Engine::new(EngineConfig {
            physics: Physics::new(e),
            ..Default::default()
        });
        let mut outcome = "finished";
        while s.tau() < 30.0 {
            let h = 0.2 / omega_maxwell(0.6, s.temperature());
            match eng.advance(&mut s, h) {
                Ok(()) => {}
                Err(EngineError::InelasticCollapse { .. }) => {
                    outcome = "collapse";
                    break;
                }
                Err(other) => panic!("e = {e}: unexpected {other}"),
            }
            if s.temperature() < 1e-6 {
                s.remove_mean_velocity();
                s.scale_velocities((1.0 / s.temperature()).sqrt());
            }
        }
        eprintln!("e = {e}: {outcome} at tau = {:.2}", s.tau());
        assert!(s.min_pair_distance() > 1.0 - 1e-6, "e = {e}: overlap");
    }
}

/// Steps of 1e-6 and 1e-4 of the mean free time against one step of 10 mean free times. The
/// step ends stream and wrap every position (different round-off from one long step), so the
/// sequences agree pair for pair with times equal to round-off grown by the chaos of ~1
/// collision per particle (1e-8), not bit for bit.
#[test]
fn extreme_steps_agree() {
    let base = gas(400, 0.05, 1.0, Placement::Random, 21);
    let free = 1.0 / omega_maxwell(0.05, 1.0);
    let run = |h: f64, steps: usize| {
        let mut s = base.clone();
        let mut eng = engine(0.9);
        for _ in 0..steps {
            eng.advance(&mut s, h).unwrap();
        }
        assert!(s.min_pair_distance() > 1.0 - 1e-9);
        eng.log
    };
    let long = run(10.0 * free, 1);
    assert!(long.len() > 1000);
    for (h, steps) in [(1e-6 * free, 20_000), (1e-4 * free, 20_000)] {
        let short = run(h, steps);
        let compare = short.len().min(200);
        assert!(!short.is_empty());
        for (k, (a, b)) in short.iter().zip(&long).take(compare).enumerate() {
            assert_eq!(a.ids, b.ids, "h = {h:e}: collision {k} differs");
            assert!(
                (a.time - b.time).abs() < 1e-8,
                "h = {h:e}: collision {k}: {} vs {}",
                a.time,
                b.time
            );
        }
    }
}

/// N = 1, 2, 3 in their boxes: nothing breaks, energy is conserved.
#[test]
fn tiny_particle_numbers() {
    for n in 1..=3usize {
        let mut s = initial_state(&InitConfig {
            n,
            density: 0.02,
            velocities: VelocityLaw::Gaussian { temperature: 1.0 },
            placement: Placement::Random,
            seed: 2,
        })
        .unwrap();
        let e0 = s.kinetic_energy();
        let mut eng = engine(1.0);
        for _ in 0..100 {
            eng.advance(&mut s, 3.0).unwrap();
        }
        if n > 1 {
            assert!(s.min_pair_distance() > 1.0 - 1e-9);
            assert!((s.kinetic_energy() - e0).abs() <= 1e-13 * e0.max(1e-300));
        }
        assert!(
            s.pos
                .iter()
                .flatten()
                .all(|x| (0.0..s.bbox.length).contains(x))
        );
    }
}

/// Heavy: N = 2e6 at n = 0.02, five kicked-like steps. Memory: state (52 bytes per particle),
/// the engine's records (64), scratch and the column grid come to ~230 bytes per particle
/// (465 MB peak measured);
/// the bound asserted is 1 GB for the whole test process (Linux: VmHWM).
#[test]
#[ignore]
fn two_million_particles() {
    let mut s = gas(2_000_000, 0.02, 0.03, Placement::Random, 1);
    let mut eng = engine(0.9);
    eng.config.record_collisions = false;
    let started = std::time::Instant::now();
    for _ in 0..5 {
        eng.advance(&mut s, 1.0).unwrap();
    }
    eprintln!(
        "N = 2e6: {} collisions in 5 steps, {:.2} s per step",
        s.collisions,
        started.elapsed().as_secs_f64() / 5.0
    );
    assert!(s.collisions > 10_000);
    assert!(s.min_pair_distance() > 1.0 - 1e-9);
    if let Ok(status) = std::fs::read_to_string("/proc/self/status") {
        let hwm_kb: u64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.trim().trim_end_matches(" kB").trim().parse().ok())
            .unwrap_or(0);
        eprintln!("peak resident memory {} MB", hwm_kb / 1024);
        assert!(
            hwm_kb < 1 << 20,
            "peak memory {hwm_kb} kB above the 1 GB bound"
        );
    }
}

/// Heavy: 1e8 elastic collisions (swept-box engine, the one unheated runs use); energy drift,
/// momentum and the closest pair reported.
#[test]
#[ignore]
fn hundred_million_elastic_collisions() {
    let mut s = gas(100_000, 0.02, 1.0, Placement::Random, 4);
    let e0 = s.kinetic_energy();
    let mut eng = granular::engine::SweptEngine::new(EngineConfig::default());
    let mut closest = f64::INFINITY;
    while s.collisions < 100_000_000 {
        eng.advance(&mut s, 50.0).unwrap();
        closest = closest.min(s.min_pair_distance());
    }
    let drift = (s.kinetic_energy() - e0).abs() / e0;
    let p = momentum_norm(&s) / s.len() as f64;
    eprintln!("1e8 collisions: energy drift {drift:e}, |P|/N {p:e}, closest pair {closest}");
    assert!(drift < 1e-10 && p < 1e-12 && closest > 1.0 - 1e-9);
}
