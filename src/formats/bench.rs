//! The rows of `granular bench stages` (JSON lines) and `granular bench accuracy` (JSON lines
//! and `accuracy.csv`, and the per-seed values behind each of its points, `accuracy_seeds.csv`).

use std::path::Path;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::files::{read_csv_rows, write_csv_rows};

/// One measurement of `granular bench stages` (a JSON line).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchRow {
    /// `kick`, `com`, `moments`, `step` (moments + kick + COM, a sampling step), `kick+com` (the
    /// step without moments: the thermostat's cost at every other step), `upload` (velocities +
    /// ids + parameters), `download` (velocities).
    pub stage: String,
    /// `cpu` or `gpu`.
    pub backend: String,
    /// Number of particles N.
    pub n: usize,
    /// CPU threads (rayon pool size); 0 for GPU rows.
    pub threads: usize,
    /// Median wall time per call, in milliseconds.
    pub ms: f64,
    /// Whether the time includes moving the velocities between host and device (always true on
    /// the CPU, where there is nothing to move).
    pub transfers: bool,
    /// Implementation description (device name, precision).
    pub device: String,
}

impl BenchRow {
    /// The row as one JSON line.
    pub fn json(&self) -> String {
        serde_json::to_string(self).expect("plain struct serialises")
    }
}

/// One point of `granular bench accuracy` (a row of `accuracy.csv`, a JSON line on stdout).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccuracyRow {
    /// Stage backend as requested (`cpu`, `gpu`, `gpu-f32`) and as described by the stages.
    pub backend: String,
    pub e: f64,
    pub kicks_per_free_time: f64,
    pub dt: f64,
    pub n: usize,
    pub seeds: u64,
    /// Collisions per particle averaged over (per seed).
    pub window: f64,
    /// Law of xi (`thermostat.noise`: uniform, gaussian, matched). Empty in CSVs written
    /// before the column existed: read as the study's uniform xi (see
    /// `statistics::accuracy::GroupFit::noise`).
    #[serde(default)]
    pub noise: String,
    #[serde(rename = "T_ss")]
    pub t_ss: f64,
    #[serde(rename = "T_ss_err")]
    pub t_ss_err: f64,
    #[serde(rename = "T_theory")]
    pub t_theory: f64,
    pub a2: f64,
    pub a2_err: f64,
    pub a3: f64,
    pub a3_err: f64,
    pub a2_theory: f64,
    pub a3_theory: f64,
    /// T_ss / T_ss(smallest dt) - 1.
    pub t_bias_vs_fine: f64,
    /// a2 - a2(smallest dt).
    pub a2_bias_vs_fine: f64,
    /// The standard errors this point's per-sample statistics give at the `study` scene's N,
    /// window and seeds: of T_ss relative, of a2, of a3.
    #[serde(rename = "T_rel_err_at_study")]
    pub t_rel_err_at_study: f64,
    pub a2_err_at_study: f64,
    pub a3_err_at_study: f64,
    pub wall_s: f64,
    /// Engine plus stage seconds per particle per collision, the cost of one sample.
    pub us_per_particle_tau: f64,
}

/// Write `rows` as `accuracy.csv` (a header of the field names, then one line per row),
/// atomically.
pub fn write_accuracy_csv(path: &Path, rows: &[AccuracyRow]) -> Result<()> {
    write_csv_rows(path, rows)
}

/// The rows of an `accuracy.csv` ([`write_accuracy_csv`], or a build's before the `noise`
/// column); an error names the file and the line.
pub fn read_accuracy_csv(path: &Path) -> Result<Vec<AccuracyRow>> {
    read_csv_rows(path)
}

/// One seed of one point of `granular bench accuracy` (a row of `accuracy_seeds.csv`): the
/// point's coordinates and the seed's own steady-state averages over the window, so that an
/// analysis across seeds or seed sets (the spread of T_ss over seed sets, an ANOVA) needs no
/// rerun. The point's row in `accuracy.csv` is the merge of its seeds' rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccuracySeedRow {
    /// The point: as in [`AccuracyRow`].
    pub backend: String,
    pub e: f64,
    pub kicks_per_free_time: f64,
    pub dt: f64,
    pub n: usize,
    /// Collisions per particle averaged over.
    pub window: f64,
    pub noise: String,
    /// The seed (`seeds.first` + k).
    pub seed: u64,
    /// The seed's time average of T over the window and its batch-means standard error (10
    /// batches; 0 with fewer than 20 samples).
    #[serde(rename = "T_ss")]
    pub t_ss: f64,
    #[serde(rename = "T_ss_err")]
    pub t_ss_err: f64,
    /// Time averages of a2..a5 and their batch-means errors.
    pub a2: f64,
    pub a2_err: f64,
    pub a3: f64,
    pub a3_err: f64,
    pub a4: f64,
    pub a4_err: f64,
    pub a5: f64,
    pub a5_err: f64,
    /// Samples in the window.
    pub samples: usize,
    /// Collisions per particle per unit time over the window.
    pub collision_rate: f64,
}

/// Write `rows` as `accuracy_seeds.csv`, atomically.
pub fn write_accuracy_seeds_csv(path: &Path, rows: &[AccuracySeedRow]) -> Result<()> {
    write_csv_rows(path, rows)
}

/// The rows of an `accuracy_seeds.csv`; an error names the file and the line.
pub fn read_accuracy_seeds_csv(path: &Path) -> Result<Vec<AccuracySeedRow>> {
    read_csv_rows(path)
}
