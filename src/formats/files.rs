//! Files on disk: atomic output (every file is written to a temporary sibling and renamed into
//! place, so a reader, or a crash, never sees a half-written file and a finished file is never
//! damaged), and CSV files of serde rows, written and read through the same row type: strictly
//! ([`read_csv_rows`]) or, for the files the figures are drawn from, leniently
//! ([`read_csv_lenient`]).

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

/// The serde records of a numeric CSV file that a person may have edited or another tool
/// written, each with its line number (1-based): columns in any order (each field is read by
/// its header name), blank lines, CRLF, a byte order mark and spaces around fields allowed;
/// `null` and `nan` (any case) are emptied, so that they read as an empty field, a missing
/// value. Which columns must be there and how a missing value reads are `T`'s to say
/// (`#[serde(default)]`, an `Option`, a NaN for an empty field). An error names the file and
/// the line: `path:line: missing column `x` in header `...``, `path:line: expected N fields as
/// in the header, found M: `...``, `path:line: column `x`: `zz` is not a number`.
pub fn read_csv_lenient<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<(u64, T)>> {
    let p = path.display();
    let text = std::fs::read(path).with_context(|| format!("cannot read {p}"))?;
    let lines = Lines::new(&text);
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_slice());
    let csv_error = |e: csv::Error| match e.position() {
        Some(pos) => anyhow::anyhow!("{p}:{}: {e}", lines.at(pos)),
        None => anyhow::anyhow!("cannot read {p}: {e}"),
    };
    let headers = rdr.headers().map_err(csv_error)?.clone();
    if headers.is_empty() {
        anyhow::bail!("{p}: empty file (no header line)");
    }
    let header_line = headers.position().map_or(1, |pos| lines.at(pos));
    let header = headers.iter().collect::<Vec<_>>().join(",");
    // The columns `T` requires, found before any row (also in a file without rows): a row of
    // zeros under this header reads unless a required column is missing.
    let zeros = csv::StringRecord::from(vec!["0"; headers.len()]);
    if let Err(e) = zeros.deserialize::<T>(Some(&headers))
        && let csv::ErrorKind::Deserialize { err, .. } = e.kind()
        && let Some(name) = err
            .kind()
            .to_string()
            .strip_prefix("missing field `")
            .and_then(|m| m.strip_suffix('`'))
    {
        anyhow::bail!("{p}:{header_line}: missing column `{name}` in header `{header}`");
    }
    let mut rows = Vec::new();
    for record in rdr.records() {
        let record = record.map_err(csv_error)?;
        if record.len() == 1 && record[0].is_empty() {
            continue; // a line of spaces
        }
        let line = record.position().map_or(0, |pos| lines.at(pos));
        if record.len() != headers.len() {
            anyhow::bail!(
                "{p}:{line}: expected {} fields as in the header, found {}: `{}`",
                headers.len(),
                record.len(),
                record.iter().collect::<Vec<_>>().join(",")
            );
        }
        let record: csv::StringRecord = record
            .iter()
            .map(|f| {
                let missing = ["null", "nan"].iter().any(|m| f.eq_ignore_ascii_case(m));
                if missing { "" } else { f }
            })
            .collect();
        let row = record.deserialize(Some(&headers)).map_err(|e| {
            let csv::ErrorKind::Deserialize { err, .. } = e.kind() else {
                return anyhow::anyhow!("{p}:{line}: {e}");
            };
            let Some(column) = err.field().map(|i| i as usize) else {
                return anyhow::anyhow!("{p}:{line}: {}", err.kind());
            };
            let (name, value) = (&headers[column], &record[column]);
            match err.kind() {
                csv::DeserializeErrorKind::ParseFloat(_) => {
                    anyhow::anyhow!("{p}:{line}: column `{name}`: `{value}` is not a number")
                }
                csv::DeserializeErrorKind::ParseInt(_) => {
                    anyhow::anyhow!("{p}:{line}: column `{name}`: `{value}` is not a count")
                }
                kind => anyhow::anyhow!("{p}:{line}: column `{name}`: {kind}"),
            }
        })?;
        rows.push((line, row));
    }
    Ok(rows)
}

/// Line numbers of a CSV text from the byte positions of its records, which the csv crate
/// gives before the blank lines it skips (its own line numbers do not count those).
struct Lines<'a> {
    text: &'a [u8],
    /// The byte offsets of the text's newlines.
    newlines: Vec<usize>,
}

impl<'a> Lines<'a> {
    fn new(text: &'a [u8]) -> Self {
        let newlines = (0..text.len()).filter(|&i| text[i] == b'\n').collect();
        Self { text, newlines }
    }

    /// The line (1-based) of the record at `pos`: of its first byte past the line ends.
    fn at(&self, pos: &csv::Position) -> u64 {
        let mut start = (pos.byte() as usize).min(self.text.len());
        while start < self.text.len() && matches!(self.text[start], b'\r' | b'\n') {
            start += 1;
        }
        1 + self.newlines.partition_point(|&i| i < start) as u64
    }
}
