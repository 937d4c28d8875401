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
use crate::formats::files::{read_csv_rows, write_atomic, write_csv_table};
use crate::formats::run::{Relaxation, RunJson};
pub use crate::formats::series::{
    EnsembleSample, EnsembleTimeseriesRow, EnsembleVdfPoint, EnsembleVdfTauPoint, TimeseriesRow,
    VdfPoint, VdfTauPoint,
};
use crate::formats::summary::Summary;
use crate::formats::{read_json, write_json};
use crate::observables::maxwellian_vx;
use crate::scene::Scene;
use crate::state::State;
use crate::statistics::steady;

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
        let rows: Vec<TimeseriesRow> = self.samples.iter().map(TimeseriesRow::from).collect();
        write_csv_table(&dir.join("timeseries.csv"), &rows)?;
        write_csv_table(&dir.join("vdf.csv"), &self.vdf)?;
        write_csv_table(&dir.join("vdf_tau.csv"), &self.vdf_tau)?;
        write_json(&dir.join("run.json"), &self.run)
    }

    /// Read the files [`Self::write`] wrote into `dir` (a missing `vdf_tau.csv`, from runs
    /// that predate it, reads as no snapshots).
    pub fn read(dir: &Path, task: TaskId) -> Result<Self> {
        let samples = read_csv_rows::<TimeseriesRow>(&dir.join("timeseries.csv"))?
            .into_iter()
            .map(Sample::from)
            .collect();
        let vdf = read_csv_rows(&dir.join("vdf.csv"))?;
        let snap = dir.join("vdf_tau.csv");
        let vdf_tau = if snap.exists() {
            read_csv_rows(&snap)?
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
        let rows: Vec<EnsembleTimeseriesRow> = self
            .timeseries
            .iter()
            .map(EnsembleTimeseriesRow::from)
            .collect();
        write_csv_table(&out.join("timeseries.csv"), &rows)?;
        write_csv_table(&out.join("vdf.csv"), &self.vdf)?;
        write_csv_table(&out.join("vdf_tau.csv"), &self.vdf_tau)?;
        write_atomic(
            &out.join("summary.md"),
            super::merge::summary_markdown(&self.summary.scene, &self.summary.runs).as_bytes(),
        )?;
        write_json(&out.join("summary.json"), &self.summary)
    }
}
