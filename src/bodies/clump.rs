//! A clump: a rigid body made of member spheres (Favier et al. 1999, Eng. Comput. 16:467, the
//! multi-sphere method). Its mass, centre of mass and principal inertia come from
//! [`super::mass_properties()`]; its motion is velocity Verlet for the centre of mass and the
//! splitting of [`super::rotation`] for the orientation:
//! ```text
//!   V <- V + F/M dt/2,   L <- L + T dt/2              (half kick, world frame)
//!   X <- X + V dt,       q <- free_rotation(q, L, I, dt)   (drift)
//!   ... forces on the members summed:  F = sum f_m,  T = sum [t_m + (x_m - X) × f_m]
//!   V <- V + F/M dt/2,   L <- L + T dt/2              (second half kick)
//! ```
//! Members follow rigidly: x_m = X + q r_m, v_m = V + omega × (x_m - X), omega_m = omega,
//! r_m the member offset in the principal (body) frame. Units SI (m, kg, kg m^2, N, N m).

use super::mass_properties::{
    mass_properties, MassError, MassMethod, MassProperties, MemberSphere,
};
use super::rotation::{angular_velocity, free_rotation, rotational_energy};
use glam::{DMat3, DQuat, DVec3};

/// The shape of a clump in its principal frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ClumpShape {
    /// Member centres in the principal frame (m) and radii (m).
    pub members: Vec<MemberSphere>,
    pub mass: f64,
    /// Principal moments (kg m^2).
    pub inertia: DVec3,
    /// Mass properties as computed, in the input frame.
    pub props: MassProperties,
    /// Orientation of the principal frame in the input frame (input = rot * body).
    pub rot: DQuat,
}

impl ClumpShape {
    /// Shape from member spheres given in any frame.
    pub fn new(
        members: &[MemberSphere],
        density: f64,
        method: MassMethod,
    ) -> Result<Self, MassError> {
        let props = mass_properties(members, density, method)?;
        let rot = DQuat::from_mat3(&props.axes).normalize();
        let inv = rot.inverse();
        let body: Vec<MemberSphere> = members
            .iter()
            .map(|m| MemberSphere {
                center: inv * (m.center - props.com),
                radius: m.radius,
            })
            .collect();
        Ok(ClumpShape {
            members: body,
            mass: props.mass,
            inertia: props.principal,
            props,
            rot,
        })
    }

    /// Radius of the smallest sphere about the centre of mass containing every member (m).
    pub fn bounding_radius(&self) -> f64 {
        self.members
            .iter()
            .map(|m| m.center.length() + m.radius)
            .fold(0.0, f64::max)
    }

    /// Smallest effective mass a normal contact on the surface can see (kg): the impulse
    /// response of a rigid body at a point r from its centre of mass along the normal n is
    /// 1/m_c = 1/M + (r × n)^T I^-1 (r × n) (Brach 1991, "Mechanical Impact Dynamics",
    /// eq. 4.6); maximised over 256 normals per member (Fibonacci lattice), r = c_m + r_m n.
    pub fn contact_mass(&self) -> f64 {
        let n_dir = 256;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let mut worst = 1.0 / self.mass;
        for m in &self.members {
            for k in 0..n_dir {
                let z = 1.0 - 2.0 * (k as f64 + 0.5) / n_dir as f64;
                let rho = (1.0 - z * z).sqrt();
                let phi = golden * k as f64;
                let n = DVec3::new(rho * phi.cos(), rho * phi.sin(), z);
                let a = (m.center + n * m.radius).cross(n);
                let inv = 1.0 / self.mass + (a * a / self.inertia).element_sum();
                worst = worst.max(inv);
            }
        }
        1.0 / worst
    }
}

/// State of a rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    pub mass: f64,
    /// Principal moments (kg m^2).
    pub inertia: DVec3,
    /// Centre of mass (m).
    pub pos: DVec3,
    pub vel: DVec3,
    /// Body (principal) to world.
    pub q: DQuat,
    /// Angular momentum about the centre of mass, world frame (N m s).
    pub l: DVec3,
    /// Force and torque of the current step (N, N m).
    pub force: DVec3,
    pub torque: DVec3,
}

impl RigidBody {
    #[inline]
    pub fn kick(&mut self, h: f64) {
        self.vel += self.force * (h / self.mass);
        self.l += self.torque * h;
    }
    #[inline]
    pub fn drift(&mut self, dt: f64) {
        self.pos += self.vel * dt;
        self.q = free_rotation(self.q, self.l, self.inertia, dt);
    }
    #[inline]
    pub fn omega(&self) -> DVec3 {
        angular_velocity(self.q, self.l, self.inertia)
    }
    /// Translational plus rotational kinetic energy (J).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.vel.length_squared()
            + rotational_energy(self.q, self.l, self.inertia)
    }
    /// World inertia tensor R diag(I) R^T (kg m^2).
    pub fn world_inertia(&self) -> DMat3 {
        let r = DMat3::from_quat(self.q);
        r * DMat3::from_diagonal(self.inertia) * r.transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_is_centred_and_principal() {
        // an L of three unit spheres: body-frame offsets have zero mass-weighted mean and the
        // inertia in the body frame is diagonal
        let m = [
            MemberSphere {
                center: DVec3::new(0.0, 0.0, 0.0),
                radius: 1.0,
            },
            MemberSphere {
                center: DVec3::new(2.0, 0.0, 0.0),
                radius: 1.0,
            },
            MemberSphere {
                center: DVec3::new(0.0, 2.0, 0.0),
                radius: 1.0,
            },
        ];
        let s = ClumpShape::new(&m, 1.0, MassMethod::Sum).unwrap();
        let mean: DVec3 = s.members.iter().map(|m| m.center).sum::<DVec3>() / 3.0;
        assert!(mean.length() < 1e-12);
        let again = ClumpShape::new(&s.members, 1.0, MassMethod::Sum).unwrap();
        let i = again.props.inertia;
        for r in 0..3 {
            for c in 0..3 {
                if r != c {
                    assert!(i.col(c)[r].abs() < 1e-12 * s.inertia.max_element());
                }
            }
        }
        assert!((again.inertia - s.inertia).length() < 1e-12 * s.inertia.length());
        // a single sphere: every normal passes through the centre, m_c = M
        let one = ClumpShape::new(&m[..1], 1.0, MassMethod::Sum).unwrap();
        assert!((one.contact_mass() - one.mass).abs() < 1e-12 * one.mass);
        // two touching unit spheres, side contact on a member: r x n = c x n, |c| = 1,
        // I_perp = 2.8 m: 1/m_c = 1/(2m) + 1/(2.8 m) -> m_c = 1.1667 m (max over normals)
        let two = ClumpShape::new(&[m[0], m[1]], 1.0, MassMethod::Sum).unwrap();
        let msph = 4.0 / 3.0 * std::f64::consts::PI;
        assert!((two.contact_mass() - msph / (0.5 + 1.0 / 2.8)).abs() < 2e-3 * msph);
        // world positions are recovered: x = com + rot * body
        for (a, b) in m.iter().zip(&s.members) {
            assert!((s.props.com + s.rot * b.center - a.center).length() < 1e-12);
        }
    }
}
