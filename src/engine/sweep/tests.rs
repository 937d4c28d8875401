//! Tests of the sweep: coverage of the pair lists and the parallel sweep.

use super::*;
use crate::engine::columns::NONE;
use crate::geometry::{PeriodicBox, norm2, sub};
use crate::philox::{PhiloxRng, Stream};
use rand::Rng;
use std::collections::HashSet;

/// Every pair within reach is listed, none twice, none with itself; and every slot's
/// `for_each_candidate` window holds every slot within reach of it.
#[test]
fn pairs_within_reach_are_listed_once() {
    for (length, n, skin) in [(23.4, 256, 0.6), (17.0, 400, 0.3), (40.0, 3000, 1.0)] {
        let bbox = PeriodicBox::new(length);
        let mut rng = PhiloxRng::new(n as u64, Stream::Test);
        let anchors: Vec<Vec3> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.random::<f64>() * length))
            .collect();
        let (dims, _) = ColumnGrid::layout(&bbox, skin);
        assert!(dims >= 4);
        let mut grid = ColumnGrid::default();
        let mut order = Vec::new();
        grid.rebuild(&bbox, dims, &anchors, &mut order);
        let at = |s: usize| anchors[order[s] as usize];
        let mut listed = HashSet::new();
        list_pairs(&grid, 0..dims, &mut Scratch::default(), |batch| {
            for &(a, b) in batch {
                assert_ne!(a, b);
                assert!(listed.insert((a.min(b), a.max(b))), "pair {a}, {b} twice");
            }
        });
        let reach2 = grid.width * grid.width;
        let mut within = 0;
        for a in 0..n {
            let mut window = HashSet::new();
            grid.for_each_candidate(grid.col_of[a], grid.key[a], |b| {
                window.insert(b as usize);
            });
            for b in a + 1..n {
                if norm2(bbox.min_image(sub(at(a), at(b)))) <= reach2 {
                    within += 1;
                    assert!(listed.contains(&(a as u32, b as u32)), "{a}, {b} missed");
                    assert!(window.contains(&b), "{b} not in the window of {a}");
                }
            }
        }
        assert!(
            within > n / 4,
            "too few pairs within reach to test anything"
        );
    }
}

/// The parallel sweep (2 and 3 threads, spills merged) gives the one-thread sweep's
/// earliest events bit for bit, and tests the same number of pairs.
#[test]
fn parallel_sweep_equals_sequential() {
    let (length, n) = (60.0, 6000);
    let bbox = PeriodicBox::new(length);
    let mut rng = PhiloxRng::new(3, Stream::Test);
    let pos: Vec<Vec3> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.random::<f64>() * length))
        .collect();
    let vel: Vec<Vec3> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.random::<f64>() * 2.0 - 1.0))
        .collect();
    let (dims, _) = ColumnGrid::layout(&bbox, 0.8);
    let mut grid = ColumnGrid::default();
    let mut order = Vec::new();
    grid.rebuild(&bbox, dims, &pos, &mut order);
    let state = State {
        bbox,
        pos: order.iter().map(|&o| pos[o as usize]).collect(),
        vel: order.iter().map(|&o| vel[o as usize]).collect(),
        id: order.clone(),
        time: 0.0,
        collisions: 0,
        energy_dissipated: 0.0,
    };
    let end = 0.4;
    let sweep = |threads: usize| {
        let (mut bt, mut bp) = (vec![end; n], vec![NONE; n]);
        let mut scratches: Vec<Scratch> = (0..threads).map(|_| Scratch::default()).collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let tests = half_shell_parallel(
            &grid,
            &state,
            (0.0, end),
            (&mut bt, &mut bp),
            &mut scratches,
            &pool,
        );
        merge_spills(&grid, &mut bt, &mut bp, &scratches);
        (bt, bp, tests)
    };
    let one = sweep(1);
    assert!(one.1.iter().filter(|&&p| p != NONE).count() > n / 20);
    assert!(dims >= 12, "{dims} planes: too few for 3 threads");
    for threads in [2, 3] {
        assert_eq!(sweep(threads), one, "{threads} threads");
    }
}
