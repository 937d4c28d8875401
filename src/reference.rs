//! The brute-force reference engine, for tests only: every pair, every event, no cells, no
//! queue, no skins. It shares with the fast engine only the two one-line primitives
//! [`pair_time`] and [`stream`] and the collision rule, so the two must agree event for event.

use crate::collision::collide;
use crate::engine::CollisionRecord;
use crate::engine::predict::{pair_time, stream};
use crate::geometry::{axpy, norm2, sub};
use crate::state::State;

#[derive(Debug, Default)]
pub struct ReferenceEngine {
    /// Coefficient of restitution e.
    pub restitution: f64,
    /// Every collision processed.
    pub log: Vec<CollisionRecord>,
}

impl ReferenceEngine {
    pub fn new(restitution: f64) -> Self {
        Self {
            restitution,
            log: Vec::new(),
        }
    }

    /// Advance from `state.time` to `state.time + h`: find the earliest collision of all pairs,
    /// execute it, repeat; then stream everyone to the end and wrap.
    ///
    /// Each search looks ahead only a window in which no pair can move by more than
    /// `L / 2 - sigma` relative to the other, so the image nearest now is the only one that can
    /// touch; an empty window moves `now` on without touching any particle.
    pub fn advance(&mut self, state: &mut State, h: f64) {
        let n = state.len();
        let t_final = state.time + h;
        let mut t_loc = vec![state.time; n];
        let mut now = state.time;
        loop {
            let v_max = state
                .vel
                .iter()
                .map(|v| norm2(*v))
                .fold(0.0, f64::max)
                .sqrt();
            let window = 0.9 * (0.5 * state.bbox.length - 1.0) / (2.0 * v_max);
            let horizon = t_final.min(now + window);
            let mut best = (horizon, usize::MAX, usize::MAX);
            for i in 0..n {
                for j in i + 1..n {
                    let (pi, vi, ti) = (state.pos[i], state.vel[i], t_loc[i]);
                    let (pj, vj, tj) = (state.pos[j], state.vel[j], t_loc[j]);
                    if let Some(t) = pair_time(&state.bbox, pi, vi, ti, pj, vj, tj, now, best.0) {
                        let t = t.max(now);
                        if t < best.0 {
                            best = (t, i, j);
                        }
                    }
                }
            }
            let (t, i, j) = best;
            if i == usize::MAX {
                if horizon >= t_final {
                    break;
                }
                now = horizon;
                continue;
            }
            now = t;
            let (vi, vj) = (state.vel[i], state.vel[j]);
            stream(&mut state.pos[i], vi, &mut t_loc[i], t);
            stream(&mut state.pos[j], vj, &mut t_loc[j], t);
            let dr = state.bbox.min_image(sub(state.pos[i], state.pos[j]));
            let (mut a, mut b) = (vi, vj);
            state.energy_dissipated += collide(&mut a, &mut b, dr, self.restitution);
            state.vel[i] = a;
            state.vel[j] = b;
            state.collisions += 1;
            self.log
                .push(CollisionRecord::new(t, state.id[i], state.id[j]));
        }
        let bbox = state.bbox;
        for ((p, v), t) in state.pos.iter_mut().zip(&state.vel).zip(&t_loc) {
            *p = bbox.wrap(axpy(*p, *v, t_final - t));
        }
        state.time = t_final;
    }
}
