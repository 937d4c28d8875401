//! The thermostat in the full loop: heating rate of the kicks through the engine, and CPU and
//! GPU stage backends giving statistically the same heated steady state.

mod common;

use granular::engine::{Engine, EngineConfig};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::stages::{CpuStages, KickParams, NoiseLaw, Stages};
use granular::theory::heating_rate;

/// An elastic gas started (nearly) at rest and kicked K times: dT/dt = (r/12)(1 - 1/N).
///
/// Statistics: the kick adds `A^2 xi^2 / 2` per component on average plus a cross term `v A xi`
/// of zero mean; from a cold start the cross terms make the final T of one run fluctuate by
/// ~0.82 / sqrt(N) relative, whatever K (the sum over kicks of 3N T_k A^2 / 12 against the
/// square of the mean gain). 32 runs of N = 10^4 give a standard error of 0.15%, so the 0.5%
/// bound is 3.4 standard errors; the test also checks the measured error agrees. The same for
/// the matched Gaussian law (variance 1/12, the same heating by construction).
#[test]
fn kicks_heat_an_elastic_gas_at_r_over_12() {
    heats_at_r_over_12(NoiseLaw::Uniform);
}

#[test]
fn matched_kicks_heat_an_elastic_gas_at_r_over_12() {
    heats_at_r_over_12(NoiseLaw::Matched);
}

fn heats_at_r_over_12(noise: NoiseLaw) {
    let (n, runs, kicks, r, dt) = (10_000, 32, 100, 100.0, 0.01);
    let mut stages = CpuStages::new(Some(1)).unwrap();
    let mut rates = Vec::new();
    let mut collisions = 0;
    for seed in 0..runs {
        let mut s = initial_state(&InitConfig {
            n,
            density: 0.02,
            velocities: VelocityLaw::Gaussian { temperature: 1e-12 },
            placement: Placement::Random,
            seed: 1000 + seed,
        })
        .unwrap();
        let t0 = s.temperature();
        let mut engine = Engine::new(EngineConfig::default());
        for step in 0..kicks {
            let kick = KickParams {
                seed: 77 + seed,
                step,
                amplitude: KickParams::amplitude_for(r, dt),
                noise,
            };
            stages.step(&mut s.vel, &s.id, Some(&kick), false).unwrap();
            engine.advance(&mut s, dt).unwrap();
        }
        collisions += s.collisions;
        rates.push((s.temperature() - t0) / (kicks as f64 * dt));
    }
    let mean = rates.iter().sum::<f64>() / runs as f64;
    let var = rates.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (runs - 1) as f64;
    let se = (var / runs as f64).sqrt();
    let theory = heating_rate(r, n, noise);
    let by_hand = (r / 12.0) * (1.0 - 1.0 / n as f64);
    assert!(
        (theory / by_hand - 1.0).abs() < 1e-15,
        "both laws heat at r / 12"
    );
    let rel = mean / theory - 1.0;
    eprintln!(
        "{noise:?}: dT/dt = {mean:.6} +- {se:.6}, theory {theory:.6} ({:+.3}%), {collisions} collisions",
        100.0 * rel
    );
    assert!(
        collisions > 10_000,
        "the engine must actually collide particles here"
    );
    assert!(
        se / theory < 0.0025,
        "standard error {se} larger than the design's 0.15%"
    );
    assert!(rel.abs() < 0.005, "heating rate off by {:.3}%", 100.0 * rel);
}

/// A short heated run (N = 1000, e = 0.9, started at T_ss, 4 seeds, tau = 150) on the CPU and
/// on the GPU stage backend (f64 where the adapter has it): T and a2 of three segments of the
/// window, and the slope of their difference, within 3.5 standard errors derived from the pooled
/// spread over seeds and segments (tests/common, tests/stress_gpu.rs for the statistics; the
/// earlier version used the spread of 2 seeds, one degree of freedom, and was fragile).
/// Skipped without a GPU adapter unless GRANULAR_REQUIRE_GPU=1.
#[test]
fn cpu_and_gpu_backends_give_the_same_heated_state() {
    common::compare_paths(
        &common::Case {
            n: 1000,
            seeds: 4,
            tau: 150.0,
            settle: 5.0,
            segments: 3,
            threads: 2,
            dt: None,
            regime: Some("sweep"),
        },
        "cpu",
        "gpu",
    );
}

/// The same comparison with kicks 20x finer (dt = 0.05, ~1/650 of a mean free time at
/// e = 0.9: the study's kind of step), where the synchronised engine runs its near-list regime:
/// the GPU stages (kick, COM reset, moments) against the CPU's, in the regime the study runs in.
#[test]
fn cpu_and_gpu_backends_give_the_same_heated_state_in_the_near_list_regime() {
    common::compare_paths(
        &common::Case {
            n: 1000,
            seeds: 4,
            tau: 50.0,
            settle: 5.0,
            segments: 3,
            threads: 2,
            dt: Some(0.05),
            regime: Some("near-list"),
        },
        "cpu",
        "gpu",
    );
}
