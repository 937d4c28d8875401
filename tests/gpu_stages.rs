//! GPU stages against their CPU twins, on whatever adapter wgpu finds (lavapipe on CI).
//!
//! Without an adapter each test prints why and passes; with `GRANULAR_REQUIRE_GPU=1` it fails.
//! Tolerances, with u = 2^-24 (f32 unit roundoff) and e = 2^-53 (f64):
//! - f64 kick: identical operations in identical order, so bit-identical, except that SPIR-V lets
//!   a driver contract v + A xi into one fused multiply-add (one rounding fewer): |dv| <= e (|A xi|
//!   + |v'|). The number of slots that differ at all is printed (0 on lavapipe).
//! - f32 kick: v and A rounded to f32 (u |v|, u |A xi|), product and sum rounded (u |A xi|,
//!   u |v'|): |dv| <= 4 u (|v| + |A xi|).
//! - Gaussian xi: computed in f32 on both sides; only the device's log/sqrt/cos/sin differ, bounded
//!   by the WGSL accuracy guarantees (see `gaussian_xi_bound`).
//! - Moment sums: integer fixed point on both sides (src/stages/moments.rs), so the sums carry
//!   the terms' error and 2^-53 + N 2^-100 for the sum. f32: components rounded (u), squares
//!   (3u), x = v^2 (5u), x^k ((6k - 1) u): the old bound (6k - 2 + 256/RW + log2 RW) u, kept, is
//!   looser. f64: the same terms, so the same integers and the same bits wherever the device
//!   computes v^2 and its powers without contraction (tests/gpu_order.rs asserts it on software
//!   adapters, lavapipe;
//!   hardware drivers may fuse v_x^2 + v_y^2 into an FMA): otherwise < 1e-12.
//! - COM: the device's 128-bit totals are the CPU's integers for the same velocity values (f64:
//!   the same; f32: rounded on upload), bit for bit on any adapter (exact operations and round to
//!   even only). The mean rounds the totals 3 times on the device, once on the CPU; the bound on
//!   the mean after a reset, relative to max|v|, is the old blocked-sum one,
//!   (256/RW + nb/RW + 2 log2 RW + 2) units plus (256 + nb + 1) e, far looser than needed.
//!
//! The order-independence of the GPU reductions and their range errors: tests/gpu_order.rs.

mod common;

use common::stages::{kick, open, open_with, state};
use granular::geometry::Vec3;
use granular::observables::Moments;
use granular::philox;
use granular::stages::gpu::{GpuOptions, GpuStages};
use granular::stages::{self, Backend, CpuStages, KickParams, NoiseLaw, Stages};

const U32F: f64 = 1.0 / 16_777_216.0; // 2^-24

#[test]
fn philox_known_answers_on_device() {
    let Some(g) = open(true) else { return };
    let mut cases = vec![
        ([0; 4], [0; 2]),
        ([u32::MAX; 4], [u32::MAX; 2]),
        (
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0],
        ),
    ];
    for i in 0..1000u32 {
        let w = philox::draw(5, philox::Stream::Test, 9, i);
        let v = philox::draw(6, philox::Stream::Test, 9, i);
        cases.push((w, [v[0], v[1]]));
    }
    let got = g.philox_on_device(&cases).unwrap();
    assert_eq!(got[0], [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]);
    assert_eq!(got[1], [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]);
    assert_eq!(got[2], [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]);
    for (k, (c, key)) in cases.iter().enumerate() {
        assert_eq!(got[k], philox::philox4x32_10(*c, *key), "case {k}");
    }
}

/// Bound on |xi_gpu - xi_cpu| for a Box-Muller variate from radius word `w` and |xi| = `xi`,
/// from the WGSL accuracy guarantees alone (both sides compute U, theta in identical, correctly
/// rounded f32 operations): cos/sin absolute 2^-11 on [-pi, pi]; log absolute 2^-21 on
/// [0.5, 2], else 3 ulp; sqrt 2.5 ulp (inherited from inverseSqrt); the CPU's libm < 1 ulp.
/// rho^2 = -2 ln U errs by D = 2 max(2^-21, 3 * 2^-23 |ln U|), so rho by
/// min(sqrt(D), D / (2 rho)) plus the sqrt's 3.5 ulp; the product adds 2 ulp of |xi|.
fn gaussian_xi_bound(w: u32, xi: f64) -> f64 {
    let u = granular::stages::kick::open_unit_f32(w) as f64;
    let ln_u = u.ln().abs();
    let rho = (2.0 * ln_u).sqrt();
    let ulp = 1.0 / 8_388_608.0; // 2^-23
    let d = 2.0 * (1.0 / 2_097_152.0f64).max(3.0 * ulp * ln_u);
    let d_rho = d.sqrt().min(d / (2.0 * rho).max(f64::MIN_POSITIVE)) + 3.5 * ulp * rho;
    rho / 2048.0 + d_rho + 2.0 * ulp * xi
}

fn check_kick(force_f32: bool, noise: NoiseLaw) {
    let Some(mut g) = open(force_f32) else { return };
    let n = 100_003;
    let (v0, ids) = state(n, 1);
    let p = kick(noise);
    // The law and amplitude the kernels run (Matched: the Gaussian kernel at A / sqrt(12)).
    let kernel = p.kernel_form();
    let mut a = v0.clone();
    let mut b = v0.clone();
    CpuStages::new(None)
        .unwrap()
        .kick(&mut a, &ids, &p)
        .unwrap();
    g.kick(&mut b, &ids, &p).unwrap();
    let mut worst = 0.0f64;
    let mut differ = 0usize;
    for i in 0..n {
        let w = philox::draw(p.seed, philox::Stream::Kick, p.step, ids[i]);
        for c in 0..3 {
            let dv = (a[i][c] - v0[i][c]).abs();
            let mut tol = 0.0;
            if kernel.noise == NoiseLaw::Gaussian {
                let word = if c < 2 { w[0] } else { w[2] };
                tol += kernel.amplitude * gaussian_xi_bound(word, dv / kernel.amplitude)
                    + 2.0 * f64::EPSILON * a[i][c].abs();
            }
            if force_f32 {
                tol += 4.0 * U32F * (v0[i][c].abs() + dv);
            } else if noise == NoiseLaw::Uniform {
                tol += f64::EPSILON / 2.0 * (dv + a[i][c].abs());
            }
            let d = (a[i][c] - b[i][c]).abs();
            differ += usize::from(d > 0.0);
            if tol > 0.0 {
                worst = worst.max(d / tol);
            }
            assert!(
                d <= tol,
                "particle {i} comp {c}: cpu {} gpu {} (tol {tol})",
                a[i][c],
                b[i][c]
            );
        }
    }
    eprintln!(
        "kick {noise:?} f32={force_f32}: worst |diff| / tol = {worst:.3}, {differ} of {} components differ",
        3 * n
    );
}

#[test]
fn kick_uniform_f64_exact_up_to_fma() {
    check_kick(false, NoiseLaw::Uniform);
}

#[test]
fn kick_uniform_f32_within_rounding() {
    check_kick(true, NoiseLaw::Uniform);
}

#[test]
fn kick_gaussian_f64_within_transcendental_error() {
    check_kick(false, NoiseLaw::Gaussian);
}

#[test]
fn kick_gaussian_f32_within_rounding() {
    check_kick(true, NoiseLaw::Gaussian);
}

#[test]
fn kick_matched_f64_within_transcendental_error() {
    check_kick(false, NoiseLaw::Matched);
}

#[test]
fn kick_matched_f32_within_rounding() {
    check_kick(true, NoiseLaw::Matched);
}

/// Bound on |mean velocity| after a GPU COM reset, relative to max|v| (see the header).
fn com_bound(g: &GpuStages, n: usize, unit: f64) -> f64 {
    let rw = g.reduction_width() as f64;
    let nb = n.div_ceil(256) as f64;
    (256.0 / rw + nb / rw + 2.0 * rw.log2() + 2.0) * unit + (256.0 + nb + 1.0) * f64::EPSILON / 2.0
}

fn max_abs(v: &[Vec3]) -> f64 {
    v.iter().flatten().fold(0.0, |m, x| m.max(x.abs()))
}

fn check_com(force_f32: bool) {
    let Some(mut g) = open(force_f32) else { return };
    for n in [1, 255, 257, 100_003] {
        let (mut v, _) = state(n, 2);
        let vmax = max_abs(&v);
        g.remove_com(&mut v).unwrap();
        let m = stages::com::mean_velocity(&v).unwrap();
        let unit = if force_f32 { U32F } else { f64::EPSILON / 2.0 };
        let tol = com_bound(&g, n, unit) * vmax;
        let worst = m.iter().fold(0.0f64, |w, c| w.max(c.abs())) / vmax;
        eprintln!(
            "com f32={force_f32} N={n}: |mean| / max|v| = {worst:.2e} (bound {:.2e})",
            tol / vmax
        );
        for c in m {
            assert!(c.abs() <= tol, "N = {n}: mean after reset {m:?}, tol {tol}");
        }
        if !force_f32 {
            assert!(m.iter().all(|c| c.abs() < 1e-12 * vmax));
        }
    }
}

#[test]
fn com_reset_f64() {
    check_com(false);
}

#[test]
fn com_reset_f32() {
    check_com(true);
}

fn sonine_diff(a: &Moments, b: &Moments) -> f64 {
    let (x, y) = (a.sonine(), b.sonine());
    [x.a2 - y.a2, x.a3 - y.a3, x.a4 - y.a4, x.a5 - y.a5]
        .iter()
        .fold(0.0, |m, d| m.max(d.abs()))
}

fn check_moments(force_f32: bool) {
    let Some(mut g) = open(force_f32) else { return };
    for n in [1, 300, 100_003] {
        let (v, _) = state(n, 3);
        let c = CpuStages::new(None).unwrap().moments(&v).unwrap();
        let m = g.moments(&v).unwrap();
        assert_eq!(m.n, n as u64);
        for k in 1..=5 {
            let rel = (m.sum_v2k[k - 1] / c.sum_v2k[k - 1] - 1.0).abs();
            let tol = if force_f32 {
                (5 * k + 7) as f64 * U32F
            } else {
                1e-12
            };
            assert!(
                rel <= tol,
                "N = {n}, k = {k}: relative error {rel:e} > {tol:e}"
            );
            eprintln!("moments f32={force_f32} N={n} k={k}: relative error {rel:.2e}");
        }
        if n > 1000 {
            let d = sonine_diff(&m, &c);
            eprintln!("moments f32={force_f32} N={n}: max |a_k gpu - a_k cpu| = {d:.2e}");
            assert!(d < 1e-4, "Sonine coefficients differ by {d}");
        }
    }
}

#[test]
fn moments_f64() {
    check_moments(false);
}

#[test]
fn moments_f32_finished_in_f64() {
    check_moments(true);
}

/// The fused step (moments before the kick, kick, COM reset) matches the CPU, also when N grows
/// and shrinks between calls (buffer reuse).
fn check_step(force_f32: bool, max_workgroups_per_dim: Option<u32>) {
    let Some(mut g) = open_with(GpuOptions {
        force_f32,
        max_workgroups_per_dim,
        ..Default::default()
    }) else {
        return;
    };
    let mut cpu = CpuStages::new(None).unwrap();
    for (k, n) in [1000usize, 70_001, 513].into_iter().enumerate() {
        let (v0, ids) = state(n, 10 + k as u64);
        let p = KickParams {
            step: k as u64,
            ..kick(NoiseLaw::Uniform)
        };
        let (mut a, mut b) = (v0.clone(), v0.clone());
        let ma = cpu.step(&mut a, &ids, Some(&p), true).unwrap().unwrap();
        let mb = g.step(&mut b, &ids, Some(&p), true).unwrap().unwrap();
        let before = Moments::of(&v0);
        assert!(
            (ma.sum_v2k[0] / before.sum_v2k[0] - 1.0).abs() < 1e-12,
            "moments are pre-kick"
        );
        let rw = g.reduction_width() as f64;
        let tol_m = if force_f32 {
            (4.0 + 256.0 / rw + rw.log2()) * U32F
        } else {
            1e-12
        };
        assert!((mb.sum_v2k[0] / ma.sum_v2k[0] - 1.0).abs() <= tol_m);
        let vmax = max_abs(&a);
        let unit = if force_f32 { U32F } else { f64::EPSILON / 2.0 };
        // Kick rounding (4 units of |v| + |A xi| <= 2 vmax) plus the GPU's and the CPU's COM means.
        let tol = (8.0 * unit
            + com_bound(&g, n, unit)
            + (256.0 + n as f64 / 256.0 + 1.0) * f64::EPSILON / 2.0)
            * vmax;
        for i in 0..n {
            for c in 0..3 {
                assert!(
                    (a[i][c] - b[i][c]).abs() <= tol,
                    "N = {n} particle {i}: {} vs {}",
                    a[i][c],
                    b[i][c]
                );
            }
        }
        assert!(g.step(&mut b, &ids, None, false).unwrap().is_none());
    }
    let t = g.traffic();
    assert!(t.uploaded > 0 && t.downloaded > 0);
}

#[test]
fn fused_step_f64() {
    check_step(false, None);
}

/// At most 7 workgroups per row: 70_001 particles (274 blocks) need a 7 x 40 grid, whose last
/// 6 workgroups have no block and must do nothing.
#[test]
fn fused_step_on_two_dimensional_grid() {
    check_step(false, Some(7));
    check_step(true, Some(7));
}

#[test]
fn empty_input_is_a_no_op() {
    let Some(mut g) = open(true) else { return };
    let mut v: Vec<Vec3> = Vec::new();
    let m = g
        .step(&mut v, &[], Some(&kick(NoiseLaw::Uniform)), true)
        .unwrap();
    assert_eq!(m.unwrap().n, 0);
    assert_eq!(g.moments(&v).unwrap(), Moments::default());
    g.remove_com(&mut v).unwrap();
}

#[test]
fn fused_step_f32() {
    check_step(true, None);
}

#[test]
fn hardware_only_error_names_the_fix() {
    match GpuStages::new(GpuOptions {
        hardware_only: true,
        ..Default::default()
    }) {
        Ok(g) => eprintln!(
            "hardware adapter present ({}), nothing to check",
            g.describe()
        ),
        Err(e) => {
            let msg = format!("{e:#}");
            assert!(msg.contains("mesa-vulkan-drivers libvulkan1"), "{msg}");
            assert!(msg.contains("--backend cpu"), "{msg}");
            let (s, why) = stages::create(Backend::Auto, 10_000, Some(1)).unwrap();
            assert!(s.describe().starts_with("cpu"), "{why}");
            assert!(why.contains("no hardware GPU adapter"), "{why}");
            assert!(
                why.contains("granular gpu-info") && !why.contains('\n'),
                "{why}"
            );
            assert!(why.len() < 120, "one short line: {why}");
        }
    }
}

#[test]
fn gpu_info_lists_adapters() {
    let info = stages::gpu_info();
    eprintln!("{info}");
    assert!(info.contains("stages"));
    if open(true).is_some() {
        assert!(info.contains("SHADER_F64"));
    }
}

#[test]
fn bench_rows_are_json_lines() {
    let rep = granular::bench::stages::run(&[3000], &[1]).unwrap();
    let has_gpu = open(true).is_some();
    assert_eq!(rep.rows.iter().filter(|r| r.backend == "cpu").count(), 5);
    assert_eq!(rep.rows.iter().any(|r| r.backend == "gpu"), has_gpu);
    for r in &rep.rows {
        // Read back through the same definition: the same row.
        let back: granular::formats::bench::BenchRow = serde_json::from_str(&r.json()).unwrap();
        assert_eq!(&back, r, "{}", r.json());
        assert!(r.ms > 0.0 && r.ms.is_finite());
    }
}
