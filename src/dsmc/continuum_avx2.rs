//! The continuum path's preparation of four attempts at once on AVX2 (`continuum.rs`, step 2):
//! each f64 operation of the scalar `prepare_one` on four lanes, in the same order (multiplies
//! and adds apart, never fused), so the same bits; the velocities and touch times are gathered.

use std::arch::x86_64::*;

use super::continuum::Prepared;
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
pub(super) unsafe fn prepare4(
    b: &Batch,
    vel: &[Vec3],
    touched: &[f64],
    times: &[f64; B],
    k: usize,
    m: usize,
    d: f64,
    lim2: f64,
    bound: f64,
    b2: f64,
    out: &mut Prepared,
) {
    debug_assert!(k + 4 <= B && m + 4 <= super::continuum::WINDOW);
    // SAFETY (whole body): the caller's contract; loads and stores stay within the arrays.
    unsafe {
        let ones = _mm_set1_epi32(-1);
        let pi = _mm_loadu_si128(b.pi.as_ptr().add(k).cast());
        let pj = _mm_loadu_si128(b.pj.as_ptr().add(k).cast());
        let null = _mm_cmpeq_epi32(pi, ones);
        // Null attempts read slot 0; their bits are cleared below.
        let idx = [_mm_andnot_si128(null, pi), _mm_andnot_si128(null, pj)];
        let t = _mm256_loadu_pd(times.as_ptr().add(k));
        let dv = _mm256_set1_pd(d);
        let vbase = vel.as_ptr().cast::<f64>();
        let mut nv = [[_mm256_setzero_pd(); 3]; 2];
        let mut s2 = [_mm256_setzero_pd(); 2];
        for q in 0..2 {
            let tt = _mm256_i32gather_pd::<8>(touched.as_ptr(), idx[q]);
            let sd = _mm256_sqrt_pd(_mm256_mul_pd(dv, _mm256_sub_pd(t, tt)));
            let i3 = _mm_add_epi32(_mm_add_epi32(idx[q], idx[q]), idx[q]);
            for c in 0..3 {
                let v = _mm256_i32gather_pd::<8>(vbase.add(c), i3);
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
        let real = !(_mm_movemask_ps(_mm_castsi128_ps(null)) as u64) & 0xf;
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
