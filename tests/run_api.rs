//! The run API in memory (src/run/protocol.rs, memory.rs, merge.rs): a scene run in memory gives
//! the very numbers of `granular run` (its task files and merge read back equal the in-memory
//! results), the driver stepped by hand and resumed from its checkpoint goes on bit for bit, and
//! observers see every sample.

use std::sync::Arc;

use anyhow::Result;
use granular::run::Sample;
use granular::run::protocol::relax;
use granular::run::{
    Control, Observer, RunOptions, Start, Stepped, TaskDriver, TaskResult, merge, run_in_memory,
    run_in_memory_with, run_scene, task_list,
};
use granular::scene::Scene;
use granular::stages::CpuStages;

fn tiny(overrides: &[&str]) -> Scene {
    let mut sets: Vec<String> = [
        "system.n=600",
        "relaxation.tau=2",
        "run.restitution=[0.8,0.9]",
        "run.tau=12",
        "sampling.steady_from_tau=4",
        "sampling.vdf_at_tau=[3]",
        "seeds.count=2",
        "execution.backend=\"cpu\"",
        "execution.threads=2",
    ]
    .map(String::from)
    .to_vec();
    sets.extend(overrides.iter().map(|s| s.to_string()));
    Scene::preset("quick")
        .unwrap()
        .with_overrides(&sets)
        .unwrap()
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("granular-runapi-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

/// Records the tau of every sample it sees.
#[derive(Default)]
struct Taus(Vec<f64>);

impl Observer for Taus {
    fn on_sample(&mut self, sample: &Sample, _: &TaskDriver) -> Result<()> {
        self.0.push(sample.tau);
        Ok(())
    }
}

#[test]
fn in_memory_equals_the_run_directory_heated_and_cooling() {
    for (name, scene) in [
        ("heated", tiny(&[])),
        (
            "cooling",
            tiny(&["thermostat.kind=\"none\"", "run.restitution=[0.5]"]),
        ),
    ] {
        let out = scratch(name);
        let opts = RunOptions {
            quiet: true,
            ..Default::default()
        };
        run_scene(&scene, &out, &opts, Arc::new(Control::default()))
            .unwrap()
            .expect("finished");
        let run = run_in_memory_with(&scene, |_| Taus::default()).unwrap();
        let read: Vec<TaskResult> = task_list(&scene)
            .into_iter()
            .map(|t| TaskResult::read(&out.join("tasks").join(t.dir_name()), t).unwrap())
            .collect();
        assert_eq!(read.len(), run.tasks.len());
        for ((file, mem), taus) in read.iter().zip(&run.tasks).zip(&run.observers) {
            let mut mem = mem.clone();
            // Wall time, and which task of the seed computed its relaxation, may differ.
            mem.run.wall_s = file.run.wall_s;
            mem.run.relaxation = file.run.relaxation;
            assert_eq!(file, &mem, "{name}: task {:?}", mem.task);
            let want: Vec<f64> = mem.samples.iter().map(|s| s.tau).collect();
            assert_eq!(taus.0, want, "{name}: the observer saw every sample");
        }
        let merged = merge(&scene, &read).unwrap();
        assert_eq!(merged, run.ensemble, "{name}: merge of the files");
        let summary: granular::formats::summary::Summary =
            granular::formats::read_json(&out.join("summary.json")).unwrap();
        assert_eq!(summary, run.ensemble.summary, "{name}: summary.json");
        std::fs::remove_dir_all(&out).ok();
    }
}

#[test]
fn a_driver_stepped_by_hand_resumes_from_its_checkpoint_bit_for_bit() {
    let scene = tiny(&["seeds.count=1", "run.restitution=[0.8]"]);
    let task = task_list(&scene)[0];
    let start = || Start::Relaxed {
        state: relax(&scene, task.seed, &mut |_| {}).unwrap(),
        relaxation_computed: true,
    };
    let stages = || Box::new(CpuStages::new(Some(1)).unwrap());
    let driver = |start| TaskDriver::new(&scene, task, start, stages(), "test".into());
    let whole = driver(start())
        .run(&mut ())
        .unwrap()
        .expect("no observer stops");

    let mut first = driver(start());
    while first.steps() < 5 {
        assert_eq!(first.step(&mut ()).unwrap(), Stepped::Advanced);
    }
    let resume = Start::Resume {
        state: first.state().clone(),
        progress: first.checkpoint(),
    };
    let resumed = driver(resume).run(&mut ()).unwrap().expect("finished");
    assert_eq!(resumed.samples, whole.samples);
    assert_eq!(resumed.vdf, whole.vdf);
    assert_eq!(resumed.run.steady, whole.run.steady);
    assert!(first.finish(&mut ()).is_err(), "not at its end");
}

#[test]
fn a_merge_refuses_a_missing_task() {
    let scene = tiny(&["run.tau=4", "sampling.steady_from_tau=1"]);
    let run = run_in_memory(&scene).unwrap();
    let err = merge(&scene, &run.tasks[1..]).unwrap_err().to_string();
    assert!(err.contains("has no result"), "{err}");
}
