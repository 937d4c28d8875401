//! Kick stage, CPU twin of `shaders/kick.wgsl`: `v[i][c] += A xi_c(seed, step, ids[i])`.
//!
//! Loop shape shared with the shader: one work item per particle slot i; it draws the four Philox
//! words of `(seed, Stream::Kick, step, ids[i])`, maps them to three xi, and adds `A xi` to the
//! three components. Element-wise, so the result does not depend on how the slots are split
//! among threads.

use super::{KickParams, NoiseLaw};
use crate::geometry::Vec3;
use crate::philox::{self, Stream};
use rayon::prelude::*;

/// Particles per rayon task (work splitting only; the result does not depend on it).
const MIN_TASK: usize = 4096;

/// 2^-32, exact in f32 and f64.
const TWO_M32: f32 = 1.0 / 4_294_967_296.0;

/// `centered_uniform` evaluated in f32 exactly as `shaders/philox.wgsl` does:
/// `f32(i32(u - 2^31)) * 2^-32` (one rounding, to nearest, in the conversion).
#[inline(always)]
pub fn centered_uniform_f32(u: u32) -> f32 {
    ((u ^ 0x8000_0000) as i32) as f32 * TWO_M32
}

/// `open_unit` evaluated in f32 as the shader does: `(f32(u) + 1) * 2^-32`, in (0, 1].
#[inline(always)]
pub fn open_unit_f32(u: u32) -> f32 {
    (u as f32 + 1.0) * TWO_M32
}

/// Three xi uniform on [-1/2, 1/2) from words 0, 1, 2 (exact in f64); word 3 is unused.
#[inline(always)]
pub fn uniform_xi(w: [u32; 4]) -> [f64; 3] {
    [
        philox::centered_uniform(w[0]),
        philox::centered_uniform(w[1]),
        philox::centered_uniform(w[2]),
    ]
}

/// Three standard normals by Box-Muller, evaluated in f32 on both backends so that only the
/// device's `log`/`sqrt`/`cos`/`sin` can differ:
/// `rho = sqrt(-2 ln U(w0))`, `theta = 2 pi C(w1)`: xi_x = rho cos(theta), xi_y = rho sin(theta);
/// `rho' = sqrt(-2 ln U(w2))`, `theta' = 2 pi C(w3)`: xi_z = rho' cos(theta') (its sine is
/// discarded), with U = [`open_unit_f32`] in (0, 1] and C = [`centered_uniform_f32`]. The angle is
/// centred on 0 because WGSL guarantees its `cos`/`sin` accuracy on [-pi, pi].
#[inline]
pub fn gaussian_xi(w: [u32; 4]) -> [f64; 3] {
    let tau = std::f32::consts::TAU;
    let rho = (-2.0 * open_unit_f32(w[0]).ln()).sqrt();
    let theta = tau * centered_uniform_f32(w[1]);
    let rho2 = (-2.0 * open_unit_f32(w[2]).ln()).sqrt();
    let theta2 = tau * centered_uniform_f32(w[3]);
    [
        (rho * theta.cos()) as f64,
        (rho * theta.sin()) as f64,
        (rho2 * theta2.cos()) as f64,
    ]
}

/// The three xi of particle `id` for kick `p`.
#[inline]
pub fn xi(p: &KickParams, id: u32) -> [f64; 3] {
    let w = philox::draw(p.seed, Stream::Kick, p.step, id);
    match p.noise {
        NoiseLaw::Uniform => uniform_xi(w),
        NoiseLaw::Gaussian => gaussian_xi(w),
    }
}

/// Kick every particle: `vel[i][c] += p.amplitude * xi_c(p, ids[i])` (parallel on the current
/// rayon pool). Panics if the slices differ in length.
pub fn kick(vel: &mut [Vec3], ids: &[u32], p: &KickParams) {
    assert_eq!(vel.len(), ids.len(), "ids and velocities differ in length");
    // One monomorphised loop per law: a law test inside the loop costs ~25% (measured).
    match p.noise {
        NoiseLaw::Uniform => kick_with(vel, ids, p, uniform_xi),
        NoiseLaw::Gaussian => kick_with(vel, ids, p, gaussian_xi),
    }
}

fn kick_with(
    vel: &mut [Vec3],
    ids: &[u32],
    p: &KickParams,
    law: impl Fn([u32; 4]) -> [f64; 3] + Sync,
) {
    let (a, seed, step) = (p.amplitude, p.seed, p.step);
    // Plain loops inside fixed tasks: rayon's per-item zip costs ~35% here (measured).
    vel.par_chunks_mut(MIN_TASK)
        .zip(ids.par_chunks(MIN_TASK))
        .for_each(|(vs, is)| {
            for (v, &id) in vs.iter_mut().zip(is) {
                let x = law(philox::draw(seed, Stream::Kick, step, id));
                for c in 0..3 {
                    v[c] += a * x[c];
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn uniform_kick_has_mean_zero_and_variance_r_dt_over_12() {
        // r = 0.001, dt = 0.5: A^2 = r dt, target variance s2 = r dt / 12.
        let (r, dt, n) = (0.001, 0.5, 200_000);
        let a = KickParams::amplitude_for(r, dt);
        let (m, var) = sample(NoiseLaw::Uniform, n, a);
        let s2 = r * dt / 12.0;
        let m3 = 3.0 * n as f64; // independent draws
        // SE(mean) = sqrt(s2 / M). For a uniform variable the fourth central moment is
        // mu4 = 9/5 s2^2, so SE(var) = sqrt((mu4 - s2^2) / M) = s2 sqrt(0.8 / M).
        assert!(m.abs() < 3.0 * (s2 / m3).sqrt(), "mean {m}");
        assert!(
            (var - s2).abs() < 3.0 * s2 * (0.8 / m3).sqrt(),
            "var {var} vs {s2}"
        );
    }

    #[test]
    fn gaussian_kick_has_mean_zero_and_variance_r_dt() {
        let (r, dt, n) = (0.001, 0.5, 200_000);
        let (m, var) = sample(NoiseLaw::Gaussian, n, KickParams::amplitude_for(r, dt));
        let s2 = r * dt;
        let m3 = 3.0 * n as f64;
        // Normal: mu4 = 3 s2^2, SE(var) = s2 sqrt(2 / M).
        assert!(m.abs() < 3.0 * (s2 / m3).sqrt(), "mean {m}");
        assert!(
            (var - s2).abs() < 3.0 * s2 * (2.0 / m3).sqrt(),
            "var {var} vs {s2}"
        );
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
}
