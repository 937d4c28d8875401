//! Invariants of the collision rule (physics.md), for arbitrary geometry and velocities.

use granular::collision::{collide, contact_time, energy_loss};
use granular::geometry::{Vec3, dot, norm2};
use proptest::prelude::*;

fn vec3(range: f64) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(-range..range)
}

fn unit_normal() -> impl Strategy<Value = Vec3> {
    vec3(1.0)
        .prop_filter("non-degenerate", |v| norm2(*v) > 1e-3)
        .prop_map(|v| {
            let s = 1.0 / norm2(v).sqrt();
            [v[0] * s, v[1] * s, v[2] * s]
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Momentum exact to round-off, energy loss (1 - e^2)/4 (n.g)^2, normal relative velocity
    /// reversed and scaled by e, tangential relative velocity unchanged.
    #[test]
    fn collision_invariants(n in unit_normal(), vi in vec3(10.0), vj in vec3(10.0), e in 0.0f64..=1.0) {
        let g = [vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]];
        let gn = dot(n, g);
        // Only approaching pairs collide; flip j's velocity relative to i if needed.
        prop_assume!(gn.abs() > 1e-6);
        let (vi, vj) = if gn < 0.0 { (vi, vj) } else { (vj, vi) };
        let g = [vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]];
        let gn = dot(n, g);
        let (mut a, mut b) = (vi, vj);
        let loss = collide(&mut a, &mut b, n, e);
        let scale = 1.0 + norm2(vi).sqrt() + norm2(vj).sqrt();
        for k in 0..3 {
            prop_assert!((a[k] + b[k] - vi[k] - vj[k]).abs() <= 1e-14 * scale * scale);
        }
        let ke = |x: Vec3, y: Vec3| 0.5 * (norm2(x) + norm2(y));
        let expected = 0.25 * (1.0 - e * e) * gn * gn;
        prop_assert!((ke(vi, vj) - ke(a, b) - expected).abs() <= 1e-12 * scale * scale);
        prop_assert!((loss - expected).abs() <= 1e-12 * scale * scale);
        prop_assert!((energy_loss(n, g, e) - expected).abs() <= 1e-12 * scale * scale);
        let g2 = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        prop_assert!((dot(n, g2) + e * gn).abs() <= 1e-12 * scale);
        for k in 0..3 {
            let t_before = g[k] - gn * n[k];
            let t_after = g2[k] - dot(n, g2) * n[k];
            prop_assert!((t_before - t_after).abs() <= 1e-12 * scale);
        }
    }

    /// The contact time puts the pair exactly at contact (to relative round-off) and no
    /// earlier time does: the distance at t is sigma and is decreasing there.
    #[test]
    fn contact_time_lands_on_contact(dr in vec3(20.0), dv in vec3(5.0)) {
        prop_assume!(norm2(dr) > 1.0 + 1e-6);
        if let Some(t) = contact_time(dr, dv, 1.0) {
            let r = [dr[0] + dv[0] * t, dr[1] + dv[1] * t, dr[2] + dv[2] * t];
            let scale = norm2(dr).sqrt() + norm2(dv).sqrt() * t;
            prop_assert!((norm2(r).sqrt() - 1.0).abs() <= 1e-12 * scale);
            prop_assert!(dot(r, dv) <= 1e-12 * scale * norm2(dv).sqrt());
        } else {
            // No root: the closest approach is beyond contact or the pair recedes.
            let b = dot(dr, dv);
            let v2 = norm2(dv);
            if b < 0.0 && v2 > 0.0 {
                let closest = norm2(dr) - b * b / v2;
                prop_assert!(closest >= 1.0 - 1e-12 * norm2(dr));
            }
        }
    }
}
