//! Scenes: everything that defines a run, as a TOML file (`granular scene show quick` prints
//! one to copy and edit). Unknown keys are refused; every field is range-checked by
//! [`Scene::validate`] with an error that names the field, its value and what is allowed.
//!
//! Presets are embedded from `scenes/*.toml`: `quick` (the default: a reduced study that shows
//! every effect in about 30 s on two cores), `study` (exactly the published study),
//! `study-matched` (the study with the matched Gaussian xi at dt = 1: the same answers within
//! its errors, ~6x cheaper) and `cooling` (free cooling against Haff's law).

use serde::{Deserialize, Serialize};

use crate::init::{InitConfig, Placement, VelocityLaw};
use crate::noise::NoiseLaw;
use crate::stages::Backend;

mod validate;

/// The scene format version this build reads and writes.
pub const SCENE_VERSION: u32 = 1;

/// The embedded presets: (name, TOML text).
pub const PRESETS: [(&str, &str); 4] = [
    ("quick", include_str!("../scenes/quick.toml")),
    ("study", include_str!("../scenes/study.toml")),
    (
        "study-matched",
        include_str!("../scenes/study-matched.toml"),
    ),
    ("cooling", include_str!("../scenes/cooling.toml")),
];

/// A run configuration: the gas (N, density, initial velocities), the relaxation, the values
/// of e and the run length, the thermostat, the sampling, the seeds and how to execute.
///
/// Made from a preset ([`Scene::preset`]) or a TOML file ([`Scene::from_toml`]), changed
/// through its typed fields or `--set`-style overrides ([`Scene::with_overrides`]) and
/// checked with [`Scene::validate`] (the runs check it too); [`Scene::to_toml`] gives the
/// text a run directory keeps. Its tasks are every (seed, e) pair ([`Scene::tasks`],
/// `run::task_list`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Format version, must equal [`SCENE_VERSION`].
    pub version: u32,
    /// Name of the run; the default output directory is `runs/<name>`.
    pub name: String,
    /// The dynamics: "md" (event-driven molecular dynamics, the default: the study's method)
    /// or "dsmc" (direct simulation Monte Carlo of the homogeneous Enskog-Boltzmann equation of
    /// the same model, `crate::dsmc`: the Boltzmann limit, without the velocity correlations of
    /// a finite density). Left out of the written scene for "md", so run directories of older
    /// builds still resume.
    #[serde(default, skip_serializing_if = "Method::is_md")]
    pub method: Method,
    pub system: System,
    #[serde(default)]
    pub initial: Initial,
    #[serde(default)]
    pub relaxation: Relaxation,
    pub run: Run,
    #[serde(default)]
    pub thermostat: Thermostat,
    #[serde(default)]
    pub sampling: Sampling,
    #[serde(default)]
    pub seeds: Seeds,
    #[serde(default)]
    pub execution: Execution,
}

/// How the velocities evolve between samples (`method`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Event-driven molecular dynamics of the hard spheres in their box.
    #[default]
    Md,
    /// Direct simulation Monte Carlo of the homogeneous gas (velocities only).
    Dsmc,
}

impl Method {
    /// Whether this is the default, MD (serde's skip test).
    pub fn is_md(&self) -> bool {
        *self == Method::Md
    }

    /// The scene's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Method::Md => "md",
            Method::Dsmc => "dsmc",
        }
    }
}

/// The gas and its box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct System {
    /// Number of particles N (study: 500000).
    pub n: usize,
    /// Number density n = N / L^3 in sigma^-3 (study: 0.02, packing fraction 0.0105).
    pub density: f64,
    /// Initial positions: "random" (non-overlapping random addition, up to packing ~0.3) or
    /// "lattice" (FCC, any density below close packing).
    #[serde(default = "default_placement")]
    pub placement: PlacementKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlacementKind {
    Random,
    Lattice,
}

fn default_placement() -> PlacementKind {
    PlacementKind::Random
}

/// Initial velocities (the study gives no law; physics.md fixes uniform components in [-1, 1]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// A section may name only the fields it changes: the others take their defaults.
#[serde(default, deny_unknown_fields)]
pub struct Initial {
    /// "uniform" (components uniform in [-scale, scale], T(0) = scale^2 / 3) or "gaussian"
    /// (a Maxwellian of temperature `scale`).
    pub velocities: VelocityKind,
    /// Half-width (uniform) or temperature (gaussian); default 1, so T(0) = 1/3 for uniform.
    pub scale: f64,
}

impl Default for Initial {
    fn default() -> Self {
        Self {
            velocities: VelocityKind::Uniform,
            scale: 1.0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VelocityKind {
    Uniform,
    Gaussian,
}

/// The elastic relaxation shared by every e of a seed (study: tau = 100, no heating).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// A section may name only the fields it changes: the others take their defaults.
#[serde(default, deny_unknown_fields)]
pub struct Relaxation {
    /// Collisions per particle at e = 1 before the switch (0: start from the raw initial state).
    pub tau: f64,
}

impl Default for Relaxation {
    fn default() -> Self {
        Self { tau: 100.0 }
    }
}

/// The inelastic runs after the switch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Coefficients of restitution e, one run each (study: 0.95, 0.90, 0.85, 0.80).
    pub restitution: Vec<f64>,
    /// Length of each run in collisions per particle tau, counted from the switch (study: 1000).
    pub tau: f64,
}

/// The white-noise thermostat (physics.md), or none (free cooling).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// A section may name only the fields it changes: the others take their defaults.
#[serde(default, deny_unknown_fields)]
pub struct Thermostat {
    /// "white-noise" (kicks every dt, then the COM reset) or "none" (free cooling).
    pub kind: ThermostatKind,
    /// Noise strength r (the study's xi_0 = 0.001): each kick adds r dt / 12 to <v_x^2>.
    pub r: f64,
    /// Kick interval dt in simulation time units, the accuracy/cost knob (README, "Accuracy
    /// against cost"). 0 is the continuum limit (Wiener increments, `method = "dsmc"` only). A uniform xi biases a2 in proportion to dt (-1.2e-4 dt at e = 0.8,
    /// r = 0.001; T is unbiased within 5e-5 dt), so take the largest dt whose bias is below the
    /// scene's statistical error: the `study` preset uses 0.04, `quick` and this default 1.0
    /// (~40 kicks per mean free time at e = 0.8, the knee of the cost curve).
    pub dt: f64,
    /// Law of xi: "uniform" in [-1/2, 1/2] (the study) or "gaussian" (unit variance, 12x hotter).
    pub noise: NoiseLaw,
}

impl Default for Thermostat {
    fn default() -> Self {
        Self {
            kind: ThermostatKind::WhiteNoise,
            r: 0.001,
            dt: 1.0,
            noise: NoiseLaw::Uniform,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThermostatKind {
    WhiteNoise,
    None,
}

/// What is recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// A section may name only the fields it changes: the others take their defaults.
#[serde(default, deny_unknown_fields)]
pub struct Sampling {
    /// Interval between samples of T and a2..a5, in tau. a2 relaxes within one or two
    /// collisions, so samples one collision apart are nearly independent (physics.md).
    pub interval_tau: f64,
    /// The steady-state window starts at this tau (after the transient: physics.md gives 181
    /// collisions to 0.1% of T_ss at e = 0.95 from T(0) = 1/3).
    pub steady_from_tau: f64,
    /// Bins of the f(v_x) histogram over x = v_x / sqrt(T) in [-range, range].
    pub histogram_bins: usize,
    /// Half-width of the histogram in units of sqrt(T).
    pub histogram_range: f64,
    /// Extra f(v_x) snapshots: one histogram at the first sample with tau >= each value
    /// (e.g. during the transient), written to `vdf_tau.csv`.
    #[serde(default)]
    pub vdf_at_tau: Vec<f64>,
    /// Particle snapshots in extended XYZ (OVITO, ASE; `docs/snapshots.md`): one file per
    /// value, `tasks/<task>/snapshot_tau<value>.xyz`, of the state at the first sample with
    /// tau >= the value. Distinct values between 0 and `run.tau`; default none. Left out of
    /// the written scene while empty, so run directories of older builds still resume.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub snapshot_at_tau: Vec<f64>,
    /// A snapshot of the final state, `tasks/<task>/snapshot_end.xyz`; default false.
    #[serde(default, skip_serializing_if = "is_false")]
    pub snapshot_at_end: bool,
    /// Write the snapshots gzip-compressed, as `.xyz.gz`; default false.
    #[serde(default, skip_serializing_if = "is_false")]
    pub snapshot_gzip: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl Default for Sampling {
    fn default() -> Self {
        Self {
            interval_tau: 1.0,
            steady_from_tau: 200.0,
            histogram_bins: 120,
            histogram_range: 6.0,
            vdf_at_tau: Vec::new(),
            snapshot_at_tau: Vec::new(),
            snapshot_at_end: false,
            snapshot_gzip: false,
        }
    }
}

/// Independent initial conditions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// A section may name only the fields it changes: the others take their defaults.
#[serde(default, deny_unknown_fields)]
pub struct Seeds {
    /// Number of seeds (study: 50).
    pub count: u64,
    /// First seed; the seeds are first, first + 1, ...
    pub first: u64,
}

impl Default for Seeds {
    fn default() -> Self {
        Self { count: 1, first: 1 }
    }
}

/// How the run is executed (never changes the numbers beyond the stated GPU tolerance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// A section may name only the fields it changes: the others take their defaults.
#[serde(default, deny_unknown_fields)]
pub struct Execution {
    /// Stage backend: "cpu", "gpu", "gpu-f32" (the GPU in f32 even with SHADER_F64) or "auto"
    /// (GPU only where a hardware GPU is faster).
    pub backend: Backend,
    /// Worker threads for the task pool (0: all cores).
    pub threads: usize,
    /// Seconds of wall time between checkpoints of a task.
    pub checkpoint_interval_s: f64,
}

impl Default for Execution {
    fn default() -> Self {
        Self {
            backend: Backend::Auto,
            threads: 0,
            checkpoint_interval_s: 300.0,
        }
    }
}

/// A scene that cannot be used, with the field and the fix.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SceneError {
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("scene field `{field}` = {value} is out of range: {allowed}")]
    Range {
        field: &'static str,
        value: String,
        allowed: String,
    },
    #[error(
        "unknown preset `{0}`: the presets are quick, study, study-matched and cooling (or give a path to a .toml file)"
    )]
    UnknownPreset(String),
    #[error("--set {0}: expected key=value, e.g. --set system.n=20000")]
    BadOverride(String),
}

impl Scene {
    /// Parse and validate TOML text; `origin` names the file in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        scene.validate()?;
        Ok(scene)
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Scene, SceneError> {
        let (_, text) = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| SceneError::UnknownPreset(name.to_string()))?;
        Scene::from_toml(text, &format!("preset {name}"))
    }

    /// The scene as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene serialises")
    }

    /// Apply `key=value` overrides (TOML values; bare words are taken as strings), then
    /// re-validate: `--set system.n=20000 --set run.restitution=[0.8,0.9]`.
    pub fn with_overrides(&self, sets: &[String]) -> Result<Scene, SceneError> {
        if sets.is_empty() {
            return Ok(self.clone());
        }
        let mut doc: toml::Table = toml::from_str(&self.to_toml()).expect("own TOML parses");
        for set in sets {
            let (key, raw) = set
                .split_once('=')
                .ok_or_else(|| SceneError::BadOverride(set.clone()))?;
            let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
                Ok(mut t) => t.remove("v").expect("parsed key"),
                Err(_) => toml::Value::String(raw.to_string()),
            };
            let mut table = &mut doc;
            let parts: Vec<&str> = key.trim().split('.').collect();
            for part in &parts[..parts.len() - 1] {
                table = table
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(Default::default()))
                    .as_table_mut()
                    .ok_or_else(|| SceneError::BadOverride(set.clone()))?;
            }
            table.insert(parts[parts.len() - 1].to_string(), value);
        }
        Scene::from_toml(&toml::to_string(&doc).expect("table serialises"), "--set")
    }

    /// The initial-state configuration of one seed.
    pub fn init_config(&self, seed: u64) -> InitConfig {
        InitConfig {
            n: self.system.n,
            density: self.system.density,
            velocities: match self.initial.velocities {
                VelocityKind::Uniform => VelocityLaw::Uniform {
                    half_width: self.initial.scale,
                },
                VelocityKind::Gaussian => VelocityLaw::Gaussian {
                    temperature: self.initial.scale,
                },
            },
            placement: match self.system.placement {
                PlacementKind::Random => Placement::Random,
                PlacementKind::Lattice => Placement::Lattice,
            },
            seed,
        }
    }

    /// Whether the runs are heated.
    pub fn heated(&self) -> bool {
        self.thermostat.kind == ThermostatKind::WhiteNoise
    }

    /// All (seed, e index) tasks in task order: seed-major, so `--task K` of a job array
    /// covers every pair exactly once for K in 0..tasks().len().
    pub fn tasks(&self) -> Vec<(u64, usize)> {
        (0..self.seeds.count)
            .flat_map(|s| (0..self.run.restitution.len()).map(move |e| (self.seeds.first + s, e)))
            .collect()
    }
}
