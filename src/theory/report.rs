//! What `granular theory` prints: the kinetic-theory values of a heated gas at given e, from
//! the linearised Sonine hierarchy (K = 8) for white noise and for the HCS.

use serde::Serialize;

use super::nonlinear::{collisional_moments, nonlinear_hierarchy};
use super::{
    K_MAX, State, collision_frequency, heating_rate, shear_critical_length, sonine_hierarchy,
    steady_temperature,
};
use crate::noise::NoiseLaw;

/// The gas and thermostat the energy balance needs.
#[derive(Clone, Copy, Debug)]
pub struct Gas {
    /// Number density n.
    pub density: f64,
    /// Kick rate r of the thermostat.
    pub r: f64,
    /// Number of particles N (the centre-of-mass share of the heating is 1/N).
    pub n: usize,
    /// Law of the kicks xi.
    pub noise: NoiseLaw,
}

impl Default for Gas {
    /// The study's gas: n = 0.02, r = 0.001, N = 500000, uniform xi.
    fn default() -> Self {
        Gas {
            density: 0.02,
            r: 0.001,
            n: 500_000,
            noise: NoiseLaw::Uniform,
        }
    }
}

/// White-noise values: a2..a5, T_ss and the collision frequency at T_ss.
#[derive(Clone, Debug, Serialize)]
pub struct WhiteNoiseTheory {
    /// a2..a5 of the hierarchy.
    pub a: [f64; 4],
    /// Energy balance with the hierarchy's a2, a3.
    #[serde(rename = "T_ss")]
    pub t_ss: f64,
    /// Enskog collision frequency per particle at T_ss, omega_M (1 - a2/16).
    pub collision_frequency: f64,
}

/// HCS values: a2..a5, and the largest box in which the state is homogeneous.
#[derive(Clone, Debug, Serialize)]
pub struct HcsTheory {
    /// a2..a5 of the hierarchy.
    pub a: [f64; 4],
    /// L_c (diameters): free cooling at this e and n stays homogeneous in a periodic cube of
    /// side L < L_c; shear modes grow in a larger one ([`super::instability`]).
    pub shear_critical_length: f64,
}

/// One state's solution without the linearisation ([`super::nonlinear`]).
#[derive(Clone, Debug, Serialize)]
pub struct NonlinearState {
    /// a2..a5 (NaN, `null` in JSON, where Newton's method found no solution).
    pub a: [f64; 4],
    /// The truncation's size: the largest change of a2..a5 from K = 7 to K = 8 (1e-6 at
    /// e = 0.8, 1e-4 at e = 0.6, where the Sonine series converges slowly).
    pub k7_to_k8: f64,
}

/// The hierarchy without its linearisation at one e.
#[derive(Clone, Debug, Serialize)]
pub struct NonlinearTheory {
    /// White-noise heating.
    pub white_noise: NonlinearState,
    /// The homogeneous cooling state.
    pub hcs: NonlinearState,
}

/// One line of `granular theory --json`.
#[derive(Clone, Debug, Serialize)]
pub struct TheoryRow {
    /// Coefficient of restitution.
    pub e: f64,
    /// The heated gas.
    pub white_noise: WhiteNoiseTheory,
    /// The homogeneous cooling state.
    pub hcs: HcsTheory,
    /// With `--nonlinear`: the a_k with the quadratic terms (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonlinear: Option<NonlinearTheory>,
}

/// [`NonlinearTheory`] at restitution `e` (one quadrature, about 0.5 s).
pub fn nonlinear_row(e: f64) -> NonlinearTheory {
    let moments = collisional_moments(e);
    let solve = |state, k| nonlinear_hierarchy(&moments, e, state, k);
    let one = |state| {
        let (k8, k7) = (solve(state, K_MAX), solve(state, K_MAX - 1));
        let a = k8
            .as_ref()
            .map_or([f64::NAN; 4], |a| [a[0], a[1], a[2], a[3]]);
        let k7_to_k8 = match (&k8, &k7) {
            (Some(a), Some(b)) => (0..4).fold(0.0f64, |m, k| m.max((a[k] - b[k]).abs())),
            _ => f64::NAN,
        };
        NonlinearState { a, k7_to_k8 }
    };
    NonlinearTheory {
        white_noise: one(State::WhiteNoise),
        hcs: one(State::Hcs),
    }
}

/// The theory of `gas` at restitution `e`.
pub fn theory_row(e: f64, gas: &Gas) -> TheoryRow {
    let wn = sonine_hierarchy(e, State::WhiteNoise, K_MAX).a2_to_a5();
    let hcs = sonine_hierarchy(e, State::Hcs, K_MAX).a2_to_a5();
    let heating = heating_rate(gas.r, gas.n, gas.noise);
    let t_ss = steady_temperature(gas.density, e, heating, wn[0], wn[1]);
    TheoryRow {
        e,
        white_noise: WhiteNoiseTheory {
            a: wn,
            t_ss,
            collision_frequency: collision_frequency(gas.density, t_ss, wn[0]),
        },
        hcs: HcsTheory {
            a: hcs,
            shear_critical_length: shear_critical_length(e, gas.density),
        },
        nonlinear: None,
    }
}

/// The header of the text table of [`theory_text`].
pub fn theory_header(gas: &Gas) -> String {
    format!(
        "Sonine hierarchy (K = {K_MAX}); energy balance for n = {}, r = {}, N = {}, {:?} xi\n\
         | e | T_ss | coll/particle/time | a2 | a3 | a4 | a5 | a2 HCS | a3 HCS | a4 HCS | a5 HCS | HCS L_c |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|",
        gas.density, gas.r, gas.n, gas.noise
    )
}

/// One row of the text table, every number to 5 decimals (the digits physics.md prints).
pub fn theory_text(row: &TheoryRow) -> String {
    let a = |v: &[f64; 4]| {
        v.iter()
            .map(|x| format!("{x:.5}"))
            .collect::<Vec<_>>()
            .join(" | ")
    };
    format!(
        "| {} | {:.5} | {:.5} | {} | {} | {:.1} |",
        row.e,
        row.white_noise.t_ss,
        row.white_noise.collision_frequency,
        a(&row.white_noise.a),
        a(&row.hcs.a),
        row.hcs.shear_critical_length
    )
}

/// The header of the text table of [`nonlinear_text`].
pub fn nonlinear_header() -> String {
    format!(
        "Sonine hierarchy (K = {K_MAX}) with the products a_k a_l (k, l <= {}) and the balance kept whole; \
         K 7-8: the largest change of a2..a5 from K = 7 to 8 (the truncation's size)\n\
         | e | a2 | a3 | a4 | a5 | K 7-8 | a2 HCS | a3 HCS | a4 HCS | a5 HCS | K 7-8 HCS |\n\
         |---|---|---|---|---|---|---|---|---|---|---|",
        super::nonlinear::QUADRATIC_K
    )
}

/// One row of the nonlinear table, to 6 decimals (its differences from the linear values are
/// of order 1e-5); "-" where no solution was found.
pub fn nonlinear_text(e: f64, n: &NonlinearTheory) -> String {
    let or_dash = |x: f64, text: String| if x.is_finite() { text } else { "-".into() };
    let state = |s: &NonlinearState| {
        let a: Vec<String> = s.a.iter().map(|&x| or_dash(x, format!("{x:.6}"))).collect();
        let k = s.k7_to_k8;
        format!("{} | {}", a.join(" | "), or_dash(k, format!("{k:.0e}")))
    };
    format!("| {e} | {} | {} |", state(&n.white_noise), state(&n.hcs))
}
