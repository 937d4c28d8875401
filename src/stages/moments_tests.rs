use super::*;
use crate::stages::fixed::exact_fixed;
use crate::stages::test_util::{permutation, pool, velocities};

fn random_vel(n: usize, seed: u64) -> Vec<Vec3> {
    velocities(n, seed, 0.0)
}

/// Neumaier's compensated sum: error <= 2 u |S| + O(N u^2) |S| for positive terms.
fn compensated(terms: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for t in terms {
        let u = s + t;
        c += if s.abs() >= t.abs() {
            (s - u) + t
        } else {
            (t - u) + s
        };
        s = u;
    }
    s + c
}

/// Against a compensated sum (2 u) and against the old blocked f64 sums (their bound,
/// (256 + N / 256) u, plus the new one, u + N 2^-100).
#[test]
fn sums_are_f64_rounding_of_the_exact_sums() {
    let v = random_vel(100_003, 1);
    let m = moments(&v).unwrap();
    let old = Moments::of(&v);
    let u = f64::EPSILON / 2.0;
    let n = v.len() as f64;
    assert_eq!(m.n, old.n);
    for k in 0..MAX_POWER {
        let exact = compensated(v.iter().map(|x| powers(x)[k]));
        let new_bound = u + n * pow2(-100);
        let rel = (m.sum_v2k[k] / exact - 1.0).abs();
        assert!(
            rel <= new_bound + 2.1 * u,
            "k = {}: {rel:e} vs compensated",
            k + 1
        );
        let rel_old = (m.sum_v2k[k] / old.sum_v2k[k] - 1.0).abs();
        assert!(
            rel_old <= n * u + new_bound,
            "k = {}: {rel_old:e} vs blocked",
            k + 1
        );
    }
}

/// T_k is the exact integer sum of the terms at 2^(e_k - 100) (terms >= 2^(e_k - 47) are
/// exact there; smaller ones within one unit of their exact rounding).
#[test]
fn totals_are_exact_fixed_point_sums() {
    let v = random_vel(9_999, 2);
    let s = scales(max_speed2(&v)).unwrap().unwrap();
    let got = block_sums(&v[..BLOCK], &s);
    let mut rest = block_sums(&v[BLOCK..2 * BLOCK], &s);
    rest.merge(&block_sums(&v[2 * BLOCK..], &s));
    let mut all = got;
    all.merge(&rest);
    for k in 0..MAX_POWER {
        let e = s.exponent[k];
        let want: i128 = v
            .iter()
            .map(|x| exact_fixed(powers(x)[k], FRACTION_BITS - e))
            .sum();
        let small = v.iter().filter(|x| powers(x)[k] < pow2(e - 47)).count() as i128;
        assert!(
            (all.total[k] - want).abs() <= small,
            "k = {}: {} vs {want}",
            k + 1,
            all.total[k]
        );
    }
}

#[test]
fn moments_are_independent_of_slot_order_and_threads() {
    let v = random_vel(70_001, 3);
    let w: Vec<Vec3> = permutation(v.len(), 8).iter().map(|&i| v[i]).collect();
    let a = pool(1).install(|| moments(&v).unwrap());
    let b = pool(2).install(|| moments(&v).unwrap());
    let c = pool(2).install(|| moments(&w).unwrap());
    let d = pool(1).install(|| moments(&w).unwrap());
    let bits = |m: &Moments| m.sum_v2k.map(f64::to_bits);
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
    assert_eq!(bits(&a), bits(&d));
    // Odd blocks (the fold points moved): the same integers.
    let s = scales(max_speed2(&w)).unwrap().unwrap();
    let mut odd = MomentSums::default();
    for ch in w.chunks(777) {
        odd.merge(&block_sums(ch, &s));
    }
    assert_eq!(bits(&odd.finish(&s)), bits(&a));
}

#[test]
fn edge_cases_and_range() {
    assert_eq!(moments(&[]).unwrap(), Moments::default());
    let z = moments(&[[0.0; 3]; 5]).unwrap();
    assert_eq!((z.n, z.sum_v2k), (5, [0.0; 5]));
    // One particle: the sums are its powers exactly (a single term is exact at its own scale).
    let one = [[0.3, -0.2, 1e-3]];
    assert_eq!(moments(&one).unwrap(), Moments::of(&one));
    // Very cold and very hot gases (all scales in range).
    for s in [1e-25, 1e20] {
        let v: Vec<Vec3> = random_vel(1000, 4)
            .iter()
            .map(|x| x.map(|c| c * s))
            .collect();
        let (m, r) = (moments(&v).unwrap(), Moments::of(&v));
        for k in 0..MAX_POWER {
            assert!(
                (m.sum_v2k[k] / r.sum_v2k[k] - 1.0).abs() < 1e-12,
                "scale {s:e}"
            );
        }
    }
    for bad in [f64::NAN, f64::INFINITY] {
        let mut v = random_vel(100, 5);
        v[50][2] = bad;
        assert!(moments(&v).unwrap_err().to_string().contains("not finite"));
    }
    let tiny = [[1e-60, 0.0, 0.0]];
    assert!(
        moments(&tiny)
            .unwrap_err()
            .to_string()
            .contains("fixed-point range")
    );
    let huge = [[1e70, 0.0, 0.0]];
    assert!(
        moments(&huge)
            .unwrap_err()
            .to_string()
            .contains("fixed-point range")
    );
}

/// The AVX2 kernels (where the processor has them) against the portable loops: the same
/// integers and the same max, every remainder of the 4-particle batch.
#[test]
fn vector_kernels_are_the_portable_loops() {
    let v = random_vel(BLOCK, 6);
    let s = scales(max_speed2(&v)).unwrap().unwrap();
    for n in (0..14).chain([1001, BLOCK]) {
        let b = &v[..n];
        assert_eq!(block_sums(b, &s), block_sums_portable(b, &s), "N = {n}");
        let m = b.iter().fold(0.0, |m, x| nan_max(m, norm2(*x)));
        assert_eq!(block_max(b).to_bits(), m.to_bits(), "N = {n}");
    }
    let mut w = v[..9].to_vec();
    w[2][1] = f64::NAN;
    assert!(block_max(&w).is_nan());
}
