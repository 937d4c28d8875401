//! Where free cooling stays homogeneous: the shear instability of the homogeneous cooling state
//! (HCS), from Navier-Stokes hydrodynamics with the Boltzmann-Enskog transport coefficients
//! (docs/physics.md, "Free cooling and its instability").
//!
//! A transverse velocity mode of wavenumber k decays by viscosity at the rate nu k^2 (nu =
//! eta / (m n), the kinematic viscosity), while the thermal speed it is measured against decays
//! at zeta / 2 (dT/dt = -zeta T). The mode grows relative to the thermal motion where
//! `nu k^2 < zeta / 2`, and a periodic box of side L holds no such mode while its smallest
//! wavenumber 2 pi / L exceeds `k_c = sqrt(zeta / (2 nu))`: the HCS is stable for
//! `L < L_c = 2 pi / k_c`. The heat (clustering) mode goes unstable at longer wavelengths than
//! the shear mode, so `L_c` is the binding length.
//!
//! In the dilute limit (m = sigma = 1, d = 3) with eta_0 = 5 / (16 sqrt(pi)) sqrt(T) and the
//! reference frequency nu_0 = n T / eta_0 = (4/5) omega (omega the collision frequency), the
//! first-Sonine coefficients of Brey, Dufty, Kim and Santos (1998), a2 neglected, are
//! `zeta* = zeta / nu_0 = (5/12) (1 - e^2)` and `eta* = eta / eta_0 = 1 / (nu*_eta - zeta*/2)`
//! with `nu*_eta = (3 - e)(1 + e) / 4`. Then
//! `k_c = n sqrt((128 pi / 25) zeta* / eta*)`, independent of T (hard spheres have no energy
//! scale). At finite density the collision rate carries chi (Carnahan-Starling) and the
//! viscosity the elastic Enskog factor `E = (1 + 0.8 y + 0.7614 y^2) / chi`, y = (2 pi / 3) n
//! chi (Chapman and Cowling), so `L_c` scales by `sqrt(E / chi)`: 0.991 at n = 0.02, 0.971 at
//! n = 0.15 (the inelastic corrections to E are of order (1 - e) y: below 1% at n = 0.02).
//!
//! Check (physics.md): in the study's box, L = 292 at n = 0.02, free cooling is unstable for
//! e <= 0.9 (L_c = 209.6 at e = 0.8, 282.0 at e = 0.9) and stable at e = 0.95 (L_c = 389.4).

use std::f64::consts::PI;

use super::chi_carnahan_starling;

/// The HCS's reduced cooling rate zeta* = (5/12)(1 - e^2) (first Sonine, a2 neglected).
pub fn reduced_cooling_rate(e: f64) -> f64 {
    5.0 / 12.0 * (1.0 - e * e)
}

/// The HCS's reduced shear viscosity eta* = eta / eta_0 = 1 / (nu*_eta - zeta*/2) with
/// nu*_eta = (3 - e)(1 + e)/4 (Brey, Dufty, Kim and Santos 1998; 1 at e = 1).
pub fn reduced_shear_viscosity(e: f64) -> f64 {
    let nu_eta = (3.0 - e) * (1.0 + e) / 4.0;
    1.0 / (nu_eta - 0.5 * reduced_cooling_rate(e))
}

/// The elastic Enskog viscosity over the dilute one, (1 + 0.8 y + 0.7614 y^2) / chi with
/// y = (2 pi / 3) n chi (Chapman and Cowling).
pub fn enskog_viscosity_factor(density: f64) -> f64 {
    let chi = chi_carnahan_starling(density);
    let y = 2.0 * PI / 3.0 * density * chi;
    (1.0 + 0.8 * y + 0.7614 * y * y) / chi
}

/// The side L_c (diameters) of the largest periodic cube in which the homogeneous cooling
/// state at restitution e and number density n is stable against the shear instability
/// (module doc); infinite at e = 1.
pub fn shear_critical_length(e: f64, density: f64) -> f64 {
    let ratio = reduced_cooling_rate(e) / reduced_shear_viscosity(e);
    if ratio <= 0.0 {
        return f64::INFINITY;
    }
    let k_dilute = density * (128.0 * PI / 25.0 * ratio).sqrt();
    let scale = (enskog_viscosity_factor(density) / chi_carnahan_starling(density)).sqrt();
    2.0 * PI / k_dilute * scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// The physics.md statement: the study's box (N = 5e5 at n = 0.02, L = 292.4) is unstable
    /// for e <= 0.9 and stable at e = 0.95; and the elastic gas is stable in any box.
    #[test]
    fn the_study_box_is_unstable_up_to_e_0_9() {
        let l = (500_000.0f64 / 0.02).cbrt();
        for (e, unstable) in [(0.7, true), (0.8, true), (0.9, true), (0.95, false)] {
            let lc = shear_critical_length(e, 0.02);
            assert_eq!(l > lc, unstable, "e = {e}: L = {l:.1}, L_c = {lc:.1}");
        }
        assert!(shear_critical_length(1.0, 0.02).is_infinite());
    }

    /// The dilute formula by hand at e = 0.8 (zeta* = 0.15, nu*_eta = 0.99, eta* = 1/0.915),
    /// the density factor's limits, and L_c ~ 1 / n at low density.
    #[test]
    fn the_formula_by_hand() {
        assert_relative_eq!(reduced_cooling_rate(0.8), 0.15, epsilon = 1e-15);
        assert_relative_eq!(reduced_shear_viscosity(0.8), 1.0 / 0.915, epsilon = 1e-12);
        assert_relative_eq!(reduced_shear_viscosity(1.0), 1.0, epsilon = 1e-15);
        assert_relative_eq!(enskog_viscosity_factor(1e-9), 1.0, epsilon = 1e-8);
        let by_hand = 2.0 * PI / (1e-6 * (128.0 * PI / 25.0 * 0.15 * 0.915).sqrt());
        assert_relative_eq!(
            shear_critical_length(0.8, 1e-6),
            by_hand,
            max_relative = 1e-6
        );
        let (a, b) = (
            shear_critical_length(0.8, 0.001),
            shear_critical_length(0.8, 0.002),
        );
        assert_relative_eq!(a / b, 2.0, max_relative = 1e-3);
        assert_relative_eq!(shear_critical_length(0.8, 0.02), 209.6, max_relative = 5e-4);
    }
}
