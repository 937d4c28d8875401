// Kick stage, twin of src/stages/kick.rs: v[i] += A xi(seed, step, ids[i]) for every slot i,
// with the Philox words of counter (id, step_lo, step_hi, 0). One workgroup of RW invocations
// per block of WG = 256 slots, each invocation on the slots lid, lid + RW, ... (RW is prepended
// by src/stages/pipelines.rs: 64 on hardware, 8 on software rasterisers; see moments.wgsl).

@group(0) @binding(1) var<storage, read_write> vel: array<real>;
@group(0) @binding(2) var<storage, read> ids: array<u32>;

const STREAM_KICK: u32 = 0u; // philox::Stream::Kick

@compute @workgroup_size(RW)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wg);
    let key = vec2<u32>(params.seed_lo, params.seed_hi);
    let a = params.amplitude;
    for (var j = lid; j < WG; j += RW) {
        let i = b * WG + j;
        if (i >= params.n) {
            return;
        }
        let w = philox4x32_10(vec4<u32>(ids[i], params.step_lo, params.step_hi, STREAM_KICK), key);
        var xi: vec3<real>;
        if (params.law == 0u) {
            xi = vec3<real>(centered_uniform(w.x), centered_uniform(w.y), centered_uniform(w.z));
        } else {
            xi = vec3<real>(gaussian_xi(w));
        }
        vel[3u * i] = vel[3u * i] + a * xi.x;
        vel[3u * i + 1u] = vel[3u * i + 1u] + a * xi.y;
        vel[3u * i + 2u] = vel[3u * i + 2u] + a * xi.z;
    }
}
