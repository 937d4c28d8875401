//! A calendar queue (Brown 1988) for the free-flight engine: O(1) push and pop on average.
//!
//! Time from `origin` is cut into buckets of width `width`; bucket number `q = floor((t -
//! origin) / width)` lives in slot `q mod nb` of a ring of slots, each a few cache lines holding
//! up to [`SLOT_ENTRIES`] entries (a push touches one line and a byte of the counts, which stay
//! in cache; entries that find their slot full go to a binary heap, `spill`). The bucket being
//! served, `cur`, is a small binary heap, `near`: a push with `q <= cur` goes there, and when it
//! runs dry `cur` moves on and the entries with that very `q` are moved into it from the slot
//! and the spill heap (entries of a later turn of the ring stay). Pops come out in exactly the
//! order of one binary heap of all entries (time, then the entry's own order), because every
//! entry of bucket `q` is earlier than every entry of bucket `q + 1`.

use std::collections::BinaryHeap;

/// Entries per ring slot (16 bytes each: 4 cache lines). The free-flight engine sizes buckets
/// for 8 events on average, so a full slot (Poisson tail) is rare. Measured at N = 1e4..5e5:
/// 4 entries / 2 per bucket, 8 / 4 and 16 / 8 are within 5% of each other (16 / 8 was best).
pub const SLOT_ENTRIES: usize = 16;

/// What the queue holds: anything ordered like a reversed-time heap entry with a time.
pub trait Timed: Ord + Copy + Default {
    /// Absolute time of the entry (the bucket key).
    fn time(&self) -> f64;
}

/// One ring slot, cache-line aligned.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct RingSlot<E> {
    e: [E; SLOT_ENTRIES],
}

/// The calendar queue.
#[derive(Debug)]
pub struct Calendar<E: Timed> {
    origin: f64,
    inv_width: f64,
    mask: u64,
    ring: Vec<RingSlot<E>>,
    counts: Vec<u8>,
    /// Entries in the ring slots (not in `near` or `spill`).
    in_ring: usize,
    spill: BinaryHeap<E>,
    cur: u64,
    near: BinaryHeap<E>,
}

impl<E: Timed> Default for Calendar<E> {
    fn default() -> Self {
        Self {
            origin: 0.0,
            inv_width: 1.0,
            mask: 0,
            ring: Vec::new(),
            counts: Vec::new(),
            in_ring: 0,
            spill: BinaryHeap::new(),
            cur: 0,
            near: BinaryHeap::new(),
        }
    }
}

impl<E: Timed> Calendar<E> {
    /// Empty the queue and set it up for `buckets` (rounded up to a power of 2) buckets of
    /// `width` time units from `origin`.
    pub fn reset(&mut self, origin: f64, width: f64, buckets: usize) {
        let nb = buckets.next_power_of_two().max(16);
        if self.ring.len() != nb {
            crate::engine::kernel::huge::reserve_huge(&mut self.ring, nb);
            self.ring.resize(nb, RingSlot::default());
        }
        self.counts.clear();
        self.counts.resize(nb, 0);
        self.in_ring = 0;
        self.spill.clear();
        self.cur = 0;
        self.near.clear();
        self.origin = origin;
        self.inv_width = 1.0 / width;
        self.mask = nb as u64 - 1;
    }

    #[inline(always)]
    fn bucket(&self, t: f64) -> u64 {
        // Times before the origin (none in practice) go to bucket 0.
        ((t - self.origin) * self.inv_width).max(0.0) as u64
    }

    /// Add an entry; its time must not precede the last one popped.
    #[inline(always)]
    pub fn push(&mut self, e: E) {
        let q = self.bucket(e.time());
        if q <= self.cur {
            self.near.push(e);
            return;
        }
        let slot = (q & self.mask) as usize;
        let c = self.counts[slot] as usize;
        if c < SLOT_ENTRIES {
            self.ring[slot].e[c] = e;
            self.counts[slot] += 1;
            self.in_ring += 1;
        } else {
            self.spill.push(e);
        }
    }

    /// Calls `f` on a few of the entries due soonest (for prefetching): the top of the bucket
    /// being served and the entries of the next bucket's slot. No order is promised.
    #[inline(always)]
    pub fn for_each_upcoming(&self, mut f: impl FnMut(&E)) {
        let near = self.near.as_slice();
        for e in &near[..near.len().min(3)] {
            f(e);
        }
        let slot = ((self.cur + 1) & self.mask) as usize;
        if let Some(&c) = self.counts.get(slot) {
            for e in &self.ring[slot].e[..c as usize] {
                f(e);
            }
        }
    }

    /// The earliest entry of the bucket being served, if any (for prefetching).
    #[inline(always)]
    pub fn peek_near(&self) -> Option<&E> {
        self.near.peek()
    }

    /// The earliest entry, removed.
    #[inline(always)]
    pub fn pop(&mut self) -> Option<E> {
        loop {
            if let Some(e) = self.near.pop() {
                return Some(e);
            }
            if self.in_ring == 0 && self.spill.is_empty() {
                return None;
            }
            self.cur += 1;
            let slot = (self.cur & self.mask) as usize;
            let c = self.counts[slot] as usize;
            if c > 0 {
                let mut keep = 0;
                for k in 0..c {
                    let e = self.ring[slot].e[k];
                    if self.bucket(e.time()) == self.cur {
                        self.near.push(e);
                    } else {
                        self.ring[slot].e[keep] = e;
                        keep += 1;
                    }
                }
                self.in_ring -= c - keep;
                self.counts[slot] = keep as u8;
            }
            while let Some(&e) = self.spill.peek() {
                if self.bucket(e.time()) > self.cur {
                    break;
                }
                self.near.push(e);
                self.spill.pop();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cmp::Ordering;

    #[derive(Clone, Copy, Debug, PartialEq, Default)]
    struct T(f64, u32);
    impl Eq for T {}
    impl PartialOrd for T {
        fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for T {
        fn cmp(&self, o: &Self) -> Ordering {
            o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
        }
    }
    impl Timed for T {
        fn time(&self) -> f64 {
            self.0
        }
    }

    /// Random pushes interleaved with pops, some far beyond a ring, ties included: the same
    /// order as a binary heap.
    #[test]
    fn pops_in_heap_order() {
        let mut cal = Calendar::default();
        cal.reset(1.0, 0.01, 64);
        let mut heap = BinaryHeap::new();
        let mut x = 12345u64;
        let mut now = 1.0;
        for k in 0..20000u32 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = (x >> 11) as f64 / (1u64 << 53) as f64;
            let t = if k % 7 == 0 { now } else { now + 3.0 * r * r };
            let e = T((t * 64.0).round() / 64.0, k % 5);
            cal.push(e);
            heap.push(e);
            if k % 3 != 0 {
                let (a, b) = (cal.pop(), heap.pop());
                assert_eq!(a, b);
                now = a.unwrap().0;
            }
        }
        while let Some(b) = heap.pop() {
            assert_eq!(cal.pop(), Some(b));
        }
        assert_eq!(cal.pop(), None);
    }
}
