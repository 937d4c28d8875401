// Centre-of-mass reset, twin of src/stages/com.rs, with a sum that does not depend on the order
// of the slots; three entry points dispatched in order. RW is prepended by
// src/stages/pipelines.rs (see moments.wgsl), and so is fixed.wgsl.
// `partial`: per block of WG = 256 slots, RW invocations each add the fixed-point pieces (a, b)
//   of the slots lid, lid + RW, ... (fx_split at 2^32 and 2^48: v in units of 2^-80) into
//   64-bit integers, then a tree of their a 2^48 + b in 128 bits; the range flags are OR-ed.
// `finalize`: one workgroup adds the blocks' totals in 128 bits (each invocation the blocks
//   lid, lid + RW, ..., then the same tree), writes the totals and flags to `com_out` and the
//   mean real(T) 2^-80 / N (0 when a flag says the fixed point does not hold).
// `subtract`: v -= mean, RW invocations per block, each on the slots lid, lid + RW, ...

@group(0) @binding(1) var<storage, read_write> vel: array<real>;
@group(0) @binding(2) var<storage, read_write> partials: array<u32>; // 12 words, flags, pad
@group(0) @binding(3) var<storage, read_write> mean: array<real>;     // 3 (+1 pad)
@group(0) @binding(4) var<storage, read_write> com_out: array<u32>;   // 12 words, flags, pad

const COM_FAST = 65536.0;               // 2^16: every |v_c| must be below
const COM_FINE = 1.0 / 268435456.0;     // 2^-28: the largest |v_c| must reach it
const COM_S2 = 281474976710656.0;       // 2^48
const COM_UNIT = 1.0 / 1208925819614629174706176.0; // 2^-80
const FLAG_OUT = 1u;     // some |v_c| >= 2^16, or not a number
const FLAG_FINE = 2u;    // some |v_c| >= 2^-28
const FLAG_NONZERO = 4u; // some v_c != 0

var<workgroup> acc: array<vec4<u32>, 3 * RW>;
var<workgroup> acc_flags: array<u32, RW>;

fn com_flags(v: real) -> u32 {
    let a = abs(v);
    return select(0u, FLAG_OUT, !(a < real(COM_FAST)))
        | select(0u, FLAG_FINE, a >= real(COM_FINE))
        | select(0u, FLAG_NONZERO, v != real(0.0));
}

// Whether the flags say the fast scale holds (twin of ComSum::in_range at shift 0).
fn com_in_range(f: u32) -> bool {
    return (f & FLAG_OUT) == 0u && ((f & FLAG_NONZERO) == 0u || (f & FLAG_FINE) != 0u);
}

// Add the workgroup's 128-bit totals and flags (invocation lid's in acc[3 lid + c] and
// acc_flags[lid]) into those of invocation 0, a log2(RW)-level tree.
fn com_tree(lid: u32) {
    workgroupBarrier();
    for (var s = RW / 2u; s > 0u; s = s >> 1u) {
        if (lid < s) {
            for (var c = 0u; c < 3u; c++) {
                acc[3u * lid + c] = fx_add128(acc[3u * lid + c], acc[3u * (lid + s) + c]);
            }
            acc_flags[lid] |= acc_flags[lid + s];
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
    var p = array<vec4<u32>, 3>(FX_ZERO, FX_ZERO, FX_ZERO);
    var f = 0u;
    let s2 = real(COM_S2);
    for (var j = lid; j < WG; j += RW) {
        let i = b * WG + j;
        if (i < params.n) {
            for (var c = 0u; c < 3u; c++) {
                let v = vel[3u * i + c];
                f |= com_flags(v);
                p[c] = fx_add_pair(p[c], fx_split(v, real(FX_2_32), s2));
            }
        }
    }
    // Each invocation's pieces (at most 2^53 and 2^52) as a 2^48 + b in 128 bits, then the tree.
    for (var c = 0u; c < 3u; c++) {
        acc[3u * lid + c] = fx_combine(p[c].xy, p[c].zw, 48u);
    }
    acc_flags[lid] = f;
    com_tree(lid);
    if (lid == 0u) {
        for (var w = 0u; w < 12u; w++) {
            partials[16u * b + w] = acc[w / 4u][w % 4u];
        }
        partials[16u * b + 12u] = acc_flags[0];
    }
}

@compute @workgroup_size(RW)
fn finalize(@builtin(local_invocation_index) lid: u32) {
    var t = array<vec4<u32>, 3>(FX_ZERO, FX_ZERO, FX_ZERO);
    var f = 0u;
    for (var b = lid; b < n_blocks(); b += RW) {
        for (var c = 0u; c < 3u; c++) {
            let o = 16u * b + 4u * c;
            let q = vec4<u32>(partials[o], partials[o + 1u], partials[o + 2u], partials[o + 3u]);
            t[c] = fx_add128(t[c], q);
        }
        f |= partials[16u * b + 12u];
    }
    for (var c = 0u; c < 3u; c++) {
        acc[3u * lid + c] = t[c];
    }
    acc_flags[lid] = f;
    com_tree(lid);
    if (lid == 0u) {
        let flags = acc_flags[0];
        let ok = com_in_range(flags);
        for (var w = 0u; w < 12u; w++) {
            com_out[w] = acc[w / 4u][w % 4u];
        }
        com_out[12] = flags;
        for (var c = 0u; c < 3u; c++) {
            mean[c] = select(real(0.0), fx_real128(acc[c]) * real(COM_UNIT) / real(params.n), ok);
        }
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
