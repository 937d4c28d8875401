//! The Sonine hierarchy without its linearisation (`granular theory --nonlinear`).
//!
//! The collisional moments of F = phi [1 + sum_k a_k S_k(c^2)] are bilinear in F, so
//! m_p = mu_p / sqrt(2 pi) = M_p0 + sum_k M_pk a_k + sum_{k,l} Q_pkl a_k a_l exactly. The
//! hierarchy of `hierarchy.rs` keeps the linear part (the exact M_pk of
//! `sonine_moments.json`) and also linearises the balance's product q_p <c^2pp> m_1. Here the
//! balance is kept whole and the quadratic coefficients Q_pkl (k, l <= [`QUADRATIC_K`]) come
//! from a quadrature that is exact for polynomials; the same quadrature reproduces every
//! M_pk (a test, to 1e-9), which checks it and its normalisation. Large DSMC ensembles of the
//! HCS agree with it within 1.6 standard errors (about 1e-5) at every a_k for e = 0.7-0.95,
//! where the linear values miss a3..a5 by 3-4 errors at e = 0.8 (docs/dsmc.md, "How exact
//! the hierarchy is").
//!
//! The quadrature: c1 = C + g/2, c2 = C - g/2, so phi(c1) phi(c2) = pi^-3 exp(-2 C^2 - g^2/2).
//! With g along z, the azimuth of sigma about g is fixed by isotropy (2 pi) and so is g's
//! direction (4 pi): sigma = (sqrt(1 - mu^2), 0, mu), mu = g_hat . sigma in [0, 1]. C by
//! Gauss-Hermite in each component (exact: the integrand is a polynomial in C), mu by
//! Gauss-Legendre (a polynomial once C is summed: odd powers of sqrt(1 - mu^2) cancel), |g|
//! by 140 Gauss-Legendre nodes on [0, 18] (an integrand g^m exp(-g^2/2), m <= 51, whose tail
//! past 18 is below 1e-38 of its peak). C_y enters only as C_y^2, so half its nodes with twice
//! their weight.

use rayon::prelude::*;

use super::hierarchy::{K_MAX, State, balance, m_pk, s, sonine_hierarchy};
use super::quadrature::{gauss_hermite, gauss_legendre};

/// Largest Sonine order whose products a_k a_l (2 <= k, l <= 4) [`nonlinear_sonine`] keeps:
/// the products with a5..a8 change a2..a5 by at most 2e-7 at e = 0.8 and 1.5e-6 at e = 0.6
/// (`products_past_a4_are_negligible`).
pub const QUADRATIC_K: usize = 4;

/// The collisional moments m_p (p = 0..=8) of F as coefficients of the a_k.
#[derive(Clone, Debug)]
pub struct CollisionalMoments {
    /// `linear[p][k]`: M_pk from the quadrature (k = 0 the Maxwellian's M_p0; k = 1 unused).
    pub linear: [[f64; K_MAX + 1]; K_MAX + 1],
    /// Largest k of the products kept.
    pub quadratic_k: usize,
    /// Q_pkl, the coefficient of a_k a_l in the double sum over k and l (symmetric in k, l),
    /// for 2 <= k, l <= `quadratic_k`: [`Self::q`].
    quadratic: Vec<f64>,
}

impl CollisionalMoments {
    /// Q_pkl (2 <= k, l <= `quadratic_k`).
    pub fn q(&self, p: usize, k: usize, l: usize) -> f64 {
        let nq = self.quadratic_k - 1;
        self.quadratic[(p * nq + k - 2) * nq + l - 2]
    }
}

/// S_k(x) = L_k^(1/2)(x) for k = 0..=8 by the Laguerre recurrence.
fn sonine_all(x: f64) -> [f64; K_MAX + 1] {
    let mut l = [0.0; K_MAX + 1];
    l[0] = 1.0;
    l[1] = 1.5 - x;
    for k in 1..K_MAX {
        let kf = k as f64;
        l[k + 1] = ((2.0 * kf + 1.5 - x) * l[k] - (kf + 0.5) * l[k - 1]) / (kf + 1.0);
    }
    l
}

/// Raw sums of one |g| node: (sum w D_p S_k(c1^2), sum w D_p S_k(c1^2) S_l(c2^2)).
type Partial = ([[f64; K_MAX + 1]; K_MAX + 1], Vec<f64>);

/// The collisional moments at restitution `e` with the products up to [`QUADRATIC_K`] (about
/// 0.8 s of processor time, on rayon's threads).
pub fn collisional_moments(e: f64) -> CollisionalMoments {
    collisional_moments_to(e, QUADRATIC_K)
}

/// The collisional moments at restitution `e` with the products a_k a_l for
/// 2 <= k, l <= `quadratic_k` (<= 8).
pub fn collisional_moments_to(e: f64, quadratic_k: usize) -> CollisionalMoments {
    assert!(
        (2..=K_MAX).contains(&quadratic_k),
        "quadratic_k {quadratic_k}"
    );
    let nq = quadratic_k - 1;
    // Degrees in C: 2p + 2k <= 32 (the linear part, k <= 8) and 2p + 2k + 2l (the products),
    // so enough Hermite nodes to be exact to that (2n - 1 >= degree; n even, so that C_y's
    // positive nodes are half of them: 18 for k, l <= 4); in mu at most 34, so 20 Legendre
    // nodes.
    let degree = 32.max(2 * K_MAX + 4 * quadratic_k);
    let (hx, hw) = gauss_hermite((degree / 2 + 1).next_multiple_of(2));
    let (mu, mw) = gauss_legendre(20, 0.0, 1.0);
    let (gs, gw) = gauss_legendre(140, 0.0, 18.0);
    let c = std::f64::consts::FRAC_1_SQRT_2;
    let half: Vec<(f64, f64)> = hx
        .iter()
        .zip(&hw)
        .filter(|(x, _)| **x > 0.0)
        .map(|(x, w)| (x * c, 2.0 * w))
        .collect();
    let a = (1.0 + e) / 2.0;
    let nodes: Vec<(f64, f64)> = gs.iter().copied().zip(gw.iter().copied()).collect();
    let partials: Vec<Partial> = nodes
        .par_iter()
        .map(|&(g, wg)| {
            let mut lin = [[0.0; K_MAX + 1]; K_MAX + 1];
            let mut quad = vec![0.0; (K_MAX + 1) * nq * nq];
            for (&m, &wm) in mu.iter().zip(&mw) {
                let (sx, sz) = ((1.0 - m * m).sqrt(), m);
                let gsig = g * m;
                let w_gm = wg * wm * g * g * gsig * (-g * g / 2.0).exp();
                for (&cx, &wx) in hx.iter().zip(&hw) {
                    let cx = cx * c;
                    for &(cy, wy) in &half {
                        for (&cz, &wz) in hx.iter().zip(&hw) {
                            let cz = cz * c;
                            let w = w_gm * wx * wy * wz;
                            let (z1, z2) = (cz + g / 2.0, cz - g / 2.0);
                            let (x1, x2) =
                                (cx * cx + cy * cy + z1 * z1, cx * cx + cy * cy + z2 * z2);
                            let (dx, dz) = (a * gsig * sx, a * gsig * sz);
                            let y1 = (cx - dx).powi(2) + cy * cy + (z1 - dz).powi(2);
                            let y2 = (cx + dx).powi(2) + cy * cy + (z2 + dz).powi(2);
                            let s1 = sonine_all(x1);
                            let s2 = sonine_all(x2);
                            let (mut py1, mut py2, mut px1, mut px2) = (1.0, 1.0, 1.0, 1.0);
                            for p in 1..=K_MAX {
                                (py1, py2, px1, px2) = (py1 * y1, py2 * y2, px1 * x1, px2 * x2);
                                let wd = w * (py1 + py2 - px1 - px2);
                                for k in 0..=K_MAX {
                                    lin[p][k] += wd * s1[k];
                                }
                                let row = &mut quad[p * nq * nq..(p + 1) * nq * nq];
                                for k in 0..nq {
                                    let wds = wd * s1[k + 2];
                                    for l in 0..nq {
                                        row[k * nq + l] += wds * s2[l + 2];
                                    }
                                }
                            }
                        }
                    }
                }
            }
            (lin, quad)
        })
        .collect();
    // Summed in node order (the same bits for any thread count), then normalised: the
    // factors pi^-3 (phi phi), 2^-3/2 (C = x / sqrt 2), 8 pi^2 (the directions), 1/2 (each
    // pair once) and 1 / sqrt(2 pi) (the M_pk's unit) make -pi^-3/2 the sign and scale of m_p.
    let norm = -std::f64::consts::PI.powf(-1.5);
    let mut out = CollisionalMoments {
        linear: [[0.0; K_MAX + 1]; K_MAX + 1],
        quadratic_k,
        quadratic: vec![0.0; (K_MAX + 1) * nq * nq],
    };
    for (lin, quad) in &partials {
        for (out_row, row) in out.linear.iter_mut().zip(lin) {
            for (k, (o, r)) in out_row.iter_mut().zip(row).enumerate() {
                // a_k multiplies either particle's factor: twice the one-sided sum.
                let both = if k == 0 { 1.0 } else { 2.0 };
                *o += norm * both * r;
            }
        }
        for (o, q) in out.quadratic.iter_mut().zip(quad) {
            *o += norm * q;
        }
    }
    out
}

/// a2..a5 of the K = 8 hierarchy with the products a_k a_l (k, l <= 4) and the balance kept
/// whole, at restitution `e` (computes the moments: [`collisional_moments`]); `None` where
/// Newton's method finds no solution from the linear one.
pub fn nonlinear_sonine(e: f64, state: State) -> Option<[f64; 4]> {
    let a = nonlinear_hierarchy(&collisional_moments(e), e, state, K_MAX)?;
    Some([a[0], a[1], a[2], a[3]])
}

/// a_2..a_K of the hierarchy truncated at `k_max` with the quadratic terms of `moments`
/// (which must be those at `e`) and the exact M_pk, solved by Newton's method from the
/// linearised solution; `None` if it has not converged after 50 steps.
pub fn nonlinear_hierarchy(
    moments: &CollisionalMoments,
    e: f64,
    state: State,
    k_max: usize,
) -> Option<Vec<f64>> {
    let ks: Vec<usize> = (2..=k_max).collect();
    let kq = moments.quadratic_k.min(k_max);
    // m_p(a) and its gradient.
    let moment = |p: usize, a: &[f64]| -> (f64, Vec<f64>) {
        let mut m = m_pk(p, 0, e);
        let mut grad: Vec<f64> = ks.iter().map(|&k| m_pk(p, k, e)).collect();
        m += grad.iter().zip(a).map(|(g, a)| g * a).sum::<f64>();
        for k in 2..=kq {
            for l in 2..=kq {
                let q = moments.q(p, k, l);
                m += q * a[k - 2] * a[l - 2];
                grad[k - 2] += q * a[l - 2];
                grad[l - 2] += q * a[k - 2];
            }
        }
        (m, grad)
    };
    let mut a = sonine_hierarchy(e, state, k_max).a;
    for _ in 0..50 {
        let (m1, g1) = moment(1, &a);
        let mut jac = Vec::with_capacity(ks.len());
        let mut minus_f = Vec::with_capacity(ks.len());
        for &p in &ks {
            let (qp, pp) = balance(state, p);
            let u = 1.0 + ks.iter().zip(&a).map(|(&k, a)| s(pp, k) * a).sum::<f64>();
            let (mp, gp) = moment(p, &a);
            minus_f.push(-(mp - qp * u * m1));
            jac.push(
                ks.iter()
                    .enumerate()
                    .map(|(j, &k)| gp[j] - qp * (s(pp, k) * m1 + u * g1[j]))
                    .collect(),
            );
        }
        let step = super::hierarchy::solve_dense(jac, minus_f);
        let size = step.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (a, d) in a.iter_mut().zip(&step) {
            *a += d;
        }
        let scale = a.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        if size <= 1e-14 * scale {
            return Some(a);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quadrature's linear part is the exact rational M_pk of `sonine_moments.json`
    /// (p = 1..8, k = 0, 2..8), with no fitted constant: an independent check of the
    /// quadrature, its normalisation and the collision rule it integrates.
    #[test]
    fn quadrature_reproduces_the_exact_linear_moments() {
        for e in [0.3, 0.8, 1.0] {
            let m = collisional_moments(e);
            for p in 1..=K_MAX {
                let scale = (0..=K_MAX)
                    .filter(|&k| k != 1)
                    .map(|k| m_pk(p, k, e).abs())
                    .fold(1e-3, f64::max);
                for k in (0..=K_MAX).filter(|&k| k != 1) {
                    let (got, want) = (m.linear[p][k], m_pk(p, k, e));
                    assert!(
                        (got - want).abs() < 1e-9 * scale,
                        "e {e} M_{p}{k}: quadrature {got}, exact {want}"
                    );
                }
            }
            // Q_pkl is symmetric in k and l (each particle's factor is either one).
            for p in 1..=K_MAX {
                for k in 2..=QUADRATIC_K {
                    for l in 2..=QUADRATIC_K {
                        let (a, b) = (m.q(p, k, l), m.q(p, l, k));
                        assert!((a - b).abs() <= 1e-9 * a.abs().max(1e-6), "Q_{p}{k}{l}");
                    }
                }
            }
        }
    }

    /// The nonlinear terms are second order in the inelasticity x = 1 - e (the a_k are first
    /// order): G(x) = gap / x^2, the gap to the linearised hierarchy over x^2, tends to a
    /// constant with a correction linear in x, so its differences at x = 0.01, 0.005, 0.0025
    /// halve (Richardson's ratio 2; a first-order gap would make G blow up as 1 / x).
    #[test]
    fn the_gap_to_the_linear_hierarchy_is_second_order() {
        let xs = [0.01, 0.005, 0.0025];
        let moments: Vec<CollisionalMoments> =
            xs.iter().map(|x| collisional_moments(1.0 - x)).collect();
        for state in [State::Hcs, State::WhiteNoise] {
            let g: Vec<[f64; 2]> = xs
                .iter()
                .zip(&moments)
                .map(|(&x, m)| {
                    let e = 1.0 - x;
                    let lin = sonine_hierarchy(e, state, K_MAX).a;
                    let nl = nonlinear_hierarchy(m, e, state, K_MAX).unwrap();
                    [(nl[0] - lin[0]) / (x * x), (nl[1] - lin[1]) / (x * x)]
                })
                .collect();
            for k in 0..2 {
                let ratio = (g[0][k] - g[1][k]) / (g[1][k] - g[2][k]);
                assert!(g[2][k] != 0.0, "{state:?}: no a{} gap", k + 2);
                assert!(
                    (ratio - 2.0).abs() < 0.2,
                    "{state:?} a{}: gap / x^2 = {:?}, Richardson ratio {ratio}",
                    k + 2,
                    g.iter().map(|g| g[k]).collect::<Vec<_>>()
                );
            }
        }
    }

    /// [`QUADRATIC_K`]'s claim: the products with a5..a8 too move a2..a5 by at most 2e-7 at
    /// e = 0.8 and 1.5e-6 at e = 0.6 (the largest, a5 of the HCS).
    #[test]
    fn products_past_a4_are_negligible() {
        for (e, bound) in [(0.8, 2e-7), (0.6, 1.5e-6)] {
            let (kept, all) = (collisional_moments(e), collisional_moments_to(e, K_MAX));
            for state in [State::Hcs, State::WhiteNoise] {
                let a = nonlinear_hierarchy(&kept, e, state, K_MAX).unwrap();
                let b = nonlinear_hierarchy(&all, e, state, K_MAX).unwrap();
                for k in 0..4 {
                    let d = (a[k] - b[k]).abs();
                    assert!(d < bound, "e {e} {state:?} a{}: {d:e}", k + 2);
                }
            }
        }
    }
}
