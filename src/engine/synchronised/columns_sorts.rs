//! The small sorts and scans of the column grid's rebuild: a stable insertion sort for nearly
//! sorted columns (of keys and slots in step), and the bin tables' running sum.

use super::Entry;

/// Stable sort of a column's slots `slot` by their keys `key` (the two slices in step), short
/// and nearly sorted: one comparison per slot that is already in place. A first rebuild from
/// a random order costs O(m^2) per column of m slots, which is fine at the ~30 slots per
/// column the layout gives; past 64 the library's adaptive merge sort takes over.
pub(super) fn sort_by_key(key: &mut [f64], slot: &mut [u32]) {
    debug_assert_eq!(key.len(), slot.len());
    if key.len() > 64 {
        let mut v: Vec<Entry> = (key.iter().zip(slot.iter()))
            .map(|(&key, &slot)| Entry { key, slot })
            .collect();
        v.sort_by(|a, b| a.key.total_cmp(&b.key));
        for (e, (k, s)) in v.iter().zip(key.iter_mut().zip(slot.iter_mut())) {
            (*k, *s) = (e.key, e.slot);
        }
        return;
    }
    // Both slices exactly as long: no bounds check on `slot` in the loops.
    let slot = &mut slot[..key.len()];
    for i in 1..key.len() {
        if key[i - 1] <= key[i] {
            continue; // in place: no store
        }
        let (k, s) = (key[i], slot[i]);
        let mut j = i;
        while j > 0 && key[j - 1] > k {
            key[j] = key[j - 1];
            slot[j] = slot[j - 1];
            j -= 1;
        }
        (key[j], slot[j]) = (k, s);
    }
}

/// Replace each element of `row` by `first` plus the sum of the elements up to it (an
/// inclusive scan). Four lanes at a time on x86-64 (each bin table is ~2 dims + 1 entries, and
/// a scalar scan is one dependent add and one store per entry).
#[inline(always)]
pub(in crate::engine) fn prefix_sum(row: &mut [u32], first: u32) {
    let mut sum = first;
    let mut rest: &mut [u32] = row;
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{
            __m128i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_loadu_si128, _mm_set1_epi32,
            _mm_shuffle_epi32, _mm_slli_si128, _mm_storeu_si128,
        };
        let (quads, tail) = rest.split_at_mut(rest.len() / 4 * 4);
        // SAFETY: SSE2 is part of x86-64; each load and store covers 4 u32 of `quads`.
        unsafe {
            let mut carry = _mm_set1_epi32(sum as i32);
            for q in quads.chunks_exact_mut(4) {
                let p = q.as_mut_ptr() as *mut __m128i;
                let mut x = _mm_loadu_si128(p);
                x = _mm_add_epi32(x, _mm_slli_si128::<4>(x));
                x = _mm_add_epi32(x, _mm_slli_si128::<8>(x));
                x = _mm_add_epi32(x, carry);
                _mm_storeu_si128(p, x);
                carry = _mm_shuffle_epi32::<0xFF>(x);
            }
            sum = _mm_cvtsi128_si32(carry) as u32;
        }
        rest = tail;
    }
    for t in rest.iter_mut() {
        sum = sum.wrapping_add(*t);
        *t = sum;
    }
}

#[cfg(test)]
mod tests {
    use super::prefix_sum;
    use crate::philox::{PhiloxRng, Stream};
    use rand::Rng;

    /// The four-lane scan equals the plain running sum (wrapping, as u32 adds do) for every
    /// length around the lanes' multiples, whatever the first value.
    #[test]
    fn prefix_sum_is_the_running_sum() {
        let mut rng = PhiloxRng::new(5, Stream::Test);
        for len in 0..42 {
            for big in [false, true] {
                let row: Vec<u32> = (0..len)
                    .map(|_| {
                        if big {
                            rng.random()
                        } else {
                            rng.random_range(0..4)
                        }
                    })
                    .collect();
                let first: u32 = rng.random();
                let mut sum = first;
                let expected: Vec<u32> = row
                    .iter()
                    .map(|&x| {
                        sum = sum.wrapping_add(x);
                        sum
                    })
                    .collect();
                let mut scanned = row.clone();
                prefix_sum(&mut scanned, first);
                assert_eq!(scanned, expected, "length {len}");
            }
        }
    }
}
