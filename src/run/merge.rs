//! Ensemble averages over seeds, the summary against kinetic theory: [`merge`], a pure function
//! from the tasks' [`TaskResult`]s to an [`EnsembleResult`], and `granular merge DIR`
//! ([`merge_dir`]), which reads a run directory's finished tasks back, merges them, writes the
//! ensemble's files and draws the figures. The all-in-one run merges through [`merge_dir`] too,
//! so a job array merged afterwards gives the very same files.
//!
//! The seeds of one e are averaged row by row. Where their `timeseries.csv` or `vdf_tau.csv`
//! have unequal numbers of rows (a task's file cut, edited or written by another build), the
//! ensemble is taken over the rows all seeds have and the merge says so, naming each seed's
//! length, on stderr, in `summary.md` and in the e's `warnings` in `summary.json`; the
//! steady-state averages come whole from each task's `run.json`. Histograms (`vdf.csv`) of
//! unequal bins have no common x and are refused.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::result::{
    EnsembleResult, EnsembleSample, EnsembleVdfPoint, EnsembleVdfTauPoint, TaskResult,
};
use super::task::{Sample, Steady};
use crate::formats::summary::{RunSummary, Summary, Theory};
use crate::scene::Scene;
use crate::statistics::over_seeds;
use crate::theory;

/// Least-squares slope of y on x.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// Merge the finished tasks of run directory `out` (read back as [`TaskResult`]s, then
/// [`merge`]), write the ensemble's files and draw the figures; returns the path of
/// `summary.json`. The merge's warnings also go to stderr.
pub fn merge_dir(out: &Path) -> Result<PathBuf> {
    let scene_path = out.join("scene.toml");
    let text = std::fs::read_to_string(&scene_path)
        .with_context(|| format!("{} is not a run directory (no scene.toml)", out.display()))?;
    let scene = Scene::from_toml(&text, &scene_path.display().to_string())?;
    let tasks = super::task_list(&scene);
    let missing: Vec<String> = tasks
        .iter()
        .enumerate()
        .filter(|(_, t)| {
            !out.join("tasks")
                .join(t.dir_name())
                .join("run.json")
                .exists()
        })
        .map(|(k, t)| format!("{k} ({})", t.dir_name()))
        .collect();
    if !missing.is_empty() {
        bail!(
            "cannot merge {}: {} of {} tasks are not finished: {}; run them with `granular run {} --task K`",
            out.display(),
            missing.len(),
            tasks.len(),
            missing.join(", "),
            out.display()
        );
    }
    let results: Vec<TaskResult> = tasks
        .iter()
        .map(|t| TaskResult::read(&out.join("tasks").join(t.dir_name()), *t))
        .collect::<Result<_>>()?;
    let ensemble =
        merge(&scene, &results).with_context(|| format!("cannot merge {}", out.display()))?;
    for w in ensemble.summary.runs.iter().flat_map(|r| &r.warnings) {
        eprintln!("warning: {}: {w}", out.display());
    }
    ensemble.write(out)?;
    #[cfg(feature = "plot")]
    crate::plot::plot_run_dir(out)
        .with_context(|| format!("drawing the figures of {}", out.display()))?;
    drop_relaxed_states(out);
    Ok(out.join("summary.json"))
}

/// Remove `relaxed/`, the seeds' shared relaxed states, once the run is merged: every task has
/// its `run.json`, so no task will start from them again (a finished run is resumed by nothing
/// and redone only with `--force`, which clears them). For big ensembles they are most of the
/// directory (one state per seed: 560 MB for 1000 seeds at N = 1e4). A failure to remove them
/// is a warning: the merged results are already written.
fn drop_relaxed_states(out: &Path) {
    let dir = out.join("relaxed");
    match std::fs::remove_dir_all(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => eprintln!(
            "warning: could not remove {} (the seeds' relaxed states, no longer needed): {e}",
            dir.display()
        ),
    }
}

/// The ensemble of a scene's finished tasks: per e (in `run.restitution`'s order), the seeds'
/// time series and f(x) averaged row by row, and the steady state against theory. A pure
/// function of its arguments: `results` in memory ([`super::memory`]) or read back from a run
/// directory ([`merge_dir`]) give the same bits. Every task of the scene must be there
/// (in any order; the seeds of an e are taken in the order given); seeds of unequal lengths
/// are reported (module text).
pub fn merge(scene: &Scene, results: &[TaskResult]) -> Result<EnsembleResult> {
    let mut timeseries = Vec::new();
    let mut vdf = Vec::new();
    let mut vdf_tau = Vec::new();
    let mut runs = Vec::new();
    for t in super::task_list(scene) {
        if !results.iter().any(|r| r.task == t) {
            bail!(
                "task {} (seed {} e {}) has no result",
                t.dir_name(),
                t.seed,
                t.e
            );
        }
    }
    for (e_index, &e) in scene.run.restitution.iter().enumerate() {
        let data: Vec<&TaskResult> = results
            .iter()
            .filter(|r| r.task.e_index == e_index)
            .collect();
        // Histograms of unequal bins have no common x: refused.
        let bins = equal_length(&data, |d| d.vdf.len()).map_err(|each| {
            anyhow::anyhow!(
                "e = {e}: the seeds' vdf.csv have unequal numbers of bins ({each}); {RERUN}"
            )
        })?;
        let mut warnings = Vec::new();
        let rows = common_rows(
            "timeseries.csv",
            e,
            &data,
            |d| d.samples.len(),
            &mut warnings,
        );
        let snaps = common_rows("vdf_tau.csv", e, &data, |d| d.vdf_tau.len(), &mut warnings);
        let seeds = data.len();
        for k in 0..rows {
            let col = |f: &dyn Fn(&Sample) -> f64| {
                over_seeds(
                    &data.iter().map(|d| f(&d.samples[k])).collect::<Vec<_>>(),
                    0.0,
                )
            };
            let (tau, _) = col(&|s| s.tau);
            let (temperature, temperature_err) = col(&|s| s.temperature);
            let mut a = [0.0; 4];
            let mut a_err = [0.0; 4];
            for j in 0..4 {
                (a[j], a_err[j]) = col(&|s| s.a[j]);
            }
            timeseries.push(EnsembleSample {
                e,
                tau,
                temperature,
                temperature_err,
                a,
                a_err,
                seeds,
            });
        }
        for b in 0..bins {
            let (f, f_err) = over_seeds(
                &data.iter().map(|d| d.vdf[b].f).collect::<Vec<_>>(),
                data[0].vdf[b].f_err,
            );
            vdf.push(EnsembleVdfPoint {
                e,
                x: data[0].vdf[b].x,
                f,
                f_err,
                maxwell: data[0].vdf[b].maxwell,
            });
        }
        for b in 0..snaps {
            let (f, f_err) = over_seeds(
                &data.iter().map(|d| d.vdf_tau[b].f).collect::<Vec<_>>(),
                data[0].vdf_tau[b].f_err,
            );
            let r = data[0].vdf_tau[b];
            vdf_tau.push(EnsembleVdfTauPoint {
                e,
                tau: r.tau,
                x: r.x,
                f,
                f_err,
            });
        }
        runs.push(RunSummary {
            warnings,
            ..summarise(scene, e, &data)
        });
    }
    Ok(EnsembleResult {
        timeseries,
        vdf,
        vdf_tau,
        summary: Summary {
            scene: scene.clone(),
            runs,
        },
    })
}

/// The number of rows every seed of `data` (the tasks of one e) has, by `len`; where the
/// seeds differ, each seed's length (`seed 1: 41, seed 2: 38`).
fn equal_length(data: &[&TaskResult], len: impl Fn(&TaskResult) -> usize) -> Result<usize, String> {
    let common = data.iter().map(|d| len(d)).min().unwrap_or(0);
    if data.iter().all(|d| len(d) == common) {
        return Ok(common);
    }
    let each: Vec<String> = data
        .iter()
        .map(|d| format!("seed {}: {}", d.task.seed, len(d)))
        .collect();
    Err(each.join(", "))
}

/// What rerunning a task whose file is short takes.
const RERUN: &str = "a task's file is short when it was cut, edited or written by another build: delete that task's directory, rerun it (`granular run DIR --task K`) and merge again";

/// The rows that every seed of `data` has in `file` (rows are averaged sample by sample
/// across seeds); where the seeds differ, a warning pushed to `warnings` naming each seed's
/// length: the ensemble is then taken over the rows all seeds have, the later rows of the
/// longer seeds left out (their steady-state averages, from `run.json`, stay whole).
fn common_rows(
    file: &str,
    e: f64,
    data: &[&TaskResult],
    len: fn(&TaskResult) -> usize,
    warnings: &mut Vec<String>,
) -> usize {
    equal_length(data, len).unwrap_or_else(|each| {
        let common = data.iter().map(|d| len(d)).min().unwrap_or(0);
        warnings.push(format!(
            "e = {e}: the seeds' {file} have unequal numbers of rows ({each}); the ensemble is taken over the first {common} rows, which every seed has, the longer seeds' later rows left out; {RERUN}"
        ));
        common
    })
}

/// Seeds below which a steady-state error comes from the tasks' own batch-means errors,
/// sqrt(sum err_i^2) / n, rather than from the spread over seeds: the spread of 2-4 numbers
/// has 1-3 degrees of freedom (two seeds that agree by chance printed "0.06800 ± 0.00000"),
/// while each task's error comes from the many batches of its window.
pub const FEW_SEEDS: usize = 5;

/// Mean over seeds and its standard error: the spread over seeds from [`FEW_SEEDS`] seeds on,
/// the combined batch-means errors `errs` below.
fn steady_over_seeds(values: &[f64], errs: &[f64]) -> (f64, f64) {
    let (mean, spread) = over_seeds(values, errs.first().copied().unwrap_or(f64::NAN));
    if values.len() >= FEW_SEEDS {
        return (mean, spread);
    }
    let n = values.len() as f64;
    (mean, errs.iter().map(|e| e * e).sum::<f64>().sqrt() / n)
}

fn summarise(scene: &Scene, e: f64, data: &[&TaskResult]) -> RunSummary {
    let heated = scene.heated();
    let pick = |f: &dyn Fn(&Steady) -> f64, ef: &dyn Fn(&Steady) -> f64| {
        steady_over_seeds(
            &data.iter().map(|d| f(&d.run.steady)).collect::<Vec<_>>(),
            &data.iter().map(|d| ef(&d.run.steady)).collect::<Vec<_>>(),
        )
    };
    let (t_ss, t_ss_err) = pick(&|s| s.temperature, &|s| s.temperature_err);
    let mut a = [0.0; 4];
    let mut a_err = [0.0; 4];
    for k in 0..4 {
        (a[k], a_err[k]) = pick(&|s| s.a[k], &|s| s.a_err[k]);
    }
    let (rate, _) = pick(&|s| s.collisions_per_particle_per_time, &|_| 0.0);
    let n = scene.system.n;
    let density = scene.system.density;
    let th = &scene.thermostat;
    let theory = if heated {
        let hierarchy = theory::white_noise_sonine(e);
        let a2_fs = theory::a2_white_noise_first_sonine(e);
        let (a2, a3) = (hierarchy[0], hierarchy[1]);
        let t =
            theory::steady_temperature(density, e, theory::heating_rate(th.r, n, th.noise), a2, a3);
        Theory {
            t_ss: Some(t),
            a: Some(hierarchy),
            a2_first_sonine: a2_fs,
            collisions_per_particle_per_time: Some(theory::collision_frequency(density, t, a2)),
            haff_slope: None,
        }
    } else {
        let hierarchy = theory::hcs_sonine(e);
        let (bp2, _) = theory::hcs_brilliantov_poschel(e);
        let (a2, a3) = (hierarchy[0], hierarchy[1]);
        Theory {
            t_ss: None,
            a: Some(hierarchy),
            a2_first_sonine: bp2,
            collisions_per_particle_per_time: None,
            haff_slope: Some(theory::haff_rate_per_collision(e, a2, a3)),
        }
    };
    let haff_slope = (!heated).then(|| {
        let slopes: Vec<f64> = data
            .iter()
            .map(|d| {
                let w: Vec<&Sample> = d.samples.iter().filter(|s| s.tau >= 2.0).collect();
                let x: Vec<f64> = w.iter().map(|s| s.tau).collect();
                let y: Vec<f64> = w.iter().map(|s| s.temperature.ln()).collect();
                slope(&x, &y)
            })
            .collect();
        slopes.iter().sum::<f64>() / slopes.len() as f64
    });
    RunSummary {
        method: scene.method,
        e,
        seeds: data.len(),
        t_ss: heated.then_some(t_ss),
        t_ss_err: heated.then_some(t_ss_err),
        a,
        a_err,
        collisions_per_particle_per_time: rate,
        haff_slope,
        theory,
        r: th.r,
        density,
        n,
        noise: th.noise,
        heated,
        warnings: Vec::new(),
    }
}

/// The bias of the a2 estimator for N velocities, -2/(3N) to first order in 1/N: the
/// expectation of a ratio of one snapshot's moments `<v^4>/<v^2>^2` (docs/physics.md,
/// "Sonine coefficients"; measured: DSMC's HCS at N = 1e4 reads a2 -9.7e-5 ± 2.6e-5 below
/// N = 1e5's, against -6.0e-5 expected, docs/dsmc.md).
pub fn a2_estimator_bias(n: usize) -> f64 {
    -2.0 / (3.0 * n as f64)
}

pub(super) fn summary_markdown(scene: &Scene, runs: &[RunSummary]) -> String {
    let mut s = format!(
        "# {}: N = {}, n = {}, {} seeds\n\n",
        scene.name, scene.system.n, scene.system.density, scene.seeds.count
    );
    if scene.method == crate::scene::Method::Dsmc {
        s += "Method: DSMC (the homogeneous Enskog-Boltzmann limit, time in Enskog units).\n\n";
    }
    let fmt = |x: f64, e: f64| format!("{x:.5} ± {e:.5}");
    if scene.heated() {
        s += &format!(
            "White-noise thermostat r = {}, dt = {}, steady state from tau = {}.\n\n",
            scene.thermostat.r, scene.thermostat.dt, scene.sampling.steady_from_tau
        );
        s += "| e | T_ss | theory | dev | a2 | a2 theory | a3 | a3 theory | a4 | a5 | coll/particle/time | theory |\n";
        s += "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
        for r in runs {
            let t = r.t_ss.unwrap_or(f64::NAN);
            let tt = r.theory.t_ss.unwrap_or(f64::NAN);
            let ta = r
                .theory
                .a
                .map(|a| (format!("{:.5}", a[0]), format!("{:.5}", a[1])));
            let (ta2, ta3) = ta.unwrap_or((
                format!("{:.5} (1st Sonine)", r.theory.a2_first_sonine),
                "-".into(),
            ));
            s += &format!(
                "| {} | {} | {:.5} | {:+.2}% | {} | {} | {} | {} | {} | {} | {:.5} | {:.5} |\n",
                r.e,
                fmt(t, r.t_ss_err.unwrap_or(f64::NAN)),
                tt,
                100.0 * (t / tt - 1.0),
                fmt(r.a[0], r.a_err[0]),
                ta2,
                fmt(r.a[1], r.a_err[1]),
                ta3,
                fmt(r.a[2], r.a_err[2]),
                fmt(r.a[3], r.a_err[3]),
                r.collisions_per_particle_per_time,
                r.theory
                    .collisions_per_particle_per_time
                    .unwrap_or(f64::NAN)
            );
        }
    } else {
        s += "Free cooling. Haff's law in collision units: d ln T / d tau = -(1 - e^2)/3 (1 + 3 a2/16 + a3/64)/(1 - a2/16).\n\n";
        s += "| e | d ln T / d tau | theory | a2 (window) | a2 HCS |\n|---|---|---|---|---|\n";
        for r in runs {
            s += &format!(
                "| {} | {:.5} | {:.5} | {} | {} |\n",
                r.e,
                r.haff_slope.unwrap_or(f64::NAN),
                r.theory.haff_slope.unwrap_or(f64::NAN),
                fmt(r.a[0], r.a_err[0]),
                r.theory.a.map_or("-".into(), |a| format!("{:.5}", a[0]))
            );
        }
    }
    // The a2 estimator's known bias where it is not small against a2's error.
    let bias = a2_estimator_bias(scene.system.n);
    if let Some(r) = runs.iter().find(|r| bias.abs() > 0.3 * r.a_err[0]) {
        s += &format!(
            "\nNote: at N = {}, a2 (a ratio of one snapshot's moments) is biased by about -2/(3N) = {bias:.1e}, {:.1} of its standard error at e = {}; it is included in the a2 above, not subtracted (a3..a5 have no such first-order term; docs/physics.md, \"Sonine coefficients\").\n",
            scene.system.n,
            bias.abs() / r.a_err[0],
            r.e
        );
    }
    for w in runs.iter().flat_map(|r| &r.warnings) {
        s += &format!("\nWarning: {w}.\n");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn few_seeds_combine_their_batch_means_errors() {
        // Two seeds that agree by chance: the spread says 0, their own errors say 0.01 / sqrt 2.
        let (m, e) = steady_over_seeds(&[1.0, 1.0], &[0.01, 0.01]);
        assert_eq!(m, 1.0);
        assert!((e - 0.01 / 2f64.sqrt()).abs() < 1e-15, "{e}");
        // One seed: its own error.
        assert_eq!(steady_over_seeds(&[2.0], &[0.3]), (2.0, 0.3));
        // From FEW_SEEDS on, the spread over seeds.
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        let (m, e) = steady_over_seeds(&v, &[1e-9; 5]);
        assert_eq!(m, 3.0);
        assert!((e - (2.5f64 / 5.0).sqrt()).abs() < 1e-15, "{e}");
    }

    /// summary.md names a2's estimator bias where it is at least 0.3 of a2's error, and only
    /// there.
    #[test]
    fn summary_notes_the_a2_estimator_bias_where_it_matters() {
        let sets: Vec<String> = [
            "method=dsmc",
            "system.n=300",
            "run.restitution=[0.9]",
            "relaxation.tau=1",
            "run.tau=4",
            "sampling.steady_from_tau=1",
            "sampling.vdf_at_tau=[]",
            "seeds.count=1",
            "execution.backend=\"cpu\"",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let scene = Scene::preset("quick")
            .unwrap()
            .with_overrides(&sets)
            .unwrap();
        let mut runs = crate::run::run_in_memory(&scene)
            .unwrap()
            .ensemble
            .summary
            .runs;
        let bias = a2_estimator_bias(300).abs();
        runs[0].a_err[0] = bias / 0.29;
        assert!(!summary_markdown(&scene, &runs).contains("Note: "));
        runs[0].a_err[0] = bias / 1.5;
        let md = summary_markdown(&scene, &runs);
        assert!(
            md.contains("Note: at N = 300, a2 (a ratio of one snapshot's moments) is biased by about -2/(3N) = -2.2e-3, 1.5 of its standard error at e = 0.9;"),
            "{md}"
        );
    }
}
