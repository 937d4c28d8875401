//! `granular bench density`: the finite-density correction to T_ss and the Sonine coefficients,
//! MD at a list of densities against the DSMC (the Boltzmann limit, n -> 0) and the hierarchy.
//!
//! Kinetic theory's a_k do not depend on density (physics.md, "What kinetic theory leaves
//! out"); MD's do, through the velocity correlations of a finite density. For each e, MD runs
//! at every density of [`DensityOptions::densities`] with N chosen so that the box holds
//! [`DensityOptions::mean_free_paths`] Enskog mean free paths (within [`DensityOptions::min_n`]
//! and [`DensityOptions::max_n`]), and the DSMC runs once (its a_k have no n dependence; its time
//! unit carries chi(n), so its T_ss / T_enskog is the same at every n). As in `bench accuracy`,
//! every gas starts as a Maxwellian at the Enskog T_ss (no transient to wait out), is kicked K
//! times per mean free time, settles, and is averaged over a window and over seeds.
//! `density.csv` holds the points ([`DensityRow`]), `density_fit.json` the n -> 0 fits against
//! DSMC and hierarchy ([`fit::fit_series`]), and the figure `density` draws them. Each point
//! is a [`Scene`] made from the base scene's typed fields ([`DensityPoint::scene`]) and run in
//! memory ([`crate::run::run_in_memory`]); nothing else is written.

pub use crate::statistics::density as fit;
mod options;

pub use crate::formats::density::{DensityFit, DensityRow, read_density_csv as read_csv};
pub use options::{DensityOptions, DensityPoint, mean_free_path, n_for_mean_free_paths};

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};

use crate::formats::density::write_density_csv;
use crate::formats::files::write_atomic;
use crate::noise::NoiseLaw;
use crate::run::run_in_memory;
use crate::scene::{Method, Scene};

/// Run the series on `base` (r, the noise law, backend and threads are taken from it) into
/// `out`: returns the rows and writes `out/density.csv`, `out/density_fit.json` and the
/// figures. A point whose row is already in `out/density.csv` with the same parameters is
/// taken from there instead of being run again (an interrupted series resumes point by point);
/// the other rows already there are kept and fitted with the new ones, so that a series grows
/// by running more points (other densities, N or seeds) into its directory.
pub fn run(base: &Scene, opts: &DensityOptions, out: &Path) -> Result<Vec<DensityRow>> {
    opts.validate()?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    if base.thermostat.noise == NoiseLaw::Uniform && opts.kicks_per_free_time > 0.0 {
        eprintln!(
            "warning: thermostat.noise = \"uniform\" biases a2 by about -1.2e-4 at K = 40 and \
             e = 0.8 (docs/accuracy.md); --set 'thermostat.noise=\"matched\"' has no first-order bias"
        );
    }
    let csv = out.join("density.csv");
    let previous = if csv.is_file() {
        read_csv(&csv)?
    } else {
        Vec::new()
    };
    let points = opts.plan(base);
    for p in points
        .iter()
        .filter(|p| p.n == opts.max_n && p.method == Method::Md)
        .filter(|p| {
            !opts
                .n_at
                .iter()
                .any(|&(d, _)| (d - p.density).abs() < 1e-12)
        })
    {
        eprintln!(
            "note: n = {} needs N = {} for {} mean free paths; capped at --max-n {} (L = {:.1} \
             mean free paths)",
            p.density,
            n_for_mean_free_paths(p.density, opts.mean_free_paths),
            opts.mean_free_paths,
            opts.max_n,
            p.mean_free_paths
        );
    }
    let started = Instant::now();
    // The series: every row already in the CSV (kept, so that a run of other points into the
    // same directory adds to it), then this run's new points.
    let mut rows = previous;
    for (k, p) in points.iter().enumerate() {
        if rows.iter().any(|r| p.matches(r, base)) {
            eprintln!("{}: taken from {}", p.label(), csv.display());
        } else {
            rows.push(run_point(base, p)?);
            write_density_csv(&csv, &rows)?;
        }
        eprintln!(
            "{}",
            crate::accuracy::progress_line(k + 1, points.len(), started.elapsed())
        );
    }
    let fits = write_fits(out, &rows)?;
    for e in opts.restitution.iter().copied() {
        if !fits.iter().any(|f| (f.e - e).abs() < 1e-12) {
            eprintln!(
                "note: e = {e}: fewer than 3 MD rows, so no n -> 0 fit; to add these points to a \
                 series, run them with --out at the series' directory (its rows are kept and \
                 refitted), or append their rows to its density.csv and run `granular plot` on it"
            );
        }
    }
    #[cfg(feature = "plot")]
    crate::plot::plot_density(out, &rows)?;
    Ok(rows)
}

/// Fit every e of `rows` and write `out/density_fit.json` (also done by `granular plot`).
pub fn write_fits(out: &Path, rows: &[DensityRow]) -> Result<Vec<DensityFit>> {
    let fits = fit::fit_series(rows);
    write_atomic(
        &out.join("density_fit.json"),
        serde_json::to_string_pretty(&fits)?.as_bytes(),
    )?;
    Ok(fits)
}

/// Run one point in memory and take its typed summary into a row.
fn run_point(base: &Scene, p: &DensityPoint) -> Result<DensityRow> {
    let scene = p.scene(base)?;
    let started = Instant::now();
    let run = run_in_memory(&scene)?;
    let wall = started.elapsed().as_secs_f64();
    let r = run
        .ensemble
        .summary
        .runs
        .first()
        .context("density run: the summary has no entry")?;
    let (t, t_err) = (r.t_ss.unwrap_or(f64::NAN), r.t_ss_err.unwrap_or(f64::NAN));
    let [a2_th, a3_th, _, _] = crate::theory::white_noise_sonine(p.e);
    let row = DensityRow {
        method: p.method.name().into(),
        e: p.e,
        density: p.density,
        n: p.n,
        mean_free_paths: p.mean_free_paths,
        noise: base.thermostat.noise.name().into(),
        kicks_per_free_time: p.kicks_per_free_time,
        dt: p.dt,
        seeds: p.seeds,
        first_seed: Some(base.seeds.first),
        settle: p.settle,
        window: p.window,
        t_ss: t,
        t_ss_err: t_err,
        t_enskog: p.t_enskog,
        t_rel: t / p.t_enskog - 1.0,
        t_rel_err: t_err / p.t_enskog,
        a2: r.a[0],
        a2_err: r.a_err[0],
        a3: r.a[1],
        a3_err: r.a_err[1],
        a2_theory: a2_th,
        a3_theory: a3_th,
        wall_s: wall,
    };
    eprintln!(
        "{}: {} seeds x {:.0} (+{:.0} settle), T_ss/T_enskog - 1 = {:+.3}% +- {:.3}%, a2 = {:.5} \
         +- {:.5}, a3 = {:.5} +- {:.5}, {wall:.1} s",
        p.label(),
        p.seeds,
        p.window,
        p.settle,
        100.0 * row.t_rel,
        100.0 * row.t_rel_err,
        row.a2,
        row.a2_err,
        row.a3,
        row.a3_err,
    );
    Ok(row)
}
