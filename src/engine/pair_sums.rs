//! How the vector pair kernels ([`super::avx2_pairs`], [`super::avx512_pairs`]) hand their
//! contacts' forces and torques to the particles: one vector's results go through a small
//! record on the stack and are added one contact at a time in queue order, which is the
//! scalar loop's order, so that the sums, and with them the bits, are the scalar loop's. The
//! AVX2 kernel adds them, in the same order, to a [`SumRecord`] per particle instead: two
//! vector additions per particle and contact instead of six scalar ones (about −1 to +4% on
//! the discharge in alternation, once the alternation's own offset is taken off,
//! `reports/performance.md`).

use super::force_pass::{PassInput, PassOutput};
use glam::DVec3;

/// The force on i (N) and the torques on i and j (N m) of one vector of `L` contacts, by
/// component.
pub(super) struct Lanes<const L: usize> {
    pub f: [[f64; L]; 3],
    pub ti: [[f64; L]; 3],
    pub tj: [[f64; L]; 3],
}

impl<const L: usize> Lanes<L> {
    pub fn new() -> Self {
        Lanes {
            f: [[0.0; L]; 3],
            ti: [[0.0; L]; 3],
            tj: [[0.0; L]; 3],
        }
    }
}

/// Whether every queued i is a particle of the pass (`out.lo..hi`) and every j one of the pass
/// or, with `SPILL`, of the spill beyond it: checked once per queue (a branch-free pass the
/// compiler vectorises) instead of twice per contact in [`add_lanes`].
pub(super) fn sums_in_range<const SPILL: bool>(
    i: &[i32],
    j: &[i32],
    out: &PassOutput<'_>,
    hi: usize,
) -> bool {
    let lo = out.lo;
    let n = out.force.len().min(out.torque.len());
    let spill = out.spill_force.len().min(out.spill_torque.len());
    let in_pass = |p: i32| (p as usize).wrapping_sub(lo) < n;
    let in_spill = |p: i32| SPILL && (p as usize).wrapping_sub(hi) < spill;
    hi == lo + n
        && i.iter().fold(true, |ok, &p| ok & in_pass(p))
        && j.iter()
            .fold(true, |ok, &p| ok & (in_pass(p) | in_spill(p)))
}

/// Adds the forces and torques of the first `m` contacts of `lanes`, between particles `i[l]`
/// and `j[l]`, to the particles in lane order: `f` to i and `-f` to j, `ti` to i and `tj` to
/// j (to the spill beyond the pass with `SPILL` where `j >= hi`).
///
/// # Safety
/// [`sums_in_range`] must hold for `i[..m]`, `j[..m]`, `out` and `hi`.
#[inline(always)]
pub(super) unsafe fn add_lanes<const SPILL: bool, const L: usize>(
    i: &[i32],
    j: &[i32],
    m: usize,
    lanes: &Lanes<L>,
    out: &mut PassOutput<'_>,
    hi: usize,
) {
    let lo = out.lo;
    for l in 0..m {
        let i = *i.get_unchecked(l) as usize;
        let j = *j.get_unchecked(l) as usize;
        let f = DVec3::new(lanes.f[0][l], lanes.f[1][l], lanes.f[2][l]);
        let ti = DVec3::new(lanes.ti[0][l], lanes.ti[1][l], lanes.ti[2][l]);
        let tj = DVec3::new(lanes.tj[0][l], lanes.tj[1][l], lanes.tj[2][l]);
        *out.force.get_unchecked_mut(i - lo) += f;
        *out.torque.get_unchecked_mut(i - lo) += ti;
        if SPILL && j >= hi {
            add_to_spill(out, j - hi, f, tj);
        } else {
            *out.force.get_unchecked_mut(j - lo) -= f;
            *out.torque.get_unchecked_mut(j - lo) += tj;
        }
    }
}

/// Adds a contact's `-f` and `tj` to spill slot `s` (particle `hi + s`, beyond the pass).
///
/// # Safety
/// `s` must index `out`'s spill buffers ([`sums_in_range`] checks it for a queue).
#[inline(always)]
pub(super) unsafe fn add_to_spill(out: &mut PassOutput<'_>, s: usize, f: DVec3, tj: DVec3) {
    *out.spill_force.get_unchecked_mut(s) -= f;
    *out.spill_torque.get_unchecked_mut(s) += tj;
    out.spill_used = out.spill_used.max(s + 1);
}

/// One particle's force (N) and torque (N m) as the AVX2 pair kernel sums them: each a
/// 32-byte vector (x, y, z, and a fourth lane kept at +0.0), the two in one cache line, so that
/// a contact adds to a particle with two vector additions instead of six scalar ones. Each
/// lane is added to as the scalar loop adds to that component, in the same order: the sums'
/// bits are the scalar loop's.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, Default)]
pub struct SumRecord {
    pub f: [f64; 4],
    pub t: [f64; 4],
}

impl SumRecord {
    /// The record of a particle whose sums so far are `force` and `torque`.
    #[inline(always)]
    pub fn of(force: DVec3, torque: DVec3) -> Self {
        SumRecord {
            f: [force.x, force.y, force.z, 0.0],
            t: [torque.x, torque.y, torque.z, 0.0],
        }
    }
}

/// Fills `records` with the body forces of `out`'s particles (one record per particle of its
/// range), as [`super::force_pass::body_forces`] computes them, for a kernel that adds to the
/// records instead of `out`.
pub(super) fn body_records(
    inp: &PassInput<'_>,
    out: &PassOutput<'_>,
    records: &mut Vec<SumRecord>,
) {
    records.clear();
    let mass = &inp.mass[out.lo..out.lo + out.force.len()];
    records.extend(
        mass.iter()
            .map(|&m| SumRecord::of(inp.gravity * m, DVec3::ZERO)),
    );
}
