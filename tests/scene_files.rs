//! Good and bad scene files (lumol style): every good file loads; every bad file is refused
//! with exactly the error text stored beside it in `<name>.err`, which names the field, the
//! value and what is allowed. `GRANULAR_BLESS=1 cargo test --release --test scene_files`
//! rewrites the .err files after a deliberate change of wording (review the diff).

use std::path::Path;

use granular::scene::Scene;

fn files(dir: &str) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn good_scenes_load() {
    let good = files("tests/scenes/good");
    assert!(good.len() >= 4);
    for p in good {
        let text = std::fs::read_to_string(&p).unwrap();
        let scene =
            Scene::from_toml(&text, "good").unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        // What we write, we read back to the same scene.
        assert_eq!(Scene::from_toml(&scene.to_toml(), "again").unwrap(), scene);
    }
}

#[test]
fn presets_are_the_files_in_scenes() {
    for (name, _) in granular::scene::PRESETS {
        let file = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/scenes/good")
            .join(format!("{name}.toml"));
        let text = std::fs::read_to_string(file).unwrap();
        assert_eq!(
            Scene::preset(name).unwrap(),
            Scene::from_toml(&text, name).unwrap()
        );
    }
}

#[test]
fn bad_scenes_are_refused_with_their_exact_error() {
    let bad = files("tests/scenes/bad");
    assert!(bad.len() >= 20, "only {} bad scene files", bad.len());
    let bless = std::env::var("GRANULAR_BLESS").is_ok();
    let mut failures = Vec::new();
    for p in bad {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&p).unwrap();
        let err = match Scene::from_toml(&text, &name) {
            Ok(_) => {
                failures.push(format!("{name}: accepted"));
                continue;
            }
            Err(e) => e.to_string(),
        };
        let expected_path = p.with_extension("err");
        if bless {
            std::fs::write(&expected_path, format!("{err}\n")).unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&expected_path).unwrap_or_default();
        if expected.trim_end() != err {
            failures.push(format!(
                "{name}:\n  expected: {}\n  got:      {err}",
                expected.trim_end()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn overrides_are_validated_and_name_the_field() {
    let quick = Scene::preset("quick").unwrap();
    let s = quick
        .with_overrides(&["system.n=20000".into(), "run.restitution=[0.7]".into()])
        .unwrap();
    assert_eq!(s.system.n, 20000);
    assert_eq!(s.run.restitution, vec![0.7]);
    let err = quick
        .with_overrides(&["thermostat.dt=-1".into()])
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "scene field `thermostat.dt` = -1 is out of range: a positive finite kick interval (default 1.0)"
    );
    let err = quick.with_overrides(&["system.nn=5".into()]).unwrap_err();
    assert!(err.to_string().starts_with("--set: "), "{err}");
    assert!(err.to_string().contains("unknown field `nn`"), "{err}");
    let err = quick.with_overrides(&["oops".into()]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "--set oops: expected key=value, e.g. --set system.n=20000"
    );
    assert_eq!(
        Scene::preset("fast").unwrap_err().to_string(),
        "unknown preset `fast`: the presets are quick, study, study-matched and cooling (or give a path to a .toml file)"
    );
}

/// A section that names only the fields it changes takes the documented defaults for the rest
/// (a `[sampling]` with only `steady_from_tau` was refused for a missing `interval_tau`).
#[test]
fn a_section_may_name_only_the_fields_it_changes() {
    let text = "version = 1\nname = \"t\"\n[system]\nn = 1000\ndensity = 0.02\n\
                [run]\nrestitution = [0.9]\ntau = 10.0\n[sampling]\nsteady_from_tau = 5.0\n\
                [thermostat]\ndt = 0.5\n[seeds]\ncount = 3\n";
    let s = Scene::from_toml(text, "partial").unwrap();
    let d = granular::scene::Sampling::default();
    assert_eq!(s.sampling.steady_from_tau, 5.0);
    assert_eq!(s.sampling.interval_tau, d.interval_tau);
    assert_eq!(s.sampling.histogram_bins, d.histogram_bins);
    let t = granular::scene::Thermostat::default();
    assert_eq!((s.thermostat.dt, s.thermostat.r), (0.5, t.r));
    assert_eq!((s.seeds.count, s.seeds.first), (3, 1));
}

/// Free cooling says when its box is too large for the homogeneous cooling state: never for
/// the `cooling` preset; for the study's box (L = 292) with the thermostat off, at e <= 0.9
/// (shear-instability lengths 209.6, 282.0 and 389.4 at e = 0.8, 0.9, 0.95), with the fix.
#[test]
fn free_cooling_warns_where_the_box_is_unstable() {
    use granular::run::homogeneity_warnings;
    assert!(homogeneity_warnings(&Scene::preset("cooling").unwrap()).is_empty());
    let mut study = Scene::preset("study").unwrap();
    assert!(homogeneity_warnings(&study).is_empty(), "heated: no limit");
    study.thermostat.kind = granular::scene::ThermostatKind::None;
    study.run.restitution = vec![0.8, 0.9, 0.95];
    let w = homogeneity_warnings(&study);
    assert_eq!(w.len(), 2, "{w:?}");
    assert_eq!(
        w[0],
        "free cooling at e = 0.8 in a box of L = 292.4 > L_c = 209.6: shear modes grow and the \
         gas leaves the homogeneous cooling state (its a_k are then not the HCS's); for the HCS \
         take N < 184160 at n = 0.02"
    );
    assert!(w[1].starts_with("free cooling at e = 0.9 in a box of L = 292.4 > L_c = 282.0"));
}
