//! Typed results: [`TaskResult`], what one finished task produced (the contents of its
//! `timeseries.csv`, `vdf.csv`, `vdf_tau.csv` and `run.json`), and [`EnsembleResult`], what
//! [`super::merge::merge`] makes of the tasks of a scene (the run directory's `timeseries.csv`,
//! `vdf.csv`, `vdf_tau.csv` and `summary.json`). Each writes and reads its files, and a value
//! read back equals the one written (numbers are written in their shortest exact form), so a
//! merge of files read back gives the same bits as a merge in memory.

use std::path::Path;

use anyhow::Result;

use super::task::{Progress, Sample, TaskId};
use crate::dynamics::Dynamics;
use crate::formats::files::{csv_text, num, read_numbers, write_atomic};
use crate::formats::run::{Relaxation, RunJson};
use crate::formats::summary::Summary;
use crate::formats::{read_json, write_json};
use crate::observables::maxwellian_vx;
use crate::scene::Scene;
use crate::state::State;
use crate::statistics::steady;

/// One bin of a task's pooled f(x), x = v_x / sqrt(T) (`vdf.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VdfPoint {
    /// The bin's centre.
    pub x: f64,
    /// f(x), normalised to 1 (NaN for a window without samples).
    pub f: f64,
    /// Its standard error (counting statistics).
    pub f_err: f64,
    /// The Maxwellian at x.
    pub maxwell: f64,
}

/// One bin of an f(x) snapshot at a `sampling.vdf_at_tau` value (`vdf_tau.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VdfTauPoint {
    /// The requested tau (taken at the first sample past it).
    pub tau: f64,
    pub x: f64,
    pub f: f64,
    pub f_err: f64,
}

/// What one finished task (seed, e) produced.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskResult {
    pub task: TaskId,
    /// The time series, one sample per `sampling.interval_tau`.
    pub samples: Vec<Sample>,
    /// f(x) pooled over the steady window.
    pub vdf: Vec<VdfPoint>,
    /// The f(x) snapshots, in the order of the sorted `sampling.vdf_at_tau`.
    pub vdf_tau: Vec<VdfTauPoint>,
    /// Identity, backend, counters and steady-state averages (`run.steady`), as in `run.json`.
    pub run: RunJson,
}

const TIMESERIES_HEADER: [&str; 9] = [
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

impl TaskResult {
    /// The result of a task at its end: state `state`, progress `p`, dynamics `engine`.
    pub(super) fn new(
        scene: &Scene,
        task: TaskId,
        state: &State,
        p: &Progress,
        engine: &dyn Dynamics,
        backend: String,
        backend_choice: String,
    ) -> Self {
        let h = &p.histogram;
        let vdf = (0..h.counts.len())
            .map(|i| {
                let x = h.bin_center(i);
                let (f, f_err) = if h.total > 0 {
                    (h.density(i), h.density_error(i))
                } else {
                    (f64::NAN, f64::NAN)
                };
                VdfPoint {
                    x,
                    f,
                    f_err,
                    maxwell: maxwellian_vx(x, 1.0),
                }
            })
            .collect();
        let vdf_tau = p
            .snapshots
            .iter()
            .flat_map(|(at, h)| {
                (0..h.counts.len()).map(move |i| VdfTauPoint {
                    tau: *at,
                    x: h.bin_center(i),
                    f: h.density(i),
                    f_err: h.density_error(i),
                })
            })
            .collect();
        let run = RunJson {
            program_version: env!("CARGO_PKG_VERSION").into(),
            scene: scene.clone(),
            method: scene.method,
            seed: task.seed,
            e: task.e,
            e_index: task.e_index,
            kick_seed: task.kick_seed(),
            backend,
            backend_choice,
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
            steady: steady(&p.samples, scene.sampling.steady_from_tau),
            engine: engine.report(),
            wall_s: p.wall_s,
        };
        Self {
            task,
            samples: p.samples.clone(),
            vdf,
            vdf_tau,
            run,
        }
    }

    /// Write the task's `timeseries.csv`, `vdf.csv`, `vdf_tau.csv` and `run.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let rows = self.samples.iter().map(|s| {
            let mut row = vec![s.step.to_string(), num(s.t), num(s.tau), num(s.temperature)];
            row.extend(s.a.iter().map(|x| num(*x)));
            row.push(s.collisions.to_string());
            row
        });
        write_csv(&dir.join("timeseries.csv"), &TIMESERIES_HEADER, rows)?;
        let vdf_rows = self
            .vdf
            .iter()
            .map(|v| vec![num(v.x), num(v.f), num(v.f_err), num(v.maxwell)]);
        write_csv(
            &dir.join("vdf.csv"),
            &["x", "f", "f_err", "maxwell"],
            vdf_rows,
        )?;
        let snap_rows = self
            .vdf_tau
            .iter()
            .map(|v| vec![num(v.tau), num(v.x), num(v.f), num(v.f_err)]);
        write_csv(
            &dir.join("vdf_tau.csv"),
            &["tau", "x", "f", "f_err"],
            snap_rows,
        )?;
        write_json(&dir.join("run.json"), &self.run)
    }

    /// Read the files [`Self::write`] wrote into `dir` (a missing `vdf_tau.csv`, from runs
    /// that predate it, reads as no snapshots).
    pub fn read(dir: &Path, task: TaskId) -> Result<Self> {
        let samples = read_numbers::<9>(&dir.join("timeseries.csv"))?
            .into_iter()
            .map(|r| Sample {
                step: r[0] as u64,
                t: r[1],
                tau: r[2],
                temperature: r[3],
                a: [r[4], r[5], r[6], r[7]],
                collisions: r[8] as u64,
            })
            .collect();
        let vdf = read_numbers::<4>(&dir.join("vdf.csv"))?
            .into_iter()
            .map(|[x, f, f_err, maxwell]| VdfPoint {
                x,
                f,
                f_err,
                maxwell,
            })
            .collect();
        let snap = dir.join("vdf_tau.csv");
        let vdf_tau = if snap.exists() {
            read_numbers::<4>(&snap)?
                .into_iter()
                .map(|[tau, x, f, f_err]| VdfTauPoint { tau, x, f, f_err })
                .collect()
        } else {
            Vec::new()
        };
        Ok(Self {
            task,
            samples,
            vdf,
            vdf_tau,
            run: read_json(&dir.join("run.json"))?,
        })
    }
}

/// Write a CSV file atomically.
fn write_csv(path: &Path, header: &[&str], rows: impl Iterator<Item = Vec<String>>) -> Result<()> {
    write_atomic(path, &csv_text(header, rows)?)
}

/// One row of the ensemble time series: mean and standard error over seeds of a sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnsembleSample {
    pub e: f64,
    pub tau: f64,
    pub temperature: f64,
    pub temperature_err: f64,
    /// a2..a5 and their errors.
    pub a: [f64; 4],
    pub a_err: [f64; 4],
    /// Seeds averaged.
    pub seeds: usize,
}

/// One bin of the ensemble f(x) (`vdf.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnsembleVdfPoint {
    pub e: f64,
    pub x: f64,
    pub f: f64,
    pub f_err: f64,
    pub maxwell: f64,
}

/// One bin of the ensemble f(x) snapshots (`vdf_tau.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnsembleVdfTauPoint {
    pub e: f64,
    pub tau: f64,
    pub x: f64,
    pub f: f64,
    pub f_err: f64,
}

/// What the merge makes of the tasks of a scene: per e, the time series and f(x) averaged over
/// seeds, and the summary against theory (with its warnings).
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleResult {
    pub timeseries: Vec<EnsembleSample>,
    pub vdf: Vec<EnsembleVdfPoint>,
    pub vdf_tau: Vec<EnsembleVdfTauPoint>,
    /// The scene and per e the steady state against theory (`summary.json`).
    pub summary: Summary,
}

impl EnsembleResult {
    /// Write `timeseries.csv`, `vdf.csv`, `vdf_tau.csv`, `summary.md` and `summary.json` into
    /// `out` (the figures are drawn from these files: `crate::plot::plot_run_dir`).
    pub fn write(&self, out: &Path) -> Result<()> {
        let header = [
            "e", "tau", "T_mean", "T_err", "a2_mean", "a2_err", "a3_mean", "a3_err", "a4_mean",
            "a4_err", "a5_mean", "a5_err", "seeds",
        ];
        let rows = self.timeseries.iter().map(|s| {
            let mut row = vec![
                num(s.e),
                num(s.tau),
                num(s.temperature),
                num(s.temperature_err),
            ];
            for j in 0..4 {
                row.push(num(s.a[j]));
                row.push(num(s.a_err[j]));
            }
            row.push(s.seeds.to_string());
            row
        });
        write_csv(&out.join("timeseries.csv"), &header, rows)?;
        let vdf_rows = self
            .vdf
            .iter()
            .map(|v| vec![num(v.e), num(v.x), num(v.f), num(v.f_err), num(v.maxwell)]);
        write_csv(
            &out.join("vdf.csv"),
            &["e", "x", "f_mean", "f_err", "maxwell"],
            vdf_rows,
        )?;
        let snap_rows = self
            .vdf_tau
            .iter()
            .map(|v| vec![num(v.e), num(v.tau), num(v.x), num(v.f), num(v.f_err)]);
        write_csv(
            &out.join("vdf_tau.csv"),
            &["e", "tau", "x", "f_mean", "f_err"],
            snap_rows,
        )?;
        write_atomic(
            &out.join("summary.md"),
            super::merge::summary_markdown(&self.summary.scene, &self.summary.runs).as_bytes(),
        )?;
        write_json(&out.join("summary.json"), &self.summary)
    }
}
