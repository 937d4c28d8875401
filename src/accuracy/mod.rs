//! `granular bench accuracy`: run time against error as the kick interval dt varies.
//!
//! For each e and each number of kicks per mean free time K, the scene's gas is started as a
//! Maxwellian at the kinetic-theory T_ss (so no transient has to be waited out), run with
//! dt = 1 / (K omega(T_ss)) for `settle + window` collisions per particle, and the steady-state
//! T and a2, a3 are measured over the window with standard errors over seeds. The bias of each
//! point is reported against theory (physics.md) and against the smallest dt of the sweep (the
//! dt -> 0 reference), beside its wall time: the Pareto curve of error against cost.
//!
//! Two more axes: the particle number N (`ns`, at a fixed number of samples N x window x seeds
//! per point when `samples` is set, so that the error bars stay comparable) and the stage
//! backend (`backends`: the CPU f64 reference, the GPU in f64 and in f32). For every (backend,
//! N, e) with enough values of K, [`fit`] extrapolates T_ss and a2 to dt -> 0 and finds the
//! largest dt whose bias stays below the statistical error of the `study` scene (the measured
//! errors scaled to its N, window and seeds): `accuracy_fit.json`.
//!
//! Each point is a [`Scene`] made from the base scene's typed fields and run in memory
//! ([`crate::run::run_in_memory`]), its typed summary read directly: only the rows, the fits
//! and the figure are written. Beside each point's row of `accuracy.csv`, its seeds' own
//! steady-state averages go to `accuracy_seeds.csv` ([`AccuracySeedRow`]), for analyses
//! across seeds or seed sets without a rerun.

pub use crate::statistics::fit;

pub use crate::formats::bench::{
    AccuracyRow, AccuracySeedRow, read_accuracy_csv as read_csv, read_accuracy_seeds_csv,
};
use crate::formats::bench::{write_accuracy_csv, write_accuracy_seeds_csv};
pub use crate::statistics::accuracy::{BiasModel, GroupFit, LawFit, fit_groups};

use std::path::Path;
use std::time::Instant;

use crate::formats::files::write_atomic;
use crate::run::run_in_memory;
use crate::scene::{Scene, ThermostatKind, VelocityKind};
use crate::stages::Backend;
use crate::theory;
use anyhow::{Context, Result};

/// The sweep.
#[derive(Clone, Debug, Default)]
pub struct AccuracyOptions {
    /// Values of e (study extremes by default: 0.8 and 0.95).
    pub restitution: Vec<f64>,
    /// Kicks per mean free time K (dt = 1 / (K omega)), from fine to coarse.
    pub kicks_per_free_time: Vec<f64>,
    /// Collisions per particle discarded before the window (a2 relaxes within ~2).
    pub settle_tau: f64,
    /// Collisions per particle averaged over.
    pub window_tau: f64,
    /// Particle numbers (empty: the base scene's N).
    pub ns: Vec<usize>,
    /// Samples N x window x seeds per point: the seeds (at least 1) and then the window are
    /// set from it for each N. None: the base scene's seeds and `window_tau` for every N.
    pub samples: Option<f64>,
    /// Stage backends (empty: the base scene's).
    pub backends: Vec<Backend>,
}

impl AccuracyOptions {
    /// (seeds, window) for `n` particles, `seeds` being the base scene's.
    pub fn seeds_and_window(&self, n: usize, seeds: u64) -> (u64, f64) {
        match self.samples {
            None => (seeds, self.window_tau),
            Some(s) => {
                let per_seed = n as f64 * self.window_tau;
                let seeds = ((s / per_seed).round() as u64).max(1);
                (seeds, s / (n as f64 * seeds as f64))
            }
        }
    }
}

/// Run the sweep on `base` (N, density, r, noise, seeds and backend are taken from it) into
/// `out`; returns the rows and writes `out/accuracy.csv`, one row per point, and
/// `out/accuracy_seeds.csv`, one row per point and seed (rewritten after every point).
pub fn run(base: &Scene, opts: &AccuracyOptions, out: &Path) -> Result<Vec<AccuracyRow>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let study = Scene::preset("study")?;
    let study_shape = (
        study.system.n,
        study.run.tau - study.sampling.steady_from_tau,
        study.seeds.count,
    );
    let backends = if opts.backends.is_empty() {
        vec![base.execution.backend]
    } else {
        opts.backends.clone()
    };
    let ns = if opts.ns.is_empty() {
        vec![base.system.n]
    } else {
        opts.ns.clone()
    };
    let mut ks = opts.kicks_per_free_time.clone();
    ks.sort_by(|a, b| b.total_cmp(a));
    let mut rows = Vec::new();
    let mut seed_rows = Vec::new();
    let total = backends.len() * ns.len() * opts.restitution.len() * ks.len();
    let started = Instant::now();
    for &backend in &backends {
        for &n in &ns {
            for &e in &opts.restitution {
                let mut fine: Option<(f64, f64)> = None;
                for &k in &ks {
                    let point = Point { backend, n, e, k };
                    let (row, seeds) = run_point(base, opts, &point, study_shape, &mut fine)?;
                    rows.push(row);
                    seed_rows.extend(seeds);
                    write_accuracy_csv(&out.join("accuracy.csv"), &rows)?;
                    write_accuracy_seeds_csv(&out.join("accuracy_seeds.csv"), &seed_rows)?;
                    eprintln!("{}", progress_line(rows.len(), total, started.elapsed()));
                }
            }
        }
    }
    #[cfg(feature = "plot")]
    crate::plot::plot_accuracy(out, &rows)?;
    write_fits(out, &rows)?;
    Ok(rows)
}

/// Fit every group of `rows` and write `out/accuracy_fit.json` (also done by `granular plot`).
pub fn write_fits(out: &Path, rows: &[AccuracyRow]) -> Result<Vec<GroupFit>> {
    let fits = fit_groups(rows);
    // In the fields' order, as always (not json_text's sorted keys).
    write_atomic(
        &out.join("accuracy_fit.json"),
        serde_json::to_string_pretty(&fits)?.as_bytes(),
    )?;
    Ok(fits)
}

/// One point of the sweep.
struct Point {
    backend: Backend,
    n: usize,
    e: f64,
    k: f64,
}

fn backend_name(b: Backend) -> &'static str {
    match b {
        Backend::Cpu => "cpu",
        Backend::Gpu => "gpu",
        Backend::GpuF32 => "gpu-f32",
        Backend::Auto => "auto",
    }
}

fn run_point(
    base: &Scene,
    opts: &AccuracyOptions,
    pt: &Point,
    study_shape: (usize, f64, u64),
    fine: &mut Option<(f64, f64)>,
) -> Result<(AccuracyRow, Vec<AccuracySeedRow>)> {
    let Point { backend, n, e, k } = *pt;
    let density = base.system.density;
    let th = &base.thermostat;
    let [a2_th, a3_th, _, _] = theory::white_noise_sonine(e);
    let t_th = theory::steady_temperature(
        density,
        e,
        theory::heating_rate(th.r, n, th.noise),
        a2_th,
        a3_th,
    );
    let omega = theory::collision_frequency(density, t_th, a2_th);
    let dt = 1.0 / (k * omega);
    let (seeds, window) = opts.seeds_and_window(n, base.seeds.count);
    let total = opts.settle_tau + window;
    let mut scene = base.clone();
    scene.name = format!("accuracy-e{e}-k{k}");
    scene.system.n = n;
    scene.seeds.count = seeds;
    scene.execution.backend = backend;
    scene.initial.velocities = VelocityKind::Gaussian;
    scene.initial.scale = t_th;
    scene.relaxation.tau = 0.0;
    scene.run.restitution = vec![e];
    scene.run.tau = total;
    scene.thermostat.kind = ThermostatKind::WhiteNoise;
    scene.thermostat.dt = dt;
    scene.sampling.steady_from_tau = opts.settle_tau;
    scene.sampling.interval_tau = 1.0;
    scene.sampling.vdf_at_tau = Vec::new();
    scene.validate()?;
    let started = Instant::now();
    let run = run_in_memory(&scene)?;
    let wall = started.elapsed().as_secs_f64();
    let r = run
        .ensemble
        .summary
        .runs
        .first()
        .context("accuracy run: the summary has no entry")?;
    let (t, a2) = (r.t_ss.unwrap_or(f64::NAN), r.a[0]);
    let (t_ref, a2_ref) = *fine.get_or_insert((t, a2));
    let scale = |err: f64| fit::scale_error(err, n, window, seeds, study_shape);
    let (t_err, a2_err, a3_err) = (r.t_ss_err.unwrap_or(f64::NAN), r.a_err[0], r.a_err[1]);
    let label = match backend {
        // What auto chose, from a task's record ("cpu (f64 ...)" or the adapter's name).
        Backend::Auto => {
            let task = run.tasks.first().context("accuracy run: no task")?;
            let first = task.run.backend.split_whitespace().next().unwrap_or("?");
            format!("auto={first}")
        }
        b => backend_name(b).into(),
    };
    let row = AccuracyRow {
        backend: label,
        e,
        kicks_per_free_time: k,
        dt,
        n,
        seeds,
        window,
        noise: th.noise.name().into(),
        t_ss: t,
        t_ss_err: t_err,
        t_theory: t_th,
        a2,
        a2_err,
        a3: r.a[1],
        a3_err,
        a2_theory: a2_th,
        a3_theory: a3_th,
        t_bias_vs_fine: t / t_ref - 1.0,
        a2_bias_vs_fine: a2 - a2_ref,
        t_rel_err_at_study: scale(t_err / t),
        a2_err_at_study: scale(a2_err),
        a3_err_at_study: scale(a3_err),
        wall_s: wall,
        us_per_particle_tau: 1e6 * wall / (n as f64 * total * seeds as f64),
    };
    eprintln!(
        "{} N = {n} e = {e}, K = {k}: dt = {dt:.4}, {seeds} seeds x {window:.0}, T_ss = {t:.6} +- {t_err:.6} ({:+.3}% vs theory), a2 = {a2:.5} +- {a2_err:.5}, a3 = {:.5} +- {a3_err:.5}, {wall:.1} s",
        row.backend,
        100.0 * (t / t_th - 1.0),
        row.a3,
    );
    let seed_rows = run
        .tasks
        .iter()
        .map(|t| {
            let s = &t.run.steady;
            AccuracySeedRow {
                backend: row.backend.clone(),
                e,
                kicks_per_free_time: k,
                dt,
                n,
                window,
                noise: row.noise.clone(),
                seed: t.task.seed,
                t_ss: s.temperature,
                t_ss_err: s.temperature_err,
                a2: s.a[0],
                a2_err: s.a_err[0],
                a3: s.a[1],
                a3_err: s.a_err[1],
                a4: s.a[2],
                a4_err: s.a_err[2],
                a5: s.a[3],
                a5_err: s.a_err[3],
                samples: s.samples,
                collision_rate: s.collisions_per_particle_per_time,
            }
        })
        .collect();
    Ok((row, seed_rows))
}

/// "point 3 of 10 after 2.5 min, eta 5.8 min": the elapsed time over the points done, scaled
/// to the points left (points differ in cost, so the estimate firms up as the sweep goes).
pub(crate) fn progress_line(done: usize, total: usize, elapsed: std::time::Duration) -> String {
    let el = elapsed.as_secs_f64();
    let eta = el / done.max(1) as f64 * (total - done.min(total)) as f64;
    let fmt = |s: f64| {
        if s < 120.0 {
            format!("{s:.0} s")
        } else {
            format!("{:.1} min", s / 60.0)
        }
    };
    format!(
        "point {done} of {total} after {}, eta {}",
        fmt(el),
        fmt(eta)
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn progress_line_scales_the_elapsed_time_to_the_points_left() {
        let l = super::progress_line(2, 10, std::time::Duration::from_secs(60));
        assert_eq!(l, "point 2 of 10 after 60 s, eta 4.0 min");
        let l = super::progress_line(10, 10, std::time::Duration::from_secs(600));
        assert_eq!(l, "point 10 of 10 after 10.0 min, eta 0 s");
    }
}
