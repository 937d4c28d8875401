//! Device buffers of the GPU stages and the layout of what comes back: velocities, the moments'
//! integer partials and scale exponents, the COM totals and range flags (`shaders/com.wgsl`,
//! `shaders/moments.wgsl`). The integers are read into the CPU's own types ([`MomentSums`],
//! [`ComSum`]), so the host finishes the GPU's sums with the CPU's code.

use super::CHUNK;
use super::com::ComSum;
use super::gpu::Precision;
use super::moments::{self, MomentSums, Scales};
use super::pipelines::Pipelines;
use crate::observables::MAX_POWER;
use anyhow::{Result, bail};

/// u32 words per block of the moments' partials: (a, b) as two 64-bit integers per power.
pub(crate) const MOMENT_WORDS: usize = 4 * MAX_POWER;
/// u32 words per block of the COM partials: (a, b) per component, flags, pad.
pub(crate) const COM_WORDS: usize = 16;
/// Bytes of the moments' exponent block: e_k (i32) for k = 1..5, flags, pad.
pub(crate) const MEXP_BYTES: u64 = 32;
/// Bytes of the COM totals: three 128-bit totals, flags, pad.
pub(crate) const COM_OUT_BYTES: u64 = 64;

pub(crate) fn align8(x: u64) -> u64 {
    x.div_ceil(8) * 8
}

/// Device buffers sized for `cap` particles, with their bind groups.
pub(crate) struct Buffers {
    pub(crate) cap: usize,
    pub(crate) vel: wgpu::Buffer,
    pub(crate) ids: wgpu::Buffer,
    pub(crate) readback: wgpu::Buffer,
    pub(crate) partials_m: wgpu::Buffer,
    pub(crate) mexp: wgpu::Buffer,
    pub(crate) com_out: wgpu::Buffer,
    pub(crate) bg_kick: wgpu::BindGroup,
    pub(crate) bg_moments: wgpu::BindGroup,
    pub(crate) bg_com: wgpu::BindGroup,
}

impl Buffers {
    /// Allocate for `cap` particles (`vel_size` bytes of velocities, already checked against the
    /// binding limit) and bind to `pipes` with the parameter block `params`.
    pub(crate) fn new(
        device: &wgpu::Device,
        pipes: &Pipelines,
        params: &wgpu::Buffer,
        precision: Precision,
        cap: usize,
        vel_size: u64,
    ) -> Self {
        let rs = precision.bytes() as u64;
        let blocks = cap.div_ceil(CHUNK) as u64;
        let mk = |label, size: u64, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: align8(size.max(16)),
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        let vel = mk("vel", vel_size, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let ids = mk("ids", 4 * cap as u64, U::STORAGE | U::COPY_DST);
        let mpart = 4 * MOMENT_WORDS as u64 * blocks;
        let partials_m = mk("moment partials", mpart, U::STORAGE | U::COPY_SRC);
        let maxes = mk("moment block maxima", blocks * rs, U::STORAGE);
        let mfactor = mk(
            "moment scale factors",
            2 * MAX_POWER as u64 * rs,
            U::STORAGE,
        );
        let mexp = mk("moment exponents", MEXP_BYTES, U::STORAGE | U::COPY_SRC);
        let partials_c = mk("com partials", 4 * COM_WORDS as u64 * blocks, U::STORAGE);
        let mean = mk("com mean", 4 * rs, U::STORAGE);
        let com_out = mk("com totals", COM_OUT_BYTES, U::STORAGE | U::COPY_SRC);
        let readback = mk(
            "readback",
            align8(vel_size) + mpart + MEXP_BYTES + COM_OUT_BYTES,
            U::MAP_READ | U::COPY_DST,
        );
        let bind = |layout: &wgpu::BindGroupLayout, bufs: &[&wgpu::Buffer]| {
            let mut entries = vec![wgpu::BindGroupEntry {
                binding: 0,
                resource: params.as_entire_binding(),
            }];
            for (k, b) in bufs.iter().enumerate() {
                entries.push(wgpu::BindGroupEntry {
                    binding: k as u32 + 1,
                    resource: b.as_entire_binding(),
                });
            }
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout,
                entries: &entries,
            })
        };
        let bg_kick = bind(&pipes.layout_kick, &[&vel, &ids]);
        let bg_moments = bind(
            &pipes.layout_moments,
            &[&vel, &partials_m, &maxes, &mfactor, &mexp],
        );
        let bg_com = bind(&pipes.layout_com, &[&vel, &partials_c, &mean, &com_out]);
        Self {
            cap,
            vel,
            ids,
            readback,
            partials_m,
            mexp,
            com_out,
            bg_kick,
            bg_moments,
            bg_com,
        }
    }
}

fn words(src: &[u8]) -> impl Iterator<Item = u32> + '_ {
    src.chunks_exact(4)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
}

fn i64_of(lo: u32, hi: u32) -> i64 {
    ((hi as u64) << 32 | lo as u64) as i64
}

/// The moments from the device's block partials (`MOMENT_WORDS` u32 per block) and exponent
/// block: the CPU's [`MomentSums::finish`] on the same integers. Errors where the device flagged
/// a non-finite velocity or a largest v^2 outside its fixed-point range.
pub(crate) fn finish_moments(partials: &[u8], mexp: &[u8], n: usize) -> Result<super::Moments> {
    let e: Vec<u32> = words(mexp).collect();
    let flags = e[MAX_POWER];
    if flags & 1 != 0 {
        bail!("GPU moments: a velocity is not finite (the state is broken)");
    }
    if flags & 4 != 0 {
        return Ok(super::Moments {
            n: n as u64,
            ..Default::default()
        });
    }
    if flags & 2 != 0 {
        bail!(
            "GPU moments: the largest v^2 leaves the device's fixed-point range (f32: M^5 in \
             [2^-126, 2^128), about 3e-8 <= M <= 5e7); --backend cpu covers M^5 in [2^-974, 2^1024)"
        );
    }
    let exponent: [i32; MAX_POWER] = std::array::from_fn(|k| e[k] as i32);
    let mut sums = MomentSums {
        n: n as u64,
        ..Default::default()
    };
    let w: Vec<u32> = words(partials).collect();
    for block in w.chunks_exact(MOMENT_WORDS) {
        for k in 0..MAX_POWER {
            let q = &block[4 * k..4 * k + 4];
            let (a, b) = (i64_of(q[0], q[1]), i64_of(q[2], q[3]));
            sums.total[k] += ((a as i128) << 50) + b as i128;
        }
    }
    let scales = Scales {
        exponent,
        factors: exponent.map(moments::factors),
    };
    Ok(sums.finish(&scales))
}

/// What `shaders/com.wgsl`'s `finalize` wrote: the exact totals (as a [`ComSum`] of `n`
/// particles at the fast scale, `vmax_hi` standing in for the range flags) and whether the fast
/// scale held.
pub(crate) fn com_readout(src: &[u8], n: usize) -> (ComSum, bool) {
    let w: Vec<u32> = words(src).collect();
    let mut s = ComSum::zero(0);
    for c in 0..3 {
        let q = &w[4 * c..4 * c + 4];
        let lo = (q[1] as u128) << 32 | q[0] as u128;
        let hi = (q[3] as u128) << 32 | q[2] as u128;
        s.total[c] = (hi << 64 | lo) as i128;
    }
    s.n = n;
    let flags = w[12];
    let ok = flags & 1 == 0 && (flags & 4 == 0 || flags & 2 != 0);
    (s, ok)
}
