//! The dt -> 0 extrapolation of each (backend, N, e, noise law) group of `granular bench
//! accuracy` rows, and the largest dt whose bias stays below the study's statistical error.
//!
//! Three weighted least-squares models of X(dt) (X = T_ss / T_theory, and a2):
//! - `linear`, X0 + c1 dt: the uniform xi's model. With samples in the middle of a kicked step
//!   (run/task.rs) the splitting of kicks and collisions is symmetric, so the sawtooth's
//!   first-order bias is gone; what stays first order is the kick's own shape: a uniform xi
//!   has a negative fourth cumulant, -1.2 (r dt / 12)^2 per kick, i.e. an injection rate of
//!   non-Gaussianity proportional to dt, which makes a2 more negative in proportion to dt (and
//!   T only through a2's effect on the cooling rate).
//! - `even`, X0 + c2 dt^2: the Gaussian laws' model (`gaussian`, `matched`). A Gaussian
//!   increment adds no cumulant beyond the variance, so with the symmetric splitting no term
//!   of first order is left.
//! - `quadratic`, X0 + c1 dt + c2 dt^2, fitted whenever there are at least 4 points: the test of
//!   the other two. For a Gaussian law its c1 must be consistent with 0 (within 2 standard
//!   errors, for T and a2); otherwise the group's bound is taken from it instead of `even`.
//!
//! The bound: the largest dt at which |c1| dt + |c2| dt^2 of the chosen model stays below the
//! study's error, with the coefficients at their values and at |c| + 2 sigma.

use serde::{Deserialize, Serialize};

use super::fit;
use crate::formats::bench::AccuracyRow;

/// Which model of X(dt) sets a group's bound (see the module's text).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BiasModel {
    Linear,
    Even,
    Quadratic,
}

impl BiasModel {
    fn powers(self) -> &'static [i32] {
        match self {
            BiasModel::Linear => &[0, 1],
            BiasModel::Even => &[0, 2],
            BiasModel::Quadratic => &[0, 1, 2],
        }
    }
}

/// One fitted model: X0, c1 and c2, each [value, standard error] (a coefficient the model
/// lacks is [0, 0]), and chi^2 per degree of freedom. Where chi^2 per degree of freedom exceeds
/// 1 the standard errors are scaled by its square root (the Birge ratio): the points scatter
/// more than their errors say, so the coefficients are known less well than the weights alone
/// would claim.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LawFit {
    pub x0: [f64; 2],
    pub c1: [f64; 2],
    pub c2: [f64; 2],
    pub chi2_dof: f64,
}

impl LawFit {
    /// Fit `model` to (x, y +- err); None if there are too few points or the system is singular.
    pub fn new(model: BiasModel, x: &[f64], y: &[f64], err: &[f64]) -> Option<LawFit> {
        let powers = model.powers();
        let (c, e) = fit::polyfit(x, y, err, powers)?;
        let mut out = LawFit {
            x0: [0.0; 2],
            c1: [0.0; 2],
            c2: [0.0; 2],
            chi2_dof: 0.0,
        };
        for (k, &p) in powers.iter().enumerate() {
            let slot = match p {
                0 => &mut out.x0,
                1 => &mut out.c1,
                _ => &mut out.c2,
            };
            *slot = [c[k], e[k]];
        }
        let chi2: f64 = x
            .iter()
            .zip(y)
            .zip(err)
            .map(|((&x, &y), &e)| ((out.at(x) - y) / e).powi(2))
            .sum();
        out.chi2_dof = chi2 / (x.len() - powers.len()) as f64;
        let birge = out.chi2_dof.max(1.0).sqrt();
        for v in [&mut out.x0, &mut out.c1, &mut out.c2] {
            v[1] *= birge;
        }
        Some(out)
    }

    /// The fitted X at `dt`.
    pub fn at(&self, dt: f64) -> f64 {
        self.x0[0] + self.c1[0] * dt + self.c2[0] * dt * dt
    }

    /// The fitted bias X(dt) - X0.
    pub fn bias(&self, dt: f64) -> f64 {
        self.at(dt) - self.x0[0]
    }

    /// The same fit with X divided by `scale` (relative coefficients).
    fn scaled(mut self, scale: f64) -> LawFit {
        for v in [&mut self.x0, &mut self.c1, &mut self.c2] {
            v[0] /= scale;
            v[1] /= scale;
        }
        self
    }

    /// The largest dt (at most `dt_hi`) at which the bias stays below `tol`, with the
    /// coefficients at |c| (`sigmas` = 0) or at |c| + `sigmas` standard errors.
    fn dt_max(&self, tol: f64, dt_hi: f64, sigmas: f64) -> f64 {
        let c = |v: [f64; 2]| v[0].abs() + sigmas * v[1];
        fit::largest_dt(c(self.c1), c(self.c2), tol, dt_hi)
    }

    /// Whether c1 is consistent with 0 within 2 standard errors.
    fn c1_vanishes(&self) -> bool {
        self.c1[0].abs() <= 2.0 * self.c1[1]
    }
}

/// The dt -> 0 extrapolation of one (backend, N, e, noise) group and the largest dt whose bias
/// stays below the study scene's statistical error.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GroupFit {
    pub backend: String,
    pub n: usize,
    pub e: f64,
    /// Law of xi of the group's rows (`uniform` for rows written before the column existed).
    pub noise: String,
    pub points: usize,
    /// The model the bound and the figures use.
    pub model: BiasModel,
    /// That model for T_ss / T_theory (coefficients relative to its X0) and for a2.
    pub t_rel: LawFit,
    pub a2: LawFit,
    /// The quadratic model X0 + c1 dt + c2 dt^2, with at least 4 points: the check of the other
    /// two (a Gaussian law's c1 must vanish).
    pub t_rel_quadratic: Option<LawFit>,
    pub a2_quadratic: Option<LawFit>,
    /// The study's standard errors (mean over the group's points, scaled).
    pub study_t_rel_err: f64,
    pub study_a2_err: f64,
    /// The largest dt at which the model's bias stays below the study's error, for T and for a2
    /// (at most the largest dt of the sweep), and the same with each coefficient at |c| + 2
    /// sigma.
    pub dt_max_t: f64,
    pub dt_max_a2: f64,
    pub dt_max_t_2sigma: f64,
    pub dt_max_a2_2sigma: f64,
}

/// The law of a row (`uniform` if its CSV predates the column).
fn law(r: &AccuracyRow) -> &str {
    if r.noise.is_empty() {
        "uniform"
    } else {
        &r.noise
    }
}

/// [`GroupFit`] of every group with at least 3 values of K.
pub fn fit_groups(rows: &[AccuracyRow]) -> Vec<GroupFit> {
    let mut keys: Vec<(String, usize, f64, String)> = Vec::new();
    for r in rows {
        let key = (r.backend.clone(), r.n, r.e, law(r).to_string());
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    keys.into_iter()
        .filter_map(|(backend, n, e, noise)| {
            let g: Vec<&AccuracyRow> = rows
                .iter()
                .filter(|r| r.backend == backend && r.n == n && r.e == e && law(r) == noise)
                .collect();
            fit_group(&g, backend, n, e, noise)
        })
        .collect()
}

fn fit_group(
    g: &[&AccuracyRow],
    backend: String,
    n: usize,
    e: f64,
    noise: String,
) -> Option<GroupFit> {
    if g.len() < 3 {
        return None;
    }
    let x: Vec<f64> = g.iter().map(|r| r.dt).collect();
    let ty: Vec<f64> = g.iter().map(|r| r.t_ss / r.t_theory).collect();
    let te: Vec<f64> = g.iter().map(|r| r.t_ss_err / r.t_theory).collect();
    let ay: Vec<f64> = g.iter().map(|r| r.a2).collect();
    let ae: Vec<f64> = g.iter().map(|r| r.a2_err).collect();
    let both = |m: BiasModel| Some((LawFit::new(m, &x, &ty, &te)?, LawFit::new(m, &x, &ay, &ae)?));
    let quadratic = both(BiasModel::Quadratic);
    let model = match noise.as_str() {
        "uniform" => BiasModel::Linear,
        _ => match quadratic {
            Some((t, a)) if !(t.c1_vanishes() && a.c1_vanishes()) => BiasModel::Quadratic,
            _ => BiasModel::Even,
        },
    };
    let (t, a2) = both(model)?;
    let t_rel = t.scaled(t.x0[0]);
    // X0 of T stays absolute (T(dt -> 0) / T_theory); only the coefficients are relative.
    let t_rel = LawFit { x0: t.x0, ..t_rel };
    let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    let study_t = mean(g.iter().map(|r| r.t_rel_err_at_study).collect());
    let study_a2 = mean(g.iter().map(|r| r.a2_err_at_study).collect());
    let dt_hi = x.iter().copied().fold(0.0, f64::max);
    Some(GroupFit {
        backend,
        n,
        e,
        noise,
        points: g.len(),
        model,
        t_rel,
        a2,
        t_rel_quadratic: quadratic.map(|(t, _)| LawFit {
            x0: t.x0,
            ..t.scaled(t.x0[0])
        }),
        a2_quadratic: quadratic.map(|(_, a)| a),
        study_t_rel_err: study_t,
        study_a2_err: study_a2,
        dt_max_t: t_rel.dt_max(study_t, dt_hi, 0.0),
        dt_max_a2: a2.dt_max(study_a2, dt_hi, 0.0),
        dt_max_t_2sigma: t_rel.dt_max(study_t, dt_hi, 2.0),
        dt_max_a2_2sigma: a2.dt_max(study_a2, dt_hi, 2.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row at `dt` with T_ss / T_theory = 1 + t_bias and a2 = -0.009 + a2_bias, errors `err`.
    fn row(noise: &str, dt: f64, t_bias: f64, a2_bias: f64, err: f64) -> AccuracyRow {
        AccuracyRow {
            backend: "cpu".into(),
            e: 0.8,
            kicks_per_free_time: 1.0 / dt,
            dt,
            n: 3000,
            seeds: 10,
            window: 250.0,
            noise: noise.into(),
            t_ss: 0.03 * (1.0 + t_bias),
            t_ss_err: 0.03 * err,
            t_theory: 0.03,
            a2: -0.009 + a2_bias,
            a2_err: err,
            a3: 0.0,
            a3_err: err,
            a2_theory: -0.009,
            a3_theory: 0.0,
            t_bias_vs_fine: 0.0,
            a2_bias_vs_fine: 0.0,
            t_rel_err_at_study: 1e-5,
            a2_err_at_study: 1e-5,
            a3_err_at_study: 1e-5,
            wall_s: 1.0,
            us_per_particle_tau: 10.0,
        }
    }

    const DTS: [f64; 5] = [0.5, 1.0, 2.0, 4.0, 8.0];

    #[test]
    fn the_uniform_law_is_fitted_linear_and_its_bound_inverts_c1() {
        let rows: Vec<_> = DTS
            .iter()
            .map(|&dt| row("", dt, 0.0, -1e-4 * dt, 1e-9))
            .collect();
        let f = &fit_groups(&rows)[0];
        assert_eq!((f.noise.as_str(), f.model), ("uniform", BiasModel::Linear));
        assert!((f.a2.c1[0] + 1e-4).abs() < 1e-9, "{:?}", f.a2);
        assert!((f.a2.x0[0] + 0.009).abs() < 1e-9);
        // |c1| dt < 1e-5: dt < 0.1.
        assert!((f.dt_max_a2 - 0.1).abs() < 1e-6, "{}", f.dt_max_a2);
        let q = f.a2_quadratic.unwrap();
        assert!(
            (q.c1[0] + 1e-4).abs() < 1e-8 && q.c2[0].abs() < 1e-9,
            "{q:?}"
        );
    }

    #[test]
    fn a_gaussian_law_is_fitted_even_and_its_bound_inverts_c2() {
        let rows: Vec<_> = DTS
            .iter()
            .map(|&dt| row("matched", dt, 2e-5 * dt * dt, -4e-6 * dt * dt, 1e-9))
            .collect();
        let f = &fit_groups(&rows)[0];
        assert_eq!(f.model, BiasModel::Even);
        assert!((f.a2.c2[0] + 4e-6).abs() < 1e-10, "{:?}", f.a2);
        assert_eq!(f.a2.c1, [0.0, 0.0]);
        assert!((f.t_rel.c2[0] - 2e-5).abs() < 1e-9, "{:?}", f.t_rel);
        // 4e-6 dt^2 < 1e-5: dt < sqrt(2.5); 2e-5 dt^2 < 1e-5: dt < sqrt(0.5).
        assert!(
            (f.dt_max_a2 - 2.5f64.sqrt()).abs() < 1e-6,
            "{}",
            f.dt_max_a2
        );
        assert!((f.dt_max_t - 0.5f64.sqrt()).abs() < 1e-6, "{}", f.dt_max_t);
        assert!(f.a2_quadratic.unwrap().c1[0].abs() < 1e-9);
    }

    #[test]
    fn a_gaussian_law_with_a_first_order_bias_falls_back_to_the_quadratic_model() {
        let rows: Vec<_> = DTS
            .iter()
            .map(|&dt| row("gaussian", dt, 0.0, -1e-4 * dt + 1e-6 * dt * dt, 1e-7))
            .collect();
        let f = &fit_groups(&rows)[0];
        assert_eq!(f.model, BiasModel::Quadratic);
        assert!((f.a2.c1[0] + 1e-4).abs() < 1e-6, "{:?}", f.a2);
        assert!((f.a2.c2[0] - 1e-6).abs() < 1e-7, "{:?}", f.a2);
    }

    /// Points scattered 3x beyond their errors: chi^2 per degree of freedom ~9, and the
    /// coefficients' errors are 3x the weights' (with exact data they would be the weights').
    #[test]
    fn scatter_beyond_the_errors_widens_the_coefficients_errors() {
        let err = 1e-4;
        let rows: Vec<_> = DTS
            .iter()
            .zip([1.0, -1.0, 1.0, -1.0, 1.0])
            .map(|(&dt, s)| row("uniform", dt, 0.0, 3.0 * err * s, err))
            .collect();
        let f = &fit_groups(&rows)[0];
        let x: Vec<f64> = DTS.to_vec();
        let (_, plain) = fit::polyfit(&x, &[0.0; 5], &[err; 5], &[0, 1]).unwrap();
        let ratio = f.a2.c1[1] / plain[1];
        assert!(f.a2.chi2_dof > 4.0, "{}", f.a2.chi2_dof);
        assert!((ratio - f.a2.chi2_dof.sqrt()).abs() < 1e-9, "{ratio}");
    }

    #[test]
    fn laws_are_separate_groups() {
        let mut rows: Vec<_> = DTS
            .iter()
            .map(|&dt| row("uniform", dt, 0.0, 0.0, 1e-6))
            .collect();
        rows.extend(DTS.iter().map(|&dt| row("matched", dt, 0.0, 0.0, 1e-6)));
        let laws: Vec<_> = fit_groups(&rows).into_iter().map(|f| f.noise).collect();
        assert_eq!(laws, ["uniform", "matched"]);
    }
}
