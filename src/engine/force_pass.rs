//! The force pass over a range of particles: body forces, the particle–particle contacts of
//! their rows of the half list, and their wall contacts. One thread runs it over all particles;
//! two threads run it over two ranges at once ([`super::world::World::set_threads`]).
//!
//! Splitting a half list: a row i holds pairs (i, j) with j > i, so the thread that owns rows
//! `lo..hi` also produces forces on particles j >= hi, which the next thread owns. Those go into
//! the thread's *spill* buffer (indexed j - hi) and are added after both threads are done, in
//! a fixed order. A two-thread run is therefore deterministic, but its sums are taken in another
//! order than a one-thread run's: the two agree to round-off per step and statistically over a
//! run, not bit for bit.

use super::pair_sums::SumRecord;
use super::walls::{WallGeom, WallPass};
use crate::laws::{ContactKinematics, ContactLaw, HistOf, PropTable};
use glam::DVec3;

/// The particle state a force pass reads.
pub struct PassInput<'a> {
    pub pos: &'a [DVec3],
    pub vel: &'a [DVec3],
    pub omega: &'a [DVec3],
    pub radius: &'a [f64],
    pub mass: &'a [f64],
    pub material: &'a [u16],
    pub gravity: DVec3,
    pub dt: f64,
    /// Evaluate the pairs with the AVX-512 kernel ([`super::avx512_pairs`]); the caller checked
    /// that the CPU has it. Ignored for a law the kernel does not implement.
    pub vector: bool,
    /// Evaluate the pairs with the AVX2 kernel ([`super::avx2_pairs`], and with one material
    /// the wall law, [`super::avx2_walls`]); the caller checked that the CPU has it. Ignored
    /// for a law the kernel does not implement, and when `vector` is set.
    pub avx2: bool,
    /// `Some((radius, mass))` when every sphere has this radius and mass: the vector kernel
    /// then broadcasts them instead of gathering them per pair ([`uniform_spheres`]).
    pub uniform: Option<(f64, f64)>,
}

/// `Some((radius, mass))` if all spheres have the same radius and the same mass (bit for bit),
/// as in a monodisperse scene; `None` otherwise or when there are none. Checked at every pass
/// (clumps change member masses), with one branch-free pass over the two arrays.
pub fn uniform_spheres(radius: &[f64], mass: &[f64]) -> Option<(f64, f64)> {
    let (&r0, &m0) = (radius.first()?, mass.first()?);
    let (rb, mb) = (r0.to_bits(), m0.to_bits());
    let differ = radius.iter().zip(mass).fold(0u64, |acc, (r, m)| {
        acc | (r.to_bits() ^ rb) | (m.to_bits() ^ mb)
    });
    (differ == 0 && radius.len() == mass.len()).then_some((r0, m0))
}

/// Where a pass over particles `lo..lo + force.len()` writes: its own particles' force and
/// torque, and (with `SPILL`) the spill buffers for the particles after its range.
pub struct PassOutput<'a> {
    pub lo: usize,
    pub force: &'a mut [DVec3],
    pub torque: &'a mut [DVec3],
    pub spill_force: &'a mut [DVec3],
    pub spill_torque: &'a mut [DVec3],
    /// One past the highest spill index written (the reduction stops there).
    pub spill_used: usize,
    /// Scratch of the vector wall law (kept between passes: no allocation per step).
    pub wall_queue: &'a mut WallQueue,
    /// Scratch of the AVX2 pair kernel's sums, one record per particle of the range (kept
    /// between passes).
    pub pair_sums: &'a mut Vec<SumRecord>,
}

/// The wall contacts of a pass range waiting for the vector law, in contact order (one
/// array per component): the sphere, the unit normal from the wall, the overlap (m), the
/// tangential history (m; the law's result replaces it), and the law's force (N) and torque
/// (N m) on the sphere.
#[derive(Debug, Default)]
pub struct WallQueue {
    pub particle: Vec<i32>,
    pub normal: [Vec<f64>; 3],
    pub delta: Vec<f64>,
    pub hist: [Vec<f64>; 3],
    pub force: [Vec<f64>; 3],
    pub torque: [Vec<f64>; 3],
}

impl WallQueue {
    fn clear(&mut self) {
        self.particle.clear();
        self.delta.clear();
        for a in 0..3 {
            self.normal[a].clear();
            self.hist[a].clear();
            self.force[a].clear();
            self.torque[a].clear();
        }
    }

    #[inline(always)]
    pub(super) fn push(&mut self, i: usize, normal: DVec3, delta: f64, hist: [f64; 3]) {
        self.particle.push(i as i32);
        self.delta.push(delta);
        for a in 0..3 {
            self.normal[a].push(normal[a]);
            self.hist[a].push(hist[a]);
        }
    }
}

/// The list rows of the pass: `row[i]..row[i+1]` index `nbr` (and `owner`, the row of each
/// entry); `hist` is the history slice starting at `row[lo]`.
pub struct PassRows<'a, H> {
    pub row: &'a [u32],
    pub nbr: &'a [u32],
    pub owner: &'a [u32],
    pub hist: &'a mut [H],
}

/// Body forces, then pair contacts, then wall contacts, of the particles of `out`'s range.
/// With `SPILL = false` the range must run to the last particle (no j lies beyond it).
#[inline(never)]
pub fn run_pass<M: ContactLaw, const SPILL: bool>(
    law: &M,
    props: &PropTable,
    inp: &PassInput<'_>,
    mut rows: PassRows<'_, HistOf<M>>,
    walls: (&WallGeom<'_>, &mut WallPass<'_, HistOf<M>>),
    out: &mut PassOutput<'_>,
) {
    let lo = out.lo;
    let hi = lo + out.force.len();
    let dt = inp.dt;
    // body forces and particle–particle (a vector kernel sets the body forces itself)
    let vector = (inp.vector || inp.avx2) && vector_pairs::<M, SPILL>(props, inp, &mut rows, out);
    if !vector {
        body_forces(inp, out);
        scalar_pairs::<M, SPILL>(law, props, inp, rows, out);
    }
    // particle–wall
    let (geom, pass) = walls;
    if (inp.vector || inp.avx2) && vector_walls::<M>(props, inp, geom, pass, out) {
        return;
    }
    // the face slots: one plane contact at most, on the slot's history
    pass.slots
        .for_each_touching(inp.pos, inp.radius, |i, normal, delta, hist| {
            let kin = wall_kinematics(inp, i, normal, delta);
            let r = law.contact(props.wall(inp.material[i] as usize), &kin, hist, dt);
            // as the general path's sum over one contact, from + 0
            out.force[i - lo] += DVec3::ZERO + r.force_i;
            out.torque[i - lo] += DVec3::ZERO + r.torque_i;
        });
    let mut wall_contacts = |i: usize| {
        let wp = props.wall(inp.material[i] as usize);
        let mut f = DVec3::ZERO;
        let mut t = DVec3::ZERO;
        let mut touched = false;
        pass.for_each_contact(geom, i, inp.pos[i], inp.radius[i], |touch, hist| {
            touched = true;
            let kin = wall_kinematics(inp, i, touch.normal, touch.overlap);
            let r = law.contact(wp, &kin, hist, dt);
            f += r.force_i;
            t += r.torque_i;
        });
        // only spheres in contact (a sum of no contacts, + 0, would turn a -0 force into +0
        // where the vector path leaves it)
        if touched {
            out.force[i - lo] += f;
            out.torque[i - lo] += t;
        }
    };
    // only the other particles that can touch a wall, as in the vector path
    match geom.general(lo, hi) {
        Some(reach) => reach.iter().for_each(|&i| wall_contacts(i as usize)),
        _ => (lo..hi).for_each(wall_contacts),
    }
}

/// The kinematics of sphere `i` against a wall that neither moves nor turns, with the unit
/// normal `n` from the wall to the centre and the overlap `delta` (m): R* = r_i, m* = m_i,
/// v_rel = v_i, c_i = r_i - delta/2, c_j = 0, omega_j = 0.
#[inline(always)]
fn wall_kinematics(inp: &PassInput<'_>, i: usize, n: DVec3, delta: f64) -> ContactKinematics {
    let ri = inp.radius[i];
    ContactKinematics {
        n,
        delta,
        r_eff: ri,
        m_eff: inp.mass[i],
        v_rel: inp.vel[i],
        c_i: ri - 0.5 * delta,
        c_j: 0.0,
        omega_i: inp.omega[i],
        omega_j: DVec3::ZERO,
    }
}

/// The pair contacts of the rows `out.lo..`, in list order (the reference path).
#[inline(always)]
fn scalar_pairs<M: ContactLaw, const SPILL: bool>(
    law: &M,
    props: &PropTable,
    inp: &PassInput<'_>,
    rows: PassRows<'_, HistOf<M>>,
    out: &mut PassOutput<'_>,
) {
    let lo = out.lo;
    let hi = lo + out.force.len();
    let dt = inp.dt;
    let hist_base = rows.row[lo] as usize;
    for i in lo..hi {
        let (s, e) = (rows.row[i] as usize, rows.row[i + 1] as usize);
        if s == e {
            continue;
        }
        let (xi, ri, mi) = (inp.pos[i], inp.radius[i], inp.mass[i]);
        let mat_i = inp.material[i] as usize;
        for k in s..e {
            let j = rows.nbr[k] as usize;
            let d = xi - inp.pos[j];
            let rj = inp.radius[j];
            let rs = ri + rj;
            let dist2 = d.length_squared();
            let hist = &mut rows.hist[k - hist_base];
            if dist2 >= rs * rs {
                // not touching: a new contact starts without history (LIGGGHTS)
                *hist = Default::default();
                continue;
            }
            let dist = dist2.sqrt();
            let delta = rs - dist;
            let mj = inp.mass[j];
            // one division: the vector kernel does the same, and divisions are its slowest part
            let kin = ContactKinematics {
                n: d * (1.0 / dist),
                delta,
                r_eff: ri * rj / rs,
                m_eff: mi * mj / (mi + mj),
                v_rel: inp.vel[i] - inp.vel[j],
                c_i: ri - 0.5 * delta,
                c_j: rj - 0.5 * delta,
                omega_i: inp.omega[i],
                omega_j: inp.omega[j],
            };
            let pp = props.pair(mat_i, inp.material[j] as usize);
            let r = law.contact(pp, &kin, hist, dt);
            out.force[i - lo] += r.force_i;
            out.torque[i - lo] += r.torque_i;
            if SPILL && j >= hi {
                let s = j - hi;
                out.spill_force[s] -= r.force_i;
                out.spill_torque[s] += r.torque_j;
                out.spill_used = out.spill_used.max(s + 1);
            } else {
                out.force[j - lo] -= r.force_i;
                out.torque[j - lo] += r.torque_j;
            }
        }
    }
}

/// The body forces of `out`'s particles: F = m g (N), no torque; the first term of each
/// particle's sums.
#[inline(always)]
pub(super) fn body_forces(inp: &PassInput<'_>, out: &mut PassOutput<'_>) {
    let lo = out.lo;
    // zipped slices: indexed through `out`, each store reloaded the slices' pointers and
    // lengths (the compiler could not tell the stores from them)
    let body = out.force.iter_mut().zip(out.torque.iter_mut());
    for ((f, t), &m) in body.zip(&inp.mass[lo..]) {
        *f = inp.gravity * m;
        *t = DVec3::ZERO;
    }
}

/// The body forces and the pair contacts with the AVX-512 kernel (`inp.vector`) or else the
/// AVX2 one (which sets the body forces itself) when it implements `M`; false (nothing done)
/// when it does not.
#[inline(always)]
fn vector_pairs<M: ContactLaw, const SPILL: bool>(
    props: &PropTable,
    inp: &PassInput<'_>,
    rows: &mut PassRows<'_, HistOf<M>>,
    out: &mut PassOutput<'_>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        // the kernel reads a history entry as three f64: the total-history tangential state
        // alone (History is repr(C))
        if std::mem::size_of::<HistOf<M>>() != 3 * std::mem::size_of::<f64>() {
            return false;
        }
        // the kernel's gathers take 32-bit offsets of 3 f64 per particle and per list entry
        let limit = (i32::MAX / 3) as usize;
        if inp.pos.len() > limit || rows.nbr.len() > limit || rows.owner.len() != rows.nbr.len() {
            return false;
        }
        let hist = rows.hist.as_mut_ptr() as *mut f64;
        // SAFETY: the caller set `vector` only after `cpu_supports()`; `hist` covers the
        // entries row[lo]..row[hi] (3 f64 each, checked above) and is borrowed mutably by
        // `rows` for the duration of the call.
        let (row, nbr, owner) = (rows.row, rows.nbr, rows.owner);
        use super::{avx2_pairs as avx2, avx512_pairs as avx512};
        if inp.vector && M::VECTOR_HERTZ.is_some() {
            body_forces(inp, out);
        }
        match (M::VECTOR_HERTZ, inp.vector) {
            (Some(true), true) => unsafe {
                avx512::hertz_history_pairs::<true, SPILL>(props, inp, row, nbr, owner, hist, out)
            },
            (Some(false), true) => unsafe {
                avx512::hertz_history_pairs::<false, SPILL>(props, inp, row, nbr, owner, hist, out)
            },
            (Some(true), false) => unsafe {
                avx2::hertz_history_pairs::<true, SPILL>(props, inp, row, nbr, owner, hist, out)
            },
            (Some(false), false) => unsafe {
                avx2::hertz_history_pairs::<false, SPILL>(props, inp, row, nbr, owner, hist, out)
            },
            (None, _) => return false,
        }
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (props, inp, rows, out);
        false
    }
}

/// The wall contacts of `out`'s range with the AVX-512 law (`inp.vector`) or else the AVX2
/// one, when it implements `M` and the spheres have one material; false (nothing done)
/// otherwise. The geometry runs first for the whole range (the contacts and their previous
/// histories go into the queue), then the law on eight or four contacts at a time, then each
/// sphere gets the sum of its contacts' forces, summed in contact order as the scalar loop of
/// [`run_pass`] sums them.
#[inline(always)]
fn vector_walls<M: ContactLaw>(
    props: &PropTable,
    inp: &PassInput<'_>,
    geom: &WallGeom<'_>,
    pass: &mut WallPass<'_, HistOf<M>>,
    out: &mut PassOutput<'_>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        // a history entry read as three f64 (History is repr(C)), one wall property row, and
        // 32-bit gather offsets of 3 f64 per particle
        if std::mem::size_of::<HistOf<M>>() != 3 * std::mem::size_of::<f64>()
            || props.n_materials() != 1
            || inp.pos.len() > (i32::MAX / 3) as usize
        {
            return false;
        }
        let Some(keep_attractive) = M::VECTOR_HERTZ else {
            return false;
        };
        let lo = out.lo;
        let hi = lo + out.force.len();
        let q = &mut *out.wall_queue;
        q.clear();
        let first = pass.contacts_len();
        let mut geometry = |i: usize| {
            pass.for_each_contact(geom, i, inp.pos[i], inp.radius[i], |touch, hist| {
                // SAFETY: HistOf<M> is three f64 (checked above, repr(C))
                let h = unsafe { *(hist as *const HistOf<M> as *const [f64; 3]) };
                q.push(i, touch.normal, touch.overlap, h);
            });
        };
        // only the other particles that can touch a wall (no branch per particle that cannot)
        match geom.general(lo, hi) {
            Some(reach) => reach.iter().for_each(|&i| geometry(i as usize)),
            _ => (lo..hi).for_each(geometry),
        }
        use super::{avx2_walls as avx2, avx512_walls as avx512};
        let wall = props.wall(0);
        // then the face slots' contacts (no sphere is in both): the plane test and the law in
        // one kernel
        let (slots, force, torque) = (&mut pass.slots, &mut *out.force, &mut *out.torque);
        // SAFETY: the caller set `vector` or `avx2` only after that kernel's `cpu_supports()`;
        // HistOf<M> is three f64 (checked above, repr(C)); the slots are this pass's spheres,
        // one each
        unsafe {
            match (keep_attractive, inp.vector) {
                (true, true) => {
                    avx512::hertz_history_slots::<true, _>(wall, inp, slots, lo, force, torque)
                }
                (false, true) => {
                    avx512::hertz_history_slots::<false, _>(wall, inp, slots, lo, force, torque)
                }
                (true, false) => {
                    avx2::hertz_history_slots::<true, _>(wall, inp, slots, lo, force, torque)
                }
                (false, false) => {
                    avx2::hertz_history_slots::<false, _>(wall, inp, slots, lo, force, torque)
                }
            }
        }
        // SAFETY: the caller set `vector` or `avx2` only after that kernel's `cpu_supports()`;
        // the queue's particles are of this pass's range
        unsafe {
            match (keep_attractive, inp.vector) {
                (true, true) => avx512::hertz_history_walls::<true>(wall, inp, q),
                (false, true) => avx512::hertz_history_walls::<false>(wall, inp, q),
                (true, false) => avx2::hertz_history_walls::<true>(wall, inp, q),
                (false, false) => avx2::hertz_history_walls::<false>(wall, inp, q),
            }
        }
        // one queue entry per contact pushed, in order
        for (k, c) in pass.contacts_since(first).iter_mut().enumerate() {
            let h = [q.hist[0][k], q.hist[1][k], q.hist[2][k]];
            // SAFETY: as above
            unsafe { *(&mut c.hist as *mut HistOf<M> as *mut [f64; 3]) = h };
        }
        // the queue is in particle order: one sum per sphere in contact
        let mut k = 0;
        while k < q.particle.len() {
            let i = q.particle[k];
            let mut f = DVec3::ZERO;
            let mut t = DVec3::ZERO;
            while k < q.particle.len() && q.particle[k] == i {
                f += DVec3::new(q.force[0][k], q.force[1][k], q.force[2][k]);
                t += DVec3::new(q.torque[0][k], q.torque[1][k], q.torque[2][k]);
                k += 1;
            }
            out.force[i as usize - lo] += f;
            out.torque[i as usize - lo] += t;
        }
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (props, inp, geom, pass, out);
        false
    }
}

/// Relative costs of the parts of a force pass, measured on the default funnel (perf): a list
/// entry whose pair does not touch, a contact, a wall candidate triangle, and the per-particle
/// work (body force, kicks).
const COST_ENTRY: u64 = 1;
const COST_CONTACT: u64 = 12;
const COST_WALL_CANDIDATE: u64 = 4;
const COST_PARTICLE: u64 = 3;

/// Where to split the particles between two threads so that each gets about half of the work.
/// `cum_entries`, `cum_contacts` and `cum_walls` are prefix sums over the particles (length
/// n + 1) of their list entries, touching pairs and wall candidates (`cum_walls` may be empty).
/// Deterministic: it depends on the state only, not on timings.
pub fn balanced_split(cum_entries: &[u32], cum_contacts: &[u32], cum_walls: &[u32]) -> usize {
    let n = cum_entries.len().saturating_sub(1);
    let walls = cum_walls.len() == cum_entries.len();
    let contacts = cum_contacts.len() == cum_entries.len();
    let cost = |i: usize| {
        COST_ENTRY * cum_entries[i] as u64
            + COST_PARTICLE * i as u64
            + if contacts {
                COST_CONTACT * cum_contacts[i] as u64
            } else {
                0
            }
            + if walls {
                COST_WALL_CANDIDATE * cum_walls[i] as u64
            } else {
                0
            }
    };
    let half = cost(n) / 2;
    // cost is increasing in i: binary search for the first i with cost(i) >= half
    let (mut a, mut b) = (0usize, n);
    while a < b {
        let m = (a + b) / 2;
        if cost(m) < half {
            a = m + 1;
        } else {
            b = m;
        }
    }
    a
}

/// Prefix sums of the touching pairs per row of the half list (into `out`, length n + 1).
pub fn touching_prefix(
    pos: &[DVec3],
    radius: &[f64],
    row: &[u32],
    nbr: &[u32],
    out: &mut Vec<u32>,
) {
    out.clear();
    out.push(0);
    let mut total = 0u32;
    for i in 0..row.len().saturating_sub(1) {
        for &j in &nbr[row[i] as usize..row[i + 1] as usize] {
            let rs = radius[i] + radius[j as usize];
            total += ((pos[i] - pos[j as usize]).length_squared() < rs * rs) as u32;
        }
        out.push(total);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_spheres_needs_every_radius_and_mass_equal() {
        assert_eq!(uniform_spheres(&[1.0; 5], &[2.0; 5]), Some((1.0, 2.0)));
        assert_eq!(uniform_spheres(&[], &[]), None);
        let mut r = [1.0; 9];
        r[8] = 1.0 + f64::EPSILON;
        assert_eq!(uniform_spheres(&r, &[2.0; 9]), None);
        let mut m = [2.0; 9];
        m[3] = 2.5;
        assert_eq!(uniform_spheres(&[1.0; 9], &m), None);
    }

    #[test]
    fn touching_prefix_counts_overlaps() {
        // three spheres of radius 1 on a line at 0, 1.5, 5: pair (0,1) touches, (1,2) does not
        let pos = [DVec3::ZERO, DVec3::X * 1.5, DVec3::X * 5.0];
        let radius = [1.0; 3];
        let row = [0, 1, 2, 2];
        let nbr = [1, 2];
        let mut out = Vec::new();
        touching_prefix(&pos, &radius, &row, &nbr, &mut out);
        assert_eq!(out, vec![0, 1, 1, 1]);
    }

    #[test]
    fn split_balances_entries_and_particles() {
        // 4 particles with 10, 0, 0, 0 entries: cumulative cost 0, 13, 16, 19, 22 -> half is 11,
        // first reached after particle 0
        let row = [0, 10, 10, 10, 10];
        assert_eq!(balanced_split(&row, &[], &[]), 1);
        // uniform rows split in the middle
        let row: Vec<u32> = (0..=100).map(|i| 5 * i).collect();
        assert_eq!(balanced_split(&row, &[], &[]), 50);
        assert_eq!(balanced_split(&[0], &[], &[]), 0);
        // wall candidates on the first 10 particles move the split down: cost(i) =
        // 8 i + 80 min(i, 10), total 1600, half 800 first reached at i = 10 (cost(9) = 792)
        let wall: Vec<u32> = (0..=100u32).map(|i| 20 * i.min(10)).collect();
        assert_eq!(balanced_split(&row, &[], &wall), 10);
        // contacts on the last 50 particles only move it up: cost(i) = 8 i + 12 max(i-50, 0),
        // total 1400, half 700 at 8 i + 12 (i - 50) = 700 -> i = 65
        let contacts: Vec<u32> = (0..=100u32).map(|i| i.saturating_sub(50)).collect();
        assert_eq!(balanced_split(&row, &contacts, &[]), 65);
    }
}
