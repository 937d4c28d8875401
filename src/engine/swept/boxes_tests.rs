//! Unit tests of the swept boxes' columns: pairs and queries against brute force.
use super::*;

/// Random boxes: `for_each_pair` reports exactly the pairs whose boxes overlap in x and
/// share a column, once each; `query` finds every box overlapping the query (brute force).
#[test]
fn pairs_and_queries_match_brute_force() {
    let length = 20.0;
    let mut x = 987654321u64;
    let mut rnd = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut boxes = Vec::new();
    for _ in 0..400 {
        let p = [0, 1, 2].map(|_| rnd() * length * 3.0 - length);
        let v = [0, 1, 2].map(|_| 4.0 * rnd() - 2.0);
        boxes.push(SweptBox::new(p, v, 1.0, length));
    }
    let mut cols = BoxColumns::default();
    cols.layout(8, length);
    cols.fill(&boxes, None);
    // Independent of `arcs_overlap`: some periodic image of one interval meets the other.
    let meets = |a: f64, ea: f64, b: f64, eb: f64| {
        (-2..=2).any(|k| {
            let b = b + k as f64 * length;
            b <= a + ea && a <= b + eb
        })
    };
    let overlap =
        |a: &SweptBox, b: &SweptBox| (0..3).all(|k| meets(a.lo[k], a.ext[k], b.lo[k], b.ext[k]));
    let mut found = std::collections::BTreeMap::new();
    cols.for_each_pair(|i, j| {
        if boxes[i].overlaps_yz(&boxes[j], length) {
            *found.entry((i.min(j), i.max(j))).or_insert(0) += 1;
        }
    });
    let mut expected = 0;
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            if overlap(&boxes[i], &boxes[j]) {
                expected += 1;
                assert_eq!(found.get(&(i, j)), Some(&1), "pair {i} {j}");
            }
        }
    }
    assert_eq!(found.len(), expected);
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
    let widened = |b: &SweptBox| {
        let m = 1e-3;
        SweptBox {
            lo: b.lo.map(|x| x - m),
            ext: b.ext.map(|e| e + 2.0 * m),
        }
    };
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
