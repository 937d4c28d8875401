//! A job array's tasks of one seed, started at once as separate processes (`granular run SCENE
//! --task K`, as Slurm starts them): the seed's relaxation runs once, in one of them, and every
//! task starts from the same relaxed state (the lock file of `relaxed/`, src/run/task.rs).

use std::path::PathBuf;
use std::process::Command;

use granular::formats::read_json;
use granular::formats::run::{Relaxation, RunJson};
use granular::scene::Scene;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("granular-array-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn tasks_of_one_seed_at_once_relax_it_once_and_share_the_state() {
    let e = [0.8, 0.85, 0.9, 0.95];
    // A relaxation long enough (~1 s) that the four processes overlap in it.
    let scene = Scene::preset("quick")
        .unwrap()
        .with_overrides(&[
            "name=array".into(),
            "system.n=4000".into(),
            "relaxation.tau=30".into(),
            format!("run.restitution={e:?}"),
            "run.tau=2".into(),
            "sampling.steady_from_tau=1".into(),
            "sampling.vdf_at_tau=[]".into(),
            "seeds.count=1".into(),
            "execution.backend=\"cpu\"".into(),
        ])
        .unwrap();
    let dir = scratch("run");
    let file = dir.join("array.toml");
    std::fs::write(&file, scene.to_toml()).unwrap();
    let out = dir.join("out");
    let children: Vec<_> = (0..e.len())
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_granular"))
                .arg("run")
                .arg(&file)
                .arg("--out")
                .arg(&out)
                .arg("--task")
                .arg(k.to_string())
                .arg("--threads")
                .arg("1")
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success(), "a task failed");
    }
    let mut computed = 0;
    let mut switch = Vec::new();
    for t in granular::run::task_list(&scene) {
        let path = out.join("tasks").join(t.dir_name()).join("run.json");
        let run: RunJson = read_json(&path).unwrap();
        match run.relaxation {
            Some(Relaxation::Computed) => computed += 1,
            Some(Relaxation::Read) => {}
            None => panic!("{}: no relaxation", path.display()),
        }
        switch.push(run.temperature_at_switch);
    }
    assert_eq!(computed, 1, "the seed's relaxation ran {computed} times");
    assert!(
        switch.iter().all(|&t| t.to_bits() == switch[0].to_bits()),
        "the tasks started from different states: {switch:?}"
    );
    assert!(out.join("relaxed").join("seed0001.ckpt").exists());
    std::fs::remove_dir_all(dir).ok();
}
