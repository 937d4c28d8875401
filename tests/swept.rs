//! The swept-box engine against the brute-force reference and the free-flight engine (the
//! same collision sequence, pair for pair, time for time), exact invariants and Enskog.

mod common;

use common::engines::{assert_same_log, by_id, gas, perturb};

use granular::engine::{EngineConfig, FreeFlightEngine, Physics, SweptEngine};
use granular::init::VelocityLaw;
use granular::reference::ReferenceEngine;
use granular::theory::omega_maxwell;

const MIN_COLLISIONS: usize = 2000;

fn swept(e: f64) -> SweptEngine {
    SweptEngine::new(EngineConfig {
        physics: Physics::new(e),
        record_collisions: true,
        ..Default::default()
    })
}

/// Returns the substeps the swept engine cut short (a collision made a box too long).
fn compare(n: usize, e: f64, free_times_per_step: f64, kicked: bool, seed: u64) -> u64 {
    compare_with_reach(
        n,
        e,
        free_times_per_step,
        kicked,
        seed,
        granular::engine::DEFAULT_REACH,
    )
}

/// [`compare`] with the swept engine's substeps set by `reach` (a long one makes the
/// substeps as long as the boxes allow, and collisions then cut some short).
fn compare_with_reach(
    n: usize,
    e: f64,
    free_times_per_step: f64,
    kicked: bool,
    seed: u64,
    reach: f64,
) -> u64 {
    let start = gas(n, VelocityLaw::Gaussian { temperature: 1.0 }, seed);
    let h = free_times_per_step / omega_maxwell(0.02, 1.0);
    let (mut fs, mut rs) = (start.clone(), start);
    let mut fast = swept(e);
    fast.reach = Some(reach);
    let mut reference = ReferenceEngine::new(e);
    let mut step = 0;
    while reference.log.len() < MIN_COLLISIONS {
        if kicked {
            perturb(&mut fs, step);
            perturb(&mut rs, step);
        }
        fast.advance(&mut fs, h).unwrap();
        reference.advance(&mut rs, h);
        step += 1;
        assert!(step < 1_000_000, "no progress");
    }
    assert_eq!(fast.stats.fallback_calls, 0, "the box must use columns");
    let label = format!("N={n} e={e} h={h:.4} kicked={kicked} reach={reach}");
    assert_same_log(&label, &fast.log, &reference.log);
    assert!(fs.min_pair_distance() > 1.0 - 1e-9, "{label}: overlap");
    assert_eq!(fs.time, rs.time);
    fast.stats.truncations
}

#[test]
fn reference_sequence_elastic() {
    compare(64, 1.0, 0.2, false, 1);
    compare(256, 1.0, 1.0, true, 2);
    compare(128, 1.0, 10.0, false, 3);
    compare(200, 1.0, 3.0, true, 4);
    let truncations = compare_with_reach(64, 1.0, 10.0, false, 21, 100.0)
        + compare_with_reach(200, 1.0, 3.0, true, 22, 100.0);
    assert!(truncations > 0, "the early end of a substep is exercised");
}

#[test]
fn reference_sequence_inelastic() {
    compare(128, 0.8, 0.2, false, 5);
    compare(64, 0.8, 2.0, true, 6);
    compare(256, 0.8, 10.0, false, 7);
    compare(100, 0.8, 0.5, true, 8);
    let truncations = compare_with_reach(64, 0.8, 10.0, false, 23, 100.0)
        + compare_with_reach(256, 0.8, 2.0, true, 24, 100.0);
    assert!(truncations > 0, "the early end of a substep is exercised");
}

/// N = 5000, >= 20000 collisions: the same sequence as the free-flight engine, inelastic and
/// kicked, with substeps both cut by the reach and by the call, and the same final state.
#[test]
fn same_sequence_as_free_flight_engine() {
    let start = gas(5000, VelocityLaw::Uniform { half_width: 1.0 }, 9);
    let h = 2.0 / omega_maxwell(0.02, 1.0 / 3.0);
    let (mut ws, mut fs) = (start.clone(), start);
    let mut boxes = swept(0.9);
    let mut free = FreeFlightEngine::new(EngineConfig {
        physics: Physics::new(0.9),
        record_collisions: true,
        ..Default::default()
    });
    let mut step = 0;
    while free.log.len() < 20_000 {
        perturb(&mut ws, step);
        perturb(&mut fs, step);
        boxes.advance(&mut ws, h).unwrap();
        free.advance(&mut fs, h).unwrap();
        step += 1;
    }
    assert_same_log("N=5000", &boxes.log, &free.log);
    assert_eq!(by_id(&ws), by_id(&fs), "final states differ");
    assert!(boxes.stats.stale_events > 0 && boxes.stats.substeps > 10 * step);
}

/// N = 50000 (fills of more than `PARALLEL_MIN_ENTRIES` entries, so the sorts and the sweep
/// run on the pool), inelastic and kicked: 2 threads give the 1-thread collision sequence and
/// final state bit for bit, in the same slot order.
#[test]
fn two_threads_give_the_one_thread_sequence() {
    let start = gas(50_000, VelocityLaw::Uniform { half_width: 1.0 }, 5);
    let h = 1.0 / omega_maxwell(0.02, 1.0 / 3.0);
    let run = |threads: usize| {
        let mut eng = SweptEngine::new(EngineConfig {
            physics: Physics::new(0.9),
            record_collisions: true,
            threads,
        });
        let mut s = start.clone();
        for step in 0..3 {
            perturb(&mut s, step);
            eng.advance(&mut s, h).unwrap();
        }
        (eng, s)
    };
    let ((one, s1), (two, s2)) = (run(1), run(2));
    assert!(one.log.len() > 50_000, "{} collisions", one.log.len());
    assert!(
        two.stats.entries / two.stats.substeps > (1 << 16),
        "fills too small for the threads"
    );
    assert_same_log("1 and 2 threads", &one.log, &two.log);
    // The whole state, slot order included (the records' sorts are stable on both).
    assert!(s1 == s2, "final states differ");
    assert_eq!(one.stats, two.stats);
}
