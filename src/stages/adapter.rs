//! Finding a wgpu adapter for the stages, headless (no surface), and describing all adapters.

use anyhow::{Result, anyhow};

/// Backends searched for the stages: Vulkan, Metal, DX12 (and the browser's WebGPU). GL is left
/// out: it has no f64 and its compute support varies.
pub const STAGE_BACKENDS: wgpu::Backends = wgpu::Backends::PRIMARY;

/// A new headless wgpu instance over `backends`.
pub fn instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    wgpu::Instance::new(desc)
}

/// True for software rasterisers (llvmpipe/lavapipe, SwiftShader, WARP) and CPU-type adapters.
pub fn is_software(info: &wgpu::AdapterInfo) -> bool {
    let name = info.name.to_lowercase();
    info.device_type == wgpu::DeviceType::Cpu
        || ["llvmpipe", "lavapipe", "swiftshader", "warp", "software"]
            .iter()
            .any(|s| name.contains(s))
}

/// Preference rank of an adapter for the stages (lower is better): discrete, integrated,
/// virtual, other, software; f64 support breaks ties.
fn rank(a: &wgpu::Adapter) -> (u8, u8) {
    let info = a.get_info();
    let kind = if is_software(&info) {
        4
    } else {
        match info.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            _ => 3,
        }
    };
    let f64 = u8::from(!a.features().contains(wgpu::Features::SHADER_F64));
    (kind, f64)
}

/// One line per adapter property; used by [`gpu_info`] and in error messages.
pub fn describe_adapter(a: &wgpu::Adapter) -> String {
    let i = a.get_info();
    let l = a.limits();
    format!(
        "{} ({:?}, {:?}{}), driver {} {}; SHADER_F64 {}; max buffer {} MiB, max storage binding {} MiB, \
         max workgroup size {} (x), {} invocations, {} workgroups per dimension",
        i.name,
        i.backend,
        i.device_type,
        if is_software(&i) { ", software" } else { "" },
        i.driver,
        i.driver_info,
        if a.features().contains(wgpu::Features::SHADER_F64) {
            "yes"
        } else {
            "no"
        },
        l.max_buffer_size >> 20,
        l.max_storage_buffer_binding_size >> 20,
        l.max_compute_workgroup_size_x,
        l.max_compute_invocations_per_workgroup,
        l.max_compute_workgroups_per_dimension,
    )
}

/// Every adapter wgpu can see on every backend, one line each, and which one the stages would
/// use. For `granular gpu-info`.
pub fn gpu_info() -> String {
    let inst = instance(wgpu::Backends::all());
    let adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
    let mut out = String::new();
    if adapters.is_empty() {
        out.push_str("no wgpu adapters found on any backend\n");
    }
    for (k, a) in adapters.iter().enumerate() {
        out.push_str(&format!("adapter {k}: {}\n", describe_adapter(a)));
    }
    match select(false) {
        Ok(a) => out.push_str(&format!(
            "stages would use: {} (Backend::Gpu); Backend::Auto {}\n",
            a.get_info().name,
            if is_software(&a.get_info()) {
                "would use the CPU (software adapter)"
            } else {
                "would time it against the CPU"
            }
        )),
        Err(e) => out.push_str(&format!("stages: {e:#}\n")),
    }
    out
}

/// The best adapter for the stages on [`STAGE_BACKENDS`]: discrete, integrated, virtual, other,
/// software, in that order, f64 support breaking ties; `hardware_only` skips software adapters.
/// The error names what was found and how to fix it.
pub fn select(hardware_only: bool) -> Result<wgpu::Adapter> {
    let inst = instance(STAGE_BACKENDS);
    let mut adapters = pollster::block_on(inst.enumerate_adapters(STAGE_BACKENDS));
    let found: Vec<String> = adapters.iter().map(describe_adapter).collect();
    if hardware_only {
        adapters.retain(|a| !is_software(&a.get_info()));
    }
    adapters.sort_by_key(rank);
    adapters.into_iter().next().ok_or_else(|| {
        let seen = if found.is_empty() {
            "none".to_string()
        } else {
            found.join("; ")
        };
        anyhow!(
            "no {}wgpu adapter (Vulkan/Metal/DX12) can run the stages; adapters seen: {seen}. \
             Fix: install a Vulkan driver (on Debian/Ubuntu without a GPU: \
             `apt-get install -y mesa-vulkan-drivers libvulkan1` for lavapipe; with an NVIDIA GPU: \
             the NVIDIA driver with its Vulkan ICD), or choose --backend cpu",
            if hardware_only { "hardware " } else { "" }
        )
    })
}
