// Philox4x32-10 (Salmon et al., SC11), WGSL twin of src/philox.rs, bit for bit.
// WGSL has no 64-bit integers: the 32x32 -> 64 product is assembled from 16-bit halves.

const PHILOX_M0: u32 = 0xD2511F53u;
const PHILOX_M1: u32 = 0xCD9E8D57u;
const PHILOX_W0: u32 = 0x9E3779B9u;
const PHILOX_W1: u32 = 0xBB67AE85u;

// Full product a * b as (hi, lo).
fn mul_hi_lo(a: u32, b: u32) -> vec2<u32> {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    // Middle column: at most 3 * (2^16 - 1) < 2^18, no overflow.
    let mid = (p00 >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    let lo = (mid << 16u) | (p00 & 0xffffu);
    let hi = p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
    return vec2<u32>(hi, lo);
}

fn philox_round(c: vec4<u32>, k: vec2<u32>) -> vec4<u32> {
    let p0 = mul_hi_lo(PHILOX_M0, c.x);
    let p1 = mul_hi_lo(PHILOX_M1, c.z);
    return vec4<u32>(p1.x ^ c.y ^ k.x, p1.y, p0.x ^ c.w ^ k.y, p0.y);
}

fn philox4x32_10(counter: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = counter;
    var k = key;
    for (var r = 0u; r < 9u; r++) {
        c = philox_round(c, k);
        k = k + vec2<u32>(PHILOX_W0, PHILOX_W1);
    }
    return philox_round(c, k);
}

const TWO_M32 = 1.0 / 4294967296.0; // 2^-32, exact

// (u - 2^31) / 2^32 in [-1/2, 1/2): exact in f64; one rounding (the int conversion) in f32.
fn centered_uniform(u: u32) -> real {
    return real(bitcast<i32>(u ^ 0x80000000u)) * real(TWO_M32);
}

fn centered_uniform_f32(u: u32) -> f32 {
    return f32(bitcast<i32>(u ^ 0x80000000u)) * f32(TWO_M32);
}

// (u + 1) / 2^32 in (0, 1], evaluated in f32 (safe for log).
fn open_unit_f32(u: u32) -> f32 {
    return (f32(u) + 1.0) * f32(TWO_M32);
}

// Box-Muller in f32, twin of stages::kick::gaussian_xi (words 0,1 -> x,y; words 2,3 -> z).
fn gaussian_xi(w: vec4<u32>) -> vec3<f32> {
    let tau = 6.283185307179586;
    let rho = sqrt(-2.0 * log(open_unit_f32(w.x)));
    let theta = f32(tau) * centered_uniform_f32(w.y);
    let rho2 = sqrt(-2.0 * log(open_unit_f32(w.z)));
    let theta2 = f32(tau) * centered_uniform_f32(w.w);
    return vec3<f32>(rho * cos(theta), rho * sin(theta), rho2 * cos(theta2));
}
