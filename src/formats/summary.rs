//! `summary.json`: the ensemble results of a run, one entry per e, beside kinetic theory.

use serde::{Deserialize, Serialize};

use super::nan;
use crate::noise::NoiseLaw;
use crate::scene::Scene;

/// Two values of e closer than this are the same e.
pub const E_TOL: f64 = 1e-9;

/// The `summary.json` of a merged run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// The resolved scene of the run.
    pub scene: Scene,
    /// One entry per e, in the scene's order.
    pub runs: Vec<RunSummary>,
}

/// The results of one e, averaged over its seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSummary {
    /// The dynamics that ran: written only for `dsmc` (absent: `md`, so MD files keep the
    /// bytes of the builds before the field).
    #[serde(default, skip_serializing_if = "crate::scene::Method::is_md")]
    pub method: crate::scene::Method,
    /// Coefficient of restitution.
    pub e: f64,
    /// Seeds averaged.
    pub seeds: usize,
    /// Steady-state temperature; None (`null`) for free cooling.
    #[serde(rename = "T_ss")]
    pub t_ss: Option<f64>,
    /// Its standard error (the merge's `FEW_SEEDS`: below 5 seeds the tasks'
    /// batch-means errors combined, from 5 on the spread over seeds).
    #[serde(rename = "T_ss_err")]
    pub t_ss_err: Option<f64>,
    /// Steady-state a2..a5 (NaN, `null` in the file, where unknown).
    #[serde(deserialize_with = "nan::four")]
    pub a: [f64; 4],
    /// Their standard errors.
    #[serde(deserialize_with = "nan::four")]
    pub a_err: [f64; 4],
    /// Collisions per particle per unit time over the window, mean over seeds.
    #[serde(deserialize_with = "nan::number")]
    pub collisions_per_particle_per_time: f64,
    /// Free cooling: measured d ln T / d tau over the window.
    pub haff_slope: Option<f64>,
    /// Kinetic theory at this e.
    pub theory: Theory,
    /// Noise strength r of the thermostat.
    pub r: f64,
    /// Number density n.
    pub density: f64,
    /// Particles N.
    pub n: usize,
    /// The law of the kicks' xi.
    pub noise: NoiseLaw,
    /// Whether the thermostat was on (false: free cooling).
    pub heated: bool,
    /// What the merge found wrong with this e's tasks and what it did about it (seeds whose
    /// files have unequal lengths: the ensemble is taken over the rows all seeds have). Also
    /// printed on stderr and in `summary.md`; absent when empty (files of earlier builds).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// Kinetic-theory values beside a measurement (physics.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Theory {
    /// Steady temperature from the energy balance (None for free cooling).
    #[serde(rename = "T_ss")]
    pub t_ss: Option<f64>,
    /// Converged (K = 8) linearised Sonine hierarchy a2..a5 at the run's e (white noise, or HCS
    /// for free cooling); always written (an `Option`, so that summaries of builds before it
    /// still read).
    #[serde(default, deserialize_with = "nan::maybe_four")]
    pub a: Option<[f64; 4]>,
    /// First-Sonine a2 (van Noije and Ernst) for white noise; Brilliantov-Poschel for HCS.
    pub a2_first_sonine: f64,
    /// Enskog collision frequency at T_ss (None for free cooling).
    pub collisions_per_particle_per_time: Option<f64>,
    /// Haff's law in collision units, d ln T / d tau (free cooling).
    pub haff_slope: Option<f64>,
}

impl RunSummary {
    /// Steady-state a_k (k = 2..5) and its error, when the value is a finite number (error 0
    /// where it is not).
    pub fn a_k(&self, k: usize) -> Option<(f64, f64)> {
        let v = *self.a.get(k.checked_sub(2)?)?;
        let err = self.a_err[k - 2];
        v.is_finite()
            .then_some((v, if err.is_finite() { err } else { 0.0 }))
    }
}

impl Summary {
    /// The entry of this e (within [`E_TOL`]), if any.
    pub fn run(&self, e: f64) -> Option<&RunSummary> {
        self.runs.iter().find(|r| (r.e - e).abs() < E_TOL)
    }

    /// True when the runs are free cooling: entries exist and none has a steady-state T.
    pub fn free_cooling(&self) -> bool {
        !self.runs.is_empty() && self.runs.iter().all(|r| r.t_ss.is_none())
    }
}
