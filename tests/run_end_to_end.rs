//! A tiny scene end to end: outputs, job-array merge equal to the all-in-one run, resume equal
//! to an uninterrupted run (bit for bit), task indexing, refusals.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;

mod common;

use common::files::quiet;
use granular::run::{Control, RunOptions, merge::merge_dir, run_scene, task_list};
use granular::scene::Scene;

fn tiny() -> Scene {
    Scene::preset("quick")
        .unwrap()
        .with_overrides(&[
            "name=tiny".into(),
            "system.n=600".into(),
            "relaxation.tau=4".into(),
            "run.restitution=[0.8,0.9]".into(),
            "run.tau=12".into(),
            "sampling.steady_from_tau=6".into(),
            "sampling.histogram_bins=20".into(),
            "sampling.vdf_at_tau=[1.0,5.0]".into(),
            "seeds.count=2".into(),
            "execution.backend=\"cpu\"".into(),
            "execution.threads=2".into(),
        ])
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("granular-test-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    dir
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The merged files that must agree between two ways of running the same scene.
const MERGED: [&str; 5] = [
    "timeseries.csv",
    "vdf.csv",
    "vdf_tau.csv",
    "summary.json",
    "summary.md",
];

#[test]
fn tiny_scene_end_to_end_and_merge_of_tasks_equals_all_in_one() {
    let scene = tiny();
    let all = scratch("all");
    let summary = run_scene(&scene, &all, &quiet(), Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    assert!(summary.ends_with("summary.json"));
    for f in [
        "scene.toml",
        "timeseries.csv",
        "vdf.csv",
        "summary.json",
        "summary.md",
    ] {
        assert!(all.join(f).is_file(), "{f} missing");
    }
    assert!(
        !all.join("relaxed").exists(),
        "the merged run keeps the seeds' relaxed states"
    );
    let ts = read(&all.join("timeseries.csv"));
    assert_eq!(
        ts.lines().next().unwrap(),
        "e,tau,T_mean,T_err,a2_mean,a2_err,a3_mean,a3_err,a4_mean,a4_err,a5_mean,a5_err,seeds"
    );
    assert!(ts.lines().count() > 20);
    let tasks = task_list(&scene);
    for t in &tasks {
        let d = all.join("tasks").join(t.dir_name());
        let head = read(&d.join("timeseries.csv"));
        assert_eq!(
            head.lines().next().unwrap(),
            "step,t,tau,T,a2,a3,a4,a5,collisions"
        );
        assert!(d.join("run.json").is_file() && d.join("vdf.csv").is_file());
        assert!(
            !d.join("checkpoint.ckpt").exists(),
            "finished task keeps its checkpoint"
        );
    }
    for fig in [
        "temperature_semilog",
        "temperature_loglog",
        "vdf_e0.80",
        "vdf_e0.90",
        "sonine_vs_tau",
        "sonine_vs_e",
        "tss_vs_e",
    ] {
        for ext in ["png", "svg"] {
            let f = all.join("figures").join(format!("{fig}.{ext}"));
            assert!(
                std::fs::metadata(&f)
                    .map(|m| m.len() > 1000)
                    .unwrap_or(false),
                "{} missing or empty",
                f.display()
            );
        }
    }
    let snaps = read(&all.join("vdf_tau.csv"));
    assert_eq!(snaps.lines().next().unwrap(), "e,tau,x,f_mean,f_err");
    assert_eq!(
        snaps.lines().count(),
        1 + 2 * 2 * 20,
        "2 e x 2 snapshots x 20 bins"
    );
    let summary: granular::formats::summary::Summary =
        granular::formats::read_json(&all.join("summary.json")).unwrap();
    assert_eq!(summary.runs.len(), 2);
    for r in &summary.runs {
        assert!(r.t_ss.unwrap() > 0.0);
        assert!(r.a.iter().all(|a| a.is_finite()));
        assert!(r.theory.t_ss.unwrap() > 0.0);
    }

    // The same scene as a job array, one task at a time, then merged.
    let array = scratch("array");
    for k in 0..tasks.len() {
        let opts = RunOptions {
            task: Some(k),
            ..quiet()
        };
        assert!(
            run_scene(&scene, &array, &opts, Arc::new(Control::default()))
                .unwrap()
                .is_none()
        );
    }
    assert!(
        array.join("relaxed").is_dir(),
        "the tasks share no relaxed state"
    );
    merge_dir(&array).unwrap();
    assert!(!array.join("relaxed").exists());
    for f in MERGED {
        assert_eq!(
            read(&all.join(f)),
            read(&array.join(f)),
            "{f} differs between job array and all-in-one run"
        );
    }

    // A finished run is not overwritten without --force.
    let err = run_scene(&scene, &all, &quiet(), Arc::new(Control::default())).unwrap_err();
    assert!(
        err.to_string()
            .contains("holds a finished run (summary.json); use --force"),
        "{err}"
    );
    let err = run_scene(
        &scene,
        &scratch("range"),
        &RunOptions {
            task: Some(4),
            ..quiet()
        },
        Arc::new(Control::default()),
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "--task 4 is out of range: this scene has 4 tasks (0 to 3: 2 seeds x 2 values of e)"
    );
    for d in [all, array] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn resumed_run_equals_uninterrupted_bit_for_bit() {
    let scene = tiny();
    let whole = scratch("whole");
    run_scene(&scene, &whole, &quiet(), Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    let split = scratch("split");
    let ckpts = common::files::run_until_step(&scene, &split, 150);
    assert_eq!(
        ckpts, 4,
        "every task should have stopped at step 150 with a checkpoint"
    );
    run_scene(&scene, &split, &quiet(), Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    for f in MERGED {
        assert_eq!(
            read(&whole.join(f)),
            read(&split.join(f)),
            "{f} differs after resume"
        );
    }
    for t in task_list(&scene) {
        let a = read(
            &whole
                .join("tasks")
                .join(t.dir_name())
                .join("timeseries.csv"),
        );
        let b = read(
            &split
                .join("tasks")
                .join(t.dir_name())
                .join("timeseries.csv"),
        );
        assert_eq!(a, b, "task {} differs after resume", t.dir_name());
    }
    for d in [whole, split] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn task_indexing_covers_every_seed_and_e_once() {
    let scene = Scene::preset("study").unwrap();
    let tasks = scene.tasks();
    assert_eq!(tasks.len(), 50 * 4);
    let mut seen = std::collections::BTreeSet::new();
    for t in &tasks {
        assert!(seen.insert(*t), "task {t:?} twice");
    }
    for s in 1..=50 {
        for e in 0..4 {
            assert!(seen.contains(&(s, e)));
        }
    }
}

#[test]
fn a_damaged_checkpoint_is_refused_and_nothing_is_lost() {
    let scene = tiny();
    let dir = scratch("damaged");
    let stop = Control::default();
    stop.stop_at_step.store(60, Ordering::Relaxed);
    run_scene(&scene, &dir, &quiet(), Arc::new(stop)).unwrap();
    let t = &task_list(&scene)[0];
    let ckpt = dir.join("tasks").join(t.dir_name()).join("checkpoint.ckpt");
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&ckpt, &bytes).unwrap();
    let err = run_scene(&scene, &dir, &quiet(), Arc::new(Control::default())).unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("checksum mismatch (truncated or edited)"),
        "{msg}"
    );
    assert_eq!(
        msg.matches("task seed").count(),
        1,
        "the task named once: {msg}"
    );
    assert!(
        ckpt.exists(),
        "the damaged checkpoint must be left for inspection"
    );
    assert!(dir.join("scene.toml").exists());
    std::fs::write(&ckpt, &bytes[..100]).unwrap();
    let err = run_scene(&scene, &dir, &quiet(), Arc::new(Control::default())).unwrap_err();
    assert!(format!("{err:#}").contains("is unusable"), "{err:#}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn accuracy_sweep_writes_its_table_and_figure() {
    let base = tiny().with_overrides(&["seeds.count=2".into()]).unwrap();
    let dir = scratch("accuracy");
    let opts = granular::accuracy::AccuracyOptions {
        restitution: vec![0.8],
        kicks_per_free_time: vec![10.0, 1.0],
        settle_tau: 2.0,
        window_tau: 6.0,
        ..Default::default()
    };
    let rows = granular::accuracy::run(&base, &opts, &dir).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].kicks_per_free_time, 10.0, "finest first");
    assert_eq!(rows[0].t_bias_vs_fine, 0.0);
    let back = granular::accuracy::read_csv(&dir.join("accuracy.csv")).unwrap();
    assert_eq!(back.len(), 2);
    assert_eq!(back[1].t_ss, rows[1].t_ss, "CSV round-trips the numbers");
    // One row per point and seed, the point's T_ss their mean.
    let seeds =
        granular::accuracy::read_accuracy_seeds_csv(&dir.join("accuracy_seeds.csv")).unwrap();
    assert_eq!(seeds.len(), 4);
    for (k, row) in rows.iter().enumerate() {
        let of_point = &seeds[2 * k..2 * k + 2];
        let first = base.seeds.first;
        assert_eq!([of_point[0].seed, of_point[1].seed], [first, first + 1]);
        assert!(
            of_point
                .iter()
                .all(|s| s.kicks_per_free_time == row.kicks_per_free_time)
        );
        let mean = (of_point[0].t_ss + of_point[1].t_ss) / 2.0;
        assert!(
            (mean / row.t_ss - 1.0).abs() < 1e-12,
            "{mean} vs {}",
            row.t_ss
        );
    }
    assert!(std::fs::metadata(dir.join("accuracy.png")).unwrap().len() > 1000);
    assert!(dir.join("accuracy_fit.json").exists());
    std::fs::remove_dir_all(dir).ok();
}

/// The N axis at fixed samples: N x window x seeds is the same for every N.
#[test]
fn accuracy_n_sweep_keeps_the_samples_fixed() {
    let opts = granular::accuracy::AccuracyOptions {
        window_tau: 20.0,
        samples: Some(1e6),
        ..Default::default()
    };
    for (n, seeds) in [(1000, 50), (10_000, 5), (100_000, 1), (500_000, 1)] {
        let (s, w) = opts.seeds_and_window(n, 3);
        assert_eq!(s, seeds, "N = {n}");
        assert!((n as f64 * w * s as f64 - 1e6).abs() < 1e-6, "N = {n}");
    }
    assert_eq!(
        granular::accuracy::AccuracyOptions::default().seeds_and_window(10, 3),
        (3, 0.0)
    );
}

#[test]
fn checkpoints_of_another_scene_or_format_are_refused() {
    use granular::run::checkpoint;
    let scene = tiny();
    let state = granular::init::initial_state(&scene.init_config(1)).unwrap();
    let dir = scratch("ckpt-kinds");
    let path = dir.join("c.ckpt");
    checkpoint::save(&path, &scene.to_toml(), &state, &7u32).unwrap();
    let (back, p): (_, u32) = checkpoint::load(&path, &scene.to_toml()).unwrap();
    assert_eq!(
        (back, p),
        (state.clone(), 7),
        "a checkpoint round-trips exactly"
    );
    // Another scene.
    let other = scene.with_overrides(&["run.tau=13".into()]).unwrap();
    let err = checkpoint::load::<u32>(&path, &other.to_toml())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("was written by a different scene than the one given"),
        "{err}"
    );
    // Another format version, with a valid checksum.
    let mut bytes = std::fs::read(&path).unwrap();
    let other_format = checkpoint::FORMAT + 1;
    bytes[8..12].copy_from_slice(&other_format.to_le_bytes());
    let n = bytes.len();
    let crc = crc32fast::hash(&bytes[..n - 4]);
    bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let err = checkpoint::load::<u32>(&path, &scene.to_toml())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&format!(
            "format version {other_format}, this build reads {}",
            checkpoint::FORMAT
        )),
        "{err}"
    );
    // A resume of a run directory under another scene is refused before anything is touched.
    let run_dir = scratch("ckpt-scene");
    let stop = Control::default();
    stop.stop_at_step.store(30, Ordering::Relaxed);
    run_scene(&scene, &run_dir, &quiet(), Arc::new(stop)).unwrap();
    let err = run_scene(&other, &run_dir, &quiet(), Arc::new(Control::default()))
        .unwrap_err()
        .to_string();
    assert!(err.contains("holds a run of a different scene"), "{err}");
    for d in [dir, run_dir] {
        std::fs::remove_dir_all(d).ok();
    }
}
