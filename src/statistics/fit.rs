//! The dt -> 0 extrapolation of `granular bench accuracy` and the statistical error of the study
//! scene, from which the largest admissible dt follows.

/// Weighted least squares of y = sum_i c_i x^`powers[i]` (weights 1 / err^2).
/// Returns the coefficients and their standard errors, or None if the system is singular or
/// there are not more points than coefficients.
pub fn polyfit(x: &[f64], y: &[f64], err: &[f64], powers: &[i32]) -> Option<(Vec<f64>, Vec<f64>)> {
    let (c, cov) = polyfit_cov(x, y, err, powers)?;
    let errs = (0..c.len()).map(|r| cov[r][r].max(0.0).sqrt()).collect();
    Some((c, errs))
}

/// [`polyfit`] with the full covariance matrix of the coefficients, (X^T W X)^-1 (for the error
/// of a combination of them, e.g. the fitted value at some x).
pub fn polyfit_cov(
    x: &[f64],
    y: &[f64],
    err: &[f64],
    powers: &[i32],
) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let basis: Vec<Box<dyn Fn(f64) -> f64>> = powers
        .iter()
        .map(|&p| Box::new(move |x: f64| x.powi(p)) as Box<dyn Fn(f64) -> f64>)
        .collect();
    basis_fit_cov(x, y, err, &basis)
}

/// Weighted least squares of y = sum_i c_i f_i(x) over the basis functions `basis` (weights
/// 1 / err^2): the coefficients and their covariance matrix, or None if the system is singular
/// or there are not more points than coefficients.
pub fn basis_fit_cov(
    x: &[f64],
    y: &[f64],
    err: &[f64],
    basis: &[Box<dyn Fn(f64) -> f64>],
) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let m = basis.len();
    if x.len() <= m {
        return None;
    }
    // Normal equations A c = b, A = X^T W X, solved by Gauss-Jordan with the inverse kept for
    // the covariance.
    let mut a = vec![vec![0.0; 2 * m]; m];
    let mut b = vec![0.0; m];
    for ((&xi, &yi), &ei) in x.iter().zip(y).zip(err) {
        let w = 1.0 / (ei * ei);
        let f: Vec<f64> = basis.iter().map(|f| f(xi)).collect();
        for r in 0..m {
            b[r] += w * yi * f[r];
            for c in 0..m {
                a[r][c] += w * f[r] * f[c];
            }
        }
    }
    for (r, row) in a.iter_mut().enumerate() {
        row[m + r] = 1.0;
    }
    for col in 0..m {
        let piv = (col..m).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        a.swap(col, piv);
        b.swap(col, piv);
        let d = a[col][col];
        if d.abs() < 1e-300 {
            return None;
        }
        for v in a[col].iter_mut() {
            *v /= d;
        }
        b[col] /= d;
        for r in 0..m {
            if r != col {
                let f = a[r][col];
                let pivot_row = a[col].clone();
                for (v, p) in a[r].iter_mut().zip(&pivot_row) {
                    *v -= f * p;
                }
                b[r] -= f * b[col];
            }
        }
    }
    let cov = a.into_iter().map(|row| row[m..].to_vec()).collect();
    Some((b, cov))
}

/// The standard error a run of `n` particles, `window` collisions per particle and `seeds`
/// seeds would have, scaled from one measured with `err` at (`n0`, `window0`, `seeds0`): the
/// samples are independent beyond their correlation time, so errors go as
/// 1 / sqrt(N window seeds) (the N sweep of `bench accuracy` checks this scaling).
pub fn scale_error(
    err: f64,
    n0: usize,
    window0: f64,
    seeds0: u64,
    target: (usize, f64, u64),
) -> f64 {
    let (n, window, seeds) = target;
    err * ((n0 as f64 * window0 * seeds0 as f64) / (n as f64 * window * seeds as f64)).sqrt()
}

/// The largest dt at which |c1 dt + c2 dt^2| stays below `tol`, found by bisection on
/// [0, dt_max]; `dt_max` if the bias never reaches `tol`. Use it with c1, c2 >= 0 (bounds on
/// the coefficients' magnitudes), so that the bias grows with dt.
pub fn largest_dt(c1: f64, c2: f64, tol: f64, dt_max: f64) -> f64 {
    let bias = |dt: f64| (c1 * dt + c2 * dt * dt).abs();
    if bias(dt_max) < tol {
        return dt_max;
    }
    let (mut lo, mut hi) = (0.0, dt_max);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if bias(mid) < tol { lo = mid } else { hi = mid }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polyfit_recovers_a_quadratic_and_its_errors_scale() {
        let x: Vec<f64> = (0..6).map(|i| i as f64).collect();
        let y: Vec<f64> = x.iter().map(|x| 1.0 - 0.5 * x + 0.25 * x * x).collect();
        let (c, e) = polyfit(&x, &y, &[0.1; 6], &[0, 1, 2]).unwrap();
        for (got, want) in c.iter().zip([1.0, -0.5, 0.25]) {
            assert!((got - want).abs() < 1e-12, "{c:?}");
        }
        let (_, e2) = polyfit(&x, &y, &[0.2; 6], &[0, 1, 2]).unwrap();
        assert!((e2[0] / e[0] - 2.0).abs() < 1e-12);
        // A straight line through two points is exact, so one more point is needed.
        assert!(polyfit(&x[..2], &y[..2], &[0.1; 2], &[0, 1]).is_none());
        // Only even powers: y = 2 + 3 x^2.
        let y2: Vec<f64> = x.iter().map(|x| 2.0 + 3.0 * x * x).collect();
        let (c2, _) = polyfit(&x, &y2, &[1.0; 6], &[0, 2]).unwrap();
        assert!((c2[0] - 2.0).abs() < 1e-12 && (c2[1] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn largest_dt_inverts_the_bias() {
        let dt = largest_dt(1e-3, 0.0, 1e-4, 10.0);
        assert!((dt - 0.1).abs() < 1e-9);
        assert_eq!(largest_dt(1e-3, 0.0, 1.0, 10.0), 10.0);
    }
}
