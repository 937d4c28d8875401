//! The event queue of the synchronised and swept-box engines: one pending event per slot,
//! invalidated lazily by counters; a substep's sweep's events sorted once by time, the later
//! predictions in a binary heap, and the earlier of the two popped.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::sort::insertion_sort_by;
use crate::geometry::truncate_to_index;

/// Marks "no slot": no partner (no event) in a prediction, the end of the column grid's linked
/// lists.
pub const NONE: u32 = u32::MAX;

/// Partner code of an escape event (the owner reaches the edge of its skin).
pub const ESCAPE: u32 = u32::MAX - 1;

/// A predicted event, owned by one slot. It is valid while the owner's counter (and, for a
/// collision, the partner's) still equals the value recorded at prediction; a counter moves
/// whenever that slot's velocity changes.
#[derive(Clone, Copy, Debug, Default)]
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

/// Sort events whose times lie in `[now, end]` ascending in their order (the latest time
/// first): a counting pass over ~one time bucket per event, a scatter, and an insertion sort
/// that finds them nearly in place. Events are totally ordered, so this is the order of any
/// sort. (Shared with the swept-box engine.)
pub(in crate::engine) fn sort_by_time(
    events: &mut Vec<Event>,
    counts: &mut Vec<u32>,
    scratch: &mut Vec<Event>,
    (now, end): (f64, f64),
) {
    let nb = events.len().max(1);
    let scale = nb as f64 / (end - now).max(f64::MIN_POSITIVE);
    let bucket = |e: &Event| truncate_to_index((end - e.time) * scale, nb - 1);
    counts.clear();
    counts.resize(nb + 1, 0);
    for e in events.iter() {
        counts[bucket(e) + 1] += 1;
    }
    for k in 1..=nb {
        counts[k] += counts[k - 1];
    }
    scratch.clear();
    scratch.resize(events.len(), Event::default());
    for e in events.iter() {
        let k = &mut counts[bucket(e)];
        scratch[*k as usize] = *e;
        *k += 1;
    }
    insertion_sort_by(scratch, |a, b| a > b);
    std::mem::swap(events, scratch);
}

/// The earlier of a sorted schedule's last event and a heap's top, removed: the order of one
/// heap holding both. (Shared with the swept-box engine.)
#[inline(always)]
pub(in crate::engine) fn pop_earliest(
    schedule: &mut Vec<Event>,
    heap: &mut BinaryHeap<Event>,
) -> Option<Event> {
    match (schedule.last(), heap.peek()) {
        (Some(a), Some(b)) if a > b => schedule.pop(),
        (Some(_), None) => schedule.pop(),
        _ => heap.pop(),
    }
}
