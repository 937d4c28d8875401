//! A scene run from code: the `quick` preset made smaller with overrides, run into a temporary
//! directory, and its summary read back: `cargo run --release --example scene_from_code`.

use std::sync::Arc;

use granular::formats::read_json;
use granular::formats::summary::Summary;
use granular::run::{Control, RunOptions, run_scene};
use granular::scene::Scene;

fn main() -> anyhow::Result<()> {
    let scene = Scene::preset("quick")?.with_overrides(&[
        "name=from-code".into(),
        "system.n=2000".into(),
        // Started at the steady temperature of e = 0.9, so the short run is the steady state.
        "initial.velocities=\"gaussian\"".into(),
        "initial.scale=0.0435".into(),
        "relaxation.tau=0".into(),
        "run.restitution=[0.9]".into(),
        "run.tau=40".into(),
        "sampling.steady_from_tau=10".into(),
        "sampling.vdf_at_tau=[]".into(),
        "seeds.count=1".into(),
        "execution.backend=\"cpu\"".into(),
    ])?;
    let out = std::env::temp_dir().join("granular-scene-from-code");
    let opts = RunOptions {
        force: true,
        quiet: true,
        ..Default::default()
    };
    let summary =
        run_scene(&scene, &out, &opts, Arc::new(Control::default()))?.expect("not interrupted");
    // summary.json read back through its one definition.
    let summary: Summary = read_json(&summary)?;
    let run = &summary.runs[0];
    let num = |x: Option<f64>| x.unwrap_or(f64::NAN);
    println!(
        "e = {}: T_ss = {} +- {} (energy balance {}), a2 = {}",
        run.e,
        num(run.t_ss),
        num(run.t_ss_err),
        num(run.theory.t_ss),
        run.a[0]
    );
    println!("outputs and figures in {}", out.display());
    Ok(())
}
