//! The attempt-by-attempt DSMC loop: the reference of the batched paths (`batched.rs`,
//! `continuum.rs`; `Dsmc::sequential` forces it), the module doc of `mod.rs` in its plainest
//! form.

use super::{Dsmc, Majorant, PairRule, collision_g, scatter, wiener};
use crate::geometry::norm2;
use crate::philox::{self, Stream};
use crate::state::State;

impl Dsmc {
    /// The attempt-by-attempt loop to `t_end` from the bound `v_bound` (the reference of the
    /// batched paths, and the continuum thermostat's where `sequential` is set).
    #[inline(always)]
    pub(super) fn advance_sequential(
        &mut self,
        state: &mut State,
        t_end: f64,
        per_bound: f64,
        v_bound: f64,
    ) {
        let e = self.config.physics.restitution;
        let mut m = Majorant::new(v_bound, per_bound);
        let mut t = state.time;
        let vel = &mut state.vel;
        loop {
            let (batch, k) = self.next_attempt(vel, PairRule::uniform(vel.len()));
            self.counters.attempts += 1;
            self.stats.attempts += 1;
            t += self.batch.wait[k] * m.inv_rate;
            // Past the end (or NaN): the attempt is discarded.
            if t.is_nan() || t > t_end {
                break;
            }
            // The bound this attempt was drawn under: its acceptance is g / b_gen.
            let b_gen = m.b;
            let (i, j) = (self.batch.pi[k], self.batch.pj[k]);
            if i == u32::MAX {
                continue;
            }
            let (i, j) = (i as usize, j as usize);
            if let Some(d) = self.config.diffusion {
                let mut raised = false;
                for (q, p) in [i, j].into_iter().enumerate() {
                    let sd = (d * (t - self.touched[p])).sqrt();
                    wiener(&mut vel[p], sd, self.batch.noise[k][q]);
                    self.touched[p] = t;
                    let s = norm2(vel[p]).sqrt();
                    if s > m.v {
                        m.raise(s);
                        raised = true;
                    }
                }
                let g2 = norm2(collision_g(vel, i, j));
                if g2 > b_gen * b_gen {
                    self.stats.bound_exceeded += 1;
                }
                self.stats.bound_raises += u64::from(raised);
            }
            let g = collision_g(vel, i, j);
            let g2 = norm2(g);
            let u = self.batch.accept[k] * b_gen;
            if u * u >= g2 {
                continue;
            }
            let w = philox::draw(self.config.key, Stream::DsmcScatter, batch, k as u32);
            let lost = &mut state.energy_dissipated;
            let [si, sj] = scatter(vel, i, j, g, g2, [w[0], w[1]], e, lost);
            let s = si.max(sj);
            if s > m.v * m.v {
                m.raise(s.sqrt());
                self.stats.bound_raises += 1;
            }
            state.collisions += 1;
            self.stats.accepted += 1;
        }
    }
}
