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
    cols.fill(&boxes);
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
    // Queries, with half of the boxes re-registered as new boxes.
    for (s, b) in boxes.iter_mut().enumerate().filter(|(s, _)| s % 2 == 0) {
        let p = [0, 1, 2].map(|_| rnd() * length);
        *b = SweptBox::new(p, [1.0, -0.5, 0.3], 0.7, length);
        cols.register(s, None, b);
    }
    for i in 0..boxes.len() {
        let mut out = Vec::new();
        cols.query(&boxes[i], &mut out);
        let hits: std::collections::BTreeSet<usize> = out.iter().map(|&j| j as usize).collect();
        for j in 0..boxes.len() {
            if j != i && overlap(&boxes[i], &boxes[j]) {
                assert!(hits.contains(&j), "query {i} misses {j}");
            }
        }
    }
}
