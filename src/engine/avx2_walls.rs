//! The particle–wall contact law of the force pass, four wall contacts per AVX2 vector: the
//! wall law for the x86-64 CPUs without AVX-512, as [`super::avx512_walls`] is for those with.
//!
//! The geometry stays scalar ([`super::walls`]), but for the face slots' plane test
//! ([`hertz_history_slots`], [`super::face_slots`]); the law of the contacts it finds is the AVX2
//! pair kernel's ([`super::avx2_pairs`]: Hertz normal part, total-history tangential part;
//! the equations, sign convention, units and sources are there) with the wall's kinematics of
//! [`super::force_pass::run_pass`]: `n` from the wall to the sphere centre, `delta` the
//! overlap (m), `R* = r_i`, `m* = m_i`, `v_rel = v_i`, `c_i = r_i - delta/2`, and a wall that
//! neither moves nor turns (`c_j = 0`, `omega_j = 0`). Every lane performs the scalar law's
//! IEEE operations in its order, so the same bits.

#![cfg(target_arch = "x86_64")]

use super::avx2_pairs::{gather, hertz_history_law, load3, Kinematics, LANES};
use super::avx512_pairs::LawConsts;
use super::face_slots::SlotsPart;
use super::force_pass::{PassInput, WallQueue};
use super::pair_prefetch::PartnerPrefetch;
use crate::laws::PairProps;
use core::arch::x86_64::*;
use glam::DVec3;

/// The radii and masses of the spheres `idx`, broadcast when all are equal.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn radius_and_mass(idx: &[i32; LANES], inp: &PassInput<'_>) -> (__m256d, __m256d) {
    match inp.uniform {
        Some((r, m)) => (_mm256_set1_pd(r), _mm256_set1_pd(m)),
        None => (
            gather(idx, inp.radius.as_ptr()),
            gather(idx, inp.mass.as_ptr()),
        ),
    }
}

/// The wall's kinematics of the scalar law (module doc) for the unit normals `n` and the
/// overlaps `delta` (m) of the spheres `idx` with radii `ri` and masses `mi`.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn wall_kinematics(
    n: [__m256d; 3],
    delta: __m256d,
    ri: __m256d,
    mi: __m256d,
    idx: &[i32; LANES],
    inp: &PassInput<'_>,
) -> Kinematics {
    let zero = _mm256_setzero_pd();
    Kinematics {
        n,
        delta,
        r_eff: ri,
        m_eff: mi,
        v_rel: load3(idx, inp.vel.as_ptr() as *const f64),
        c_i: _mm256_sub_pd(ri, _mm256_mul_pd(_mm256_set1_pd(0.5), delta)),
        c_j: zero,
        wi: load3(idx, inp.omega.as_ptr() as *const f64),
        wj: [zero; 3],
    }
}

/// Evaluates the law of every contact in `q` with the wall properties `wall`: the new
/// tangential histories go back into `q.hist`, the force (N) and torque (N m) on each sphere
/// into `q.force`, `q.torque`.
///
/// # Safety
/// The CPU must support AVX2; `q.particle` must index `inp`'s arrays, which must have fewer
/// than 2^31 / 3 entries.
#[target_feature(enable = "avx2")]
pub unsafe fn hertz_history_walls<const KEEP_ATTRACTIVE: bool>(
    wall: &PairProps,
    inp: &PassInput<'_>,
    q: &mut WallQueue,
) {
    let n = q.particle.len();
    if n == 0 {
        return;
    }
    // whole vectors only: the queue is padded with copies of its last contact (valid indices)
    // up to a multiple of four, and cut back to its contacts at the end
    let padded = n.next_multiple_of(LANES);
    q.particle.resize(padded, q.particle[n - 1]);
    q.delta.resize(padded, q.delta[n - 1]);
    for a in 0..3 {
        q.normal[a].resize(padded, q.normal[a][n - 1]);
        q.hist[a].resize(padded, q.hist[a][n - 1]);
        q.force[a].resize(padded, 0.0);
        q.torque[a].resize(padded, 0.0);
    }
    let k = LawConsts::of(wall)
        .in_law_order()
        .map(|x| _mm256_set1_pd(x));
    let dt = _mm256_set1_pd(inp.dt);
    let mut s = 0;
    while s < padded {
        let load = |v: &[f64]| _mm256_loadu_pd(v[s..s + LANES].as_ptr());
        let idx = [0, 1, 2, 3].map(|l| q.particle[s + l]);
        let (ri, mi) = radius_and_mass(&idx, inp);
        let normal = [load(&q.normal[0]), load(&q.normal[1]), load(&q.normal[2])];
        let kin = wall_kinematics(normal, load(&q.delta), ri, mi, &idx, inp);
        let xi0 = [load(&q.hist[0]), load(&q.hist[1]), load(&q.hist[2])];
        let (force, torque, _, hist) =
            hertz_history_law::<KEEP_ATTRACTIVE, __m256d>(&kin, &k, xi0, dt);
        let store = |v: &mut [f64], x: __m256d| _mm256_storeu_pd(v[s..s + LANES].as_mut_ptr(), x);
        for a in 0..3 {
            store(&mut q.hist[a], hist[a]);
            store(&mut q.force[a], force[a]);
            store(&mut q.torque[a], torque[a]);
        }
        s += LANES;
    }
    q.particle.truncate(n);
    q.delta.truncate(n);
    for a in 0..3 {
        for v in [
            &mut q.normal[a],
            &mut q.hist[a],
            &mut q.force[a],
            &mut q.torque[a],
        ] {
            v.truncate(n);
        }
    }
}

/// The face slots' contacts ([`super::face_slots`]), four slots per vector, with the wall
/// properties `wall`: [`super::avx512_walls::hertz_history_slots`] (the same plane test, the
/// law of [`hertz_history_walls`] on each slot's history, one contact's sum added to the
/// sphere's force and torque in `force`, `torque`, indexed from `lo`; the history +0 and the
/// overlap 0 where a slot does not touch) for the CPUs without AVX-512. The lanes past the
/// last slot repeat it, and their results are dropped. Same bits as the scalar slot path.
///
/// # Safety
/// The CPU must support AVX2; `H` must be three f64 (`repr(C)`); the slots' spheres must index
/// `inp`'s arrays (fewer than 2^31 / 3 entries) and lie in `lo..lo + force.len()`.
#[target_feature(enable = "avx2")]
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
        .map(|x| _mm256_set1_pd(x));
    let dt = _mm256_set1_pd(inp.dt);
    let zero = _mm256_setzero_pd();
    let tiny = _mm256_set1_pd(1e-12);
    // in a large fill, the data of the slots' spheres ahead: the spheres at the walls lie
    // apart in memory, and the pair pass has pushed their lines out of the cache
    let prefetch = PartnerPrefetch::with_sums(inp, force, torque, lo);
    let sign = _mm256_set1_pd(-0.0);
    let hist = slots.hist.as_mut_ptr() as *mut f64;
    let lanes = |v: __m256d| {
        let mut a = [0.0; LANES];
        _mm256_storeu_pd(a.as_mut_ptr(), v);
        a
    };
    let mut s = 0;
    while s < n {
        prefetch.partners::<LANES>(slots.particle, s);
        let own: [i32; LANES] = core::array::from_fn(|l| (s + l).min(n - 1) as i32);
        let idx = own.map(|k| slots.particle[k as usize] as i32);
        let per_slot = |v: &[f64]| gather(&own, v.as_ptr());
        let (ri, mi) = radius_and_mass(&idx, inp);
        // the plane test, as FacePlane::contact (glam's dot: x, then + y, then + z)
        let c = load3(&idx, inp.pos.as_ptr() as *const f64);
        let nv = slots.normal.map(per_slot);
        let dot = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(nv[0], c[0]), _mm256_mul_pd(nv[1], c[1])),
            _mm256_mul_pd(nv[2], c[2]),
        );
        let sd = _mm256_sub_pd(dot, per_slot(slots.offset));
        let d = _mm256_andnot_pd(sign, sd);
        // ordered: a NaN distance is no contact
        let touch = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d, ri));
        let along = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(sd, zero),
            _mm256_cmp_pd::<_CMP_LE_OQ>(d, _mm256_mul_pd(tiny, ri)),
        );
        let normal = nv.map(|x| _mm256_blendv_pd(_mm256_xor_pd(x, sign), x, along));
        let delta = _mm256_sub_pd(ri, d);
        let kin = wall_kinematics(normal, delta, ri, mi, &idx, inp);
        let xi0 = load3(&own, hist);
        let (f, t, _, xi) = hertz_history_law::<KEEP_ATTRACTIVE, __m256d>(&kin, &k, xi0, dt);
        let (f, t, xi, delta) = (f.map(lanes), t.map(lanes), xi.map(lanes), lanes(delta));
        for l in 0..LANES.min(n - s) {
            let (k, i) = (s + l, idx[l] as usize - lo);
            let h = hist.add(3 * k);
            if touch & (1 << l) == 0 {
                // no contact: a new one starts without history
                (*h, *h.add(1), *h.add(2)) = (0.0, 0.0, 0.0);
                slots.overlap[k] = 0.0;
                continue;
            }
            (*h, *h.add(1), *h.add(2)) = (xi[0][l], xi[1][l], xi[2][l]);
            slots.overlap[k] = delta[l];
            // one contact per sphere: its force from + 0, added to what the pass summed before
            force[i] += DVec3::ZERO + DVec3::new(f[0][l], f[1][l], f[2][l]);
            torque[i] += DVec3::ZERO + DVec3::new(t[0][l], t[1][l], t[2][l]);
        }
        s += LANES;
    }
}
