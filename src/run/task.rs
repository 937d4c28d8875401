//! One task of a run: one seed and one restitution coefficient e (physics.md, "Protocol").
//!
//! 1. The relaxed state of the seed: an elastic, unheated run to `relaxation.tau` from the
//!    seed's initial state, computed once and shared (in `relaxed/`) by every e of the seed.
//! 2. The switch: e < 1 and the thermostat on, counters reset (tau and t count from here).
//! 3. Steps of dt: kick and COM reset (the stages), then the exact advance over dt (event-driven
//!    MD, or the DSMC under `method = "dsmc"`, whose `thermostat.dt = 0` heats continuously
//!    inside its advance and samples at step boundaries);
//!    on sampling steps the advance is cut in two halves and the moments are taken between
//!    them. Free cooling has no kicks and takes steps of half a sampling interval, rescaling
//!    velocities (after a COM reset) when T falls by 1e4.
//! 4. Outputs in the task directory, each written atomically; a checkpoint at intervals and on
//!    request, from which a resumed task continues bit for bit.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

use anyhow::{Context as _, Result};
use serde::{Deserialize, Serialize};

use super::{RunContext, checkpoint};
use crate::collision::Physics;
use crate::dsmc::{Dsmc, DsmcConfig, DsmcCounters};
use crate::dynamics::Dynamics;
use crate::engine::{Engine, EngineConfig, SweptEngine};
use crate::formats::files::{csv_text, num, write_atomic};
use crate::formats::run::{Relaxation, RunJson};
use crate::init::initial_state;
use crate::noise::KickParams;
use crate::observables::{VelocityHistogram, maxwellian_vx};
use crate::philox::Stream;
use crate::scene::{Method, Scene};
use crate::state::State;
use crate::theory::omega_maxwell;

/// One (seed, e) pair.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskId {
    pub seed: u64,
    pub e_index: usize,
    pub e: f64,
}

impl TaskId {
    /// Directory name under `tasks/`, e.g. `seed0003_e0.850`.
    pub fn dir_name(&self) -> String {
        format!("seed{:04}_e{:.3}", self.seed, self.e)
    }

    /// Philox key of this task's kicks: the seed mixed with the e index (a Weyl step), so the
    /// runs of one seed at different e draw independent noise.
    pub fn kick_seed(&self) -> u64 {
        self.seed
            .wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(1 + self.e_index as u64))
    }
}

/// One sample of the observables: heated runs take it in the middle of a step, after its kick
/// (the time average of the kick sawtooth); unheated runs at a step boundary.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub step: u64,
    /// Time since the switch (physical units, also across free-cooling rescales).
    pub t: f64,
    /// Collisions per particle since the switch.
    pub tau: f64,
    /// Granular temperature (physical units).
    pub temperature: f64,
    /// a2, a3, a4, a5.
    pub a: [f64; 4],
    pub collisions: u64,
}

/// What a checkpoint holds besides the particles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub step: u64,
    pub next_sample: u64,
    pub samples: Vec<Sample>,
    /// f(x), x = v_x / sqrt(T), pooled over the steady-state window.
    pub histogram: VelocityHistogram,
    /// Snapshots of f(x) at the first sample past each `sampling.vdf_at_tau` (tau, histogram).
    #[serde(default)]
    pub snapshots: Vec<(f64, VelocityHistogram)>,
    /// How many of the sorted `sampling.snapshot_at_tau` have been written as XYZ files (the
    /// files themselves are in the task directory, written before the checkpoint that counts
    /// them; a resume from an earlier checkpoint writes the same bytes again).
    #[serde(default)]
    pub xyz_written: usize,
    /// Whether this task computed its seed's relaxation (false: read the state another task
    /// of the seed had written to `relaxed/`).
    #[serde(default)]
    pub relaxation_computed: bool,
    /// Free cooling: physical velocity = unit * simulated velocity.
    pub velocity_unit: f64,
    /// Physical time since the switch.
    pub time: f64,
    /// Temperature at the switch (free-cooling rescale reference).
    pub t_switch: f64,
    /// Wall seconds spent so far (across resumes).
    pub wall_s: f64,
    /// The DSMC's generator state (`method = "dsmc"`; absent for MD, whose noise needs none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dsmc: Option<DsmcCounters>,
}

pub use crate::formats::run::Steady;

/// What happened to a task.
#[derive(Debug, PartialEq)]
pub enum Outcome {
    Finished,
    AlreadyDone,
    Interrupted,
}

/// The dynamics of a task: the synchronised [`Engine`] when kicks change every velocity each
/// dt, the [`SweptEngine`] for unheated runs (relaxation, free cooling), whose substeps follow
/// each particle's own reach (the fastest engine there, `granular bench engine --engine
/// swept,free-flight`). Both give the same collision sequence. Under `method = "dsmc"` the
/// [`Dsmc`] instead (velocities only; its continuum thermostat for `thermostat.dt = 0`).
/// `key` is the Philox key of the DSMC (the task's kick seed, or the seed for the relaxation,
/// with `relaxation` true).
fn dynamics(scene: &Scene, heated: bool, e: f64, key: u64, relaxation: bool) -> Box<dyn Dynamics> {
    let physics = Physics::new(e);
    if scene.method == Method::Dsmc {
        let th = &scene.thermostat;
        return Box::new(Dsmc::new(DsmcConfig {
            physics,
            density: scene.system.density,
            key,
            stream: if relaxation {
                Stream::DsmcRelax
            } else {
                Stream::Dsmc
            },
            diffusion: (heated && th.dt == 0.0).then(|| th.r * th.noise.variance()),
        }));
    }
    let config = EngineConfig {
        physics,
        ..Default::default()
    };
    if heated {
        Box::new(Engine::new(config))
    } else {
        Box::new(SweptEngine::new(config))
    }
}

/// The relaxed state of `seed`, from `relaxed/` if an earlier task left it, else computed
/// (elastic, unheated, to `relaxation.tau`) and stored there.
pub fn relaxed_state(ctx: &RunContext, seed: u64) -> Result<State> {
    Ok(relaxed(ctx, seed)?.0)
}

/// The relaxed state of `seed` and whether this call computed it (false: read from
/// `relaxed/`). The tasks of one seed may run at once, as threads of one run or as separate
/// processes of a job array on a shared file system: an exclusive lock on
/// `relaxed/seedNNNN.lock` lets the first compute the relaxation while the others wait, then
/// read its state. The operating system drops the lock if its holder dies, so a killed task
/// leaves no stale lock; the state itself is written atomically, so a reader never sees half.
/// (On a network file system the lock is only as good as its lock service; NFSv4 and Lustre
/// with flock enabled honour it.)
fn relaxed(ctx: &RunContext, seed: u64) -> Result<(State, bool)> {
    let dir = ctx.out.join("relaxed");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let lock_path = dir.join(format!("seed{seed:04}.lock"));
    let lock = std::fs::File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .with_context(|| format!("opening {}", lock_path.display()))?;
    lock.lock()
        .with_context(|| format!("locking {}", lock_path.display()))?;
    let path = dir.join(format!("seed{seed:04}.ckpt"));
    if path.exists() {
        let (state, ()) = checkpoint::load::<()>(&path, &ctx.scene_text)?;
        return Ok((state, false));
    }
    let mut state =
        initial_state(&ctx.scene.init_config(seed)).with_context(|| format!("seed {seed}"))?;
    let mut engine = dynamics(ctx.scene, false, 1.0, seed, true);
    let density = state.density();
    while state.tau() < ctx.scene.relaxation.tau {
        // A few collisions per particle per call: the engine's set-up is then small.
        let h = 4.0 / omega_maxwell(density, state.temperature());
        let before = state.tau();
        engine
            .advance(&mut state, h)
            .with_context(|| format!("relaxing seed {seed}"))?;
        // The last call overshoots the relaxation's tau: the progress counts only up to it.
        let relax = ctx.scene.relaxation.tau;
        ctx.add_progress(state.tau().min(relax) - before.min(relax));
    }
    state.time = 0.0;
    state.collisions = 0;
    state.energy_dissipated = 0.0;
    checkpoint::save(&path, &ctx.scene_text, &state, &())?;
    Ok((state, true))
}

fn task_dir(ctx: &RunContext, task: &TaskId) -> PathBuf {
    ctx.out.join("tasks").join(task.dir_name())
}

/// Run (or resume, or skip if finished) one task.
pub fn run_task(ctx: &RunContext, task: &TaskId) -> Result<Outcome> {
    // The task's name, once, on any error of it.
    run_task_named(ctx, task).with_context(|| format!("task seed {} e {}", task.seed, task.e))
}

fn run_task_named(ctx: &RunContext, task: &TaskId) -> Result<Outcome> {
    let dir = task_dir(ctx, task);
    if dir.join("run.json").exists() {
        ctx.add_progress(ctx.scene.run.tau);
        return Ok(Outcome::AlreadyDone);
    }
    let ckpt = dir.join("checkpoint.ckpt");
    let scene = ctx.scene;
    let (mut state, mut p) = if ckpt.exists() {
        let (state, p): (State, Progress) = checkpoint::load(&ckpt, &ctx.scene_text)?;
        ctx.add_progress(state.tau());
        (state, p)
    } else {
        let (state, computed) = relaxed(ctx, task.seed)?;
        let bins = scene.sampling.histogram_bins;
        let p = Progress {
            step: 0,
            next_sample: 0,
            samples: Vec::new(),
            histogram: VelocityHistogram::new(scene.sampling.histogram_range, bins),
            snapshots: Vec::new(),
            xyz_written: 0,
            relaxation_computed: computed,
            velocity_unit: 1.0,
            time: 0.0,
            t_switch: state.temperature(),
            wall_s: 0.0,
            dsmc: None,
        };
        (state, p)
    };
    let (mut stages, _) = ctx.make_stages(state.len())?;
    let heated = scene.heated();
    let mut engine = dynamics(scene, heated, task.e, task.kick_seed(), false);
    if let Some(c) = p.dsmc {
        engine.restore_generator(c);
    }
    let th = &scene.thermostat;
    // Discrete kicks; heated with dt = 0 is the DSMC's continuum thermostat, sampled at step
    // boundaries like an unheated run (no kick sawtooth to average over).
    let kicked = heated && th.dt > 0.0;
    let amplitude = KickParams::amplitude_for(th.r, th.dt);
    let interval = scene.sampling.interval_tau;
    let density = state.density();
    let started = Instant::now();
    let wall_before = p.wall_s;
    let mut last_checkpoint = Instant::now();
    let mut epoch_seen = ctx.control.checkpoint_epoch.load(Ordering::Relaxed);
    // One snapshot per requested tau, in increasing order.
    let mut snapshot_taus = scene.sampling.vdf_at_tau.clone();
    snapshot_taus.sort_by(f64::total_cmp);
    let mut xyz_taus = scene.sampling.snapshot_at_tau.clone();
    xyz_taus.sort_by(f64::total_cmp);
    let xyz = |p: &mut Progress, state: &State, t: f64| {
        write_xyz_snapshots(&dir, scene, &xyz_taus, p, state, t, task.e)
    };
    loop {
        let tau = state.tau();
        let done = tau >= scene.run.tau;
        let want = done || tau >= p.next_sample as f64 * interval;
        let h = if kicked {
            th.dt
        } else {
            0.5 * interval / omega_maxwell(density, state.temperature())
        };
        if kicked {
            // Kick, then sample in the middle of the step: T rises by r dt / 12 at each kick
            // and decays between kicks, so a sample just before the kick would sit at the
            // bottom of that sawtooth, r dt / 24 below its time average (first order in dt);
            // the midpoint is the time average to second order (docs/accuracy.md). The
            // first sample, T(0), is the state at the switch, before any kick.
            if p.step == 0 && p.samples.is_empty() {
                let m = stages.moments(&state.vel)?;
                observe(&mut p, scene, &snapshot_taus, &state, &m, 0.0);
                xyz(&mut p, &state, 0.0)?;
            }
            let want = done || tau >= p.next_sample as f64 * interval;
            let kick = KickParams {
                seed: task.kick_seed(),
                step: p.step,
                amplitude,
                noise: th.noise,
            };
            // The COM reset is folded into the engine's first reads of the velocities (the
            // same bits as subtracting it here, one pass over them fewer).
            let (_, shift) = stages.step_folded(&mut state.vel, &state.id, Some(&kick), false)?;
            let half = if want { 0.5 * h } else { h };
            engine.advance_shifted(&mut state, half, shift)?;
            if want {
                let m = stages.moments(&state.vel)?;
                let t = p.time + half / p.velocity_unit;
                observe(&mut p, scene, &snapshot_taus, &state, &m, t);
                xyz(&mut p, &state, t)?;
                if done {
                    break;
                }
                engine.advance(&mut state, h - half)?;
            }
        } else {
            if want {
                let (m, t) = (stages.moments(&state.vel)?, p.time);
                observe(&mut p, scene, &snapshot_taus, &state, &m, t);
                xyz(&mut p, &state, t)?;
            }
            if done {
                break;
            }
            engine.advance(&mut state, h)?;
        }
        p.time += h / p.velocity_unit;
        p.step += 1;
        ctx.add_progress(state.tau() - tau);
        if !heated && state.temperature() < 1e-4 * p.t_switch {
            // Hard spheres have no time scale: rescale, COM first (physics.md pitfall), with the
            // stages' order-independent sum (the same bits whatever the engine's slot order).
            crate::stages::com::remove_com(&mut state.vel)?;
            let s = (p.t_switch / state.temperature()).sqrt();
            state.scale_velocities(s);
            p.velocity_unit /= s;
        }
        let epoch = ctx.control.checkpoint_epoch.load(Ordering::Relaxed);
        let stop = ctx.control.stop.load(Ordering::Relaxed)
            || p.step >= ctx.control.stop_at_step.load(Ordering::Relaxed);
        let due = last_checkpoint.elapsed().as_secs_f64() >= scene.execution.checkpoint_interval_s;
        if stop || due || epoch != epoch_seen {
            p.wall_s = wall_before + started.elapsed().as_secs_f64();
            p.dsmc = engine.generator();
            checkpoint::save(&ckpt, &ctx.scene_text, &state, &p)?;
            last_checkpoint = Instant::now();
            epoch_seen = epoch;
            if stop {
                return Ok(Outcome::Interrupted);
            }
        }
    }
    if scene.sampling.snapshot_at_end {
        // The loop ends on the final sample: the state and time of the last row.
        let t = p.samples.last().map_or(p.time, |s| s.t);
        let path = dir.join(snapshot_name("snapshot_end", scene));
        crate::snapshot::write_xyz(&path, &state, &frame_info(&p, &state, t, task.e))?;
    }
    p.wall_s = wall_before + started.elapsed().as_secs_f64();
    write_outputs(ctx, task, &dir, &state, &p, &*engine, &stages.describe())?;
    if ckpt.exists() {
        std::fs::remove_file(&ckpt).ok();
    }
    Ok(Outcome::Finished)
}

/// Record one sample of the current velocities (moments `m`, physical time `t`): the time
/// series, the pooled f(x) in the steady window and the next pending `vdf_at_tau` snapshot
/// (`snapshot_taus` sorted ascending; consumed in order).
fn observe(
    p: &mut Progress,
    scene: &crate::scene::Scene,
    snapshot_taus: &[f64],
    state: &State,
    m: &crate::observables::Moments,
    t: f64,
) {
    let tau = state.tau();
    let t_sim = state.temperature();
    if tau >= scene.sampling.steady_from_tau && t_sim > 0.0 {
        p.histogram.add_scaled(&state.vel, 1.0 / t_sim.sqrt());
    }
    if let Some(&at) = snapshot_taus.get(p.snapshots.len())
        && tau >= at
        && t_sim > 0.0
    {
        let mut h = VelocityHistogram::new(
            scene.sampling.histogram_range,
            scene.sampling.histogram_bins,
        );
        h.add_scaled(&state.vel, 1.0 / t_sim.sqrt());
        p.snapshots.push((at, h));
    }
    let s = m.sonine();
    let u2 = p.velocity_unit * p.velocity_unit;
    p.samples.push(Sample {
        step: p.step,
        t,
        tau,
        temperature: m.temperature() * u2,
        a: [s.a2, s.a3, s.a4, s.a5],
        collisions: state.collisions,
    });
    p.next_sample = (tau / scene.sampling.interval_tau).floor() as u64 + 1;
}

/// `stem.xyz`, or `stem.xyz.gz` under `sampling.snapshot_gzip`.
fn snapshot_name(stem: &str, scene: &crate::scene::Scene) -> String {
    let ext = if scene.sampling.snapshot_gzip {
        "xyz.gz"
    } else {
        "xyz"
    };
    format!("{stem}.{ext}")
}

fn frame_info(p: &Progress, state: &State, t: f64, e: f64) -> crate::snapshot::FrameInfo {
    crate::snapshot::FrameInfo {
        time: t,
        tau: state.tau(),
        restitution: e,
        velocity_unit: p.velocity_unit,
    }
}

/// At a sample (physical time `t`): write the XYZ snapshot of every pending
/// `sampling.snapshot_at_tau` value (`taus` sorted ascending) that the state has reached, as
/// `snapshot_tau<value>.xyz[.gz]`, and count it in `p.xyz_written`.
fn write_xyz_snapshots(
    dir: &Path,
    scene: &crate::scene::Scene,
    taus: &[f64],
    p: &mut Progress,
    state: &State,
    t: f64,
    e: f64,
) -> Result<()> {
    while let Some(&at) = taus.get(p.xyz_written)
        && state.tau() >= at
    {
        // `+ 0.0` spells -0 as 0.
        let path = dir.join(snapshot_name(&format!("snapshot_tau{}", at + 0.0), scene));
        crate::snapshot::write_xyz(&path, state, &frame_info(p, state, t, e))?;
        p.xyz_written += 1;
    }
    Ok(())
}

/// Mean and batch-means standard error (10 batches) of a time series; 0 error if too short.
pub fn mean_and_error(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let batches = 10;
    if n < 2 * batches {
        return (mean, 0.0);
    }
    let size = n / batches;
    let means: Vec<f64> = (0..batches)
        .map(|b| x[b * size..(b + 1) * size].iter().sum::<f64>() / size as f64)
        .collect();
    let bm = means.iter().sum::<f64>() / batches as f64;
    let var = means.iter().map(|m| (m - bm) * (m - bm)).sum::<f64>() / (batches - 1) as f64;
    (mean, (var / batches as f64).sqrt())
}

/// Steady-state averages over the samples with tau >= `from`.
pub fn steady(samples: &[Sample], from: f64) -> Steady {
    let w: Vec<&Sample> = samples.iter().filter(|s| s.tau >= from).collect();
    let (temperature, temperature_err) =
        mean_and_error(&w.iter().map(|s| s.temperature).collect::<Vec<_>>());
    let mut a = [0.0; 4];
    let mut a_err = [0.0; 4];
    for k in 0..4 {
        (a[k], a_err[k]) = mean_and_error(&w.iter().map(|s| s.a[k]).collect::<Vec<_>>());
    }
    let rate = match (w.first(), w.last()) {
        (Some(f), Some(l)) if l.t > f.t => (l.tau - f.tau) / (l.t - f.t),
        _ => f64::NAN,
    };
    Steady {
        samples: w.len(),
        temperature,
        temperature_err,
        a,
        a_err,
        collisions_per_particle_per_time: rate,
    }
}

fn write_outputs(
    ctx: &RunContext,
    task: &TaskId,
    dir: &Path,
    state: &State,
    p: &Progress,
    engine: &dyn Dynamics,
    backend: &str,
) -> Result<()> {
    let rows = p.samples.iter().map(|s| {
        let mut row = vec![s.step.to_string(), num(s.t), num(s.tau), num(s.temperature)];
        row.extend(s.a.iter().map(|x| num(*x)));
        row.push(s.collisions.to_string());
        row
    });
    let header = [
        "step",
        "t",
        "tau",
        "T",
        "a2",
        "a3",
        "a4",
        "a5",
        "collisions",
    ];
    write_atomic(&dir.join("timeseries.csv"), &csv_text(&header, rows)?)?;
    let h = &p.histogram;
    let vdf_rows = (0..h.counts.len()).map(|i| {
        let x = h.bin_center(i);
        let (f, err) = if h.total > 0 {
            (h.density(i), h.density_error(i))
        } else {
            (f64::NAN, f64::NAN)
        };
        vec![num(x), num(f), num(err), num(maxwellian_vx(x, 1.0))]
    });
    write_atomic(
        &dir.join("vdf.csv"),
        &csv_text(&["x", "f", "f_err", "maxwell"], vdf_rows)?,
    )?;
    let snap_rows = p.snapshots.iter().flat_map(|(at, h)| {
        (0..h.counts.len()).map(move |i| {
            vec![
                num(*at),
                num(h.bin_center(i)),
                num(h.density(i)),
                num(h.density_error(i)),
            ]
        })
    });
    write_atomic(
        &dir.join("vdf_tau.csv"),
        &csv_text(&["tau", "x", "f", "f_err"], snap_rows)?,
    )?;
    let run = RunJson {
        program_version: env!("CARGO_PKG_VERSION").into(),
        scene: ctx.scene.clone(),
        method: ctx.scene.method,
        seed: task.seed,
        e: task.e,
        e_index: task.e_index,
        kick_seed: task.kick_seed(),
        backend: backend.into(),
        backend_choice: ctx.backend_note.clone(),
        n: state.len(),
        box_length: state.bbox.length,
        steps: p.step,
        collisions: state.collisions,
        tau: state.tau(),
        time: p.time,
        temperature_at_switch: p.t_switch,
        relaxation: Some(if p.relaxation_computed {
            Relaxation::Computed
        } else {
            Relaxation::Read
        }),
        steady: steady(&p.samples, ctx.scene.sampling.steady_from_tau),
        engine: engine.report(),
        wall_s: p.wall_s,
    };
    crate::formats::write_json(&dir.join("run.json"), &run)
}
