//! The linearised Sonine hierarchy for any e (physics.md, "Theory for any e: the linearised
//! Sonine hierarchy").
//!
//! F(c) = phi(c) [1 + sum_{k=2..K} a_k S_k(c^2)] and the collisional moments
//! mu_p = sqrt(2 pi) [M_p0(e) + sum_k M_pk(e) a_k]; the balance of the moments p = 2..K gives
//! a (K - 1) x (K - 1) linear system for a_2..a_K, solved here by Gaussian elimination with
//! partial pivoting. K = 8 reproduces physics.md's tables to every printed digit.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::Deserialize;

/// The exact coefficients M_pk(e) (p = 1..8, k = 0, 2..8) and W_k (`sonine_moments.json`
/// beside this file, the reference's table; docs/physics.md, "The theory the program
/// prints"). Each entry `[den, [c0, c1, ...]]`
/// is the polynomial (c0 + c1 e + c2 e^2 + ...) / den.
const SONINE_MOMENTS: &str = include_str!("sonine_moments.json");

/// Largest truncation order K the coefficient table supports.
pub const K_MAX: usize = 8;

/// Which steady state the hierarchy describes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Heated by white noise (the study's thermostat in the limit of many kicks).
    WhiteNoise,
    /// The homogeneous cooling state (free cooling, scaled).
    Hcs,
}

/// Solution of the hierarchy truncated at order K.
#[derive(Clone, Debug, PartialEq)]
pub struct Hierarchy {
    /// a_2..a_K (length K - 1).
    pub a: Vec<f64>,
    /// Collision frequency over its Maxwellian value, 1 + sum_k (W_k/W_0) a_k.
    pub omega_ratio: f64,
    /// Cooling rate over its Maxwellian value, 1 + sum_k (M_1k/M_10) a_k.
    pub zeta_ratio: f64,
}

impl Hierarchy {
    /// a_2..a_5 (zero past K).
    pub fn a2_to_a5(&self) -> [f64; 4] {
        let mut out = [0.0; 4];
        for (o, a) in out.iter_mut().zip(&self.a) {
            *o = *a;
        }
        out
    }
}

/// A polynomial in e over an integer denominator.
#[derive(Deserialize)]
struct Poly(f64, Vec<f64>);

impl Poly {
    fn at(&self, e: f64) -> f64 {
        self.1.iter().rev().fold(0.0, |acc, &c| acc * e + c) / self.0
    }
}

#[derive(Deserialize)]
struct Moments {
    #[serde(rename = "W")]
    w: BTreeMap<String, Poly>,
    #[serde(rename = "M")]
    m: BTreeMap<String, BTreeMap<String, Poly>>,
}

/// Coefficients indexed [p][k] (p = 1..8, k = 0..8; k = 1 unused) and W[k].
struct Table {
    m: [[Option<Poly>; K_MAX + 1]; K_MAX + 1],
    w: [Option<Poly>; K_MAX + 1],
}

fn table() -> &'static Table {
    static TABLE: OnceLock<Table> = OnceLock::new();
    TABLE.get_or_init(|| {
        let raw: Moments =
            serde_json::from_str(SONINE_MOMENTS).expect("sonine_moments.json is valid");
        let mut t = Table {
            m: std::array::from_fn(|_| std::array::from_fn(|_| None)),
            w: std::array::from_fn(|_| None),
        };
        let index = |s: &str| s.parse::<usize>().expect("numeric index");
        for (k, poly) in raw.w {
            t.w[index(&k)] = Some(poly);
        }
        for (p, row) in raw.m {
            for (k, poly) in row {
                t.m[index(&p)][index(&k)] = Some(poly);
            }
        }
        t
    })
}

pub(super) fn m_pk(p: usize, k: usize, e: f64) -> f64 {
    table().m[p][k].as_ref().expect("M_pk tabulated").at(e)
}

fn w_k(k: usize, e: f64) -> f64 {
    table().w[k].as_ref().expect("W_k tabulated").at(e)
}

/// <c^2p> of the Maxwellian, Gamma(p + 3/2) / Gamma(3/2).
pub(super) fn mb(p: usize) -> f64 {
    (1..=p).map(|j| j as f64 + 0.5).product()
}

/// The balance of moment p: (q_p, pp) with q_p = (2p/3) mb(p), pp = p for the HCS and
/// q_p = p (2p + 1)/3 mb(p - 1), pp = p - 1 for white noise (m_p = q_p <c^2pp>/mb(pp) m_1).
pub(super) fn balance(state: State, p: usize) -> (f64, usize) {
    match state {
        State::Hcs => (2.0 * p as f64 / 3.0 * mb(p), p),
        State::WhiteNoise => ((p * (2 * p + 1)) as f64 / 3.0 * mb(p - 1), p - 1),
    }
}

/// (-1)^k C(p, k), zero for k > p.
pub(super) fn s(p: usize, k: usize) -> f64 {
    if k > p {
        return 0.0;
    }
    let c = (0..k).fold(1.0, |acc, j| acc * (p - j) as f64 / (j + 1) as f64);
    if k.is_multiple_of(2) { c } else { -c }
}

/// Solves `m x = b` by Gaussian elimination with partial pivoting (`m` is row-major n x n).
pub(super) fn solve_dense(mut m: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let piv = (c..n)
            .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
            .expect("non-empty");
        m.swap(c, piv);
        b.swap(c, piv);
        let b_c = b[c];
        let (top, rest) = m.split_at_mut(c + 1);
        let pivot_row = &top[c];
        for (row, br) in rest.iter_mut().zip(&mut b[c + 1..]) {
            let f = row[c] / pivot_row[c];
            for (x, p) in row[c..].iter_mut().zip(&pivot_row[c..]) {
                *x -= f * p;
            }
            *br -= f * b_c;
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let tail: f64 = (r + 1..n).map(|j| m[r][j] * x[j]).sum();
        x[r] = (b[r] - tail) / m[r][r];
    }
    x
}

/// Solves the linearised Sonine hierarchy truncated at `k_max` (2..=8) for restitution `e`.
///
/// The equations for p = 2..K are
/// sum_k [M_pk - q_p (M_10 s(pp, k) + M_1k)] a_k = -(M_p0 - q_p M_10), with
/// q_p = (2p/3) mb(p), pp = p for the HCS and q_p = p (2p + 1)/3 mb(p - 1), pp = p - 1 for white
/// noise. At e = 1 every a_k vanishes.
pub fn sonine_hierarchy(e: f64, state: State, k_max: usize) -> Hierarchy {
    sonine_hierarchy_scaled(e, state, k_max, &[])
}

/// [`sonine_hierarchy`] for a gas whose collisional moments are Boltzmann's times
/// `1 + eps_p`: `scale[p - 1] = 1 + eps_p` multiplies every M_pk of the moment p (p = 1 is the
/// energy loss, which also sets the heating or the cooling term of every other row); moments
/// past `scale`'s end are Boltzmann's. This turns a measured violation of molecular chaos
/// (`chaos`, the ratios `R_p` of the moments' observed to predicted collisional changes) into
/// the a_k it implies.
pub fn sonine_hierarchy_scaled(e: f64, state: State, k_max: usize, scale: &[f64]) -> Hierarchy {
    let m_pk =
        |p: usize, k: usize, e: f64| scale.get(p - 1).copied().unwrap_or(1.0) * m_pk(p, k, e);
    assert!(
        (2..=K_MAX).contains(&k_max),
        "Sonine truncation K = {k_max} outside 2..={K_MAX}"
    );
    let ks: Vec<usize> = (2..=k_max).collect();
    let m10 = m_pk(1, 0, e);
    let mut mat = Vec::with_capacity(ks.len());
    let mut rhs = Vec::with_capacity(ks.len());
    for &p in &ks {
        let (q, pp) = balance(state, p);
        mat.push(
            ks.iter()
                .map(|&k| m_pk(p, k, e) - q * (m10 * s(pp, k) + m_pk(1, k, e)))
                .collect(),
        );
        rhs.push(-(m_pk(p, 0, e) - q * m10));
    }
    let a = solve_dense(mat, rhs);
    let w0 = w_k(0, e);
    let omega_ratio = 1.0
        + ks.iter()
            .zip(&a)
            .map(|(&k, a)| w_k(k, e) / w0 * a)
            .sum::<f64>();
    // M_1k / M_10 is a constant (both are multiples of 1 - e^2); at e = 1 the a_k vanish.
    let zeta_ratio = if m10 == 0.0 {
        1.0
    } else {
        1.0 + ks
            .iter()
            .zip(&a)
            .map(|(&k, a)| m_pk(1, k, e) / m10 * a)
            .sum::<f64>()
    };
    Hierarchy {
        a,
        omega_ratio,
        zeta_ratio,
    }
}

/// Converged (K = 8) a_2..a_5 of white-noise heating at any e.
pub fn white_noise_sonine(e: f64) -> [f64; 4] {
    sonine_hierarchy(e, State::WhiteNoise, K_MAX).a2_to_a5()
}

/// Converged (K = 8) a_2..a_5 of the homogeneous cooling state at any e.
pub fn hcs_sonine(e: f64) -> [f64; 4] {
    sonine_hierarchy(e, State::Hcs, K_MAX).a2_to_a5()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// physics.md "Reference values": e, then a2..a5.
    const WHITE_NOISE_TABLE: [(f64, [f64; 4]); 4] = [
        (0.80, [-0.00946, -0.00345, -0.00092, -0.00024]),
        (0.85, [-0.01218, -0.00346, -0.00082, -0.00019]),
        (0.90, [-0.01252, -0.00309, -0.00068, -0.00016]),
        (0.95, [-0.00919, -0.00207, -0.00049, -0.00014]),
    ];
    const HCS_TABLE: [(f64, [f64; 4]); 4] = [
        (0.80, [-0.01432, -0.00529, -0.00148, -0.00040]),
        (0.85, [-0.01688, -0.00506, -0.00127, -0.00031]),
        (0.90, [-0.01579, -0.00421, -0.00099, -0.00025]),
        (0.95, [-0.01042, -0.00250, -0.00063, -0.00020]),
    ];

    fn round5(x: f64) -> f64 {
        (x * 1e5).round() / 1e5
    }

    #[test]
    fn k8_reproduces_the_tables_to_every_printed_digit() {
        for (state, table) in [
            (State::WhiteNoise, WHITE_NOISE_TABLE),
            (State::Hcs, HCS_TABLE),
        ] {
            for (e, want) in table {
                let got = sonine_hierarchy(e, state, 8).a2_to_a5().map(round5);
                assert_eq!(got, want, "{state:?} e = {e}");
            }
        }
    }

    /// Scaling every collisional moment alike changes only the time unit; scaling the fourth
    /// moment's loss up (eps_2 > 0) needs a distribution with less of a tail to balance the
    /// noise, so a2 falls.
    #[test]
    fn scaled_moments_keep_the_time_unit_and_move_a2() {
        for state in [State::WhiteNoise, State::Hcs] {
            let plain = sonine_hierarchy(0.8, state, 8);
            let uniform = sonine_hierarchy_scaled(0.8, state, 8, &[1.01; 8]);
            for (a, b) in plain.a.iter().zip(&uniform.a) {
                approx::assert_abs_diff_eq!(*a, *b, epsilon = 1e-12);
            }
            let lossier = sonine_hierarchy_scaled(0.8, state, 8, &[1.0, 1.001]);
            assert!(lossier.a[0] < plain.a[0], "{state:?}: {lossier:?}");
        }
    }

    #[test]
    fn k3_hcs_is_brilliantov_poschel() {
        for e in [0.3, 0.5, 0.7, 0.8, 0.85, 0.9, 0.95, 0.99] {
            let h = sonine_hierarchy(e, State::Hcs, 3);
            let (a2, a3) = super::super::hcs_brilliantov_poschel(e);
            approx::assert_relative_eq!(h.a[0], a2, max_relative = 1e-12);
            approx::assert_relative_eq!(h.a[1], a3, max_relative = 1e-12);
        }
    }

    #[test]
    fn elastic_limit_is_maxwellian() {
        for state in [State::WhiteNoise, State::Hcs] {
            for k in 2..=K_MAX {
                let h = sonine_hierarchy(1.0, state, k);
                assert!(
                    h.a.iter().all(|a| a.abs() < 1e-15),
                    "{state:?} K = {k}: {:?}",
                    h.a
                );
                assert!((h.omega_ratio - 1.0).abs() < 1e-15);
                assert!((h.zeta_ratio - 1.0).abs() < 1e-15);
            }
        }
    }

    /// K = 6 against K = 8: physics.md says the hierarchy converges by K ~ 6 for e >= 0.7.
    /// Largest |a_k(6) - a_k(8)| on e = 0.70, 0.705, ..., 1 (measured): a2, a3 7.6e-7 (white
    /// noise) and 9.4e-6 (HCS); a2..a5 4.1e-6 (white noise) and 2.9e-5 (HCS, at e = 0.7; 5.9e-6
    /// from e = 0.8 on). So 1e-5 holds for every printed a_k of white noise and for a2, a3 of
    /// the HCS from e = 0.7, for all four HCS a_k from e = 0.8.
    #[test]
    fn converges_by_k6() {
        for i in 0..=60 {
            let e = 0.7 + 0.005 * i as f64;
            for state in [State::WhiteNoise, State::Hcs] {
                let a6 = sonine_hierarchy(e, state, 6).a2_to_a5();
                let a8 = sonine_hierarchy(e, state, 8).a2_to_a5();
                let diff = |n: usize| (0..n).map(|k| (a6[k] - a8[k]).abs()).fold(0.0, f64::max);
                assert!(
                    diff(2) < 1e-5,
                    "{state:?} e = {e}: a2, a3 differ by {:e}",
                    diff(2)
                );
                let tol = if state == State::Hcs && e < 0.8 - 1e-9 {
                    5e-5
                } else {
                    1e-5
                };
                assert!(
                    diff(4) < tol,
                    "{state:?} e = {e}: a2..a5 differ by {:e}",
                    diff(4)
                );
            }
        }
    }

    #[test]
    fn rate_corrections_match_the_series() {
        let h = sonine_hierarchy(0.8, State::WhiteNoise, 8);
        let a = &h.a;
        let omega = 1.0 - a[0] / 16.0 - a[1] / 64.0 - 5.0 * a[2] / 1024.0;
        let zeta = 1.0 + 3.0 * a[0] / 16.0 + a[1] / 64.0 + 3.0 * a[2] / 1024.0;
        assert!((h.omega_ratio - omega).abs() < 1e-6);
        assert!((h.zeta_ratio - zeta).abs() < 1e-6);
    }
}
