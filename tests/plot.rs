//! Figures of a run directory: fixtures written here, every figure checked as PNG and SVG.

mod common;

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use common::files::png_stats;
use granular::formats::summary::{RunSummary, Summary, Theory};
use granular::formats::write_json;
use granular::plot::plot_run_dir;
use granular::scene::Scene;
use granular::stages::NoiseLaw;
use granular::theory::{omega_maxwell, white_noise_sonine};

/// A fresh directory under cargo's per-target scratch space (kept after the test for a look).
fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("plot")
        .join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Deterministic noise in [-1, 1].
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Steady-state a2..a5 used by the fixtures (the converged Sonine hierarchy at e).
fn a_ss(e: f64) -> [f64; 4] {
    white_noise_sonine(e)
}

/// Writes a run directory resembling a real one: T(tau) from the energy balance (`heated`) or
/// Haff's law, a_k relaxing to their steady values, a Sonine-corrected f(x).
fn write_run(dir: &Path, es: &[f64], samples: usize, tau_max: f64, bins: usize, heated: bool) {
    let mut noise = Noise(7);
    let (r, density, seeds) = (0.001, 0.02, 50);
    let mut ts = String::from(
        "e,tau,T_mean,T_err,a2_mean,a2_err,a3_mean,a3_err,a4_mean,a4_err,a5_mean,a5_err,seeds\n",
    );
    let mut vdf = String::from("e,x,f_mean,f_err,maxwell\n");
    let mut runs = Vec::new();
    for &e in es {
        let a = a_ss(e);
        let (mut t, mut tau) = (1.0 / 3.0, 0.0);
        let dtau = 0.01;
        for i in 0..samples {
            let target = tau_max * i as f64 / (samples - 1) as f64;
            while tau < target - 1e-12 {
                let heat = if heated {
                    r / 12.0 / omega_maxwell(density, t)
                } else {
                    0.0
                };
                t += dtau * (heat - (1.0 - e * e) / 3.0 * t);
                tau += dtau;
            }
            write!(ts, "{e},{target},{t:.6e},{:.3e}", t * 0.004).unwrap();
            for ak in a {
                let v = ak * (1.0 - (-target / 2.0).exp()) + 3e-4 * noise.next();
                write!(ts, ",{v:.6e},3e-4").unwrap();
            }
            writeln!(ts, ",{seeds}").unwrap();
        }
        for j in 0..bins {
            let x = -4.5 + 9.0 * (j as f64 + 0.5) / bins as f64;
            let m = (-x * x / 2.0).exp() / (2.0 * std::f64::consts::PI).sqrt();
            let f = m * (1.0 + a[0] * (x.powi(4) - 6.0 * x * x + 3.0) / 8.0);
            let err = 0.01 * f + 1e-6;
            writeln!(
                vdf,
                "{e},{x},{:.6e},{err:.3e},{m:.6e}",
                f + err * noise.next()
            )
            .unwrap();
        }
        let t_ss = heated.then_some(t);
        runs.push(RunSummary {
            method: Default::default(),
            e,
            seeds: seeds as usize,
            t_ss,
            t_ss_err: heated.then_some(t * 0.002),
            // Free cooling: no steady a_k (NaN, `null` in the file).
            a: if heated {
                a.map(|v| v * 1.05)
            } else {
                [f64::NAN; 4]
            },
            a_err: [4e-4, 3e-4, 2e-4, 2e-4],
            collisions_per_particle_per_time: 0.025,
            haff_slope: None,
            theory: Theory {
                t_ss,
                a: Some([a[0], f64::NAN, f64::NAN, f64::NAN]),
                a2_first_sonine: a[0],
                collisions_per_particle_per_time: None,
                haff_slope: None,
            },
            r,
            density,
            n: 500000,
            noise: NoiseLaw::Uniform,
            heated,
            warnings: Vec::new(),
        });
    }
    fs::write(dir.join("timeseries.csv"), ts).unwrap();
    if heated {
        fs::write(dir.join("vdf.csv"), vdf).unwrap();
    }
    let scene = Scene::preset("quick").unwrap();
    write_json(&dir.join("summary.json"), &Summary { scene, runs }).unwrap();
}

/// Runs the plotter and checks the files: exactly `expected` (name, width, height) as PNG + SVG.
fn check(dir: &Path, expected: &[(&str, u32, u32)]) {
    let written = plot_run_dir(dir).unwrap();
    assert_eq!(written.len(), 2 * expected.len(), "{written:?}");
    let figures = dir.join("figures");
    let mut on_disk: Vec<String> = fs::read_dir(&figures)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    on_disk.sort();
    let mut want: Vec<String> = expected
        .iter()
        .flat_map(|(n, _, _)| [format!("{n}.png"), format!("{n}.svg")])
        .collect();
    want.sort();
    assert_eq!(on_disk, want, "no temporary files left, nothing missing");
    for &(name, w, h) in expected {
        let png = figures.join(format!("{name}.png"));
        assert!(written.contains(&png));
        let (pw, ph, colours, differ) = png_stats(&png);
        assert_eq!((pw, ph), (w, h), "{name}");
        assert!(colours > 2, "{name}: {colours} colours");
        assert!(differ > 2000, "{name}: only {differ} non-background pixels");
        let svg = fs::read_to_string(figures.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
            "{name}"
        );
        assert!(
            svg.matches("<text").count() > 5,
            "{name}: too few text labels"
        );
        assert!(svg.contains(&format!(r#"width="{w}""#)), "{name}");
    }
}

#[test]
fn tiny_heated_run_draws_every_figure() {
    let dir = fresh_dir("tiny");
    write_run(&dir, &[0.9, 0.8], 4, 30.0, 7, true);
    check(
        &dir,
        &[
            ("temperature_semilog", 900, 600),
            ("temperature_loglog", 900, 600),
            ("vdf_e0.80", 1800, 640),
            ("vdf_e0.90", 1800, 640),
            ("sonine_vs_tau", 1800, 690),
            ("sonine_vs_e", 1800, 1290),
            ("tss_vs_e", 1800, 640),
        ],
    );
    let svg = fs::read_to_string(dir.join("figures/temperature_semilog.svg")).unwrap();
    assert!(svg.contains("T(τ)/T(0)") && svg.contains("e = 0.80"));
    // Drawing again replaces the files.
    assert_eq!(plot_run_dir(&dir).unwrap().len(), 14);
}

#[test]
fn study_like_run() {
    let dir = fresh_dir("study");
    write_run(&dir, &[0.95, 0.9, 0.85, 0.8], 400, 1000.0, 61, true);
    let mut expected = vec![
        ("temperature_semilog", 900, 600),
        ("temperature_loglog", 900, 600),
        ("sonine_vs_tau", 1800, 1290),
        ("sonine_vs_e", 1800, 1290),
        ("tss_vs_e", 1800, 640),
    ];
    let vdf: Vec<String> = ["0.80", "0.85", "0.90", "0.95"]
        .iter()
        .map(|e| format!("vdf_e{e}"))
        .collect();
    expected.extend(vdf.iter().map(|n| (n.as_str(), 1800, 640)));
    check(&dir, &expected);
}

/// Free cooling: the temperature figures and a_k(tau) against the homogeneous cooling state's
/// theory (the converged hierarchy and Brilliantov-Poschel), no steady-state figures.
#[test]
fn free_cooling_run_draws_temperature_and_hcs_sonine() {
    let dir = fresh_dir("free_cooling");
    write_run(&dir, &[0.8], 50, 200.0, 0, false);
    check(
        &dir,
        &[
            ("temperature_semilog", 900, 600),
            ("temperature_loglog", 900, 600),
            ("sonine_vs_tau", 900, 690),
        ],
    );
    let svg = fs::read_to_string(dir.join("figures/sonine_vs_tau.svg")).unwrap();
    assert!(
        svg.contains("HCS theory") && svg.contains("Brilliantov"),
        "HCS legend"
    );
    assert!(
        !svg.contains("white-noise"),
        "no white-noise theory in free cooling"
    );
}

#[test]
fn timeseries_alone_is_enough() {
    let dir = fresh_dir("alone");
    write_run(&dir, &[0.85], 5, 10.0, 5, true);
    fs::remove_file(dir.join("summary.json")).unwrap();
    fs::remove_file(dir.join("vdf.csv")).unwrap();
    check(
        &dir,
        &[
            ("temperature_semilog", 900, 600),
            ("temperature_loglog", 900, 600),
            ("sonine_vs_tau", 900, 690),
        ],
    );
}

#[test]
fn odd_but_valid_input() {
    let dir = fresh_dir("odd");
    // Rows before the switch-on (tau < 0), a series of one row, missing values, CRLF, blank
    // lines, columns in another order, no summary.
    let ts = "tau,e,T_mean,T_err,a2_mean,a2_err,a3_mean,a3_err,a4_mean,a4_err,a5_mean,a5_err,seeds\r\n\
              -5,0.9,0.4,,0,0,0,0,0,0,0,0,1\r\n\
              0,0.9,0.33,0,0,0,0,0,0,0,0,0,1\r\n\
              \r\n\
              10,0.9,0.2,0,-0.01,nan,-0.003,0,0,0,0,0,1\r\n\
              0,0.7,0.33,0,,,,,,,,,1\r\n";
    fs::write(dir.join("timeseries.csv"), ts).unwrap();
    fs::write(dir.join("vdf.csv"), "e,x,f_mean,f_err,maxwell\n").unwrap();
    check(
        &dir,
        &[
            ("temperature_semilog", 900, 600),
            ("temperature_loglog", 900, 600),
            ("sonine_vs_tau", 900, 690),
        ],
    );
    // Without a tau = 0 row T(0) is unknown.
    fs::write(dir.join("timeseries.csv"), ts.replace("\n0,0.7", "\n1,0.7")).unwrap();
    let msg = error_of(&dir);
    assert!(
        msg.contains("timeseries.csv") && msg.contains("e = 0.7"),
        "{msg}"
    );
}

fn error_of(dir: &Path) -> String {
    format!("{:#}", plot_run_dir(dir).unwrap_err())
}

#[test]
fn bad_input_names_file_and_line() {
    let dir = fresh_dir("bad");
    let msg = error_of(&dir);
    assert!(msg.contains("timeseries.csv"), "{msg}");

    write_run(&dir, &[0.9], 3, 10.0, 5, true);
    let ts = dir.join("timeseries.csv");
    let good = fs::read_to_string(&ts).unwrap();
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[2] = lines[2].replacen(",", ",zz", 2);
    fs::write(&ts, lines.join("\n")).unwrap();
    let msg = error_of(&dir);
    assert!(
        msg.contains("timeseries.csv:3") && msg.contains("zz"),
        "{msg}"
    );

    lines[2] = "0.9,1,2".into();
    fs::write(&ts, lines.join("\n")).unwrap();
    let msg = error_of(&dir);
    assert!(
        msg.contains("timeseries.csv:3") && msg.contains("fields"),
        "{msg}"
    );

    fs::write(&ts, good.replace("T_mean", "T")).unwrap();
    assert!(error_of(&dir).contains("timeseries.csv:1: missing column `T_mean`"));

    fs::write(&ts, &good).unwrap();
    let vdf = dir.join("vdf.csv");
    let v = fs::read_to_string(&vdf).unwrap();
    fs::write(&vdf, v.replacen("\n0.9,", "\n0.9,x", 2)).unwrap();
    let msg = error_of(&dir);
    assert!(msg.contains("vdf.csv:2"), "{msg}");

    fs::write(&vdf, &v).unwrap();
    fs::write(dir.join("summary.json"), "{\"runs\": [\n{\"e\": oops}]}").unwrap();
    let msg = error_of(&dir);
    assert!(msg.contains("summary.json:2"), "{msg}");
}

/// The figures of a `bench accuracy` directory from a small `accuracy.csv` (two e, four K,
/// a2 falling linearly in dt): the dt figure and the Pareto figure of |bias| against cost,
/// both 1800 x 640, with K labels on the Pareto one.
#[test]
fn accuracy_csv_draws_the_dt_and_pareto_figures() {
    let dir = fresh_dir("accuracy");
    let mut csv = String::from(
        "backend,e,kicks_per_free_time,dt,n,seeds,window,T_ss,T_ss_err,T_theory,a2,a2_err,a3,\
         a3_err,a2_theory,a3_theory,t_bias_vs_fine,a2_bias_vs_fine,T_rel_err_at_study,\
         a2_err_at_study,a3_err_at_study,wall_s,us_per_particle_tau\n",
    );
    let mut noise = Noise(5);
    for (e, t, omega) in [(0.8, 0.0284, 0.98), (0.95, 0.0678, 1.52)] {
        for k in [300.0, 40.0, 10.0, 3.0, 1.0] {
            let dt: f64 = 1.0 / (k * omega);
            let a2 = -0.0092 - 8.5e-5 * dt + 1e-4 * noise.next();
            let ts = t * (1.0 + 5e-4 * noise.next());
            let cost = 8.0 + 0.6 * k;
            writeln!(
                csv,
                "auto=cpu,{e},{k},{dt},3000,10,250,{ts},{},{t},{a2},2e-4,-0.003,3e-4,-0.00946,\
                 -0.00345,0,0,1.6e-5,7e-6,6e-6,{},{cost}",
                2e-5 * t,
                cost * 7.65
            )
            .unwrap();
        }
    }
    fs::write(dir.join("accuracy.csv"), csv).unwrap();
    let rows = granular::accuracy::read_csv(&dir.join("accuracy.csv")).unwrap();
    let written = granular::plot::plot_accuracy(&dir, &rows).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for name in ["accuracy", "accuracy_pareto"] {
        for ext in ["png", "svg"] {
            assert!(names.contains(&format!("{name}.{ext}")), "{names:?}");
        }
        let (w, h, colours, differ) = png_stats(&dir.join(format!("{name}.png")));
        assert_eq!((w, h), (1800, 640), "{name}");
        assert!(colours > 2 && differ > 2000, "{name}: {colours}, {differ}");
    }
    assert!(
        !names.iter().any(|n| n.starts_with("accuracy_n")),
        "no N sweep"
    );
    let svg = fs::read_to_string(dir.join("accuracy_pareto.svg")).unwrap();
    assert!(
        svg.contains("μs per particle and collision"),
        "the cost axis"
    );
    assert!(
        svg.contains("study error, e = 0.95"),
        "the study's error lines"
    );
    let labels = svg.lines().filter(|l| l.trim() == "300").count();
    assert_eq!(labels, 4, "each point labelled with K: 2 panels x 2 e");
}

/// `granular plot DIR --beside OTHER`: the other run's a_k(tau) drawn in the same panels,
/// labelled with its method (here a DSMC run of the same e), and the other figures unchanged.
#[test]
fn a_run_beside_is_drawn_in_sonine_vs_tau() {
    let (dir, other) = (fresh_dir("beside_md"), fresh_dir("beside_dsmc"));
    write_run(&dir, &[0.8], 50, 200.0, 0, false);
    write_run(&other, &[0.8], 50, 200.0, 0, false);
    let path = other.join("summary.json");
    let mut s: Summary = granular::formats::read_json(&path).unwrap();
    for r in &mut s.runs {
        r.method = granular::scene::Method::Dsmc;
    }
    write_json(&path, &s).unwrap();
    granular::plot::plot_run_dir_beside(&dir, Some(&other)).unwrap();
    let svg = fs::read_to_string(dir.join("figures/sonine_vs_tau.svg")).unwrap();
    assert!(svg.contains("DSMC (the run beside"), "the beside run's key");
    // Alone, the same figure has no such key and fewer lines.
    let alone = fresh_dir("beside_alone");
    write_run(&alone, &[0.8], 50, 200.0, 0, false);
    plot_run_dir(&alone).unwrap();
    let svg_alone = fs::read_to_string(alone.join("figures/sonine_vs_tau.svg")).unwrap();
    assert!(!svg_alone.contains("the run beside"));
    assert!(svg.matches("<polyline").count() >= svg_alone.matches("<polyline").count() + 4);
}
