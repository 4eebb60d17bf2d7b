//! The particle–wall contact law of the force pass, four wall contacts per AVX2 vector: the
//! wall law for the x86-64 CPUs without AVX-512, as [`super::avx512_walls`] is for those with.
//!
//! The geometry stays scalar ([`super::walls`]); the law of the contacts it finds is the AVX2
//! pair kernel's ([`super::avx2_pairs`]: Hertz normal part, total-history tangential part;
//! the equations, sign convention, units and sources are there) with the wall's kinematics of
//! [`super::force_pass::run_pass`]: `n` from the wall to the sphere centre, `delta` the
//! overlap (m), `R* = r_i`, `m* = m_i`, `v_rel = v_i`, `c_i = r_i - delta/2`, and a wall that
//! neither moves nor turns (`c_j = 0`, `omega_j = 0`). Every lane performs the scalar law's
//! IEEE operations in its order, so the same bits.

#![cfg(target_arch = "x86_64")]

use super::avx2_pairs::{gather, hertz_history_law, load3, Kinematics, LANES};
use super::avx512_pairs::LawConsts;
use super::force_pass::{PassInput, WallQueue};
use crate::laws::PairProps;
use core::arch::x86_64::*;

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
    let zero = _mm256_setzero_pd();
    let half = _mm256_set1_pd(0.5);
    let mut s = 0;
    while s < padded {
        let load = |v: &[f64]| _mm256_loadu_pd(v[s..s + LANES].as_ptr());
        let idx = [0, 1, 2, 3].map(|l| q.particle[s + l]);
        let (ri, mi) = match inp.uniform {
            Some((r, m)) => (_mm256_set1_pd(r), _mm256_set1_pd(m)),
            None => (
                gather(&idx, inp.radius.as_ptr()),
                gather(&idx, inp.mass.as_ptr()),
            ),
        };
        let delta = load(&q.delta);
        let kin = Kinematics {
            n: [load(&q.normal[0]), load(&q.normal[1]), load(&q.normal[2])],
            delta,
            r_eff: ri,
            m_eff: mi,
            v_rel: load3(&idx, inp.vel.as_ptr() as *const f64),
            c_i: _mm256_sub_pd(ri, _mm256_mul_pd(half, delta)),
            c_j: zero,
            wi: load3(&idx, inp.omega.as_ptr() as *const f64),
            wj: [zero; 3],
        };
        let xi0 = [load(&q.hist[0]), load(&q.hist[1]), load(&q.hist[2])];
        let (force, torque, _, hist) = hertz_history_law::<KEEP_ATTRACTIVE>(&kin, &k, xi0, dt);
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
