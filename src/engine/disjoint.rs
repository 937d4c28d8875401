//! A slice that several threads write at disjoint positions: the scatter of a parallel
//! counting sort, where each thread's positions come from its own counters.

/// Raw access to a slice for writes at positions that no two threads share.
pub(in crate::engine) struct DisjointWrites<T> {
    ptr: *mut T,
    len: usize,
}

// SAFETY: the writes through it go to disjoint positions (the contract of `write`), so sharing
// it between threads is sharing disjoint parts of one slice.
unsafe impl<T: Send> Sync for DisjointWrites<T> {}

impl<T> DisjointWrites<T> {
    /// Writes into `slice`, which stays borrowed for the wrapper's life.
    pub(in crate::engine) fn new(slice: &mut [T]) -> Self {
        Self {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
        }
    }

    /// Write `value` at `at`.
    ///
    /// # Safety
    /// No other thread reads or writes position `at` while the wrapper lives.
    #[inline(always)]
    pub(in crate::engine) unsafe fn write(&self, at: usize, value: T) {
        assert!(at < self.len, "position {at} out of {}", self.len);
        // SAFETY: in bounds (checked), and no other thread touches `at` (the caller's contract).
        unsafe { self.ptr.add(at).write(value) };
    }
}
