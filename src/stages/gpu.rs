//! The stages on a GPU through wgpu compute shaders (`shaders/*.wgsl`), twins of the CPU modules.
//!
//! Pipelines are built once; buffers persist and are reallocated only when N grows past their
//! capacity, so a step allocates nothing on the device. Precision: f64 velocities where the
//! adapter has `SHADER_F64`, otherwise f32 velocities on the device (rounded on upload, relative
//! 2^-24). The reductions are the CPU's fixed-point integers (`shaders/fixed.wgsl`): the COM
//! totals and the moments' partials do not depend on the order of the slots, and for the same
//! velocity values and terms they are the CPU's integers bit for bit (the moments' partials are
//! finished on the host by the CPU's code; the COM mean on the device, within 3 roundings of the
//! CPU's). Every byte written to or read from the device is counted in [`Traffic`].

pub use super::adapter::{describe_adapter, gpu_info, is_software};
use super::com::ComSum;
use super::gpu_buffers::{
    Buffers, COM_OUT_BYTES, MEXP_BYTES, MOMENT_WORDS, align8, com_readout, finish_moments,
};
use super::pipelines::{Pipelines, build_pipelines, philox_kat};
use super::{CHUNK, KickParams, NoiseLaw, Stages, Traffic};
use crate::geometry::Vec3;
use crate::observables::Moments;
use anyhow::{Context, Result, anyhow, bail, ensure};
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

/// Size of the parameter block (shaders/params.wgsl): 8 u32 + amplitude, padded to 16 bytes.
const PARAMS_BYTES: usize = 48;

/// Invocations per workgroup (RW in the shaders) on hardware adapters. Every stage kernel runs
/// one workgroup per block of 256 slots, each invocation on the slots lid, lid + RW, ...; 64 is
/// two warps (NVIDIA) or one wave64 (AMD), so loads coalesce, and reductions need a 6-level tree.
pub const HARDWARE_REDUCTION_WIDTH: u32 = 64;

/// Invocations per workgroup on software rasterisers: one 8-lane AVX2 batch of llvmpipe, so a
/// barrier costs no coroutine switch (measured on lavapipe, N = 5e5: moments 4x faster than with
/// 64, 26x faster than with 256; the COM subtraction 2x faster than 256).
pub const SOFTWARE_REDUCTION_WIDTH: u32 = 8;

/// How to pick and drive the adapter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuOptions {
    /// Refuse software adapters (llvmpipe/lavapipe, CPU type). Used by `Backend::Auto`.
    pub hardware_only: bool,
    /// Use the f32 path even where the adapter has SHADER_F64 (to test and measure it).
    pub force_f32: bool,
    /// Cap on workgroups per grid dimension below the adapter's limit (`None`: the limit,
    /// 65535 on every current adapter). Only for testing the second grid row with small N.
    pub max_workgroups_per_dim: Option<u32>,
}

/// Floating-point type of velocities and sums on the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Precision {
    /// f64 (needs `wgpu::Features::SHADER_F64`).
    F64,
    /// f32 on the device, partial sums finished in f64 on the host.
    F32,
}

impl Precision {
    /// Bytes per scalar.
    pub fn bytes(self) -> usize {
        match self {
            Precision::F64 => 8,
            Precision::F32 => 4,
        }
    }
}

/// One stage run on data already on the device (benchmarks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StageKind {
    /// The kick (needs ids uploaded).
    Kick,
    /// COM reset: partial sums, finalize, subtract.
    Com,
    /// Moment partial sums (without their download).
    Moments,
}

/// The GPU implementation of [`Stages`].
pub struct GpuStages {
    info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    precision: Precision,
    reduction_width: u32,
    max_groups: u32,
    max_binding: u64,
    params: wgpu::Buffer,
    pipes: Pipelines,
    bufs: Option<Buffers>,
    /// Host copy of f32 velocities (f32 path only), grown with N.
    host_f32: Vec<f32>,
    map_state: Arc<AtomicU8>,
    traffic: Traffic,
    /// The COM totals of the last run with a COM stage (for the tests' bit-for-bit check).
    last_com: Option<ComSum>,
}

impl GpuStages {
    /// Open the best adapter (see `adapter::select`) and build the pipelines. Errors say which
    /// adapter was missing and how to fix it.
    pub fn new(opts: GpuOptions) -> Result<Self> {
        let adapter = super::adapter::select(opts.hardware_only)?;
        let info = adapter.get_info();
        let has_f64 = adapter.features().contains(wgpu::Features::SHADER_F64);
        let precision = if has_f64 && !opts.force_f32 {
            Precision::F64
        } else {
            Precision::F32
        };
        let required_features = if precision == Precision::F64 {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("granular stages"),
            required_features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .with_context(|| format!("opening {}", describe_adapter(&adapter)))?;
        let reduction_width = if is_software(&info) {
            SOFTWARE_REDUCTION_WIDTH
        } else {
            HARDWARE_REDUCTION_WIDTH
        };
        let pipes = build_pipelines(&device, precision, reduction_width)
            .with_context(|| format!("compiling the stage shaders for {}", info.name))?;
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: PARAMS_BYTES as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(Self {
            info,
            device,
            queue,
            precision,
            reduction_width,
            max_groups: opts
                .max_workgroups_per_dim
                .map_or(limits.max_compute_workgroups_per_dimension, |m| {
                    m.clamp(1, limits.max_compute_workgroups_per_dimension)
                }),
            max_binding: limits
                .max_storage_buffer_binding_size
                .min(limits.max_buffer_size),
            params,
            pipes,
            bufs: None,
            host_f32: Vec::new(),
            map_state: Arc::new(AtomicU8::new(0)),
            traffic: Traffic::default(),
            last_com: None,
        })
    }

    /// Precision used on the device.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Invocations per workgroup (per block of 256 slots) in the stage kernels.
    pub fn reduction_width(&self) -> u32 {
        self.reduction_width
    }

    /// The adapter's wgpu description.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    fn vel_bytes(&self, n: usize) -> u64 {
        (3 * n * self.precision.bytes()) as u64
    }

    fn moments_bytes(&self, n: usize) -> u64 {
        (n.div_ceil(CHUNK).max(1) * 4 * MOMENT_WORDS) as u64
    }

    /// The exact COM totals of the last run that had a COM stage (the integers of
    /// `shaders/com.wgsl`, equal to the CPU's [`super::com::sum`] of the device's velocities).
    pub fn last_com_sum(&self) -> Option<ComSum> {
        self.last_com
    }

    /// Workgroup grid covering n particles in blocks of 256.
    fn grid(&self, n: usize) -> (u32, u32) {
        let blocks = n.div_ceil(CHUNK).max(1) as u32;
        let gx = blocks.min(self.max_groups);
        (gx, blocks.div_ceil(gx))
    }

    /// Make sure the device buffers hold `n` particles (reallocating, with 25% headroom, only
    /// when N grows).
    fn ensure_capacity(&mut self, n: usize) -> Result<()> {
        if self.bufs.as_ref().is_some_and(|b| b.cap >= n) {
            return Ok(());
        }
        let cap = (n + n / 4).max(CHUNK);
        let rs = self.precision.bytes() as u64;
        let vel_size = align8(3 * cap as u64 * rs);
        ensure!(
            vel_size <= self.max_binding,
            "N = {n} needs a {vel_size}-byte velocity buffer; {} allows {} bytes per binding",
            self.info.name,
            self.max_binding
        );
        self.bufs = Some(Buffers::new(
            &self.device,
            &self.pipes,
            &self.params,
            self.precision,
            cap,
            vel_size,
        ));
        if self.precision == Precision::F32 {
            self.host_f32
                .reserve(3 * cap - self.host_f32.len().min(3 * cap));
        }
        Ok(())
    }

    fn write_params(&mut self, n: usize, kick: Option<&KickParams>) {
        let (gx, _) = self.grid(n);
        let (seed, step, law, amp) = kick.map_or((0, 0, 0, 0.0), |p| {
            let p = p.kernel_form();
            let law = match p.noise {
                NoiseLaw::Uniform => 0u32,
                NoiseLaw::Gaussian | NoiseLaw::Matched => 1,
            };
            (p.seed, p.step, law, p.amplitude)
        });
        let words = [
            n as u32,
            gx,
            seed as u32,
            (seed >> 32) as u32,
            step as u32,
            (step >> 32) as u32,
            law,
            0,
        ];
        let mut bytes = [0u8; PARAMS_BYTES];
        bytes[..32].copy_from_slice(bytemuck::cast_slice(&words));
        match self.precision {
            Precision::F64 => bytes[32..40].copy_from_slice(&amp.to_le_bytes()),
            Precision::F32 => bytes[32..36].copy_from_slice(&(amp as f32).to_le_bytes()),
        }
        self.queue.write_buffer(&self.params, 0, &bytes);
        self.traffic.uploaded += PARAMS_BYTES as u64;
    }

    /// Copy velocities (and ids, if given) to the device, growing the buffers if needed, and set
    /// the parameters for N = `vel.len()` and `kick`.
    pub fn upload(
        &mut self,
        vel: &[Vec3],
        ids: Option<&[u32]>,
        kick: Option<&KickParams>,
    ) -> Result<()> {
        let n = vel.len();
        self.ensure_capacity(n)?;
        self.write_params(n, kick);
        let b = self
            .bufs
            .as_ref()
            .expect("buffers exist after ensure_capacity");
        match self.precision {
            Precision::F64 => self
                .queue
                .write_buffer(&b.vel, 0, bytemuck::cast_slice(vel)),
            Precision::F32 => {
                self.host_f32.clear();
                self.host_f32
                    .extend(vel.iter().flatten().map(|&x| x as f32));
                self.queue
                    .write_buffer(&b.vel, 0, bytemuck::cast_slice(&self.host_f32));
            }
        }
        self.traffic.uploaded += self.vel_bytes(n);
        if let Some(ids) = ids {
            ensure!(ids.len() == n, "ids and velocities differ in length");
            self.queue
                .write_buffer(&b.ids, 0, bytemuck::cast_slice(ids));
            self.traffic.uploaded += 4 * n as u64;
        }
        Ok(())
    }

    fn encode(&self, enc: &mut wgpu::CommandEncoder, stage: StageKind, n: usize) {
        let b = self.bufs.as_ref().expect("upload before encoding");
        let (gx, gy) = self.grid(n);
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: None,
            timestamp_writes: None,
        });
        match stage {
            StageKind::Kick => {
                pass.set_pipeline(&self.pipes.kick);
                pass.set_bind_group(0, &b.bg_kick, &[]);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            StageKind::Moments => {
                pass.set_bind_group(0, &b.bg_moments, &[]);
                pass.set_pipeline(&self.pipes.moments_max);
                pass.dispatch_workgroups(gx, gy, 1);
                pass.set_pipeline(&self.pipes.moments_scales);
                pass.dispatch_workgroups(1, 1, 1);
                pass.set_pipeline(&self.pipes.moments);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            StageKind::Com => {
                pass.set_bind_group(0, &b.bg_com, &[]);
                pass.set_pipeline(&self.pipes.com_partial);
                pass.dispatch_workgroups(gx, gy, 1);
                pass.set_pipeline(&self.pipes.com_finalize);
                pass.dispatch_workgroups(1, 1, 1);
                pass.set_pipeline(&self.pipes.com_subtract);
                pass.dispatch_workgroups(gx, gy, 1);
            }
        }
    }

    /// Run `stages` in order on the data already on the device (after [`Self::upload`]), then
    /// read back the velocities into `vel_out` (if given), the moments' partials (if
    /// `want_moments`) and the COM totals (if a COM stage ran), with one submission and at most
    /// one mapping. Errors, leaving `vel_out` untouched, where the COM stage flagged velocities
    /// outside its fixed-point range.
    pub fn run(
        &mut self,
        n: usize,
        stages: &[StageKind],
        vel_out: Option<&mut [Vec3]>,
        want_moments: bool,
    ) -> Result<Option<Moments>> {
        let mut enc = self.device.create_command_encoder(&Default::default());
        for &s in stages {
            self.encode(&mut enc, s, n);
        }
        let b = self
            .bufs
            .as_ref()
            .ok_or_else(|| anyhow!("run before upload"))?;
        let vel_bytes = if vel_out.is_some() {
            self.vel_bytes(n)
        } else {
            0
        };
        let m_off = align8(vel_bytes);
        let m_bytes = if want_moments {
            self.moments_bytes(n)
        } else {
            0
        };
        let e_off = m_off + m_bytes;
        let e_bytes = if want_moments { MEXP_BYTES } else { 0 };
        let c_off = e_off + e_bytes;
        let with_com = stages.contains(&StageKind::Com);
        let c_bytes = if with_com { COM_OUT_BYTES } else { 0 };
        let total = c_off + c_bytes;
        if vel_bytes > 0 {
            enc.copy_buffer_to_buffer(&b.vel, 0, &b.readback, 0, vel_bytes);
        }
        if m_bytes > 0 {
            enc.copy_buffer_to_buffer(&b.partials_m, 0, &b.readback, m_off, m_bytes);
            enc.copy_buffer_to_buffer(&b.mexp, 0, &b.readback, e_off, e_bytes);
        }
        if with_com {
            enc.copy_buffer_to_buffer(&b.com_out, 0, &b.readback, c_off, c_bytes);
        }
        self.queue.submit([enc.finish()]);
        if total == 0 {
            self.device.poll(wgpu::PollType::wait_indefinitely())?;
            return Ok(None);
        }
        let slice = b.readback.slice(..total);
        self.map_state.store(0, Ordering::Release);
        let state = Arc::clone(&self.map_state);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            state.store(if r.is_ok() { 1 } else { 2 }, Ordering::Release);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely())?;
        if self.map_state.load(Ordering::Acquire) != 1 {
            bail!("mapping the readback buffer failed on {}", self.info.name);
        }
        let view = slice.get_mapped_range()?;
        self.traffic.downloaded += total;
        let com_ok = if with_com {
            let (sum, ok) = com_readout(&view[c_off as usize..total as usize], n);
            self.last_com = Some(sum);
            ok
        } else {
            true
        };
        let moments = if m_bytes > 0 {
            let part = &view[m_off as usize..e_off as usize];
            Some(finish_moments(
                part,
                &view[e_off as usize..c_off as usize],
                n,
            ))
        } else {
            None
        };
        if let (Some(out), true) = (vel_out, com_ok) {
            let src = &view[..vel_bytes as usize];
            match self.precision {
                Precision::F64 => bytemuck::cast_slice_mut::<Vec3, u8>(out).copy_from_slice(src),
                Precision::F32 => {
                    self.host_f32.resize(3 * n, 0.0);
                    bytemuck::cast_slice_mut::<f32, u8>(&mut self.host_f32).copy_from_slice(src);
                    for (v, h) in out.iter_mut().zip(self.host_f32.chunks_exact(3)) {
                        *v = [h[0] as f64, h[1] as f64, h[2] as f64];
                    }
                }
            }
        }
        drop(view);
        b.readback.unmap();
        ensure!(
            com_ok,
            "GPU centre-of-mass reset on {}: a velocity component is >= 2^16 or not finite, or \
             every one is below 2^-28 (outside the device's fixed-point range; the velocities \
             were not updated). --backend cpu rescales the sum instead",
            self.info.name
        );
        moments.transpose()
    }

    /// Philox4x32-10 of `(counter, key)` pairs computed by `shaders/philox.wgsl` on this device
    /// (for the known-answer tests). Builds a small pipeline on each call.
    pub fn philox_on_device(&self, cases: &[([u32; 4], [u32; 2])]) -> Result<Vec<[u32; 4]>> {
        philox_kat(&self.device, &self.queue, cases)
    }
}

impl Stages for GpuStages {
    fn is_gpu(&self) -> bool {
        true
    }

    fn describe(&self) -> String {
        format!(
            "gpu ({}, {:?}, {:?}, {:?})",
            self.info.name, self.info.backend, self.info.device_type, self.precision
        )
    }

    fn kick(&mut self, vel: &mut [Vec3], ids: &[u32], p: &KickParams) -> Result<()> {
        ensure!(
            ids.len() == vel.len(),
            "ids and velocities differ in length"
        );
        if vel.is_empty() {
            return Ok(());
        }
        self.upload(vel, Some(ids), Some(p))?;
        self.run(vel.len(), &[StageKind::Kick], Some(vel), false)?;
        Ok(())
    }

    fn remove_com(&mut self, vel: &mut [Vec3]) -> Result<()> {
        if vel.is_empty() {
            return Ok(());
        }
        self.upload(vel, None, None)?;
        self.run(vel.len(), &[StageKind::Com], Some(vel), false)?;
        Ok(())
    }

    fn moments(&mut self, vel: &[Vec3]) -> Result<Moments> {
        if vel.is_empty() {
            return Ok(Moments::default());
        }
        self.upload(vel, None, None)?;
        let m = self.run(vel.len(), &[StageKind::Moments], None, true)?;
        m.ok_or_else(|| anyhow!("no moments read back"))
    }

    fn step(
        &mut self,
        vel: &mut [Vec3],
        ids: &[u32],
        kick: Option<&KickParams>,
        want_moments: bool,
    ) -> Result<Option<Moments>> {
        if kick.is_none() && !want_moments {
            return Ok(None);
        }
        if vel.is_empty() {
            return Ok(want_moments.then(Moments::default));
        }
        self.upload(vel, kick.map(|_| ids), kick)?;
        let n = vel.len();
        match kick {
            Some(_) => {
                let stages: &[StageKind] = if want_moments {
                    &[StageKind::Moments, StageKind::Kick, StageKind::Com]
                } else {
                    &[StageKind::Kick, StageKind::Com]
                };
                self.run(n, stages, Some(vel), want_moments)
            }
            None => self.run(n, &[StageKind::Moments], None, true),
        }
    }

    fn traffic(&self) -> Traffic {
        self.traffic
    }
}
