// Centre-of-mass reset, twin of src/stages/com.rs, three entry points dispatched in order:
// `partial` (one sum of v per block of WG = 256 slots, by RW invocations each adding the slots
// lid, lid + RW, ... in order, then a tree), `finalize` (one workgroup adds the partials, each
// invocation the blocks lid, lid + RW, ..., then a tree, and divides by N), `subtract`
// (v -= mean, RW invocations per block, each on the slots lid, lid + RW, ...). RW is prepended
// by src/stages/pipelines.rs (see moments.wgsl).

@group(0) @binding(1) var<storage, read_write> vel: array<real>;
@group(0) @binding(2) var<storage, read_write> partials: array<real>; // 3 per block
@group(0) @binding(3) var<storage, read_write> mean: array<real>;     // 3 (+1 pad)

var<workgroup> acc: array<vec3<real>, RW>;

fn tree_sum(lid: u32) {
    workgroupBarrier();
    for (var s = RW / 2u; s > 0u; s = s >> 1u) {
        if (lid < s) {
            acc[lid] = acc[lid] + acc[lid + s];
        }
        workgroupBarrier();
    }
}

@compute @workgroup_size(RW)
fn partial(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wg);
    if (b >= n_blocks()) {
        return;
    }
    var s = vec3<real>(real(0.0), real(0.0), real(0.0));
    for (var j = lid; j < WG; j += RW) {
        let i = b * WG + j;
        if (i < params.n) {
            s = s + vec3<real>(vel[3u * i], vel[3u * i + 1u], vel[3u * i + 2u]);
        }
    }
    acc[lid] = s;
    tree_sum(lid);
    if (lid == 0u) {
        partials[3u * b] = acc[0].x;
        partials[3u * b + 1u] = acc[0].y;
        partials[3u * b + 2u] = acc[0].z;
    }
}

@compute @workgroup_size(RW)
fn finalize(@builtin(local_invocation_index) lid: u32) {
    var s = vec3<real>(real(0.0), real(0.0), real(0.0));
    let nb = n_blocks();
    for (var b = lid; b < nb; b += RW) {
        s = s + vec3<real>(partials[3u * b], partials[3u * b + 1u], partials[3u * b + 2u]);
    }
    acc[lid] = s;
    tree_sum(lid);
    if (lid == 0u) {
        let n = real(params.n);
        mean[0] = acc[0].x / n;
        mean[1] = acc[0].y / n;
        mean[2] = acc[0].z / n;
    }
}

@compute @workgroup_size(RW)
fn subtract(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wg);
    let m = vec3<real>(mean[0], mean[1], mean[2]);
    for (var j = lid; j < WG; j += RW) {
        let i = b * WG + j;
        if (i < params.n) {
            vel[3u * i] = vel[3u * i] - m.x;
            vel[3u * i + 1u] = vel[3u * i + 1u] - m.y;
            vel[3u * i + 2u] = vel[3u * i + 2u] - m.z;
        }
    }
}
