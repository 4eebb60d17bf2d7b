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

/// `(1 << m) - 1` for m = 0..=8: the lanes of a run of m entries.
const RUN_MASK: [u8; 9] = [0, 1, 3, 7, 15, 31, 63, 127, 255];

/// Appends to `nbr` the indices k of the spheres of the runs `strips` (`(s, e)`: the spheres
/// `s..e` of `pos`/`radius`, a contiguous run of the cell-sorted particles, `pos` as x, y and z
/// arrays; none if `e <= s`) that are within `ri_skin + radius[k]` of `pi`: increasing within
/// a run, the runs in the order given. The first eight spheres of a run are tested without a
/// branch on its length (runs are short, about five spheres, and an empty one costs masked
/// loads that read nothing).
///
/// # Safety
/// The CPU must have AVX-512 F and VL; every `s` and `e` at most the arrays' length.
#[target_feature(enable = "avx512f,avx512vl")]
pub unsafe fn push_row(
    pi: DVec3,
    ri_skin: f64,
    strips: &[(usize, usize)],
    pos: [&[f64]; 3],
    radius: &[f64],
    nbr: &mut Vec<u32>,
) {
    let n = pos[0]
        .len()
        .min(pos[1].len())
        .min(pos[2].len())
        .min(radius.len());
    let (px, py, pz) = (
        _mm512_set1_pd(pi.x),
        _mm512_set1_pd(pi.y),
        _mm512_set1_pd(pi.z),
    );
    let rs = _mm512_set1_pd(ri_skin);
    let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    for &(s, e) in strips {
        let e = e.min(n);
        let s = s.min(e);
        let mut k = s;
        loop {
            let m = RUN_MASK[(e - k).min(8)];
            let x = _mm512_maskz_loadu_pd(m, pos[0].as_ptr().add(k));
            let y = _mm512_maskz_loadu_pd(m, pos[1].as_ptr().add(k));
            let z = _mm512_maskz_loadu_pd(m, pos[2].as_ptr().add(k));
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
            let idx = _mm256_add_epi32(_mm256_set1_epi32(k as i32), lanes);
            // eight lanes are stored past the length, the hits first; the length covers only
            // the hits (a capacity check, rarely growing)
            nbr.reserve(8);
            let len = nbr.len();
            _mm256_storeu_si256(
                nbr.as_mut_ptr().add(len) as *mut __m256i,
                _mm256_maskz_compress_epi32(hit, idx),
            );
            nbr.set_len(len + hit.count_ones() as usize);
            k += 8;
            // a run longer than eight spheres is rare
            if k >= e {
                break;
            }
        }
    }
}
