//! Prediction: when will two particles touch, given their lazily streamed states.
//!
//! A particle's state between its events is `(pos, vel, t_loc)`: it is at `pos + vel (t - t_loc)`
//! at time t. The pair time is computed from the *canonical* base `t_ref = max(t_loc_i, t_loc_j)`
//! (the last moment either trajectory changed), never from the moment the prediction is made.
//! So the predicted time of a pair is a pure function of the two trajectories: re-predicting it
//! later, from the other particle, or in the brute-force reference engine gives the same bits.
//! That is what lets the tests demand the very same collision sequence from both engines.
//!
//! The periodic image is the one nearest *now* (the moment of prediction), not at `t_ref`, which
//! may lie long before, when the two were far apart and another image was nearest. A pair that
//! touches before the horizon is within `sigma + 4 D < L / 2` of each other now (each stays in its
//! skin D), so that image is unique; applied at `t_ref` as the same integer shift, it gives the
//! same bits as a minimum image taken there.

use crate::collision::contact_time_before;
use crate::geometry::{PeriodicBox, Vec3, axpy, sub};

/// Absolute contact time of slots i and j if it is before `horizon`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn pair_time(
    bbox: &PeriodicBox,
    pos_i: Vec3,
    vel_i: Vec3,
    t_i: f64,
    pos_j: Vec3,
    vel_j: Vec3,
    t_j: f64,
    now: f64,
    horizon: f64,
) -> Option<f64> {
    let t_ref = t_i.max(t_j);
    let ri = axpy(pos_i, vel_i, t_ref - t_i);
    let rj = axpy(pos_j, vel_j, t_ref - t_j);
    let d = sub(ri, rj);
    let dv = sub(vel_i, vel_j);
    let dr = bbox.shift_image(d, bbox.nearest_image(axpy(d, dv, now - t_ref)));
    contact_time_before(dr, dv, 1.0, horizon - t_ref).map(|dt| t_ref + dt)
}

/// Streams a particle to time `t`: the one place positions are advanced, shared by both engines.
#[inline(always)]
pub fn stream(pos: &mut Vec3, vel: Vec3, t_loc: &mut f64, t: f64) {
    *pos = axpy(*pos, vel, t - *t_loc);
    *t_loc = t;
}

/// [`pair_time`] for two particles both synchronised at `now` (every slot at the first
/// substep of a step, the hot path of a kicked run): the streaming terms vanish exactly, so
/// this gives the same bits with a third of the arithmetic.
#[inline(always)]
pub fn pair_time_synchronised(
    bbox: &PeriodicBox,
    pos_i: Vec3,
    vel_i: Vec3,
    pos_j: Vec3,
    vel_j: Vec3,
    now: f64,
    horizon: f64,
) -> Option<f64> {
    let dr = bbox.min_image(sub(pos_i, pos_j));
    let dv = sub(vel_i, vel_j);
    contact_time_before(dr, dv, 1.0, horizon - now).map(|dt| now + dt)
}
