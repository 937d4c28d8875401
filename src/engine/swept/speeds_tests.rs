//! The kept speeds of [`SweptEngine`] against their plain reference loop, at every substep of
//! a test build.

use super::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// The sum of the records' v^2 (in slot order, one running sum: the substep's length depends
/// on its last bit) and their largest velocity component: the tests' reference for the kept
/// speeds (the engine takes the same sum in the records' sort, which every call's first
/// substep runs, and keeps it through the collisions). The maximum runs in two chains,
/// each taking a record's largest component at once: one chain of three NaN-aware maxima per
/// record (`v_max.max(a).max(b).max(c)`) was what this pass waited on. A maximum is exact in
/// any order, so the result is the same bit for bit; side by side (`granular bench engine
/// --versus`, a run-time switch between the two loops, `--work 6e6`, the Intel machine) the
/// elastic benchmark took 1.7% / 1.8-3.3% / 2.1% less at N = 1e4 / 1e5 / 5e5 when it ran
/// every substep (f4a017b).
fn speeds(recs: &[Record]) -> (f64, f64) {
    let largest = largest_component;
    let (mut sum_v2, mut m0, mut m1) = (0.0, 0.0f64, 0.0f64);
    let pairs = recs.chunks_exact(2);
    let rest = pairs.remainder();
    for p in pairs {
        let (a, b) = (p[0].vel, p[1].vel);
        sum_v2 += a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        sum_v2 += b[0] * b[0] + b[1] * b[1] + b[2] * b[2];
        m0 = m0.max(largest(a));
        m1 = m1.max(largest(b));
    }
    for r in rest {
        let v = r.vel;
        sum_v2 += v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        m0 = m0.max(largest(v));
    }
    (sum_v2, m0.max(m1))
}

/// Substeps whose kept speeds were checked (all tests of this build).
static CHECKED: AtomicU64 = AtomicU64::new(0);

/// At every substep of a test build: the kept bound is at least the records' largest
/// velocity component, and the kept sum of v^2 the exact one to round-off.
pub(super) fn check_kept_speeds(recs: &[Record], (sum_v2, v_max): (f64, f64)) {
    let (exact_sum, exact_max) = speeds(recs);
    assert!(v_max >= exact_max, "bound {v_max} below {exact_max}");
    let tolerance = 1e-12 * exact_sum + f64::MIN_POSITIVE;
    assert!(
        (sum_v2 - exact_sum).abs() <= tolerance,
        "kept sum {sum_v2}, exact {exact_sum}"
    );
    CHECKED.fetch_add(1, Ordering::Relaxed);
}

/// The kept speeds through substeps with and without a sort of the records, elastic and
/// inelastic, with velocities changed between calls (every substep checks them).
#[test]
fn kept_speeds_bound_the_records_speeds() {
    for e in [1.0, 0.7] {
        let mut state = crate::init::initial_state(&crate::init::InitConfig {
            n: 3000,
            density: 0.02,
            velocities: crate::init::VelocityLaw::Gaussian { temperature: 1.0 },
            placement: crate::init::Placement::Random,
            seed: 11,
        })
        .unwrap();
        let mut engine = SweptEngine::new(EngineConfig::new(e));
        let before = CHECKED.load(Ordering::Relaxed);
        for call in 0..8 {
            engine.advance(&mut state, 5.0).unwrap();
            // A particle made the fastest between calls.
            state.vel[call * 7] = [4.0, -3.0, 2.0];
        }
        assert!(engine.stats.collisions > 4000, "{:?}", engine.stats);
        assert!(CHECKED.load(Ordering::Relaxed) - before >= 30);
    }
}

/// The two-chain pass gives the one-chain loop's sum and maximum bit for bit, for even and
/// odd counts, with the largest component anywhere.
#[test]
fn speeds_equal_the_plain_loop_bit_for_bit() {
    let mut next = xorshift(0x9e37_79b9_7f4a_7c15);
    let mut draw = || (next() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    for n in [1, 2, 7, 100, 101] {
        let recs: Vec<Record> = (0..n)
            .map(|k| {
                let v = [draw(), draw() * 3.0, draw()];
                Record::new([0.0; 3], v, 0.0, k)
            })
            .collect();
        let (mut sum_v2, mut v_max) = (0.0, 0.0f64);
        for r in &recs {
            let v = r.vel;
            sum_v2 += v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            v_max = v_max.max(v[0].abs()).max(v[1].abs()).max(v[2].abs());
        }
        let (s, m) = speeds(&recs);
        assert_eq!(
            (s.to_bits(), m.to_bits()),
            (sum_v2.to_bits(), v_max.to_bits()),
            "n = {n}"
        );
    }
}
