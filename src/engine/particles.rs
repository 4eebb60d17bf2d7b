//! Sphere state as a structure of arrays (one `Vec` per quantity), SI units, f64.

use super::split_fill::permute;
use super::team::Team;
use glam::DVec3;

/// All spheres of a simulation. Index order may change at neighbour-list rebuilds (particles are
/// re-ordered by cell for memory locality); `id` is the stable identity.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    pub id: Vec<u64>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub omega: Vec<DVec3>,
    pub force: Vec<DVec3>,
    pub torque: Vec<DVec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    /// 1 / (2/5 m r^2) for a solid sphere (1/(kg m^2)).
    pub inv_inertia: Vec<f64>,
    pub material: Vec<u16>,
}

/// One sphere, for building and for output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    pub id: u64,
    pub pos: DVec3,
    pub vel: DVec3,
    pub omega: DVec3,
    pub radius: f64,
    pub density: f64,
    pub material: u16,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn push(&mut self, s: Sphere) {
        let m = s.density * 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3);
        self.id.push(s.id);
        self.pos.push(s.pos);
        self.vel.push(s.vel);
        self.omega.push(s.omega);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.radius.push(s.radius);
        self.mass.push(m);
        self.inv_mass.push(1.0 / m);
        self.inv_inertia.push(1.0 / (0.4 * m * s.radius * s.radius));
        self.material.push(s.material);
    }

    /// Sphere `i` (density recovered from mass and radius).
    pub fn sphere(&self, i: usize) -> Sphere {
        let r = self.radius[i];
        Sphere {
            id: self.id[i],
            pos: self.pos[i],
            vel: self.vel[i],
            omega: self.omega[i],
            radius: r,
            density: self.mass[i] / (4.0 / 3.0 * std::f64::consts::PI * r * r * r),
            material: self.material[i],
        }
    }

    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Translational plus rotational kinetic energy (J).
    pub fn kinetic_energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.len() {
            e += 0.5 * self.mass[i] * self.vel[i].length_squared()
                + 0.5 * self.omega[i].length_squared() / self.inv_inertia[i];
        }
        e
    }

    /// Keeps the particles `order[k]` in that order (a permutation or a subset); `scratch`
    /// buffers are reused so that a rebuild does not allocate once warmed up. With a team and
    /// a split point, each thread writes the particles of its own range
    /// ([`super::split_fill`]).
    pub fn reorder(
        &mut self,
        order: &[u32],
        scratch: &mut ReorderScratch,
        team: Option<(&Team, usize)>,
    ) {
        let s = scratch;
        permute(&mut self.pos, &mut s.v3, order, team);
        permute(&mut self.vel, &mut s.v3, order, team);
        permute(&mut self.omega, &mut s.v3, order, team);
        permute(&mut self.force, &mut s.v3, order, team);
        permute(&mut self.torque, &mut s.v3, order, team);
        permute(&mut self.radius, &mut s.f, order, team);
        permute(&mut self.mass, &mut s.f, order, team);
        permute(&mut self.inv_mass, &mut s.f, order, team);
        permute(&mut self.inv_inertia, &mut s.f, order, team);
        permute(&mut self.id, &mut s.u64, order, team);
        permute(&mut self.material, &mut s.u16, order, team);
    }
}

/// Reusable buffers for [`Particles::reorder`].
#[derive(Debug, Default)]
pub struct ReorderScratch {
    v3: Vec<DVec3>,
    f: Vec<f64>,
    u64: Vec<u64>,
    u16: Vec<u16>,
}
