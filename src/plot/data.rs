//! Reading a run directory's aggregated files: `timeseries.csv`, `vdf.csv` and `summary.json`
//! (the last through its one definition, [`crate::formats::summary`]).
//!
//! Parse errors name the file and the line (`path:line: what`). Missing numbers (an empty field,
//! `nan`) read as NaN and are left out of the figures; only `e`, `tau` and `T_mean` must be real.

use std::fs;
use std::path::Path;

use anyhow::{Context, Result, bail};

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
    /// Number of seeds averaged (NaN when the column is absent).
    pub seeds: f64,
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
    const REQUIRED: [&str; 3] = ["e", "tau", "T_mean"];
    const OPTIONAL: [&str; 10] = [
        "T_err", "a2_mean", "a2_err", "a3_mean", "a3_err", "a4_mean", "a4_err", "a5_mean",
        "a5_err", "seeds",
    ];
    let table = Table::read(path, &REQUIRED, &OPTIONAL)?;
    if table.rows.is_empty() {
        bail!("{}: no data rows", path.display());
    }
    let mut tagged = Vec::with_capacity(table.rows.len());
    for (line, v) in &table.rows {
        if !(v[2] > 0.0 && v[2].is_finite()) {
            bail!(
                "{}:{line}: T_mean must be a positive number, found {}",
                path.display(),
                v[2]
            );
        }
        let row = TimeRow {
            tau: v[1],
            t: v[2],
            t_err: v[3],
            a: [v[4], v[6], v[8], v[10]],
            a_err: [v[5], v[7], v[9], v[11]],
        };
        tagged.push((v[0], (row, v[12])));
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
    let table = Table::read(path, &["e", "x", "f_mean"], &["f_err"])?;
    let tagged = table
        .rows
        .iter()
        .map(|(_, v)| {
            let row = VdfRow {
                x: v[1],
                f: v[2],
                f_err: v[3],
            };
            (v[0], row)
        })
        .collect();
    Ok(group_by_e(tagged)
        .into_iter()
        .map(|(e, mut rows)| {
            rows.sort_by(|a, b| a.x.total_cmp(&b.x));
            Vdf { e, rows }
        })
        .collect())
}

fn read_text(path: &Path) -> Result<String> {
    fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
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

/// A numeric CSV file reduced to the wanted columns: the required ones, then the optional ones
/// (NaN where the column is absent).
#[derive(Debug)]
struct Table {
    /// (1-based line number, values in the order asked for).
    rows: Vec<(usize, Vec<f64>)>,
}

impl Table {
    fn read(path: &Path, required: &[&str], optional: &[&str]) -> Result<Self> {
        let text = read_text(path)?;
        Self::parse(path, &text, required, optional)
    }

    fn parse(path: &Path, text: &str, required: &[&str], optional: &[&str]) -> Result<Self> {
        let p = path.display();
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty());
        let Some((header_line, header)) = lines.next() else {
            bail!("{p}: empty file (no header line)");
        };
        let names: Vec<&str> = header
            .trim_start_matches('\u{feff}')
            .split(',')
            .map(str::trim)
            .collect();
        let index = |name: &str| names.iter().position(|n| *n == name);
        let mut columns: Vec<Option<usize>> = Vec::new();
        for name in required {
            match index(name) {
                Some(i) => columns.push(Some(i)),
                None => bail!("{p}:{header_line}: missing column `{name}` in header `{header}`"),
            }
        }
        columns.extend(optional.iter().map(|name| index(name)));
        let wanted: Vec<&str> = required.iter().chain(optional).copied().collect();
        let mut rows = Vec::new();
        for (line, content) in lines {
            let fields: Vec<&str> = content.split(',').map(str::trim).collect();
            if fields.len() != names.len() {
                bail!(
                    "{p}:{line}: expected {} fields as in the header, found {}: `{content}`",
                    names.len(),
                    fields.len()
                );
            }
            let mut values = Vec::with_capacity(columns.len());
            for (k, col) in columns.iter().enumerate() {
                let value = match col {
                    None => f64::NAN,
                    Some(i) => parse_number(fields[*i])
                        .with_context(|| format!("{p}:{line}: column `{}`", wanted[k]))?,
                };
                if k < 2 && !value.is_finite() {
                    bail!("{p}:{line}: column `{}` must be a finite number", wanted[k]);
                }
                values.push(value);
            }
            rows.push((line, values));
        }
        Ok(Self { rows })
    }
}

/// A CSV number; empty, `nan` and `null` are missing values (NaN).
fn parse_number(field: &str) -> Result<f64> {
    if field.is_empty() || field.eq_ignore_ascii_case("null") {
        return Ok(f64::NAN);
    }
    field
        .parse::<f64>()
        .map_err(|_| anyhow::anyhow!("`{field}` is not a number"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_errors_name_file_and_line() {
        let path = Path::new("x.csv");
        let err = Table::parse(path, "e,tau\n1,2\n1,zz\n", &["e", "tau"], &[]).unwrap_err();
        let msg = format!("{err:#}");
        assert!(msg.contains("x.csv:3") && msg.contains("zz"), "{msg}");
        let err = Table::parse(path, "e,tau\n1\n", &["e", "tau"], &[]).unwrap_err();
        assert!(format!("{err:#}").contains("x.csv:2"));
        let err = Table::parse(path, "e,x\n", &["e", "tau"], &[]).unwrap_err();
        assert!(format!("{err:#}").contains("missing column `tau`"));
        let t = Table::parse(path, "tau,e\n\n2, 1\n3,1\r\n", &["e"], &["tau", "q"]).unwrap();
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.rows[0].0, 3);
        assert_eq!(t.rows[1].1[..2], [1.0, 3.0]);
        assert!(t.rows[1].1[2].is_nan());
    }

    #[test]
    fn grouping_sorts_by_e() {
        let g = group_by_e(vec![(0.9, 1), (0.8, 2), (0.9 + 1e-12, 3)]);
        assert_eq!(g, vec![(0.8, vec![2]), (0.9, vec![1, 3])]);
    }
}
