//! The half kicks and the drift of velocity Verlet, eight spheres per AVX-512 iteration.
//!
//! The same operations in the same order as the scalar loops of [`super::world`] (`v += F *
//! (h / m)` written as `F * (h * m^-1)`, `x += v dt`, the moved test on
//! `|x - x_built|^2 = (dx^2 + dy^2) + dz^2`), so the same bits. The `DVec3` arrays are read as
//! flat f64 (x, y, z of each sphere in turn): eight spheres are three vectors, and each
//! sphere's factor `h * m^-1` is spread to its three components by a permutation.

#![cfg(target_arch = "x86_64")]

use core::arch::x86_64::*;
use glam::DVec3;

/// Lane l of vector c (c = 0, 1, 2) of eight spheres' flat components belongs to sphere
/// (8 c + l) / 3.
const SPREAD: [[i64; 8]; 3] = {
    let mut t = [[0i64; 8]; 3];
    let mut c = 0;
    while c < 3 {
        let mut l = 0;
        while l < 8 {
            t[c][l] = ((8 * c + l) / 3) as i64;
            l += 1;
        }
        c += 1;
    }
    t
};

/// `v += a * (h * s)`, `KICKS` times, for eight spheres from `p` (flat f64 index 3 p): `a`, `v`
/// flat arrays, `s` one factor per sphere. Two kicks are two roundings of the same increment:
/// the bits of two passes.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn kick8<const KICKS: usize>(
    v: *mut f64,
    a: *const f64,
    s: *const f64,
    h: __m512d,
    p: usize,
) -> [__m512d; 3] {
    let hs = _mm512_mul_pd(h, _mm512_loadu_pd(s.add(p)));
    let mut out = [_mm512_setzero_pd(); 3];
    for (c, o) in out.iter_mut().enumerate() {
        let idx = _mm512_loadu_epi64(SPREAD[c].as_ptr());
        let f = _mm512_permutexvar_pd(idx, hs);
        let at = 3 * p + 8 * c;
        let dv = _mm512_mul_pd(_mm512_loadu_pd(a.add(at)), f);
        let mut nv = _mm512_loadu_pd(v.add(at));
        for _ in 0..KICKS {
            nv = _mm512_add_pd(nv, dv);
        }
        _mm512_storeu_pd(v.add(at), nv);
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

/// Half kick of the spheres `0..8 k` of `0..vel.len()` (eight at a time): `v += F * (h *
/// inv_mass)`, `omega += T * (h * inv_inertia)`. Returns 8 k: the caller kicks the rest.
///
/// # Safety
/// The CPU must support AVX-512 F; every slice must be at least `vel.len()` long.
#[target_feature(enable = "avx512f")]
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
    let hv = _mm512_set1_pd(h);
    let (v, w) = (flat_mut(vel), flat_mut(omega));
    let mut p = 0;
    while p + 8 <= n {
        kick8::<1>(v, flat(force), inv_mass.as_ptr(), hv, p);
        kick8::<1>(w, flat(torque), inv_inertia.as_ptr(), hv, p);
        p += 8;
    }
    p
}

/// `KICKS` half kicks and the drift of the spheres `0..8 k` of `0..vel.len()` ([`kick`]
/// `KICKS` times, then `x += v dt`; two kicks are the previous step's second half kick and
/// this step's first, with the same force). Returns 8 k, and true if one of them is farther
/// than sqrt(lim2) from `built`.
///
/// # Safety
/// As [`kick`]; `pos` and `built` at least `vel.len()` long too.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f")]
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
    let (hv, dtv, lim) = (_mm512_set1_pd(h), _mm512_set1_pd(dt), _mm512_set1_pd(lim2));
    let (v, w, x, b) = (flat_mut(vel), flat_mut(omega), flat_mut(pos), flat(built));
    // the x, y and z components of eight spheres out of their three flat vectors: indices
    // into (first, second) then into (that, third)
    let pick = |a: [i64; 8]| _mm512_loadu_epi64(a.as_ptr());
    let (x01, x2) = (
        pick([0, 3, 6, 9, 12, 15, 0, 0]),
        pick([0, 1, 2, 3, 4, 5, 10, 13]),
    );
    let (y01, y2) = (
        pick([1, 4, 7, 10, 13, 0, 0, 0]),
        pick([0, 1, 2, 3, 4, 8, 11, 14]),
    );
    let (z01, z2) = (
        pick([2, 5, 8, 11, 14, 0, 0, 0]),
        pick([0, 1, 2, 3, 4, 9, 12, 15]),
    );
    let mut moved: __mmask8 = 0;
    let mut p = 0;
    while p + 8 <= n {
        let nv = kick8::<KICKS>(v, flat(force), inv_mass.as_ptr(), hv, p);
        kick8::<KICKS>(w, flat(torque), inv_inertia.as_ptr(), hv, p);
        let mut sq = [_mm512_setzero_pd(); 3];
        for c in 0..3 {
            let at = 3 * p + 8 * c;
            let nx = _mm512_add_pd(_mm512_loadu_pd(x.add(at)), _mm512_mul_pd(nv[c], dtv));
            _mm512_storeu_pd(x.add(at), nx);
            let d = _mm512_sub_pd(nx, _mm512_loadu_pd(b.add(at)));
            sq[c] = _mm512_mul_pd(d, d);
        }
        let comp = |i01: __m512i, i2: __m512i| {
            _mm512_permutex2var_pd(_mm512_permutex2var_pd(sq[0], i01, sq[1]), i2, sq[2])
        };
        let (sx, sy, sz) = (comp(x01, x2), comp(y01, y2), comp(z01, z2));
        let len2 = _mm512_add_pd(_mm512_add_pd(sx, sy), sz);
        moved |= _mm512_cmp_pd_mask::<_CMP_GT_OQ>(len2, lim);
        p += 8;
    }
    (p, moved != 0)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_vector_kicks_give_the_scalar_bits_and_the_moved_test() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            println!("NOT MEASURED: no AVX-512 on this CPU");
            return;
        }
        // SAFETY: the CPU has the instructions (checked above)
        unsafe {
            super::super::kick_check::check(
                8,
                super::kick_drift::<1>,
                super::kick_drift::<2>,
                super::kick,
            )
        };
    }
}
