//! `tasks/<task>/run.json`: what one finished task records (its identity, the program and
//! backend that ran it, the end state's counters, its steady-state averages and the engine's
//! work).

use serde::{Deserialize, Deserializer, Serialize};

use super::nan;
use crate::engine::Regime;
use crate::scene::Scene;

/// The `run.json` of one task (seed, e).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunJson {
    /// Crate version of the build that ran the task.
    pub program_version: String,
    /// The resolved scene of the run.
    pub scene: Scene,
    /// The dynamics that ran: written only for `dsmc` (absent: `md`, so MD files keep the
    /// bytes of the builds before the field).
    #[serde(default, skip_serializing_if = "crate::scene::Method::is_md")]
    pub method: crate::scene::Method,
    /// The task's seed.
    pub seed: u64,
    /// Its restitution coefficient e.
    pub e: f64,
    /// The index of e in `run.restitution`.
    pub e_index: usize,
    /// The Philox key of its kicks (the task id's `kick_seed`, `src/run/task.rs`).
    pub kick_seed: u64,
    /// The stages that ran, as they describe themselves (`cpu (f64, 1 threads)`, an adapter).
    pub backend: String,
    /// What was chosen and why (empty in files of builds before the field).
    #[serde(default)]
    pub backend_choice: String,
    /// Particles N.
    pub n: usize,
    /// Side L of the periodic box.
    pub box_length: f64,
    /// Steps of dt taken after the switch.
    pub steps: u64,
    /// Collisions since the switch.
    pub collisions: u64,
    /// Collisions per particle since the switch.
    pub tau: f64,
    /// Physical time since the switch.
    pub time: f64,
    /// The temperature at the switch (the relaxed state's).
    pub temperature_at_switch: f64,
    /// Whether this task computed its seed's relaxation or read it (absent in files of builds
    /// before the field).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relaxation: Option<Relaxation>,
    /// Steady-state averages over the window.
    pub steady: Steady,
    /// The engine that advanced the task and its work.
    #[serde(deserialize_with = "counters_on_disk")]
    pub engine: EngineCounters,
    /// Wall seconds of the task (across resumes).
    pub wall_s: f64,
}

/// Where a task's relaxed state came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Relaxation {
    /// This task ran the seed's relaxation.
    Computed,
    /// Another task of the seed had, and this one read its state from `relaxed/`.
    Read,
}

/// Steady-state averages of one task over the samples with tau >= `sampling.steady_from_tau`
/// (`null` in the file, for a window without samples, reads as NaN).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Steady {
    /// Samples in the window.
    pub samples: usize,
    /// Mean temperature.
    #[serde(deserialize_with = "nan::number")]
    pub temperature: f64,
    /// Its batch-means standard error (10 batches; 0 with fewer than 20 samples).
    #[serde(deserialize_with = "nan::number")]
    pub temperature_err: f64,
    /// Mean a2..a5.
    #[serde(deserialize_with = "nan::four")]
    pub a: [f64; 4],
    /// Their batch-means standard errors.
    #[serde(deserialize_with = "nan::four")]
    pub a_err: [f64; 4],
    /// Collisions per particle per unit time over the window.
    #[serde(deserialize_with = "nan::number")]
    pub collisions_per_particle_per_time: f64,
}

/// The work of the engine that advanced a task, tagged by the engine (`"engine"` in the file):
/// each engine's own counters under their own names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "engine", deny_unknown_fields)]
pub enum EngineCounters {
    /// The synchronised [`crate::engine::Engine`] (heated runs).
    #[serde(rename = "synchronised")]
    Synchronised {
        /// The regime of its last call (absent in files of builds before the regimes).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        last_regime: Option<Regime>,
        /// Substeps.
        substeps: u64,
        /// Escapes: a particle reaching the edge of its skin, re-anchored into its new column.
        escapes: u64,
        /// Pair-time evaluations (the sweep's and the near list's).
        pair_tests: u64,
        /// Near-list builds, at calls' starts and within calls (absent in files of builds
        /// before the near list).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        near_list_rebuilds: Option<u64>,
    },
    /// The [`crate::engine::SweptEngine`] (relaxation, free cooling).
    #[serde(rename = "swept-box")]
    SweptBox {
        /// Calls of `advance`.
        calls: u64,
        /// Substeps.
        substeps: u64,
        /// Substeps ended early by a collision that made a box too long.
        truncations: u64,
        /// Pair-time evaluations.
        pair_tests: u64,
    },
    /// The [`crate::engine::FreeFlightEngine`] (benchmarks and tests; no run uses it).
    #[serde(rename = "free-flight")]
    FreeFlight {
        /// Calls of `advance`.
        calls: u64,
        /// Cell crossings.
        crossings: u64,
        /// Pair-time evaluations.
        pair_tests: u64,
    },
    /// The DSMC of the homogeneous gas ([`crate::dsmc::Dsmc`], `method = "dsmc"`).
    #[serde(rename = "dsmc")]
    Dsmc {
        /// Collision attempts drawn by this process.
        attempts: u64,
        /// Attempts accepted (collisions).
        accepted: u64,
        /// Times the majorant bound rose within an advance.
        bound_raises: u64,
        /// Attempts whose relative speed exceeded the bound in force (continuum thermostat;
        /// 0: the thinning was exact).
        bound_exceeded: u64,
        /// The generator state at the end (what a checkpoint holds).
        counters: crate::dsmc::DsmcCounters,
    },
}

/// The counters of the first builds, which ran every task on the synchronised engine and
/// wrote its counters without the `engine` tag.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FirstCounters {
    substeps: u64,
    escapes: u64,
    pair_tests: u64,
}

/// The `engine` of a `run.json`: tagged, or the untagged counters of the first builds (told
/// apart by the tag's presence, so that an error names the field at fault).
fn counters_on_disk<'de, D: Deserializer<'de>>(d: D) -> Result<EngineCounters, D::Error> {
    use serde::de::Error;
    let value = serde_json::Value::deserialize(d)?;
    let tagged = value.as_object().is_some_and(|m| m.contains_key("engine"));
    if tagged {
        return EngineCounters::deserialize(value).map_err(D::Error::custom);
    }
    let c = FirstCounters::deserialize(value).map_err(D::Error::custom)?;
    Ok(EngineCounters::Synchronised {
        last_regime: None,
        substeps: c.substeps,
        escapes: c.escapes,
        pair_tests: c.pair_tests,
        near_list_rebuilds: None,
    })
}
