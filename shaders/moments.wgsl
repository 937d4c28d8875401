// Moments stage, twin of src/stages/moments.rs: sums of (v^2)^k, k = 1..5, that do not depend on
// the order of the slots. Three entry points dispatched in order; RW (a power of two <= 256) and
// fixed.wgsl are prepended by src/stages/pipelines.rs, with E_MIN, E_MAX and REAL_MAX of the
// precision. RW is 64 on hardware, 8 on software rasterisers, where a barrier costs a switch of
// every SIMD batch of the workgroup (8 = one AVX2 batch: 4x faster than 64 on llvmpipe).
// `block_max`: per block of WG = 256 slots the largest x = v^2 (-1 if some x is not finite).
// `scales`: one workgroup: M = the largest x; for each k, e_k with 2^(e_k - 1) <= M^k < 2^e_k
//   (M^k in the terms' own arithmetic), the first piece's scale 2^(50 - e_k) as two exact
//   factors, and a flag if M is not finite or some e_k leaves [E_MIN, E_MAX].
// `main`: per block, the fixed-point pieces (a, b) of every term at 2^(50 - e_k) and 2^50 (t in
//   units of 2^(e_k - 100)) summed in 64-bit integers by RW invocations (the slots lid,
//   lid + RW, ...), then a log2(RW)-level tree; the host adds the blocks in 128 bits.

@group(0) @binding(1) var<storage, read> vel: array<real>;
@group(0) @binding(2) var<storage, read_write> partials: array<u32>; // 20 per block
@group(0) @binding(3) var<storage, read_write> maxes: array<real>;   // 1 per block
@group(0) @binding(4) var<storage, read_write> mfactor: array<real>; // 2 per k
@group(0) @binding(5) var<storage, read_write> mexp: array<u32>;     // e_k (i32 bits), flags

const M_S2 = 1125899906842624.0; // 2^50

var<workgroup> acc: array<vec4<u32>, 5 * RW>;
var<workgroup> accm: array<real, RW>;

fn speed2(i: u32) -> real {
    let vx = vel[3u * i];
    let vy = vel[3u * i + 1u];
    let vz = vel[3u * i + 2u];
    return vx * vx + vy * vy + vz * vz;
}

// 2^e exactly, for 2^e a normal number of the precision (square-and-multiply of 2 or 1/2).
fn pow2(e: i32) -> real {
    var r = real(1.0);
    var b = select(real(2.0), real(0.5), e < 0);
    var n = u32(abs(e));
    for (var k = 0u; k < 11u; k++) {
        if ((n & 1u) == 1u) {
            r = r * b;
        }
        n = n >> 1u;
        if (n == 0u) {
            break;
        }
        b = b * b;
    }
    return r;
}

// max(p, q), or -1 (not finite) if either is -1.
fn max_or_flag(p: real, q: real) -> real {
    return select(max(p, q), real(-1.0), p < real(0.0) || q < real(0.0));
}

// The largest of the workgroup's accm[lid] into accm[0], a log2(RW)-level tree.
fn max_tree(lid: u32) {
    workgroupBarrier();
    for (var s = RW / 2u; s > 0u; s = s >> 1u) {
        if (lid < s) {
            accm[lid] = max_or_flag(accm[lid], accm[lid + s]);
        }
        workgroupBarrier();
    }
}

@compute @workgroup_size(RW)
fn block_max(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    // A spare workgroup of the 2-D grid (b past the last block) finds no slot and writes nothing.
    let b = block_index(wg);
    var m = real(0.0);
    var bad = false;
    for (var j = lid; j < WG; j += RW) {
        let i = b * WG + j;
        if (i < params.n) {
            let x = speed2(i);
            bad = bad || !(x <= real(REAL_MAX));
            m = max(m, x);
        }
    }
    accm[lid] = select(m, real(-1.0), bad);
    max_tree(lid);
    if (lid == 0u && b < n_blocks()) {
        maxes[b] = accm[0];
    }
}

@compute @workgroup_size(RW)
fn scales(@builtin(local_invocation_index) lid: u32) {
    var m = real(0.0);
    let nb = n_blocks();
    for (var b = lid; b < nb; b += RW) {
        m = max_or_flag(m, maxes[b]);
    }
    accm[lid] = m;
    max_tree(lid);
    if (lid == 0u) {
        let mm = accm[0];
        var flags = select(0u, 1u, mm < real(0.0)); // 1: not finite
        var p = mm;
        for (var k = 0; k < 5; k++) {
            if (k > 0) {
                p = p * mm;
            }
            var e = 0;
            if (mm > real(0.0)) {
                if (!(p >= pow2(E_MIN - 1) && p < pow2(E_MAX - 1) * real(2.0))) {
                    flags |= 2u; // outside the fixed-point range
                }
                // The least e in [E_MIN, E_MAX] with p < 2^e.
                var lo = E_MIN;
                var hi = E_MAX;
                while (lo < hi) {
                    let mid = lo + (hi - lo) / 2;
                    if (p < pow2(mid - 1) * real(2.0)) {
                        hi = mid;
                    } else {
                        lo = mid + 1;
                    }
                }
                e = lo;
            }
            let h = 50 - e;
            mfactor[2 * k] = pow2(h / 2);
            mfactor[2 * k + 1] = pow2(h - h / 2);
            mexp[k] = bitcast<u32>(e);
        }
        mexp[5] = flags | select(0u, 4u, mm == real(0.0)); // 4: all zero
    }
}

@compute @workgroup_size(RW)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wg);
    if (b >= n_blocks()) {
        return;
    }
    var s = array<vec4<u32>, 5>(FX_ZERO, FX_ZERO, FX_ZERO, FX_ZERO, FX_ZERO);
    var f1 = array<real, 5>();
    var f2 = array<real, 5>();
    for (var k = 0u; k < 5u; k++) {
        f1[k] = mfactor[2u * k];
        f2[k] = mfactor[2u * k + 1u];
    }
    let s2 = real(M_S2);
    for (var j = lid; j < WG; j += RW) {
        let i = b * WG + j;
        if (i < params.n) {
            let x = speed2(i);
            var t = x;
            for (var k = 0u; k < 5u; k++) {
                if (k > 0u) {
                    t = t * x;
                }
                s[k] = fx_add_pair(s[k], fx_split(t * f1[k], f2[k], s2));
            }
        }
    }
    for (var k = 0u; k < 5u; k++) {
        acc[5u * lid + k] = s[k];
    }
    workgroupBarrier();
    for (var h = RW / 2u; h > 0u; h = h >> 1u) {
        if (lid < h) {
            for (var k = 0u; k < 5u; k++) {
                acc[5u * lid + k] = fx_add_pair(acc[5u * lid + k], acc[5u * (lid + h) + k]);
            }
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        for (var w = 0u; w < 20u; w++) {
            partials[20u * b + w] = acc[w / 4u][w % 4u];
        }
    }
}
