//! Philox4x32-10, the counter-based generator of Random123 (Salmon et al., SC11).
//!
//! Every random number of a run is a pure function of `(seed, stream, step, particle)`: the key is
//! the 64-bit seed, the counter is `(particle, step_lo, step_hi, stream)`. Nothing needs to be
//! saved to restart a run, and `shaders/philox.wgsl` computes the same words bit for bit, so the
//! CPU and GPU kick stages draw the same numbers. Known-answer vectors: `../shared/reference/philox.md`.

const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// One Philox round on the counter with key `k`.
#[inline(always)]
fn round(c: [u32; 4], k: [u32; 2]) -> [u32; 4] {
    let p0 = (M0 as u64) * (c[0] as u64);
    let p1 = (M1 as u64) * (c[2] as u64);
    let (hi0, lo0) = ((p0 >> 32) as u32, p0 as u32);
    let (hi1, lo1) = ((p1 >> 32) as u32, p1 as u32);
    [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0]
}

/// Philox4x32 with 10 rounds: four 32-bit words from a 128-bit counter and a 64-bit key.
#[inline]
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for _ in 0..9 {
        c = round(c, k);
        k = [k[0].wrapping_add(W0), k[1].wrapping_add(W1)];
    }
    round(c, k)
}

/// Named random streams, so that no two uses of one seed ever share a counter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Stream {
    /// White-noise kicks: counter (particle id, step) -> 4 words, 3 used.
    Kick = 0,
    /// Initial positions (sequential draws).
    Positions = 1,
    /// Initial velocities (sequential draws).
    Velocities = 2,
    /// Tests and benchmarks.
    Test = 3,
}

/// The four words for `(seed, stream, step, particle)`.
#[inline]
pub fn draw(seed: u64, stream: Stream, step: u64, particle: u32) -> [u32; 4] {
    philox4x32_10(
        [particle, step as u32, (step >> 32) as u32, stream as u32],
        [seed as u32, (seed >> 32) as u32],
    )
}

/// Map a u32 to a uniform f64 in `[-1/2, 1/2)`: `(u - 2^31) / 2^32`, exact in f64 and in f32
/// after rounding to 24 bits, identical in `shaders/philox.wgsl`.
#[inline(always)]
pub fn centered_uniform(u: u32) -> f64 {
    (u as i64 - (1i64 << 31)) as f64 * (1.0 / 4_294_967_296.0)
}

/// Map a u32 to a uniform f64 in `(0, 1]`, safe for `ln` (Box-Muller).
#[inline(always)]
pub fn open_unit(u: u32) -> f64 {
    (u as f64 + 1.0) * (1.0 / 4_294_967_296.0)
}

/// A sequential generator over one stream: the counter's step word counts 4-word blocks.
/// Implements [`rand::RngCore`] so the `rand` distributions can use it.
#[derive(Clone, Debug)]
pub struct PhiloxRng {
    seed: u64,
    stream: Stream,
    block: u64,
    buf: [u32; 4],
    used: usize,
}

impl PhiloxRng {
    pub fn new(seed: u64, stream: Stream) -> Self {
        Self {
            seed,
            stream,
            block: 0,
            buf: [0; 4],
            used: 4,
        }
    }
}

impl rand::RngCore for PhiloxRng {
    fn next_u32(&mut self) -> u32 {
        if self.used == 4 {
            // particle word fixed at u32::MAX keeps sequential streams apart from per-particle draws.
            self.buf = draw(self.seed, self.stream, self.block, u32::MAX);
            self.block += 1;
            self.used = 0;
        }
        let w = self.buf[self.used];
        self.used += 1;
        w
    }

    fn next_u64(&mut self) -> u64 {
        let lo = self.next_u32() as u64;
        let hi = self.next_u32() as u64;
        lo | (hi << 32)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(4) {
            let w = self.next_u32().to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123 known-answer vectors (shared/reference/philox.md).
    #[test]
    fn known_answer_vectors() {
        assert_eq!(
            philox4x32_10([0; 4], [0; 2]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn centered_uniform_spans_half_open_interval() {
        assert_eq!(centered_uniform(0), -0.5);
        assert_eq!(centered_uniform(1 << 31), 0.0);
        assert!(centered_uniform(u32::MAX) < 0.5);
    }
}
