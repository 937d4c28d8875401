//! Particle snapshots in extended XYZ (`sampling.snapshot_at_tau`, `snapshot_at_end`,
//! `snapshot_gzip`): the files are read back with a minimal parser written here, independent of
//! `granular::snapshot`, and checked against the state (wrapped positions bit for bit, ids,
//! centre-of-mass velocities), against the run's time series, across gzip and across a resume.

mod common;

use std::collections::{BTreeMap, HashSet};
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;

use common::files::{png_stats, quiet};
use granular::formats::files::read_csv_rows;
use granular::formats::series::TimeseriesRow;
use granular::init::initial_state;
use granular::run::{Control, run_scene, task_list};
use granular::scene::Scene;
use granular::snapshot::{FrameInfo, read_xyz, write_xyz};

fn tiny(extra: &[&str]) -> Scene {
    let mut sets: Vec<String> = [
        "name=tiny-snap",
        "system.n=600",
        "relaxation.tau=4",
        "run.restitution=[0.8,0.9]",
        "run.tau=12",
        "sampling.steady_from_tau=6",
        "sampling.histogram_bins=20",
        "sampling.vdf_at_tau=[]",
        "seeds.count=1",
        "execution.backend=\"cpu\"",
        "execution.threads=2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    Scene::preset("quick")
        .unwrap()
        .with_overrides(&sets)
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("snapshots")
        .join(name);
    std::fs::remove_dir_all(&dir).ok();
    dir
}

/// One frame as parsed here: the header's key=value pairs and the particle lines.
struct Parsed {
    n: usize,
    header: BTreeMap<String, String>,
    species: Vec<String>,
    pos: Vec<[f64; 3]>,
    vel: Vec<[f64; 3]>,
}

impl Parsed {
    fn num(&self, key: &str) -> f64 {
        self.header[key].parse().unwrap()
    }

    /// The box side from `Lattice`, which must be the cube `L 0 0 0 L 0 0 0 L`.
    fn box_length(&self) -> f64 {
        let l: Vec<f64> = self.header["Lattice"]
            .split(' ')
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(l.len(), 9);
        assert_eq!(
            [l[1], l[2], l[3], l[5], l[6], l[7]],
            [0.0; 6],
            "off-diagonal lattice"
        );
        assert!(l[0] == l[4] && l[4] == l[8] && l[0] > 0.0);
        l[0]
    }
}

/// A minimal extended XYZ reader: count line, a header of `key=value` and `key="quoted value"`
/// pairs, then N lines of `species x y z vx vy vz`, and nothing after them.
fn parse(text: &str) -> Parsed {
    let lines: Vec<&str> = text.split('\n').collect();
    let n: usize = lines[0].parse().expect("line 1 is N");
    let mut header = BTreeMap::new();
    let mut rest = lines[1];
    while !rest.is_empty() {
        let (key, after) = rest.split_once('=').expect("key=value");
        let (value, after) = match after.strip_prefix('"') {
            Some(q) => {
                let (v, a) = q.split_once('"').expect("closing quote");
                (v, a)
            }
            None => after.split_once(' ').unwrap_or((after, "")),
        };
        assert!(
            header.insert(key.to_string(), value.to_string()).is_none(),
            "{key} twice"
        );
        rest = after.trim_start_matches(' ');
    }
    assert_eq!(lines.len(), n + 3, "N lines, then the final newline only");
    assert_eq!(lines[n + 2], "");
    let (mut species, mut pos, mut vel) = (Vec::new(), Vec::new(), Vec::new());
    for line in &lines[2..n + 2] {
        let f: Vec<&str> = line.split(' ').collect();
        assert_eq!(f.len(), 7, "{line}");
        let x: Vec<f64> = f[1..].iter().map(|s| s.parse().unwrap()).collect();
        species.push(f[0].to_string());
        pos.push([x[0], x[1], x[2]]);
        vel.push([x[3], x[4], x[5]]);
    }
    Parsed {
        n,
        header,
        species,
        pos,
        vel,
    }
}

fn read_text(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if path.extension().is_some_and(|e| e == "gz") {
        let mut s = String::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_string(&mut s)
            .unwrap();
        s
    } else {
        String::from_utf8(bytes).unwrap()
    }
}

/// Format-level checks every snapshot must pass: header, N, box, positions in [0, L), one
/// species, velocities summing to ~0 (the centre-of-mass frame).
fn check_frame(p: &Parsed, n: usize, length: f64, e: f64) {
    assert_eq!(p.n, n);
    assert_eq!(p.pos.len(), n);
    assert_eq!(
        p.header["Properties"], "species:S:1:pos:R:3:velo:R:3",
        "Properties"
    );
    assert_eq!(p.header["pbc"], "T T T");
    assert_eq!(p.box_length(), length);
    assert_eq!(p.num("e"), e);
    assert!(p.num("Time").is_finite() && p.num("tau") >= 0.0);
    assert!(p.species.iter().all(|s| s == "X"));
    for x in &p.pos {
        for &c in x {
            assert!(
                (0.0..length).contains(&c),
                "position {c} outside [0, {length})"
            );
        }
    }
    let vmax = p
        .vel
        .iter()
        .flat_map(|v| v.iter())
        .fold(0.0f64, |m, c| m.max(c.abs()));
    assert!(vmax > 0.0);
    for k in 0..3 {
        let sum: f64 = p.vel.iter().map(|v| v[k]).sum();
        assert!(
            sum.abs() < 1e-12 * n as f64 * vmax,
            "COM velocity component {k}: sum {sum} with max |v| {vmax}"
        );
    }
}

#[test]
fn written_frame_is_the_state_by_id_wrapped_and_in_the_com_frame() {
    let scene = tiny(&[]);
    let mut state = initial_state(&scene.init_config(3)).unwrap();
    let n = state.len();
    let l = state.bbox.length;
    // Another slot order (as the engine's cell sort leaves it), a drift to remove, and a few
    // particles outside the box as between step boundaries.
    let perm: Vec<usize> = (0..n).map(|i| (i * 7 + 3) % n).collect();
    assert_eq!(perm.iter().collect::<HashSet<_>>().len(), n);
    state.pos = perm.iter().map(|&i| state.pos[i]).collect();
    state.vel = perm.iter().map(|&i| state.vel[i]).collect();
    state.id = perm.iter().map(|&i| state.id[i]).collect();
    for v in &mut state.vel {
        v[0] += 0.375;
        v[2] -= 1.25;
    }
    state.pos[5][0] -= l;
    state.pos[6][1] += l;
    state.pos[7][2] = -1e-300;
    let info = FrameInfo {
        time: 12.375,
        tau: 7.0 / 3.0,
        restitution: 0.85,
        velocity_unit: 1.0,
    };
    let dir = scratch("unit");
    let path = dir.join("frame.xyz");
    write_xyz(&path, &state, &info).unwrap();
    let text = read_text(&path);
    let p = parse(&text);
    check_frame(&p, n, l, 0.85);
    assert_eq!(p.num("Time"), 12.375);
    assert_eq!(p.num("tau"), 7.0 / 3.0, "header numbers round-trip");

    // Line k is particle id k: every id once, the wrapped position bit for bit, the velocity
    // minus the mean.
    let mut mean = [0.0; 3];
    for v in &state.vel {
        for (m, c) in mean.iter_mut().zip(v) {
            *m += c / n as f64;
        }
    }
    let mut seen = vec![false; n];
    for (slot, &id) in state.id.iter().enumerate() {
        let id = id as usize;
        assert!(!seen[id], "id {id} twice");
        seen[id] = true;
        for (k, m) in mean.iter().enumerate() {
            let mut w = state.pos[slot][k].rem_euclid(l);
            if w == l {
                w = 0.0;
            }
            assert_eq!(p.pos[id][k].to_bits(), w.to_bits(), "id {id} axis {k}");
            let v = state.vel[slot][k] - m;
            assert!(
                (p.vel[id][k] - v).abs() <= 1e-14 * (1.0 + v.abs()),
                "id {id} axis {k}: {} vs {v}",
                p.vel[id][k]
            );
        }
    }
    assert!(seen.iter().all(|&s| s));
    assert_eq!(p.pos[state.id[7] as usize][2], 0.0, "-1e-300 wraps to 0");

    // The library's own reader gives the same numbers, and gzip the same text.
    let frame = read_xyz(&path).unwrap();
    assert_eq!(frame.pos, p.pos);
    assert_eq!(frame.vel, p.vel);
    assert_eq!((frame.box_length, frame.info), (l, info));
    let gz = dir.join("frame.xyz.gz");
    write_xyz(&gz, &state, &info).unwrap();
    assert_eq!(
        &std::fs::read(&gz).unwrap()[..2],
        &[0x1f, 0x8b],
        "gzip magic"
    );
    assert_eq!(read_text(&gz), text);
    assert_eq!(read_xyz(&gz).unwrap(), frame);

    // Free cooling's velocity unit scales the velocities written.
    let scaled = FrameInfo {
        velocity_unit: 0.5,
        ..info
    };
    write_xyz(&path, &state, &scaled).unwrap();
    let half = parse(&read_text(&path));
    assert_eq!(half.pos, p.pos);
    for (a, b) in half.vel.iter().zip(&p.vel) {
        for k in 0..3 {
            assert!((a[k] - 0.5 * b[k]).abs() <= 1e-15 * (1.0 + b[k].abs()));
        }
    }
    std::fs::remove_dir_all(dir).ok();
}

/// The snapshot files of a task directory, sorted by name.
fn snapshot_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with("snapshot") || n.starts_with('.'))
        .collect();
    v.sort();
    v
}

#[test]
fn tiny_run_writes_snapshots_at_the_first_sample_past_each_tau_and_at_the_end() {
    let scene = tiny(&[
        "sampling.snapshot_at_tau=[5.0,0.0,2.5]",
        "sampling.snapshot_at_end=true",
    ]);
    let out = scratch("run");
    run_scene(&scene, &out, &quiet(), Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    let n = scene.system.n;
    let l = (n as f64 / scene.system.density).cbrt();
    for t in task_list(&scene) {
        let dir = out.join("tasks").join(t.dir_name());
        assert_eq!(
            snapshot_files(&dir),
            [
                "snapshot_end.xyz",
                "snapshot_tau0.xyz",
                "snapshot_tau2.5.xyz",
                "snapshot_tau5.xyz"
            ],
            "one file per value, no temporaries left"
        );
        // (t, tau) of every sample in the task's time series.
        let rows: Vec<(f64, f64)> = read_csv_rows::<TimeseriesRow>(&dir.join("timeseries.csv"))
            .unwrap()
            .iter()
            .map(|r| (r.t, r.tau))
            .collect();
        let mut last_time = -1.0;
        for (name, at) in [
            ("snapshot_tau0.xyz", 0.0),
            ("snapshot_tau2.5.xyz", 2.5),
            ("snapshot_tau5.xyz", 5.0),
            ("snapshot_end.xyz", scene.run.tau),
        ] {
            let p = parse(&read_text(&dir.join(name)));
            check_frame(&p, n, l, t.e);
            let sample = rows.iter().find(|r| r.1 >= at).unwrap();
            assert_eq!(
                (p.num("Time"), p.num("tau")),
                *sample,
                "{name}: the first sample with tau >= {at}"
            );
            assert!(p.num("Time") > last_time, "{name}: time goes on");
            last_time = p.num("Time");
        }
    }
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn gzip_snapshots_hold_the_same_text_and_survive_a_resume() {
    let taus = "sampling.snapshot_at_tau=[1.0,3.0,5.0,8.0,11.0]";
    let plain = tiny(&[taus, "sampling.snapshot_at_end=true"]);
    let whole = scratch("whole");
    run_scene(&plain, &whole, &quiet(), Arc::new(Control::default()))
        .unwrap()
        .unwrap();

    let gz = tiny(&[
        taus,
        "sampling.snapshot_at_end=true",
        "sampling.snapshot_gzip=true",
    ]);
    let split = scratch("split");
    let stop = Control::default();
    stop.stop_at_step.store(120, Ordering::Relaxed);
    assert!(
        run_scene(&gz, &split, &quiet(), Arc::new(stop))
            .unwrap()
            .is_none(),
        "interrupted"
    );
    let mut before = Vec::new();
    for t in task_list(&gz) {
        let dir = split.join("tasks").join(t.dir_name());
        assert!(dir.join("checkpoint.ckpt").exists());
        let files = snapshot_files(&dir);
        assert!(
            !files.is_empty() && files.len() < 5,
            "{}: the interruption should fall between the snapshots: {files:?}",
            t.dir_name()
        );
        before.push(
            files
                .iter()
                .map(|f| (f.clone(), std::fs::read(dir.join(f)).unwrap()))
                .collect::<Vec<_>>(),
        );
    }
    run_scene(&gz, &split, &quiet(), Arc::new(Control::default()))
        .unwrap()
        .unwrap();
    for (t, before) in task_list(&gz).iter().zip(before) {
        let (a, b) = (
            whole.join("tasks").join(t.dir_name()),
            split.join("tasks").join(t.dir_name()),
        );
        let names = snapshot_files(&a);
        assert_eq!(names.len(), 6);
        let gz_names: Vec<String> = names.iter().map(|n| format!("{n}.gz")).collect();
        assert_eq!(snapshot_files(&b), gz_names, "every snapshot once");
        for (n, g) in names.iter().zip(&gz_names) {
            assert_eq!(
                read_text(&a.join(n)),
                read_text(&b.join(g)),
                "{}: {g} differs from the uninterrupted plain run's {n}",
                t.dir_name()
            );
        }
        for (name, bytes) in before {
            assert_eq!(
                std::fs::read(b.join(&name)).unwrap(),
                bytes,
                "{name} written before the checkpoint is kept as it was"
            );
        }
    }
    for d in [whole, split] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn snapshot_fields_are_left_out_of_the_scene_text_at_their_defaults() {
    // Run directories written before snapshots existed still resume: their scene.toml has no
    // snapshot fields, and a scene without snapshots writes none.
    for (name, _) in granular::scene::PRESETS {
        let s = Scene::preset(name).unwrap();
        assert!(!s.to_toml().contains("snapshot"), "{name}");
    }
    let s = tiny(&[
        "sampling.snapshot_at_tau=[2.0]",
        "sampling.snapshot_gzip=true",
    ]);
    let text = s.to_toml();
    assert!(text.contains("snapshot_at_tau = [2.0]") && text.contains("snapshot_gzip = true"));
    assert!(!text.contains("snapshot_at_end"));
    assert_eq!(Scene::from_toml(&text, "again").unwrap(), s);
}

#[test]
fn slice_of_a_snapshot_is_drawn_as_png_and_svg() {
    let scene = tiny(&[]);
    let state = initial_state(&scene.init_config(1)).unwrap();
    let dir = scratch("plot");
    let xyz = dir.join("frame.xyz.gz");
    let info = FrameInfo {
        time: 1.0,
        tau: 2.0,
        restitution: 0.8,
        velocity_unit: 1.0,
    };
    write_xyz(&xyz, &state, &info).unwrap();
    let png = dir.join("slice.png");
    let drawn = granular::plot::plot_snapshot(&xyz, &png, 4.0).unwrap();
    let l = state.bbox.length;
    let expected = state
        .pos
        .iter()
        .filter(|x| (x[2] - 0.5 * l).abs() < 2.0)
        .count();
    assert_eq!(drawn, expected);
    assert!(drawn > 20, "{drawn} particles in the slab");
    let (w, h, colours, differ) = png_stats(&png);
    assert_eq!((w, h), (860, 760));
    assert!(colours > 20, "{colours} colours: the speeds should spread");
    assert!(differ > 20_000, "only {differ} non-background pixels");
    let svg_path = dir.join("slice.svg");
    granular::plot::plot_snapshot(&xyz, &svg_path, 4.0).unwrap();
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.contains("<svg") && svg.matches("<circle").count() >= 2 * drawn);
    let err = granular::plot::plot_snapshot(&xyz, &png, 0.0).unwrap_err();
    assert!(
        format!("{err:#}").contains("thickness 0 must be positive"),
        "{err:#}"
    );
    std::fs::remove_dir_all(dir).ok();
}
