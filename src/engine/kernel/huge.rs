//! Transparent huge pages for the free-flight engine's big random-access arrays
//! (performance.md: at N = 5e5 the state leaves the cache, and 2 MiB pages cut the TLB misses
//! of each random access). Linux only; elsewhere, and if the kernel refuses, plain pages.

/// Make `v` (emptied) hold at least `n` elements without reallocating, in memory advised for
/// transparent huge pages (`madvise(MADV_HUGEPAGE)`, before the pages are first touched).
pub fn reserve_huge<T>(v: &mut Vec<T>, n: usize) {
    v.clear();
    if v.capacity() >= n {
        return;
    }
    *v = Vec::with_capacity(n);
    advise(v.as_mut_ptr() as usize, n * size_of::<T>());
}

#[cfg(target_os = "linux")]
fn advise(addr: usize, len: usize) {
    const MADV_HUGEPAGE: i32 = 14;
    const PAGE: usize = 4096;
    if len < (1 << 21) {
        return;
    }
    unsafe extern "C" {
        fn madvise(addr: *mut std::ffi::c_void, len: usize, advice: i32) -> i32;
    }
    let start = addr & !(PAGE - 1);
    // SAFETY: the range lies within pages of a live allocation of ours; MADV_HUGEPAGE only
    // changes how the kernel backs it, never its contents. Failure is harmless and ignored.
    unsafe {
        madvise(
            start as *mut std::ffi::c_void,
            addr + len - start,
            MADV_HUGEPAGE,
        );
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_addr: usize, _len: usize) {}
