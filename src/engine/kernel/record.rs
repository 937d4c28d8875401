//! The synchronised engine's particle record (the swept-box engine's too): what a pair test, a
//! prediction or an event reads of one particle, in one cache line.
//!
//! [`State`] keeps positions, velocities and ids in three arrays, which suits the stages
//! (kicks, moments, the GPU's buffers). Inside a call of
//! [`Engine::advance`](crate::engine::Engine::advance) the engine works on records instead: a
//! pair test then costs one cache line per particle rather than three (position, velocity,
//! local time), and the reordering of the slots at a rebuild is one gather of records rather
//! than one per array. The records are gathered from the state at the first rebuild of a call
//! (that gather *is* the reordering) and written back, streamed to the call's end, at its end.

use super::disjoint::pair_mut;
use super::predict::stream;
use crate::collision::collide;
use crate::geometry::{PeriodicBox, Vec3, axpy, sub};
use crate::state::State;

/// One particle during a call, 64 bytes, cache-line aligned.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(64))]
pub struct Record {
    /// Position at the local time `t` (not wrapped within a call).
    pub pos: Vec3,
    pub vel: Vec3,
    /// Local time: the particle is at `pos + vel (t' - t)` at time t'.
    pub t: f64,
    /// Permanent id (the state's `id` of this slot).
    pub id: u32,
    /// Collisions of this slot in the current substep: a pending event is valid while the
    /// counts it recorded are unchanged (lazy invalidation).
    pub count: u32,
}

impl Record {
    /// The record of a particle at `pos` with velocity `vel` at time `t`, no collisions yet.
    #[inline(always)]
    pub fn new(pos: Vec3, vel: Vec3, t: f64, id: u32) -> Self {
        Self {
            pos,
            vel,
            t,
            id,
            count: 0,
        }
    }
}

/// Execute the collision of records i and j at time `t` with restitution `e`: both streamed
/// to t, the velocities changed, the counters bumped; returns the energy dissipated. (Shared
/// by the synchronised and the swept-box engines.)
#[inline(always)]
pub fn collide_records(
    recs: &mut [Record],
    i: usize,
    j: usize,
    t: f64,
    bbox: &PeriodicBox,
    e: f64,
) -> f64 {
    let (ri, rj) = pair_mut(recs, i, j);
    stream(&mut ri.pos, ri.vel, &mut ri.t, t);
    stream(&mut rj.pos, rj.vel, &mut rj.t, t);
    let dr = bbox.min_image(sub(ri.pos, rj.pos));
    let dissipated = collide(&mut ri.vel, &mut rj.vel, dr, e);
    ri.count = ri.count.wrapping_add(1);
    rj.count = rj.count.wrapping_add(1);
    dissipated
}

/// Stream every record to time `t`, wrap it into the box and copy it back into the state (in
/// slot order), and set the state's clock; in chunks on the threads of `pool` for
/// [`PARALLEL_MIN_SLOTS`](crate::engine::PARALLEL_MIN_SLOTS) records or more (the same result).
pub fn write_back(recs: &[Record], state: &mut State, t: f64, pool: Option<&rayon::ThreadPool>) {
    let bbox = state.bbox;
    let copy = |recs: &[Record], pos: &mut [Vec3], vel: &mut [Vec3], id: &mut [u32]| {
        let outs = pos.iter_mut().zip(vel.iter_mut().zip(id));
        for (r, (p, (v, i))) in recs.iter().zip(outs) {
            *p = bbox.wrap(axpy(r.pos, r.vel, t - r.t));
            *v = r.vel;
            *i = r.id;
        }
    };
    let n = recs.len();
    let (pos, vel, id) = (&mut state.pos[..n], &mut state.vel[..n], &mut state.id[..n]);
    match super::threads::pool_for(pool, n) {
        None => copy(recs, pos, vel, id),
        Some(pool) => {
            use rayon::prelude::*;
            let chunk = n.div_ceil(pool.current_num_threads());
            let outs = pos
                .par_chunks_mut(chunk)
                .zip(vel.par_chunks_mut(chunk).zip(id.par_chunks_mut(chunk)));
            pool.install(|| {
                (recs.par_chunks(chunk).zip(outs)).for_each(|(r, (p, (v, i)))| copy(r, p, v, i));
            });
        }
    }
    state.time = t;
}

/// Records of parallel arrays (tests): slot k from `pos[k]`, `vel[k]`, `t[k]`, id k.
#[cfg(test)]
pub fn records(pos: &[Vec3], vel: &[Vec3], t: &[f64]) -> Vec<Record> {
    (0..pos.len())
        .map(|k| Record::new(pos[k], vel[k], t[k], k as u32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_is_one_cache_line() {
        assert_eq!(std::mem::size_of::<Record>(), 64);
        assert_eq!(std::mem::align_of::<Record>(), 64);
    }
}
