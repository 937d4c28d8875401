//! The file formats (src/formats): each written then read back equals itself; the files of the
//! build before these definitions (tests/formats/) still read, and are written again to the
//! very same bytes; the merge reports seeds of unequal length instead of cutting them silently.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use granular::bench::{BenchMode, CostUnit, EngineBenchRow, EngineKind, Versus, VersusRow};
use granular::engine::{PhaseTimes, Regime};
use granular::formats::bench::{AccuracyRow, BenchRow, read_accuracy_csv, write_accuracy_csv};
use granular::formats::run::{EngineCounters, Relaxation, RunJson, Steady};
use granular::formats::summary::Summary;
use granular::formats::{json_text, read_json};
use granular::run::merge::merge_dir;
use granular::run::{Control, RunOptions, run_scene};
use granular::scene::Scene;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/formats")
        .join(name)
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("formats")
        .join(name);
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A file of the build before the typed formats reads, and its type writes it again to the
/// same bytes: the writer's output has not changed.
fn same_bytes<T: serde::Serialize + serde::de::DeserializeOwned>(name: &str) -> T {
    let path = fixture(name);
    let value: T = read_json(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(json_text(&value).unwrap(), text, "{name} written again");
    value
}

#[test]
fn run_json_of_the_earlier_build_reads_and_writes_the_same_bytes() {
    let run: RunJson = same_bytes("run_synchronised.json");
    assert_eq!((run.seed, run.e, run.n), (2, 0.9, 2000));
    assert_eq!(run.relaxation, Some(Relaxation::Read));
    assert!(matches!(
        run.engine,
        EngineCounters::Synchronised {
            last_regime: Some(Regime::Sweep),
            near_list_rebuilds: Some(_),
            ..
        }
    ));
    assert!(run.steady.samples > 0 && run.steady.temperature > 0.0);
    let run: RunJson = same_bytes("run_swept.json");
    assert!(
        matches!(run.engine, EngineCounters::SweptBox { calls, substeps, .. } if calls > 0 && substeps > 0),
        "{:?}",
        run.engine
    );
}

#[test]
fn summaries_of_the_earlier_build_read_and_write_the_same_bytes() {
    let s: Summary = same_bytes("summary_heated.json");
    assert_eq!(s.runs.len(), 3);
    assert!(
        s.runs
            .iter()
            .all(|r| r.heated && r.t_ss.is_some() && r.warnings.is_empty())
    );
    assert_eq!(s.run(0.9).map(|r| r.seeds), Some(2));
    let s: Summary = same_bytes("summary_cooling.json");
    assert!(s.free_cooling() && s.runs[0].haff_slope.is_some());
}

/// A run.json as the first builds wrote it: no `backend_choice`, no `relaxation`, the engine's
/// counters without the `engine` tag (every task ran on the synchronised engine).
#[test]
fn run_json_without_the_later_fields_reads() {
    let run: RunJson = read_json(&fixture("run_untagged_engine.json")).unwrap();
    assert_eq!(run.backend_choice, "");
    assert_eq!(run.relaxation, None);
    assert_eq!(
        run.engine,
        EngineCounters::Synchronised {
            last_regime: None,
            substeps: 1309,
            escapes: 3638,
            pair_tests: 10267447,
            near_list_rebuilds: None,
        }
    );
    // Written again it reads the same, without the fields the file lacked (but the tag).
    let text = json_text(&run).unwrap();
    assert_eq!(serde_json::from_str::<RunJson>(&text).unwrap(), run);
    for absent in ["\"relaxation\": \"", "last_regime", "near_list_rebuilds"] {
        assert!(!text.contains(absent), "{absent} in {text}");
    }
}

#[test]
fn unknown_fields_are_refused_with_their_name() {
    let text = std::fs::read_to_string(fixture("run_synchronised.json")).unwrap();
    for (edit, name) in [
        (text.replacen("\"seed\":", "\"sead\":", 1), "sead"),
        (
            text.replacen("\"escapes\":", "\"crossings\":", 1),
            "crossings",
        ),
        (text.replacen("\"samples\":", "\"sample\":", 1), "sample"),
    ] {
        let err = serde_json::from_str::<RunJson>(&edit)
            .unwrap_err()
            .to_string();
        assert!(err.contains(name), "{name}: {err}");
    }
    let dir = scratch("unknown");
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(fixture("summary_heated.json")).unwrap();
    std::fs::write(&path, text.replacen("\"heated\":", "\"heat\":", 1)).unwrap();
    let err = format!("{:#}", read_json::<Summary>(&path).unwrap_err());
    assert!(
        err.contains("summary.json:") && err.contains("heat"),
        "{err}"
    );
}

/// JSON has no NaN: serde writes `null`, and the formats read it back as NaN.
#[test]
fn nan_is_written_null_and_read_back_nan() {
    let steady = Steady {
        samples: 0,
        temperature: f64::NAN,
        temperature_err: f64::NAN,
        a: [f64::NAN, 1.0, 2.0, 3.0],
        a_err: [f64::NAN; 4],
        collisions_per_particle_per_time: f64::NAN,
    };
    let text = json_text(&steady).unwrap();
    assert!(text.contains("\"temperature\": null"), "{text}");
    let back: Steady = serde_json::from_str(&text).unwrap();
    assert!(back.temperature.is_nan() && back.collisions_per_particle_per_time.is_nan());
    assert_eq!(back.a[1..], [1.0, 2.0, 3.0]);
    assert!(back.a[0].is_nan() && back.a_err.iter().all(|x| x.is_nan()));
}

fn phases() -> PhaseTimes {
    PhaseTimes {
        plan: 0.5,
        rebuild: 1.5,
        sweep: 2.25,
        events: 3.0,
        write_back: 0.125,
    }
}

fn engine_row(engine: EngineKind) -> EngineBenchRow {
    let synced = engine == EngineKind::Synced;
    let only = |on: bool, x: u64| on.then_some(x);
    EngineBenchRow {
        n: 1000,
        density: 0.005,
        mode: BenchMode::Kicked,
        engine,
        cell_width: (!synced).then_some(2.0),
        reach: (engine == EngineKind::Swept).then_some(2.0),
        threads: 1,
        collisions: 12345,
        us_per_collision: 1.25,
        ns_per_particle_step: Some(80.5),
        ns_per_particle_step_with_kick: Some(90.25),
        steps: 20,
        restitution: Some(0.8),
        stages: Some("cpu".into()),
        kicks_per_free_time: Some(40.0),
        regime: synced.then_some(Regime::NearList),
        rebuilds_per_step: synced.then_some(0.5),
        substeps: only(engine != EngineKind::FreeFlight, 30),
        calls: only(engine != EngineKind::Synced, 20),
        escapes: only(synced, 7),
        crossings: only(engine == EngineKind::FreeFlight, 800),
        truncations: only(engine == EngineKind::Swept, 3),
        pair_tests_per_collision: 30.5,
        entries_per_particle_substep: (engine == EngineKind::Swept).then_some(4.5),
        phase_ns_per_particle_step: synced.then(phases),
        phase_us_per_collision: None,
        temperature: 0.028,
        kick_dt: Some(1.0),
        wall_s: 0.75,
    }
}

#[test]
fn bench_rows_round_trip() {
    for engine in [
        EngineKind::Synced,
        EngineKind::FreeFlight,
        EngineKind::Swept,
    ] {
        let row = engine_row(engine);
        let line = serde_json::to_string(&row).unwrap();
        assert_eq!(EngineBenchRow::from_json(&line).unwrap(), row, "{line}");
        // A line from before the density field was the study's density.
        let old = line.replace("\"density\":0.005,", "");
        assert_ne!(old, line);
        assert_eq!(EngineBenchRow::from_json(&old).unwrap().density, 0.02);
    }
    let row = VersusRow {
        n: 1000,
        mode: BenchMode::Elastic,
        engine: EngineKind::Synced,
        threads: 1,
        versus: Versus::Regime(Regime::Sweep),
        unit: CostUnit::UsPerCollision,
        cost: 1.5,
        versus_cost: 1.75,
        ratio: 1.75 / 1.5,
        round_ratio_median: 1.125,
        round_ratio_quartiles: [1.0, 1.25],
        stages_ns_per_particle_step: None,
        regime: Some(Regime::NearList),
        versus_regime: Some(Regime::Sweep),
        rounds: 8,
        collisions: 100,
        versus_collisions: 100,
    };
    let line = serde_json::to_string(&row).unwrap();
    assert!(
        line.contains(r#""versus":{"parameter":"regime","value":"sweep"}"#),
        "{line}"
    );
    assert_eq!(serde_json::from_str::<VersusRow>(&line).unwrap(), row);
    let row = BenchRow {
        stage: "kick".into(),
        backend: "cpu".into(),
        n: 3000,
        threads: 1,
        ms: 0.125,
        transfers: true,
        device: "cpu (f64)".into(),
    };
    assert_eq!(serde_json::from_str::<BenchRow>(&row.json()).unwrap(), row);
}

/// The engine rows of the build before the named counters: `escapes` held the free-flight
/// engine's crossings and the swept-box engine's truncations, `substeps` the free-flight
/// engine's calls; read, each count is under its own name.
#[test]
fn engine_rows_of_the_earlier_build_read_with_each_count_named() {
    let text = std::fs::read_to_string(fixture("bench_engine.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let (rows, versus) = lines.split_at(6);
    for line in rows {
        let old: serde_json::Value = serde_json::from_str(line).unwrap();
        let (escapes, substeps) = (old["escapes"].as_u64(), old["substeps"].as_u64());
        let row = EngineBenchRow::from_json(line).unwrap();
        let moved = match row.engine {
            EngineKind::Synced => (row.escapes, row.substeps),
            EngineKind::FreeFlight => (row.crossings, row.calls),
            EngineKind::Swept => (row.truncations, row.substeps),
        };
        assert_eq!(moved, (escapes, substeps), "{line}");
        let others = [row.escapes, row.crossings, row.truncations];
        assert_eq!(others.iter().flatten().count(), 1, "{line}");
    }
    let row: VersusRow = serde_json::from_str(versus[0]).unwrap();
    assert_eq!(row.versus, Versus::Reach(3.0));
    assert_eq!(row.collisions, row.versus_collisions);
}

fn accuracy_row(noise: &str, dt: f64) -> AccuracyRow {
    AccuracyRow {
        backend: "cpu".into(),
        e: 0.8,
        kicks_per_free_time: 10.0,
        dt,
        n: 1000,
        seeds: 2,
        window: 50.0,
        noise: noise.into(),
        t_ss: 0.0286,
        t_ss_err: 1e-4,
        t_theory: 0.02835,
        a2: -0.009,
        a2_err: 4e-4,
        a3: -0.003,
        a3_err: 4e-4,
        a2_theory: -0.0094,
        a3_theory: -0.0034,
        t_bias_vs_fine: 0.001,
        a2_bias_vs_fine: -1e-4,
        t_rel_err_at_study: 2e-5,
        a2_err_at_study: 1e-5,
        a3_err_at_study: 1e-5,
        wall_s: 1.5,
        us_per_particle_tau: 12.5,
    }
}

#[test]
fn accuracy_csv_round_trips_and_old_files_read() {
    let dir = scratch("accuracy");
    let rows = vec![accuracy_row("uniform", 4.0), accuracy_row("matched", 13.5)];
    let path = dir.join("accuracy.csv");
    write_accuracy_csv(&path, &rows).unwrap();
    assert_eq!(read_accuracy_csv(&path).unwrap(), rows);
    // Every CSV of docs/accuracy, those before the `noise` column included.
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/accuracy");
    let mut read = 0;
    for f in std::fs::read_dir(docs).unwrap() {
        let f = f.unwrap().path();
        if f.extension().is_some_and(|x| x == "csv") {
            assert!(
                !read_accuracy_csv(&f).unwrap().is_empty(),
                "{}",
                f.display()
            );
            read += 1;
        }
    }
    assert!(read >= 5, "{read} CSV files");
}

/// A tiny run of two seeds at one e, its tasks' files then edited.
fn tiny_run(name: &str) -> PathBuf {
    let scene = Scene::preset("quick")
        .unwrap()
        .with_overrides(&[
            format!("name={name}"),
            "system.n=500".into(),
            "relaxation.tau=2".into(),
            "run.restitution=[0.9]".into(),
            "run.tau=12".into(),
            "sampling.steady_from_tau=4".into(),
            "sampling.vdf_at_tau=[2]".into(),
            "sampling.histogram_bins=10".into(),
            "seeds.count=2".into(),
            "execution.backend=\"cpu\"".into(),
            "execution.threads=2".into(),
        ])
        .unwrap();
    let out = scratch(name);
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    let summary = run_scene(&scene, &out, &opts, Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    // The run's own files read back and write again to the same bytes.
    let s: Summary = read_json(&summary).unwrap();
    let text = std::fs::read_to_string(&summary).unwrap();
    assert_eq!(json_text(&s).unwrap(), text);
    assert!(s.runs[0].warnings.is_empty());
    for t in granular::run::task_list(&s.scene) {
        let path = out.join("tasks").join(t.dir_name()).join("run.json");
        let run: RunJson = read_json(&path).unwrap();
        assert_eq!(
            json_text(&run).unwrap(),
            std::fs::read_to_string(&path).unwrap()
        );
    }
    out
}

/// Drop the last `k` lines of a task's file.
fn cut(path: &Path, k: usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let kept = lines[..lines.len() - k].join("\n") + "\n";
    std::fs::write(path, kept).unwrap();
}

/// Seeds of unequal length: the ensemble over the rows all have, and a warning naming the
/// seeds and their lengths in summary.json and summary.md (the merge before this cut them
/// silently). Histograms of unequal bins are refused.
#[test]
fn merge_reports_seeds_of_unequal_length() {
    let out = tiny_run("unequal");
    let task = |seed: u64| out.join("tasks").join(format!("seed{seed:04}_e0.900"));
    let rows = |p: &Path| std::fs::read_to_string(p).unwrap().lines().count() - 1;
    let full = rows(&task(1).join("timeseries.csv"));
    assert_eq!(
        full,
        rows(&task(2).join("timeseries.csv")),
        "equal to begin with"
    );
    cut(&task(2).join("timeseries.csv"), 3);
    merge_dir(&out).unwrap();
    let s: Summary = read_json(&out.join("summary.json")).unwrap();
    let lengths = format!("seed 1: {full}, seed 2: {}", full - 3);
    assert_eq!(s.runs[0].warnings.len(), 1, "{:?}", s.runs[0].warnings);
    let w = &s.runs[0].warnings[0];
    assert!(w.contains("timeseries.csv") && w.contains(&lengths), "{w}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("Warning: ") && md.contains(&lengths), "{md}");
    assert_eq!(rows(&out.join("timeseries.csv")), full - 3);
    // The steady state comes from each task's run.json, whole: the same as with equal seeds.
    assert!(s.runs[0].t_ss.unwrap() > 0.0);

    cut(&task(1).join("vdf.csv"), 2);
    let err = format!("{:#}", merge_dir(&out).unwrap_err());
    assert!(
        err.contains("vdf.csv") && err.contains("seed 1: 8, seed 2: 10"),
        "{err}"
    );
}
