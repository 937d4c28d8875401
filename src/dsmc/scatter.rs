//! The collision of an accepted pair: its impact direction from its scattering words and the
//! restitution rule in closed form, on slots of velocities or the tiers' records.

use crate::geometry::{Vec3, norm2};
use crate::philox;
use crate::stages::kick::centered_uniform_f32;
use crate::stages::normal::sincos_turns;

/// A slot of velocities: a velocity, or the tiers' record holding one.
pub(super) trait Slot {
    fn vel(&mut self) -> &mut Vec3;
}

impl Slot for Vec3 {
    #[inline(always)]
    fn vel(&mut self) -> &mut Vec3 {
        self
    }
}

/// Collide the accepted pair of slots i and j (relative velocity `g = v_i - v_j`,
/// `g2 = |g|^2`): the impact direction through its elastic image, `omega_hat` uniform on the
/// sphere from the scattering words `ws` of its attempt (z uniform in [-1, 1), azimuth
/// 2 pi C), n_hat along `dr = g - |g| omega_hat`, then the MD's restitution rule
/// ([`crate::collision::collide`]) `v_i -= (1 + e)/2 (n_hat . g) n_hat`, `v_j += ...`, in closed form:
/// with `|omega_hat| = 1`, `dr . g = |dr|^2 / 2`, so the change is `-(1 + e)/4 dr` and the
/// energy lost `(1 - e^2)/4 (n_hat . g)^2 = (1 - e^2)/16 |dr|^2`, without the rule's dot
/// product and division on the collision's chain of latencies. Adds the energy lost to `lost`;
/// returns the two new speeds squared (both 0 if `dr` vanished and nothing changed). The
/// velocities are collided as values and stored once: the new speeds are computed from
/// registers, not reloaded from the stores just made (a reload wider than the stores cannot be
/// forwarded and stalls).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn scatter<T: Slot>(
    vel: &mut [T],
    i: usize,
    j: usize,
    g: Vec3,
    g2: f64,
    ws: [u32; 2],
    e: f64,
    lost: &mut f64,
) -> [f64; 2] {
    let z = 2.0 * philox::centered_uniform(ws[0]);
    let (s, c) = sincos_turns(centered_uniform_f32(ws[1]));
    let (s, c) = (f64::from(s), f64::from(c));
    // The f32 sine and cosine have `s^2 + c^2 = 1 + eps` with eps ~ 1e-7 only; the closed form
    // needs `|omega_hat| = 1` to f64 rounding (else an elastic collision would change the
    // energy by 1e-7 of it), so the azimuth's circle is renormalised by `1 / sqrt(1 + eps)` to
    // O(eps^3) = 1e-21, a polynomial rather than a division and a square root (the divider was
    // the collision's busiest unit).
    let eps = s * s + c * c - 1.0;
    let rho = (1.0 - z * z).max(0.0).sqrt() * (1.0 - eps * (0.5 - 0.375 * eps));
    let gm = g2.sqrt();
    let omega = [rho * c, rho * s, z];
    let dr = [
        g[0] - gm * omega[0],
        g[1] - gm * omega[1],
        g[2] - gm * omega[2],
    ];
    let d2 = norm2(dr);
    if d2.is_nan() || d2 <= 0.0 {
        return [0.0; 2];
    }
    let q = 0.25 * (1.0 + e);
    let (si, sj) = two_slots(vel, i, j);
    let (vi, vj) = (si.vel(), sj.vel());
    let (mut a, mut b) = (*vi, *vj);
    for k in 0..3 {
        a[k] -= q * dr[k];
        b[k] += q * dr[k];
    }
    *lost += (1.0 - e * e) / 16.0 * d2;
    (*vi, *vj) = (a, b);
    [norm2(a), norm2(b)]
}

/// The elements i and j (distinct) of `x`, as two disjoint references.
#[inline(always)]
pub(super) fn two_slots<T>(x: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    assert!(i != j && i.max(j) < x.len(), "a pair of two slots");
    let p = x.as_mut_ptr();
    // SAFETY: i and j are distinct elements of `x` (asserted): two disjoint references, taken
    // without the branch of `split_at_mut`'s order (the order is random here).
    unsafe { (&mut *p.add(i), &mut *p.add(j)) }
}

/// `v_i - v_j`.
#[inline(always)]
pub(super) fn collision_g(vel: &[Vec3], i: usize, j: usize) -> Vec3 {
    crate::geometry::sub(vel[i], vel[j])
}
