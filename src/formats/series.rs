//! The CSV files of a run: per task `timeseries.csv`, `vdf.csv` and `vdf_tau.csv`, and their
//! ensemble versions in the run directory, one serde row type per file, written and read
//! through [`super::files::write_csv_rows`] and [`super::files::read_csv_rows`]; the figures
//! read the ensemble `timeseries.csv` and `vdf.csv` through the same rows, leniently
//! ([`super::files::read_csv_lenient`]: extra columns ignored, the optional ones may be absent,
//! an empty field, `null` or `nan` reads as NaN, or None for `seeds`).
//!
//! Numbers are written as Rust's `{}` prints an f64, its shortest text that reads back to the
//! same bits (`0.001`, `1e-7`, `NaN`; not the csv crate's own float format, which spells 1 as
//! `1.0` and 0.001 as `1e-3`), so the files keep the bytes they have always had and a value
//! read back equals the one written.

use serde::{Deserialize, Serialize};

use crate::observables::Sample;

/// serde's `with` for an f64 written as `{}` prints it (read as any f64 text).
pub(crate) mod shortest {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(x)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        f64::deserialize(d)
    }
}

/// serde's `with` for an f64 of the files the figures read: written as [`shortest`], read
/// with an empty field (and so `null` and `nan`, which [`super::files::read_csv_lenient`]
/// empties) as NaN.
pub(crate) mod lenient {
    pub use super::super::nan::number as deserialize;
    pub use super::shortest::serialize;

    /// The value of an absent column.
    pub fn nan() -> f64 {
        f64::NAN
    }
}

/// One row of a task's `timeseries.csv`: a [`Sample`] with its a_k spelt out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeseriesRow {
    pub step: u64,
    #[serde(with = "shortest")]
    pub t: f64,
    #[serde(with = "shortest")]
    pub tau: f64,
    #[serde(rename = "T", with = "shortest")]
    pub temperature: f64,
    #[serde(with = "shortest")]
    pub a2: f64,
    #[serde(with = "shortest")]
    pub a3: f64,
    #[serde(with = "shortest")]
    pub a4: f64,
    #[serde(with = "shortest")]
    pub a5: f64,
    pub collisions: u64,
}

impl From<&Sample> for TimeseriesRow {
    fn from(s: &Sample) -> Self {
        let [a2, a3, a4, a5] = s.a;
        Self {
            step: s.step,
            t: s.t,
            tau: s.tau,
            temperature: s.temperature,
            a2,
            a3,
            a4,
            a5,
            collisions: s.collisions,
        }
    }
}

impl From<TimeseriesRow> for Sample {
    fn from(r: TimeseriesRow) -> Self {
        Self {
            step: r.step,
            t: r.t,
            tau: r.tau,
            temperature: r.temperature,
            a: [r.a2, r.a3, r.a4, r.a5],
            collisions: r.collisions,
        }
    }
}

/// One bin of a task's pooled f(x), x = v_x / sqrt(T) (a row of its `vdf.csv`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VdfPoint {
    /// The bin's centre.
    #[serde(with = "shortest")]
    pub x: f64,
    /// f(x), normalised to 1 (NaN for a window without samples).
    #[serde(with = "shortest")]
    pub f: f64,
    /// Its standard error (counting statistics).
    #[serde(with = "shortest")]
    pub f_err: f64,
    /// The Maxwellian at x.
    #[serde(with = "shortest")]
    pub maxwell: f64,
}

/// One bin of an f(x) snapshot at a `sampling.vdf_at_tau` value (a row of a task's
/// `vdf_tau.csv`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VdfTauPoint {
    /// The requested tau (taken at the first sample past it).
    #[serde(with = "shortest")]
    pub tau: f64,
    #[serde(with = "shortest")]
    pub x: f64,
    #[serde(with = "shortest")]
    pub f: f64,
    #[serde(with = "shortest")]
    pub f_err: f64,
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

/// One row of the run directory's `timeseries.csv`: an [`EnsembleSample`] spelt out. Read
/// leniently (by the figures): only `e`, `tau` and `T_mean` must be there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnsembleTimeseriesRow {
    #[serde(with = "lenient")]
    pub e: f64,
    #[serde(with = "lenient")]
    pub tau: f64,
    #[serde(rename = "T_mean", with = "lenient")]
    pub t_mean: f64,
    #[serde(rename = "T_err", default = "lenient::nan", with = "lenient")]
    pub t_err: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a2_mean: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a2_err: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a3_mean: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a3_err: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a4_mean: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a4_err: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a5_mean: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub a5_err: f64,
    /// Seeds averaged (None: the column is absent or empty, in a file the merge did not write).
    #[serde(default)]
    pub seeds: Option<usize>,
}

impl From<&EnsembleSample> for EnsembleTimeseriesRow {
    fn from(s: &EnsembleSample) -> Self {
        let ([a2, a3, a4, a5], [e2, e3, e4, e5]) = (s.a, s.a_err);
        Self {
            e: s.e,
            tau: s.tau,
            t_mean: s.temperature,
            t_err: s.temperature_err,
            a2_mean: a2,
            a2_err: e2,
            a3_mean: a3,
            a3_err: e3,
            a4_mean: a4,
            a4_err: e4,
            a5_mean: a5,
            a5_err: e5,
            seeds: Some(s.seeds),
        }
    }
}

/// One bin of the ensemble f(x) (a row of the run directory's `vdf.csv`). Read leniently (by
/// the figures): only `e`, `x` and `f_mean` must be there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnsembleVdfPoint {
    #[serde(with = "lenient")]
    pub e: f64,
    #[serde(with = "lenient")]
    pub x: f64,
    /// f(x), mean over seeds.
    #[serde(rename = "f_mean", with = "lenient")]
    pub f: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub f_err: f64,
    #[serde(default = "lenient::nan", with = "lenient")]
    pub maxwell: f64,
}

/// One bin of the ensemble f(x) snapshots (a row of the run directory's `vdf_tau.csv`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleVdfTauPoint {
    #[serde(with = "shortest")]
    pub e: f64,
    #[serde(with = "shortest")]
    pub tau: f64,
    #[serde(with = "shortest")]
    pub x: f64,
    /// f(x), mean over seeds.
    #[serde(rename = "f_mean", with = "shortest")]
    pub f: f64,
    #[serde(with = "shortest")]
    pub f_err: f64,
}
