//! The simulation state and the step pipeline. One step reads top to bottom:
//!
//! 1. half kick and drift (velocity Verlet, as LIGGGHTS `fix nve/sphere`);
//! 2. sink: particles below the sink plane are counted as discharged;
//! 3. neighbour list and wall candidates, rebuilt only when a particle moved more than skin/2;
//! 4. forces: body forces, particle–particle contacts, particle–wall contacts, then the bond
//!    forces ([`super::bonds`]), then the clumps sum their members' forces into their bodies;
//! 5. second half kick.
//!
//! Clumps ([`super::clumps`]) integrate their rigid bodies in stages 1 and 5 instead of their
//! member spheres. Bonds and clumps are `Option`s checked once per step: a scene without them
//! runs exactly the stages above and nothing else. Later effects (aging kinetics) are further
//! stages of this pipeline, each present only when the scene calls for it. The pipeline is also
//! compiled once without the optional stages ([`World::step_without_optional_effects`]), so the
//! benchmark can show what their presence in the binary costs a zero-age scene.
//!
//! With two threads ([`World::set_threads`]) stages 1, 3 (the pair scan), 4 and 5 are split
//! between the calling thread and a spinning worker ([`super::team`], [`super::force_pass`]).

use super::bonds::BondSet; // bonds issue
use super::clumps::ClumpSet; // bonds issue
use super::force_pass::{
    balanced_split, run_pass, touching_prefix, uniform_spheres, PassInput, PassOutput, PassRows,
    WallQueue,
};
use super::kernel::{KernelChoice, PairKernel};
use super::neighbour::{BothFilters, NeighbourList};
use super::pair_sums::SumRecord;
use super::particles::{Particles, Sphere};
use super::team::Team;
use super::walls::WallSet;
use crate::laws::{ContactLaw, HistOf, NormalLaw, PropTable};

use glam::DVec3;

/// A particle that passed the sink.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit {
    pub id: u64,
    /// Simulated time at which its centre crossed the sink plane (s).
    pub time: f64,
    pub mass: f64,
}

/// What the stop test of [`World::advance`] reads after a step: its time, step count, exits
/// and the spheres left; not the velocities, which still lack the step's second half kick.
pub struct StepView<'a, M: ContactLaw> {
    world: &'a World<M>,
}

impl<M: ContactLaw> StepView<'_, M> {
    /// Simulated time after the step (s).
    pub fn time(&self) -> f64 {
        self.world.time
    }
    pub fn steps(&self) -> u64 {
        self.world.steps
    }
    /// Every particle that passed the sink so far.
    pub fn exits(&self) -> &[Exit] {
        &self.world.exits
    }
    /// Particles not yet discharged.
    pub fn remaining(&self) -> usize {
        self.world.remaining()
    }
    /// Spheres in the arrays (discharged ones leave them at a list rebuild).
    pub fn particles(&self) -> usize {
        self.world.particles.len()
    }
}

/// Energy bookkeeping (J).
#[derive(Debug, Clone, Copy, Default)]
pub struct Energies {
    pub kinetic: f64,
    /// m |g| h with h the height along -g.
    pub potential: f64,
    /// Normal elastic energy stored in the contacts.
    pub elastic: f64,
}

impl Energies {
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential + self.elastic
    }
}

pub struct World<M: ContactLaw> {
    pub particles: Particles,
    pub law: M,
    pub props: PropTable,
    pub nlist: NeighbourList<HistOf<M>>,
    pub walls: WallSet<HistOf<M>>,
    pub gravity: DVec3,
    pub dt: f64,
    pub time: f64,
    pub steps: u64,
    /// Particles whose centre is below this height are discharged.
    pub sink_z: f64,
    pub exits: Vec<Exit>,
    /// Energy (kinetic + potential) carried away by discharged particles (J).
    pub removed_energy: f64,
    pub(crate) alive: Vec<bool>, // bonds issue: pub(crate) for engine::clumps
    /// Entries of `alive` that are true, kept at the sink so that a stop test per step is O(1)
    alive_count: usize,
    dead_waiting: u64,
    /// The particles within a skin above the sink at the last list build, and the `sink_z`
    /// they were found for: until a rebuild is due no other particle can be below the sink
    sink_watch: Vec<u32>,
    sink_watch_z: f64,
    // bonds issue: the bond and clump stages, absent unless the scene calls for them
    pub bonds: Option<BondSet>,
    pub clumps: Option<ClumpSet>,
    // performance issue: the second thread, where the particles are split between the two,
    // and the first thread's forces on the second's particles
    team: Option<Team>,
    split: usize,
    spill_force: Vec<DVec3>,
    spill_torque: Vec<DVec3>,
    /// length of the spill buffers, for the list build and split in `spill_key`
    spill_len: usize,
    spill_key: (u64, usize),
    wall_queues: [WallQueue; 2],
    pair_sums: [Vec<SumRecord>; 2],
    contacts_prefix: Vec<u32>,
    kernel: PairKernel,
}

/// What a kick reads.
struct KickInput<'a> {
    force: &'a [DVec3],
    torque: &'a [DVec3],
    inv_mass: &'a [f64],
    inv_inertia: &'a [f64],
    /// Run the AVX-512 loops ([`super::avx512_kick`], same bits); the CPU was checked.
    vector: bool,
    /// Else run the AVX2 loops ([`super::avx2_kick`], same bits); the CPU was checked.
    avx2: bool,
}

/// Lists in `watch` the particles whose centre is below `sink_z` + twice their allowance
/// (positions at a list build). No other particle can reach the sink before the list is
/// rebuilt: until then each is within its allowance of its reference, which is within half of
/// it from the centre at the build.
fn watch_sink(pos: &[DVec3], allow: &[f64], sink_z: f64, watch: &mut Vec<u32>) {
    watch.clear();
    let below = pos.iter().zip(allow).enumerate();
    let below = below.filter(|(_, (x, a))| x.z < sink_z + 2.0 * *a);
    watch.extend(below.map(|(i, _)| i as u32));
}

/// `KICKS` half kicks (two: the previous step's second and this step's first, with the same
/// force) and the drift of spheres `lo..lo + vel.len()`; true if one moved more than
/// sqrt(lim2) from its position at the last list build.
#[allow(clippy::too_many_arguments)]
fn kick_drift_range<const KICKS: usize>(
    k: &KickInput<'_>,
    lo: usize,
    vel: &mut [DVec3],
    omega: &mut [DVec3],
    pos: &mut [DVec3],
    built: &[DVec3],
    h: f64,
    dt: f64,
    lim2: f64,
) -> bool {
    // the vector loop takes the spheres eight (AVX-512) or four (AVX2) at a time, this loop
    // the rest
    let (mut done, mut moved) = (0, false);
    #[cfg(target_arch = "x86_64")]
    if k.vector || k.avx2 {
        let n = vel.len();
        let (f, t) = (&k.force[lo..lo + n], &k.torque[lo..lo + n]);
        let (im, ii) = (&k.inv_mass[lo..lo + n], &k.inv_inertia[lo..lo + n]);
        let (pos, built) = (&mut pos[..n], &built[lo..lo + n]);
        use super::{avx2_kick as avx2, avx512_kick as avx512};
        // SAFETY: `vector` and `avx2` are set only after the CPU check; every slice is n long
        (done, moved) = unsafe {
            if k.vector {
                avx512::kick_drift::<KICKS>(f, t, im, ii, vel, omega, pos, built, h, dt, lim2)
            } else {
                avx2::kick_drift::<KICKS>(f, t, im, ii, vel, omega, pos, built, h, dt, lim2)
            }
        };
    }
    let rest = vel[done..]
        .iter_mut()
        .zip(&mut omega[done..])
        .zip(&mut pos[done..]);
    for (a, ((v, w), x)) in rest.enumerate() {
        let i = lo + done + a;
        for _ in 0..KICKS {
            *v += k.force[i] * (h * k.inv_mass[i]);
            *w += k.torque[i] * (h * k.inv_inertia[i]);
        }
        *x += *v * dt;
        moved |= (*x - built[i]).length_squared() > lim2;
    }
    moved
}

/// Half kick of spheres `lo..lo + vel.len()`.
fn kick_range(k: &KickInput<'_>, lo: usize, vel: &mut [DVec3], omega: &mut [DVec3], h: f64) {
    // the vector loop takes the spheres eight (AVX-512) or four (AVX2) at a time, this loop
    // the rest
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if k.vector || k.avx2 {
        let n = vel.len();
        let (f, t) = (&k.force[lo..lo + n], &k.torque[lo..lo + n]);
        let (im, ii) = (&k.inv_mass[lo..lo + n], &k.inv_inertia[lo..lo + n]);
        let omega = &mut omega[..n];
        use super::{avx2_kick as avx2, avx512_kick as avx512};
        // SAFETY: `vector` and `avx2` are set only after the CPU check; every slice is n long
        done = unsafe {
            if k.vector {
                avx512::kick(f, t, im, ii, vel, omega, h)
            } else {
                avx2::kick(f, t, im, ii, vel, omega, h)
            }
        };
    }
    for (a, (v, w)) in vel[done..].iter_mut().zip(&mut omega[done..]).enumerate() {
        let i = lo + done + a;
        *v += k.force[i] * (h * k.inv_mass[i]);
        *w += k.torque[i] * (h * k.inv_inertia[i]);
    }
}

/// Discharged particles are dropped at the next rebuild, or after this many steps.
const MAX_DEAD_WAIT: u64 = 50;

impl<M: ContactLaw> World<M> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        particles: Particles,
        law: M,
        props: PropTable,
        walls: WallSet<HistOf<M>>,
        gravity: DVec3,
        dt: f64,
        skin: f64,
        sink_z: f64,
    ) -> Self {
        let n = particles.len();
        let mut w = World {
            particles,
            law,
            props,
            nlist: NeighbourList::new(skin),
            walls,
            gravity,
            dt,
            time: 0.0,
            steps: 0,
            sink_z,
            exits: Vec::new(),
            removed_energy: 0.0,
            alive: vec![true; n],
            alive_count: n,
            dead_waiting: 0,
            sink_watch: Vec::new(),
            sink_watch_z: f64::NAN,
            bonds: None,
            clumps: None,
            team: None,
            split: 0,
            spill_force: Vec::new(),
            spill_torque: Vec::new(),
            spill_len: 0,
            spill_key: (u64::MAX, 0),
            wall_queues: Default::default(),
            pair_sums: Default::default(),
            contacts_prefix: Vec::new(),
            kernel: PairKernel::best_for::<M>(),
        };
        w.nlist.vector_scan = w.kernel;
        w.rebuild();
        w.compute_forces();
        w
    }

    /// Advances one time step.
    pub fn step(&mut self) {
        self.advance_with::<true>(1, |_| false);
    }

    /// [`Self::step`] compiled without the optional effect stages (bonds, clumps): the
    /// baseline that `freshdem bench` times the zero-age step against, to show that a scene
    /// without aging pays nothing for the aging code. A world that has bonds or clumps takes
    /// the full step instead.
    pub fn step_without_optional_effects(&mut self) {
        self.advance_without_optional_effects(1, |_| false);
    }

    /// Advances up to `n` steps: it stops after the first step after which `stop` is true, and
    /// returns the steps taken. The same bits as that many calls of [`Self::step`]: within the
    /// stretch, a step's second half kick and the next step's first add the same force, so
    /// they are done in one pass over the arrays, added one after the other (a world with
    /// clumps, whose bodies are kicked between, takes them apart). `stop` sees the step's
    /// positions, time and exits ([`StepView`]), before its second half kick.
    pub fn advance(&mut self, n: u64, stop: impl FnMut(&StepView<'_, M>) -> bool) -> u64 {
        self.advance_with::<true>(n, stop)
    }

    /// [`Self::advance`] without the optional effect stages, as
    /// [`Self::step_without_optional_effects`].
    pub fn advance_without_optional_effects(
        &mut self,
        n: u64,
        stop: impl FnMut(&StepView<'_, M>) -> bool,
    ) -> u64 {
        if self.bonds.is_some() || self.clumps.is_some() {
            self.advance_with::<true>(n, stop)
        } else {
            self.advance_with::<false>(n, stop)
        }
    }

    /// The step pipeline, `n` times or until `stop`; with `EFFECTS = false` the bond and
    /// clump stages are not compiled in.
    fn advance_with<const EFFECTS: bool>(
        &mut self,
        n: u64,
        mut stop: impl FnMut(&StepView<'_, M>) -> bool,
    ) -> u64 {
        let h = 0.5 * self.dt;
        let fuse = !(EFFECTS && self.clumps.is_some());
        let mut done = 0;
        let mut kick_pending = false;
        while done < n {
            self.step_to_forces::<EFFECTS>(kick_pending);
            done += 1;
            // the test sees every step, the last one too (it may count them)
            let last = stop(&StepView { world: self }) || done == n;
            kick_pending = fuse && !last;
            if !kick_pending {
                // 5. second half kick
                self.kick(h);
                if EFFECTS {
                    if let Some(c) = self.clumps.as_mut() {
                        c.kick(h, &mut self.particles); // bonds issue
                    }
                }
            }
            if last {
                break;
            }
        }
        done
    }

    /// Stages 1 to 4 of a step, up to its forces; with `kick_pending`, the previous step's
    /// second half kick is added in the first stage's pass.
    fn step_to_forces<const EFFECTS: bool>(&mut self, kick_pending: bool) {
        let dt = self.dt;
        let h = 0.5 * dt;
        // 1. half kick and drift; the drift also tells whether a particle left its skin
        let mut moved = if kick_pending {
            self.kick_drift::<2>(h, dt)
        } else {
            self.kick_drift::<1>(h, dt)
        };
        // the kick tells whether a sphere went farther than skin/2, the smallest allowance;
        // where some are larger, whether one went beyond its own
        if moved && self.nlist.wide_allowances() {
            moved = self.nlist.needs_rebuild(&self.particles.pos);
        }
        if EFFECTS {
            if let Some(c) = self.clumps.as_mut() {
                c.kick_drift(h, dt, &mut self.particles); // bonds issue: rigid bodies
                moved = self.nlist.needs_rebuild(&self.particles.pos);
            }
        }
        // 2. sink: while no particle has moved more than skin/2 since the list build (no
        // rebuild due), only those built within a skin above the sink can be below it
        let t_new = self.time + dt;
        let mut any_dead = false;
        let watch = std::mem::take(&mut self.sink_watch);
        if moved || self.sink_watch_z != self.sink_z {
            for i in 0..self.particles.len() {
                any_dead |= self.sink_if_below::<EFFECTS>(i, t_new);
            }
        } else {
            for &i in &watch {
                any_dead |= self.sink_if_below::<EFFECTS>(i as usize, t_new);
            }
        }
        self.sink_watch = watch;
        if EFFECTS {
            if let Some(c) = self.clumps.as_mut() {
                let members_gone = c.sink(
                    self.sink_z,
                    t_new,
                    self.gravity,
                    &mut self.alive,
                    &mut self.exits,
                    &mut self.removed_energy,
                );
                self.alive_count -= members_gone;
                any_dead |= members_gone > 0;
            }
        }
        if any_dead || self.dead_waiting > 0 {
            self.dead_waiting += 1;
        }
        // 3. neighbours (bonds issue: also when YADE-mode bonds released pairs)
        let released = EFFECTS && self.bonds.as_ref().is_some_and(|b| b.release_pending);
        if released || self.dead_waiting > MAX_DEAD_WAIT || moved {
            self.rebuild_with::<EFFECTS>();
        }
        // 4. forces
        self.compute_forces_with::<EFFECTS>();
        self.time = t_new;
        self.steps += 1;
    }

    /// Discharges particle `i` at `t_new` if it is alive and below the sink (clump members
    /// leave with their clump, in the clump stage); true if it was.
    #[inline]
    fn sink_if_below<const EFFECTS: bool>(&mut self, i: usize, t_new: f64) -> bool {
        if !(self.alive[i] && self.particles.pos[i].z < self.sink_z) {
            return false;
        }
        // bonds issue: clump members leave with their clump
        if EFFECTS && self.clumps.as_ref().is_some_and(|c| c.is_member(i)) {
            return false;
        }
        self.alive[i] = false;
        self.alive_count -= 1;
        let p = &self.particles;
        self.exits.push(Exit {
            id: p.id[i],
            time: t_new,
            mass: p.mass[i],
        });
        self.removed_energy += 0.5 * p.mass[i] * p.vel[i].length_squared()
            + 0.5 * p.omega[i].length_squared() / p.inv_inertia[i]
            - p.mass[i] * self.gravity.dot(p.pos[i]);
        true
    }

    /// First half kick and drift of every sphere (velocity Verlet, as LIGGGHTS
    /// `fix nve/sphere`): v += F/m dt/2, omega += T/I dt/2, x += v dt; `KICKS = 2` adds the
    /// previous step's second half kick first (the same F and T). Returns true when a sphere
    /// has moved more than skin/2 since the last list build.
    fn kick_drift<const KICKS: usize>(&mut self, h: f64, dt: f64) -> bool {
        let p = &mut self.particles;
        let (built, lim2) = self.nlist.build_positions();
        assert_eq!(
            built.len(),
            p.pos.len(),
            "the list is built for every sphere (World::new and every rebuild)"
        );
        let k = KickInput {
            force: &p.force,
            torque: &p.torque,
            inv_mass: &p.inv_mass,
            inv_inertia: &p.inv_inertia,
            vector: self.kernel == PairKernel::Avx512,
            avx2: self.kernel == PairKernel::Avx2,
        };
        match self.team.as_ref() {
            None => kick_drift_range::<KICKS>(
                &k,
                0,
                &mut p.vel,
                &mut p.omega,
                &mut p.pos,
                built,
                h,
                dt,
                lim2,
            ),
            Some(team) => {
                let m = self.split.min(p.pos.len());
                let (va, vb) = p.vel.split_at_mut(m);
                let (wa, wb) = p.omega.split_at_mut(m);
                let (xa, xb) = p.pos.split_at_mut(m);
                let (mut a, mut b) = (false, false);
                let k = &k;
                team.join(
                    || a = kick_drift_range::<KICKS>(k, 0, va, wa, xa, built, h, dt, lim2),
                    || b = kick_drift_range::<KICKS>(k, m, vb, wb, xb, built, h, dt, lim2),
                );
                a || b
            }
        }
    }

    /// Second half kick: v += F/m dt/2, omega += T/I dt/2.
    fn kick(&mut self, h: f64) {
        let p = &mut self.particles;
        let k = KickInput {
            force: &p.force,
            torque: &p.torque,
            inv_mass: &p.inv_mass,
            inv_inertia: &p.inv_inertia,
            vector: self.kernel == PairKernel::Avx512,
            avx2: self.kernel == PairKernel::Avx2,
        };
        match self.team.as_ref() {
            None => kick_range(&k, 0, &mut p.vel, &mut p.omega, h),
            Some(team) => {
                let m = self.split.min(p.pos.len());
                let (va, vb) = p.vel.split_at_mut(m);
                let (wa, wb) = p.omega.split_at_mut(m);
                let k = &k;
                team.join(
                    || kick_range(k, 0, va, wa, h),
                    || kick_range(k, m, vb, wb, h),
                );
            }
        }
    }

    /// Rebuilds neighbour and wall candidate lists, dropping discharged particles.
    pub fn rebuild(&mut self) {
        self.rebuild_with::<true>();
    }

    fn rebuild_with<const EFFECTS: bool>(&mut self) {
        let n_old = self.particles.len();
        self.nlist.allowance_time = self.nlist.allowance_steps * self.dt;
        // bonds issue: pairs inside a clump, and YADE-mode bonded pairs, are left out; the
        // filtered rebuild is only used when they exist
        let excl_bonds = match self.bonds.as_mut() {
            Some(b) if EFFECTS && b.excludes_pairs() => {
                b.prepare_filter(n_old);
                b.release_pending = false;
                true
            }
            _ => false,
        };
        // the force pass's split as the hint: particles move little between rebuilds
        let team = self.team.as_ref().map(|t| (t, self.split));
        let (clumps, bonds) = if EFFECTS {
            (self.clumps.as_ref(), self.bonds.as_ref())
        } else {
            (None, None)
        };
        match (clumps, bonds, excl_bonds) {
            (Some(c), Some(b), true) => self.nlist.rebuild_filtered(
                &mut self.particles,
                &self.alive,
                &BothFilters(&c.filter(), &b.filter()),
                team,
            ),
            (None, Some(b), true) => {
                self.nlist
                    .rebuild_filtered(&mut self.particles, &self.alive, &b.filter(), team)
            }
            (Some(c), _, _) => {
                self.nlist
                    .rebuild_filtered(&mut self.particles, &self.alive, &c.filter(), team)
            }
            _ => self.nlist.rebuild(&mut self.particles, &self.alive, team),
        };
        // new index -> old index of the re-ordered particles
        let order = &self.nlist.order[..];
        // the wall candidate query, and the touching-pair count of the split's cost model and
        // the sink's watch list, are independent: on two threads the worker builds the second
        // half of the wall rows, then the count and the watch list
        let walls = &mut self.walls;
        let p = &self.particles;
        let (refs, allow) = (self.nlist.build_positions().0, self.nlist.allowances());
        let (watch, sink_z) = (&mut self.sink_watch, self.sink_z);
        self.sink_watch_z = sink_z;
        let (pos, radius) = (&p.pos, &p.radius);
        match self.team.as_ref() {
            None => {
                walls.rebuild_on(None, pos, radius, refs, allow, order, n_old, || {});
                watch_sink(pos, allow, sink_z, watch);
            }
            Some(team) => {
                let (nl, prefix) = (&self.nlist, &mut self.contacts_prefix);
                walls.rebuild_on(Some(team), pos, radius, refs, allow, order, n_old, || {
                    touching_prefix(pos, radius, &nl.row, &nl.nbr, prefix);
                    watch_sink(pos, allow, sink_z, watch);
                });
            }
        }
        if EFFECTS {
            if let Some(c) = self.clumps.as_mut() {
                c.remap(&self.nlist.order, n_old);
            }
            if let Some(b) = self.bonds.as_mut() {
                b.remap(&self.nlist.order, n_old);
            }
        }
        self.alive.clear();
        self.alive.resize(self.particles.len(), true);
        self.alive_count = self.particles.len();
        self.dead_waiting = 0;
        if self.team.is_some() {
            // contacts_prefix is up to date (counted beside the wall query above)
            self.split = self.split_from_counts();
        }
    }

    /// Removes the gate walls and rebuilds the wall candidate lists; bonds with
    /// `form = "gate_opening"` are made now (bonds issue).
    pub fn open_gate(&mut self) {
        if self.walls.open_gate() {
            self.rebuild();
            self.compute_forces();
        }
        if self.bonds.is_some() {
            self.form_bonds();
        }
    }

    /// Body forces, then every contact (on one thread, or split between the two threads of
    /// the team, see [`super::force_pass`]), then the bond and clump stages.
    pub fn compute_forces(&mut self) {
        self.compute_forces_with::<true>();
    }

    fn compute_forces_with<const EFFECTS: bool>(&mut self) {
        let law = self.law;
        let p = &mut self.particles;
        let inp = PassInput {
            pos: &p.pos,
            vel: &p.vel,
            omega: &p.omega,
            radius: &p.radius,
            mass: &p.mass,
            material: &p.material,
            gravity: self.gravity,
            dt: self.dt,
            vector: self.kernel == PairKernel::Avx512,
            avx2: self.kernel == PairKernel::Avx2,
            uniform: if self.kernel != PairKernel::Scalar {
                uniform_spheres(&p.radius, &p.mass)
            } else {
                None
            },
        };
        let nl = &mut self.nlist;
        self.walls.begin_pass();
        match self.team.as_ref() {
            None => {
                let (geom, mut pass) = self.walls.pass();
                let mut out = PassOutput {
                    lo: 0,
                    force: &mut p.force,
                    torque: &mut p.torque,
                    spill_force: &mut [],
                    spill_torque: &mut [],
                    spill_used: 0,
                    wall_queue: &mut self.wall_queues[0],
                    pair_sums: &mut self.pair_sums[0],
                };
                let rows = PassRows {
                    row: &nl.row,
                    nbr: &nl.nbr,
                    owner: &nl.owner,
                    hist: &mut nl.hist,
                };
                run_pass::<M, false>(&law, &self.props, &inp, rows, (&geom, &mut pass), &mut out);
            }
            Some(team) => {
                let n = p.pos.len();
                let m = self.split.min(n);
                // the spill buffers reach only as far as the first range's rows do (a boundary
                // layer, not the whole second range); found once per list build and split
                if self.spill_key != (nl.rebuilds, m) {
                    let first_rows = &nl.nbr[..nl.row[m] as usize];
                    let reach = first_rows
                        .iter()
                        .map(|&j| j as usize + 1)
                        .max()
                        .unwrap_or(0);
                    self.spill_len = reach.saturating_sub(m);
                    self.spill_key = (nl.rebuilds, m);
                }
                self.spill_force.resize(self.spill_len, DVec3::ZERO);
                self.spill_torque.resize(self.spill_len, DVec3::ZERO);
                let (fa, fb) = p.force.split_at_mut(m);
                let (ta, tb) = p.torque.split_at_mut(m);
                let (ha, hb) = nl.hist.split_at_mut(nl.row[m] as usize);
                let (geom, mut pass_a, mut pass_b) = self.walls.split_pass(m);
                let props = &self.props;
                let (row, nbr, owner) = (&nl.row[..], &nl.nbr[..], &nl.owner[..]);
                let [queue_a, queue_b] = &mut self.wall_queues;
                let [sums_a, sums_b] = &mut self.pair_sums;
                let mut out_a = PassOutput {
                    lo: 0,
                    force: fa,
                    torque: ta,
                    spill_force: &mut self.spill_force,
                    spill_torque: &mut self.spill_torque,
                    spill_used: 0,
                    wall_queue: queue_a,
                    pair_sums: sums_a,
                };
                let mut out_b = PassOutput {
                    lo: m,
                    force: fb,
                    torque: tb,
                    spill_force: &mut [],
                    spill_torque: &mut [],
                    spill_used: 0,
                    wall_queue: queue_b,
                    pair_sums: sums_b,
                };
                let (inp, geom) = (&inp, &geom);
                team.join(
                    || {
                        let rows = PassRows {
                            row,
                            nbr,
                            owner,
                            hist: ha,
                        };
                        run_pass::<M, true>(&law, props, inp, rows, (geom, &mut pass_a), &mut out_a)
                    },
                    || {
                        let rows = PassRows {
                            row,
                            nbr,
                            owner,
                            hist: hb,
                        };
                        run_pass::<M, false>(
                            &law,
                            props,
                            inp,
                            rows,
                            (geom, &mut pass_b),
                            &mut out_b,
                        )
                    },
                );
                // forces of the first range's rows on the second range's particles, in order
                let used = out_a.spill_used;
                for s in 0..used {
                    p.force[m + s] += std::mem::take(&mut self.spill_force[s]);
                    p.torque[m + s] += std::mem::take(&mut self.spill_torque[s]);
                }
            }
        }
        // bonds issue: bond forces, then clump bodies gather their members' forces
        if EFFECTS {
            if let Some(b) = self.bonds.as_mut() {
                b.forces(p, self.dt, self.time + self.dt);
            }
            if let Some(c) = self.clumps.as_mut() {
                c.gather(p, self.gravity);
            }
        }
    }

    /// Chooses the code of the particle–particle contacts (default: the best for the law on
    /// this CPU). Both give identical bits. Errors if the kernel cannot run this law here.
    pub fn set_kernel(&mut self, choice: KernelChoice) -> Result<PairKernel, String> {
        let k = match choice {
            KernelChoice::Auto => PairKernel::best_for::<M>(),
            KernelChoice::Fixed(k) => k,
        };
        if let Some(why) = k.unavailable_for::<M>() {
            return Err(format!("pair kernel {}: {why}", k.name()));
        }
        self.kernel = k;
        // the list rebuild's distance test goes with the kernel (the same list either way)
        self.nlist.vector_scan = k;
        Ok(k)
    }

    /// The code that evaluates the particle–particle contacts.
    pub fn kernel(&self) -> PairKernel {
        self.kernel
    }

    /// Runs the force pass on `threads` threads (1 or 2). With 2, a worker thread is started
    /// and the particles are split anew at every neighbour-list rebuild; results agree with one
    /// thread to round-off, not bit for bit (see [`super::force_pass`]).
    pub fn set_threads(&mut self, threads: usize) -> std::io::Result<()> {
        match threads {
            1 => self.team = None,
            2 => {
                if self.team.is_none() {
                    self.team = Some(Team::new()?);
                }
                self.split = self.rebalance();
            }
            _ => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("threads = {threads}: the engine runs on 1 or 2 threads"),
                ))
            }
        }
        Ok(())
    }

    /// Splits the particles between the two threads by the cost of their rows (see
    /// [`balanced_split`]); done at every list rebuild.
    fn rebalance(&mut self) -> usize {
        let p = &self.particles;
        touching_prefix(
            &p.pos,
            &p.radius,
            &self.nlist.row,
            &self.nlist.nbr,
            &mut self.contacts_prefix,
        );
        self.split_from_counts()
    }

    /// The split of the cost model from the current list, touching-pair counts and wall
    /// candidates.
    fn split_from_counts(&self) -> usize {
        balanced_split(
            &self.nlist.row,
            &self.contacts_prefix,
            self.walls.candidate_rows(),
        )
    }

    /// Index of the first particle of the second thread's range (two threads only).
    pub fn thread_split(&self) -> Option<usize> {
        self.team.as_ref().map(|_| self.split)
    }

    /// Mean time of an empty fork–join of the two threads (ns, see [`Team::round_trip_ns`]);
    /// `None` on one thread.
    pub fn team_round_trip_ns(&self, rounds: u32) -> Option<f64> {
        self.team.as_ref().map(|t| t.round_trip_ns(rounds))
    }

    /// Threads the force pass runs on.
    pub fn threads(&self) -> usize {
        if self.team.is_some() {
            2
        } else {
            1
        }
    }

    /// Kinetic, potential and elastic energy of the particles still in the scene.
    pub fn energies(&self) -> Energies {
        let p = &self.particles;
        let normal = self.law.parts().0;
        let mut e = Energies::default();
        // bonds issue: clumps count as bodies, bonds store elastic energy
        if let Some(c) = self.clumps.as_ref() {
            (e.kinetic, e.potential) = c.energies(p, self.gravity);
        } else {
            e.kinetic = p.kinetic_energy();
            for i in 0..p.len() {
                e.potential -= p.mass[i] * self.gravity.dot(p.pos[i]);
            }
        }
        if let Some(b) = self.bonds.as_ref() {
            e.elastic += b.energy(p);
        }
        for i in 0..p.len() {
            for k in self.nlist.row[i] as usize..self.nlist.row[i + 1] as usize {
                let j = self.nlist.nbr[k] as usize;
                let rs = p.radius[i] + p.radius[j];
                let dist = (p.pos[i] - p.pos[j]).length();
                if dist < rs {
                    let pp = self
                        .props
                        .pair(p.material[i] as usize, p.material[j] as usize);
                    let r_eff = p.radius[i] * p.radius[j] / rs;
                    e.elastic += normal.elastic_energy(pp, rs - dist, r_eff);
                }
            }
        }
        // wall overlaps as measured in the last force pass
        for c in self.walls.contacts() {
            let i = c.particle as usize;
            let pp = self.props.wall(p.material[i] as usize);
            e.elastic += normal.elastic_energy(pp, c.overlap, p.radius[i]);
        }
        e
    }

    /// Largest overlap as a fraction of the smaller radius, with the ids involved.
    pub fn max_overlap(&self) -> (f64, u64, Option<u64>) {
        let p = &self.particles;
        let mut best = (0.0, 0, None);
        for i in 0..p.len() {
            for k in self.nlist.row[i] as usize..self.nlist.row[i + 1] as usize {
                let j = self.nlist.nbr[k] as usize;
                let rs = p.radius[i] + p.radius[j];
                let delta = rs - (p.pos[i] - p.pos[j]).length();
                let frac = delta / p.radius[i].min(p.radius[j]);
                if frac > best.0 {
                    best = (frac, p.id[i], Some(p.id[j]));
                }
            }
        }
        for c in self.walls.contacts() {
            let i = c.particle as usize;
            let frac = c.overlap / p.radius[i];
            if frac > best.0 {
                best = (frac, p.id[i], None);
            }
        }
        best
    }

    /// Spheres as they are now (for packings, snapshots and output).
    pub fn spheres(&self) -> Vec<Sphere> {
        (0..self.particles.len())
            .filter(|&i| self.alive[i])
            .map(|i| self.particles.sphere(i))
            .collect()
    }

    /// Lowest potential energy the current particles could reach if all sat at the sink (J); the
    /// watchdog measures energy above it.
    pub fn potential_floor(&self) -> f64 {
        let p = &self.particles;
        let g = self.gravity;
        if g == DVec3::ZERO {
            return 0.0;
        }
        let down = g.normalize();
        // the lowest point any particle has now along g, or the sink, whichever is lower
        let lowest = p.pos.iter().map(|x| x.dot(down)).fold(f64::MIN, f64::max);
        let sink = if self.sink_z.is_finite() {
            self.sink_z * down.z
        } else {
            f64::MIN
        };
        let deepest = lowest.max(sink);
        -p.total_mass() * g.length() * deepest
    }

    /// Number of particles not yet discharged.
    pub fn remaining(&self) -> usize {
        debug_assert_eq!(self.alive_count, self.alive.iter().filter(|a| **a).count());
        self.alive_count
    }
}
