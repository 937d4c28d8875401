//! Shader modules, bind-group layouts and pipelines of the GPU stages (built once per device),
//! and the Philox known-answer kernel. Each stage shader is `alias real = f64|f32;` (with the
//! precision's exponent range) followed by `shaders/params.wgsl` and the stage's own file (the
//! kick also gets `shaders/philox.wgsl`, the reductions `shaders/fixed.wgsl`).

use super::gpu::Precision;
use anyhow::{Result, bail};

const PARAMS_WGSL: &str = include_str!("../../shaders/params.wgsl");
const PHILOX_WGSL: &str = include_str!("../../shaders/philox.wgsl");
const KICK_WGSL: &str = include_str!("../../shaders/kick.wgsl");
const COM_WGSL: &str = include_str!("../../shaders/com.wgsl");
const FIXED_WGSL: &str = include_str!("../../shaders/fixed.wgsl");
const MOMENTS_WGSL: &str = include_str!("../../shaders/moments.wgsl");
const PHILOX_KAT_WGSL: &str = include_str!("../../shaders/philox_kat.wgsl");

/// The compiled stage pipelines and their bind-group layouts.
pub(crate) struct Pipelines {
    pub(crate) kick: wgpu::ComputePipeline,
    pub(crate) moments_max: wgpu::ComputePipeline,
    pub(crate) moments_scales: wgpu::ComputePipeline,
    pub(crate) moments: wgpu::ComputePipeline,
    pub(crate) com_partial: wgpu::ComputePipeline,
    pub(crate) com_finalize: wgpu::ComputePipeline,
    pub(crate) com_subtract: wgpu::ComputePipeline,
    pub(crate) layout_kick: wgpu::BindGroupLayout,
    pub(crate) layout_moments: wgpu::BindGroupLayout,
    pub(crate) layout_com: wgpu::BindGroupLayout,
}

pub(crate) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

pub(crate) fn uniform_entry() -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// Storage-buffer bindings (after the uniform at 0) of each shader: (binding, read-only).
pub(crate) const KICK_BINDINGS: &[(u32, bool)] = &[(1, false), (2, true)];
pub(crate) const MOMENTS_BINDINGS: &[(u32, bool)] =
    &[(1, true), (2, false), (3, false), (4, false), (5, false)];
pub(crate) const COM_BINDINGS: &[(u32, bool)] = &[(1, false), (2, false), (3, false), (4, false)];

pub(crate) fn shader(
    device: &wgpu::Device,
    label: &str,
    precision: Precision,
    parts: &[&str],
) -> wgpu::ShaderModule {
    // The precision, and its range for the moments' exponents (shaders/moments.wgsl).
    let alias = match precision {
        Precision::F64 => {
            "alias real = f64;\nconst E_MIN: i32 = -973;\nconst E_MAX: i32 = 1024;\n\
             const REAL_MAX = 1.7976931348623157e308;\n"
        }
        Precision::F32 => {
            "alias real = f32;\nconst E_MIN: i32 = -125;\nconst E_MAX: i32 = 128;\n\
             const REAL_MAX = 3.4028234663852886e38;\n"
        }
    };
    let src: String = std::iter::once(alias)
        .chain(parts.iter().copied())
        .collect::<Vec<_>>()
        .join("\n");
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    })
}

pub(crate) fn layout(device: &wgpu::Device, storage: &[(u32, bool)]) -> wgpu::BindGroupLayout {
    let mut entries = vec![uniform_entry()];
    entries.extend(storage.iter().map(|&(b, ro)| storage_entry(b, ro)));
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &entries,
    })
}

pub(crate) fn pipeline(
    device: &wgpu::Device,
    bgl: &wgpu::BindGroupLayout,
    module: &wgpu::ShaderModule,
    entry: &str,
) -> wgpu::ComputePipeline {
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: None,
        bind_group_layouts: &[Some(bgl)],
        immediate_size: 0,
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: Some(&pl),
        module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    })
}

/// Compile every stage pipeline for `precision`, with `rw` invocations per workgroup (per block
/// of 256 slots; a power of two in 1..=256).
pub(crate) fn build_pipelines(
    device: &wgpu::Device,
    precision: Precision,
    rw: u32,
) -> Result<Pipelines> {
    assert!(rw.is_power_of_two() && rw <= 256, "reduction width {rw}");
    let rw_line = format!("const RW: u32 = {rw}u;\n");
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let kick_m = shader(
        device,
        "kick",
        precision,
        &[&rw_line, PARAMS_WGSL, PHILOX_WGSL, KICK_WGSL],
    );
    let mom_m = shader(
        device,
        "moments",
        precision,
        &[&rw_line, PARAMS_WGSL, FIXED_WGSL, MOMENTS_WGSL],
    );
    let com_m = shader(
        device,
        "com",
        precision,
        &[&rw_line, PARAMS_WGSL, FIXED_WGSL, COM_WGSL],
    );
    let layout_kick = layout(device, KICK_BINDINGS);
    let layout_moments = layout(device, MOMENTS_BINDINGS);
    let layout_com = layout(device, COM_BINDINGS);
    let p = Pipelines {
        kick: pipeline(device, &layout_kick, &kick_m, "main"),
        moments_max: pipeline(device, &layout_moments, &mom_m, "block_max"),
        moments_scales: pipeline(device, &layout_moments, &mom_m, "scales"),
        moments: pipeline(device, &layout_moments, &mom_m, "main"),
        com_partial: pipeline(device, &layout_com, &com_m, "partial"),
        com_finalize: pipeline(device, &layout_com, &com_m, "finalize"),
        com_subtract: pipeline(device, &layout_com, &com_m, "subtract"),
        layout_kick,
        layout_moments,
        layout_com,
    };
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!("{e}");
    }
    Ok(p)
}

pub(crate) fn philox_kat(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    cases: &[([u32; 4], [u32; 2])],
) -> Result<Vec<[u32; 4]>> {
    use wgpu::util::DeviceExt;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = shader(
        device,
        "philox_kat",
        Precision::F32,
        &[PHILOX_WGSL, PHILOX_KAT_WGSL],
    );
    let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &[storage_entry(0, true), storage_entry(1, false)],
    });
    let pipe = pipeline(device, &bgl, &module, "main");
    let input: Vec<u32> = cases
        .iter()
        .flat_map(|(c, k)| c.iter().chain(k).copied())
        .collect();
    use wgpu::BufferUsages as U;
    let inb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&input),
        usage: U::STORAGE,
    });
    let size = 16 * cases.len() as u64;
    let out = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: U::STORAGE | U::COPY_SRC,
        mapped_at_creation: false,
    });
    let rb = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: U::MAP_READ | U::COPY_DST,
        mapped_at_creation: false,
    });
    let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &bgl,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: inb.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipe);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((cases.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&out, 0, &rb, 0, size);
    queue.submit([enc.finish()]);
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!("philox test kernel: {e}");
    }
    let (tx, rx) = std::sync::mpsc::channel();
    rb.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device.poll(wgpu::PollType::wait_indefinitely())?;
    rx.recv()??;
    let view = rb.slice(..).get_mapped_range()?;
    let words: Vec<u32> = view
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    Ok(words
        .chunks_exact(4)
        .map(|w| [w[0], w[1], w[2], w[3]])
        .collect())
}
