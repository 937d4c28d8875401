//! `granular bench density`: the rows of `density.csv` (one per method, e, density n and N)
//! and `density_fit.json` (per e, the n -> 0 extrapolations against the DSMC and the
//! hierarchy).

use std::path::Path;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::files::{read_csv_rows, write_csv_rows};

/// One point of `granular bench density`: a (method, e, n, N) averaged over its seeds (a row
/// of `density.csv`, a JSON line on stdout).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityRow {
    /// `md` or `dsmc` (the Boltzmann limit, whose a_k do not depend on n).
    pub method: String,
    /// Coefficient of restitution.
    pub e: f64,
    /// Number density n (sigma^-3).
    pub density: f64,
    /// Particles N.
    pub n: usize,
    /// Box side over the Enskog mean free path, L / lambda, lambda = 1 / (sqrt 2 pi n chi(n))
    /// (DSMC: of the MD box it stands for; the DSMC itself has no box).
    pub mean_free_paths: f64,
    /// Law of xi (`thermostat.noise`).
    pub noise: String,
    /// Kicks per mean free time K; 0 for the continuum thermostat (`thermostat.dt = 0`).
    pub kicks_per_free_time: f64,
    /// Kick interval dt (time units); 0 for the continuum thermostat.
    pub dt: f64,
    /// Independent seeds averaged over.
    pub seeds: u64,
    /// The first of them (`seeds.first`; the seeds are first, first + 1, ...). Empty in rows
    /// written before the column existed, which then match a point of any first seed.
    #[serde(default)]
    pub first_seed: Option<u64>,
    /// Collisions per particle discarded before the window (per seed).
    pub settle: f64,
    /// Collisions per particle averaged over (per seed).
    pub window: f64,
    /// Steady temperature (m sigma^2 / time^2 units, k_B = 1).
    #[serde(rename = "T_ss")]
    pub t_ss: f64,
    /// Its standard error over seeds.
    #[serde(rename = "T_ss_err")]
    pub t_ss_err: f64,
    /// The Enskog energy balance at this n and N with the hierarchy's (K = 8) a2, a3 and the
    /// Carnahan-Starling chi(n) (`theory::steady_temperature`).
    #[serde(rename = "T_enskog")]
    pub t_enskog: f64,
    /// T_ss / T_enskog - 1.
    #[serde(rename = "T_rel")]
    pub t_rel: f64,
    /// Its standard error.
    #[serde(rename = "T_rel_err")]
    pub t_rel_err: f64,
    /// Steady a2 (dimensionless).
    pub a2: f64,
    /// Its standard error.
    pub a2_err: f64,
    /// Steady a3 (dimensionless).
    pub a3: f64,
    /// Its standard error.
    pub a3_err: f64,
    /// The K = 8 hierarchy's a2 at this e (no density dependence).
    pub a2_theory: f64,
    /// The K = 8 hierarchy's a3 at this e.
    pub a3_theory: f64,
    /// Wall time of the point (all seeds), seconds.
    pub wall_s: f64,
}

/// Write `rows` as `density.csv` (a header of the field names, then one line per row),
/// atomically.
pub fn write_density_csv(path: &Path, rows: &[DensityRow]) -> Result<()> {
    write_csv_rows(path, rows)
}

/// The rows of a `density.csv`; an error names the file and the line.
pub fn read_density_csv(path: &Path) -> Result<Vec<DensityRow>> {
    read_csv_rows(path)
}

/// Which polynomial in n an extrapolation used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DensityModel {
    /// X0 + c1 n.
    Linear,
    /// X0 + c1 n + c2 n^2: taken when the quadratic term is resolved, chi^2(linear) -
    /// chi^2(quadratic) > 4 (|c2| > 2 standard errors: the likelihood-ratio test of one more
    /// coefficient at ~95%).
    Quadratic,
    /// X0 + c1 n + c2 n^2 ln n: the order after the linear one in the density expansion of a
    /// dense gas's transport coefficients (ring collisions), fitted beside the polynomials
    /// ([`DensityFit::ring`]) so that the spread of X0 over the models shows the
    /// extrapolation's model dependence.
    Ring,
}

/// A weighted least-squares fit of X(n) extrapolated to n -> 0. Each coefficient is
/// [value, standard error], the errors scaled by sqrt(chi^2 per degree of freedom) where that
/// exceeds 1 (the Birge ratio, as `bench accuracy` does); a coefficient the model lacks is
/// [0, 0].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Extrapolation {
    /// The model chosen (see [`DensityModel`]).
    pub model: DensityModel,
    /// Points fitted.
    pub points: usize,
    /// X(n -> 0).
    pub x0: [f64; 2],
    /// The coefficient of n.
    pub c1: [f64; 2],
    /// The coefficient of n^2 (of n^2 ln n in the [`DensityModel::Ring`] model).
    pub c2: [f64; 2],
    /// chi^2 per degree of freedom of the chosen model.
    pub chi2_dof: f64,
    /// chi^2 per degree of freedom of the linear model.
    pub chi2_dof_linear: f64,
    /// chi^2(linear) - chi^2(quadratic) (of the ring model, for [`DensityModel::Ring`]); NaN
    /// (`null`) with fewer than 4 points.
    #[serde(deserialize_with = "super::nan::number")]
    pub delta_chi2: f64,
    /// The density at which the finite-density correction is quoted (the study's, 0.02).
    pub n_ref: f64,
    /// X(n_ref) - X(0) = c1 n_ref + c2 n_ref^2 (n_ref^2 ln n_ref) with its standard error (the
    /// coefficients' covariance included).
    pub correction_at_ref: [f64; 2],
}

impl Extrapolation {
    /// The fitted X at density `n`.
    pub fn at(&self, n: f64) -> f64 {
        self.x0[0] + self.c1[0] * n + self.c2[0] * second_order(self.model, n)
    }
}

/// The function of n that multiplies c2 in `model`: n^2, or n^2 ln n (0 at n = 0) for the ring
/// model.
pub fn second_order(model: DensityModel, n: f64) -> f64 {
    match model {
        DensityModel::Ring if n > 0.0 => n * n * n.ln(),
        DensityModel::Ring => 0.0,
        _ => n * n,
    }
}

/// The ring model's extrapolations of one e ([`DensityModel::Ring`]) and their scores against
/// the DSMC.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingFits {
    /// MD a2(n) extrapolated to n -> 0.
    pub a2: Extrapolation,
    /// MD a3(n) extrapolated to n -> 0.
    pub a3: Extrapolation,
    /// MD T_ss / T_enskog(n) extrapolated to n -> 0.
    #[serde(rename = "T_ratio")]
    pub t_ratio: Extrapolation,
    /// MD(n -> 0) against the DSMC (combined errors).
    pub z_dsmc: Option<ZScores>,
}

/// A value with its standard error, for the three observables of the density series.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Observables {
    /// a2: [value, standard error].
    pub a2: [f64; 2],
    /// a3: [value, standard error].
    pub a3: [f64; 2],
    /// T_ss / T_enskog: [value, standard error].
    #[serde(rename = "T_ratio")]
    pub t_ratio: [f64; 2],
}

/// Standard scores of the MD extrapolation against a reference, (x0 - ref) / combined
/// standard error, per observable.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZScores {
    /// Of a2.
    pub a2: f64,
    /// Of a3.
    pub a3: f64,
    /// Of T_ss / T_enskog.
    #[serde(rename = "T_ratio")]
    pub t_ratio: f64,
}

/// Two N at one density (the N check): the larger N's value minus the smaller's, with the
/// combined standard error and the z-score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NCheck {
    /// The density n of the two points.
    pub density: f64,
    /// [smaller N, larger N].
    pub n: [usize; 2],
    /// a2(larger N) - a2(smaller N): [value, combined standard error].
    pub a2_diff: [f64; 2],
    /// Its z-score.
    pub a2_z: f64,
    /// The same for T_ss / T_enskog.
    #[serde(rename = "T_ratio_diff")]
    pub t_ratio_diff: [f64; 2],
    /// Its z-score.
    #[serde(rename = "T_ratio_z")]
    pub t_ratio_z: f64,
}

/// The density series of one e (an entry of `density_fit.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityFit {
    /// Coefficient of restitution.
    pub e: f64,
    /// Law of xi of the MD rows.
    pub noise: String,
    /// MD a2(n) extrapolated to n -> 0.
    pub a2: Extrapolation,
    /// MD a3(n) extrapolated to n -> 0.
    pub a3: Extrapolation,
    /// MD T_ss / T_enskog(n) extrapolated to n -> 0.
    #[serde(rename = "T_ratio")]
    pub t_ratio: Extrapolation,
    /// The DSMC (Boltzmann) values at this e, if a DSMC row exists.
    pub dsmc: Option<Observables>,
    /// The K = 8 hierarchy's a2, a3 and T_ratio = 1 (errors 0).
    pub hierarchy: Observables,
    /// MD(n -> 0) against the DSMC (combined errors).
    pub z_dsmc: Option<ZScores>,
    /// MD(n -> 0) against the hierarchy (the fit's error alone).
    pub z_hierarchy: ZScores,
    /// Whether MD's a2(n -> 0) and T_ratio(n -> 0) agree with the DSMC within 2 combined
    /// standard errors (issue 18's requirement); None without a DSMC row.
    pub agrees_with_dsmc: Option<bool>,
    /// Every density with more than one N: the largest N against the smallest.
    pub n_checks: Vec<NCheck>,
    /// The same extrapolations in the ring model (at least 4 MD rows): their X0 against the
    /// polynomial fits' is the extrapolation's model dependence.
    #[serde(default)]
    pub ring: Option<RingFits>,
}
