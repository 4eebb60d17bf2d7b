//! Contact force laws, composed from independent parts as in LIGGGHTS
//! (`pair_style granular model hertz tangential history rolling_friction epsd2`):
//! a normal part, a tangential part and a rolling part. Each part is a type; the composition
//! [`ContactModel`] is monomorphised once per run, so a part that a scene does not call for is a
//! zero-sized type whose code is not in the step loop at all.
//!
//! Sign convention used by every part: for a pair (i, j), `n` is the unit vector from j to i
//! (from the wall contact point to the sphere centre for walls), the overlap `delta > 0` when the
//! bodies interpenetrate, `vn = (v_i - v_j)·n` is negative while they approach, and a positive
//! normal force pushes i away from j (repulsion positive). Forces in N, torques in N·m.

pub mod hertz_mindlin;
pub mod linear;
pub mod parallel_bond; // bonds issue: Potyondy & Cundall parallel bond
pub mod restitution;
pub mod rolling;
pub mod tangential;
pub mod timestep;

use glam::DVec3;

pub use hertz_mindlin::HertzMindlin;
pub use linear::LinearSpringDashpot;
pub use rolling::{ConstantTorque, Epsd2, NoRolling, RollingLaw};
pub use tangential::{IncrementalHistory, NoFriction, TangentialLaw, TotalHistory};

/// Material-pair constants, precomputed once per run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairProps {
    /// Effective Young's modulus E* = 1/((1-nu_i^2)/E_i + (1-nu_j^2)/E_j) (Pa).
    pub e_star: f64,
    /// Effective shear modulus G* = 1/(2(2-nu_i)(1+nu_i)/E_i + 2(2-nu_j)(1+nu_j)/E_j) (Pa).
    pub g_star: f64,
    /// beta = ln e / sqrt(ln^2 e + pi^2) (negative; 0 for e = 1).
    pub beta: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
    /// Rolling friction coefficient.
    pub mu_roll: f64,
    /// Linear law stiffnesses (N/m); unused by Hertz.
    pub kn: f64,
    pub kt: f64,
    /// sqrt(S_t/S_n) = sqrt(4 G*/E*) of the Hertz law (precomputed, see [`PairProps::new`]).
    pub st_over_sn_sqrt: f64,
}

impl PairProps {
    /// Pair constants with the derived ones filled in.
    pub fn new(
        e_star: f64,
        g_star: f64,
        beta: f64,
        mu: f64,
        mu_roll: f64,
        kn: f64,
        kt: f64,
    ) -> Self {
        PairProps {
            e_star,
            g_star,
            beta,
            mu,
            mu_roll,
            kn,
            kt,
            st_over_sn_sqrt: (4.0 * g_star / e_star).sqrt(),
        }
    }
}

/// Damping ratio constant of a restitution coefficient:
/// beta = ln e / sqrt(ln^2 e + pi^2) (LIGGGHTS `MODEL_PARAMS::createBetaEff`; Tsuji et al. 1992).
pub fn beta_from_restitution(e: f64) -> f64 {
    if e >= 1.0 {
        0.0
    } else {
        let l = e.ln();
        l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
    }
}

/// Table of pair constants for `n` particle materials plus the walls (index `n`).
#[derive(Debug, Clone)]
pub struct PropTable {
    n: usize,
    props: Vec<PairProps>,
}

impl PropTable {
    pub fn new(n_materials: usize, props: Vec<PairProps>) -> Self {
        assert_eq!(props.len(), (n_materials + 1) * (n_materials + 1));
        PropTable {
            n: n_materials,
            props,
        }
    }
    #[inline(always)]
    pub fn pair(&self, a: usize, b: usize) -> &PairProps {
        &self.props[a * (self.n + 1) + b]
    }
    #[inline(always)]
    pub fn wall(&self, a: usize) -> &PairProps {
        self.pair(a, self.n)
    }
    /// The table in row-major order, (n + 1) x (n + 1) (for the vector kernel's gathers).
    pub fn as_slice(&self) -> &[PairProps] {
        &self.props
    }
    pub fn n_materials(&self) -> usize {
        self.n
    }
}

/// What the normal part hands to the tangential and rolling parts.
#[derive(Debug, Clone, Copy)]
pub struct NormalResult {
    /// Normal force magnitude along n, after the attraction clamp (N).
    pub fn_total: f64,
    /// Elastic part only, kn·delta (N) (the constant-torque rolling model uses it).
    pub fn_elastic: f64,
    /// Tangential stiffness (N/m) and damping (kg/s).
    pub kt: f64,
    pub gamma_t: f64,
}

/// The normal part of a contact law.
pub trait NormalLaw: Copy + Send + Sync {
    /// `delta` overlap (m), `r_eff` effective radius (m), `m_eff` effective mass (kg),
    /// `vn` normal relative velocity (m/s, negative approaching).
    fn normal(&self, p: &PairProps, delta: f64, r_eff: f64, m_eff: f64, vn: f64) -> NormalResult;
    /// Elastic energy stored at overlap `delta` (J), for the energy watchdog.
    fn elastic_energy(&self, p: &PairProps, delta: f64, r_eff: f64) -> f64;
    /// `Some(keep_attractive)` for the Hertz part, which the vector pair kernel implements
    /// ([`crate::engine::avx512_pairs`]); `None` for parts it does not.
    const HERTZ_KEEP_ATTRACTIVE: Option<bool> = None;
}

/// Geometry and kinematics of one contact, shared by all parts.
#[derive(Debug, Clone, Copy)]
pub struct ContactKinematics {
    /// Unit normal from j to i.
    pub n: DVec3,
    pub delta: f64,
    pub r_eff: f64,
    pub m_eff: f64,
    /// Relative velocity of the centres v_i - v_j.
    pub v_rel: DVec3,
    /// Lever arms from the centres to the contact point: c_i = r_i - delta/2 (LIGGGHTS).
    pub c_i: f64,
    pub c_j: f64,
    pub omega_i: DVec3,
    pub omega_j: DVec3,
}

/// Force and torques of one contact.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactResult {
    /// Force on i (j gets the opposite).
    pub force_i: DVec3,
    pub torque_i: DVec3,
    pub torque_j: DVec3,
}

/// History carried by one contact: the tangential and the rolling parts' own state.
/// `repr(C)`: with no rolling state it is the tangential state alone, at offset 0, which the
/// vector pair kernel reads as three `f64`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct History<T: Copy + Default, R: Copy + Default> {
    pub tangential: T,
    pub rolling: R,
}

/// Per-contact history type of a model.
pub type HistOf<M> = History<
    <<M as ContactLaw>::T as TangentialLaw>::Hist,
    <<M as ContactLaw>::R as RollingLaw>::Hist,
>;

/// A full contact law. Implemented by [`ContactModel`] only; the trait lets the engine be
/// generic over the composition.
pub trait ContactLaw: Copy + Send + Sync + 'static {
    type N: NormalLaw;
    type T: TangentialLaw;
    type R: RollingLaw;
    fn parts(&self) -> (&Self::N, &Self::T, &Self::R);

    /// `Some(keep_attractive)` when the vector pair kernel implements this composition: the
    /// Hertz normal part, the total-history tangential part and no rolling part.
    const VECTOR_HERTZ: Option<bool> = None;

    /// Evaluates one contact and updates its history.
    #[inline(always)]
    fn contact(
        &self,
        p: &PairProps,
        k: &ContactKinematics,
        hist: &mut HistOf<Self>,
        dt: f64,
    ) -> ContactResult {
        let (normal, tangential, rolling) = self.parts();
        let vn = k.v_rel.dot(k.n);
        let nr = normal.normal(p, k.delta, k.r_eff, k.m_eff, vn);
        let mut force = k.n * nr.fn_total;
        let mut torque_i = DVec3::ZERO;
        let mut torque_j = DVec3::ZERO;
        if <Self::T as TangentialLaw>::ACTIVE {
            // relative velocity of the contact point, tangential part
            let vt = k.v_rel - k.n * vn;
            let w = k.omega_i * k.c_i + k.omega_j * k.c_j;
            let vtr = vt - w.cross(k.n);
            let ft = tangential.tangential(&mut hist.tangential, vtr, k.n, &nr, p.mu, dt);
            force += ft;
            let nxf = k.n.cross(ft);
            torque_i = -nxf * k.c_i;
            torque_j = -nxf * k.c_j;
        }
        if <Self::R as RollingLaw>::ACTIVE {
            let mr = rolling.rolling(
                &mut hist.rolling,
                k.omega_i - k.omega_j,
                k.n,
                &nr,
                p.mu_roll,
                k.r_eff,
                dt,
            );
            torque_i -= mr;
            torque_j += mr;
        }
        ContactResult {
            force_i: force,
            torque_i,
            torque_j,
        }
    }
}

/// Composition of a normal, a tangential and a rolling part.
#[derive(Debug, Clone, Copy)]
pub struct ContactModel<N: NormalLaw, T: TangentialLaw, R: RollingLaw> {
    pub normal: N,
    pub tangential: T,
    pub rolling: R,
}

impl<N: NormalLaw + 'static, T: TangentialLaw + 'static, R: RollingLaw + 'static> ContactLaw
    for ContactModel<N, T, R>
{
    type N = N;
    type T = T;
    type R = R;
    const VECTOR_HERTZ: Option<bool> = if T::TOTAL_HISTORY && !R::ACTIVE {
        N::HERTZ_KEEP_ATTRACTIVE
    } else {
        None
    };
    #[inline(always)]
    fn parts(&self) -> (&N, &T, &R) {
        (&self.normal, &self.tangential, &self.rolling)
    }
}
