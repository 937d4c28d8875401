//! Files on disk: atomic output (every file is written to a temporary sibling and renamed into
//! place, so a reader, or a crash, never sees a half-written file and a finished file is never
//! damaged), and CSV files of serde rows, written and read through the same row type.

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
    write_atomic(path, &csv_bytes(rows)?)
}

/// [`write_csv_rows`], with the header also when there is no row (taken from a default row):
/// the run's CSV files, whose header says what an empty file is.
pub fn write_csv_table<T: serde::Serialize + Default>(path: &Path, rows: &[T]) -> Result<()> {
    let bytes = if rows.is_empty() {
        let mut header = csv_bytes(&[T::default()])?;
        let end = header.iter().position(|&b| b == b'\n').map_or(0, |k| k + 1);
        header.truncate(end);
        header
    } else {
        csv_bytes(rows)?
    };
    write_atomic(path, &bytes)
}

fn csv_bytes<T: serde::Serialize>(rows: &[T]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))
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
