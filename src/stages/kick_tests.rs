use super::*;
use crate::stages::com;
use crate::stages::test_util::{bits, pool, shuffled_ids, velocities};

fn params(noise: NoiseLaw) -> KickParams {
    KickParams {
        seed: 0x1234_5678_9abc_def0,
        step: 42,
        amplitude: 1.0,
        noise,
    }
}

/// Mean and per-component variance of N * 3 draws of A xi on zero velocities.
fn sample(noise: NoiseLaw, n: usize, amplitude: f64) -> (f64, f64) {
    let p = KickParams {
        amplitude,
        ..params(noise)
    };
    let mut v = vec![[0.0; 3]; n];
    let ids: Vec<u32> = (0..n as u32).collect();
    kick(&mut v, &ids, &p);
    let m = v.iter().flatten().sum::<f64>() / (3 * n) as f64;
    let var = v.iter().flatten().map(|x| (x - m).powi(2)).sum::<f64>() / (3 * n - 1) as f64;
    (m, var)
}

/// The draws of `noise` have mean 0 and variance `s2_unit` r dt within 3 standard errors, for a
/// law whose fourth central moment is `mu4_unit` s2^2.
fn check_law(noise: NoiseLaw, s2_unit: f64, mu4_unit: f64) {
    let (r, dt, n) = (0.001, 0.5, 200_000);
    let (m, var) = sample(noise, n, KickParams::amplitude_for(r, dt));
    let s2 = s2_unit * r * dt;
    let m3 = 3.0 * n as f64; // independent draws
    // SE(mean) = sqrt(s2 / M), SE(var) = sqrt((mu4 - s2^2) / M).
    assert!(m.abs() < 3.0 * (s2 / m3).sqrt(), "mean {m}");
    let se = s2 * ((mu4_unit - 1.0) / m3).sqrt();
    assert!((var - s2).abs() < 3.0 * se, "var {var} vs {s2}");
}

/// Uniform on [-1/2, 1/2): variance 1/12, mu4 = 9/5 s2^2.
#[test]
fn uniform_kick_has_mean_zero_and_variance_r_dt_over_12() {
    check_law(NoiseLaw::Uniform, 1.0 / 12.0, 1.8);
}

/// Normal: variance 1, mu4 = 3 s2^2.
#[test]
fn gaussian_kick_has_mean_zero_and_variance_r_dt() {
    check_law(NoiseLaw::Gaussian, 1.0, 3.0);
}

/// Matched: normal with the uniform law's variance 1/12, mu4 = 3 s2^2.
#[test]
fn matched_kick_has_mean_zero_and_variance_r_dt_over_12() {
    check_law(NoiseLaw::Matched, 1.0 / 12.0, 3.0);
}

/// The point of the matched law: its kurtosis mu4 / s2^2 is the normal 3, the uniform's 9/5.
/// The standard error of the sample kurtosis is sqrt((mu8 - mu4^2) / M) / s2^2: sqrt(96 / M)
/// for the normal (mu8 = 105 s2^4), sqrt((81/7 - 81/25) / M) for the uniform.
#[test]
fn matched_kick_is_normal_and_the_uniform_is_not() {
    let n = 200_000;
    let m = 3.0 * n as f64;
    for (noise, want, se) in [
        (NoiseLaw::Matched, 3.0, (96.0 / m).sqrt()),
        (
            NoiseLaw::Uniform,
            1.8,
            ((81.0 / 7.0 - 81.0 / 25.0) / m).sqrt(),
        ),
    ] {
        let p = KickParams {
            amplitude: 0.1,
            ..params(noise)
        };
        let mut v = vec![[0.0; 3]; n];
        let ids: Vec<u32> = (0..n as u32).collect();
        kick(&mut v, &ids, &p);
        let s2 = v.iter().flatten().map(|x| x * x).sum::<f64>() / m;
        let mu4 = v.iter().flatten().map(|x| x.powi(4)).sum::<f64>() / m;
        let k = mu4 / (s2 * s2);
        assert!(
            (k - want).abs() < 4.0 * se,
            "{noise:?}: kurtosis {k}, want {want} +- {se}"
        );
    }
}

#[test]
fn noise_follows_the_id_not_the_slot() {
    let p = params(NoiseLaw::Uniform);
    let mut a = vec![[0.1, 0.2, 0.3]; 3];
    let mut b = a.clone();
    kick(&mut a, &[7, 8, 9], &p);
    kick(&mut b, &[9, 7, 8], &p);
    assert_eq!(a[0], b[1]);
    assert_eq!(a[2], b[0]);
    assert_ne!(a[0], a[1]);
}

#[test]
fn uniform_xi_matches_f32_mapping_after_rounding() {
    for u in [0u32, 1, 0x7fff_ffff, 0x8000_0000, 0xdead_beef, u32::MAX] {
        assert_eq!(philox::centered_uniform(u) as f32, centered_uniform_f32(u));
    }
}

/// The kick before batching, as it was: one scalar Philox draw per slot.
fn scalar_kick(vel: &mut [Vec3], ids: &[u32], p: &KickParams) {
    let a = p.kernel_form().amplitude;
    for (v, &id) in vel.iter_mut().zip(ids) {
        let x = xi(p, id);
        for c in 0..3 {
            v[c] += a * x[c];
        }
    }
}

/// Velocities and a shuffled id list (ids not in slot order, so lanes hold unrelated ids).
fn state(n: usize) -> (Vec<Vec3>, Vec<u32>) {
    (velocities(n, 4, 0.01), shuffled_ids(n, 4))
}

/// Batched (portable and AVX2 builds, with and without the sum) against the scalar kick, both
/// laws, lengths that leave every remainder of the batch, steps with both counter words.
#[test]
fn batched_kick_is_the_scalar_kick_bit_for_bit() {
    for noise in [NoiseLaw::Uniform, NoiseLaw::Gaussian, NoiseLaw::Matched] {
        for n in [0usize, 1, 7, 8, 9, 4095, 4096, 4097, 20_003] {
            let p = KickParams {
                step: (3 << 32) + n as u64,
                amplitude: 0.031,
                ..params(noise)
            };
            let (v0, ids) = state(n);
            let mut want = v0.clone();
            scalar_kick(&mut want, &ids, &p);
            let mut a = v0.clone();
            kick(&mut a, &ids, &p);
            assert_eq!(bits(&a), bits(&want), "{noise:?} N = {n}: kick");
            let mut b = v0.clone();
            kick_sum(&mut b, &ids, &p);
            assert_eq!(bits(&b), bits(&want), "{noise:?} N = {n}: kick_sum");
            for portable in [true, false] {
                let mut c = v0.clone();
                for (vs, is) in c.chunks_mut(BLOCK).zip(ids.chunks(BLOCK)) {
                    dispatch::<true>(vs, is, &p, portable);
                }
                assert_eq!(
                    bits(&c),
                    bits(&want),
                    "{noise:?} N = {n} portable {portable}"
                );
            }
        }
    }
    eprintln!("AVX2 build in use: {}", uses_avx2());
}

/// The fused sum is the COM sum of the kicked velocities, whatever the blocks, slot order or
/// thread count.
#[test]
fn fused_sum_is_the_com_sum_of_the_kicked_velocities() {
    let p = KickParams {
        amplitude: 0.05,
        ..params(NoiseLaw::Uniform)
    };
    let (v0, ids) = state(30_001);
    let mut a = v0.clone();
    let s = kick_sum(&mut a, &ids, &p);
    assert_eq!(s, com::sum(&a, 0));
    let mut b = v0.clone();
    let mut t = ComSum::zero(0);
    for (vs, is) in b.chunks_mut(1234).zip(ids.chunks(1234)) {
        t.merge(&kick_block_sum(vs, is, &p));
    }
    assert_eq!(t, s);
    // Reversed slots on one thread against the original on two.
    let mut rv: Vec<Vec3> = v0.iter().rev().copied().collect();
    let rids: Vec<u32> = ids.iter().rev().copied().collect();
    let r = pool(1).install(|| kick_sum(&mut rv, &rids, &p));
    let mut c = v0.clone();
    let q = pool(2).install(|| kick_sum(&mut c, &ids, &p));
    assert_eq!(r, q);
    assert_eq!(r, s);
}
