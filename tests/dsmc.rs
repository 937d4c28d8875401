//! DSMC (`method = "dsmc"`) against independent values: the Maxwellian at e = 1, the energy
//! balance of the white-noise steady state with its own measured a2, a3, the K = 8 Sonine
//! hierarchy, and the run pipeline (resume bit for bit, the quick scene end to end). Every
//! tolerance is a multiple of the run's own standard error (batch means, merge.rs), plus the
//! known estimator bias of a2 where it could matter.

use std::path::{Path, PathBuf};
use std::sync::Arc;

mod common;

use common::files::quiet;
use granular::formats::read_json;
use granular::formats::run::{EngineCounters, RunJson};
use granular::formats::summary::{RunSummary, Summary};
use granular::run::merge::a2_estimator_bias;
use granular::run::{Control, run_scene, task_list};
use granular::scene::{Method, Scene};
use granular::stages::NoiseLaw;
use granular::theory;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("granular-dsmc-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    dir
}

fn scene(sets: &[&str]) -> Scene {
    let mut all = vec![
        "method=dsmc".to_string(),
        "execution.backend=\"cpu\"".into(),
        "execution.threads=2".into(),
        "sampling.vdf_at_tau=[]".into(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    Scene::preset("quick")
        .unwrap()
        .with_overrides(&all)
        .unwrap()
}

/// The merged summary's runs.
fn run(scene: &Scene, dir: &Path) -> Vec<RunSummary> {
    let summary = run_scene(scene, dir, &quiet(), Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    read_json::<Summary>(&summary).unwrap().runs
}

/// The size of the a2 estimator's known bias for N velocities, 2 / (3 N)
/// ([`a2_estimator_bias`], the one `summary.md` notes): allowed for, not subtracted.
fn a2_bias(n: usize) -> f64 {
    a2_estimator_bias(n).abs()
}

/// Elastic DSMC without heating is the Boltzmann equilibrium: a2..a5 vanish within errors.
#[test]
fn elastic_dsmc_is_maxwellian() {
    let n = 10_000;
    let s = scene(&[
        "name=dsmc-elastic",
        &format!("system.n={n}"),
        "thermostat.kind=\"none\"",
        "run.restitution=[1.0]",
        "relaxation.tau=20",
        "run.tau=300",
        "sampling.steady_from_tau=0",
        "seeds.count=2",
    ]);
    let dir = scratch("elastic");
    let runs = run(&s, &dir);
    for (k, (&a, &err)) in runs[0].a.iter().zip(&runs[0].a_err).enumerate() {
        eprintln!("e = 1: a{} = {a:.6} +- {err:.6}", k + 2);
        assert!(err > 0.0 && err < 1e-3, "a{}: error {err}", k + 2);
        assert!(
            a.abs() < 3.0 * err + a2_bias(n),
            "a{} = {a} +- {err} is not 0",
            k + 2
        );
    }
    std::fs::remove_dir_all(dir).ok();
}

/// The continuum white-noise steady state at e = 0.8 (thermostat.dt = 0: the heating rate is
/// exactly r / 12 (1 - 1/N)) of N particles over `tau` collisions per particle from the steady
/// T (window from `from`), 2 seeds: T_ss within 3 standard errors of the energy balance
/// evaluated with the run's own a2, a3, and a2, a3 within 3 standard errors of the K = 8
/// hierarchy (-0.00946, -0.00345). `claim`: also resolve the 0.1% (3 standard errors
/// below it) and meet it. `a_err_max` is about 1.4 times the a2 error the size gives (1.4e-4 at
/// N = 30000 over 1200 collisions per particle and 2 seeds, as 1 / sqrt(N window)): a run that
/// resolves a2 worse than that is broken, not unlucky.
fn heated_check(n: usize, tau: f64, from: f64, claim: bool, a_err_max: f64) {
    let e = 0.8;
    let s = scene(&[
        "name=dsmc-heated",
        &format!("system.n={n}"),
        "thermostat.dt=0",
        "initial.velocities=\"gaussian\"",
        "initial.scale=0.0284",
        "relaxation.tau=0",
        "run.restitution=[0.8]",
        &format!("run.tau={tau}"),
        &format!("sampling.steady_from_tau={from}"),
        "seeds.count=2",
    ]);
    let dir = scratch(&format!("heated-{n}"));
    let runs = run(&s, &dir);
    let r = &runs[0];
    assert_eq!(r.method, Method::Dsmc);
    let (t, t_err) = (r.t_ss.unwrap(), r.t_ss_err.unwrap());
    let (a, a_err) = (r.a, r.a_err);
    let heating = theory::heating_rate(0.001, n, NoiseLaw::Uniform);
    let balance = theory::steady_temperature(0.02, e, heating, a[0], a[1]);
    let dev = t / balance - 1.0;
    eprintln!(
        "N {n}: T_ss {t:.6} +- {t_err:.6}, balance with own a2, a3: {balance:.6} ({:+.3}% +- {:.3}%)",
        100.0 * dev,
        100.0 * t_err / balance
    );
    assert!(t_err > 0.0, "T_ss error {t_err}");
    if claim {
        // The 0.1% claim must be resolved: 3 standard errors below it.
        assert!(3.0 * t_err < 1e-3 * t, "T_ss error {t_err}");
        assert!(
            dev.abs() < 1e-3,
            "T_ss {:+.3}% from the balance",
            100.0 * dev
        );
    }
    assert!(
        (t - balance).abs() < 3.0 * t_err,
        "T_ss {t} +- {t_err} against {balance}"
    );
    let h = theory::white_noise_sonine(e);
    for k in 0..2 {
        eprintln!(
            "a{} = {:.6} +- {:.6}, hierarchy {:.6}",
            k + 2,
            a[k],
            a_err[k],
            h[k]
        );
        assert!(a_err[k] > 0.0 && a_err[k] < a_err_max, "a{} error", k + 2);
        let allow = 3.0 * a_err[k] + if k == 0 { a2_bias(n) } else { 0.0 };
        assert!(
            (a[k] - h[k]).abs() < allow,
            "a{} = {} +- {} against the hierarchy's {}",
            k + 2,
            a[k],
            a_err[k],
            h[k]
        );
    }
    // The continuum thermostat's majorant held at every attempt.
    for t in task_list(&s) {
        let v: RunJson = read_json(&dir.join("tasks").join(t.dir_name()).join("run.json")).unwrap();
        assert_eq!(v.method, Method::Dsmc);
        let EngineCounters::Dsmc { bound_exceeded, .. } = v.engine else {
            panic!("a DSMC task's counters: {:?}", v.engine);
        };
        assert_eq!(bound_exceeded, 0);
    }
    std::fs::remove_dir_all(dir).ok();
}

/// The white-noise check at a size that runs in seconds: N = 20000 over 770 collisions per
/// particle (a2 error about 2.2e-4 by the scaling of [`heated_check`]). Its T error, about
/// 0.037%, cannot resolve the 0.1% claim (that needs 0.033%): 3 standard errors only here, the
/// claim in the ignored test below.
#[test]
fn white_noise_steady_state_matches_balance_and_hierarchy() {
    heated_check(20_000, 800.0, 30.0, false, 3e-4);
}

/// The white-noise check with the 0.1% on T_ss resolved: N = 30000 over 1200
/// collisions per particle (T error about 0.024%). About a minute on 2 idle cores:
/// `cargo test --release --test dsmc white_noise -- --ignored --nocapture`.
#[test]
#[ignore]
fn white_noise_steady_state_resolves_the_balance_to_0_1_percent() {
    heated_check(30_000, 1300.0, 100.0, true, 3e-4);
}

/// Free cooling under DSMC (the `cooling` preset, `thermostat.kind = "none"`): the homogeneous
/// cooling state's a2, a3 within 3 standard errors of the K = 8 hierarchy's HCS values at
/// e = 0.8, 0.9, 0.95 (the a_k relax within a few collisions per particle, so the window
/// starts at 20; rescaling keeps T finite). N = 40000 over 80 collisions per particle and 4
/// seeds: a2 errors about 3e-4.
#[test]
fn homogeneous_cooling_state_matches_the_hierarchy() {
    hcs_check(&[], 1e-3);
}

/// The resolution of the HCS: standard errors <= 1e-4 on a2 and a3 (N = 1e5, 32 seeds,
/// window tau = 20..400; about 150 s on the 2-core machine, docs/dsmc.md):
/// `cargo test --release --test dsmc homogeneous_cooling_state_to -- --ignored --nocapture`.
/// 32 seeds: the error is the seeds' spread, and a spread of 16 is itself uncertain by a fifth
/// (15 degrees of freedom), so that 3 such errors are a 1% two-sided band per line, not 0.3%:
/// 16-seed sets of one build put e = 0.95's a3 at -3.7 and +1.1 of their own errors.
/// At 32 the errors shrink by 1/sqrt 2 and their own uncertainty to an eighth.
#[test]
#[ignore]
fn homogeneous_cooling_state_to_1e_4() {
    hcs_check(&["system.n=100000", "seeds.count=32", "run.tau=400"], 1e-4);
}

/// The `cooling` preset under DSMC (2 CPU threads, no snapshots, run.tau = 100) with
/// `overrides` applied after those defaults, run in the scratch directory `{prefix}-{N}`: the
/// scene, its merged runs and the directory.
fn dsmc_cooling(prefix: &str, overrides: &[&str]) -> (Scene, Vec<RunSummary>, PathBuf) {
    let sets: Vec<String> = [
        "method=dsmc",
        "execution.backend=\"cpu\"",
        "execution.threads=2",
        "sampling.vdf_at_tau=[]",
        "run.tau=100",
    ]
    .iter()
    .chain(overrides)
    .map(|s| s.to_string())
    .collect();
    let s = Scene::preset("cooling")
        .unwrap()
        .with_overrides(&sets)
        .unwrap();
    let dir = scratch(&format!("{prefix}-{}", s.system.n));
    let runs = run(&s, &dir);
    (s, runs, dir)
}

/// The `cooling` preset under DSMC with `overrides`: a2, a3 of each e within 3 standard errors
/// (plus the estimator's bias for a2) of the hierarchy, each error below `max_err`.
fn hcs_check(overrides: &[&str], max_err: f64) {
    let (s, runs, dir) = dsmc_cooling("hcs", overrides);
    let n = s.system.n;
    assert_eq!(runs.len(), 3);
    for r in &runs {
        let e = r.e;
        let h = theory::hcs_sonine(e);
        let sonine = r.a.into_iter().zip(r.a_err).zip(h);
        for (k, ((a, err), h)) in sonine.enumerate().take(2) {
            eprintln!(
                "HCS e = {e}: a{} = {a:.6} +- {err:.6}, hierarchy {:.6} ({:+.1} sigma)",
                k + 2,
                h,
                (a - h) / err
            );
            assert!(err > 0.0 && err < max_err, "e {e}: a{} error {err}", k + 2);
            let allow = 3.0 * err + if k == 0 { a2_bias(n) } else { 0.0 };
            assert!(
                (a - h).abs() < allow,
                "e {e}: a{} = {a} +- {err} against the hierarchy's {}",
                k + 2,
                h
            );
        }
    }
    std::fs::remove_dir_all(dir).ok();
}

/// The HCS at e = 0.8 to 1e-5: 288 seeds of N = 1e5 (about 8 minutes on the 2-core machine)
/// against the hierarchy without its linearisation (`theory::nonlinear`): a2..a5 within 3
/// standard errors, each error <= 1.5e-5 (288 seeds give a2 1.3e-5, a3..a5 0.8-1.0e-5,
/// docs/dsmc.md's table; a first bound of 1.2e-5 was below a2's and failed on it alone, before
/// any agreement was checked). At this precision the linearised hierarchy's a3..a5
/// lie 3-4 errors away (docs/dsmc.md, "How exact the hierarchy is"), printed beside:
/// `cargo test --release --test dsmc nonlinear -- --ignored --nocapture`.
#[test]
#[ignore]
fn homogeneous_cooling_state_matches_the_nonlinear_hierarchy_to_1e_5() {
    let (s, runs, dir) = dsmc_cooling(
        "hcs-nonlinear",
        &[
            "run.restitution=[0.8]",
            "system.n=100000",
            "seeds.count=288",
            "run.tau=400",
        ],
    );
    let r = &runs[0];
    let nonlinear = theory::nonlinear::nonlinear_sonine(0.8, theory::State::Hcs).unwrap();
    let linear = theory::hcs_sonine(0.8);
    for k in 0..4 {
        let (a, err) = (r.a[k], r.a_err[k]);
        eprintln!(
            "HCS e = 0.8: a{} = {a:.6} +- {err:.6}; nonlinear {:.6} ({:+.1} sigma), linear {:.6} ({:+.1} sigma)",
            k + 2,
            nonlinear[k],
            (a - nonlinear[k]) / err,
            linear[k],
            (a - linear[k]) / err
        );
        assert!(err > 0.0 && err <= 1.5e-5, "a{} error {err}", k + 2);
        let allow = 3.0 * err + if k == 0 { a2_bias(s.system.n) } else { 0.0 };
        assert!(
            (a - nonlinear[k]).abs() < allow,
            "a{} = {a} +- {err} against the nonlinear hierarchy's {}",
            k + 2,
            nonlinear[k]
        );
    }
    std::fs::remove_dir_all(dir).ok();
}

/// A DSMC run stopped at a step and resumed from its checkpoints writes the same files as an
/// uninterrupted one, with discrete kicks and with the continuum thermostat.
#[test]
fn dsmc_resume_is_bit_for_bit() {
    for dt in ["1.0", "0"] {
        let s = scene(&[
            "name=dsmc-resume",
            "system.n=600",
            "relaxation.tau=4",
            "run.restitution=[0.8,0.9]",
            "run.tau=12",
            "sampling.steady_from_tau=6",
            "sampling.histogram_bins=20",
            "sampling.vdf_at_tau=[1.0,5.0]",
            "seeds.count=2",
            &format!("thermostat.dt={dt}"),
        ]);
        let whole = scratch(&format!("whole-{dt}"));
        run(&s, &whole);
        let split = scratch(&format!("split-{dt}"));
        let step = if dt == "0" { 5 } else { 150 };
        let ckpts = common::files::run_until_step(&s, &split, step);
        assert_eq!(ckpts, 4, "dt {dt}: every task should have a checkpoint");
        run_scene(&s, &split, &quiet(), Arc::new(Control::default()))
            .unwrap()
            .unwrap();
        for file in ["timeseries.csv", "vdf.csv", "vdf_tau.csv", "summary.json"] {
            assert_eq!(
                std::fs::read_to_string(whole.join(file)).unwrap(),
                std::fs::read_to_string(split.join(file)).unwrap(),
                "dt {dt}: {file} differs after resume"
            );
        }
        for d in [whole, split] {
            std::fs::remove_dir_all(d).ok();
        }
    }
}

/// `--set method=dsmc` on the quick scene (shortened; the window starts at tau = 60, after the
/// uniform initial gas, T = 1/12, has cooled to T_ss: from tau = 30 the e = 0.9 frequency was
/// still 1% low) runs end to end: every output and figure,
/// the method named in run.json, summary.json and summary.md, and the collision frequency of
/// Enskog's theory at the measured T_ss (omega_M (1 - a2/16)) within 1%.
#[test]
fn quick_scene_runs_under_dsmc() {
    let s = Scene::preset("quick")
        .unwrap()
        .with_overrides(&[
            "method=dsmc".into(),
            "run.tau=120".into(),
            "sampling.steady_from_tau=60".into(),
            "execution.backend=\"cpu\"".into(),
            "execution.threads=2".into(),
        ])
        .unwrap();
    let dir = scratch("quick");
    let runs = run(&s, &dir);
    assert_eq!(runs.len(), 3);
    for r in &runs {
        assert_eq!(r.method, Method::Dsmc);
        let t = r.t_ss.unwrap();
        let omega = theory::collision_frequency(0.02, t, r.a[0]);
        let measured = r.collisions_per_particle_per_time;
        assert!(
            (measured / omega - 1.0).abs() < 0.01,
            "e {}: omega {measured} against {omega}",
            r.e
        );
    }
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(md.contains("Method: DSMC"), "{md}");
    for f in [
        "timeseries.csv",
        "vdf.csv",
        "vdf_tau.csv",
        "figures/vdf_e0.80.png",
        "figures/sonine_vs_tau.png",
        "figures/tss_vs_e.png",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    std::fs::remove_dir_all(dir).ok();
}

/// The full check of issue 18 (docs/dsmc.md records its output): at e = 0.8, 0.85, 0.9,
/// 0.95, the continuum white-noise steady state with a2's standard error at most 1e-4, and
/// a2..a5 within 3 standard errors of the K = 8 hierarchy. The window, 2300 collisions per
/// particle: at 1300 the largest a2 error (e = 0.95, from 2 seeds) came out at 0.7-1.08e-4
/// from run to run, at the edge; 2300 scales it by 1 / sqrt(window) to about 0.8e-4. About 3
/// minutes on the 2-core machine: `cargo test --release --test dsmc four_e -- --ignored
/// --nocapture`.
#[test]
#[ignore]
fn sonine_coefficients_match_the_hierarchy_at_four_e() {
    let n = 100_000;
    let s = scene(&[
        "name=dsmc-hierarchy",
        &format!("system.n={n}"),
        "thermostat.dt=0",
        "relaxation.tau=20",
        "run.restitution=[0.8,0.85,0.9,0.95]",
        "run.tau=2500",
        "sampling.steady_from_tau=200",
        "seeds.count=2",
    ]);
    let dir = scratch("hierarchy");
    let runs = run(&s, &dir);
    let mut failures = Vec::new();
    for r in &runs {
        let e = r.e;
        let h = theory::white_noise_sonine(e);
        let (a, err) = (r.a, r.a_err);
        let heating = theory::heating_rate(0.001, n, NoiseLaw::Uniform);
        let balance = theory::steady_temperature(0.02, e, heating, a[0], a[1]);
        let t = r.t_ss.unwrap();
        println!(
            "| {e} | {t:.6} ± {:.6} | {:+.3}% | {} |",
            r.t_ss_err.unwrap(),
            100.0 * (t / balance - 1.0),
            (0..4)
                .map(|k| format!("{:.5} ± {:.5} ({:.5})", a[k], err[k], h[k]))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        if err[0] > 1e-4 {
            failures.push(format!("e {e}: a2 error {} above 1e-4", err[0]));
        }
        for k in 0..4 {
            let allow = 3.0 * err[k] + if k == 0 { a2_bias(n) } else { 0.0 };
            if (a[k] - h[k]).abs() >= allow {
                failures.push(format!(
                    "e {e}: a{} = {} +- {} against {}",
                    k + 2,
                    a[k],
                    err[k],
                    h[k]
                ));
            }
        }
    }
    std::fs::remove_dir_all(dir).ok();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
