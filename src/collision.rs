//! Collision algebra of smooth inelastic hard spheres: pure functions, no state.
//!
//! Units: mass m = 1, diameter sigma = 1 unless a `sigma` argument says otherwise.
//! Vocabulary follows DynamO: a *pair* is described by its relative position `dr = r_i - r_j`
//! (minimum image) and relative velocity `dv = v_i - v_j`; `b = dr . dv` is negative for an
//! approaching pair.

use crate::geometry::{Vec3, dot, norm2};

/// Time until two spheres moving on straight lines touch, or `None` if they never do.
///
/// `dr`, `dv`: relative position and velocity (i minus j); `sigma2`: squared contact distance.
///
/// Stable event detection (Bannerman, Lue and Woodcock, arXiv:1211.6718):
/// - a receding pair (`b >= 0`) gets no event, even if round-off left it slightly overlapping;
/// - an approaching pair already at or inside contact collides at once (`Some(0.0)`), so a pair
///   that round-off pushed inside contact is never lost and never collides twice;
/// - otherwise the smaller root of `|dr + dv t|^2 = sigma^2` is taken in the cancellation-free
///   form `t = (dr^2 - sigma^2) / (-b + sqrt(b^2 - dv^2 (dr^2 - sigma^2)))`, which keeps full
///   relative precision when `dr^2 - sigma^2` is tiny (grazing pairs near contact).
#[inline(always)]
pub fn contact_time(dr: Vec3, dv: Vec3, sigma2: f64) -> Option<f64> {
    let b = dot(dr, dv);
    if b >= 0.0 {
        return None;
    }
    let gap = norm2(dr) - sigma2;
    if gap <= 0.0 {
        return Some(0.0);
    }
    let v2 = norm2(dv);
    let disc = b * b - v2 * gap;
    if disc < 0.0 {
        return None;
    }
    Some(gap / (-b + disc.sqrt()))
}

/// The same test as [`contact_time`] but only reporting roots strictly before `horizon`.
///
/// This is the hot path of the predictor, and nearly every pair it sees misses. So it first
/// decides *whether* the root is before the horizon without a square root or a division:
/// with `s = sqrt(disc)`, `t < H` is `gap < H (s - b)`, i.e. `q = gap + H b < H s`, which holds
/// when `q <= 0` and otherwise iff `q^2 < H^2 disc`. The test is evaluated with a horizon
/// enlarged by 1e-9 (so round-off can only let a pair through, never drop one), and only
/// then is the root computed, exactly as in [`contact_time`], and compared with the true horizon.
/// Written with `&` rather than `&&`: the sign of `b` is a coin flip for neighbouring pairs, and
/// selects beat mispredicted branches.
#[inline(always)]
pub fn contact_time_before(dr: Vec3, dv: Vec3, sigma2: f64, horizon: f64) -> Option<f64> {
    let b = dot(dr, dv);
    let gap = norm2(dr) - sigma2;
    let disc = b * b - norm2(dv) * gap;
    let hl = horizon * (1.0 + 1e-9);
    let q = gap + hl * b;
    let maybe = (b < 0.0) & (disc >= 0.0) & ((q <= 0.0) | (q * q < hl * hl * disc));
    if !maybe {
        return None;
    }
    let t = if gap <= 0.0 {
        0.0
    } else {
        gap / (-b + disc.sqrt())
    };
    (t < horizon).then_some(t)
}

/// Velocity change of particle i in a collision: `v_i' = v_i + delta`, `v_j' = v_j - delta`.
///
/// `dr`: relative position at contact (i minus j, minimum image); `dv`: relative velocity;
/// `e`: normal coefficient of restitution. Physics.md: `delta = -(1 + e)/2 (n . g) n` with
/// `n = dr / |dr|`, `g = dv`. Written as `-(1+e)/2 (dr . dv) / dr^2 * dr` to avoid a square root.
#[inline(always)]
pub fn restitution_delta(dr: Vec3, dv: Vec3, e: f64) -> Vec3 {
    let s = -0.5 * (1.0 + e) * dot(dr, dv) / norm2(dr);
    [s * dr[0], s * dr[1], s * dr[2]]
}

/// Kinetic energy lost in one collision, `(1 - e^2)/4 (n . g)^2` (physics.md, m = 1).
#[inline]
pub fn energy_loss(dr: Vec3, dv: Vec3, e: f64) -> f64 {
    let b = dot(dr, dv);
    0.25 * (1.0 - e * e) * b * b / norm2(dr)
}

/// Apply a collision to the two velocities in place and return the energy dissipated.
#[inline(always)]
pub fn collide(vi: &mut Vec3, vj: &mut Vec3, dr: Vec3, e: f64) -> f64 {
    let dv = [vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]];
    let b = dot(dr, dv);
    let r2 = norm2(dr);
    let s = -0.5 * (1.0 + e) * b / r2;
    for k in 0..3 {
        vi[k] += s * dr[k];
        vj[k] -= s * dr[k];
    }
    0.25 * (1.0 - e * e) * b * b / r2
}

/// Time for a particle at offset `d` from its anchor, moving with velocity `v`, to reach
/// distance `radius` from the anchor (`|d| < radius` assumed; returns 0 if already outside).
///
/// This is the *escape* time of the engine's displacement guard. The positive root of
/// `|d + v t|^2 = radius^2` in the cancellation-free form.
#[inline]
pub fn escape_time(d: Vec3, v: Vec3, radius: f64) -> f64 {
    let v2 = norm2(v);
    if v2 == 0.0 {
        return f64::INFINITY;
    }
    let b = dot(d, v);
    let c = norm2(d) - radius * radius;
    if c >= 0.0 {
        return 0.0;
    }
    // Roots of v2 t^2 + 2 b t + c = 0 with c < 0: one positive, t = (-b + sqrt(b^2 - v2 c)) / v2.
    let q = (b * b - v2 * c).sqrt();
    if b <= 0.0 {
        (q - b) / v2
    } else {
        // Equivalent form without cancellation when b > 0.
        -c / (b + q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn head_on_contact_time_is_gap_over_speed() {
        let t = contact_time([3.0, 0.0, 0.0], [-2.0, 0.0, 0.0], 1.0).unwrap();
        assert_relative_eq!(t, 1.0, epsilon = 1e-15);
    }

    #[test]
    fn receding_and_missing_pairs_get_no_event() {
        assert!(contact_time([3.0, 0.0, 0.0], [2.0, 0.0, 0.0], 1.0).is_none());
        // Impact parameter 1.5 > sigma: passes by.
        assert!(contact_time([3.0, 1.5, 0.0], [-1.0, 0.0, 0.0], 1.0).is_none());
        // Overlapping but receding: no event.
        assert!(contact_time([0.9, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0).is_none());
        // Overlapping and approaching: at once.
        assert_eq!(
            contact_time([0.9, 0.0, 0.0], [-1.0, 0.0, 0.0], 1.0),
            Some(0.0)
        );
    }

    #[test]
    fn horizon_variant_agrees_with_plain_test() {
        let dr = [2.0, 0.7, -0.3];
        let dv = [-1.0, 0.1, 0.2];
        let t = contact_time(dr, dv, 1.0).unwrap();
        assert_eq!(contact_time_before(dr, dv, 1.0, t * 1.0001), Some(t));
        assert_eq!(contact_time_before(dr, dv, 1.0, t * 0.9999), None);
    }

    #[test]
    fn escape_time_reaches_radius() {
        let d = [0.1, -0.2, 0.05];
        let v = [0.3, 0.4, -1.0];
        let t = escape_time(d, v, 0.75);
        let p = [d[0] + v[0] * t, d[1] + v[1] * t, d[2] + v[2] * t];
        assert_relative_eq!(norm2(p).sqrt(), 0.75, epsilon = 1e-14);
        let t2 = escape_time([-0.1, 0.2, -0.05], v, 0.75);
        let p2 = [-0.1 + v[0] * t2, 0.2 + v[1] * t2, -0.05 + v[2] * t2];
        assert_relative_eq!(norm2(p2).sqrt(), 0.75, epsilon = 1e-14);
    }
}

/// The physical parameters that every engine shares (the event-driven engines and the DSMC),
/// apart from each engine's own tuning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics {
    /// Normal coefficient of restitution e, in (0, 1]. Default 1 (elastic).
    pub restitution: f64,
    /// Inelastic-collapse guard, one meaning for every event-driven engine: more than this many
    /// collisions per particle within one *substep*, where ~0.1 are expected, stops the run
    /// with an inelastic-collapse error. A substep is at most a mean free time: the
    /// synchronised and swept-box engines' own substeps (the synchronised near-list regime's
    /// call, a fraction of a mean free time), and for the free-flight engine, which has none,
    /// each mean free time of a call (its limit is `collapse_limit * N * max(1, omega_M h)`
    /// per call). The DSMC (the Boltzmann limit, no collapse) ignores it. Default 1000.
    pub collapse_limit: f64,
}

impl Physics {
    /// Restitution `e` and the default collapse guard.
    pub fn new(restitution: f64) -> Self {
        Self {
            restitution,
            ..Self::default()
        }
    }
}

impl Default for Physics {
    fn default() -> Self {
        Self {
            restitution: 1.0,
            collapse_limit: 1000.0,
        }
    }
}
