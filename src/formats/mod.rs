//! Every file and line format the program writes, each defined once as a serde type that both
//! the writer and every reader go through.
//!
//! | format | type | written by | read by |
//! |---|---|---|---|
//! | `tasks/<task>/run.json` | [`run::RunJson`] | a finished task | the merge, `bench accuracy` |
//! | `summary.json` | [`summary::Summary`] | the merge | `granular plot`, `bench accuracy` |
//! | `granular bench stages` lines | [`bench::BenchRow`] | the stage benchmark | tests |
//! | `accuracy.csv` | [`bench::AccuracyRow`] | `bench accuracy` | its fits, `granular plot` |
//! | `density.csv`, `density_fit.json` | [`density::DensityRow`], [`density::DensityFit`] | `bench density` | its fits, `granular plot` |
//! | `granular bench engine` lines | `engine_bench::EngineBenchRow`, `engine_bench::VersusRow` (feature `cli`) | the engine benchmarks | tests |
//! | a task's `timeseries.csv`, `vdf.csv`, `vdf_tau.csv` | [`series::TimeseriesRow`], [`series::VdfPoint`], [`series::VdfTauPoint`] | a finished task | the merge |
//! | the run's `timeseries.csv`, `vdf.csv`, `vdf_tau.csv` | [`series::EnsembleTimeseriesRow`], [`series::EnsembleVdfPoint`], [`series::EnsembleVdfTauPoint`] | the merge | `granular plot` (`timeseries.csv`, `vdf.csv`, leniently: [`files::read_csv_lenient`]), tests |
//! | `accuracy_seeds.csv` | [`bench::AccuracySeedRow`] | `bench accuracy` | tests, a seed-set analysis |
//!
//! Reading is strict where no older file needs leniency (`deny_unknown_fields`: a misspelt or
//! foreign field is an error naming it; the figures' CSV files, which a person may have edited
//! or another tool written, are the exception); a field added after files were first written
//! carries `#[serde(default)]`, so those files still read. JSON has no NaN: serde writes a NaN as
//! `null`, and the readers here read `null` back as NaN wherever a plain number is expected
//! (`nan`). The JSON files are written with their keys sorted at every level (the order
//! they have always had), [`write_json`]. The run's CSV files write their numbers as Rust's
//! `{}` prints them ([`series`]), the benchmarks' as the csv crate does.

pub mod bench;
pub mod density;
#[cfg(feature = "cli")]
pub mod engine_bench;
pub mod files;
pub mod run;
pub mod series;
pub mod summary;

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// The JSON text of `value`: pretty, keys sorted at every level (through a
/// `serde_json::Value`, whose maps are sorted), so that files diff well and keep the layout
/// of the files written before these types existed.
pub fn json_text<T: Serialize>(value: &T) -> Result<String> {
    Ok(serde_json::to_string_pretty(&serde_json::to_value(value)?)?)
}

/// Write `value` to `path` as [`json_text`], atomically ([`files::write_atomic`]).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    files::write_atomic(path, json_text(value)?.as_bytes())
}

/// Read a JSON file as `T`; an error names the file, the line and the column.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).map_err(|err| {
        anyhow::anyhow!(
            "{}:{}: column {}: {err}",
            path.display(),
            err.line(),
            err.column()
        )
    })
}

/// Deserializers that read JSON's `null` (serde's spelling of NaN) back as NaN.
pub(crate) mod nan {
    use serde::{Deserialize, Deserializer};

    /// A number, `null` (JSON) or an empty field (CSV) as NaN.
    pub fn number<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// Four numbers (a2..a5 and their errors), each `null` as NaN.
    pub fn four<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 4], D::Error> {
        Ok(<[Option<f64>; 4]>::deserialize(d)?.map(|x| x.unwrap_or(f64::NAN)))
    }

    /// Four numbers or `null` (None), each number `null` as NaN.
    pub fn maybe_four<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 4]>, D::Error> {
        let v = Option::<[Option<f64>; 4]>::deserialize(d)?;
        Ok(v.map(|a| a.map(|x| x.unwrap_or(f64::NAN))))
    }
}
