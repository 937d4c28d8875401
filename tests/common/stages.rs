//! The GPU stage tests' shared pieces (tests/gpu_stages.rs, tests/gpu_order.rs): the skip rule,
//! opening the adapter, test states and kicks.

use granular::geometry::Vec3;
use granular::philox;
use granular::stages::gpu::{GpuOptions, GpuStages, Precision};
use granular::stages::{KickParams, NoiseLaw, Stages};

/// `GRANULAR_REQUIRE_GPU=1`: a missing adapter fails the tests instead of skipping them.
pub fn required() -> bool {
    std::env::var("GRANULAR_REQUIRE_GPU").as_deref() == Ok("1")
}

/// `GRANULAR_GPU_HARDWARE=1`: test only a hardware adapter (never lavapipe), so that a GPU check
/// cannot pass on the software driver when the vendor's Vulkan driver is missing.
pub fn hardware() -> bool {
    std::env::var("GRANULAR_GPU_HARDWARE").as_deref() == Ok("1")
}

/// The GPU stages in the requested precision, or None (printing why) when unavailable.
pub fn open(force_f32: bool) -> Option<GpuStages> {
    open_with(GpuOptions {
        force_f32,
        ..Default::default()
    })
}

pub fn open_with(mut opts: GpuOptions) -> Option<GpuStages> {
    opts.hardware_only |= hardware();
    let force_f32 = opts.force_f32;
    match GpuStages::new(opts) {
        Ok(g) if !force_f32 && g.precision() != Precision::F64 => {
            assert!(
                !required(),
                "GRANULAR_REQUIRE_GPU=1 but {} lacks SHADER_F64",
                g.describe()
            );
            eprintln!("skipping f64 test: {} has no SHADER_F64", g.describe());
            None
        }
        Ok(g) => Some(g),
        Err(e) => {
            assert!(!required(), "GRANULAR_REQUIRE_GPU=1 but no GPU: {e:#}");
            eprintln!("skipping GPU test: {e:#}");
            None
        }
    }
}

/// Random non-zero velocities (components ~ uniform [-1, 1) + drift) and a shuffled id list.
pub fn state(n: usize, seed: u64) -> (Vec<Vec3>, Vec<u32>) {
    let vel: Vec<Vec3> = (0..n as u32)
        .map(|i| {
            let w = philox::draw(seed, philox::Stream::Test, 1, i);
            std::array::from_fn(|c| 2.0 * philox::centered_uniform(w[c]) + 0.05 * (c as f64 + 1.0))
        })
        .collect();
    let mut ids: Vec<u32> = (0..n as u32).collect();
    // Fisher-Yates with Philox words: ids follow no simple pattern.
    for i in (1..n).rev() {
        let j = philox::draw(seed, philox::Stream::Test, 2, i as u32)[0] as usize % (i + 1);
        ids.swap(i, j);
    }
    (vel, ids)
}

pub fn kick(noise: NoiseLaw) -> KickParams {
    KickParams {
        seed: 0xfeed_beef_0123_4567,
        step: (1 << 33) + 5, // both counter words non-zero
        amplitude: KickParams::amplitude_for(1e-3, 0.7),
        noise,
    }
}

/// A permutation of 0..n (Fisher-Yates with Philox words).
pub fn permutation(n: usize, seed: u64) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = philox::draw(seed, philox::Stream::Test, 3, i as u32)[0] as usize % (i + 1);
        p.swap(i, j);
    }
    p
}

pub fn as_device(v: &[Vec3], force_f32: bool) -> Vec<Vec3> {
    if force_f32 {
        v.iter().map(|x| x.map(|c| c as f32 as f64)).collect()
    } else {
        v.to_vec()
    }
}
