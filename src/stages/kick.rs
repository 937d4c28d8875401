//! Kick stage, CPU twin of `shaders/kick.wgsl`: `v[i][c] += A xi_c(seed, step, ids[i])`, and
//! the kick fused with the centre-of-mass sum.
//!
//! Loop shape shared with the shader: one work item per particle slot i; it draws the four Philox
//! words of `(seed, Stream::Kick, step, ids[i])`, maps them to three xi, and adds `A xi` to the
//! three components. Element-wise, so the result does not depend on how the slots are split
//! among threads. On the CPU the slots go [`LANES`] at a time through
//! [`philox::draw_lanes`] (vectorised; bit for bit [`philox::draw`]), with an AVX2 build of the
//! same loop chosen at run time where the processor has it; the xi and the update are the
//! scalar ones lane by lane, so the velocities are those of the scalar kick bit for bit.
//!
//! [`kick_sum`] also adds the kicked velocities into a [`ComSum`] in the same pass (the fixed-point
//! sum of [`super::com`], independent of the order), so a thermostat step reads and writes the
//! velocities twice: kick and sum, then subtract. [`kick_block_sum`] is the sequential kernel for
//! a caller's own loop over blocks (an engine's drift pass): sums of any blocks merge exactly.

use super::com::{BLOCK, ComLanes, ComSum};
use super::{KickParams, NoiseLaw};
use crate::geometry::Vec3;
use crate::philox::{self, LANES, Stream};
use rayon::prelude::*;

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

/// Three standard normals by Box-Muller in f32 (`box_muller` of `src/stages/normal.rs`, our own `ln`
/// and `sincos`, so the same bits on every processor and in the AVX2 kernel):
/// `rho = sqrt(-2 ln U(w0))`, `theta = 2 pi C(w1)`: xi_x = rho cos(theta), xi_y = rho sin(theta);
/// `rho' = sqrt(-2 ln U(w2))`, `theta' = 2 pi C(w3)`: xi_z = rho' cos(theta') (its sine is
/// discarded), with U = [`open_unit_f32`] in (0, 1] and C = [`centered_uniform_f32`]. The angle is
/// centred on 0 because WGSL guarantees its `cos`/`sin` accuracy on [-pi, pi]; the shader uses
/// WGSL's own `log`, `cos`, `sin`, within their guaranteed errors of these.
#[inline]
pub fn gaussian_xi(w: [u32; 4]) -> [f64; 3] {
    super::normal::box_muller(
        open_unit_f32(w[0]),
        centered_uniform_f32(w[1]),
        open_unit_f32(w[2]),
        centered_uniform_f32(w[3]),
    )
    .map(f64::from)
}

/// The three xi of particle `id` for kick `p` in its [`KickParams::kernel_form`]: the kick adds
/// `p.kernel_form().amplitude * xi`.
#[inline]
pub fn xi(p: &KickParams, id: u32) -> [f64; 3] {
    let k = p.kernel_form();
    law_xi(k.noise, philox::draw(k.seed, Stream::Kick, k.step, id))
}

/// The kick of one block in slot order, [`LANES`] slots per Philox batch; with `SUM`, each kicked
/// velocity also goes into the fixed-point COM lanes (folded at the end: at most 2^14 lane terms,
/// so at most 4 2^14 slots).
#[inline(always)]
fn block<const SUM: bool>(
    vel: &mut [Vec3],
    ids: &[u32],
    p: &KickParams,
    law: impl Fn([u32; 4]) -> [f64; 3],
) -> ComSum {
    debug_assert!(vel.len() <= 4 << 14);
    let (a, seed, step) = (p.amplitude, p.seed, p.step);
    let mut lanes = ComLanes::new(0);
    let mut vs = vel.chunks_exact_mut(LANES);
    let mut is = ids.chunks_exact(LANES);
    for (v8, i8) in (&mut vs).zip(&mut is) {
        let i8: &[u32; LANES] = i8.try_into().expect("LANES ids");
        let w = philox::draw_lanes(seed, Stream::Kick, step, i8);
        for (l, v) in v8.iter_mut().enumerate() {
            let x = law([w[0][l], w[1][l], w[2][l], w[3][l]]);
            for c in 0..3 {
                v[c] += a * x[c];
            }
        }
        if SUM {
            for q in v8.chunks_exact(4) {
                lanes.add4(q.as_flattened().try_into().expect("4 x 3 components"));
            }
        }
    }
    for (v, &id) in vs.into_remainder().iter_mut().zip(is.remainder()) {
        let x = law(philox::draw(seed, Stream::Kick, step, id));
        for c in 0..3 {
            v[c] += a * x[c];
        }
        if SUM {
            lanes.add1(v);
        }
    }
    lanes.fold()
}

/// The three xi of Philox words `w` under law `noise` as the kernels draw them (`Matched`: the
/// Gaussian ones, whose 1 / sqrt(12) is in [`KickParams::kernel_form`]'s amplitude).
#[inline(always)]
pub fn law_xi(noise: NoiseLaw, w: [u32; 4]) -> [f64; 3] {
    match noise {
        NoiseLaw::Uniform => uniform_xi(w),
        // Matched runs as the Gaussian kernel, its 1 / sqrt(12) in the amplitude
        // (KickParams::kernel_form): the kick adds kernel_form().amplitude * xi.
        NoiseLaw::Gaussian | NoiseLaw::Matched => gaussian_xi(w),
    }
}

/// Whether the AVX2 + FMA kernels (`src/stages/kick_avx2.rs`, `reduce_avx2.rs`) run on this
/// processor.
pub fn uses_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        super::kick_avx2::available()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// One block through the AVX2 kernel where the processor has it (and `portable` is false),
/// else through the portable [`block`]. Both give the same bits.
#[inline]
fn dispatch<const SUM: bool>(
    vel: &mut [Vec3],
    ids: &[u32],
    p: &KickParams,
    portable: bool,
) -> ComSum {
    assert_eq!(vel.len(), ids.len(), "ids and velocities differ in length");
    let p = &p.kernel_form();
    #[cfg(target_arch = "x86_64")]
    if !portable && uses_avx2() {
        // SAFETY: the processor has AVX2 and FMA (checked at run time just above).
        return unsafe { super::kick_avx2::block::<SUM>(vel, ids, p) };
    }
    let _ = portable;
    // One monomorphised loop per law: a law test inside the loop costs ~25% (measured).
    match p.noise {
        NoiseLaw::Uniform => block::<SUM>(vel, ids, p, uniform_xi),
        NoiseLaw::Gaussian | NoiseLaw::Matched => block::<SUM>(vel, ids, p, gaussian_xi),
    }
}

/// Kick the slots of `vel` (any length, sequential, in blocks of [`BLOCK`]) and return the
/// fixed-point sum of the kicked velocities: the kernel an engine can call inside its own pass
/// over the particles; sums of disjoint blocks [`ComSum::merge`] into the same bits in any order.
/// Panics if the slices differ in length.
pub fn kick_block_sum(vel: &mut [Vec3], ids: &[u32], p: &KickParams) -> ComSum {
    assert_eq!(vel.len(), ids.len(), "ids and velocities differ in length");
    let mut s = ComSum::zero(0);
    for (vs, is) in vel.chunks_mut(BLOCK).zip(ids.chunks(BLOCK)) {
        s.merge(&dispatch::<true>(vs, is, p, false));
    }
    s
}

/// Kick every particle and sum the kicked velocities (parallel on the current rayon pool over
/// blocks of [`BLOCK`]); the sum's bits do not depend on the pool. Panics if the slices differ
/// in length.
pub fn kick_sum(vel: &mut [Vec3], ids: &[u32], p: &KickParams) -> ComSum {
    assert_eq!(vel.len(), ids.len(), "ids and velocities differ in length");
    vel.par_chunks_mut(BLOCK)
        .zip(ids.par_chunks(BLOCK))
        .map(|(vs, is)| dispatch::<true>(vs, is, p, false))
        .reduce(
            || ComSum::zero(0),
            |mut x, y| {
                x.merge(&y);
                x
            },
        )
}

/// Kick every particle: `vel[i][c] += p.amplitude * xi_c(p, ids[i])` (parallel on the current
/// rayon pool). Panics if the slices differ in length.
pub fn kick(vel: &mut [Vec3], ids: &[u32], p: &KickParams) {
    assert_eq!(vel.len(), ids.len(), "ids and velocities differ in length");
    // Plain loops inside fixed tasks: rayon's per-item zip costs ~35% here (measured).
    vel.par_chunks_mut(BLOCK)
        .zip(ids.par_chunks(BLOCK))
        .for_each(|(vs, is)| {
            dispatch::<false>(vs, is, p, false);
        });
}

#[cfg(test)]
#[path = "kick_tests.rs"]
mod tests;
