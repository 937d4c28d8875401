//! `granular theory` against physics.md's reference values, to every printed digit.

use std::process::Command;

fn granular(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .output()
        .expect("running granular");
    assert!(
        out.status.success(),
        "granular {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

fn round5(x: f64) -> f64 {
    (x * 1e5).round() / 1e5
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// physics.md "Reference values": e, T_ss, collisions per particle per unit time, white-noise
/// a2..a5, HCS a2..a5.
type Row = (f64, f64, f64, [f64; 4], [f64; 4]);
const ROWS: [Row; 4] = [
    (
        0.80,
        0.02837,
        0.02454,
        [-0.00946, -0.00345, -0.00092, -0.00024],
        [-0.01432, -0.00529, -0.00148, -0.00040],
    ),
    (
        0.85,
        0.03376,
        0.02677,
        [-0.01218, -0.00346, -0.00082, -0.00019],
        [-0.01688, -0.00506, -0.00127, -0.00031],
    ),
    (
        0.90,
        0.04346,
        0.03037,
        [-0.01252, -0.00309, -0.00068, -0.00016],
        [-0.01579, -0.00421, -0.00099, -0.00025],
    ),
    (
        0.95,
        0.06777,
        0.03792,
        [-0.00919, -0.00207, -0.00049, -0.00014],
        [-0.01042, -0.00250, -0.00063, -0.00020],
    ),
];

fn check(line: &str, row: &Row) {
    let (e, t_ss, omega, wn, hcs) = *row;
    let v: serde_json::Value = serde_json::from_str(line).expect("a JSON line");
    assert_eq!(v["e"].as_f64(), Some(e));
    let w = &v["white_noise"];
    assert_eq!(round5(w["T_ss"].as_f64().unwrap()), t_ss, "T_ss at e = {e}");
    assert_eq!(
        round5(w["collision_frequency"].as_f64().unwrap()),
        omega,
        "collision frequency at e = {e}"
    );
    let a: Vec<f64> = numbers(&w["a"]).into_iter().map(round5).collect();
    assert_eq!(a, wn, "white-noise a2..a5 at e = {e}");
    let a: Vec<f64> = numbers(&v["hcs"]["a"]).into_iter().map(round5).collect();
    assert_eq!(a, hcs, "HCS a2..a5 at e = {e}");
}

#[test]
fn theory_e08_reproduces_physics_md() {
    let out = granular(&["theory", "--e", "0.8", "--json"]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 1, "{out}");
    check(lines[0], &ROWS[0]);
    // The HCS's shear-instability length in the study's box (src/theory/instability.rs).
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    let lc = v["hcs"]["shear_critical_length"].as_f64().unwrap();
    assert!((lc - 209.6).abs() < 0.05, "L_c = {lc}");
    // The text table prints the same digits.
    let text = granular(&["theory", "--e", "0.8"]);
    let row = text
        .lines()
        .find(|l| l.starts_with("| 0.8 |"))
        .unwrap_or_else(|| panic!("no e = 0.8 row in\n{text}"));
    assert_eq!(
        row,
        "| 0.8 | 0.02837 | 0.02454 | -0.00946 | -0.00345 | -0.00092 | -0.00024 | -0.01432 | -0.00529 | -0.00148 | -0.00040 | 209.6 |"
    );
}

#[test]
fn theory_all_reference_e_and_the_study_scene() {
    let flags = granular(&["theory", "--e", "0.8,0.85,0.9,0.95", "--json"]);
    let scene = granular(&["theory", "study", "--json"]);
    for out in [flags, scene] {
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines.len(), 4, "{out}");
        for line in lines {
            let v: serde_json::Value = serde_json::from_str(line).expect("a JSON line");
            let e = v["e"].as_f64().expect("e");
            let row = ROWS
                .iter()
                .find(|r| r.0 == e)
                .unwrap_or_else(|| panic!("e = {e} not a reference row"));
            check(line, row);
        }
    }
}

/// `--nonlinear` adds the hierarchy without its linearisation: in the JSON as `nonlinear`
/// (absent without the flag), in the text as a second table of the same numbers; the linear
/// values stay as they were. Its a_k lie within a2^2 (2e-4 at e = 0.8) of the linear ones and
/// differ from them (the products a_k a_l are of that order; src/theory/nonlinear.rs tests
/// the quadrature against the exact linear coefficients).
#[test]
fn theory_nonlinear_adds_a_second_solution() {
    let plain = granular(&["theory", "--e", "0.8", "--json"]);
    assert!(!plain.contains("nonlinear"), "{plain}");
    let out = granular(&["theory", "--e", "0.8", "--json", "--nonlinear"]);
    check(out.trim(), &ROWS[0]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let text = granular(&["theory", "--e", "0.8", "--nonlinear"]);
    for (state, key) in [("white_noise", "a"), ("hcs", "a")] {
        let linear = numbers(&v[state][key]);
        let nonlinear = numbers(&v["nonlinear"][state]["a"]);
        // e = 0.8: the Sonine series has converged (K = 7 and 8 within 2e-6).
        let k_change = v["nonlinear"][state]["k7_to_k8"].as_f64().unwrap();
        assert!(
            k_change > 0.0 && k_change < 2e-6,
            "{state}: K 7-8 {k_change}"
        );
        assert_eq!(nonlinear.len(), 4);
        let a2sq = linear[0] * linear[0];
        for (k, (l, n)) in linear.iter().zip(&nonlinear).enumerate() {
            assert!((n - l).abs() < a2sq, "{state} a{}: {n} against {l}", k + 2);
            assert!(n != l, "{state} a{}: no change", k + 2);
        }
    }
    let row = text
        .lines()
        .filter(|l| l.starts_with("| 0.8 |"))
        .nth(1)
        .unwrap_or_else(|| panic!("no second e = 0.8 row in\n{text}"));
    let hcs = numbers(&v["nonlinear"]["hcs"]["a"]);
    assert!(row.contains(&format!("| {:.6} |", hcs[3])), "{row}");
}
