//! Files on disk: atomic output (every file is written to a temporary sibling and renamed into
//! place, so a reader, or a crash, never sees a half-written file and a finished file is never
//! damaged), and the numeric CSV files of a run, written from formatted fields and read back
//! as rows of numbers.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};

/// Write `bytes` to `path` atomically (temp file in the same directory, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating directory {}", dir.display()))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all().ok();
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// Write `rows` as a CSV file of serde records (a header of the field names, then one line
/// per row), atomically.
pub fn write_csv_rows<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    write_atomic(path, &bytes)
}

/// The serde records of a CSV file written by [`write_csv_rows`]; an error names the file and
/// the line.
pub fn read_csv_rows<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let mut rdr =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    rdr.deserialize()
        .enumerate()
        .map(|(k, r)| r.with_context(|| format!("{} line {}", path.display(), k + 2)))
        .collect()
}

/// CSV text from a header and rows of already formatted fields.
pub fn csv_text(header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for row in rows {
        w.write_record(&row)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))
}

/// Shortest round-trip text of an f64 (what `{}` prints), so CSV files reproduce the numbers.
pub fn num(x: f64) -> String {
    format!("{x}")
}

/// Rows of a CSV file of numbers (after the header), each with `N` columns; an error names the
/// file, the line and the column.
pub fn read_numbers<const N: usize>(path: &Path) -> Result<Vec<[f64; N]>> {
    let mut rdr =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rows = Vec::new();
    for (line, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{} line {}", path.display(), line + 2))?;
        let mut row = [0.0; N];
        for (k, x) in row.iter_mut().enumerate() {
            *x = rec.get(k).and_then(|x| x.parse().ok()).with_context(|| {
                format!(
                    "{} line {}: column {} is not a number",
                    path.display(),
                    line + 2,
                    k + 1
                )
            })?;
        }
        rows.push(row);
    }
    Ok(rows)
}
