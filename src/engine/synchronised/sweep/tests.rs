//! Tests of the sweep: coverage of the pair lists and the parallel sweep.

use super::*;
use crate::engine::kernel::queue::NONE;
use crate::engine::kernel::record::records;
use crate::engine::synchronised::columns::Anchors;
use crate::geometry::{PeriodicBox, Vec3, axpy, norm2, sub};
use crate::philox::{PhiloxRng, Stream};
use rand::Rng;
use std::collections::HashSet;

/// n random positions in a box of side `length` and velocities uniform in [-1, 1]^3.
fn random_gas(length: f64, n: usize, seed: u64) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = PhiloxRng::new(seed, Stream::Test);
    let pos: Vec<Vec3> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.random::<f64>() * length))
        .collect();
    let vel: Vec<Vec3> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.random::<f64>() * 2.0 - 1.0))
        .collect();
    (pos, vel)
}

/// A sink that collects the listed pairs and counts the slots made ready.
#[derive(Default)]
struct Listed {
    pairs: HashSet<(u32, u32)>,
    ready: usize,
    ready_to: usize,
}

impl Sink for Listed {
    fn ready(&mut self, slots: std::ops::Range<usize>) {
        if slots.start == self.ready_to {
            self.ready += slots.len();
            self.ready_to = slots.end;
        }
    }
    fn ahead(&mut self, _: std::ops::Range<usize>) {}
    fn batch(&mut self, pairs: &[(u32, u32)]) {
        for &(a, b) in pairs {
            assert_ne!(a, b);
            assert!(
                self.pairs.insert((a.min(b), a.max(b))),
                "pair {a}, {b} twice"
            );
        }
    }
}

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
        grid.rebuild(&bbox, dims, Anchors::at(&anchors), &mut order, None);
        let at = |s: usize| anchors[order[s] as usize];
        let mut listed = Listed::default();
        list_pairs(&grid, 0..dims, &mut Scratch::default(), &mut listed);
        assert_eq!(listed.ready, n, "every slot made ready once");
        let listed = listed.pairs;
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
    let (pos, vel) = random_gas(length, n, 3);
    let (dims, _) = ColumnGrid::layout(&bbox, 0.8);
    let mut grid = ColumnGrid::default();
    let mut order = Vec::new();
    grid.rebuild(&bbox, dims, Anchors::at(&pos), &mut order, None);
    let recs: Vec<Record> = order
        .iter()
        .map(|&o| Record::new(pos[o as usize], vel[o as usize], 0.0, o))
        .collect();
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
            bbox,
            &mut recs.clone(),
            false,
            (0.0, end),
            (&mut bt, &mut bp),
            &mut scratches,
            &pool,
        );
        (bt, bp, tests)
    };
    let one = sweep(1);
    assert!(one.1.iter().filter(|&&p| p != NONE).count() > n / 20);
    assert!(dims >= 12, "{dims} planes: too few for 3 threads");
    for threads in [2, 3] {
        assert_eq!(sweep(threads), one, "{threads} threads");
    }
}

/// A fresh grid rebuilt from `anchors` on `threads` threads (1: sequentially): the
/// permutation and the grid.
fn rebuilt(
    bbox: &PeriodicBox,
    dims: usize,
    anchors: Anchors<'_>,
    threads: usize,
) -> (Vec<u32>, ColumnGrid) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let (mut grid, mut order) = (ColumnGrid::default(), Vec::new());
    grid.rebuild(
        bbox,
        dims,
        anchors,
        &mut order,
        (threads > 1).then_some(&pool),
    );
    (order, grid)
}

/// A rebuild on 2 or 3 threads gives the one-thread grid exactly: the same permutation (with
/// many equal keys, whose order the counting sort's stability decides), keys, bins and
/// column starts, from a random order and again from the sorted one.
#[test]
fn parallel_rebuild_equals_sequential() {
    use crate::engine::PARALLEL_MIN_SLOTS;
    let (length, n) = (120.0, PARALLEL_MIN_SLOTS + 7001);
    let bbox = PeriodicBox::new(length);
    let (mut pos, _) = random_gas(length, n, 5);
    // x on a grid of 1/8: 960 values for ~40000 slots in ~2100 columns, so that many columns
    // hold equal keys.
    for p in &mut pos {
        p[0] = (p[0] * 8.0).floor() / 8.0;
    }
    let (dims, _) = ColumnGrid::layout(&bbox, 0.8);
    let grid_of = |pos: &[Vec3], threads: usize| {
        let (order, grid) = rebuilt(&bbox, dims, Anchors::at(pos), threads);
        (order, grid.start, grid.key, grid.bin, grid.col_of)
    };
    let one = grid_of(&pos, 1);
    let sorted: Vec<Vec3> = one.0.iter().map(|&o| pos[o as usize]).collect();
    let one_sorted = grid_of(&sorted, 1);
    // Stable: slots already in order stay where they are.
    assert!(
        one_sorted
            .0
            .iter()
            .enumerate()
            .all(|(k, &o)| o as usize == k)
    );
    for threads in [2, 3] {
        assert!(grid_of(&pos, threads) == one, "{threads} threads");
        assert!(
            grid_of(&sorted, threads) == one_sorted,
            "{threads} threads, sorted"
        );
    }
}

/// The same with shifted anchors (every 37th slot, by up to 0.6 diameters a coordinate, so
/// that many change column): the threads' chunks split the shifted list where they split the
/// slots. Each shifted slot's key and column are those of its shifted anchor.
#[test]
fn parallel_rebuild_with_shifted_anchors_equals_sequential() {
    use crate::engine::PARALLEL_MIN_SLOTS;
    let (length, n) = (120.0, PARALLEL_MIN_SLOTS + 7001);
    let bbox = PeriodicBox::new(length);
    let (pos, vel) = random_gas(length, n, 6);
    let half = 0.3;
    let shifted: Vec<(u32, Vec3)> = (0..n as u32)
        .step_by(37)
        .map(|k| (k, vel[k as usize].map(|c| 2.0 * c)))
        .collect();
    let (dims, _) = ColumnGrid::layout(&bbox, 0.8);
    let anchors = Anchors {
        at: &pos,
        shifted: &shifted,
        half,
    };
    let grid_of = |threads: usize| rebuilt(&bbox, dims, anchors, threads);
    let (order, grid) = grid_of(1);
    let mut moved = 0;
    for (s, &o) in order.iter().enumerate() {
        let listed = shifted.binary_search_by_key(&o, |&(k, _)| k);
        assert_eq!(grid.shifted[s] != 0, listed.is_ok(), "slot {s}");
        if let Ok(m) = listed {
            let a = axpy(pos[o as usize], shifted[m].1, half);
            assert_eq!(grid.key[s], bbox.wrap_coord(a[0]), "slot {s}");
            assert_eq!(grid.col_of[s], grid.column_of(&bbox, a), "slot {s}");
            moved += (grid.column_of(&bbox, pos[o as usize]) != grid.col_of[s]) as usize;
        }
    }
    assert!(
        moved > shifted.len() / 10,
        "{moved} shifted slots changed column"
    );
    let fields =
        |(order, g): (Vec<u32>, ColumnGrid)| (order, g.start, g.key, g.bin, g.col_of, g.shifted);
    let one = fields((order, grid));
    for threads in [2, 3] {
        assert!(fields(grid_of(threads)) == one, "{threads} threads");
    }
}

/// A fused sweep (records gathered from the state plane by plane) gives the same earliest
/// events as a sweep over records gathered beforehand, fills every record, and its near pairs
/// are exactly the pairs whose separation is within the column width (brute force), as are
/// those the threads of a parallel sweep list between them.
#[test]
fn fused_sweep_gathers_everything_and_lists_every_near_pair() {
    let (length, n) = (30.0, 1500);
    let bbox = PeriodicBox::new(length);
    let (pos, vel) = random_gas(length, n, 5);
    let id: Vec<u32> = (0..n as u32).collect();
    let (dims, _) = ColumnGrid::layout(&bbox, 0.6);
    let mut grid = ColumnGrid::default();
    let mut order = Vec::new();
    grid.rebuild(&bbox, dims, Anchors::at(&pos), &mut order, None);
    let (now, end, skin) = (1.0, 1.5, 0.6);
    // Beforehand: records and escapes first, then the sweep.
    let mut recs: Vec<Record> = order
        .iter()
        .map(|&o| Record::new(pos[o as usize], vel[o as usize], now, o))
        .collect();
    let (mut bt, mut bp): (Vec<f64>, Vec<u32>) = recs
        .iter()
        .map(|r| escape_or_end(r.vel, now, end, skin))
        .unzip();
    let tests = half_shell(
        &grid,
        bbox,
        &mut recs,
        None,
        true,
        false,
        (now, end),
        (&mut bt, &mut bp),
        &mut Scratch::default(),
    );
    // Fused, collecting the near pairs.
    let mut fused = vec![Record::default(); n];
    let (mut ft, mut fp) = (vec![0.0; n], vec![0; n]);
    let gather = Gather {
        pos: &pos,
        vel: &vel,
        id: &id,
        order: &order,
        midpoint: &grid.shifted,
        skin,
        shift: [0.0; 3],
    };
    let mut scratch = Scratch::default();
    let fused_tests = half_shell(
        &grid,
        bbox,
        &mut fused,
        Some(gather),
        true,
        true,
        (now, end),
        (&mut ft, &mut fp),
        &mut scratch,
    );
    assert_eq!(
        (fused, ft, fp, fused_tests),
        (recs.clone(), bt, bp.clone(), tests)
    );
    assert!(bp.iter().filter(|&&p| p != NONE).count() > n / 20);
    let near = &scratch.near;
    let listed: HashSet<(u32, u32)> = near.pairs[..near.len]
        .iter()
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .collect();
    assert_eq!(listed.len(), near.len, "a near pair listed twice");
    let reach2 = grid.width * grid.width;
    let mut within = HashSet::new();
    for a in 0..n {
        for b in a + 1..n {
            if norm2(bbox.min_image(sub(recs[a].pos, recs[b].pos))) <= reach2 {
                within.insert((a as u32, b as u32));
            }
        }
    }
    assert!(within.len() > n / 2, "too few near pairs to test anything");
    assert_eq!(listed, within);
    // The parallel sweep's threads list the same near pairs between them.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut scratches = vec![Scratch::default(), Scratch::default()];
    let (mut bt, mut bp): (Vec<f64>, Vec<u32>) = recs
        .iter()
        .map(|r| escape_or_end(r.vel, now, end, skin))
        .unzip();
    half_shell_parallel(
        &grid,
        bbox,
        &mut recs,
        true,
        (now, end),
        (&mut bt, &mut bp),
        &mut scratches,
        &pool,
    );
    let mut parallel = HashSet::new();
    for s in &scratches {
        parallel.extend(
            s.near.pairs[..s.near.len]
                .iter()
                .map(|&(a, b)| (a.min(b), a.max(b))),
        );
    }
    assert!(scratches.iter().all(|s| s.near.len > 0), "one thread only");
    assert_eq!(parallel, within);
}

/// Both prefilters keep every pair the exact test accepts: random near pairs (some
/// overlapping, some with old local times) and grazing ones whose closest approach is
/// 1 - 1e-12 .. 1 - 1e-6; and they drop most of the rest (else they would filter nothing).
#[test]
fn prefilters_keep_every_pair_the_exact_test_accepts() {
    use crate::engine::kernel::predict::{pair_time, pair_time_synchronised};
    use crate::engine::kernel::prefilter::Filter;
    let bbox = PeriodicBox::new(40.0);
    let (now, end) = (5.0, 5.3);
    let mut rng = PhiloxRng::new(11, Stream::Test);
    let mut u = |a: f64, b: f64| a + (b - a) * rng.random::<f64>();
    let (mut pos, mut vel, mut t_loc) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..20_000 {
        let dir: Vec3 = {
            let v: Vec3 = [u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)];
            let r = norm2(v).sqrt();
            [v[0] / r, v[1] / r, v[2] / r]
        };
        let va: Vec3 = [u(-2.0, 2.0), u(-2.0, 2.0), u(-2.0, 2.0)];
        let (rel, w): (Vec3, Vec3) = if k % 4 == 0 {
            // Grazing: closest approach 1 - eps at s0 in the window, velocity across `dir`.
            let eps = 10f64.powf(u(-12.0, -6.0));
            let t: Vec3 = [dir[1], -dir[0], 0.0];
            let s0 = u(0.0, end - now);
            let c = 1.0 - eps;
            (
                [
                    c * dir[0] - t[0] * s0,
                    c * dir[1] - t[1] * s0,
                    c * dir[2] - t[2] * s0,
                ],
                t,
            )
        } else {
            let d = u(0.999, 2.5);
            (
                [d * dir[0], d * dir[1], d * dir[2]],
                [u(-2.0, 2.0), u(-2.0, 2.0), u(-2.0, 2.0)],
            )
        };
        // Particle b at the box's far side sometimes, so that the minimum image matters.
        let pa: Vec3 = [u(0.0, 40.0), u(0.0, 40.0), u(0.0, 40.0)];
        let pb = bbox.wrap([pa[0] - rel[0], pa[1] - rel[1], pa[2] - rel[2]]);
        let vb = [va[0] - w[0], va[1] - w[1], va[2] - w[2]];
        // Stream back to an older local time (half the pairs) so that both stay on course.
        let (ta, tb) = if k % 2 == 0 {
            (now, now)
        } else {
            (u(4.0, now), u(4.0, now))
        };
        pos.push([
            pa[0] - va[0] * (now - ta),
            pa[1] - va[1] * (now - ta),
            pa[2] - va[2] * (now - ta),
        ]);
        pos.push([
            pb[0] - vb[0] * (now - tb),
            pb[1] - vb[1] * (now - tb),
            pb[2] - vb[2] * (now - tb),
        ]);
        vel.extend([va, vb]);
        t_loc.extend([ta, tb]);
    }
    let batch: Vec<(u32, u32)> = (0..pos.len() as u32 / 2)
        .map(|k| (2 * k, 2 * k + 1))
        .collect();
    let mut filter = Filter::default();
    let recs = records(&pos, &vel, &t_loc);
    filter.mark_streamed(&bbox, &recs, &batch, now, end - now);
    let streamed = filter.keep.clone();
    let (mut accepted, mut kept) = (0, 0);
    for (k, &(a, b)) in batch.iter().enumerate() {
        let (a, b) = (a as usize, b as usize);
        let exact = pair_time(
            &bbox, pos[a], vel[a], t_loc[a], pos[b], vel[b], t_loc[b], now, end,
        );
        // A contact between the local times and now would have been a collision then: such a
        // history cannot occur in a run, and its pair is not a case.
        if exact.is_some_and(|t| t < now - 1e-9) {
            continue;
        }
        if exact.is_some() {
            accepted += 1;
            assert!(
                streamed[k],
                "streamed prefilter dropped pair {k}: {:?} {exact:?} {:?} {:?} {:?} {:?} {} {}",
                bbox.min_image(sub(pos[a], pos[b])),
                pos[a],
                pos[b],
                vel[a],
                vel[b],
                t_loc[a],
                t_loc[b]
            );
        }
        kept += streamed[k] as usize;
    }
    assert!(accepted > 2000, "{accepted} accepted");
    assert!(kept < batch.len() * 3 / 4, "kept {kept} of {}", batch.len());
    // The synchronised filter on the synchronised half.
    let synced: Vec<(u32, u32)> = batch.iter().copied().step_by(2).collect();
    filter.mark(&bbox, &recs, &synced, end - now, 2.0);
    for (k, &(a, b)) in synced.iter().enumerate() {
        let (a, b) = (a as usize, b as usize);
        if pair_time_synchronised(&bbox, pos[a], vel[a], pos[b], vel[b], now, end).is_some() {
            assert!(filter.keep[k], "synchronised prefilter dropped pair {k}");
        }
    }
}
