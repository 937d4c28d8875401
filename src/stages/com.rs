//! Centre-of-mass reset, CPU twin of `shaders/com.wgsl`.
//!
//! Loop shape shared with the shader: (1) one partial sum of v per block of [`CHUNK`] slots;
//! (2) the partials added in block order and divided by N; (3) the mean subtracted from every
//! particle. The block size is fixed, so the bits do not depend on the thread count.

use super::CHUNK;
use crate::geometry::Vec3;
use rayon::prelude::*;

/// Blocks per rayon task (work splitting only).
const MIN_BLOCKS: usize = 16;

/// Sum of v over one block, in slot order.
#[inline]
fn block_sum(block: &[Vec3]) -> Vec3 {
    let mut s = [0.0; 3];
    for v in block {
        for c in 0..3 {
            s[c] += v[c];
        }
    }
    s
}

/// Mean velocity (total momentum / N, m = 1) with the fixed block reduction; `[0; 3]` if empty.
pub fn mean_velocity(vel: &[Vec3]) -> Vec3 {
    if vel.is_empty() {
        return [0.0; 3];
    }
    let partials: Vec<Vec3> = vel
        .par_chunks(CHUNK)
        .with_min_len(MIN_BLOCKS)
        .map(block_sum)
        .collect();
    let total = block_sum(&partials);
    let inv_n = 1.0 / vel.len() as f64;
    [total[0] * inv_n, total[1] * inv_n, total[2] * inv_n]
}

/// Subtract the mean velocity from every particle. Afterwards |sum v| is of the order of
/// N * 2^-53 * max|v| (rounding of the subtraction), not zero.
pub fn remove_com(vel: &mut [Vec3]) {
    let m = mean_velocity(vel);
    vel.par_iter_mut().with_min_len(4096).for_each(|v| {
        for c in 0..3 {
            v[c] -= m[c];
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_vel(n: usize) -> Vec<Vec3> {
        (0..n as u32)
            .map(|i| {
                let w = crate::philox::draw(9, crate::philox::Stream::Test, 0, i);
                std::array::from_fn(|c| crate::philox::centered_uniform(w[c]) + 0.3)
            })
            .collect()
    }

    #[test]
    fn reset_leaves_rounding_level_momentum() {
        let mut v = random_vel(100_003);
        let vmax = v.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        remove_com(&mut v);
        let m = mean_velocity(&v);
        // Worst-case rounding with e = 2^-53: the block sums (256 terms) and the sum of the
        // N/256 partials each add <= (256 + N/256) e max|v| to the mean; the subtraction adds
        // <= e max|v|; measuring the mean again costs the same once more.
        let n = v.len() as f64;
        let tol = 2.0 * (256.0 + n / 256.0 + 1.0) * f64::EPSILON / 2.0 * vmax;
        for c in m {
            assert!(c.abs() < tol, "{m:?} vs {tol:e}");
        }
    }

    #[test]
    fn mean_does_not_depend_on_thread_count() {
        let v = random_vel(50_000);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = one.install(|| mean_velocity(&v));
        let b = two.install(|| mean_velocity(&v));
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
}
