//! Clumps in the engine: member spheres stay ordinary particles (so contacts, walls and the
//! neighbour search see them unchanged), but they are moved by their clump's rigid body
//! ([`crate::bodies::RigidBody`]) instead of the sphere update, and their contact forces are
//! summed into the clump's force and torque.
//!
//! - Members have `inv_mass = inv_inertia = 0`, so the sphere kicks leave them alone; the
//!   clump stage then places them rigidly (x = X + q r, v = V + omega × (x - X), omega).
//! - Member `mass` is its share of the clump mass, m_k M / sum m_k (= its sphere mass with
//!   `mass_properties = "sum"`): gravity, totals and exits add up to the clump mass, and a
//!   contact's effective mass uses the share (YADE's convention; LIGGGHTS multisphere would use
//!   the body mass, so its deck sets each member atom's mass to the share).
//! - Gravity acts at the centre of mass: the members' share of it is removed from the torque.
//! - Pairs of members of one clump are not in the neighbour list ([`ClumpFilter`]).
//! - A clump is discharged, all members at once, when its centre of mass passes the sink.
//!
//! [`form_clumps`] turns existing spheres into clumps at run time, [`release_clump`] turns a
//! clump back into free spheres.

use super::neighbour::PairFilter;
use super::particles::Particles;
use super::world::{Exit, World};
use crate::bodies::{ClumpShape, MassMethod, MemberSphere, RigidBody};
use crate::laws::ContactLaw;
use glam::DVec3;
use std::collections::HashMap;

const NONE: u32 = u32::MAX;

/// One member of a clump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Member {
    /// Particle index (changes at neighbour-list rebuilds).
    pub index: u32,
    /// Particle id (stable).
    pub id: u64,
    /// Centre in the body (principal) frame (m).
    pub offset: DVec3,
    /// Share of the clump mass (kg).
    pub mass: f64,
    /// Mass of the sphere alone (kg), restored by [`release_clump`].
    pub sphere_mass: f64,
}

/// A clump: its rigid body and its members.
#[derive(Debug, Clone, PartialEq)]
pub struct Clump {
    pub id: u64,
    pub body: RigidBody,
    pub members: Vec<Member>,
    /// False once discharged (dropped at the next rebuild).
    pub alive: bool,
}

/// Every clump of a world.
#[derive(Debug, Clone, Default)]
pub struct ClumpSet {
    pub clumps: Vec<Clump>,
    /// Clump index of each particle index (NONE for free spheres).
    member_of: Vec<u32>,
    next_id: u64,
}

/// Excludes pairs of members of the same clump (indices before the rebuild).
pub struct ClumpFilter<'a>(&'a [u32]);

impl PairFilter for ClumpFilter<'_> {
    #[inline(always)]
    fn excluded(&self, i: u32, j: u32) -> bool {
        let a = self.0[i as usize];
        a != NONE && a == self.0[j as usize]
    }
}

/// Why clumps could not be formed or released.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClumpError {
    #[error("group {group}: particle id {id} is not in the world (discharged, or never there)")]
    UnknownParticle { group: usize, id: u64 },
    #[error("group {group}: particle id {id} is already a member of clump {clump}")]
    AlreadyMember { group: usize, id: u64, clump: u64 },
    #[error("group {group}: particle id {id} is listed twice")]
    Duplicate { group: usize, id: u64 },
    #[error("group {group} is empty: a clump needs at least one member")]
    Empty { group: usize },
    #[error("group {group}: {source}")]
    Mass {
        group: usize,
        source: crate::bodies::MassError,
    },
    #[error("no clump with id {0}")]
    UnknownClump(u64),
}

impl ClumpSet {
    pub fn len(&self) -> usize {
        self.clumps.len()
    }
    pub fn is_empty(&self) -> bool {
        self.clumps.is_empty()
    }

    /// True if particle `i` is a clump member.
    #[inline]
    pub fn is_member(&self, i: usize) -> bool {
        self.member_of.get(i).is_some_and(|&c| c != NONE)
    }

    /// Clump id of particle index `i`, if it is a member.
    pub fn clump_of(&self, i: usize) -> Option<u64> {
        match self.member_of.get(i) {
            Some(&c) if c != NONE => Some(self.clumps[c as usize].id),
            _ => None,
        }
    }

    /// The neighbour-list filter (valid until the next remap).
    pub fn filter(&self) -> ClumpFilter<'_> {
        ClumpFilter(&self.member_of)
    }

    /// Places the members of clump `c` rigidly (positions, velocities, spins).
    #[inline]
    fn place(c: &Clump, p: &mut Particles) {
        let w = c.body.omega();
        for m in &c.members {
            let i = m.index as usize;
            let r = c.body.q * m.offset;
            p.pos[i] = c.body.pos + r;
            p.vel[i] = c.body.vel + w.cross(r);
            p.omega[i] = w;
        }
    }

    /// Stage 1: half kick and drift of every body, members placed.
    pub fn kick_drift(&mut self, h: f64, dt: f64, p: &mut Particles) {
        for c in &mut self.clumps {
            c.body.kick(h);
            c.body.drift(dt);
            Self::place(c, p);
        }
    }

    /// Stage 5: second half kick, member velocities updated.
    pub fn kick(&mut self, h: f64, p: &mut Particles) {
        for c in &mut self.clumps {
            c.body.kick(h);
            let w = c.body.omega();
            for m in &c.members {
                let i = m.index as usize;
                let r = p.pos[i] - c.body.pos;
                p.vel[i] = c.body.vel + w.cross(r);
                p.omega[i] = w;
            }
        }
    }

    /// Sums member forces and torques into each body; gravity `g` acts at the centre of mass.
    pub fn gather(&mut self, p: &Particles, g: DVec3) {
        for c in &mut self.clumps {
            let x = c.body.pos;
            let mut f = DVec3::ZERO;
            let mut t = DVec3::ZERO;
            for m in &c.members {
                let i = m.index as usize;
                // contact part of the member force (its gravity share is replaced below)
                let fc = p.force[i] - g * p.mass[i];
                f += fc;
                t += p.torque[i] + (p.pos[i] - x).cross(fc);
            }
            c.body.force = f + g * c.body.mass;
            c.body.torque = t;
        }
    }

    /// Stage 2: clumps whose centre of mass is below `sink_z` are discharged (all members).
    /// Returns the number of members discharged.
    pub(crate) fn sink(
        &mut self,
        sink_z: f64,
        time: f64,
        g: DVec3,
        alive: &mut [bool],
        exits: &mut Vec<Exit>,
        removed_energy: &mut f64,
    ) -> usize {
        let mut members_gone = 0;
        for c in &mut self.clumps {
            if c.alive && c.body.pos.z < sink_z {
                c.alive = false;
                members_gone += c.members.len();
                for m in &c.members {
                    alive[m.index as usize] = false;
                    exits.push(Exit {
                        id: m.id,
                        time,
                        mass: m.mass,
                    });
                }
                *removed_energy += c.body.kinetic_energy() - c.body.mass * g.dot(c.body.pos);
            }
        }
        members_gone
    }

    /// Carries the member indices through a rebuild (`order`: new index -> old index) and
    /// drops discharged clumps.
    pub fn remap(&mut self, order: &[u32], n_old: usize) {
        let mut new_of_old = vec![NONE; n_old];
        for (new, &old) in order.iter().enumerate() {
            new_of_old[old as usize] = new as u32;
        }
        self.clumps.retain_mut(|c| {
            if !c.alive {
                return false;
            }
            for m in &mut c.members {
                m.index = new_of_old[m.index as usize];
            }
            // a member that vanished without its clump (not expected) ends the clump
            c.members.iter().all(|m| m.index != NONE)
        });
        self.rebuild_member_of(order.len());
    }

    fn rebuild_member_of(&mut self, n: usize) {
        self.member_of.clear();
        self.member_of.resize(n, NONE);
        for (k, c) in self.clumps.iter().enumerate() {
            for m in &c.members {
                self.member_of[m.index as usize] = k as u32;
            }
        }
    }

    /// (kinetic, potential) energy of the free spheres and the bodies (J), the potential as
    /// -m g·x.
    pub fn energies(&self, p: &Particles, g: DVec3) -> (f64, f64) {
        let (mut ke, mut pe) = (0.0, 0.0);
        for i in 0..p.len() {
            if !self.is_member(i) {
                ke += 0.5 * p.mass[i] * p.vel[i].length_squared()
                    + 0.5 * p.omega[i].length_squared() / p.inv_inertia[i];
                pe -= p.mass[i] * g.dot(p.pos[i]);
            }
        }
        for c in &self.clumps {
            ke += c.body.kinetic_energy();
            pe -= c.body.mass * g.dot(c.body.pos);
        }
        (ke, pe)
    }

    /// Total linear and angular momentum (about the origin) of spheres and bodies.
    pub fn momenta(&self, p: &Particles) -> (DVec3, DVec3) {
        let (mut lin, mut ang) = (DVec3::ZERO, DVec3::ZERO);
        for i in 0..p.len() {
            if !self.is_member(i) {
                lin += p.vel[i] * p.mass[i];
                ang += p.pos[i].cross(p.vel[i]) * p.mass[i] + p.omega[i] / p.inv_inertia[i];
            }
        }
        for c in &self.clumps {
            lin += c.body.vel * c.body.mass;
            ang += c.body.pos.cross(c.body.vel) * c.body.mass + c.body.l;
        }
        (lin, ang)
    }
}

/// Turns groups of existing spheres (by particle id) into clumps, at run time. Returns the new
/// clump ids, in the order of `groups`.
///
/// Each clump takes its members' current positions; its mass properties come from `method`
/// with the members' mean density (sum of sphere masses over sum of sphere volumes). Linear
/// momentum and angular momentum about the centre of mass are those of the spheres, scaled by
/// M / sum m_k when the union is lighter than the spheres (then only approximately conserved;
/// exact with [`MassMethod::Sum`]). The motion relative to the rigid body is lost, so kinetic
/// energy can only drop (rigidification is a perfectly inelastic process). Bonds between
/// members of one clump are removed; the neighbour list is rebuilt without intra-clump pairs.
pub fn form_clumps<M: ContactLaw>(
    world: &mut World<M>,
    groups: &[Vec<u64>],
    method: MassMethod,
) -> Result<Vec<u64>, ClumpError> {
    let p = &world.particles;
    let index: HashMap<u64, usize> = (0..p.len())
        .filter(|&i| world.alive[i])
        .map(|i| (p.id[i], i))
        .collect();
    let set = world.clumps.get_or_insert_with(ClumpSet::default);
    if set.member_of.len() != p.len() {
        set.member_of.resize(p.len(), NONE);
    }
    // check everything before changing anything
    let mut seen: HashMap<u64, usize> = HashMap::new();
    let mut shapes = Vec::with_capacity(groups.len());
    for (g, ids) in groups.iter().enumerate() {
        if ids.is_empty() {
            return Err(ClumpError::Empty { group: g });
        }
        let mut members = Vec::with_capacity(ids.len());
        let (mut msum, mut vsum) = (0.0, 0.0);
        for &id in ids {
            let &i = index
                .get(&id)
                .ok_or(ClumpError::UnknownParticle { group: g, id })?;
            if let Some(c) = set.clump_of(i) {
                return Err(ClumpError::AlreadyMember {
                    group: g,
                    id,
                    clump: c,
                });
            }
            if seen.insert(id, g).is_some() {
                return Err(ClumpError::Duplicate { group: g, id });
            }
            let r = p.radius[i];
            members.push(MemberSphere {
                center: p.pos[i],
                radius: r,
            });
            msum += p.mass[i];
            vsum += 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        }
        let shape = ClumpShape::new(&members, msum / vsum, method)
            .map_err(|source| ClumpError::Mass { group: g, source })?;
        shapes.push((shape, msum));
    }
    let mut out = Vec::with_capacity(groups.len());
    let p = &mut world.particles;
    for (ids, (shape, msum)) in groups.iter().zip(shapes) {
        let x = shape.props.com;
        let scale = shape.mass / msum;
        let (mut lin, mut ang) = (DVec3::ZERO, DVec3::ZERO);
        let mut members = Vec::with_capacity(ids.len());
        for (k, &id) in ids.iter().enumerate() {
            let i = index[&id];
            let m = p.mass[i];
            lin += p.vel[i] * m;
            ang += (p.pos[i] - x).cross(p.vel[i]) * m + p.omega[i] / p.inv_inertia[i];
            members.push(Member {
                index: i as u32,
                id,
                offset: shape.members[k].center,
                mass: m * scale,
                sphere_mass: m,
            });
        }
        for m in &members {
            let i = m.index as usize;
            p.mass[i] = m.mass;
            p.inv_mass[i] = 0.0;
            p.inv_inertia[i] = 0.0;
        }
        let id = set.next_id;
        set.next_id += 1;
        let clump = Clump {
            id,
            body: RigidBody {
                mass: shape.mass,
                inertia: shape.inertia,
                pos: x,
                vel: lin / msum,
                q: shape.rot,
                l: ang * scale,
                force: DVec3::ZERO,
                torque: DVec3::ZERO,
            },
            members,
            alive: true,
        };
        ClumpSet::place(&clump, p);
        let k = set.clumps.len() as u32;
        for m in &clump.members {
            set.member_of[m.index as usize] = k;
        }
        set.clumps.push(clump);
        out.push(id);
    }
    if let Some(b) = world.bonds.as_mut() {
        let set = world.clumps.as_ref().expect("set above");
        b.drop_internal(|i| set.member_of[i]);
    }
    world.rebuild();
    world.compute_forces();
    Ok(out)
}

/// Turns a clump back into free spheres that keep the clump's motion (v = V + omega × r,
/// spin omega) and their own sphere masses. Returns the member ids.
pub fn release_clump<M: ContactLaw>(
    world: &mut World<M>,
    clump_id: u64,
) -> Result<Vec<u64>, ClumpError> {
    let set = world
        .clumps
        .as_mut()
        .ok_or(ClumpError::UnknownClump(clump_id))?;
    let k = set
        .clumps
        .iter()
        .position(|c| c.id == clump_id && c.alive)
        .ok_or(ClumpError::UnknownClump(clump_id))?;
    let c = set.clumps.remove(k);
    let p = &mut world.particles;
    let w = c.body.omega();
    for m in &c.members {
        let i = m.index as usize;
        let r = p.pos[i] - c.body.pos;
        p.vel[i] = c.body.vel + w.cross(r);
        p.omega[i] = w;
        p.mass[i] = m.sphere_mass;
        p.inv_mass[i] = 1.0 / m.sphere_mass;
        p.inv_inertia[i] = 1.0 / (0.4 * m.sphere_mass * p.radius[i] * p.radius[i]);
    }
    let n = p.len();
    set.rebuild_member_of(n);
    if set.clumps.is_empty() {
        // no clumps left: the stage disappears again
        world.clumps = None;
    }
    world.rebuild();
    world.compute_forces();
    Ok(c.members.iter().map(|m| m.id).collect())
}
