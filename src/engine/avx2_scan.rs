//! The distance test of the neighbour-list rebuild, four candidate spheres per AVX2 vector,
//! used with the AVX2 pair kernel ([`super::avx2_pairs`]); [`super::avx512_scan`] with eight
//! lanes where the CPU has AVX-512.
//!
//! The scalar scan ([`super::neighbour`]) keeps sphere j in the row of i when
//! |x_i - x_j|^2 < (r_i + s + r_j)^2 (s the skin, all in m). This code computes the same
//! quantities with the same IEEE operations in the same order (dx*dx + dy*dy, then + dz*dz; no
//! fused multiply-add) and keeps the hits in increasing j, so the list it builds is the scalar
//! scan's, entry for entry.

#![cfg(target_arch = "x86_64")]

use super::avx2_pairs::COMPRESS32;
use core::arch::x86_64::*;
use glam::DVec3;

/// Load masks of the first m = 0..=4 lanes.
const RUN_MASK: [[i64; 4]; 5] = [
    [0, 0, 0, 0],
    [-1, 0, 0, 0],
    [-1, -1, 0, 0],
    [-1, -1, -1, 0],
    [-1, -1, -1, -1],
];

/// Appends to `nbr` the indices k of the spheres of the runs `strips` (`(s, e)`: the spheres
/// `s..e` of `pos`/`radius`, a contiguous run of the cell-sorted particles, `pos` as x, y and z
/// arrays; none if `e <= s`) that are within `ri_skin + radius[k]` of `pi`: increasing within
/// a run, the runs in the order given. The first four spheres of a run are tested without a
/// branch on its length (an empty run costs masked loads that read nothing).
///
/// # Safety
/// The CPU must have AVX2; every `s` and `e` at most the arrays' length, which must be below
/// 2^31.
#[target_feature(enable = "avx2")]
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
        _mm256_set1_pd(pi.x),
        _mm256_set1_pd(pi.y),
        _mm256_set1_pd(pi.z),
    );
    let rs = _mm256_set1_pd(ri_skin);
    let lanes = _mm_setr_epi32(0, 1, 2, 3);
    for &(s, e) in strips {
        let e = e.min(n);
        let s = s.min(e);
        let mut k = s;
        loop {
            let m = (e - k).min(4);
            let mask = _mm256_loadu_si256(RUN_MASK[m].as_ptr() as *const __m256i);
            let load = |a: &[f64]| _mm256_maskload_pd(a.as_ptr().add(k), mask);
            let (x, y, z, r) = (load(pos[0]), load(pos[1]), load(pos[2]), load(radius));
            let (dx, dy, dz) = (
                _mm256_sub_pd(px, x),
                _mm256_sub_pd(py, y),
                _mm256_sub_pd(pz, z),
            );
            let d2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                _mm256_mul_pd(dz, dz),
            );
            let cut = _mm256_add_pd(rs, r);
            let hit = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, _mm256_mul_pd(cut, cut)))
                as usize
                & ((1 << m) - 1);
            let idx = _mm256_castsi128_si256(_mm_add_epi32(_mm_set1_epi32(k as i32), lanes));
            let perm = _mm256_loadu_si256(COMPRESS32[hit].as_ptr() as *const __m256i);
            // four lanes are stored past the length, the hits first; the length covers only
            // the hits (a capacity check, rarely growing)
            nbr.reserve(4);
            let len = nbr.len();
            _mm_storeu_si128(
                nbr.as_mut_ptr().add(len) as *mut __m128i,
                _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(idx, perm)),
            );
            nbr.set_len(len + hit.count_ones() as usize);
            k += 4;
            if k >= e {
                break;
            }
        }
    }
}
