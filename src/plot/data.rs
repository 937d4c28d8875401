//! Reading a run directory's aggregated files: `timeseries.csv`, `vdf.csv` and `summary.json`,
//! each through its one definition ([`crate::formats::series`], [`crate::formats::summary`]),
//! the CSV files leniently ([`crate::formats::files::read_csv_lenient`]: columns in any order,
//! the optional ones may be absent).
//!
//! Parse errors name the file and the line (`path:line: what`). Missing numbers (an empty field,
//! `nan`, `null`) read as NaN and are left out of the figures; only `e`, `tau` and `T_mean` (in
//! `vdf.csv`: `e`, `x` and `f_mean`) must be there, and `e`, `tau` (`e`, `x`) must be real.

use std::path::Path;

use anyhow::{Result, bail};

use crate::formats::files::read_csv_lenient;
use crate::formats::series::{EnsembleTimeseriesRow, EnsembleVdfPoint};
pub use crate::formats::summary::{E_TOL, RunSummary, Summary};

/// One sample of `timeseries.csv`.
#[derive(Debug, Clone, Copy)]
pub struct TimeRow {
    /// Collisions per particle since the switch-on of e < 1.
    pub tau: f64,
    /// Temperature, mean over seeds.
    pub t: f64,
    /// Standard error of `t` (NaN when absent).
    pub t_err: f64,
    /// a2..a5, mean over seeds.
    pub a: [f64; 4],
    /// Standard errors of `a`.
    pub a_err: [f64; 4],
}

/// All samples of one e, sorted by tau.
#[derive(Debug, Clone)]
pub struct TimeSeries {
    /// Coefficient of restitution.
    pub e: f64,
    /// Samples, tau ascending.
    pub rows: Vec<TimeRow>,
    /// T(0): `T_mean` of the tau = 0 row (rows before it, tau < 0, are drawn too).
    pub t0: f64,
    /// Number of seeds averaged (None when the column is absent or empty).
    pub seeds: Option<usize>,
}

/// One bin of `vdf.csv`.
#[derive(Debug, Clone, Copy)]
pub struct VdfRow {
    /// Scaled velocity component v_x / sqrt(T).
    pub x: f64,
    /// Normalised distribution, mean over seeds.
    pub f: f64,
    /// Standard error of `f`.
    pub f_err: f64,
}

/// The steady-state velocity distribution of one e, x ascending.
#[derive(Debug, Clone)]
pub struct Vdf {
    /// Coefficient of restitution.
    pub e: f64,
    /// Bins, x ascending.
    pub rows: Vec<VdfRow>,
}

/// Everything the figures are drawn from.
#[derive(Debug, Clone)]
pub struct RunData {
    /// `timeseries.csv`, grouped by e (ascending).
    pub series: Vec<TimeSeries>,
    /// `vdf.csv` grouped by e (ascending); empty when the file is absent.
    pub vdf: Vec<Vdf>,
    /// `summary.json`, when present.
    pub summary: Option<Summary>,
}

/// Reads a run directory: `timeseries.csv` is required, `vdf.csv` and `summary.json` optional.
pub fn load(dir: &Path) -> Result<RunData> {
    let series = read_timeseries(&dir.join("timeseries.csv"))?;
    let vdf_path = dir.join("vdf.csv");
    let vdf = if vdf_path.exists() {
        read_vdf(&vdf_path)?
    } else {
        Vec::new()
    };
    let summary_path = dir.join("summary.json");
    let summary = if summary_path.exists() {
        Some(crate::formats::read_json(&summary_path)?)
    } else {
        None
    };
    Ok(RunData {
        series,
        vdf,
        summary,
    })
}

/// Parses `timeseries.csv` into one series per e.
pub fn read_timeseries(path: &Path) -> Result<Vec<TimeSeries>> {
    let rows = read_csv_lenient::<EnsembleTimeseriesRow>(path)?;
    if rows.is_empty() {
        bail!("{}: no data rows", path.display());
    }
    let mut tagged = Vec::with_capacity(rows.len());
    for (line, r) in rows {
        finite(path, line, [("e", r.e), ("tau", r.tau)])?;
        if !(r.t_mean > 0.0 && r.t_mean.is_finite()) {
            bail!(
                "{}:{line}: T_mean must be a positive number, found {}",
                path.display(),
                r.t_mean
            );
        }
        let row = TimeRow {
            tau: r.tau,
            t: r.t_mean,
            t_err: r.t_err,
            a: [r.a2_mean, r.a3_mean, r.a4_mean, r.a5_mean],
            a_err: [r.a2_err, r.a3_err, r.a4_err, r.a5_err],
        };
        tagged.push((r.e, (row, r.seeds)));
    }
    group_by_e(tagged)
        .into_iter()
        .map(|(e, mut rows)| {
            rows.sort_by(|a, b| a.0.tau.total_cmp(&b.0.tau));
            let Some(&(zero, seeds)) = rows.iter().find(|(r, _)| r.tau.abs() < 1e-9) else {
                bail!(
                    "{}: e = {e}: no tau = 0 row (smallest tau is {}), so T(0) is unknown",
                    path.display(),
                    rows[0].0.tau
                );
            };
            Ok(TimeSeries {
                e,
                t0: zero.t,
                seeds,
                rows: rows.into_iter().map(|(r, _)| r).collect(),
            })
        })
        .collect()
}

/// Parses `vdf.csv` into one distribution per e (the `maxwell` column is not needed: the
/// Maxwellian is drawn from its formula).
pub fn read_vdf(path: &Path) -> Result<Vec<Vdf>> {
    let mut tagged = Vec::new();
    for (line, r) in read_csv_lenient::<EnsembleVdfPoint>(path)? {
        finite(path, line, [("e", r.e), ("x", r.x)])?;
        let row = VdfRow {
            x: r.x,
            f: r.f,
            f_err: r.f_err,
        };
        tagged.push((r.e, row));
    }
    Ok(group_by_e(tagged)
        .into_iter()
        .map(|(e, mut rows)| {
            rows.sort_by(|a, b| a.x.total_cmp(&b.x));
            Vdf { e, rows }
        })
        .collect())
}

/// The columns a row is grouped and sorted by must be real numbers.
fn finite<const N: usize>(path: &Path, line: u64, columns: [(&str, f64); N]) -> Result<()> {
    match columns.iter().find(|(_, v)| !v.is_finite()) {
        Some((name, _)) => bail!(
            "{}:{line}: column `{name}` must be a finite number",
            path.display()
        ),
        None => Ok(()),
    }
}

/// Groups values by e (within [`E_TOL`]), e ascending, keeping the order within a group.
fn group_by_e<T>(mut tagged: Vec<(f64, T)>) -> Vec<(f64, Vec<T>)> {
    tagged.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut groups: Vec<(f64, Vec<T>)> = Vec::new();
    for (e, item) in tagged {
        match groups.last_mut() {
            Some((ge, items)) if (e - *ge).abs() < E_TOL => items.push(item),
            _ => groups.push((e, vec![item])),
        }
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file written here (under the system's temporary directory), read as `vdf.csv`.
    fn vdf_of(name: &str, text: &str) -> Result<Vec<Vdf>> {
        let path = std::env::temp_dir().join(format!("granular-{}-{name}", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let read = read_vdf(&path);
        std::fs::remove_file(&path).unwrap();
        read
    }

    #[test]
    fn csv_errors_name_file_line_and_column() {
        for (name, text, error) in [
            (
                "zz.csv",
                "e,x,f_mean\n1,2,3\n1,zz,3\n",
                "zz.csv:3: column `x`: `zz` is not a number",
            ),
            (
                "short.csv",
                "e,x,f_mean\n\n1\n",
                "short.csv:3: expected 3 fields as in the header, found 1: `1`",
            ),
            (
                "col.csv",
                "\ne,f_mean\n",
                "col.csv:2: missing column `x` in header `e,f_mean`",
            ),
            (
                "nan.csv",
                "e,x,f_mean\n1,nan,3\n",
                "nan.csv:2: column `x` must be a finite number",
            ),
            ("empty.csv", "", "empty.csv: empty file (no header line)"),
        ] {
            let msg = format!("{:#}", vdf_of(name, text).unwrap_err());
            assert!(msg.ends_with(error), "{msg}");
        }
    }

    #[test]
    fn csv_reads_leniently() {
        let text = "\u{feff}x , f_mean,e,extra\r\n\r\n  \r\n2, 1,0.9,q\r\n1,null,0.9,\r\n-1,,0.8,";
        let v = vdf_of("odd.csv", text).unwrap();
        assert_eq!(v.len(), 2);
        assert_eq!((v[0].e, v[0].rows.len(), v[0].rows[0].x), (0.8, 1, -1.0));
        let r = &v[1].rows;
        assert_eq!((r[0].x, r[1].x, r[1].f), (1.0, 2.0, 1.0));
        assert!(r[0].f.is_nan() && r[0].f_err.is_nan() && v[0].rows[0].f.is_nan());
    }

    #[test]
    fn grouping_sorts_by_e() {
        let g = group_by_e(vec![(0.9, 1), (0.8, 2), (0.9 + 1e-12, 3)]);
        assert_eq!(g, vec![(0.8, vec![2]), (0.9, vec![1, 3])]);
    }
}
