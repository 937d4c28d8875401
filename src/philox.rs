//! Philox4x32-10, the counter-based generator of Random123 (Salmon et al., SC11).
//!
//! Every random number of a run is a pure function of `(seed, stream, step, particle)`: the key is
//! the 64-bit seed, the counter is `(particle, step_lo, step_hi, stream)`. Nothing needs to be
//! saved to restart a run, and `shaders/philox.wgsl` computes the same words bit for bit, so the
//! CPU and GPU kick stages draw the same numbers. Known-answer vectors: `../shared/reference/philox.md`.

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;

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

/// Particles per batch of [`draw_lanes`] in the kick: eight 32-bit lanes fill one AVX2 register
/// (two SSE ones), and the 32x32 -> 64 products become `pmuludq` on four lanes at a time.
pub const LANES: usize = 8;

/// One Philox round on `L` counters in struct-of-arrays form (`c[w][l]` is word w of lane l), each
/// with its own key `k[w][l]`: the lanes of [`round`], written so that LLVM vectorises them.
#[inline(always)]
fn round_lanes<const L: usize>(c: &[[u32; L]; 4], k: &[[u32; L]; 2]) -> [[u32; L]; 4] {
    let mut out = [[0u32; L]; 4];
    for l in 0..L {
        let p0 = (M0 as u64) * (c[0][l] as u64);
        let p1 = (M1 as u64) * (c[2][l] as u64);
        out[0][l] = ((p1 >> 32) as u32) ^ c[1][l] ^ k[0][l];
        out[1][l] = p1 as u32;
        out[2][l] = ((p0 >> 32) as u32) ^ c[3][l] ^ k[1][l];
        out[3][l] = p0 as u32;
    }
    out
}

/// [`philox4x32_10`] on `L` independent (counter, key) pairs at once, in struct-of-arrays form:
/// `counter[w][l]` and `key[w][l]` are word w of lane l, and so is the result's `[w][l]`. Bit for
/// bit the scalar function lane by lane (the same integer operations, only regrouped).
#[inline(always)]
pub fn philox4x32_10_lanes<const L: usize>(
    counter: [[u32; L]; 4],
    key: [[u32; L]; 2],
) -> [[u32; L]; 4] {
    let mut c = counter;
    let mut k = key;
    for _ in 0..9 {
        c = round_lanes(&c, &k);
        let [k0, k1] = &mut k;
        for (a, b) in k0.iter_mut().zip(k1) {
            *a = a.wrapping_add(W0);
            *b = b.wrapping_add(W1);
        }
    }
    round_lanes(&c, &k)
}

/// The words of [`draw`] for `L` particles `ids` at one `(seed, stream, step)`, in
/// struct-of-arrays form: `out[w][l] == draw(seed, stream, step, ids[l])[w]`, bit for bit.
#[inline(always)]
pub fn draw_lanes<const L: usize>(
    seed: u64,
    stream: Stream,
    step: u64,
    ids: &[u32; L],
) -> [[u32; L]; 4] {
    philox4x32_10_lanes(
        [
            *ids,
            [step as u32; L],
            [(step >> 32) as u32; L],
            [stream as u32; L],
        ],
        [[seed as u32; L], [(seed >> 32) as u32; L]],
    )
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
    /// DSMC collision attempts of a task (`src/dsmc/`): counter (lane 0..8, attempt / 64),
    /// the seed of the batch's xoshiro256++ lanes.
    Dsmc = 4,
    /// Formerly the DSMC's Wiener increments at touches, now drawn with the attempts' batch;
    /// kept so that no stream number is reused.
    DsmcNoise = 5,
    /// DSMC continuum thermostat: the Wiener increments of the sync at the end of an advance,
    /// counter (particle id, sync number).
    DsmcSync = 6,
    /// DSMC collision attempts of the elastic relaxation of a seed (keyed by the seed itself).
    DsmcRelax = 7,
    /// DSMC: the scattering direction of an accepted attempt, counter (attempt % 64,
    /// attempt / 64).
    DsmcScatter = 8,
    /// DSMC continuum thermostat: the Wiener increments that bring a fast particle up to date
    /// at the start of a piece of an advance (`src/dsmc/pieces.rs`), counter (particle id,
    /// sync number * 256 + piece).
    DsmcPiece = 9,
    /// DSMC tiers (`src/dsmc/tiers.rs`): the attempt count of a segment of an advance and the
    /// time of its last attempt, sequential draws from block `batch << 16` (the batch the
    /// segment's start reserves).
    DsmcSegment = 10,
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
        Self::from_block(seed, stream, 0)
    }

    /// The stream from its 4-word block `block` on (several independent sequences in one
    /// stream, each at its own range of blocks).
    pub fn from_block(seed: u64, stream: Stream, block: u64) -> Self {
        Self {
            seed,
            stream,
            block,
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

    /// The Random123 vectors through the batch path: each vector in every lane position, the
    /// other lanes holding other vectors (so a lane mix-up cannot pass).
    #[test]
    fn known_answer_vectors_through_lanes() {
        let kat: [([u32; 4], [u32; 2], [u32; 4]); 3] = [
            (
                [0; 4],
                [0; 2],
                [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8],
            ),
            (
                [u32::MAX; 4],
                [u32::MAX; 2],
                [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd],
            ),
            (
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0],
                [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
            ),
        ];
        for shift in 0..LANES {
            let pick = |l: usize| &kat[(l + shift) % 3];
            let c: [[u32; LANES]; 4] =
                std::array::from_fn(|w| std::array::from_fn(|l| pick(l).0[w]));
            let k: [[u32; LANES]; 2] =
                std::array::from_fn(|w| std::array::from_fn(|l| pick(l).1[w]));
            let out = philox4x32_10_lanes(c, k);
            for (l, want) in (0..LANES).map(|l| (l, pick(l).2)) {
                let got: [u32; 4] = std::array::from_fn(|w| out[w][l]);
                assert_eq!(got, want, "lane {l}, shift {shift}");
            }
        }
    }

    /// `draw_lanes` equals `draw` lane by lane over random seeds, steps (both words) and ids,
    /// for 8, 4 and 1 lanes, every stream.
    #[test]
    fn draw_lanes_is_draw_bit_for_bit() {
        let mut rng = PhiloxRng::new(0x5eed, Stream::Test);
        use rand::RngCore;
        for case in 0..20_000 {
            let seed = rng.next_u64();
            let step = match case % 3 {
                0 => rng.next_u64(),
                1 => rng.next_u32() as u64,
                _ => case as u64,
            };
            let stream = [
                Stream::Kick,
                Stream::Positions,
                Stream::Velocities,
                Stream::Test,
            ][case % 4];
            let ids: [u32; LANES] = std::array::from_fn(|l| match (case + l) % 4 {
                0 => rng.next_u32(),
                1 => u32::MAX - l as u32,
                _ => (case * LANES + l) as u32,
            });
            let out = draw_lanes(seed, stream, step, &ids);
            for l in 0..LANES {
                let want = draw(seed, stream, step, ids[l]);
                assert_eq!(
                    std::array::from_fn(|w| out[w][l]),
                    want,
                    "case {case} lane {l}"
                );
            }
            let four: [u32; 4] = std::array::from_fn(|l| ids[l]);
            let out4 = draw_lanes(seed, stream, step, &four);
            let out1 = draw_lanes(seed, stream, step, &[ids[0]]);
            for w in 0..4 {
                assert_eq!(out4[w], std::array::from_fn(|l| out[w][l]));
                assert_eq!(out1[w][0], out[w][0]);
            }
        }
    }

    /// The AVX2 batch against the scalar draw (where the processor has AVX2).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_batch_is_draw_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this processor: nothing to check");
            return;
        }
        let mut rng = PhiloxRng::new(0xa2, Stream::Test);
        use rand::RngCore;
        for case in 0..5000u32 {
            let seed = rng.next_u64();
            let step = if case % 2 == 0 {
                rng.next_u64()
            } else {
                case as u64
            };
            let stream = [
                Stream::Kick,
                Stream::Positions,
                Stream::Velocities,
                Stream::Test,
            ][case as usize % 4];
            let ids: [u32; 8] = std::array::from_fn(|_| rng.next_u32());
            // SAFETY: AVX2 was detected above.
            let out = unsafe { avx2::Philox8::new(seed, stream, step).draw_array(&ids) };
            for l in 0..8 {
                let want = draw(seed, stream, step, ids[l]);
                assert_eq!(
                    std::array::from_fn(|w| out[w][l]),
                    want,
                    "case {case} lane {l}"
                );
            }
        }
    }

    #[test]
    fn centered_uniform_spans_half_open_interval() {
        assert_eq!(centered_uniform(0), -0.5);
        assert_eq!(centered_uniform(1 << 31), 0.0);
        assert!(centered_uniform(u32::MAX) < 0.5);
    }
}
