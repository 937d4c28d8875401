//! The JSON lines of `granular bench engine`: [`EngineBenchRow`] (one measurement) and, with
//! `--versus`, [`VersusRow`] (two engines that differ in one parameter).
//!
//! Each engine counts its own kind of bookkeeping event, and each has its own field:
//! `escapes` (synchronised engine: a particle reaching the edge of its skin), `crossings`
//! (free flight: a cell crossing), `truncations` (swept boxes: a substep ended early); the
//! others' fields are `null`. Likewise `substeps` (synchronised and swept-box engines) and
//! `calls` (free flight, swept boxes). Rows of builds before these fields put all three events
//! in `escapes` and the free-flight calls in `substeps`; [`EngineBenchRow::from_json`] reads
//! them with each count under its own name.

use std::str::FromStr;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use crate::engine::{PhaseTimes, Regime};

/// The two modes of the engine benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BenchMode {
    /// A Maxwellian gas at T = 1 in long steps; cost per collision.
    Elastic,
    /// The study's regime, every velocity kicked every dt; cost per particle-step.
    Kicked,
}

impl std::fmt::Display for BenchMode {
    /// `elastic` or `kicked`, as in the rows.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Elastic => "elastic",
            Self::Kicked => "kicked",
        })
    }
}

/// Which engine a benchmark runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum EngineKind {
    /// [`Engine`](crate::engine::Engine): synchronised substeps, no cell crossings.
    Synced,
    /// [`FreeFlightEngine`](crate::engine::FreeFlightEngine): asynchronous, fixed cells, crossing events.
    FreeFlight,
    /// [`SweptEngine`](crate::engine::SweptEngine): synchronised substeps, per-particle swept boxes.
    Swept,
}

/// The parameter the second engine of a comparison changes (the first keeps the options').
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "parameter", content = "value", rename_all = "kebab-case")]
pub enum Versus {
    /// The swept-box engine's column side or the free-flight engine's cell side (diameters).
    CellWidth(f64),
    /// The swept-box engine's substep reach (diameters travelled at the rms speed).
    Reach(f64),
    /// The synchronised engine's smallest column side ([`SyncTuning::min_cell_width`](crate::engine::SyncTuning::min_cell_width)).
    MinCellWidth(f64),
    /// The synchronised engine's skin bound ([`SyncTuning::max_skin`](crate::engine::SyncTuning::max_skin), diameters).
    MaxSkin(f64),
    /// The synchronised engine's regime ([`SyncTuning::regime`](crate::engine::SyncTuning::regime): `auto`, `sweep` or
    /// `near-list`).
    Regime(Regime),
}

/// The keys of `--versus`, for its messages.
pub(crate) const KEYS: &str =
    "cell-width (swept, free-flight), reach (swept), min-cell-width, max-skin, regime (synced)";

impl FromStr for Versus {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (key, value) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}` is not KEY=VALUE (e.g. cell-width=6); keys: {KEYS}"))?;
        if key == "regime" {
            use clap::ValueEnum;
            return Regime::from_str(value, false)
                .map(Self::Regime)
                .map_err(|_| {
                    format!("`{s}`: the regime `{value}` is not one of auto, sweep, near-list")
                });
        }
        let v: f64 = value
            .parse()
            .map_err(|_| format!("`{s}`: the value `{value}` is not a number"))?;
        let (kind, least): (fn(f64) -> Self, f64) = match key {
            "cell-width" => (Self::CellWidth, 1.0),
            "reach" => (Self::Reach, 0.0),
            "min-cell-width" => (Self::MinCellWidth, 1.0),
            "max-skin" => (Self::MaxSkin, 0.0),
            _ => return Err(format!("`{s}`: unknown key `{key}`; keys: {KEYS}")),
        };
        if !(v.is_finite() && v > least) {
            return Err(format!(
                "`{s}`: {key} must be a finite number above {least}"
            ));
        }
        Ok(kind(v))
    }
}

impl std::fmt::Display for Versus {
    /// As given on the command line: `cell-width=6`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (key, v, _) = self.parts();
        write!(f, "{key}={v}")
    }
}

impl Versus {
    /// The command-line key, the value and the engines the parameter belongs to.
    fn parts(&self) -> (&'static str, String, &'static [EngineKind]) {
        use EngineKind::{FreeFlight, Swept, Synced};
        match *self {
            Self::CellWidth(v) => ("cell-width", v.to_string(), &[Swept, FreeFlight]),
            Self::Reach(v) => ("reach", v.to_string(), &[Swept]),
            Self::MinCellWidth(v) => ("min-cell-width", v.to_string(), &[Synced]),
            Self::MaxSkin(v) => ("max-skin", v.to_string(), &[Synced]),
            Self::Regime(r) => {
                use clap::ValueEnum;
                let name = r.to_possible_value().map(|p| p.get_name().to_string());
                ("regime", name.unwrap_or_default(), &[Synced])
            }
        }
    }

    /// Whether the parameter is one of `engine`'s, or which engines it belongs to.
    pub fn check(&self, engine: EngineKind) -> Result<(), String> {
        let (name, _, engines) = self.parts();
        if engines.contains(&engine) {
            Ok(())
        } else {
            Err(format!(
                "--versus {name} is not a parameter of the {engine:?} engine; keys: {KEYS}"
            ))
        }
    }
}

/// The density of `granular bench engine` lines without a `density` field.
fn study_density() -> f64 {
    0.02
}

/// One engine benchmark measurement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineBenchRow {
    /// Particles N.
    pub n: usize,
    /// Number density n (sigma^-3); lines written before the field have the study's 0.02.
    #[serde(default = "study_density")]
    pub density: f64,
    /// The mode measured.
    pub mode: BenchMode,
    /// The engine measured.
    pub engine: EngineKind,
    /// Cell side of the free-flight engine, column side of the swept-box engine (diameters).
    pub cell_width: Option<f64>,
    /// Substep reach of the swept-box engine (diameters at the rms speed).
    pub reach: Option<f64>,
    /// Engine threads.
    pub threads: usize,
    /// Collisions in the measurement.
    pub collisions: u64,
    /// Engine microseconds per collision.
    pub us_per_collision: f64,
    /// Engine only, per particle and kick interval (kicked mode).
    pub ns_per_particle_step: Option<f64>,
    /// Engine plus the CPU stages: Philox kick and COM reset (kicked mode).
    pub ns_per_particle_step_with_kick: Option<f64>,
    /// Kicked steps measured (0 in the elastic mode).
    pub steps: u64,
    /// Restitution e of the kicked mode's gas.
    pub restitution: Option<f64>,
    /// The stages timed with the engine (kicked mode): the real CPU stages.
    pub stages: Option<String>,
    /// Kicks per mean free time at the gas's temperature (kicked mode): 1 / (omega dt).
    pub kicks_per_free_time: Option<f64>,
    /// The regime the synchronised engine chose (its last call's).
    pub regime: Option<Regime>,
    /// Near-list rebuilds per kicked step (synchronised engine, kicked mode).
    pub rebuilds_per_step: Option<f64>,
    /// Substeps (synchronised and swept-box engines; `null` for free flight, which has none).
    pub substeps: Option<u64>,
    /// Calls of `advance` (free flight and swept boxes).
    #[serde(default)]
    pub calls: Option<u64>,
    /// Escapes of the synchronised engine: a particle reaching the edge of its skin,
    /// re-anchored into its new column.
    pub escapes: Option<u64>,
    /// Cell crossings of the free-flight engine.
    #[serde(default)]
    pub crossings: Option<u64>,
    /// Substeps of the swept-box engine ended early by a collision that made a box too long.
    #[serde(default)]
    pub truncations: Option<u64>,
    /// Pair-time evaluations per collision.
    pub pair_tests_per_collision: f64,
    /// Column entries per particle and substep (swept-box engine).
    pub entries_per_particle_substep: Option<f64>,
    /// Where the synchronised engine's time goes, per particle-step in ns (kicked mode).
    pub phase_ns_per_particle_step: Option<PhaseTimes>,
    /// Where the synchronised engine's time goes, per collision in us (elastic mode).
    pub phase_us_per_collision: Option<PhaseTimes>,
    /// The gas's temperature at the end.
    pub temperature: f64,
    /// Kick interval dt (kicked mode).
    pub kick_dt: Option<f64>,
    /// Wall seconds measured.
    pub wall_s: f64,
}

impl EngineBenchRow {
    /// One human-readable line (the JSON row is the record).
    pub fn summary(&self) -> String {
        format!(
            "n={} mode={} engine={:?}{} threads={}{}{}: {:.2} us/collision{}{}",
            self.n,
            self.mode,
            self.engine,
            self.regime.map(|r| format!(" ({r:?})")).unwrap_or_default(),
            self.threads,
            self.cell_width
                .map(|w| format!(" cell={w}"))
                .unwrap_or_default(),
            self.reach
                .map(|r| format!(" reach={r}"))
                .unwrap_or_default(),
            self.us_per_collision,
            self.ns_per_particle_step
                .map(|x| format!(", {x:.1} ns/particle-step"))
                .unwrap_or_default(),
            self.ns_per_particle_step_with_kick
                .map(|x| format!(" ({x:.1} with the stages)"))
                .unwrap_or_default()
        )
    }

    /// A row from its JSON line, a line of an earlier build included: there `escapes` held
    /// the free-flight engine's crossings and the swept-box engine's truncations, and
    /// `substeps` the free-flight engine's calls; they are moved to their own fields.
    pub fn from_json(line: &str) -> Result<Self> {
        let mut row: Self = serde_json::from_str(line)?;
        match row.engine {
            EngineKind::Synced => {}
            EngineKind::FreeFlight if row.escapes.is_some() => {
                row.crossings = row.escapes.take();
                row.calls = row.substeps.take();
            }
            EngineKind::Swept if row.escapes.is_some() => {
                row.truncations = row.escapes.take();
            }
            EngineKind::FreeFlight | EngineKind::Swept => {}
        }
        Ok(row)
    }
}

/// The unit of a [`VersusRow`]'s costs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostUnit {
    /// Engine microseconds per collision (elastic mode).
    UsPerCollision,
    /// Engine nanoseconds per particle-step (kicked mode).
    NsPerParticleStep,
}

impl std::fmt::Display for CostUnit {
    /// `us_per_collision` or `ns_per_particle_step`, as in the rows.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::UsPerCollision => "us_per_collision",
            Self::NsPerParticleStep => "ns_per_particle_step",
        })
    }
}

/// A comparison of two engines that differ in one parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VersusRow {
    /// Particles N.
    pub n: usize,
    /// The mode measured.
    pub mode: BenchMode,
    /// The engine compared with itself.
    pub engine: EngineKind,
    /// Engine threads.
    pub threads: usize,
    /// The second engine's parameter (the first runs with the options' values).
    pub versus: Versus,
    /// `us_per_collision` (elastic) or `ns_per_particle_step` (kicked, engine only).
    pub unit: CostUnit,
    /// The first engine's cost, in `unit`.
    pub cost: f64,
    /// The second engine's cost, in `unit`.
    pub versus_cost: f64,
    /// `versus_cost / cost`.
    pub ratio: f64,
    /// Median of the rounds' ratios (their spread is the noise of one round).
    pub round_ratio_median: f64,
    /// Quartiles of the rounds' ratios.
    pub round_ratio_quartiles: [f64; 2],
    /// The CPU stages' cost (kick and COM reset, the same for both; kicked mode), in
    /// `unit`: add it to `cost` and `versus_cost` for a step's whole cost.
    pub stages_ns_per_particle_step: Option<f64>,
    /// The first synchronised engine's regime (its last call's).
    pub regime: Option<Regime>,
    /// The second's.
    pub versus_regime: Option<Regime>,
    /// Rounds: turns of each engine (calls, or kicked steps).
    pub rounds: usize,
    /// Collisions of the first engine.
    pub collisions: u64,
    /// Collisions of the second (the same: both engines are exact).
    pub versus_collisions: u64,
}

impl VersusRow {
    /// One human-readable line (the JSON row is the record).
    pub fn summary(&self) -> String {
        format!(
            "n={} mode={} engine={:?}{} threads={}: {:.4} against {:.4} {} with {}: ratio {:.4} (rounds: median {:.4}, quartiles {:.4}-{:.4}, {} rounds){}",
            self.n,
            self.mode,
            self.engine,
            self.regime.map(|r| format!(" ({r:?})")).unwrap_or_default(),
            self.threads,
            self.cost,
            self.versus_cost,
            self.unit,
            self.versus,
            self.ratio,
            self.round_ratio_median,
            self.round_ratio_quartiles[0],
            self.round_ratio_quartiles[1],
            self.rounds,
            self.stages_ns_per_particle_step
                .map(|x| format!("; stages {x:.1}"))
                .unwrap_or_default()
        )
    }
}
