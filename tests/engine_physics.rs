//! The engine against exact invariants and kinetic theory (physics.md).

use granular::engine::{Engine, EngineConfig, Physics};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::state::State;
use granular::theory::{haff_rate_per_collision, hcs_sonine, omega_maxwell};

fn gas(n: usize, density: f64, velocities: VelocityLaw, seed: u64) -> State {
    initial_state(&InitConfig {
        n,
        density,
        velocities,
        placement: Placement::Random,
        seed,
    })
    .unwrap()
}

/// a2 = (3/5) <v^4> / <v^2>^2 - 1 and its standard error by the delta method from the sample
/// itself: a2 is a smooth function of the two means, so its variance is grad^T Cov grad / N.
fn a2_with_error(state: &State) -> (f64, f64) {
    let n = state.len() as f64;
    let v2: Vec<f64> = state
        .vel
        .iter()
        .map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        .collect();
    let m2 = v2.iter().sum::<f64>() / n;
    let m4 = v2.iter().map(|x| x * x).sum::<f64>() / n;
    let a2 = 0.6 * m4 / (m2 * m2) - 1.0;
    // d a2 / d m4 = 0.6 / m2^2, d a2 / d m2 = -1.2 m4 / m2^3.
    let f: Vec<f64> = v2
        .iter()
        .map(|&x| 0.6 * x * x / (m2 * m2) - 1.2 * m4 / (m2 * m2 * m2) * x)
        .collect();
    let fm = f.iter().sum::<f64>() / n;
    let var = f.iter().map(|x| (x - fm) * (x - fm)).sum::<f64>() / (n - 1.0);
    (a2, (var / n).sqrt())
}

/// Inelastic gas with periodic rescaling (and the COM reset before each, physics.md pitfall):
/// momentum relative to the thermal scale stays at round-off; the energy books balance.
#[test]
fn inelastic_momentum_and_energy_books() {
    let mut s = gas(2000, 0.02, VelocityLaw::Gaussian { temperature: 1.0 }, 12);
    let mut eng = Engine::new(EngineConfig {
        physics: Physics::new(0.8),
        ..Default::default()
    });
    let mut worst_gap = f64::INFINITY;
    while s.collisions < 200_000 {
        let e_before = s.kinetic_energy();
        s.energy_dissipated = 0.0;
        let h = 0.5 / omega_maxwell(0.02, s.temperature());
        eng.advance(&mut s, h).unwrap();
        let books = (e_before - s.kinetic_energy() - s.energy_dissipated).abs() / e_before;
        assert!(books < 1e-12, "energy books off by {books:e}");
        worst_gap = worst_gap.min(s.min_pair_distance());
        let p = s.momentum();
        let v_rms = (2.0 * s.kinetic_energy() / s.len() as f64).sqrt();
        let pn = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() / (s.len() as f64 * v_rms);
        assert!(pn < 1e-12, "relative momentum {pn:e}");
        if s.temperature() < 1e-3 {
            s.remove_mean_velocity();
            s.scale_velocities((1.0 / s.temperature()).sqrt());
        }
    }
    assert!(worst_gap > 1.0 - 1e-9, "closest pair {worst_gap}");
}

/// From uniform velocity components (a2 = -0.24) an elastic gas is Maxwellian by tau = 20:
/// a2 within 3 standard errors (delta method, from the sample) of zero.
#[test]
fn relaxation_from_uniform_velocities_reaches_maxwell() {
    let mut s = gas(20_000, 0.02, VelocityLaw::Uniform { half_width: 1.0 }, 14);
    let (a2_start, _) = a2_with_error(&s);
    assert!(
        (a2_start + 0.24).abs() < 0.02,
        "uniform start a2 = {a2_start}"
    );
    let mut eng = Engine::new(EngineConfig::default());
    while s.tau() < 20.0 {
        eng.advance(&mut s, 5.0).unwrap();
    }
    let (a2, se) = a2_with_error(&s);
    assert!(
        a2.abs() < 3.0 * se,
        "a2 = {a2} +- {se} at tau = {}",
        s.tau()
    );
}

/// Free cooling at e = 0.9 in a box of L ~ 30 (below the shear-instability size): ln T(tau)
/// against Haff's law in collision units with the HCS a2, a3 of physics.md, at tau = 5..20.
///
/// Statistics: each collision removes a random share of the energy; summed over C = N tau / 2
/// collisions of one run, Var(ln T) ~ 2 tau (1 - e^2)^2 / (9 N) (the loss per collision has a
/// coefficient of variation ~1), i.e. 0.63% at tau = 20 for N = 4000; the mean of 6 seeds has
/// 0.26%, so the 1% bound is ~4 standard errors.
#[test]
fn free_cooling_follows_haff_in_collision_units() {
    let e = 0.9;
    let [a2, a3, _, _] = hcs_sonine(e);
    let slope = haff_rate_per_collision(e, a2, a3);
    let checkpoints = [5.0, 10.0, 15.0, 20.0];
    let seeds = 6;
    let mut sum_ln = [0.0; 4];
    for seed in 0..seeds {
        let mut s = gas(
            4000,
            0.15,
            VelocityLaw::Gaussian { temperature: 1.0 },
            100 + seed,
        );
        assert!(s.bbox.length < 31.0);
        let t0 = s.temperature();
        let mut eng = Engine::new(EngineConfig {
            physics: Physics::new(e),
            ..Default::default()
        });
        let mut next = 0;
        let (mut tau_prev, mut ln_prev) = (0.0, 0.0);
        while next < checkpoints.len() {
            let h = 0.05 / omega_maxwell(0.15, s.temperature());
            eng.advance(&mut s, h).unwrap();
            let (tau, ln_t) = (s.tau(), (s.temperature() / t0).ln());
            while next < checkpoints.len() && tau >= checkpoints[next] {
                let w = (checkpoints[next] - tau_prev) / (tau - tau_prev);
                sum_ln[next] += ln_prev + w * (ln_t - ln_prev);
                next += 1;
            }
            (tau_prev, ln_prev) = (tau, ln_t);
        }
    }
    for (k, &tau) in checkpoints.iter().enumerate() {
        let measured = sum_ln[k] / seeds as f64;
        let theory = slope * tau;
        let rel = (measured - theory).exp() - 1.0;
        assert!(
            rel.abs() < 0.01,
            "tau = {tau}: T/T0 = {:.5} vs Haff {:.5} ({:+.2}%)",
            measured.exp(),
            theory.exp(),
            100.0 * rel
        );
    }
}
