//! The half kicks and the drift of velocity Verlet, four spheres per AVX2 iteration: the AVX2
//! counterpart of [`super::avx512_kick`].
//!
//! The same operations in the same order as the scalar loops of [`super::world`] (`v += F *
//! (h / m)` written as `F * (h * m^-1)`, `x += v dt`, the moved test on
//! `|x - x_built|^2 = (dx^2 + dy^2) + dz^2`), so the same bits. The `DVec3` arrays are read as
//! flat f64 (x, y, z of each sphere in turn): four spheres are three vectors, and each
//! sphere's factor `h * m^-1` is spread to its three components by a permutation.

#![cfg(target_arch = "x86_64")]

use core::arch::x86_64::*;
use glam::DVec3;

/// `v += a * (h * s)`, `KICKS` times, for four spheres from `p` (flat f64 index 3 p): `a`, `v`
/// flat arrays, `s` one factor per sphere (two kicks: two roundings of the same increment, the
/// bits of two passes). Lane l of vector c belongs to sphere (4 c + l) / 3: the factors of
/// spheres (0, 0, 0, 1), (1, 1, 2, 2) and (2, 3, 3, 3).
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn kick4<const KICKS: usize>(
    v: *mut f64,
    a: *const f64,
    s: *const f64,
    h: __m256d,
    p: usize,
) -> [__m256d; 3] {
    let hs = _mm256_mul_pd(h, _mm256_loadu_pd(s.add(p)));
    let spread = [
        _mm256_permute4x64_pd::<0b01_00_00_00>(hs),
        _mm256_permute4x64_pd::<0b10_10_01_01>(hs),
        _mm256_permute4x64_pd::<0b11_11_11_10>(hs),
    ];
    let mut out = [_mm256_setzero_pd(); 3];
    for (c, o) in out.iter_mut().enumerate() {
        let at = 3 * p + 4 * c;
        let dv = _mm256_mul_pd(_mm256_loadu_pd(a.add(at)), spread[c]);
        let mut nv = _mm256_loadu_pd(v.add(at));
        for _ in 0..KICKS {
            nv = _mm256_add_pd(nv, dv);
        }
        _mm256_storeu_pd(v.add(at), nv);
        *o = nv;
    }
    out
}

fn flat(v: &[DVec3]) -> *const f64 {
    v.as_ptr() as *const f64
}
fn flat_mut(v: &mut [DVec3]) -> *mut f64 {
    v.as_mut_ptr() as *mut f64
}

/// Half kick of the spheres `0..4 k` of `0..vel.len()` (four at a time): `v += F * (h *
/// inv_mass)`, `omega += T * (h * inv_inertia)`. Returns 4 k: the caller kicks the rest.
///
/// # Safety
/// The CPU must support AVX2; every slice must be at least `vel.len()` long.
#[target_feature(enable = "avx2")]
pub unsafe fn kick(
    force: &[DVec3],
    torque: &[DVec3],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    vel: &mut [DVec3],
    omega: &mut [DVec3],
    h: f64,
) -> usize {
    let n = vel.len();
    let hv = _mm256_set1_pd(h);
    let (v, w) = (flat_mut(vel), flat_mut(omega));
    let mut p = 0;
    while p + 4 <= n {
        kick4::<1>(v, flat(force), inv_mass.as_ptr(), hv, p);
        kick4::<1>(w, flat(torque), inv_inertia.as_ptr(), hv, p);
        p += 4;
    }
    p
}

/// `KICKS` half kicks and the drift of the spheres `0..4 k` of `0..vel.len()` ([`kick`]
/// `KICKS` times, then `x += v dt`, as [`super::avx512_kick::kick_drift`]). Returns 4 k, and
/// true if one of them is farther than sqrt(lim2) from `built`.
///
/// # Safety
/// As [`kick`]; `pos` and `built` at least `vel.len()` long too.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2")]
pub unsafe fn kick_drift<const KICKS: usize>(
    force: &[DVec3],
    torque: &[DVec3],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    vel: &mut [DVec3],
    omega: &mut [DVec3],
    pos: &mut [DVec3],
    built: &[DVec3],
    h: f64,
    dt: f64,
    lim2: f64,
) -> (usize, bool) {
    let n = vel.len();
    let (hv, dtv) = (_mm256_set1_pd(h), _mm256_set1_pd(dt));
    let (v, w, x, b) = (flat_mut(vel), flat_mut(omega), flat_mut(pos), flat(built));
    let mut moved = false;
    let mut p = 0;
    while p + 4 <= n {
        let nv = kick4::<KICKS>(v, flat(force), inv_mass.as_ptr(), hv, p);
        kick4::<KICKS>(w, flat(torque), inv_inertia.as_ptr(), hv, p);
        // squared displacement components of the four spheres, flat
        let mut sq = [0.0; 12];
        for (c, vc) in nv.iter().enumerate() {
            let at = 3 * p + 4 * c;
            let nx = _mm256_add_pd(_mm256_loadu_pd(x.add(at)), _mm256_mul_pd(*vc, dtv));
            _mm256_storeu_pd(x.add(at), nx);
            let d = _mm256_sub_pd(nx, _mm256_loadu_pd(b.add(at)));
            _mm256_storeu_pd(sq.as_mut_ptr().add(4 * c), _mm256_mul_pd(d, d));
        }
        for s in sq.chunks_exact(3) {
            moved |= (s[0] + s[1]) + s[2] > lim2;
        }
        p += 4;
    }
    (p, moved)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_avx2_kicks_give_the_scalar_bits_and_the_moved_test() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            println!("NOT MEASURED: no AVX2 on this CPU");
            return;
        }
        // SAFETY: the CPU has the instructions (checked above)
        unsafe {
            super::super::kick_check::check(
                4,
                super::kick_drift::<1>,
                super::kick_drift::<2>,
                super::kick,
            )
        };
    }
}
