// Fixed-point pieces of the order-independent reductions, twin of src/stages/fixed.rs.
// A real term y at scales s1 = 2^m, s2 = 2^n becomes a = round(y s1), b = round((y s1 - a) s2)
// (to nearest, ties to even, as the CPU's: fx_round, not WGSL's round, which lavapipe's f64
// path returns unrounded); every other step is exact, so f64 and f32 devices give the CPU's
// integers. Integers are two's complement in u32 words, low word
// first: 64 bits as vec2<u32>, 128 bits as vec4<u32>; additions carry by comparison, so sums
// of any order give the same words, with no atomics.

const FX_2_32 = 4294967296.0;
const FX_ZERO = vec4<u32>(0u, 0u, 0u, 0u);
const FX_2_M32 = 1.0 / 4294967296.0; // 2^-32, exact

fn fx_add64(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let lo = a.x + b.x;
    return vec2<u32>(lo, a.y + b.y + select(0u, 1u, lo < a.x));
}

fn fx_neg64(a: vec2<u32>) -> vec2<u32> {
    return fx_add64(~a, vec2<u32>(1u, 0u));
}

// An integral real y, |y| < 2^53 (f64) or any integral f32 below 2^64, as a 64-bit integer:
// |y| = hi 2^32 + lo with hi = floor(|y| 2^-32) and lo = |y| - hi 2^32, both exact.
fn fx_int64(y: real) -> vec2<u32> {
    let m = abs(y);
    let hi = floor(m * real(FX_2_M32));
    let lo = m - hi * real(FX_2_32);
    let w = vec2<u32>(u32(lo), u32(hi));
    if (y < real(0.0)) {
        return fx_neg64(w);
    }
    return w;
}

// The pieces (a, b) of y, as two 64-bit integers (a in .xy, b in .zw).
fn fx_split(y: real, s1: real, s2: real) -> vec4<u32> {
    let hi = y * s1;
    let a = fx_round(hi);
    let b = fx_round((hi - a) * s2);
    return vec4<u32>(fx_int64(a), fx_int64(b));
}

// y rounded to the nearest integer, ties to even, from floor alone: y - floor(y) is exact for
// any real, so is the comparison with 1/2. (WGSL's round does this too, but lavapipe's f64
// round returns y unchanged, which tests/gpu_order.rs caught.)
fn fx_round(y: real) -> real {
    let f = floor(y);
    let d = y - f;
    let half = real(0.5);
    let odd = f - real(2.0) * floor(f * half) != real(0.0);
    return select(f, f + real(1.0), d > half || (d == half && odd));
}

// Add two pairs of 64-bit integers (.xy and .zw).
fn fx_add_pair(p: vec4<u32>, q: vec4<u32>) -> vec4<u32> {
    return vec4<u32>(fx_add64(p.xy, q.xy), fx_add64(p.zw, q.zw));
}

fn fx_add128(a: vec4<u32>, b: vec4<u32>) -> vec4<u32> {
    let x = a.x + b.x;
    let cx = select(0u, 1u, x < a.x);
    let y0 = a.y + b.y;
    let y = y0 + cx;
    let cy = select(0u, 1u, y0 < a.y) + select(0u, 1u, y < y0);
    let z0 = a.z + b.z;
    let z = z0 + cy;
    let cz = select(0u, 1u, z0 < a.z) + select(0u, 1u, z < z0);
    return vec4<u32>(x, y, z, a.w + b.w + cz);
}

// A 64-bit integer sign-extended to 128 bits.
fn fx_sext128(a: vec2<u32>) -> vec4<u32> {
    let s = select(0u, 0xffffffffu, (a.y >> 31u) == 1u);
    return vec4<u32>(a.x, a.y, s, s);
}

// (a << n) + b for 64-bit a, b sign-extended to 128 bits, 32 < n < 64: the pieces' value.
fn fx_combine(a: vec2<u32>, b: vec2<u32>, n: u32) -> vec4<u32> {
    let w = fx_sext128(a);
    let m = n - 32u; // a << 32 moves one word up, then << m
    let s = vec4<u32>(0u, w.x << m, (w.y << m) | (w.x >> (32u - m)), (w.z << m) | (w.y >> (32u - m)));
    return fx_add128(s, fx_sext128(b));
}

// The real nearest a 128-bit integer, up to three roundings (one per word below the top).
fn fx_real128(a: vec4<u32>) -> real {
    let neg = (a.w >> 31u) == 1u;
    var m = a;
    if (neg) {
        m = fx_add128(~a, vec4<u32>(1u, 0u, 0u, 0u));
    }
    let c = real(FX_2_32);
    let r = ((real(m.w) * c + real(m.z)) * c + real(m.y)) * c + real(m.x);
    return select(r, -r, neg);
}
