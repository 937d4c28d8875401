//! Kinetic-theory reference values (Enskog-Boltzmann, d = 3, m = sigma = 1): physics.md.

use std::f64::consts::PI;

use crate::noise::NoiseLaw;

pub mod hierarchy;
pub mod instability;
pub mod nonlinear;
mod quadrature;
pub mod report;

pub use hierarchy::{
    Hierarchy, K_MAX, State, hcs_sonine, sonine_hierarchy, sonine_hierarchy_scaled,
    white_noise_sonine,
};
pub use instability::shear_critical_length;

/// Carnahan-Starling pair correlation at contact, chi = (1 - phi/2) / (1 - phi)^3.
pub fn chi_carnahan_starling(density: f64) -> f64 {
    let phi = PI * density / 6.0;
    (1.0 - 0.5 * phi) / (1.0 - phi).powi(3)
}

/// Maxwellian collision frequency per particle, omega_M = 4 sqrt(pi) n chi sqrt(T).
pub fn omega_maxwell(density: f64, temperature: f64) -> f64 {
    4.0 * PI.sqrt() * density * chi_carnahan_starling(density) * temperature.sqrt()
}

/// The Enskog collision rate of `n_particles` particles at number density `density`, per unit
/// mean relative speed <|g|>: the N (N - 1) / 2 pairs, each colliding at `pi chi g / V` (sigma =
/// 1, V = N / n), so `(N - 1) pi n chi / 2` (the DSMC's attempt rate per unit bound, the
/// molecular-chaos probe's prediction).
pub fn enskog_pair_rate(n_particles: usize, density: f64) -> f64 {
    0.5 * (n_particles as f64 - 1.0) * PI * density * chi_carnahan_starling(density)
}

/// Collision frequency per particle with the first Sonine correction, omega_M (1 - a2/16).
pub fn collision_frequency(density: f64, temperature: f64, a2: f64) -> f64 {
    omega_maxwell(density, temperature) * (1.0 - a2 / 16.0)
}

/// Cooling rate zeta = (1 - e^2)/3 omega_M (1 + 3 a2/16 + a3/64), so dT/dt = -zeta T.
pub fn cooling_rate(density: f64, temperature: f64, e: f64, a2: f64, a3: f64) -> f64 {
    (1.0 - e * e) / 3.0 * omega_maxwell(density, temperature) * (1.0 + 3.0 * a2 / 16.0 + a3 / 64.0)
}

/// Temperature loss per collision per particle in a cooling gas: d ln T / d tau.
/// With tau counted per particle, d tau/dt is the collision frequency, so this is
/// -zeta / omega = -(1 - e^2)/3 (1 + 3 a2/16 + a3/64) / (1 - a2/16).
pub fn haff_rate_per_collision(e: f64, a2: f64, a3: f64) -> f64 {
    -(1.0 - e * e) / 3.0 * (1.0 + 3.0 * a2 / 16.0 + a3 / 64.0) / (1.0 - a2 / 16.0)
}

/// Heating rate of the study's thermostat: each kick adds `r dt / 12` to `<v_x^2>`, less the
/// centre-of-mass share, so dT/dt = r Var(xi) (1 - 1/N): (r/12)(1 - 1/N) for the uniform and
/// the matched xi, 12x that for the unit Gaussian.
pub fn heating_rate(r: f64, n: usize, noise: NoiseLaw) -> f64 {
    r * noise.variance() * (1.0 - 1.0 / n as f64)
}

/// Steady-state temperature from the energy balance heating = zeta T, solved for T.
pub fn steady_temperature(density: f64, e: f64, heating: f64, a2: f64, a3: f64) -> f64 {
    let k = (1.0 - e * e) / 3.0 * omega_maxwell(density, 1.0) * (1.0 + 3.0 * a2 / 16.0 + a3 / 64.0);
    (heating / k).powf(2.0 / 3.0)
}

/// <c^2k> of the Maxwellian, Gamma(k + 3/2) / Gamma(3/2): 3/2, 15/4, 105/8, 945/16, 10395/32.
pub fn maxwell_moment(k: u32) -> f64 {
    (1..=k).map(|j| j as f64 + 0.5).product()
}

/// First-Sonine a2 of white-noise heating (van Noije and Ernst 1998).
pub fn a2_white_noise_first_sonine(e: f64) -> f64 {
    16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (241.0 - 177.0 * e + 30.0 * e * e - 30.0 * e.powi(3))
}

/// Brilliantov-Poschel a2, a3 of the homogeneous cooling state (the study's formula); the same
/// as [`sonine_hierarchy`] truncated at K = 3 for the HCS.
pub fn hcs_brilliantov_poschel(e: f64) -> (f64, f64) {
    let p = |c: &[f64]| c.iter().rev().fold(0.0, |acc, &x| acc * e + x);
    let c = p(&[
        214357.0, -172458.0, 112155.0, 25716.0, -4410.0, -84480.0, 34800.0, -5600.0, 2800.0,
    ]);
    let a2 = -16.0 / c
        * p(&[
            -1623.0, 1934.0, 895.0, -364.0, 3510.0, -7424.0, 3312.0, -480.0, 240.0,
        ]);
    let a3 = -128.0 / c
        * p(&[
            217.0, -386.0, -669.0, 1548.0, 154.0, -1600.0, 816.0, -160.0, 80.0,
        ]);
    (a2, a3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn physics_md_values() {
        assert_relative_eq!(chi_carnahan_starling(0.02), 1.026682, epsilon = 1e-6);
        assert_relative_eq!(maxwell_moment(5), 10395.0 / 32.0);
        let (a2, a3) = hcs_brilliantov_poschel(0.8);
        assert_relative_eq!(a2, -0.01408, epsilon = 1e-5);
        assert_relative_eq!(a3, -0.00473, epsilon = 1e-5);
        assert_relative_eq!(a2_white_noise_first_sonine(0.8), -0.00868, epsilon = 1e-5);
        for (e, t_ss) in [
            (0.80, 0.02837),
            (0.85, 0.03376),
            (0.90, 0.04346),
            (0.95, 0.06777),
        ] {
            let a = white_noise_sonine(e);
            let t = steady_temperature(
                0.02,
                e,
                heating_rate(0.001, 500_000, NoiseLaw::Uniform),
                a[0],
                0.0,
            );
            assert_relative_eq!(t, t_ss, max_relative = 2e-4);
        }
    }
}
