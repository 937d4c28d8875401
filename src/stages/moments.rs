//! Moments stage, CPU twin of `shaders/moments.wgsl`: sums of (v^2)^k, k = 1..5.
//!
//! Loop shape shared with the shader: one partial [`Moments`] per block of [`CHUNK`] slots, then
//! the partials added in block order in f64. The block size is fixed, so the bits do not depend
//! on the thread count.

use super::CHUNK;
use crate::geometry::{Vec3, norm2};
use crate::observables::Moments;
use rayon::prelude::*;

/// Blocks per rayon task (work splitting only).
const MIN_BLOCKS: usize = 16;

/// Power sums over one block, in slot order.
#[inline]
fn block_moments(block: &[Vec3]) -> Moments {
    let mut m = Moments {
        n: block.len() as u64,
        ..Default::default()
    };
    for v in block {
        m.add_speed2(norm2(*v));
    }
    m
}

/// Moments of all particles with the fixed block reduction.
pub fn moments(vel: &[Vec3]) -> Moments {
    let partials: Vec<Moments> = vel
        .par_chunks(CHUNK)
        .with_min_len(MIN_BLOCKS)
        .map(block_moments)
        .collect();
    let mut total = Moments::default();
    for p in &partials {
        total.merge(p);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocked_sums_match_sequential_within_rounding() {
        let v: Vec<Vec3> = (0..10_007u32)
            .map(|i| {
                let w = crate::philox::draw(1, crate::philox::Stream::Test, 0, i);
                std::array::from_fn(|c| crate::philox::centered_uniform(w[c]))
            })
            .collect();
        let a = moments(&v);
        let b = Moments::of(&v);
        assert_eq!(a.n, b.n);
        // Positive terms, two summation orders: each relative error < N * 2^-53 ~ 1.1e-12.
        for k in 0..5 {
            assert!((a.sum_v2k[k] / b.sum_v2k[k] - 1.0).abs() < 1.2e-12);
        }
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let c = one.install(|| moments(&v));
        assert_eq!(a, c);
    }
}
