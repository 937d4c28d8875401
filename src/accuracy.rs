//! `granular bench accuracy`: run time against error as the kick interval dt varies.
//!
//! For each e and each number of kicks per mean free time K, the scene's gas is started as a
//! Maxwellian at the kinetic-theory T_ss (so no transient has to be waited out), run with
//! dt = 1 / (K omega(T_ss)) for `settle + window` collisions per particle, and the steady-state
//! T and a2, a3 are measured over the window with standard errors over seeds. The bias of each
//! point is reported against theory (physics.md) and against the smallest dt of the sweep (the
//! dt -> 0 reference), beside its wall time: the Pareto curve of error against cost.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::run::files::write_atomic;
use crate::run::{Control, RunOptions, run_scene};
use crate::scene::Scene;
use crate::theory;

/// The sweep.
#[derive(Clone, Debug)]
pub struct AccuracyOptions {
    /// Values of e (study extremes by default: 0.8 and 0.95).
    pub restitution: Vec<f64>,
    /// Kicks per mean free time K (dt = 1 / (K omega)), from fine to coarse.
    pub kicks_per_free_time: Vec<f64>,
    /// Collisions per particle discarded before the window (a2 relaxes within ~2).
    pub settle_tau: f64,
    /// Collisions per particle averaged over.
    pub window_tau: f64,
}

/// One point of the sweep.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AccuracyRow {
    pub e: f64,
    pub kicks_per_free_time: f64,
    pub dt: f64,
    pub n: usize,
    pub seeds: u64,
    #[serde(rename = "T_ss")]
    pub t_ss: f64,
    #[serde(rename = "T_ss_err")]
    pub t_ss_err: f64,
    #[serde(rename = "T_theory")]
    pub t_theory: f64,
    pub a2: f64,
    pub a2_err: f64,
    pub a3: f64,
    pub a3_err: f64,
    pub a2_theory: f64,
    pub a3_theory: f64,
    /// T_ss / T_ss(smallest dt) - 1.
    pub t_bias_vs_fine: f64,
    /// a2 - a2(smallest dt).
    pub a2_bias_vs_fine: f64,
    pub wall_s: f64,
}

/// Run the sweep on `base` (N, density, r, noise, seeds and backend are taken from it) into
/// `out`; returns the rows and writes `out/accuracy.csv`.
pub fn run(base: &Scene, opts: &AccuracyOptions, out: &Path) -> Result<Vec<AccuracyRow>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let n = base.system.n;
    let density = base.system.density;
    let th = &base.thermostat;
    let gaussian = th.noise == crate::stages::NoiseLaw::Gaussian;
    let mut rows = Vec::new();
    for &e in &opts.restitution {
        let (a2_th, a3_th) = theory::white_noise_sonine(e)
            .map_or((theory::a2_white_noise_first_sonine(e), 0.0), |a| {
                (a[0], a[1])
            });
        let t_th = theory::steady_temperature(
            density,
            e,
            theory::heating_rate(th.r, n, gaussian),
            a2_th,
            a3_th,
        );
        let omega = theory::collision_frequency(density, t_th, a2_th);
        let mut fine: Option<(f64, f64)> = None;
        let mut ks = opts.kicks_per_free_time.clone();
        ks.sort_by(|a, b| b.total_cmp(a));
        for &k in &ks {
            let dt = 1.0 / (k * omega);
            let total = opts.settle_tau + opts.window_tau;
            let scene = base.with_overrides(&[
                format!("name=accuracy-e{e}-k{k}"),
                "initial.velocities=\"gaussian\"".into(),
                format!("initial.scale={t_th}"),
                "relaxation.tau=0".into(),
                format!("run.restitution=[{e}]"),
                format!("run.tau={total}"),
                "thermostat.kind=\"white-noise\"".into(),
                format!("thermostat.dt={dt}"),
                format!("sampling.steady_from_tau={}", opts.settle_tau),
                "sampling.interval_tau=1.0".into(),
                "sampling.vdf_at_tau=[]".into(),
            ])?;
            let dir: PathBuf = out.join(format!("e{e:.3}_k{k}"));
            let started = Instant::now();
            let opts_run = RunOptions {
                force: true,
                task: None,
                quiet: true,
            };
            let summary = run_scene(&scene, &dir, &opts_run, Arc::new(Control::default()))?
                .context("accuracy run interrupted")?;
            let wall = started.elapsed().as_secs_f64();
            let json: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&summary)?)?;
            let r = &json["runs"][0];
            let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
            let (t, a2) = (f(&r["T_ss"]), f(&r["a"][0]));
            let (t_ref, a2_ref) = *fine.get_or_insert((t, a2));
            let row = AccuracyRow {
                e,
                kicks_per_free_time: k,
                dt,
                n,
                seeds: scene.seeds.count,
                t_ss: t,
                t_ss_err: f(&r["T_ss_err"]),
                t_theory: t_th,
                a2,
                a2_err: f(&r["a_err"][0]),
                a3: f(&r["a"][1]),
                a3_err: f(&r["a_err"][1]),
                a2_theory: a2_th,
                a3_theory: a3_th,
                t_bias_vs_fine: t / t_ref - 1.0,
                a2_bias_vs_fine: a2 - a2_ref,
                wall_s: wall,
            };
            eprintln!(
                "e = {e}, K = {k}: dt = {dt:.4}, T_ss = {t:.6} ({:+.3}% vs theory), a2 = {a2:.5} +- {:.5}, {wall:.1} s",
                100.0 * (t / t_th - 1.0),
                row.a2_err
            );
            rows.push(row);
        }
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in &rows {
        w.serialize(r)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    write_atomic(&out.join("accuracy.csv"), &bytes)?;
    crate::plot::plot_accuracy(out, &rows)?;
    Ok(rows)
}

/// The rows of an `accuracy.csv` written by [`run`].
pub fn read_csv(path: &Path) -> Result<Vec<AccuracyRow>> {
    let mut rdr =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    rdr.deserialize()
        .enumerate()
        .map(|(k, r)| r.with_context(|| format!("{} line {}", path.display(), k + 2)))
        .collect()
}
