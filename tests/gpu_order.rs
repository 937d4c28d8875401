//! The GPU reductions do not depend on the order of the slots (src/stages/gpu.rs): the device's
//! COM totals are the CPU's integers for the same velocity values (f64: the same; f32: rounded on
//! upload), bit for bit on any adapter (exact operations and round to even only); permuted slots
//! give the same totals, moments and subtracted velocities bit for bit; the f64 moments are the
//! CPU's bits on software adapters (lavapipe; hardware drivers may contract v^2 into FMAs).
//! Velocities outside the device's fixed-point range are errors that leave them untouched.
//! Without an adapter each test prints why and passes; with `GRANULAR_REQUIRE_GPU=1` it fails.

mod common;

use common::stages::{as_device, kick, open, permutation, state};
use granular::geometry::Vec3;
use granular::stages::{self, CpuStages, NoiseLaw, Stages};

/// The device's COM totals are the CPU's integers; permuted slots give the same totals and the
/// same subtracted velocities bit for bit.
fn check_com_order(force_f32: bool) {
    let Some(mut g) = open(force_f32) else { return };
    for n in [1000, 70_001] {
        let (v0, _) = state(n, 21);
        let mut a = v0.clone();
        g.remove_com(&mut a).unwrap();
        let got = g.last_com_sum().unwrap();
        let want = stages::com::sum(&as_device(&v0, force_f32), 0);
        assert_eq!(
            got.total, want.total,
            "N = {n}: totals differ from the CPU's"
        );
        let perm = permutation(n, 5);
        let mut b: Vec<Vec3> = perm.iter().map(|&i| v0[i]).collect();
        g.remove_com(&mut b).unwrap();
        assert_eq!(
            g.last_com_sum().unwrap().total,
            got.total,
            "N = {n}: permuted totals"
        );
        for (k, &i) in perm.iter().enumerate() {
            assert_eq!(
                b[k].map(f64::to_bits),
                a[i].map(f64::to_bits),
                "N = {n} slot {k}"
            );
        }
        let mut c = v0.clone();
        CpuStages::new(Some(1)).unwrap().remove_com(&mut c).unwrap();
        let same = (0..n).filter(|&i| a[i] == c[i]).count();
        eprintln!(
            "com order f32={force_f32} N={n}: totals = CPU's; {same} of {n} particles equal to the CPU reset"
        );
    }
}

#[test]
fn com_totals_are_the_cpu_integers_in_any_slot_order_f64() {
    check_com_order(false);
}

#[test]
fn com_totals_are_the_cpu_integers_in_any_slot_order_f32() {
    check_com_order(true);
}

/// Moments of permuted slots: the same bits on the device; in f64 on a software adapter the
/// CPU's bits.
fn check_moments_order(force_f32: bool) {
    let Some(mut g) = open(force_f32) else { return };
    let software = granular::stages::gpu::is_software(g.adapter_info());
    for n in [1000, 70_001] {
        let (v, _) = state(n, 22);
        let m = g.moments(&v).unwrap();
        let perm = permutation(n, 6);
        let w: Vec<Vec3> = perm.iter().map(|&i| v[i]).collect();
        let mw = g.moments(&w).unwrap();
        assert_eq!(
            m.sum_v2k.map(f64::to_bits),
            mw.sum_v2k.map(f64::to_bits),
            "N = {n}"
        );
        let (mut w2, ids) = (w.clone(), (0..n as u32).collect::<Vec<_>>());
        let ms = g.step(&mut w2, &ids, None, true).unwrap().unwrap();
        assert_eq!(ms, m, "N = {n}: moments through step");
        let c = CpuStages::new(Some(2)).unwrap().moments(&v).unwrap();
        let exact = m == c;
        eprintln!(
            "moments order f32={force_f32} N={n}: permuted equal; equal to the CPU's: {exact}"
        );
        if !force_f32 && software {
            assert!(
                exact,
                "N = {n}: f64 on {} differs from the CPU",
                g.describe()
            );
        }
    }
}

#[test]
fn moments_are_independent_of_slot_order_f64() {
    check_moments_order(false);
}

#[test]
fn moments_are_independent_of_slot_order_f32() {
    check_moments_order(true);
}

/// Out of the device's fixed-point range: an error naming the CPU backend, velocities untouched.
#[test]
fn out_of_range_velocities_are_errors_on_the_device() {
    let Some(mut g) = open(true) else { return };
    let (mut v, ids) = state(3000, 23);
    v[1234][0] = 1e5; // >= 2^16
    let before = v.clone();
    let e = format!("{:#}", g.remove_com(&mut v).unwrap_err());
    assert!(e.contains("2^16") && e.contains("--backend cpu"), "{e}");
    assert_eq!(v, before, "velocities must not change on an error");
    assert!(
        g.step(&mut v, &ids, Some(&kick(NoiseLaw::Uniform)), false)
            .is_err()
    );
    assert_eq!(v, before);
    // The CPU rescales instead.
    CpuStages::new(Some(1)).unwrap().remove_com(&mut v).unwrap();
    // f32: a largest v^2 below the device's range (M^5 < 2^-126).
    let tiny: Vec<Vec3> = state(3000, 23)
        .0
        .iter()
        .map(|x| x.map(|c| c * 1e-6))
        .collect();
    let e = format!("{:#}", g.moments(&tiny).unwrap_err());
    assert!(
        e.contains("fixed-point range") && e.contains("--backend cpu"),
        "{e}"
    );
    assert!(CpuStages::new(Some(1)).unwrap().moments(&tiny).is_ok());
}
