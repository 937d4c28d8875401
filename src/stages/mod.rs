//! The per-step stages of the thermostat: white-noise kick, centre-of-mass reset, moments.
//!
//! One interface, [`Stages`], two implementations that compute the same thing (HOOMD-blue style
//! twins): [`CpuStages`] (f64, rayon, deterministic) and [`gpu::GpuStages`] (wgpu compute
//! shaders, `shaders/<stage>.wgsl`, one per CPU module of the same name and loop shape).
//!
//! The reductions (the centre-of-mass velocity, the moments) are integer fixed-point sums
//! (`src/stages/fixed.rs`, [`com`], `src/stages/moments.rs`): the same bits whatever the
//! order of the slots, the engine that ordered them or the number of threads, so a run is
//! reproducible across engine changes and a checkpoint of one engine resumes in another. The
//! GPU computes the same integers.
//!
//! Velocities are `&mut [Vec3]` (f64, m = 1) with a parallel `ids: &[u32]`, each particle's
//! permanent label. The engine reorders the arrays between steps, so the noise is keyed by id:
//! particle `id` at step `s` gets the Philox words `philox::draw(seed, Stream::Kick, s, id)`
//! wherever it sits in the arrays, on either backend.
//!
//! Use from the engine: `let (mut st, why) = stages::create(Backend::Auto, n, None)?;` once
//! (log `why`), then at every kick boundary
//! `st.step(&mut vel, &ids, Some(&KickParams { seed, step, amplitude, noise }), sample_now)?`,
//! which returns the moments of the velocities *before* the kick when `sample_now`.
//! `stages::gpu_info()` is the text of `granular gpu-info`; `bench::stages::run` (feature
//! `cli`) feeds `granular bench stages`.
//!
//! An engine that wants the kick inside its own pass over the particles (its drift, say) calls
//! [`kick::kick_block_sum`] on each of its blocks (any split), [`com::ComSum::merge`]s the sums
//! (exact, any order), then [`com::finish`] for the mean and [`com::subtract`] (or subtracts it
//! in its next pass): the same bits as [`Stages::step`].

#![warn(missing_docs)]

#[cfg(feature = "gpu")]
pub(crate) mod adapter;
#[cfg(feature = "gpu")]
pub mod bench;
pub mod com;
pub(crate) mod fixed;
#[cfg(feature = "gpu")]
pub mod gpu;
#[cfg(feature = "gpu")]
mod gpu_buffers;
pub mod kick;
#[cfg(target_arch = "x86_64")]
pub(crate) mod kick_avx2;
pub(crate) mod moments;
pub(crate) mod normal;
#[cfg(feature = "gpu")]
mod pipelines;
#[cfg(target_arch = "x86_64")]
pub(crate) mod reduce_avx2;

use crate::geometry::Vec3;
pub use crate::noise::{KickParams, NoiseLaw, UNIFORM_SD};
use crate::observables::Moments;
use anyhow::Result;

/// Particles per GPU block (one workgroup, one partial sum): 256 keeps the partial sums
/// (N / 256 blocks) small next to the velocities. The sums are integers, so neither this nor
/// the CPU's blocks ([`com::BLOCK`]) change their bits.
pub const CHUNK: usize = 256;

/// Bytes moved between host and device (zero for the CPU backend).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Traffic {
    /// Bytes written host -> device (velocities, ids, parameters).
    pub uploaded: u64,
    /// Bytes read device -> host (velocities, partial sums).
    pub downloaded: u64,
}

/// The per-step stages. All methods keep the particle order of `vel` and `ids`.
pub trait Stages: Send {
    /// Short description of the implementation (backend, device, precision).
    fn describe(&self) -> String;

    /// Whether this implementation runs on a GPU adapter.
    fn is_gpu(&self) -> bool {
        false
    }

    /// Kick: `v[i][c] += p.amplitude * xi(p.seed, p.step, ids[i], c)`. `ids.len() == vel.len()`.
    fn kick(&mut self, vel: &mut [Vec3], ids: &[u32], p: &KickParams) -> Result<()>;

    /// Subtract the mean velocity from every particle (total momentum 0 up to rounding). The
    /// mean does not depend on the order of the slots ([`com`]); errors for a non-finite velocity.
    fn remove_com(&mut self, vel: &mut [Vec3]) -> Result<()>;

    /// Power sums of v^2 (see [`Moments`]), independent of the order of the slots
    /// (`src/stages/moments.rs`); errors for a non-finite velocity.
    fn moments(&mut self, vel: &[Vec3]) -> Result<Moments>;

    /// One fused thermostat step: moments of the incoming velocities (if `want_moments`), then,
    /// if `kick` is given, the kick followed by the COM reset (the reset belongs to the
    /// thermostat, so it is skipped without a kick; call [`Stages::remove_com`] for it alone).
    /// On the CPU the kick and the COM sum are one pass, the subtraction a second; on the GPU
    /// this is at most one upload and one download of the velocities.
    fn step(
        &mut self,
        vel: &mut [Vec3],
        ids: &[u32],
        kick: Option<&KickParams>,
        want_moments: bool,
    ) -> Result<Option<Moments>>;

    /// [`Stages::step`] with the COM subtraction left to the caller: returns the moments and
    /// the mean velocity still to subtract from every particle (the same bits as `step`
    /// subtracts; zero where the implementation subtracted it itself, as the GPU does within
    /// its one pass). The synchronised engine subtracts it as it first reads each velocity
    /// (its `advance_shifted`), which saves the CPU a pass over the
    /// velocities.
    fn step_folded(
        &mut self,
        vel: &mut [Vec3],
        ids: &[u32],
        kick: Option<&KickParams>,
        want_moments: bool,
    ) -> Result<(Option<Moments>, Vec3)> {
        Ok((self.step(vel, ids, kick, want_moments)?, [0.0; 3]))
    }

    /// Bytes moved so far.
    fn traffic(&self) -> Traffic {
        Traffic::default()
    }
}

/// Which implementation to use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The f64 rayon reference, always available.
    Cpu,
    /// wgpu compute shaders; an error if no adapter can run them. f64 where the adapter has
    /// SHADER_F64, else f32.
    Gpu,
    /// The GPU stages in f32 even where the adapter has SHADER_F64 (to measure the f32 path).
    #[serde(rename = "gpu-f32")]
    GpuF32,
    /// The GPU only on a hardware adapter where one measured fused step is faster than the CPU
    /// at this N; otherwise the CPU. Default because it is never slower than the CPU by more
    /// than the one-off measurement.
    #[default]
    Auto,
}

/// The reference CPU stages: f64, rayon-parallel over blocks, vectorised Philox, integer
/// reductions (bit-identical results for any thread count and slot order).
pub struct CpuStages {
    pool: Option<rayon::ThreadPool>,
}

impl CpuStages {
    /// CPU stages on the global rayon pool (`threads = None`) or on a private pool of `threads`
    /// threads (for benchmarks and for sharing the machine with the event loop).
    pub fn new(threads: Option<usize>) -> Result<Self> {
        let pool = match threads {
            None => None,
            Some(t) => Some(rayon::ThreadPoolBuilder::new().num_threads(t).build()?),
        };
        Ok(Self { pool })
    }

    fn run<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }
}

impl Stages for CpuStages {
    fn describe(&self) -> String {
        let t = self
            .pool
            .as_ref()
            .map_or(rayon::current_num_threads(), |p| p.current_num_threads());
        format!("cpu (f64, {t} threads)")
    }

    fn kick(&mut self, vel: &mut [Vec3], ids: &[u32], p: &KickParams) -> Result<()> {
        anyhow::ensure!(
            ids.len() == vel.len(),
            "ids and velocities differ in length"
        );
        self.run(|| kick::kick(vel, ids, p));
        Ok(())
    }

    fn remove_com(&mut self, vel: &mut [Vec3]) -> Result<()> {
        self.run(|| com::remove_com(vel))
    }

    fn moments(&mut self, vel: &[Vec3]) -> Result<Moments> {
        self.run(|| moments::moments(vel))
    }

    fn step(
        &mut self,
        vel: &mut [Vec3],
        ids: &[u32],
        kick: Option<&KickParams>,
        want_moments: bool,
    ) -> Result<Option<Moments>> {
        let (m, mean) = self.step_folded(vel, ids, kick, want_moments)?;
        if mean != [0.0; 3] {
            self.run(|| com::subtract(vel, mean));
        }
        Ok(m)
    }

    fn step_folded(
        &mut self,
        vel: &mut [Vec3],
        ids: &[u32],
        kick: Option<&KickParams>,
        want_moments: bool,
    ) -> Result<(Option<Moments>, Vec3)> {
        let m = if want_moments {
            Some(self.moments(vel)?)
        } else {
            None
        };
        let mut mean = [0.0; 3];
        if let Some(p) = kick {
            anyhow::ensure!(
                ids.len() == vel.len(),
                "ids and velocities differ in length"
            );
            mean = self.run(|| -> Result<Vec3> {
                let s = kick::kick_sum(vel, ids, p);
                com::finish(&s, vel)
            })?;
        }
        Ok((m, mean))
    }
}

/// Build the stages for `backend` and `n` particles (the size Auto measures at; buffers grow
/// later if N grows). `threads`: CPU pool size (`None`: the global rayon pool).
/// Returns the implementation and a sentence saying what was chosen and why.
pub fn create(
    backend: Backend,
    n: usize,
    threads: Option<usize>,
) -> Result<(Box<dyn Stages>, String)> {
    match backend {
        Backend::Cpu => {
            let s = CpuStages::new(threads)?;
            let why = format!("{}: requested with --backend cpu", s.describe());
            Ok((Box::new(s), why))
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Gpu | Backend::GpuF32 => anyhow::bail!(
            "execution.backend = {backend:?}: this build has no GPU stages (built without the \
             `gpu` feature); choose --backend cpu, or build with the default features"
        ),
        #[cfg(feature = "gpu")]
        Backend::Gpu | Backend::GpuF32 => {
            let force_f32 = backend == Backend::GpuF32;
            let g = gpu::GpuStages::new(gpu::GpuOptions {
                force_f32,
                ..Default::default()
            })?;
            let name = if force_f32 { "gpu-f32" } else { "gpu" };
            let why = format!("{}: requested with --backend {name}", g.describe());
            Ok((Box::new(g), why))
        }
        Backend::Auto => auto(n, threads),
    }
}

#[cfg(not(feature = "gpu"))]
fn auto(_n: usize, threads: Option<usize>) -> Result<(Box<dyn Stages>, String)> {
    let cpu = CpuStages::new(threads)?;
    let why = format!("{}: auto, built without the `gpu` feature", cpu.describe());
    Ok((Box::new(cpu), why))
}

#[cfg(feature = "gpu")]
fn auto(n: usize, threads: Option<usize>) -> Result<(Box<dyn Stages>, String)> {
    let mut cpu = CpuStages::new(threads)?;
    let opts = gpu::GpuOptions {
        hardware_only: true,
        ..Default::default()
    };
    let mut g = match gpu::GpuStages::new(opts) {
        Ok(g) => g,
        Err(_) => {
            // One short line: the adapters, and why each is unusable, are `granular gpu-info`'s.
            let why = format!(
                "{}: auto, no hardware GPU adapter (`granular gpu-info` lists the adapters)",
                cpu.describe()
            );
            return Ok((Box::new(cpu), why));
        }
    };
    let t_cpu = bench::time_fused_step(&mut cpu, n, 3)?;
    let t_gpu = bench::time_fused_step(&mut g, n, 3)?;
    if t_gpu < t_cpu {
        let why = format!(
            "{}: auto, fused step at N = {n} measured {:.3} ms on the GPU against {:.3} ms on the CPU",
            g.describe(),
            t_gpu * 1e3,
            t_cpu * 1e3
        );
        Ok((Box::new(g), why))
    } else {
        let why = format!(
            "{}: auto, fused step at N = {n} measured {:.3} ms on the CPU against {:.3} ms on {}",
            cpu.describe(),
            t_cpu * 1e3,
            t_gpu * 1e3,
            g.describe()
        );
        Ok((Box::new(cpu), why))
    }
}

#[cfg(feature = "gpu")]
pub use gpu::gpu_info;

/// The text of `granular gpu-info` in a build without the `gpu` feature.
#[cfg(not(feature = "gpu"))]
pub fn gpu_info() -> String {
    "stages: this build has no GPU stages (built without the `gpu` feature)".into()
}

#[cfg(test)]
mod test_util;

#[cfg(test)]
#[path = "step_tests.rs"]
mod tests;
