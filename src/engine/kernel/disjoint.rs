//! The parts shared by the parallel counting sorts (the column grid's and the swept fill's):
//! each chunk's first positions, and a slice that several threads write at disjoint
//! positions; and [`pair_mut`], a collision's two distinct elements of one slice.

/// Raw access to a slice for writes at positions that no two threads share. It holds the
/// slice's mutable borrow for its whole life (`'a`), so no other use of the slice, nor a use
/// of the wrapper after the slice is gone, compiles.
pub(in crate::engine) struct DisjointWrites<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: the writes through it go to disjoint positions (the contract of `write`), so sharing
// it between threads is sharing disjoint parts of one slice.
unsafe impl<T: Send> Sync for DisjointWrites<'_, T> {}

impl<'a, T> DisjointWrites<'a, T> {
    /// Writes into `slice`, which stays mutably borrowed for the wrapper's life.
    pub(in crate::engine) fn new(slice: &'a mut [T]) -> Self {
        Self {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _borrow: std::marker::PhantomData,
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

/// Turn each chunk's counts per key (`counts[chunk][key]`) into the chunk's first position for
/// that key: after the smaller keys and, within a key, after the earlier chunks (so that
/// chunks placing their items in order give the sequential stable sort). Writes each key's
/// first position into `first` (as long as the keys) and returns the item count.
pub(in crate::engine) fn chunk_offsets(counts: &mut [Vec<u32>], first: &mut [u32]) -> u32 {
    let mut sum = 0;
    for (key, f) in first.iter_mut().enumerate() {
        *f = sum;
        for count in counts.iter_mut() {
            let here = count[key];
            count[key] = sum;
            sum += here;
        }
    }
    sum
}

/// Two distinct mutable elements of a slice (the records of a collision, and the free-flight
/// engine's slots).
pub(crate) fn pair_mut<T>(v: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    assert_ne!(i, j);
    if i < j {
        let (a, b) = v.split_at_mut(j);
        (&mut a[i], &mut b[0])
    } else {
        let (a, b) = v.split_at_mut(i);
        (&mut b[0], &mut a[j])
    }
}
