//! Bonds and clumps in the peer decks (bonds issue).
//!
//! # Bonds → YADE 2023.02a (`CohFrictMat`, `Law2_ScGeom6D_CohFrictPhys_CohesionMoment`)
//! `Ip2_CohFrictMat_CohFrictMat_CohFrictPhys` builds, for two spheres of radii r1, r2 and
//! materials (E_k, nu_k) (YADE 2023.02a `pkg/dem/CohesiveFrictionalContactLaw.cpp`):
//! ```text
//!   kn = 2 E1 r1 E2 r2 / (E1 r1 + E2 r2)            (= E r for equal spheres, N/m)
//!   ks = 2 E1 r1 nu1 E2 r2 nu2 / (E1 r1 nu1 + E2 r2 nu2)   (= nu kn: "poisson" is ks/kn)
//!   kr = alphaKr ks r1 r2,   ktw = alphaKtw ks r1 r2        (N m/rad)
//!   a_n = normalCohesion min(r1, r2)^2,  a_s = shearCohesion min(r1, r2)^2      (N)
//! ```
//! so a bond of constants (K_n, K_s, K_r, K_tw, a_n, a_s) between equal spheres of radius r
//! maps to E = K_n / r, nu = K_s / K_n, alphaKr = K_r / (K_s r^2), alphaKtw = K_tw / (K_s r^2),
//! normalCohesion = a_n / r^2, shearCohesion = a_s / r^2 ([`yade_cohfrict`]). With lambda = 1,
//! a_n = sigma_c pi r^2: normalCohesion = pi sigma_c and shearCohesion = pi tau_c (YADE
//! multiplies by min(r)^2, not by the bond area). Which K's: in the YADE-compatible mode the
//! bond's own constants (K_n = k_n + kn_b A, `laws::parallel_bond::YadeBond`); for the
//! Potyondy–Cundall bond in single loading modes from contact (no overlap, so the contact law
//! gives nothing), K_n = kn_b A, K_s = ks_b A, K_r = kn_b I, K_tw = ks_b J.
//! `etaRoll = etaTwist = -1` (no rolling plasticity), `useIncrementalForm = True` (the
//! moments are incremented and rotated with the contact plane, as P&C do), `fragile = True`.

use super::scene::PeerScene;
use crate::bodies::MassMethod;
use crate::engine::bonds::{candidate_pairs, strength_factors};
use crate::io::packing::PackedParticle;
use crate::laws::parallel_bond::{BondParams, YadeBond};
use crate::scene::{BondModeSpec, Effect, Setup};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A YADE `CohFrictMat` that reproduces given bond constants between equal spheres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YadeCohFrict {
    /// Pa
    pub young: f64,
    /// ks/kn
    pub poisson: f64,
    /// N/m^2 (multiplied by min(r)^2 in YADE)
    pub normal_cohesion: f64,
    pub shear_cohesion: f64,
    pub alpha_kr: f64,
    pub alpha_ktw: f64,
}

/// Material for the constants K_n, K_s (N/m), K_r, K_tw (N m/rad), a_n, a_s (N) between two
/// spheres of radius `r` (m); see the module doc.
pub fn yade_cohfrict(
    k_n: f64,
    k_s: f64,
    k_r: f64,
    k_tw: f64,
    a_n: f64,
    a_s: f64,
    r: f64,
) -> YadeCohFrict {
    YadeCohFrict {
        young: k_n / r,
        poisson: k_s / k_n,
        normal_cohesion: a_n / (r * r),
        shear_cohesion: a_s / (r * r),
        alpha_kr: if k_s > 0.0 { k_r / (k_s * r * r) } else { 0.0 },
        alpha_ktw: if k_s > 0.0 { k_tw / (k_s * r * r) } else { 0.0 },
    }
}

/// One bond for a peer, between two packing ids, with YADE's constants (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeerBond {
    pub a: u64,
    pub b: u64,
    /// N/m
    pub k_n: f64,
    pub k_s: f64,
    /// N m/rad
    pub k_r: f64,
    pub k_tw: f64,
    /// N
    pub a_n: f64,
    pub a_s: f64,
}

/// Bonds of a peer scene: the list made natively from the packing at the gate opening, so
/// that every engine gets the very same bonds and strengths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeerBonds {
    pub mode: BondModeSpec,
    pub list: Vec<PeerBond>,
    /// Linear contact stiffnesses of the ordinary contacts (N/m).
    pub kn: f64,
    pub kt: f64,
}

/// A clump template for peers that insert clumps themselves (LIGGGHTS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeerClumpTemplate {
    pub name: String,
    /// Number fraction of the inserted bodies.
    pub fraction: f64,
    /// Members in the principal frame, centre of mass at the origin: (centre m, radius m).
    pub members: Vec<(DVec3, f64)>,
    /// kg
    pub mass: f64,
    /// m^3 (of the union, or the sum with mass_properties = "sum")
    pub volume: f64,
    /// Principal moments (kg m^2): the inertia tensor is diagonal in the member frame.
    pub inertia: DVec3,
}

/// Clumps of a peer scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeerClumps {
    /// Member ids of each clump of the packing (packing case).
    pub groups: Vec<Vec<u64>>,
    /// YADE `discretization` of each group: 0 sums the members (mass_properties = "sum"),
    /// otherwise the grid that matches the native voxel size (cell = L_min / discretization,
    /// L_min the shortest side of the group's bounding box).
    pub discretization: Vec<u32>,
    /// Templates (fill case).
    pub templates: Vec<PeerClumpTemplate>,
}

/// The peer constants of one engine bond between the ids `a`, `b` (module doc): the
/// YADE-compatible bond's own constants, or the Potyondy–Cundall bond's in single loading modes.
pub fn peer_bond(
    mode: BondModeSpec,
    a: u64,
    b: u64,
    params: &BondParams,
    y: &YadeBond,
) -> PeerBond {
    let (k_n, k_s, k_r, k_tw, a_n, a_s) = match mode {
        BondModeSpec::YadeCompatible => (y.k_n, y.k_s, y.k_r, y.k_tw, y.a_n, y.a_s),
        BondModeSpec::PotyondyCundall => {
            let (kn, ks, kr, kt) = params.stiffnesses();
            (
                kn,
                ks,
                kr,
                kt,
                params.sigma_c * params.area,
                params.tau_c * params.area,
            )
        }
    };
    PeerBond {
        a,
        b,
        k_n,
        k_s,
        k_r,
        k_tw,
        a_n,
        a_s,
    }
}

/// Bonds made natively on a packing, as the native run makes them at the gate opening.
pub fn packing_bonds(setup: &Setup, packing: &[PackedParticle]) -> Option<PeerBonds> {
    let b = setup.bonds.as_ref()?;
    let spheres = crate::run::native::spheres_from_packing(setup, packing);
    let mut p = crate::engine::Particles::default();
    for s in &spheres {
        p.push(*s);
    }
    let keep = vec![true; p.len()];
    let pairs = candidate_pairs(&p, &keep, b.spec.gap_tolerance, |_, _| false);
    let factors = match &b.spec.scatter {
        Some(s) => strength_factors(s, pairs.len()),
        None => Vec::new(),
    };
    let sp = &b.spec;
    let mut list = Vec::with_capacity(pairs.len());
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let f = factors.get(k).copied().unwrap_or(1.0);
        let params = BondParams::new(
            sp.lambda,
            p.radius[i],
            p.radius[j],
            sp.kn,
            sp.ks,
            sp.sigma_c * f,
            sp.tau_c * f,
        );
        let pp = setup
            .props
            .pair(p.material[i] as usize, p.material[j] as usize);
        let y = YadeBond::from_params(&params, pp.kn, pp.kt, pp.mu);
        list.push(peer_bond(sp.mode, p.id[i], p.id[j], &params, &y));
    }
    let pp = setup
        .props
        .pair(setup.particle_material, setup.particle_material);
    Some(PeerBonds {
        mode: sp.mode,
        list,
        kn: pp.kn,
        kt: pp.kt,
    })
}

/// Adds the scene's bonds and clumps to a peer scene: the bonds made from the packing, the
/// clump groups of the packing and the templates.
pub fn add_bodies(
    setup: &Setup,
    packing: Option<&[PackedParticle]>,
    groups: &[Vec<u64>],
    mut ps: PeerScene,
) -> crate::Result<PeerScene> {
    if setup.has(Effect::Bonds) {
        let Some(pk) = packing else {
            return Err(crate::Error::Peer(format!(
                "{}: bonded scenes go to the peers from a packing (--packing): the bonds are made natively from it so that every engine gets the same bonds and strengths",
                setup.loaded.path.display()
            )));
        };
        ps.bonds = packing_bonds(setup, pk);
    }
    if let Some(c) = &setup.clumps {
        let by_id: HashMap<u64, &PackedParticle> =
            packing.unwrap_or(&[]).iter().map(|q| (q.id, q)).collect();
        let mut disc = Vec::with_capacity(groups.len());
        for (g, ids) in groups.iter().enumerate() {
            let mut lo = DVec3::splat(f64::MAX);
            let mut hi = DVec3::splat(f64::MIN);
            let mut rmin = f64::MAX;
            for id in ids {
                let q = by_id.get(id).ok_or_else(|| {
                    crate::Error::Peer(format!(
                        "clump group {g}: particle id {id} is not in the packing"
                    ))
                })?;
                lo = lo.min(q.pos - DVec3::splat(q.radius));
                hi = hi.max(q.pos + DVec3::splat(q.radius));
                rmin = rmin.min(q.radius);
            }
            let h = match c.method {
                MassMethod::Sum => 0.0,
                MassMethod::Voxel { resolution } => 2.0 * rmin / resolution as f64,
                MassMethod::MonteCarlo { .. } => 2.0 * rmin / 40.0,
            };
            disc.push(if h > 0.0 {
                ((hi - lo).min_element() / h).round().max(1.0) as u32
            } else {
                0
            });
        }
        let templates = c
            .templates
            .iter()
            .map(|t| PeerClumpTemplate {
                name: t.name.clone(),
                fraction: t.fraction,
                members: t
                    .shape
                    .members
                    .iter()
                    .map(|m| (m.center, m.radius))
                    .collect(),
                mass: t.shape.mass,
                volume: t.shape.props.volume,
                inertia: t.shape.inertia,
            })
            .collect();
        ps.clumps = Some(PeerClumps {
            groups: groups.to_vec(),
            discretization: disc,
            templates,
        });
    }
    Ok(ps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::parallel_bond::BondParams;

    #[test]
    fn cohesion_is_pi_sigma_for_lambda_one() {
        // lambda = 1: a_n = sigma_c pi r^2 -> normalCohesion = a_n / r^2 = pi sigma_c
        let p = BondParams::new(1.0, 0.0025, 0.0025, 1e9, 5e8, 1e5, 2e5);
        let (kn, ks, kr, ktw) = p.stiffnesses();
        let y = yade_cohfrict(
            kn,
            ks,
            kr,
            ktw,
            p.sigma_c * p.area,
            p.tau_c * p.area,
            0.0025,
        );
        let pi = std::f64::consts::PI;
        assert!((y.normal_cohesion - pi * 1e5).abs() < 1e-9 * y.normal_cohesion);
        assert!((y.shear_cohesion - pi * 2e5).abs() < 1e-9 * y.shear_cohesion);
        // YADE's kr = alphaKr ks r^2 gives back kn_b I
        assert!((y.alpha_kr * ks * 0.0025 * 0.0025 - kr).abs() < 1e-12 * kr);
        // kn = E r
        assert!((y.young * 0.0025 - kn).abs() < 1e-9 * kn);
    }
}
