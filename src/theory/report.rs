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

/// a2..a5 of the hierarchy without its linearisation ([`super::nonlinear`]).
#[derive(Clone, Debug, Serialize)]
pub struct NonlinearTheory {
    /// White-noise heating.
    pub white_noise: [f64; 4],
    /// The homogeneous cooling state.
    pub hcs: [f64; 4],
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
    let a = |state| {
        let a = nonlinear_hierarchy(&moments, e, state, K_MAX);
        [a[0], a[1], a[2], a[3]]
    };
    NonlinearTheory {
        white_noise: a(State::WhiteNoise),
        hcs: a(State::Hcs),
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
        "Sonine hierarchy (K = {K_MAX}) with the products a_k a_l (k, l <= {}) and the balance kept whole\n\
         | e | a2 | a3 | a4 | a5 | a2 HCS | a3 HCS | a4 HCS | a5 HCS |\n\
         |---|---|---|---|---|---|---|---|---|",
        super::nonlinear::QUADRATIC_K
    )
}

/// One row of the nonlinear table, to 6 decimals (its differences from the linear values are
/// of order 1e-5).
pub fn nonlinear_text(e: f64, n: &NonlinearTheory) -> String {
    let a = |v: &[f64; 4]| {
        v.iter()
            .map(|x| format!("{x:.6}"))
            .collect::<Vec<_>>()
            .join(" | ")
    };
    format!("| {e} | {} | {} |", a(&n.white_noise), a(&n.hcs))
}
