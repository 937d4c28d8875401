use super::*;
use crate::stages::fixed::exact_fixed;
use crate::stages::test_util::{permutation, pool, velocities};

fn random_vel(n: usize, drift: f64) -> Vec<Vec3> {
    velocities(n, 9, drift)
}

fn mbits(m: Vec3) -> [u64; 3] {
    m.map(f64::to_bits)
}

#[test]
fn reset_leaves_rounding_level_momentum() {
    let mut v = random_vel(100_003, 0.1);
    let m0 = mean_velocity(&v).unwrap();
    let vmax = v.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    remove_com(&mut v).unwrap();
    let m = mean_velocity(&v).unwrap();
    // Each subtraction rounds by <= 2^-53 |v - m|, the mean itself errs by <= 2^-52 |m0| and
    // 2^-81, and measuring again costs 2^-52 |m| + 2^-81: |m| <= 2^-53 (vmax + |m0|) + ...
    let e = f64::EPSILON / 2.0;
    for c in 0..3 {
        let tol = e * (vmax + m0[c].abs()) + 2.0 * e * m0[c].abs() + 2.0 * pow2(-81);
        assert!(m[c].abs() <= tol * 1.01, "{m:?} vs {tol:e}");
    }
}

/// The total is the exact sum of the exactly rounded fixed-point values (for |v| >= 2^-28 these
/// are the velocities themselves at 2^-80), and the mean its correctly rounded quotient.
#[test]
fn total_is_the_exact_fixed_point_sum() {
    let v = random_vel(20_011, 0.3);
    let s = sum(&v, 0);
    for c in 0..3 {
        let want: i128 = v.iter().map(|x| exact_fixed(x[c], 80)).sum();
        // Within one unit per component below 2^-28 (split rounds twice there).
        let small = v.iter().filter(|x| x[c].abs() < V_FINE).count() as i128;
        assert!(
            (s.total[c] - want).abs() <= small,
            "{c}: {} vs {want}",
            s.total[c]
        );
    }
    let m = mean_velocity(&v).unwrap();
    for (mc, t) in m.iter().zip(s.total) {
        assert_eq!(*mc, ldexp(t as f64, -80) / v.len() as f64);
    }
}

/// Slot order and thread count: the same bits, for the fast scale and for both fallbacks.
#[test]
fn mean_is_independent_of_slot_order_and_threads() {
    for scale in [1.0, pow2(40), pow2(-45)] {
        let v: Vec<Vec3> = random_vel(50_000, 0.02)
            .iter()
            .map(|x| x.map(|c| c * scale))
            .collect();
        let perm = permutation(v.len(), 17);
        let shuffled: Vec<Vec3> = perm.iter().map(|&i| v[i]).collect();
        let a = pool(1).install(|| mean_velocity(&v).unwrap());
        let b = pool(2).install(|| mean_velocity(&v).unwrap());
        let c = pool(2).install(|| mean_velocity(&shuffled).unwrap());
        let d = pool(1).install(|| mean_velocity(&shuffled).unwrap());
        assert_eq!(mbits(a), mbits(b), "threads, scale {scale:e}");
        assert_eq!(mbits(a), mbits(c), "order, scale {scale:e}");
        assert_eq!(mbits(a), mbits(d), "order, scale {scale:e}");
        // Blocked differently (every split point moved): the same bits.
        let mut s = block_sum(&shuffled[..1000], 0);
        for ch in shuffled[1000..].chunks(3001) {
            for sub in ch.chunks(BLOCK) {
                s.merge(&block_sum(sub, 0));
            }
        }
        assert_eq!(mbits(finish(&s, &shuffled).unwrap()), mbits(a));
    }
}

/// Outside the fast range the sum is redone at a fitting scale: the mean of 2^k v is 2^k times
/// the mean of v to f64 accuracy (not bit for bit: the scales differ).
#[test]
fn fallback_scales_cover_large_and_tiny_velocities() {
    let v = random_vel(10_000, 0.05);
    let m = mean_velocity(&v).unwrap();
    let vmax = 1.5 + 0.15;
    for k in [17, 40, 300, -29, -45, -900] {
        let s = pow2(k);
        let w: Vec<Vec3> = v.iter().map(|x| x.map(|c| c * s)).collect();
        let sm = sum(&w, 0);
        assert!(!sm.in_range(), "2^{k}: fast scale should not hold");
        let mw = mean_velocity(&w).unwrap();
        for c in 0..3 {
            let d = (mw[c] / s - m[c]).abs();
            assert!(
                d <= 4.0 * f64::EPSILON * vmax,
                "2^{k} comp {c}: {} vs {}",
                mw[c] / s,
                m[c]
            );
        }
    }
}

#[test]
fn broken_velocities_are_errors() {
    for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY] {
        let mut v = random_vel(1000, 0.0);
        v[517][1] = bad;
        let e = mean_velocity(&v).unwrap_err().to_string();
        assert!(
            e.contains("not finite") || e.contains("NaN") || e.contains("inf"),
            "{e}"
        );
        let before = v.clone();
        assert!(remove_com(&mut v).is_err());
        assert_eq!(
            format!("{before:?}"),
            format!("{v:?}"),
            "nothing subtracted"
        );
    }
    let tiny = vec![[pow2(-1010), 0.0, 0.0]; 10];
    assert!(
        mean_velocity(&tiny)
            .unwrap_err()
            .to_string()
            .contains("2^-1000")
    );
    assert_eq!(mean_velocity(&[]).unwrap(), [0.0; 3]);
    assert_eq!(mean_velocity(&[[0.0; 3]; 7]).unwrap(), [0.0; 3]);
}

/// The AVX2 kernel (where the processor has it) against the portable loop, every remainder.
#[test]
fn vector_kernel_is_the_portable_loop() {
    let v = random_vel(BLOCK, 0.07);
    for n in (0..14).chain([1001, BLOCK]) {
        assert_eq!(
            block_sum(&v[..n], 0),
            block_sum_portable(&v[..n], 0),
            "N = {n}"
        );
    }
    let mut w = v[..9].to_vec();
    w[5][2] = f64::NAN;
    assert!(!block_sum(&w, 0).in_range());
    assert!(!block_sum(&w, 0).vmax().is_finite());
}
