//! Unit tests of the swept boxes' columns: pairs and queries against brute force.
use super::*;

/// Uniform numbers in [0, 1) from a seeded linear congruential generator (test data only).
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed;
    move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random boxes: `for_each_pair` reports every pair whose boxes overlap, once, and no pair
/// twice or farther apart than the grid's rounding; `query` finds every box overlapping the
/// query (brute force).
#[test]
fn pairs_and_queries_match_brute_force() {
    let length = 20.0;
    let mut rnd = uniform(987654321);
    let mut boxes = Vec::new();
    for _ in 0..400 {
        let p = [0, 1, 2].map(|_| rnd() * length * 3.0 - length);
        let v = [0, 1, 2].map(|_| 4.0 * rnd() - 2.0);
        boxes.push(SweptBox::new(p, v, 1.0, length));
    }
    let mut cols = BoxColumns::default();
    cols.layout(8, length);
    cols.fill_boxes(&boxes, None);
    // Independent of `arcs_overlap`: some periodic image of one interval meets the other.
    let meets = |a: f64, ea: f64, b: f64, eb: f64| {
        (-2..=2).any(|k| {
            let b = b + k as f64 * length;
            b <= a + ea && a <= b + eb
        })
    };
    let overlap =
        |a: &SweptBox, b: &SweptBox| (0..3).all(|k| meets(a.lo[k], a.ext[k], b.lo[k], b.ext[k]));
    // A margin above the grid's rounding (two steps of L / 2^16 per range, 6e-4 here).
    let widened = |b: &SweptBox| {
        let m = 1e-3;
        SweptBox {
            lo: b.lo.map(|x| x - m),
            ext: b.ext.map(|e| e + 2.0 * m),
        }
    };
    let mut found = std::collections::BTreeMap::new();
    cols.for_each_pair(|i, j| *found.entry((i.min(j), i.max(j))).or_insert(0) += 1);
    let mut expected = 0;
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            if overlap(&boxes[i], &boxes[j]) {
                expected += 1;
                assert_eq!(found.get(&(i, j)), Some(&1), "pair {i} {j}");
            }
        }
    }
    for (&(i, j), &count) in &found {
        assert_eq!(count, 1, "pair {i} {j} reported {count} times");
        assert!(
            overlap(&widened(&boxes[i]), &boxes[j]),
            "pair {i} {j} reported, its boxes apart"
        );
    }
    assert!(expected > 200, "{expected} pairs");
    // Queries, with half of the boxes re-registered (random velocities: some boxes span
    // several cells, some wrap) and a third of those registered a second time (the first
    // registration's entries must then be gone). A query lists each slot once per entry
    // (its fill box, its latest registered box) whose box overlaps the query's: at least
    // once per exact overlap, at most once per overlap within a generous margin.
    let fill_boxes = boxes.clone();
    let mut registered: Vec<Option<SweptBox>> = vec![None; boxes.len()];
    for round in 0..2 {
        for s in (0..boxes.len()).filter(|s| s % 2 == 0 && (round == 0 || s % 3 == 0)) {
            let p = [0, 1, 2].map(|_| rnd() * length);
            let v = [0, 1, 2].map(|_| 4.0 * rnd() - 2.0);
            let b = SweptBox::new(p, v, 0.7 + 0.6 * rnd(), length);
            cols.register(s, registered[s].as_ref(), &b);
            registered[s] = Some(b);
        }
    }
    let mut multi_cell = 0;
    for i in 0..boxes.len() {
        let q = registered[i].unwrap_or(fill_boxes[i]);
        let mut out = Vec::new();
        cols.query(&q, &mut out);
        for j in (0..boxes.len()).filter(|&j| j != i) {
            let count = out.iter().filter(|&&k| k as usize == j).count();
            let own = [Some(fill_boxes[j]), registered[j]];
            let exact = own.iter().flatten().filter(|b| overlap(&q, b)).count();
            let loose = own
                .iter()
                .flatten()
                .filter(|b| overlap(&widened(&q), b))
                .count();
            assert!(
                (exact..=loose).contains(&count),
                "query {i} lists {j} {count} times, expected {exact}..={loose}"
            );
        }
        multi_cell += (q.ext[0] > length / 8.0) as usize;
    }
    assert!(multi_cell > 20, "{multi_cell} boxes longer than a cell");
}

/// The fill's layout against its definition, for a dense fill of random boxes (some wrapping,
/// some spanning two or three columns): each box has one entry in every column its y and z
/// ranges overlap (found here by brute force over the columns) and none elsewhere, every
/// column is sorted by lower x (grid step), every query-table bin holds exactly the entries
/// whose lower x step lies in it, each entry's ranges hold its box's, and each column's
/// largest extent is its entries' largest. Runs once without and once with a two-thread pool
/// (the same layout, entry for entry, with equal keys among them).
#[test]
fn fill_layout_matches_its_definition() {
    let (length, dims) = (36.0, 6);
    let mut rnd = uniform(123456789);
    let mut boxes: Vec<SweptBox> = (0..50_000)
        .map(|_| {
            let p = [0, 1, 2].map(|_| rnd() * length * 3.0 - length);
            let v = [0, 1, 2].map(|_| 6.0 * rnd() - 3.0);
            SweptBox::new(p, v, 1.0 + rnd(), length)
        })
        .collect();
    // Every 7th box of the second half a copy of one in the first: equal keys, whose order
    // (by slot) the sorts' stability decides, across the threads' chunks.
    let half = boxes.len() / 2;
    for s in (half..boxes.len()).step_by(7) {
        boxes[s] = boxes[s - half];
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let width = length / dims as f64;
    // Independent of the column walk: the columns whose side meets a range (periodic).
    let meets = |lo: f64, ext: f64, k: usize| {
        (-2..=2).any(|m| {
            let a = k as f64 * width + m as f64 * length;
            a <= lo + ext && lo <= a + width
        })
    };
    let mut layouts = Vec::new();
    for pool in [None, Some(&pool)] {
        let mut cols = BoxColumns::default();
        cols.layout(dims, length);
        cols.fill_boxes(&boxes, pool);
        assert!(
            cols.len() >= PARALLEL_MIN_ENTRIES,
            "too few entries for the pool"
        );
        // How many entries each slot has in each column.
        let nc = dims * dims;
        let mut count = vec![0u8; nc * boxes.len()];
        for c in 0..nc {
            for e in &cols.entries[cols.start[c] as usize..cols.start[c + 1] as usize] {
                count[c * boxes.len() + (e.tag & SLOT_MASK) as usize] += 1;
            }
        }
        let mut multi = 0;
        for (s, b) in boxes.iter().enumerate() {
            let ranges = [(b.lo[1], b.ext[1]), (b.lo[2], b.ext[2])];
            multi += ((0..dims)
                .filter(|&k| meets(ranges[0].0, ranges[0].1, k))
                .count()
                > 2) as usize;
            for c in 0..nc {
                let expected = meets(ranges[0].0, ranges[0].1, c % dims)
                    && meets(ranges[1].0, ranges[1].1, c / dims);
                // A box whose edge lies within two grid steps of a column's side may enter it
                // or not (its columns are its grid ranges').
                let near = 2.0 * length / GRID_STEPS;
                let edge = |k: usize, (lo, ext): (f64, f64)| {
                    (-2..=2).any(|m| {
                        let side = k as f64 * width + m as f64 * length;
                        (side - (lo + ext)).abs() < near || (side + width - lo).abs() < near
                    })
                };
                if !(edge(c % dims, ranges[0]) || edge(c / dims, ranges[1])) {
                    assert_eq!(
                        count[c * boxes.len() + s],
                        expected as u8,
                        "box {s} in column {c}"
                    );
                }
            }
        }
        assert!(multi > 50, "{multi} boxes over more than two columns in y");
        let row = QUERY_BINS + 1;
        for c in 0..dims * dims {
            let col = &cols.entries[cols.start[c] as usize..cols.start[c + 1] as usize];
            assert!(
                col.windows(2).all(|w| w[0].lo[0] <= w[1].lo[0]),
                "column {c} unsorted"
            );
            let table = &cols.bins[c * row..(c + 1) * row];
            assert_eq!((table[0], table[QUERY_BINS] as usize), (0, col.len()));
            for k in 0..QUERY_BINS {
                for e in &col[table[k] as usize..table[k + 1] as usize] {
                    // The bin as a fraction of the box length, from the step's value alone.
                    let bin = (e.lo[0] as f64 / GRID_STEPS * QUERY_BINS as f64).floor();
                    assert_eq!(
                        bin, k as f64,
                        "column {c}: an entry of bin {bin} in bin {k}"
                    );
                }
            }
            // Each entry's grid ranges hold its box's (the box's wrapped lower ends).
            let step = length / GRID_STEPS;
            for e in col {
                let b = &boxes[(e.tag & SLOT_MASK) as usize];
                for a in 0..3 {
                    // The box starts within a step above the entry's start (periodic) and
                    // ends within two below the entry's end.
                    let q0 = e.lo[a] as f64 * step;
                    let d = (b.lo[a] - q0).rem_euclid(length);
                    let over = e.ext[a] as f64 * step - (d + b.ext[a]);
                    assert!(d < step, "range {a} of {b:?} starts {d} above {e:?}");
                    assert!((0.0..2.0 * step).contains(&over), "{b:?} {e:?}: {over}");
                }
            }
            let ext = col.iter().fold(0, |m, e| m.max(e.ext[0]));
            assert_eq!(cols.col_ext_max[c], ext, "column {c}");
        }
        layouts.push((
            cols.start.clone(),
            cols.bins.clone(),
            cols.col_ext_max.clone(),
        ));
        let tags: Vec<u32> = cols.entries.iter().map(|e| e.tag).collect();
        layouts.last_mut().unwrap().0.extend(tags);
    }
    assert_eq!(layouts[0], layouts[1], "the pool changed the layout");
}

/// The fill's entries (from a particle's motion, unwrapped positions up to a few box lengths
/// away) hold the box [`SweptBox::new`] sweeps from the same motion: each range starts within
/// a step above the entry's start (periodic) and ends within two steps below its end; where
/// the two roundings agree, their columns ([`Grid::span`]) are those of the box's own entry.
#[test]
fn motion_entries_hold_their_boxes() {
    let (length, dims) = (29.0, 5);
    let grid = Grid::new(length, dims);
    let step = length / GRID_STEPS;
    let mut rnd = uniform(24681357);
    let mut same = 0;
    for s in 0..20_000 {
        let p = [0, 1, 2].map(|_| (rnd() - 0.5) * 8.0 * length);
        let v = [0, 1, 2].map(|_| 6.0 * rnd() - 3.0);
        let h = 0.1 + rnd();
        let e = grid.entry_of_motion(s, p, v, h);
        let b = SweptBox::new(p, v, h, length);
        for a in 0..3 {
            let q0 = e.lo[a] as f64 * step;
            let d = (b.lo[a] - q0).rem_euclid(length);
            let over = e.ext[a] as f64 * step - (d + b.ext[a]);
            assert!(d < step, "slot {s} axis {a}: {b:?} starts {d} above {e:?}");
            assert!(
                (0.0..2.0 * step).contains(&over),
                "slot {s} axis {a}: {over}"
            );
        }
        let own = grid.entry(s, &b);
        if (e.lo, e.ext) == (own.lo, own.ext) {
            same += 1;
            assert_eq!(grid.span(&e), grid.span(&own), "slot {s}: {e:?} {own:?}");
        }
        assert_eq!(e.tag, s as u32);
    }
    assert!(same > 15_000, "{same} entries as the box's own");
}
