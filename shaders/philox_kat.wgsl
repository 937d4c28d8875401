// Test kernel: Philox4x32-10 on given (counter, key) pairs, for the known-answer vectors.
// Input: 6 u32 per case (counter 0..3, key 0..1); output: 4 u32 per case.

@group(0) @binding(0) var<storage, read> kat_in: array<u32>;
@group(0) @binding(1) var<storage, read_write> kat_out: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&kat_out) / 4u) {
        return;
    }
    let c = vec4<u32>(kat_in[6u * i], kat_in[6u * i + 1u], kat_in[6u * i + 2u], kat_in[6u * i + 3u]);
    let k = vec2<u32>(kat_in[6u * i + 4u], kat_in[6u * i + 5u]);
    let w = philox4x32_10(c, k);
    kat_out[4u * i] = w.x;
    kat_out[4u * i + 1u] = w.y;
    kat_out[4u * i + 2u] = w.z;
    kat_out[4u * i + 3u] = w.w;
}
