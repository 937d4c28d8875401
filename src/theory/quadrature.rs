//! Gauss quadrature rules (nodes and weights by Newton's method on the orthogonal
//! polynomials' recurrences, as in Numerical Recipes' `gauleg` and `gauher`): exact for
//! polynomials of degree up to 2n - 1 against their weight.

use std::f64::consts::PI;

/// The n-point Gauss-Legendre rule on [lo, hi] (weight 1): (nodes, weights).
pub fn gauss_legendre(n: usize, lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut w) = (vec![0.0; n], vec![0.0; n]);
    let (mid, half) = ((hi + lo) / 2.0, (hi - lo) / 2.0);
    for i in 0..n.div_ceil(2) {
        let mut z = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut slope = 0.0;
        for _ in 0..100 {
            // P_n(z) by the three-term recurrence, and its derivative.
            let (mut p1, mut p2) = (1.0, 0.0);
            for j in 1..=n {
                let p3 = p2;
                p2 = p1;
                p1 = ((2 * j - 1) as f64 * z * p2 - (j - 1) as f64 * p3) / j as f64;
            }
            slope = n as f64 * (z * p1 - p2) / (z * z - 1.0);
            let dz = p1 / slope;
            z -= dz;
            if dz.abs() < 1e-15 {
                break;
            }
        }
        x[i] = mid - half * z;
        x[n - 1 - i] = mid + half * z;
        w[i] = 2.0 * half / ((1.0 - z * z) * slope * slope);
        w[n - 1 - i] = w[i];
    }
    (x, w)
}

/// The n-point Gauss-Hermite rule (weight exp(-x^2) on the real line): (nodes, weights),
/// nodes in descending order.
pub fn gauss_hermite(n: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut w) = (vec![0.0; n], vec![0.0; n]);
    let nf = n as f64;
    let mut z = 0.0;
    for i in 0..n.div_ceil(2) {
        // Initial guesses for the largest roots, then from the two before.
        z = match i {
            0 => (2.0 * nf + 1.0).sqrt() - 1.85575 * (2.0 * nf + 1.0).powf(-1.0 / 6.0),
            1 => z - 1.14 * nf.powf(0.426) / z,
            2 => 1.86 * z - 0.86 * x[0],
            3 => 1.91 * z - 0.91 * x[1],
            _ => 2.0 * z - x[i - 2],
        };
        let mut slope = 0.0;
        for _ in 0..100 {
            // The orthonormal Hermite functions' recurrence (no overflow at large n).
            let (mut p1, mut p2) = (PI.powf(-0.25), 0.0);
            for j in 1..=n {
                let p3 = p2;
                p2 = p1;
                let jf = j as f64;
                p1 = z * (2.0 / jf).sqrt() * p2 - ((jf - 1.0) / jf).sqrt() * p3;
            }
            slope = (2.0 * nf).sqrt() * p2;
            let dz = p1 / slope;
            z -= dz;
            if dz.abs() < 1e-15 * z.abs().max(1.0) {
                break;
            }
        }
        x[i] = z;
        x[n - 1 - i] = -z;
        w[i] = 2.0 / (slope * slope);
        w[n - 1 - i] = w[i];
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both rules integrate x^m exactly for m <= 2n - 1 (against the closed forms).
    #[test]
    fn rules_are_exact_to_degree_2n_minus_1() {
        let n = 12;
        let (x, w) = gauss_legendre(n, 0.0, 2.0);
        for m in 0..2 * n {
            let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(m as i32)).sum();
            let want = 2f64.powi(m as i32 + 1) / (m as f64 + 1.0);
            assert!(
                (got / want - 1.0).abs() < 1e-13,
                "Legendre x^{m}: {got} {want}"
            );
        }
        let (x, w) = gauss_hermite(n);
        for m in (0..2 * n).step_by(2) {
            let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(m as i32)).sum();
            // Gamma((m + 1)/2) = sqrt(pi) (m - 1)!! / 2^(m/2).
            let double_fact: f64 = (1..m).step_by(2).map(|j| j as f64).product();
            let want = PI.sqrt() * double_fact / 2f64.powi(m as i32 / 2);
            assert!(
                (got / want - 1.0).abs() < 1e-12,
                "Hermite x^{m}: {got} {want}"
            );
            let odd: f64 = x
                .iter()
                .zip(&w)
                .map(|(x, w)| w * x.powi(m as i32 + 1))
                .sum();
            assert!(odd.abs() < 1e-12 * want, "Hermite x^{}: {odd}", m + 1);
        }
    }
}
