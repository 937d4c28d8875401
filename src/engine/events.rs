//! Events of the engine: one pending event per particle, invalidated lazily by counters.

use std::cmp::Ordering;

/// Partner code of an escape event (the owner reaches the edge of its skin).
pub const ESCAPE: u32 = u32::MAX - 1;

/// A predicted event, owned by one slot. It is valid while the owner's counter (and, for a
/// collision, the partner's) still equals the value recorded at prediction; a counter moves
/// whenever that slot's velocity changes.
#[derive(Clone, Copy, Debug)]
pub struct Event {
    /// Absolute time of the event.
    pub time: f64,
    pub owner: u32,
    /// Partner slot, or [`ESCAPE`].
    pub partner: u32,
    pub owner_count: u32,
    pub partner_count: u32,
}

impl PartialEq for Event {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Event {}
impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Event {
    /// Reversed, so that `BinaryHeap` pops the earliest event; ties broken by slots so the
    /// order never depends on the heap's history.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .time
            .total_cmp(&self.time)
            .then_with(|| other.owner.cmp(&self.owner))
            .then_with(|| other.partner.cmp(&self.partner))
    }
}
