//! Planning a substep of the synchronised engine and binning its particles: the window and
//! skin from the rms speed, the anchors (where each particle is binned, and what of it the
//! events may read), and the column grid's rebuild with the records in the new slot order.

use super::columns::{Anchors, ColumnGrid};
use super::{Engine, Window, midpoint};
use crate::engine::kernel::checked_sum_of_speed2;
use crate::engine::kernel::record::Record;
use crate::engine::kernel::{EngineError, huge};
use crate::geometry::{Vec3, axpy};
use crate::state::State;

/// Slot i's anchor is its record's position (it has not moved since the rebuild).
pub(super) const AT_RECORD: u8 = 0;
/// Slot i's anchor is its record's midpoint `pos + vel half` (it has not moved since the
/// rebuild; see [`midpoint`]); its near list does not hold, and it is one of its column's
/// arrivals. The grid's [`ColumnGrid::shifted`] flags are these kinds.
pub(super) const MIDPOINT: u8 = 1;
const _: () = assert!(AT_RECORD == 0 && MIDPOINT == 1);
/// Slot i's anchor is in `anchor[i]`, kept there before its record first moved.
pub(super) const PINNED: u8 = 2;
/// Slot i was re-anchored (it escaped, or it was a midpoint slot whose record moved):
/// `anchor[i]`; its near list does not hold, and it is one of its column's arrivals.
pub(super) const REANCHORED: u8 = 3;

impl Engine {
    /// Choose the substep's end and skin from the rms speed: at a call's first substep from
    /// `first_sum_v2`, the sum of v^2 of the call's scan (which also collected the midpoint
    /// candidates), after it from the records.
    pub(super) fn plan_substep(
        &mut self,
        state: &State,
        first_sum_v2: Option<f64>,
        now: f64,
        t_final: f64,
    ) -> Result<Window, EngineError> {
        let bbox = state.bbox;
        let sum_v2 = match first_sum_v2 {
            Some(s) => s,
            None => checked_sum_of_speed2(self.recs.iter().map(|r| &r.vel), |_, _, _| {})?,
        };
        let v_rms = (sum_v2 / state.len() as f64).sqrt();
        let skin_cap = self.skin_cap(&bbox);
        let remaining = t_final - now;
        let speed = self.tuning.skin_speeds * v_rms;
        let mut h_sub = if speed > 0.0 {
            skin_cap / speed
        } else {
            remaining
        };
        // Split what is left evenly rather than leaving a sliver of a last substep.
        if h_sub < remaining {
            h_sub = remaining / (remaining / h_sub).ceil();
        }
        let end = if h_sub >= remaining {
            t_final
        } else {
            now + h_sub
        };
        let wanted = (speed * (end - now))
            .max(0.5 * (self.tuning.min_cell_width - 1.0))
            .min(skin_cap);
        let (dims, width) = ColumnGrid::layout(&bbox, wanted);
        // Use all the room the integer column count leaves, less a hair for round-off.
        let skin = if dims == 1 {
            ColumnGrid::single_cell_max_skin(&bbox)
        } else {
            0.5 * (width - 1.0) - 1e-9
        };
        self.grid.dims = dims;
        Ok(Window { end, skin })
    }

    /// The largest skin a substep may take in `bbox`: the tuning's, or less in a box of one
    /// column.
    pub(super) fn skin_cap(&self, bbox: &crate::geometry::PeriodicBox) -> f64 {
        let (dims_max, _) = ColumnGrid::layout(bbox, self.tuning.max_skin);
        if dims_max == 1 {
            self.tuning
                .max_skin
                .min(ColumnGrid::single_cell_max_skin(bbox))
        } else {
            self.tuning.max_skin
        }
    }

    /// Anchor every particle where it is now, bin, and gather the records in the new slot
    /// order (column, then x): from the state at a call's first substep, where everyone is at
    /// `now` and the anchors are the positions, else from the records themselves. At a call's
    /// first substep the gather itself is left to the sweep ([`sweep::Gather`]).
    pub(super) fn rebuild(&mut self, state: &State, first: bool, now: f64, win: Window) {
        self.skin = win.skin;
        self.synced = first;
        let (bbox, dims, n) = (state.bbox, self.grid.dims, state.len());
        if first {
            let h = win.end - now;
            self.midpoints.mark(&state.vel, self.shift, h, win.skin);
            self.stats.midpoints += self.midpoints.members().len() as u64;
            let anchors = Anchors {
                at: &state.pos,
                shifted: self.midpoints.members(),
                half: 0.5 * h,
            };
            let pool = self.pool.as_deref();
            self.grid
                .rebuild(&bbox, dims, anchors, &mut self.order, pool);
            self.half = 0.5 * h;
            // Every record is filled by the sweep before it is read (`sweep::Gather`).
            if self.recs.len() != n {
                huge::reserve_huge(&mut self.recs, n);
                self.recs.resize(n, Record::default());
            }
            // The anchors are the records' positions or midpoints: set only as they move
            // (`pin_anchor`). The grid's flags are AT_RECORD or MIDPOINT.
            self.anchor.resize(n, [0.0; 3]);
            self.anchor_kind.clear();
            self.anchor_kind.extend_from_slice(&self.grid.shifted);
            self.grid.arrive_shifted();
        } else {
            self.scratch_a.clear();
            self.scratch_a
                .extend(self.recs.iter().map(|r| axpy(r.pos, r.vel, now - r.t)));
            self.grid.rebuild(
                &bbox,
                dims,
                Anchors::at(&self.scratch_a),
                &mut self.order,
                self.pool.as_deref(),
            );
            huge::reserve_huge(&mut self.scratch_r, n);
            let recs = &self.recs;
            self.scratch_r.extend(self.order.iter().map(|&o| Record {
                count: 0,
                ..recs[o as usize]
            }));
            std::mem::swap(&mut self.recs, &mut self.scratch_r);
            let anchors = &self.scratch_a;
            huge::reserve_huge(&mut self.anchor, n);
            self.anchor
                .extend(self.order.iter().map(|&o| anchors[o as usize]));
        }
        self.heap.clear();
    }

    /// Slot i's anchor. In a call's first substep every particle is binned where its record
    /// starts or at its midpoint, so the anchor follows from the record until the record
    /// moves or escapes ([`Self::pin_anchor`]): no anchor array is written or read for the
    /// others.
    #[inline(always)]
    pub(super) fn anchor_of(&self, i: usize) -> Vec3 {
        if self.synced {
            match self.anchor_kind[i] {
                AT_RECORD => return self.recs[i].pos,
                MIDPOINT => {
                    return midpoint::midpoint(self.recs[i].pos, self.recs[i].vel, self.half);
                }
                _ => {}
            }
        }
        self.anchor[i]
    }

    /// Keep slot i's anchor before its record moves (first substep only; no-op after).
    #[inline(always)]
    pub(super) fn pin_anchor(&mut self, i: usize) {
        if self.synced {
            match self.anchor_kind[i] {
                AT_RECORD => {
                    self.anchor[i] = self.recs[i].pos;
                    self.anchor_kind[i] = PINNED;
                }
                MIDPOINT => {
                    self.anchor[i] =
                        midpoint::midpoint(self.recs[i].pos, self.recs[i].vel, self.half);
                    self.anchor_kind[i] = REANCHORED;
                }
                _ => {}
            }
        }
    }

    /// Whether slot i's near list holds (it is still at its first anchor, which is where it
    /// started): then its predictions read the list and the arrivals, else the grid.
    #[inline(always)]
    pub(super) fn near_list_holds(&self, i: usize) -> bool {
        !self.near_start.is_empty() && matches!(self.anchor_kind[i], AT_RECORD | PINNED)
    }
}
