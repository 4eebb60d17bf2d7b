//! The particle–wall contact law of the force pass, eight wall contacts per AVX-512 vector.
//!
//! The geometry (which triangles and planes a sphere touches, with the normal and the overlap)
//! stays scalar ([`super::walls`]), but for the face slots' plane test, which
//! [`hertz_history_slots`] runs with the law in one pass ([`super::face_slots`]); the law of the contacts it finds, the Hertz normal part with
//! the total-history tangential part, is the pair kernel's ([`super::avx512_pairs`], the
//! equations and their sources are there) with the wall's kinematics of
//! [`super::force_pass::run_pass`]: `n` from the wall to the sphere centre, `delta` the overlap
//! (m), `R* = r_i`, `m* = m_i`, `v_rel = v_i`, `c_i = r_i - delta/2`, and a wall that neither
//! moves nor turns (`c_j = 0`, `omega_j = 0`). Same operations in the same order as the scalar
//! law, so the same bits; the forces of a sphere's wall contacts are summed in contact order,
//! then added to the sphere, as in the scalar path.

#![cfg(target_arch = "x86_64")]

use super::avx512_pairs::{
    gather, hertz_history_law, lanes_of, load3, store3, Kinematics, LawConsts,
};
use super::face_slots::SlotsPart;
use super::force_pass::{PassInput, WallQueue};
use super::pair_prefetch::PartnerPrefetch;
use crate::laws::PairProps;
use core::arch::x86_64::*;
use glam::DVec3;

const LANES: usize = 8;

/// The radii and masses of the spheres `iv` (lanes in `mask`), broadcast when all are equal.
#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn radius_and_mass(mask: __mmask8, iv: __m256i, inp: &PassInput<'_>) -> (__m512d, __m512d) {
    match inp.uniform {
        Some((r, m)) => (_mm512_set1_pd(r), _mm512_set1_pd(m)),
        None => (
            gather(mask, iv, inp.radius.as_ptr()),
            gather(mask, iv, inp.mass.as_ptr()),
        ),
    }
}

/// The wall's kinematics of the scalar law (module doc) for the unit normals `n` and the
/// overlaps `delta` (m) of the spheres `idx` with radii `ri` and masses `mi`, their velocities
/// and spins read for the lanes in `mask`.
#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn wall_kinematics(
    n: [__m512d; 3],
    delta: __m512d,
    ri: __m512d,
    mi: __m512d,
    mask: __mmask8,
    idx: &[i32; LANES],
    inp: &PassInput<'_>,
) -> Kinematics {
    let zero = _mm512_setzero_pd();
    Kinematics {
        n,
        delta,
        r_eff: ri,
        m_eff: mi,
        v_rel: load3(mask, idx, inp.vel.as_ptr() as *const f64),
        c_i: _mm512_sub_pd(ri, _mm512_mul_pd(_mm512_set1_pd(0.5), delta)),
        c_j: zero,
        wi: load3(mask, idx, inp.omega.as_ptr() as *const f64),
        wj: [zero; 3],
    }
}

/// Evaluates the law of every contact in `q` with the wall properties `wall`: the new
/// tangential histories go back into `q.hist`, the force (N) and torque (N m) on each sphere
/// into `q.force`, `q.torque`.
///
/// # Safety
/// The CPU must support AVX-512 F and VL; `q.particle` must index `inp`'s arrays, which must
/// have fewer than 2^31 / 3 entries.
#[target_feature(enable = "avx512f,avx512vl")]
pub unsafe fn hertz_history_walls<const KEEP_ATTRACTIVE: bool>(
    wall: &PairProps,
    inp: &PassInput<'_>,
    q: &mut WallQueue,
) {
    let n = q.particle.len();
    for a in 0..3 {
        q.force[a].resize(n, 0.0);
        q.torque[a].resize(n, 0.0);
    }
    let k = LawConsts::of(wall)
        .in_law_order()
        .map(|x| _mm512_set1_pd(x));
    let dt = _mm512_set1_pd(inp.dt);
    let mut s = 0;
    while s < n {
        let m = (n - s).min(LANES);
        let mask: __mmask8 = if m == LANES { 0xff } else { (1u8 << m) - 1 };
        let load = |v: &[f64]| _mm512_maskz_loadu_pd(mask, v.as_ptr().add(s));
        let iv = _mm256_maskz_loadu_epi32(mask, q.particle.as_ptr().add(s));
        let ia = lanes_of(iv);
        let (ri, mi) = radius_and_mass(mask, iv, inp);
        let normal = [load(&q.normal[0]), load(&q.normal[1]), load(&q.normal[2])];
        let kin = wall_kinematics(normal, load(&q.delta), ri, mi, mask, &ia, inp);
        let xi0 = [load(&q.hist[0]), load(&q.hist[1]), load(&q.hist[2])];
        let (force, torque, _, hist) = hertz_history_law::<KEEP_ATTRACTIVE>(&kin, &k, xi0, dt);
        for a in 0..3 {
            _mm512_mask_storeu_pd(q.hist[a].as_mut_ptr().add(s), mask, hist[a]);
            _mm512_mask_storeu_pd(q.force[a].as_mut_ptr().add(s), mask, force[a]);
            _mm512_mask_storeu_pd(q.torque[a].as_mut_ptr().add(s), mask, torque[a]);
        }
        s += LANES;
    }
}

/// The face slots' contacts ([`super::face_slots`]), eight slots per vector, with the wall
/// properties `wall`: each slot's plane test ([`crate::geometry::contact::FacePlane::contact`]:
/// s = n . c - offset, a contact if |s| < r, the normal n if s > 0 or |s| <= 1e-12 r, else
/// -n, the overlap r - |s|), then the law of [`hertz_history_walls`] on the slot's history,
/// whose force and torque are added to the sphere's in `force`, `torque` (indexed from `lo`)
/// as the sum of its one contact (from + 0, as the scalar path sums). A slot that does not
/// touch gets the history +0 and the overlap 0. Same operations in the same order as the
/// scalar slot path of [`super::force_pass::run_pass`], so the same bits.
///
/// # Safety
/// The CPU must support AVX-512 F and VL; `H` must be three f64 (`repr(C)`); the slots'
/// spheres must index `inp`'s arrays (fewer than 2^31 / 3 entries) and lie in
/// `lo..lo + force.len()`, one slot per sphere.
#[target_feature(enable = "avx512f,avx512vl")]
pub unsafe fn hertz_history_slots<const KEEP_ATTRACTIVE: bool, H>(
    wall: &PairProps,
    inp: &PassInput<'_>,
    slots: &mut SlotsPart<'_, H>,
    lo: usize,
    force: &mut [DVec3],
    torque: &mut [DVec3],
) {
    let n = slots.particle.len();
    let k = LawConsts::of(wall)
        .in_law_order()
        .map(|x| _mm512_set1_pd(x));
    let dt = _mm512_set1_pd(inp.dt);
    let zero = _mm512_setzero_pd();
    let tiny = _mm512_set1_pd(1e-12);
    let sign = _mm512_set1_pd(-0.0);
    // in a large fill, the data of the slots' spheres ahead: the spheres at the walls lie
    // apart in memory, and the pair pass has pushed their lines out of the cache
    let prefetch = PartnerPrefetch::with_sums(inp, force, torque, lo);
    let lo_v = _mm256_set1_epi32(lo as i32);
    let hist = slots.hist.as_mut_ptr() as *mut f64;
    let (f_out, t_out) = (
        force.as_mut_ptr() as *mut f64,
        torque.as_mut_ptr() as *mut f64,
    );
    let mut s = 0;
    while s < n {
        prefetch.partners::<LANES>(slots.particle, s);
        let m = (n - s).min(LANES);
        let mask: __mmask8 = if m == LANES { 0xff } else { (1u8 << m) - 1 };
        let load = |v: &[f64]| _mm512_maskz_loadu_pd(mask, v.as_ptr().add(s));
        let iv = _mm256_maskz_loadu_epi32(mask, slots.particle.as_ptr().add(s) as *const i32);
        let ia = lanes_of(iv);
        let (ri, mi) = radius_and_mass(mask, iv, inp);
        // the plane test, as FacePlane::contact (glam's dot: x, then + y, then + z)
        let c = load3(mask, &ia, inp.pos.as_ptr() as *const f64);
        let nv = slots.normal.map(load);
        let dot = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(nv[0], c[0]), _mm512_mul_pd(nv[1], c[1])),
            _mm512_mul_pd(nv[2], c[2]),
        );
        let sd = _mm512_sub_pd(dot, load(slots.offset));
        let d = _mm512_abs_pd(sd);
        // ordered: a NaN distance is no contact
        let touch = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(mask, d, ri);
        let along = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(sd, zero)
            | _mm512_cmp_pd_mask::<_CMP_LE_OQ>(d, _mm512_mul_pd(tiny, ri));
        let normal = nv.map(|x| _mm512_mask_blend_pd(along, _mm512_xor_pd(x, sign), x));
        let delta = _mm512_sub_pd(ri, d);
        let own: [i32; LANES] = core::array::from_fn(|l| (s + l) as i32);
        let kin = wall_kinematics(normal, delta, ri, mi, touch, &ia, inp);
        let xi0 = load3(touch, &own, hist);
        let (f, t, _, xi) = hertz_history_law::<KEEP_ATTRACTIVE>(&kin, &k, xi0, dt);
        // the history and the overlap of every slot: the law's where it touches, +0 elsewhere
        store3(mask, &own, hist, xi.map(|x| _mm512_maskz_mov_pd(touch, x)));
        let overlap = slots.overlap.as_mut_ptr().add(s);
        _mm512_mask_storeu_pd(overlap, mask, _mm512_maskz_mov_pd(touch, delta));
        // one contact per sphere: its force from + 0, added to what the pass summed before
        let out = lanes_of(_mm256_sub_epi32(iv, lo_v));
        let add = |a: [__m512d; 3], b: [__m512d; 3]| {
            [0, 1, 2].map(|x| _mm512_add_pd(a[x], _mm512_add_pd(zero, b[x])))
        };
        store3(touch, &out, f_out, add(load3(touch, &out, f_out), f));
        store3(touch, &out, t_out, add(load3(touch, &out, t_out), t));
        s += LANES;
    }
}
