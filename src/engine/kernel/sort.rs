//! The stable insertion sort of nearly sorted input, shared by the column grid's rebuild, the
//! swept-box engine's fill and the event schedules.

/// Stable insertion sort by the strict order `greater`: one comparison (and no store) per
/// element already in place, so it costs little on nearly sorted input (the swept engine's
/// fill and event schedule).
#[inline(always)]
pub(in crate::engine) fn insertion_sort_by<T: Copy>(v: &mut [T], greater: impl Fn(&T, &T) -> bool) {
    for i in 1..v.len() {
        if !greater(&v[i - 1], &v[i]) {
            continue; // in place: no store
        }
        let item = v[i];
        let mut j = i;
        while j > 0 && greater(&v[j - 1], &item) {
            v[j] = v[j - 1];
            j -= 1;
        }
        v[j] = item;
    }
}
