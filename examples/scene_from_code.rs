//! A scene run from code, in memory: the `quick` preset made smaller through its typed fields,
//! each task watched by an observer of our own (the fraction of particles faster than 3
//! thermal speeds, at every sample of the steady window), and the typed ensemble read back.
//! No file is written: `cargo run --release --example scene_from_code`.

use anyhow::Result;
use granular::run::{Observer, Sample, TaskDriver, run_in_memory_with};
use granular::scene::{Scene, VelocityKind};

/// The fraction of particles with |v| > 3 sqrt(T), averaged over the steady window's samples.
#[derive(Default)]
struct FastTail {
    sum: f64,
    samples: usize,
}

impl Observer for FastTail {
    fn on_sample(&mut self, sample: &Sample, task: &TaskDriver) -> Result<()> {
        if sample.tau < task.scene().sampling.steady_from_tau {
            return Ok(());
        }
        let state = task.state();
        // Simulated velocities and the simulated temperature (free cooling would rescale).
        let cut = 9.0 * state.temperature();
        let fast = state
            .vel
            .iter()
            .filter(|v| v.iter().map(|x| x * x).sum::<f64>() > cut);
        self.sum += fast.count() as f64 / state.len() as f64;
        self.samples += 1;
        Ok(())
    }
}

fn main() -> Result<()> {
    let mut scene = Scene::preset("quick")?;
    scene.name = "from-code".into();
    scene.system.n = 2000;
    // Started at the steady temperature of e = 0.9, so the short run is the steady state.
    scene.initial.velocities = VelocityKind::Gaussian;
    scene.initial.scale = 0.0435;
    scene.relaxation.tau = 0.0;
    scene.run.restitution = vec![0.9];
    scene.run.tau = 40.0;
    scene.sampling.steady_from_tau = 10.0;
    scene.sampling.vdf_at_tau = Vec::new();
    scene.seeds.count = 2;
    scene.execution.backend = granular::stages::Backend::Cpu;
    let run = run_in_memory_with(&scene, |_| FastTail::default())?;
    for (task, tail) in run.tasks.iter().zip(&run.observers) {
        println!(
            "seed {}: {} samples, T_ss = {:.5}, fraction above 3 thermal speeds {:.5} \
             (Maxwellian 0.02929)",
            task.task.seed,
            task.samples.len(),
            task.run.steady.temperature,
            tail.sum / tail.samples.max(1) as f64,
        );
    }
    let r = &run.ensemble.summary.runs[0];
    let num = |x: Option<f64>| x.unwrap_or(f64::NAN);
    println!(
        "e = {}: T_ss = {:.5} +- {:.5} (energy balance {:.5}), a2 = {:.5} +- {:.5}",
        r.e,
        num(r.t_ss),
        num(r.t_ss_err),
        num(r.theory.t_ss),
        r.a[0],
        r.a_err[0]
    );
    Ok(())
}
