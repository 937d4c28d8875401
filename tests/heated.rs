//! The thermostat in the full loop: heating rate of the kicks through the engine, and CPU and
//! GPU stage backends giving statistically the same heated steady state.

mod common;

use std::sync::Arc;

use granular::engine::{Engine, EngineConfig};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::run::{Control, RunOptions, run_scene};
use granular::scene::Scene;
use granular::stages::{CpuStages, KickParams, NoiseLaw, Stages};
use granular::theory::heating_rate;

/// An elastic gas started (nearly) at rest and kicked K times: dT/dt = (r/12)(1 - 1/N).
///
/// Statistics: the kick adds `A^2 xi^2 / 2` per component on average plus a cross term `v A xi`
/// of zero mean; from a cold start the cross terms make the final T of one run fluctuate by
/// ~0.82 / sqrt(N) relative, whatever K (the sum over kicks of 3N T_k A^2 / 12 against the
/// square of the mean gain). 32 runs of N = 10^4 give a standard error of 0.15%, so the 0.5%
/// bound is 3.4 standard errors; the test also checks the measured error agrees.
#[test]
fn kicks_heat_an_elastic_gas_at_r_over_12() {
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
                noise: NoiseLaw::Uniform,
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
    let theory = heating_rate(r, n, false);
    let rel = mean / theory - 1.0;
    eprintln!(
        "dT/dt = {mean:.6} +- {se:.6}, theory {theory:.6} ({:+.3}%), {collisions} collisions",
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

/// A short heated run (N = 2000, e = 0.9, started near T_ss) on the CPU and on the GPU stage
/// backend: steady T and a2 agree within 3 combined standard errors (batch means over the
/// window, 2 seeds). Skipped without a GPU adapter unless GRANULAR_REQUIRE_GPU=1.
#[test]
fn cpu_and_gpu_backends_give_the_same_heated_state() {
    if !common::gpu_available() {
        return;
    }
    let base = Scene::preset("quick").unwrap();
    let run = |backend: &str| {
        let scene = base
            .with_overrides(&[
                format!("name=heated-{backend}"),
                "system.n=2000".into(),
                "initial.velocities=\"gaussian\"".into(),
                "initial.scale=0.0435".into(),
                "relaxation.tau=3".into(),
                "run.restitution=[0.9]".into(),
                "run.tau=150".into(),
                "sampling.steady_from_tau=30".into(),
                format!("execution.backend=\"{backend}\""),
                "execution.threads=2".into(),
            ])
            .unwrap();
        let dir =
            std::env::temp_dir().join(format!("granular-heated-{}-{backend}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        let opts = RunOptions {
            quiet: true,
            ..Default::default()
        };
        let summary = run_scene(&scene, &dir, &opts, Arc::new(Control::default()))
            .unwrap()
            .unwrap();
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        let r = &json["runs"][0];
        let f = |v: &serde_json::Value| v.as_f64().unwrap();
        (
            f(&r["T_ss"]),
            f(&r["T_ss_err"]),
            f(&r["a"][0]),
            f(&r["a_err"][0]),
        )
    };
    let (t_cpu, te_cpu, a_cpu, ae_cpu) = run("cpu");
    let (t_gpu, te_gpu, a_gpu, ae_gpu) = run("gpu");
    eprintln!(
        "cpu: T = {t_cpu} +- {te_cpu}, a2 = {a_cpu} +- {ae_cpu}; gpu: T = {t_gpu} +- {te_gpu}, a2 = {a_gpu} +- {ae_gpu}"
    );
    assert!(te_cpu > 0.0 && te_gpu > 0.0 && ae_cpu > 0.0 && ae_gpu > 0.0);
    assert!(
        (t_cpu - t_gpu).abs() < 3.0 * (te_cpu * te_cpu + te_gpu * te_gpu).sqrt(),
        "T differs"
    );
    assert!(
        (a_cpu - a_gpu).abs() < 3.0 * (ae_cpu * ae_cpu + ae_gpu * ae_gpu).sqrt(),
        "a2 differs"
    );
}
