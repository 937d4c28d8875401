use super::*;
use crate::philox::{PhiloxRng, Stream, open_unit};
use rand::RngCore;

/// Standard normal pairs by Box-Muller in f64 (test-only sampler, independent of the stages).
fn normals(rng: &mut PhiloxRng, n: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        let r = (-2.0 * open_unit(rng.next_u32()).ln()).sqrt();
        let t = 2.0 * std::f64::consts::PI * open_unit(rng.next_u32());
        out.push(r * t.cos());
        out.push(r * t.sin());
    }
    out.truncate(n);
    out
}

fn maxwellian(seed: u64, n: usize, temperature: f64) -> Vec<Vec3> {
    let mut rng = PhiloxRng::new(seed, Stream::Test);
    let z = normals(&mut rng, 3 * n);
    let s = temperature.sqrt();
    z.chunks(3)
        .map(|c| [c[0] * s, c[1] * s, c[2] * s])
        .collect()
}

fn uniform_cube(seed: u64, n: usize) -> Vec<Vec3> {
    let mut rng = PhiloxRng::new(seed, Stream::Test);
    let mut u = || 2.0 * open_unit(rng.next_u32()) - 1.0;
    (0..n).map(|_| [u(), u(), u()]).collect()
}

fn coeffs(s: &Sonine) -> [f64; 4] {
    [s.a2, s.a3, s.a4, s.a5]
}

/// a_k of the whole sample and their standard errors by batch means: the sample is cut into
/// `batches` equal batches; SE = std(batch a_k) / sqrt(batches). (a_k is a smooth function of
/// means, so the full-sample estimate has the variance of a batch estimate divided by the number
/// of batches, to O(1/N).)
fn sonine_with_errors(vel: &[Vec3], batches: usize) -> ([f64; 4], [f64; 4]) {
    let full = coeffs(&Moments::of(vel).sonine());
    let per: Vec<[f64; 4]> = vel
        .chunks(vel.len() / batches)
        .map(|c| coeffs(&Moments::of(c).sonine()))
        .collect();
    let b = per.len() as f64;
    let mut se = [0.0; 4];
    for k in 0..4 {
        let mean = per.iter().map(|a| a[k]).sum::<f64>() / b;
        let var = per.iter().map(|a| (a[k] - mean).powi(2)).sum::<f64>() / (b - 1.0);
        se[k] = (var / b).sqrt();
    }
    (full, se)
}

/// Independent route to a_k: projecting on the Sonine polynomial L_k^(1/2)(c^2) gives
/// a_k = sum_j (-1)^j C(k, j) <c^2j> / <c^2j>_MB (derived from the Laguerre coefficients
/// C(k + 1/2, k - j) / j! and the norms Gamma(k + 3/2) / (k! Gamma(3/2))).
fn sonine_by_projection(c2k: &[f64; MAX_POWER]) -> [f64; 4] {
    let r = |j: usize| {
        if j == 0 {
            1.0
        } else {
            c2k[j - 1] / MB_C2K[j - 1]
        }
    };
    let binom = |k: usize, j: usize| -> f64 {
        (0..j).fold(1.0, |acc, i| acc * (k - i) as f64 / (i + 1) as f64)
    };
    let mut out = [0.0; 4];
    for (idx, k) in (2..=5).enumerate() {
        out[idx] = (0..=k)
            .map(|j| if j % 2 == 0 { 1.0 } else { -1.0 } * binom(k, j) * r(j))
            .sum();
    }
    out
}

#[test]
fn mb_moments_are_gamma_ratios() {
    // Gamma(k + 3/2) / Gamma(3/2) = prod_{i=1..k} (i + 1/2).
    let mut g = 1.0;
    for k in 1..=MAX_POWER {
        g *= k as f64 + 0.5;
        assert_eq!(MB_C2K[k - 1], g);
    }
}

#[test]
fn temperature_and_c2_normalisation() {
    let vel = vec![[1.0, 2.0, 2.0], [0.0, 0.0, 3.0]]; // v^2 = 9 for both
    let m = Moments::of(&vel);
    assert_eq!(m.temperature(), 3.0);
    assert_eq!(m.mean_v2k(2), 81.0);
    assert!((m.reduced()[0] - 1.5).abs() < 1e-15);
}

#[test]
fn formulas_agree_with_laguerre_projection() {
    // Arbitrary (non-physical) reduced moments: the two routes are algebraic identities, so they
    // agree to rounding of terms of size ~ C(5, j) r_j ~ 30: tolerance 1e-12.
    let sets = [
        [1.5, 3.9, 14.0, 61.0, 330.0],
        [1.5, 3.2, 11.0, 50.0, 300.0],
        [1.5, 3.75, 13.125, 59.0625, 324.84375],
    ];
    for c in sets {
        let a = coeffs(&sonine_from_reduced(&c));
        let b = sonine_by_projection(&c);
        for k in 0..4 {
            assert!(
                (a[k] - b[k]).abs() < 1e-12,
                "a{} {} vs {}",
                k + 2,
                a[k],
                b[k]
            );
        }
    }
    // The Maxwellian itself has all a_k = 0 exactly.
    assert_eq!(coeffs(&sonine_from_reduced(&MB_C2K)), [0.0; 4]);
}

#[test]
fn shell_distribution_has_known_coefficients() {
    // All speeds equal: <c^2k> = (3/2)^k. a2 = (9/4)/(15/4) - 1 = -2/5 and
    // a3 = 1 - 3 + 3 (3/5) - (27/8)/(105/8) = -16/35, computed by hand.
    let vel: Vec<Vec3> = (0..1000)
        .map(|i| {
            let t = i as f64 * 0.1;
            [0.6 * t.cos(), 0.6 * t.sin(), 0.8]
        })
        .collect();
    let s = Moments::of(&vel).sonine();
    // Rounding: sums of 1000 terms of size ~1 in f64, relative error < 1000 * 2^-53 ~ 1e-13.
    assert!((s.a2 + 0.4).abs() < 1e-12, "{}", s.a2);
    assert!((s.a3 + 16.0 / 35.0).abs() < 1e-12, "{}", s.a3);
    let c: [f64; MAX_POWER] = std::array::from_fn(|k| 1.5f64.powi(k as i32 + 1));
    let p = sonine_by_projection(&c);
    assert!((s.a4 - p[2]).abs() < 1e-12 && (s.a5 - p[3]).abs() < 1e-12);
}

#[test]
fn maxwellian_sample_has_zero_coefficients() {
    let vel = maxwellian(11, 400_000, 0.7);
    let (a, se) = sonine_with_errors(&vel, 40);
    for k in 0..4 {
        // 4 standard errors: a false alarm has probability 6e-5 per coefficient (the seed is
        // fixed, so the outcome is reproducible; the bound is what makes it meaningful).
        assert!(
            a[k].abs() < 4.0 * se[k],
            "a{} = {} +- {}",
            k + 2,
            a[k],
            se[k]
        );
    }
    // One snapshot of 4e5 Maxwellian velocities: physics.md gives std(a2) ~ 1.0e-3 * sqrt(5/4).
    assert!(se[0] > 0.5e-3 && se[0] < 2.5e-3, "se(a2) = {}", se[0]);
    let t = Moments::of(&vel).temperature();
    // T estimate: relative SE sqrt(2 / (3 N)) = 1.3e-3.
    assert!(
        (t / 0.7 - 1.0).abs() < 4.0 * (2.0 / 1.2e6f64).sqrt(),
        "T = {t}"
    );
}

#[test]
fn uniform_cube_has_known_a2() {
    // Components iid uniform on [-1, 1]: <v^2> = 1, <v^4> = 3/5 + 6/9 = 19/15, v0^2 = 2/3,
    // <c^4> = (19/15) / (4/9) = 57/20, so a2 = (57/20) / (15/4) - 1 = -0.24 exactly.
    let vel = uniform_cube(5, 400_000);
    let (a, se) = sonine_with_errors(&vel, 40);
    assert!(
        (a[0] + 0.24).abs() < 4.0 * se[0],
        "a2 = {} +- {}",
        a[0],
        se[0]
    );
    // And it is far from Maxwellian: the a2 = 0 test above would fail on it.
    assert!(a[0].abs() > 50.0 * se[0]);
}

#[test]
fn histogram_matches_maxwellian() {
    let t = 0.04;
    let vel = maxwellian(3, 100_000, t);
    let mut h = VelocityHistogram::new(5.0 * t.sqrt(), 50);
    h.add(&vel);
    assert_eq!(h.total, 300_000);
    let binned: u64 = h.counts.iter().sum();
    assert_eq!(binned + h.outside, h.total);
    // Pearson chi^2 against the Maxwellian, expected counts by the midpoint rule (relative error
    // w^2 f''/24f ~ 1e-3 per bin, small against the 1/sqrt(count) noise). chi^2 with 50 degrees
    // of freedom has mean 50 and std 10: accept below mean + 5 std.
    let w = h.bin_width();
    let mut chi2 = 0.0;
    for i in 0..h.counts.len() {
        let expected = h.total as f64 * w * maxwellian_vx(h.bin_center(i), t);
        if expected > 5.0 {
            chi2 += (h.counts[i] as f64 - expected).powi(2) / expected;
        }
    }
    assert!(chi2 < 100.0, "chi2 = {chi2}");
    let mid = h.counts.len() / 2;
    assert!(
        (h.density(mid) - maxwellian_vx(h.bin_center(mid), t)).abs() < 4.0 * h.density_error(mid)
    );
}
