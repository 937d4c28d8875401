//! `granular bench density`: its options and their errors, the n -> 0 fit on synthetic data,
//! the figure, and a tiny series end to end.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::files::png_stats;
use granular::density::fit::{extrapolate, extrapolate_ring, fit_series};
use granular::density::{DensityOptions, DensityRow, mean_free_path, n_for_mean_free_paths};
use granular::formats::density::DensityModel;
use granular::scene::Scene;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("density")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `granular bench density ARGS` that must fail: its stderr.
fn refused(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(["bench", "density"])
        .args(args)
        .args(["--out", scratch("refused").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success(), "{args:?} was accepted");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn bad_options_name_the_flag_and_the_fix() {
    for (args, flag, fix) in [
        (&["--e", "1.0"][..], "--e 1", "give e.g. --e 0.8,0.95"),
        (
            &["--density", "0.01,0.02,0.9"],
            "--density 0.9",
            "give e.g.",
        ),
        (
            &["--n-at", "0.15=1000"],
            "--n-at 0.15=1000",
            "add it to --density",
        ),
        (
            &["--n-at", "0.1:1000"],
            "--n-at 0.1:1000",
            "expected DENSITY=N",
        ),
        (&["--seeds", "1"], "--seeds 1", "give e.g. --seeds 5"),
        // One density without 0.1: the default N check at 0.1 drops out instead of refusing.
        (
            &["--density", "0.0025", "--seeds", "1"],
            "--seeds 1",
            "give e.g. --seeds 5",
        ),
        (
            &["--min-n", "5000", "--max-n", "1000"],
            "--min-n 5000",
            "min-n <= max-n",
        ),
        (&["--samples", "0"], "--samples 0", "positive"),
        (&["--dsmc-kpft=-1"], "--dsmc-kpft -1", "continuum"),
    ] {
        let err = refused(args);
        assert!(err.contains(flag) && err.contains(fix), "{args:?}: {err}");
    }
    // A scene field is checked by the scene, with its name.
    let err = refused(&["--set", "thermostat.r=-1"]);
    assert!(err.contains("thermostat.r"), "{err}");
}

#[test]
fn n_holds_the_mean_free_paths_within_the_bounds() {
    // lambda = 1 / (sqrt 2 pi n chi): 11.0 diameters at n = 0.02 (chi = 1.0267).
    assert!(
        (mean_free_path(0.02) - 10.96).abs() < 0.01,
        "{}",
        mean_free_path(0.02)
    );
    assert_eq!(n_for_mean_free_paths(0.02, 10.0), 27_000);
    let opts = DensityOptions::default();
    assert_eq!(opts.ns_at(0.02), [27_000]);
    assert_eq!(opts.ns_at(0.2), [10_000], "min N");
    assert_eq!(opts.ns_at(0.005), [100_000], "max N");
    assert_eq!(
        opts.ns_at(0.1),
        [10_000, 40_000],
        "the N check replaces the choice"
    );
    let base = Scene::preset("study-matched").unwrap();
    let plan = opts.plan(&base);
    // 7 MD points and one DSMC per e.
    assert_eq!(plan.len(), 16);
    let p = &plan[2];
    assert_eq!((p.density, p.n, p.seeds), (0.02, 27_000, 5));
    assert!((p.n as f64 * p.window * p.seeds as f64 - 1.5e7).abs() < 1e-3);
    assert!(p.mean_free_paths >= 10.0, "{}", p.mean_free_paths);
    // Settle: 2 relaxation times 2 / (1 - e^2), at least 10.
    assert!((p.settle - 11.111).abs() < 1e-3, "{}", p.settle);
    assert!((plan[8].settle - 41.026).abs() < 1e-3, "{}", plan[8].settle);
    // K = 40 kicks per mean free time for MD; the continuum thermostat for DSMC.
    let a2 = granular::theory::white_noise_sonine(0.8)[0];
    let omega = granular::theory::collision_frequency(0.02, p.t_enskog, a2);
    assert!((p.dt * omega * 40.0 - 1.0).abs() < 1e-12);
    let d = &plan[7];
    assert_eq!((d.method.name(), d.dt, d.n), ("dsmc", 0.0, 100_000));
    assert!(opts.validate().is_ok());
}

/// A row of e = 0.8 at density n with a2, a3 and T_ss / T_enskog - 1 given, errors `err`.
fn row(method: &str, n: f64, a2: f64, t_rel: f64, err: f64) -> DensityRow {
    DensityRow {
        method: method.into(),
        e: 0.8,
        density: n,
        n: 10_000,
        mean_free_paths: 10.0,
        noise: "matched".into(),
        kicks_per_free_time: 40.0,
        dt: 1.0,
        seeds: 5,
        first_seed: None,
        settle: 11.0,
        window: 300.0,
        t_ss: 0.03 * (1.0 + t_rel),
        t_ss_err: 0.03 * err,
        t_enskog: 0.03,
        t_rel,
        t_rel_err: err,
        a2,
        a2_err: err,
        a3: -0.0034 + 0.01 * n,
        a3_err: err,
        a2_theory: -0.00946,
        a3_theory: -0.00345,
        wall_s: 1.0,
    }
}

/// Alternating +-1 noise of a known size: the fit's intercept is then within its error.
const SIGNS: [f64; 6] = [1.0, -1.0, -1.0, 1.0, 1.0, -1.0];
const NS: [f64; 6] = [0.005, 0.01, 0.02, 0.05, 0.1, 0.2];

#[test]
fn the_fit_recovers_a_known_intercept_and_flags_a_wrong_reference() {
    let (x0, slope, err) = (-0.0094, 0.015, 1e-4);
    let mut rows: Vec<DensityRow> = NS
        .iter()
        .zip(SIGNS)
        .map(|(&n, s)| row("md", n, x0 + slope * n + s * err, 0.09 * n + s * err, err))
        .collect();
    rows.push(row("dsmc", 0.02, x0, 0.0, err));
    let f = &fit_series(&rows)[0];
    assert_eq!(f.a2.model, DensityModel::Linear);
    assert!((f.a2.x0[0] - x0).abs() < 2.0 * f.a2.x0[1], "{:?}", f.a2);
    assert!(f.a2.x0[1] < err && f.a2.x0[1] > 0.2 * err, "{:?}", f.a2);
    assert!((f.t_ratio.x0[0] - 1.0).abs() < 2.0 * f.t_ratio.x0[1]);
    assert_eq!(f.agrees_with_dsmc, Some(true));
    // The correction at n = 0.02 is c1 n there.
    let c = f.a2.correction_at_ref;
    assert!(
        (c[0] - f.a2.c1[0] * 0.02).abs() < 1e-15 && c[1] > 0.0,
        "{c:?}"
    );
    assert!((c[0] - slope * 0.02).abs() < 3.0 * c[1], "{c:?}");
    // The hierarchy has no error: its z-score is the fit's own.
    let zh = (f.a2.x0[0] + 0.00946) / f.a2.x0[1];
    assert!((f.z_hierarchy.a2 - zh).abs() < 1e-9);
    // A DSMC 5 combined errors away is flagged.
    let wrong = f.a2.x0[0] + 5.0 * f.a2.x0[1].hypot(err);
    *rows.last_mut().unwrap() = row("dsmc", 0.02, wrong, 0.0, err);
    let f = &fit_series(&rows)[0];
    assert_eq!(f.agrees_with_dsmc, Some(false));
    assert!((f.z_dsmc.unwrap().a2 + 5.0).abs() < 1e-6, "{:?}", f.z_dsmc);
}

#[test]
fn a_resolved_curvature_takes_the_quadratic_model() {
    let err = 1e-4;
    let x: Vec<f64> = NS.to_vec();
    let y: Vec<f64> = x
        .iter()
        .zip(SIGNS)
        .map(|(n, s)| 1.0 + 0.02 * n + 0.5 * n * n + s * err)
        .collect();
    let f = extrapolate(&x, &y, &[err; 6], 0.02).unwrap();
    assert_eq!(f.model, DensityModel::Quadratic);
    assert!(f.delta_chi2 > 4.0);
    assert!((f.x0[0] - 1.0).abs() < 2.0 * f.x0[1], "{f:?}");
    assert!((f.c2[0] - 0.5).abs() < 3.0 * f.c2[1], "{f:?}");
    // The line through the same points misses the intercept: that is why the model switches.
    let (c, e) = granular::accuracy::fit::polyfit(&x, &y, &[err; 6], &[0, 1]).unwrap();
    assert!((c[0] - 1.0).abs() > 3.0 * e[0], "{c:?} {e:?}");
    // Three points: no test of the curvature, the line.
    let f3 = extrapolate(&x[..3], &y[..3], &[err; 3], 0.02).unwrap();
    assert_eq!(f3.model, DensityModel::Linear);
    assert!(f3.delta_chi2.is_nan());
}

/// The ring model X0 + c1 n + c2 n^2 ln n recovers its coefficients from data that follow it
/// (within 3 standard errors of the fit), its correction at n = 0.02 is c1 n + c2 n^2 ln n, and
/// a line through the same points misses X0 (n^2 ln n bends the curve near n = 0); every fit of
/// `fit_series` carries it beside the polynomial one, with its scores against the DSMC.
#[test]
fn the_ring_model_recovers_its_coefficients() {
    let err = 1e-5;
    let x: Vec<f64> = NS.to_vec();
    let truth = |n: f64| 1.0 + 0.04 * n - 0.3 * n * n * n.ln();
    let y: Vec<f64> = x
        .iter()
        .zip(SIGNS)
        .map(|(&n, s)| truth(n) + s * err)
        .collect();
    let f = extrapolate_ring(&x, &y, &[err; 6], 0.02).unwrap();
    assert_eq!(f.model, DensityModel::Ring);
    assert!((f.x0[0] - 1.0).abs() < 3.0 * f.x0[1], "{f:?}");
    assert!((f.c1[0] - 0.04).abs() < 3.0 * f.c1[1], "{f:?}");
    assert!((f.c2[0] + 0.3).abs() < 3.0 * f.c2[1], "{f:?}");
    let want = f.c1[0] * 0.02 + f.c2[0] * 0.02 * 0.02 * 0.02f64.ln();
    assert!((f.correction_at_ref[0] - want).abs() < 1e-15);
    assert!((f.at(0.1) - (f.x0[0] + f.c1[0] * 0.1 + f.c2[0] * 0.01 * 0.1f64.ln())).abs() < 1e-15);
    assert_eq!(f.at(0.0), f.x0[0]);
    let (c, e) = granular::accuracy::fit::polyfit(&x, &y, &[err; 6], &[0, 1]).unwrap();
    assert!((c[0] - 1.0).abs() > 3.0 * e[0], "{c:?} {e:?}");
    assert!(extrapolate_ring(&x[..3], &y[..3], &[err; 3], 0.02).is_none());
    let mut rows: Vec<DensityRow> = NS
        .iter()
        .zip(SIGNS)
        .map(|(&n, s)| row("md", n, -0.0094 + 0.015 * n + s * 2e-4, 0.09 * n, 2e-4))
        .collect();
    rows.push(row("dsmc", 0.02, -0.0094, 0.0, 1e-4));
    let fit = &fit_series(&rows)[0];
    let ring = fit.ring.as_ref().expect("six MD rows: the ring fit");
    assert_eq!(ring.a2.model, DensityModel::Ring);
    assert!(ring.z_dsmc.is_some());
}

#[test]
fn the_figure_draws_points_fits_dsmc_and_hierarchy() {
    let dir = scratch("figure");
    std::fs::create_dir_all(&dir).unwrap();
    let mut rows: Vec<DensityRow> = NS
        .iter()
        .zip(SIGNS)
        .map(|(&n, s)| row("md", n, -0.0094 + 0.015 * n + s * 2e-4, 0.09 * n, 2e-4))
        .collect();
    let mut big = row("md", 0.1, -0.0079, 0.009, 2e-4);
    big.n = 40_000;
    rows.push(big);
    rows.push(row("dsmc", 0.02, -0.0094, 0.0, 1e-4));
    let mut other = rows.clone();
    for r in &mut other {
        r.e = 0.95;
        r.a2 += 2e-4;
    }
    rows.extend(other);
    let csv = dir.join("density.csv");
    granular::formats::density::write_density_csv(&csv, &rows).unwrap();
    let back = granular::density::read_csv(&csv).unwrap();
    assert_eq!(back, rows, "the CSV round-trips");
    let written = granular::plot::plot_density(&dir, &back).unwrap();
    assert_eq!(written.len(), 2);
    let (w, h, colours, differ) = png_stats(&dir.join("density.png"));
    assert_eq!((w, h), (2700, 670));
    assert!(
        colours > 2 && differ > 5000,
        "{colours} colours, {differ} pixels"
    );
    let svg = std::fs::read_to_string(dir.join("density.svg")).unwrap();
    assert!(svg.contains("DSMC") && svg.contains("hierarchy") && svg.matches("<text").count() > 20);
}

/// The whole series at toy size (a few seconds): every point runs, the CSV, fit and figure
/// are written, and a second call takes every row from the CSV instead of running again.
#[test]
fn a_tiny_series_end_to_end_and_resumed() {
    let base = Scene::preset("study-matched")
        .unwrap()
        .with_overrides(&[
            "execution.threads=2".into(),
            "execution.backend=\"cpu\"".into(),
        ])
        .unwrap();
    let opts = DensityOptions {
        restitution: vec![0.8],
        densities: vec![0.05, 0.1, 0.2],
        min_n: 300,
        max_n: 600,
        n_at: vec![(0.2, 300), (0.2, 600)],
        samples: 2.4e4,
        seeds: 2,
        settle_relaxation_times: 0.0,
        settle_min: 3.0,
        dsmc_n: 600,
        dsmc_samples: 2.4e4,
        ..DensityOptions::default()
    };
    let dir = scratch("tiny");
    let rows = granular::density::run(&base, &opts, &dir).unwrap();
    let methods: Vec<(&str, usize)> = rows.iter().map(|r| (r.method.as_str(), r.n)).collect();
    assert_eq!(
        methods,
        [
            ("md", 600),
            ("md", 600),
            ("md", 300),
            ("md", 600),
            ("dsmc", 600)
        ]
    );
    for r in &rows {
        assert!(r.t_ss > 0.0 && r.a2.is_finite() && r.a2_err > 0.0, "{r:?}");
        assert!(r.t_rel.abs() < 0.1, "{r:?}");
    }
    assert!(dir.join("density.png").exists() && dir.join("density.svg").exists());
    let fits: Vec<granular::density::DensityFit> =
        granular::formats::read_json(&dir.join("density_fit.json")).unwrap();
    assert_eq!(fits.len(), 1);
    assert!(fits[0].dsmc.is_some() && fits[0].n_checks.len() == 1);
    let again = granular::density::run(&base, &opts, &dir).unwrap();
    assert_eq!(again, rows, "resumed from the CSV, nothing rerun");
    // One more density into the same directory adds its row to the series and refits it all.
    let one = DensityOptions {
        densities: vec![0.02],
        n_at: vec![(0.02, 300)],
        dsmc: false,
        ..opts.clone()
    };
    let grown = granular::density::run(&base, &one, &dir).unwrap();
    assert_eq!(grown.len(), 6, "{grown:?}");
    assert_eq!(&grown[..5], &rows[..], "the earlier rows kept");
    assert_eq!((grown[5].density, grown[5].first_seed), (0.02, Some(1)));
    let refit: Vec<granular::density::DensityFit> =
        granular::formats::read_json(&dir.join("density_fit.json")).unwrap();
    assert_ne!(refit, fits, "the fit takes the new row");
    // The same point with other seeds is a new measurement, not the one already there.
    let other_seeds = base.with_overrides(&["seeds.first=11".into()]).unwrap();
    let more = granular::density::run(&other_seeds, &one, &dir).unwrap();
    assert_eq!(more.len(), 7);
    assert_eq!(more[6].first_seed, Some(11));
    assert_ne!(more[6].a2, more[5].a2);
}

#[test]
fn bench_engine_refuses_an_impossible_density() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(["bench", "engine", "--n", "1000", "--density", "0.9"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("--density 0.9") && err.contains("give e.g. --density 0.02"),
        "{err}"
    );
}
