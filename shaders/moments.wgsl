// Moments stage, twin of src/stages/moments.rs: one partial sum of (v^2)^k, k = 1..5, per block
// of WG = 256 slots, computed by RW invocations (each adds the slots lid, lid + RW, ... of the
// block in order, then a log2(RW)-level tree in workgroup memory); the host adds the partials in
// block order in f64. RW (a power of two <= 256) is prepended by src/stages/pipelines.rs: 64 on
// hardware, 8 on software rasterisers, where a barrier costs a switch of every SIMD batch of
// the workgroup (8 = one AVX2 batch: 4x faster than 64 on llvmpipe).

@group(0) @binding(1) var<storage, read> vel: array<real>;
@group(0) @binding(2) var<storage, read_write> partials: array<real>; // 5 per block

var<workgroup> acc1: array<real, RW>;
var<workgroup> acc2: array<real, RW>;
var<workgroup> acc3: array<real, RW>;
var<workgroup> acc4: array<real, RW>;
var<workgroup> acc5: array<real, RW>;

@compute @workgroup_size(RW)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wg);
    if (b >= n_blocks()) {
        return;
    }
    var s1 = real(0.0);
    var s2 = real(0.0);
    var s3 = real(0.0);
    var s4 = real(0.0);
    var s5 = real(0.0);
    for (var j = lid; j < WG; j += RW) {
        let i = b * WG + j;
        if (i < params.n) {
            let vx = vel[3u * i];
            let vy = vel[3u * i + 1u];
            let vz = vel[3u * i + 2u];
            let x = vx * vx + vy * vy + vz * vz;
            let x2 = x * x;
            let x3 = x2 * x;
            let x4 = x3 * x;
            s1 += x;
            s2 += x2;
            s3 += x3;
            s4 += x4;
            s5 += x4 * x;
        }
    }
    acc1[lid] = s1;
    acc2[lid] = s2;
    acc3[lid] = s3;
    acc4[lid] = s4;
    acc5[lid] = s5;
    workgroupBarrier();
    for (var s = RW / 2u; s > 0u; s = s >> 1u) {
        if (lid < s) {
            acc1[lid] += acc1[lid + s];
            acc2[lid] += acc2[lid + s];
            acc3[lid] += acc3[lid + s];
            acc4[lid] += acc4[lid + s];
            acc5[lid] += acc5[lid + s];
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        partials[5u * b] = acc1[0];
        partials[5u * b + 1u] = acc2[0];
        partials[5u * b + 2u] = acc3[0];
        partials[5u * b + 3u] = acc4[0];
        partials[5u * b + 4u] = acc5[0];
    }
}
