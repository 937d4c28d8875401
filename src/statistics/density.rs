//! The n -> 0 extrapolation of `granular bench density`: per e, weighted least squares of the
//! MD a2(n), a3(n) and T_ss / T_enskog(n), linear in n or quadratic where chi^2 says so
//! ([`DensityModel`]), and beside them the ring model `X0 + c1 n + c2 n^2 ln n`, compared with
//! the DSMC (the Boltzmann limit) and the hierarchy.

use super::fit::{basis_fit_cov, polyfit_cov};
use crate::formats::density::{
    DensityFit, DensityModel, DensityRow, Extrapolation, NCheck, Observables, RingFits, ZScores,
    second_order,
};

/// The density at which the finite-density correction is quoted: the study's.
pub const N_REF: f64 = 0.02;

/// Two values of e (or n) closer than this are the same.
const TOL: f64 = 1e-9;

/// chi^2 of `model` with coefficients `c` (of 1, n and its second-order term) through
/// (x, y +- err).
fn chi2(model: DensityModel, c: &[f64], x: &[f64], y: &[f64], err: &[f64]) -> f64 {
    x.iter()
        .zip(y)
        .zip(err)
        .map(|((&x, &y), &e)| {
            let terms = [1.0, x, second_order(model, x)];
            let f: f64 = c.iter().zip(terms).map(|(c, t)| c * t).sum();
            ((f - y) / e).powi(2)
        })
        .sum()
}

/// Fit X(n) = X0 + c1 n (+ c2 n^2) to (n, y +- err): linear, or quadratic when at least 4
/// points resolve the quadratic term (chi^2(linear) - chi^2(quadratic) > 4). The errors are
/// scaled by the Birge ratio where chi^2 per degree of freedom exceeds 1. None with fewer than
/// 3 points (a line through 2 points has no test) or a singular system.
pub fn extrapolate(n: &[f64], y: &[f64], err: &[f64], n_ref: f64) -> Option<Extrapolation> {
    let (cl, covl) = polyfit_cov(n, y, err, &[0, 1])?;
    let chi2_lin = chi2(DensityModel::Linear, &cl, n, y, err);
    let quad = if n.len() >= 4 {
        polyfit_cov(n, y, err, &[0, 1, 2])
    } else {
        None
    };
    let delta = quad.as_ref().map_or(f64::NAN, |(c, _)| {
        chi2_lin - chi2(DensityModel::Quadratic, c, n, y, err)
    });
    match quad {
        Some((c, cov)) if delta > 4.0 => {
            let model = DensityModel::Quadratic;
            let x = chi2(model, &c, n, y, err);
            Some(summarise(model, n, &c, &cov, x, chi2_lin, delta, n_ref))
        }
        _ => Some(summarise(
            DensityModel::Linear,
            n,
            &cl,
            &covl,
            chi2_lin,
            chi2_lin,
            delta,
            n_ref,
        )),
    }
}

/// Fit X(n) = X0 + c1 n + c2 n^2 ln n ([`DensityModel::Ring`]) to (n, y +- err), the errors
/// scaled by the Birge ratio where chi^2 per degree of freedom exceeds 1; None with fewer than
/// 4 points or a singular system.
pub fn extrapolate_ring(n: &[f64], y: &[f64], err: &[f64], n_ref: f64) -> Option<Extrapolation> {
    if n.len() < 4 {
        return None;
    }
    let model = DensityModel::Ring;
    let basis: Vec<Box<dyn Fn(f64) -> f64>> = vec![
        Box::new(|_| 1.0),
        Box::new(|x| x),
        Box::new(move |x| second_order(model, x)),
    ];
    let (c, cov) = basis_fit_cov(n, y, err, &basis)?;
    let (cl, _) = polyfit_cov(n, y, err, &[0, 1])?;
    let chi2_lin = chi2(DensityModel::Linear, &cl, n, y, err);
    let x = chi2(model, &c, n, y, err);
    Some(summarise(
        model,
        n,
        &c,
        &cov,
        x,
        chi2_lin,
        chi2_lin - x,
        n_ref,
    ))
}

/// The [`Extrapolation`] of a fitted model: coefficients `c` with covariance `cov`, its chi^2
/// `chi2_model`, the linear model's `chi2_lin` and their difference `delta`.
#[allow(clippy::too_many_arguments)]
fn summarise(
    model: DensityModel,
    n: &[f64],
    c: &[f64],
    cov: &[Vec<f64>],
    chi2_model: f64,
    chi2_lin: f64,
    delta: f64,
    n_ref: f64,
) -> Extrapolation {
    let dof_lin = (n.len() - 2) as f64;
    let dof = (n.len() - c.len()) as f64;
    let chi2_dof = chi2_model / dof;
    let birge2 = chi2_dof.max(1.0);
    let coef = |k: usize| -> [f64; 2] {
        c.get(k)
            .map_or([0.0, 0.0], |&v| [v, (cov[k][k] * birge2).max(0.0).sqrt()])
    };
    // X(n_ref) - X0 = c1 n_ref + c2 f2(n_ref); variance g^T Cov g.
    let g: Vec<f64> = [0.0, n_ref, second_order(model, n_ref)][..c.len()].to_vec();
    let corr: f64 = c.iter().zip(&g).map(|(c, g)| c * g).sum();
    let var: f64 = (0..c.len())
        .flat_map(|i| (0..c.len()).map(move |j| (i, j)))
        .map(|(i, j)| g[i] * cov[i][j] * g[j])
        .sum::<f64>()
        * birge2;
    Extrapolation {
        model,
        points: n.len(),
        x0: coef(0),
        c1: coef(1),
        c2: coef(2),
        chi2_dof,
        chi2_dof_linear: chi2_lin / dof_lin,
        delta_chi2: delta,
        n_ref,
        correction_at_ref: [corr, var.max(0.0).sqrt()],
    }
}

/// (value - reference) / sqrt(err^2 + ref_err^2).
fn z(v: [f64; 2], r: [f64; 2]) -> f64 {
    (v[0] - r[0]) / v[1].hypot(r[1])
}

/// The observables of a row: a2, a3 and T_ss / T_enskog, each with its standard error.
pub fn observables(r: &DensityRow) -> Observables {
    Observables {
        a2: [r.a2, r.a2_err],
        a3: [r.a3, r.a3_err],
        t_ratio: [1.0 + r.t_rel, r.t_rel_err],
    }
}

/// The [`DensityFit`] of every e with at least 3 MD rows, in the order the e first appear.
pub fn fit_series(rows: &[DensityRow]) -> Vec<DensityFit> {
    let mut es: Vec<f64> = Vec::new();
    for r in rows {
        if !es.iter().any(|e| (e - r.e).abs() < TOL) {
            es.push(r.e);
        }
    }
    es.into_iter().filter_map(|e| fit_e(rows, e)).collect()
}

fn fit_e(rows: &[DensityRow], e: f64) -> Option<DensityFit> {
    let of_e = |m: &'static str| {
        rows.iter()
            .filter(move |r| r.method == m && (r.e - e).abs() < TOL)
    };
    // Rows without a usable error (too short a window) cannot be weighted.
    let usable = |r: &&DensityRow| {
        [r.a2_err, r.a3_err, r.t_rel_err]
            .iter()
            .all(|&x| x.is_finite() && x > 0.0)
    };
    let md: Vec<&DensityRow> = of_e("md").filter(usable).collect();
    if md.is_empty() {
        return None;
    }
    let n: Vec<f64> = md.iter().map(|r| r.density).collect();
    // One observable's values and errors over the MD rows.
    let series = |get: fn(&Observables) -> [f64; 2]| -> (Vec<f64>, Vec<f64>) {
        md.iter().map(|r| get(&observables(r)).into()).unzip()
    };
    let fit = |get: fn(&Observables) -> [f64; 2]| {
        let (y, err) = series(get);
        extrapolate(&n, &y, &err, N_REF)
    };
    let a2 = fit(|o| o.a2)?;
    let a3 = fit(|o| o.a3)?;
    let t_ratio = fit(|o| o.t_ratio)?;
    let ring_fit = |get: fn(&Observables) -> [f64; 2]| {
        let (y, err) = series(get);
        extrapolate_ring(&n, &y, &err, N_REF)
    };
    let ring = (|| {
        Some(RingFits {
            a2: ring_fit(|o| o.a2)?,
            a3: ring_fit(|o| o.a3)?,
            t_ratio: ring_fit(|o| o.t_ratio)?,
            z_dsmc: None,
        })
    })();
    // The DSMC row with the most samples, if several.
    let dsmc = of_e("dsmc")
        .max_by(|a, b| {
            let s = |r: &DensityRow| r.n as f64 * r.window * r.seeds as f64;
            s(a).total_cmp(&s(b))
        })
        .map(observables);
    let hierarchy = Observables {
        a2: [md[0].a2_theory, 0.0],
        a3: [md[0].a3_theory, 0.0],
        t_ratio: [1.0, 0.0],
    };
    let scores = |r: &Observables| ZScores {
        a2: z(a2.x0, r.a2),
        a3: z(a3.x0, r.a3),
        t_ratio: z(t_ratio.x0, r.t_ratio),
    };
    let z_dsmc = dsmc.as_ref().map(scores);
    let ring = ring.map(|mut r| {
        r.z_dsmc = dsmc.as_ref().map(|d| ZScores {
            a2: z(r.a2.x0, d.a2),
            a3: z(r.a3.x0, d.a3),
            t_ratio: z(r.t_ratio.x0, d.t_ratio),
        });
        r
    });
    Some(DensityFit {
        ring,
        e,
        noise: md[0].noise.clone(),
        z_hierarchy: scores(&hierarchy),
        agrees_with_dsmc: z_dsmc.map(|z| z.a2.abs() <= 2.0 && z.t_ratio.abs() <= 2.0),
        z_dsmc,
        dsmc,
        hierarchy,
        n_checks: n_checks(&md),
        a2,
        a3,
        t_ratio,
    })
}

/// At every density with more than one N, the largest N against the smallest.
fn n_checks(md: &[&DensityRow]) -> Vec<NCheck> {
    let mut out: Vec<NCheck> = Vec::new();
    for r in md {
        if out.iter().any(|c| (c.density - r.density).abs() < TOL) {
            continue;
        }
        let same: Vec<&&DensityRow> = md
            .iter()
            .filter(|s| (s.density - r.density).abs() < TOL)
            .collect();
        let (Some(lo), Some(hi)) = (
            same.iter().min_by_key(|s| s.n),
            same.iter().max_by_key(|s| s.n),
        ) else {
            continue;
        };
        if lo.n == hi.n {
            continue;
        }
        let (ol, oh) = (observables(lo), observables(hi));
        let diff = |a: [f64; 2], b: [f64; 2]| [b[0] - a[0], a[1].hypot(b[1])];
        let a2_diff = diff(ol.a2, oh.a2);
        let t_diff = diff(ol.t_ratio, oh.t_ratio);
        out.push(NCheck {
            density: r.density,
            n: [lo.n, hi.n],
            a2_diff,
            a2_z: a2_diff[0] / a2_diff[1],
            t_ratio_diff: t_diff,
            t_ratio_z: t_diff[0] / t_diff[1],
        });
    }
    out
}
