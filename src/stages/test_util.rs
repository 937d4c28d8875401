//! Shared test data of the stage tests: velocities, shuffled ids, permutations, thread pools.

use crate::geometry::Vec3;
use crate::philox::{self, Stream};

/// Velocities from Philox words: component c uniform in [-(1 + c)/2, (1 + c)/2) plus
/// `drift` (1 + c), so the COM reset has work.
pub(crate) fn velocities(n: usize, seed: u64, drift: f64) -> Vec<Vec3> {
    (0..n as u32)
        .map(|i| {
            let w = philox::draw(seed, Stream::Test, 0, i);
            std::array::from_fn(|c| {
                let s = 1.0 + c as f64;
                philox::centered_uniform(w[c]) * s + drift * s
            })
        })
        .collect()
}

/// A permutation of 0..n (Fisher-Yates with Philox words).
pub(crate) fn permutation(n: usize, seed: u64) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = philox::draw(seed, Stream::Test, 1, i as u32)[0] as usize % (i + 1);
        p.swap(i, j);
    }
    p
}

/// Distinct ids in no simple order (an odd multiplier's bijection of 0..n, then shuffled), so
/// that the lanes of a Philox batch hold unrelated ids.
pub(crate) fn shuffled_ids(n: usize, seed: u64) -> Vec<u32> {
    permutation(n, seed)
        .into_iter()
        .map(|i| (i as u32).wrapping_mul(2_654_435_761))
        .collect()
}

/// A rayon pool of `t` threads.
pub(crate) fn pool(t: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(t)
        .build()
        .unwrap()
}

/// The bits of velocities, for exact comparisons.
pub(crate) fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter().map(|x| x.map(f64::to_bits)).collect()
}
