// Parameters shared by every stage shader (prepended by src/stages/gpu.rs, after the line
// `alias real = f64;` or `alias real = f32;` that selects the precision of velocities and sums).
// Byte layout written by gpu.rs: eight u32 (32 bytes) then `amplitude` at offset 32.

struct Params {
    n: u32,          // number of particles
    groups_x: u32,   // workgroups along x of the 2-D dispatch grid
    seed_lo: u32,    // Philox key word 0
    seed_hi: u32,    // Philox key word 1
    step_lo: u32,    // kick counter, low word
    step_hi: u32,    // kick counter, high word
    law: u32,        // 0 uniform xi, 1 Gaussian xi
    pad: u32,
    amplitude: real, // A = sqrt(r dt)
}

const WG: u32 = 256u; // slots (particles) per block = per workgroup (stages::CHUNK)

@group(0) @binding(0) var<uniform> params: Params;

// Linear block index of a workgroup in the 2-D grid (more than 65535 blocks need a second row).
fn block_index(wg: vec3<u32>) -> u32 {
    return wg.x + wg.y * params.groups_x;
}

fn n_blocks() -> u32 {
    return (params.n + WG - 1u) / WG;
}
