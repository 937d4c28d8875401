//! The continuum path's preparation of four attempts at once on AVX2 (`continuum.rs`, step 2):
//! each f64 operation of the scalar `prepare_one` on four lanes, in the same order (multiplies
//! and adds apart, never fused), so the same bits.

use std::arch::x86_64::*;

use super::continuum::{Limits, Prepared};
use super::{Batch, PER_BATCH};

const B: usize = PER_BATCH as usize;
use crate::geometry::Vec3;

/// Attempts `k..k + 4` (window indices `m..m + 4`) into `out`, as `prepare_one` of each.
///
/// # Safety
/// The processor has AVX2; `k + 4 <= B`, `m + 4 <= WINDOW`; every non-null index of the four
/// attempts is a slot of `vel` and of `touched`, and `vel`, `touched` are not empty.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
#[allow(clippy::needless_range_loop)]
pub(super) unsafe fn prepare4(
    b: &Batch,
    vel: &[Vec3],
    touched: &[f64],
    times: &[f64; B],
    k: usize,
    m: usize,
    lim: &Limits,
    out: &mut Prepared,
) {
    let Limits { d, lim2, bound, b2 } = *lim;
    debug_assert!(k + 4 <= B && m + 4 <= super::continuum::WINDOW);
    // SAFETY (whole body): the caller's contract; loads and stores stay within the arrays.
    unsafe {
        // Null attempts read slot 0; their bits are cleared below. Scalar loads, not
        // gathers (slow on some processors).
        let mut idx = [[0usize; 4]; 2];
        let mut real = 0u64;
        for l in 0..4 {
            let (i, j) = (b.pi[k + l], b.pj[k + l]);
            if i != u32::MAX {
                idx[0][l] = i as usize;
                idx[1][l] = j as usize;
                real |= 1 << l;
            }
        }
        let t = _mm256_loadu_pd(times.as_ptr().add(k));
        let dv = _mm256_set1_pd(d);
        let mut nv = [[_mm256_setzero_pd(); 3]; 2];
        let mut s2 = [_mm256_setzero_pd(); 2];
        for q in 0..2 {
            let p = idx[q];
            let tt = _mm256_setr_pd(
                *touched.get_unchecked(p[0]),
                *touched.get_unchecked(p[1]),
                *touched.get_unchecked(p[2]),
                *touched.get_unchecked(p[3]),
            );
            let sd = _mm256_sqrt_pd(_mm256_mul_pd(dv, _mm256_sub_pd(t, tt)));
            let vs = p.map(|x| *vel.get_unchecked(x));
            for c in 0..3 {
                let v = _mm256_setr_pd(vs[0][c], vs[1][c], vs[2][c], vs[3][c]);
                let n = &b.noise;
                let xi = _mm256_cvtps_pd(_mm_setr_ps(
                    n[k][q][c],
                    n[k + 1][q][c],
                    n[k + 2][q][c],
                    n[k + 3][q][c],
                ));
                let v = _mm256_add_pd(v, _mm256_mul_pd(sd, xi));
                _mm256_storeu_pd(out.v[q][c].as_mut_ptr().add(m), v);
                nv[q][c] = v;
            }
            s2[q] = norm2(nv[q]);
        }
        let g = std::array::from_fn(|c| _mm256_sub_pd(nv[0][c], nv[1][c]));
        let g2 = norm2(g);
        let u = _mm256_mul_pd(
            _mm256_loadu_pd(b.accept.as_ptr().add(k)),
            _mm256_set1_pd(bound),
        );
        let uu = _mm256_mul_pd(u, u);
        // The scalar `!(u * u >= g2)` (true where unordered), `g2 > b2`, `s2 > lim2`.
        let accepted = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NGE_UQ>(uu, g2)) as u64;
        let exceeded =
            _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(g2, _mm256_set1_pd(b2))) as u64;
        let l2 = _mm256_set1_pd(lim2);
        let near = _mm256_movemask_pd(_mm256_or_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(s2[0], l2),
            _mm256_cmp_pd::<_CMP_GT_OQ>(s2[1], l2),
        )) as u64;
        out.accept |= (accepted & real) << m;
        out.exceeded |= (exceeded & real) << m;
        out.near |= (near & real) << m;
    }
}

/// `geometry::norm2` on four lanes: `(a0 a0 + a1 a1) + a2 a2`, multiplies and adds apart.
#[target_feature(enable = "avx2")]
#[inline]
fn norm2(a: [__m256d; 3]) -> __m256d {
    _mm256_add_pd(
        _mm256_add_pd(_mm256_mul_pd(a[0], a[0]), _mm256_mul_pd(a[1], a[1])),
        _mm256_mul_pd(a[2], a[2]),
    )
}
