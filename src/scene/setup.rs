//! From a checked scene to everything a run needs: geometry, material-pair table, time step and
//! its bound, fill plan. Checks that need these (STL parse, fill capacity, dt bound) are here,
//! before any output is written.

use super::error::SceneError;
use super::load::{LoadedScene, SceneErrors};
use super::schema::*;
use crate::engine::walls::Plane;
use crate::geometry::{read_stl, TriMesh, VFunnel};
use crate::laws::hertz_mindlin::effective_moduli;
use crate::laws::restitution::beta_for_restitution;
use crate::laws::timestep::{
    critical_step_linear, hertz_critical_step, rayleigh_step, COORDINATION_FACTOR,
};
use crate::laws::{PairProps, PropTable};
use glam::DVec3;

/// Where particles are inserted.
#[derive(Debug, Clone)]
pub enum FillRegion {
    Funnel(VFunnel),
    Box { lo: DVec3, hi: DVec3 },
}

/// A scene resolved for running.
#[derive(Debug, Clone)]
pub struct Setup {
    pub loaded: LoadedScene,
    pub scene: Scene,
    pub hash: String,
    /// Index of the particles' material.
    pub particle_material: usize,
    /// Size classes: (radius m, number fraction).
    pub size_classes: Vec<(f64, f64)>,
    pub r_min: f64,
    pub r_max: f64,
    pub count: usize,
    pub fill: FillRegion,
    pub props: PropTable,
    pub rayleigh: f64,
    pub dt: f64,
    pub dt_bound: f64,
    pub meshes: Vec<TriMesh>,
    pub mesh_is_gate: Vec<bool>,
    pub planes: Vec<Plane>,
    pub sink_z: f64,
    pub gravity: DVec3,
    pub skin: f64,
    // bonds issue: resolved [bonds] / [clumps]; insertion-site radius (>= r_max with clumps)
    pub bonds: Option<super::bonds_setup::BondsSetup>,
    pub clumps: Option<super::bonds_setup::ClumpsSetup>,
    /// Radius reserved per insertion site: r_max, or the largest clump bounding radius (m).
    pub r_site: f64,
}

impl Setup {
    pub fn has(&self, e: Effect) -> bool {
        self.scene.effects.contains(&e)
    }

    pub fn seed(&self) -> u64 {
        self.scene.particles.seed
    }

    /// Resolves a checked scene.
    pub fn new(loaded: &LoadedScene) -> Result<Setup, SceneErrors> {
        let sc = &loaded.scene;
        let mut errs: Vec<SceneError> = Vec::new();
        let particle_material = sc
            .particles
            .material
            .as_ref()
            .and_then(|n| sc.materials.iter().position(|m| &m.name == n))
            .unwrap_or(0);
        let mat = &sc.materials[particle_material];

        // sizes: number fractions from mass fractions, n_i ∝ w_i / r_i^3 (equal density)
        let classes: Vec<(f64, f64)> = match (&sc.particles.radius, &sc.particles.size_distribution)
        {
            (Some(r), _) => vec![(*r, 1.0)],
            (None, Some(d)) => {
                let raw: Vec<f64> = d
                    .iter()
                    .map(|c| c.mass_fraction / c.radius.powi(3))
                    .collect();
                let s: f64 = raw.iter().sum();
                d.iter().zip(raw).map(|(c, w)| (c.radius, w / s)).collect()
            }
            _ => unreachable!("checked in load"),
        };
        let r_min = classes.iter().map(|c| c.0).fold(f64::MAX, f64::min);
        let r_max = classes.iter().map(|c| c.0).fold(0.0, f64::max);
        let mean_volume: f64 = classes
            .iter()
            .map(|(r, f)| f * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
            .sum();
        // bonds issue: clump templates and bond constants; members widen the radius range
        let m_min0 = mat.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
        let (bonds, clumps) =
            super::bonds_setup::resolve(loaded, mat.density, r_min, m_min0, &mut errs);
        let (r_min, r_max, r_site, mean_volume) = match &clumps {
            Some(c) if !c.templates.is_empty() => {
                let f: f64 = c.templates.iter().map(|t| t.fraction).sum();
                let v: f64 = c
                    .templates
                    .iter()
                    .map(|t| t.fraction * t.shape.props.volume)
                    .sum();
                let r_max = r_max.max(c.max_member_radius());
                (
                    r_min.min(c.min_member_radius()),
                    r_max,
                    r_max.max(c.max_bounding_radius()),
                    (1.0 - f) * mean_volume + v,
                )
            }
            _ => (r_min, r_max, r_max, mean_volume),
        };

        // geometry
        let mut meshes = Vec::new();
        let mut mesh_is_gate = Vec::new();
        let mut fill = None;
        let mut gate_z = 0.0;
        let mut top_z: Option<f64> = None;
        if let Some(v) = &sc.geometry.vfunnel {
            let f = VFunnel {
                top_width: v.top_width,
                thickness: v.thickness,
                wedge_height: v.wedge_height,
                outlet_width: v.outlet_width,
                outlet_height: v.outlet_height,
                extension_height: v.extension_height,
            };
            match (f.walls_mesh(), f.gate_mesh()) {
                (Ok(w), Ok(g)) => {
                    meshes.push(w);
                    mesh_is_gate.push(false);
                    meshes.push(g);
                    mesh_is_gate.push(true);
                }
                (Err(e), _) | (_, Err(e)) => {
                    errs.push(loaded.error("geometry.vfunnel", e.to_string()));
                }
            }
            top_z = Some(f.z_top());
            fill = Some(FillRegion::Funnel(f));
        }
        if let Some(st) = &sc.geometry.stl {
            let base = loaded.base_dir();
            let mut zmin = f64::MAX;
            for (i, w) in st.walls.iter().enumerate() {
                match read_stl(&base.join(w), 1e-9) {
                    Ok(m) => {
                        zmin = zmin.min(m.bounding_box().0.z);
                        top_z = Some(top_z.unwrap_or(f64::MIN).max(m.bounding_box().1.z));
                        meshes.push(m);
                        mesh_is_gate.push(false);
                    }
                    Err(e) => {
                        errs.push(loaded.error(&format!("geometry.stl.walls[{i}]"), e.to_string()))
                    }
                }
            }
            if let Some(g) = &st.gate {
                match read_stl(&base.join(g), 1e-9) {
                    Ok(m) => {
                        gate_z = m.bounding_box().0.z;
                        meshes.push(m);
                        mesh_is_gate.push(true);
                    }
                    Err(e) => errs.push(loaded.error("geometry.stl.gate", e.to_string())),
                }
            } else if zmin < f64::MAX {
                gate_z = zmin;
            }
            fill = Some(FillRegion::Box {
                lo: DVec3::from(st.fill_lo),
                hi: DVec3::from(st.fill_hi),
            });
        }
        let planes: Vec<Plane> = sc
            .geometry
            .planes
            .iter()
            .map(|p| Plane {
                point: DVec3::from(p.point),
                normal: DVec3::from(p.normal).normalize(),
                gate: p.gate,
                active: true,
            })
            .collect();
        if fill.is_none() {
            // planes only: the fill box must come from an STL section; planes-only scenes are
            // built programmatically (tests) and never filled from a lattice
            fill = Some(FillRegion::Box {
                lo: DVec3::splat(-0.5),
                hi: DVec3::splat(0.5),
            });
        }
        let fill = fill.expect("set above");
        let sink_z = sc.geometry.sink_z.unwrap_or(gate_z - 0.02);

        // count and capacity
        let count = match (sc.particles.count, sc.particles.fill_height) {
            (Some(n), _) => n,
            (None, Some(h)) => match &fill {
                FillRegion::Funnel(f) => {
                    let v = f.interior_volume_below(h);
                    ((v * sc.particles.settled_solid_fraction / mean_volume).round() as usize)
                        .max(1)
                }
                FillRegion::Box { lo, hi } => {
                    let v = (hi.x - lo.x) * (hi.y - lo.y) * (h - lo.z).clamp(0.0, hi.z - lo.z);
                    ((v * sc.particles.settled_solid_fraction / mean_volume).round() as usize)
                        .max(1)
                }
            },
            _ => 0,
        };
        let spacing = 2.0 * r_site * sc.particles.insertion_spacing; // bonds issue: r_site
        let sites = fill_sites(&fill, r_site, spacing, count);
        if sites.len() < count {
            let key = if sc.particles.count.is_some() {
                "particles.count"
            } else {
                "particles.fill_height"
            };
            errs.push(loaded.error(
                key,
                format!(
                    "{count} particles do not fit: the fill region holds at most {} non-overlapping spheres of radius {r_site} m at insertion_spacing {} (expected a smaller count or radius, or a larger funnel/extension_height)",
                    sites.len(),
                    sc.particles.insertion_spacing
                ),
            ));
        }
        // not kept: [`Setup::insertion_sites`] lists them again where spheres are inserted
        drop(sites);

        // materials and walls
        let n = sc.materials.len();
        let mut props = vec![PairProps::default(); (n + 1) * (n + 1)];
        let wall_e = if sc.walls.rigid {
            f64::INFINITY
        } else {
            sc.walls.young.unwrap_or(mat.young)
        };
        let wall_nu = sc.walls.poisson.unwrap_or(mat.poisson);
        let (kn, kt) = match &sc.contact.linear {
            Some(l) => (l.kn, l.kt.unwrap_or(2.0 / 7.0 * l.kn)),
            None => (0.0, 0.0),
        };
        // damping constant that gives each restitution exactly (see laws::restitution)
        let clamp = !sc.contact.keep_attractive_normal;
        let beta = |e: f64| beta_for_restitution(sc.contact.model, e, clamp);
        for a in 0..n {
            for b in 0..n {
                let (ma, mb) = (&sc.materials[a], &sc.materials[b]);
                let (e_star, g_star) = effective_moduli(ma.young, ma.poisson, mb.young, mb.poisson);
                // mixed pairs: arithmetic means of restitution and friction (documented choice)
                props[a * (n + 1) + b] = PairProps::new(
                    e_star,
                    g_star,
                    beta(0.5 * (ma.restitution + mb.restitution)),
                    0.5 * (ma.friction + mb.friction),
                    0.5 * (ma.rolling_friction + mb.rolling_friction),
                    kn,
                    kt,
                );
            }
            let ma = &sc.materials[a];
            let (e_star, g_star) = effective_moduli(ma.young, ma.poisson, wall_e, wall_nu);
            let wp = PairProps::new(
                e_star,
                g_star,
                beta(ma.restitution),
                ma.wall_friction,
                ma.wall_rolling_friction.unwrap_or(ma.rolling_friction),
                kn,
                kt,
            );
            props[a * (n + 1) + n] = wp;
            props[n * (n + 1) + a] = wp;
        }

        // time step: the Rayleigh step of the smallest particle and stiffest material, and the
        // critical step of the stiffest contact reached at the design impact speed
        let rayleigh = rayleigh_step(r_min, mat.density, mat.young, mat.poisson);
        let g_len = DVec3::from(sc.geometry.gravity).length();
        let impact_speed = sc.time.impact_speed.unwrap_or_else(|| match top_z {
            Some(top) if sc.effects.contains(&Effect::Gravity) && g_len > 0.0 => {
                (2.0 * g_len * (top - sink_z).max(0.0)).sqrt().max(0.5)
            }
            _ => 1.0,
        });
        let m_min = mat.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
        // bonds issue: a contact on a clump sees its contact mass (bodies::ClumpShape)
        let m_min = clumps
            .as_ref()
            .map_or(m_min, |c| m_min.min(c.min_contact_mass()));
        let b = -beta(mat.restitution);
        let pair = props[particle_material * (n + 1) + particle_material];
        let wall = props[particle_material * (n + 1) + n];
        let dt_bound = match sc.contact.model {
            NormalKind::HertzMindlin => {
                let pair_step =
                    hertz_critical_step(pair.e_star, 0.5 * r_min, 0.5 * m_min, impact_speed, b);
                let wall_step = hertz_critical_step(wall.e_star, r_min, m_min, impact_speed, b);
                rayleigh.min(pair_step).min(wall_step)
            }
            NormalKind::Linear => critical_step_linear(kn, 0.5 * m_min, b) / COORDINATION_FACTOR,
        };
        // bonds issue: the bond's springs act in parallel with the contact (squared
        // frequencies add, laws::parallel_bond::parallel_steps)
        let contact_bound = dt_bound;
        let dt_bound = match &bonds {
            Some(bs) => crate::laws::parallel_bond::parallel_steps(dt_bound, bs.dt),
            None => dt_bound,
        };
        let props = PropTable::new(n, props);
        let (dt, key) = match (sc.time.dt, sc.time.dt_fraction) {
            (Some(dt), _) => (dt, "time.dt"),
            (None, Some(f)) => (f * rayleigh, "time.dt_fraction"),
            _ => (f64::NAN, "time.dt"),
        };
        if dt.is_nan() || dt > dt_bound {
            let bond_part = match &bonds {
                Some(bs) => format!(
                    "; with the bonds: contact bound {contact_bound:.4e} s, bond alone {:.4e} s (kn_b A = {:.4e} N/m, ks_b A = {:.4e} N/m on the smallest particle)",
                    bs.dt,
                    bs.smallest.kn * bs.smallest.area,
                    bs.smallest.ks * bs.smallest.area
                ),
                None => String::new(),
            };
            errs.push(loaded.error(
                key,
                format!(
                    "dt = {dt:.4e} s is above the stable bound {dt_bound:.4e} s (Rayleigh step {rayleigh:.4e} s, Hertz contact at the impact speed {impact_speed:.3} m/s); expected dt <= the bound, typically 0.1 to 0.2 of the Rayleigh step{bond_part}"
                ),
            ));
        }
        if sc.output.interval < dt {
            errs.push(loaded.error(
                "output.interval",
                format!(
                    "the output interval {} s is shorter than dt = {dt:.4e} s",
                    sc.output.interval
                ),
            ));
        }
        let gravity = if sc.effects.contains(&Effect::Gravity) {
            DVec3::from(sc.geometry.gravity)
        } else {
            DVec3::ZERO
        };
        if !errs.is_empty() {
            return Err(SceneErrors(errs));
        }
        Ok(Setup {
            loaded: loaded.clone(),
            scene: sc.clone(),
            hash: loaded.hash(),
            particle_material,
            size_classes: classes,
            r_min,
            r_max,
            count,
            fill,
            props,
            rayleigh,
            dt,
            dt_bound,
            meshes,
            mesh_is_gate,
            planes,
            sink_z,
            gravity,
            skin: sc.neighbour.skin * r_max,
            bonds,
            clumps,
            r_site,
        })
    }

    /// The insertion sites of the `count` spheres, lowest first. Listed anew on each call
    /// rather than kept in the setup: at 200,000 spheres they would hold 24 B per sphere (more
    /// with the funnel's surplus sites) for as long as the setup lives.
    pub fn insertion_sites(&self) -> Vec<DVec3> {
        let spacing = 2.0 * self.r_site * self.scene.particles.insertion_spacing;
        fill_sites(&self.fill, self.r_site, spacing, self.count)
    }

    /// Density of the particle material (kg/m^3).
    pub fn density(&self) -> f64 {
        self.scene.materials[self.particle_material].density
    }
}

/// The first `count` (at least one) lattice sites of the fill region, lowest first; fewer
/// where it holds fewer.
fn fill_sites(fill: &FillRegion, r_site: f64, spacing: f64, count: usize) -> Vec<DVec3> {
    let limit = count.max(1);
    match fill {
        FillRegion::Funnel(f) => f.lattice_sites(r_site, spacing, f64::INFINITY, limit),
        FillRegion::Box { lo, hi } => box_sites(*lo, *hi, r_site, spacing, limit),
    }
}

/// Simple cubic lattice sites in a box with clearance r from its faces, lowest first, at most
/// `limit` of them.
fn box_sites(lo: DVec3, hi: DVec3, r: f64, spacing: f64, limit: usize) -> Vec<DVec3> {
    let mut out = Vec::new();
    let a = lo + DVec3::splat(r * (1.0 + 1e-6));
    let b = hi - DVec3::splat(r * (1.0 + 1e-6));
    if a.x > b.x || a.y > b.y || a.z > b.z {
        return out;
    }
    let nx = ((b.x - a.x) / spacing).floor() as usize + 1;
    let ny = ((b.y - a.y) / spacing).floor() as usize + 1;
    let nz = ((b.z - a.z) / spacing).floor() as usize + 1;
    for k in 0..nz {
        for i in 0..nx {
            for j in 0..ny {
                if out.len() >= limit {
                    return out;
                }
                out.push(a + DVec3::new(i as f64, j as f64, k as f64) * spacing);
            }
        }
    }
    out
}
