//! The distance test of the neighbour-list rebuild, eight candidate spheres per vector
//! (AVX-512 F and VL), used with the AVX-512 pair kernel ([`super::avx512_pairs`]).
//!
//! The scalar scan ([`super::neighbour`]) keeps sphere j in the row of i when
//! |x_i - x_j|^2 < (r_i + s + r_j)^2 (s the skin, all in m). This code computes the same
//! quantities with the same IEEE operations in the same order (dx*dx + dy*dy, then + dz*dz; no
//! fused multiply-add) and keeps the hits in increasing j, so the list it builds is the scalar
//! scan's, entry for entry.

use core::arch::x86_64::*;
use glam::DVec3;

/// Appends to `nbr` the indices `first + k` of the spheres k of `pos`/`radius` (a contiguous
/// run of the cell-sorted particles) that are within `ri_skin + radius[k]` of `pi`, in
/// increasing order.
///
/// # Safety
/// The CPU must have AVX-512 F and VL ([`super::avx512_pairs::cpu_supports`]).
#[target_feature(enable = "avx512f,avx512vl")]
pub unsafe fn push_within(
    pi: DVec3,
    ri_skin: f64,
    pos: &[DVec3],
    radius: &[f64],
    first: u32,
    nbr: &mut Vec<u32>,
) {
    let n = pos.len().min(radius.len());
    let (px, py, pz) = (
        _mm512_set1_pd(pi.x),
        _mm512_set1_pd(pi.y),
        _mm512_set1_pd(pi.z),
    );
    let rs = _mm512_set1_pd(ri_skin);
    // DVec3 is three f64 without padding: lane l's x is 3 l doubles after the first x
    let stride = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21);
    let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let zero = _mm512_setzero_pd();
    let base = pos.as_ptr() as *const f64;
    let mut k = 0;
    while k < n {
        let m: __mmask8 = if n - k >= 8 {
            0xff
        } else {
            (1u8 << (n - k)) - 1
        };
        // masked-off lanes are not read
        let b = base.add(3 * k);
        let x = _mm512_mask_i32gather_pd::<8>(zero, m, stride, b);
        let y = _mm512_mask_i32gather_pd::<8>(zero, m, stride, b.add(1));
        let z = _mm512_mask_i32gather_pd::<8>(zero, m, stride, b.add(2));
        let r = _mm512_maskz_loadu_pd(m, radius.as_ptr().add(k));
        let (dx, dy, dz) = (
            _mm512_sub_pd(px, x),
            _mm512_sub_pd(py, y),
            _mm512_sub_pd(pz, z),
        );
        let d2 = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
            _mm512_mul_pd(dz, dz),
        );
        let cut = _mm512_add_pd(rs, r);
        let hit = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, d2, _mm512_mul_pd(cut, cut));
        if hit != 0 {
            let idx = _mm256_add_epi32(_mm256_set1_epi32((first as usize + k) as i32), lanes);
            nbr.reserve(8);
            let len = nbr.len();
            // eight lanes are written, the hits first; the length covers only the hits
            _mm256_storeu_si256(
                nbr.as_mut_ptr().add(len) as *mut __m256i,
                _mm256_maskz_compress_epi32(hit, idx),
            );
            nbr.set_len(len + hit.count_ones() as usize);
        }
        k += 8;
    }
}
