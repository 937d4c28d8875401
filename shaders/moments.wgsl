// Moments stage, twin of src/stages/moments.rs: one partial sum of (v^2)^k, k = 1..5, per block
// of WG slots (tree reduction in workgroup memory); the host adds the partials in block order in
// f64.

@group(0) @binding(1) var<storage, read> vel: array<real>;
@group(0) @binding(2) var<storage, read_write> partials: array<real>; // 5 per block

var<workgroup> acc: array<array<real, 5>, WG>;

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wg);
    if (b >= n_blocks()) {
        return;
    }
    let i = b * WG + lid;
    var p: array<real, 5>;
    if (i < params.n) {
        let vx = vel[3u * i];
        let vy = vel[3u * i + 1u];
        let vz = vel[3u * i + 2u];
        let x = vx * vx + vy * vy + vz * vz;
        var q = x;
        for (var k = 0u; k < 5u; k++) {
            p[k] = q;
            q = q * x;
        }
    }
    acc[lid] = p;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s >> 1u) {
        if (lid < s) {
            for (var k = 0u; k < 5u; k++) {
                acc[lid][k] = acc[lid][k] + acc[lid + s][k];
            }
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        for (var k = 0u; k < 5u; k++) {
            partials[5u * b + k] = acc[0][k];
        }
    }
}
