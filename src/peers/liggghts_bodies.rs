//! LIGGGHTS-PUBLIC 3.8.0 deck for scenes with clumps: `fix multisphere` with
//! `particletemplate/multisphere` (bonds issue). This build has both (`liggghts -h` lists
//! `multisphere` and `particletemplate/multisphere`) and no bond style. Two decks: the
//! single-clump probe ([`MultisphereProbe`], `peers_clump_drop`) and the funnel discharge of a
//! clump packing (`peers_clump_funnel_liggghts`), paired with the native and YADE runs: every
//! clump of the packing starts where it is natively, at rest, with the outlet open.
//!
//! Mapping (each point verified by running LIGGGHTS 3.8.0 here; docs/peer_mapping.md):
//! - template k (0-based): `particletemplate/multisphere ... atom_type k+1 ... nspheres N ntry
//!   1000000 spheres x1 y1 z1 r1 ... type k+1 mass M inertia_tensor I1 0 0 I2 0 I3 use_volume`,
//!   the members in the native principal frame (centre of mass at the origin), so the inertia
//!   tensor is diagonal and the body frame is the native one: the template's mass and inertia
//!   exactly. The multisphere `type` must be unique per template ("multisphere template types
//!   have to be unique"), and each template gets its own atom type; walls are type T+1. (A
//!   native clump formed from a packing is voxelised in its own orientation: in
//!   `vfunnel_clumps` the native clumps are 0.10 % lighter in total than the templates.)
//! - body origin: LIGGGHTS still moves the members so that its own Monte Carlo centre of mass
//!   d of the union (ntry samples) is the body origin, 0.5–4 µm from the given one (measured
//!   on the `duo` and `tetra` of `vfunnel_clumps.toml`; about 15 % of a contact overlap in the
//!   settled packing). The deck measures d itself: one body of each template is inserted at
//!   identity below the sink, d is read from its first member (`x[id]`), frozen into
//!   constants, and every body is then inserted at com + q d: its members land within 1e-12 m
//!   of the packing (measured 9.3e-13 m). The offset bodies are deleted (`delete_atoms region
//!   ... compress no`) before the gate opening; their atom ids map to 0 in the id map.
//! - insertion: one `fix insert/pack` per clump at a point-like `region sphere` (radius 1e-12,
//!   `volume_limit` else "Unable to calculate region volume"), `overlapcheck no` (a settled
//!   packing has contact overlaps), `orientation constant q1 q2 q3 q4` = the quaternion (w, x,
//!   y, z) body -> world, `omega constant` the world angular velocity, then `run 1` and
//!   `unfix` (a `run N pre no` right after a new fix or an unfix does no physics in this build:
//!   every run keeps `pre yes`). Atoms are numbered in insertion order, a body's members in
//!   template order (checked against the dump), which gives the id map. The packing's clump
//!   groups are recognised as templates by a rigid fit ([`place_clumps`]). Funnel: the
//!   templates carry `fflag off off off tflag off off off`, so the bodies inserted first do not
//!   move while the others are inserted (no gravity before the last insertion either);
//!   `fix_modify ms fflag on on on tflag on on on` releases them all at once.
//! - member mass: LIGGGHTS gives every member atom the body mass M, and the Hertz damping of a
//!   member's contact uses that atom mass as effective mass (measured: a duo landing flat at
//!   0.5 m/s with e = 0.3 rebounds at 0.295 with the body mass, at 0.397 with the share, which
//!   is LIGGGHTS' rebound of a single sphere at that e). The deck sets each member's mass to
//!   its share M m_k / sum m_j (`set group ... mass`, allowed by `fix multisphere
//!   allow_group_and_set yes`), the native and YADE convention: the body keeps its own mass,
//!   inertia and gravity (free fall measured at g with the shares), contacts are damped as
//!   natively (`peers_clump_drop` at e = 0.3: within 0.5 %, 16–40 % apart with the body
//!   mass), and the exit masses add up to the template masses. With the body mass the
//!   damping of member contacts would be sqrt(M / share) = sqrt 2 (duo) to 2 (tetra) times the
//!   native one; measured on the funnel (3 packings): t50 moves by -0.018..+0.026 s and t90 by
//!   +0.022..+0.044 s (+5 % of t90, about one between-fill sd). At restitution 1 it does not
//!   matter.
//! - the contact law is that of the plain deck (`pair_style gran model hertz tangential
//!   history limitForce on`, same wall fix); `fix ms all multisphere` integrates the bodies
//!   instead of `nve/sphere`; free spheres alongside clumps are refused (Unsupported): they
//!   would need `nve/sphere` on a group without the members.
//! - exits: the sink's `fix massflow/mesh ... count once` is created before the bodies (created
//!   after them, the next body deletion segfaults in `Multisphere::check_lost_atoms`) and
//!   deletes nothing (`delete_atoms` is refused with multisphere, and a body goes as soon as any
//!   member goes, so its other members would never be counted): it records every member atom
//!   when its own centre crosses the sink. The bodies are deleted with `delete_atoms region`
//!   below z_kill (halfway to the box bottom) after every output chunk; atoms lost through the
//!   box boundary would segfault in the same function, so the deck's box reaches 0.1 m lower
//!   than the scene's. The (t, count, mass) series is N0 - count(all,above) and the sum over
//!   groups of equal shares of share x passed count (exact, never decreasing). What differs:
//!   natively and in YADE a clump leaves, all members at once, when its centre of mass
//!   crosses the sink; here each member leaves at its own crossing, up to the member offset
//!   (2.5 mm, a few ms at the exit speed) earlier or later; for equal members the
//!   mass-weighted mean of the member crossings is about the centre of mass crossing.
//! - the massflow exit times are written with 4 significant digits (see `peers::liggghts`).
//! - a discharge stops when nothing is left above the sink, or after `stall_time` without an
//!   exit (reported as blocked by the runner), or at `discharge_time`.
//!
//! Not written: a LIGGGHTS fill of clumps (the funnel deck starts from a given packing, like
//! the YADE deck; Unsupported without one), MPI runs of clumps.

use std::fmt::Write as _;
use std::path::Path;

use glam::{DMat3, DQuat, DVec3};

use crate::peers::bodies::{PeerClumpTemplate, PeerClumps};
use crate::peers::deck_dir::{self, start_deck_dir, write_sink_mesh};
use crate::peers::liggghts::liggghts_seed;
use crate::peers::scene::{PeerContact, PeerScene, Rolling};
use crate::peers::{g, write_atomic, DeckFiles, DeckStart, Engine, PeerError};

pub const SCRIPT: &str = "in.freshdem";

/// One clump of template `template` inserted at `com` with orientation `q`, velocity `vel`
/// and angular velocity `omega` (world); its members' positions and velocities are written
/// every `every` steps for `steps` steps (`traj.txt`: t, then x y z vx vy vz per member).
#[derive(Debug, Clone, PartialEq)]
pub struct MultisphereProbe {
    pub template: usize,
    pub com: DVec3,
    pub q: DQuat,
    pub vel: DVec3,
    pub omega: DVec3,
    pub steps: u64,
    pub every: u64,
}

/// A clump of a packing recognised as a template: its centre of mass and orientation (body
/// -> world), and the scene id of the packing sphere at each template member.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedClump {
    pub template: usize,
    pub com: DVec3,
    pub q: DQuat,
    /// Scene ids in template member order.
    pub ids: Vec<u64>,
    /// Largest distance between a member placed by (com, q) and its packing sphere (m).
    pub residual: f64,
}

fn unsupported(feature: &str) -> PeerError {
    deck_dir::unsupported(Engine::Liggghts, feature)
}

fn invalid(field: &str, message: String) -> PeerError {
    PeerError::InvalidScene {
        field: field.into(),
        message,
    }
}

/// The `particletemplate/multisphere` line of template `type_` (1-based: atom type and
/// multisphere type); `frozen` adds `fflag off off off tflag off off off`.
pub fn template_line(
    id: &str,
    seed: u64,
    density: f64,
    t: &PeerClumpTemplate,
    type_: usize,
    frozen: bool,
) -> String {
    let mut sp = String::new();
    for (c, r) in &t.members {
        let _ = write!(sp, " {} {} {} {}", g(c.x), g(c.y), g(c.z), g(*r));
    }
    format!(
        "fix             {id} all particletemplate/multisphere {seed} atom_type {type_} density constant {} nspheres {} ntry 1000000 spheres{sp} type {type_} mass {} inertia_tensor {} 0 0 {} 0 {} use_volume{}",
        g(density),
        t.members.len(),
        g(t.mass),
        g(t.inertia.x),
        g(t.inertia.y),
        g(t.inertia.z),
        if frozen { " fflag off off off tflag off off off" } else { "" }
    )
}

/// Each member's share of its template's mass, M m_k / sum m_j (m ∝ r³), as natively.
pub fn member_shares(t: &PeerClumpTemplate) -> Vec<f64> {
    let s: f64 = t.members.iter().map(|m| m.1.powi(3)).sum();
    t.members.iter().map(|m| t.mass * m.1.powi(3) / s).collect()
}

/// Rigid fit of template members `a` onto points `b` (b[k] ≈ com + q a[k]): (com, q, max
/// distance). Exact for exact data; the rotation comes from the two most independent
/// member vectors (a line of members: any rotation about it, the inertia is axisymmetric).
fn fit(a: &[DVec3], b: &[DVec3]) -> (DVec3, DQuat, f64) {
    let n = a.len() as f64;
    let (ac, bc) = (a.iter().sum::<DVec3>() / n, b.iter().sum::<DVec3>() / n);
    let da: Vec<DVec3> = a.iter().map(|x| *x - ac).collect();
    let db: Vec<DVec3> = b.iter().map(|x| *x - bc).collect();
    let mut best = (0.0, 0, 0);
    for i in 0..da.len() {
        for j in i + 1..da.len() {
            let c = da[i].cross(da[j]).length();
            if c > best.0 {
                best = (c, i, j);
            }
        }
    }
    let scale = da.iter().map(|x| x.length()).fold(0.0, f64::max);
    let q = if scale == 0.0 {
        DQuat::IDENTITY
    } else if best.0 <= 1e-9 * scale * scale {
        let k = (0..da.len())
            .max_by(|&i, &j| da[i].length().total_cmp(&da[j].length()))
            .unwrap_or(0);
        DQuat::from_rotation_arc(da[k].normalize(), db[k].normalize_or_zero())
    } else {
        let frame = |u: DVec3, v: DVec3| {
            let e1 = u.normalize();
            let e3 = u.cross(v).normalize();
            DMat3::from_cols(e1, e3.cross(e1), e3)
        };
        let (i, j) = (best.1, best.2);
        let r = frame(db[i], db[j]) * frame(da[i], da[j]).transpose();
        DQuat::from_mat3(&r).normalize()
    };
    let com = bc - q * ac;
    let res = a
        .iter()
        .zip(b)
        .map(|(x, y)| (com + q * *x - *y).length())
        .fold(0.0, f64::max);
    (com, q, res)
}

/// All permutations of 0..n, the identity first (n ≤ 8).
fn permutations(n: usize) -> Vec<Vec<usize>> {
    fn rec(k: usize, cur: &mut Vec<usize>, used: &mut [bool], out: &mut Vec<Vec<usize>>) {
        if k == used.len() {
            out.push(cur.clone());
            return;
        }
        for i in 0..used.len() {
            if !used[i] {
                used[i] = true;
                cur.push(i);
                rec(k + 1, cur, used, out);
                cur.pop();
                used[i] = false;
            }
        }
    }
    let mut out = Vec::new();
    rec(0, &mut Vec::new(), &mut vec![false; n], &mut out);
    out
}

/// Recognises every clump group of the scene's packing as one of its templates: the template
/// with the same member radii whose members, rigidly moved, land on the group's spheres
/// within 1e-4 of the smallest radius. Every packing sphere must be in exactly one group
/// (free spheres alongside clumps are Unsupported).
pub fn place_clumps(scene: &PeerScene) -> Result<Vec<PlacedClump>, PeerError> {
    let clumps = scene
        .clumps
        .as_ref()
        .ok_or_else(|| unsupported("a multisphere deck without clumps"))?;
    let pk = scene.packing.as_ref().ok_or_else(|| {
        unsupported("a clump fill (the multisphere funnel deck starts from a packing with its clump groups, as the YADE deck does)")
    })?;
    let mut by_id = std::collections::HashMap::with_capacity(pk.len());
    for p in pk {
        if by_id.insert(p.id, (p.pos, p.radius, false)).is_some() {
            return Err(invalid(
                "packing",
                format!("duplicate particle id {}", p.id),
            ));
        }
    }
    let mut out = Vec::with_capacity(clumps.groups.len());
    for (gi, ids) in clumps.groups.iter().enumerate() {
        let field = format!("clumps.groups[{gi}]");
        let mut pts = Vec::with_capacity(ids.len());
        for id in ids {
            let e = by_id.get_mut(id).ok_or_else(|| {
                invalid(&field, format!("particle id {id} is not in the packing"))
            })?;
            if e.2 {
                return Err(invalid(
                    &field,
                    format!("particle id {id} is in more than one clump"),
                ));
            }
            e.2 = true;
            pts.push((*id, e.0, e.1));
        }
        out.push(place_one(clumps, &pts).map_err(|m| invalid(&field, m))?);
    }
    let free = pk.iter().filter(|p| !by_id[&p.id].2).count();
    if free > 0 {
        return Err(unsupported(&format!(
            "free spheres alongside clumps ({free} packing spheres are in no clump group; fix multisphere integrates only bodies and nve/sphere would integrate the members too)"
        )));
    }
    Ok(out)
}

fn place_one(clumps: &PeerClumps, pts: &[(u64, DVec3, f64)]) -> Result<PlacedClump, String> {
    let n = pts.len();
    let rmin = pts.iter().map(|p| p.2).fold(f64::MAX, f64::min);
    let tol = 1e-4 * rmin;
    let mut best: Option<PlacedClump> = None;
    for (ti, t) in clumps.templates.iter().enumerate() {
        if t.members.len() != n {
            continue;
        }
        let a: Vec<DVec3> = t.members.iter().map(|m| m.0).collect();
        let perms = if n <= 8 {
            permutations(n)
        } else {
            vec![(0..n).collect()]
        };
        for perm in perms {
            // perm[k]: the sphere at template member k
            if perm
                .iter()
                .enumerate()
                .any(|(k, &i)| (t.members[k].1 - pts[i].2).abs() > tol)
            {
                continue;
            }
            let b: Vec<DVec3> = perm.iter().map(|&i| pts[i].1).collect();
            let (com, q, residual) = fit(&a, &b);
            if best.as_ref().is_none_or(|x| residual < x.residual) {
                best = Some(PlacedClump {
                    template: ti,
                    com,
                    q,
                    ids: perm.iter().map(|&i| pts[i].0).collect(),
                    residual,
                });
            }
            if residual <= tol {
                return Ok(best.expect("just set"));
            }
        }
    }
    Err(match best {
        Some(b) => format!(
            "{n} spheres that match no template: the closest, template {} (`{}`), is {:.3e} m off (expected within {tol:.1e} m)",
            b.template, clumps.templates[b.template].name, b.residual
        ),
        None => format!("{n} spheres, but no template has {n} members of these radii"),
    })
}

/// One body to insert.
struct Insert {
    template: usize,
    com: DVec3,
    q: DQuat,
    vel: DVec3,
    omega: DVec3,
}

/// Writes the deck: with a probe, the single-clump probe; without, the funnel discharge of
/// the scene's packing of clumps (see the module doc).
pub fn write_deck(
    scene: &PeerScene,
    dir: &Path,
    probe: Option<&MultisphereProbe>,
) -> Result<DeckFiles, PeerError> {
    scene.validate()?;
    let m = &scene.material;
    let clumps = scene
        .clumps
        .as_ref()
        .ok_or_else(|| unsupported("a multisphere deck without clumps"))?;
    if clumps.templates.is_empty() {
        return Err(invalid(
            "clumps.templates",
            "LIGGGHTS inserts bodies from templates: at least one is needed".into(),
        ));
    }
    if m.young < 5e6 {
        return Err(invalid(
            "material.young",
            "LIGGGHTS requires youngsModulus >= 5e6".into(),
        ));
    }
    if !matches!(
        scene.contact,
        PeerContact::HertzMindlin {
            keep_attractive_normal: false
        }
    ) || m.rolling != Rolling::None
    {
        return Err(unsupported(
            "this contact law with clumps (Hertz-Mindlin without attraction and rolling only)",
        ));
    }
    if scene.mpi_ranks > 1 {
        return Err(unsupported(
            "an MPI run of clumps (the multisphere deck is serial)",
        ));
    }
    let (inserts, id_tail, expected) = match probe {
        Some(p) => {
            if p.template >= clumps.templates.len() {
                return Err(invalid(
                    "probe.template",
                    format!(
                        "no template {} ({} templates)",
                        p.template,
                        clumps.templates.len()
                    ),
                ));
            }
            let ins = vec![Insert {
                template: p.template,
                com: p.com,
                q: p.q,
                vel: p.vel,
                omega: p.omega,
            }];
            (ins, None, clumps.templates[p.template].members.len())
        }
        None => {
            let placed = place_clumps(scene)?;
            let ins = placed
                .iter()
                .map(|c| Insert {
                    template: c.template,
                    com: c.com,
                    q: c.q,
                    vel: DVec3::ZERO,
                    omega: DVec3::ZERO,
                })
                .collect();
            let ids: Vec<u64> = placed.iter().flat_map(|c| c.ids.iter().copied()).collect();
            let n = ids.len();
            (ins, Some(ids), n)
        }
    };
    let funnel = probe.is_none();
    let ntypes = clumps.templates.len() + 1;

    let mut files = start_deck_dir(scene, dir, SCRIPT, &[])?;
    if funnel {
        write_sink_mesh(scene, dir, &mut files)?;
    }

    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "# freshdem peer deck for LIGGGHTS-PUBLIC 3.8.0 -- scene \"{}\" ({})",
        scene.name,
        if funnel {
            "multisphere funnel discharge from a packing"
        } else {
            "multisphere probe"
        }
    );
    let _ = writeln!(
        w,
        "# Generated by freshdem (crate::peers::liggghts_bodies); SI units."
    );
    let _ = writeln!(
        w,
        "# Run: liggghts -in {SCRIPT} -screen screen.log -log log.lammps"
    );
    let _ = writeln!(
        w,
        "# Atom types 1..{} = clump templates (one each), type {ntypes} = walls.",
        ntypes - 1
    );
    write_physics(w, scene, ntypes);
    // the packing starts at rest with the outlet open; the probe and a closed-gate benchmark
    // keep the gate
    let gate = !funnel || scene.keep_gate_closed;
    let _ = writeln!(
        w,
        "fix             walls all mesh/surface file walls.stl type {ntypes}"
    );
    if gate {
        let _ = writeln!(
            w,
            "fix             gate all mesh/surface file gate.stl type {ntypes}"
        );
        w.push_str("fix             wallsg all wall/gran model hertz tangential history mesh n_meshes 2 meshes walls gate limitForce on\n");
    } else {
        w.push_str("fix             wallsg all wall/gran model hertz tangential history mesh n_meshes 1 meshes walls limitForce on\n");
    }
    let n_offset_atoms = write_insertions(w, scene, clumps, &inserts, funnel)?;
    if funnel {
        w.push_str(
            "# release all bodies at once\nfix_modify      ms fflag on on on tflag on on on\n",
        );
    }
    let classes = write_shares(w, clumps, &inserts, n_offset_atoms)?;
    let gm = scene.gravity.length();
    if gm > 0.0 {
        let d = scene.gravity / gm;
        let _ = writeln!(
            w,
            "fix             grav all gravity {} vector {} {} {}",
            g(gm),
            g(d.x),
            g(d.y),
            g(d.z)
        );
    }
    let id_map = match (probe, id_tail) {
        (Some(p), _) => {
            write_probe_tail(w, &clumps.templates[p.template], n_offset_atoms, p);
            None
        }
        (None, Some(ids)) => {
            write_funnel_tail(w, scene, expected, &classes);
            // LIGGGHTS atom k = id_map[k-1]; the offset bodies' atoms (deleted) map to 0
            let mut map = vec![0u64; n_offset_atoms];
            map.extend(ids);
            Some(map)
        }
        (None, None) => unreachable!("the funnel case has ids"),
    };
    write_atomic(&dir.join(SCRIPT), s.as_bytes())?;
    DeckFiles::finish(
        Engine::Liggghts,
        scene,
        dir,
        SCRIPT,
        files,
        DeckStart {
            id_map,
            expected_particles: expected,
            settles: false,
            mpi_ranks: 1,
        },
    )
}

/// Box, materials (T template types + the wall type), contact law, time step.
fn write_physics(w: &mut String, scene: &PeerScene, ntypes: usize) {
    let m = &scene.material;
    w.push_str("units           si\natom_style      granular\natom_modify     map array\n");
    w.push_str("boundary        f f f\nnewton          off\ncommunicate     single vel yes\nprocessors      1 1 1\n");
    let (lo, hi) = (scene.domain_lo - DVec3::Z * EXTRA_DEPTH, scene.domain_hi);
    let _ = writeln!(
        w,
        "region          domain block {} {} {} {} {} {} units box",
        g(lo.x),
        g(hi.x),
        g(lo.y),
        g(hi.y),
        g(lo.z),
        g(hi.z)
    );
    let _ = writeln!(w, "create_box      {ntypes} domain");
    let rmax = scene
        .clumps
        .iter()
        .flat_map(|c| {
            c.templates
                .iter()
                .flat_map(|t| t.members.iter().map(|x| x.1))
        })
        .fold(0.0, f64::max);
    let _ = writeln!(
        w,
        "neighbor        {} bin\nneigh_modify    delay 0",
        g(rmax)
    );
    let per_type = |v: f64| vec![g(v); ntypes].join(" ");
    let _ = writeln!(
        w,
        "fix             m1 all property/global youngsModulus peratomtype {}",
        per_type(m.young)
    );
    let _ = writeln!(
        w,
        "fix             m2 all property/global poissonsRatio peratomtype {}",
        per_type(m.poisson)
    );
    let pairs = |f: &dyn Fn(bool) -> f64| {
        let mut v = Vec::with_capacity(ntypes * ntypes);
        for i in 1..=ntypes {
            for j in 1..=ntypes {
                v.push(g(f(i == ntypes || j == ntypes)));
            }
        }
        v.join(" ")
    };
    let _ = writeln!(
        w,
        "fix             m3 all property/global coefficientRestitution peratomtypepair {ntypes} {}",
        pairs(&|_| m.restitution)
    );
    let _ = writeln!(
        w,
        "fix             m4 all property/global coefficientFriction peratomtypepair {ntypes} {}",
        pairs(&|wall| if wall { m.friction_pw } else { m.friction_pp })
    );
    w.push_str(
        "pair_style      gran model hertz tangential history limitForce on\npair_coeff      * *\n",
    );
    let _ = writeln!(w, "timestep        {}", g(scene.dt));
    w.push_str("thermo          100000\n");
}

/// Templates, the measurement of LIGGGHTS' body origins, the insertion of every body; returns
/// the number of atoms of the offset bodies (inserted first, deleted at the end).
fn write_insertions(
    w: &mut String,
    scene: &PeerScene,
    clumps: &PeerClumps,
    inserts: &[Insert],
    frozen: bool,
) -> Result<usize, PeerError> {
    let m = &scene.material;
    let nt = clumps.templates.len();
    w.push_str(
        "# templates: members in the native principal frame, native mass and principal inertia\n",
    );
    for (k, t) in clumps.templates.iter().enumerate() {
        let _ = writeln!(
            w,
            "{}",
            template_line(
                &format!("pts{}", k + 1),
                liggghts_seed(scene.seed, 2 + k as u64),
                m.density,
                t,
                k + 1,
                frozen
            )
        );
        let _ = writeln!(
            w,
            "fix             pdd{} all particledistribution/discrete {} 1 pts{} 1.0",
            k + 1,
            liggghts_seed(scene.seed, 0),
            k + 1
        );
    }
    w.push_str("fix             ms all multisphere allow_group_and_set yes\n");
    if frozen {
        w.push_str("# Sink: every member atom is counted once when its centre crosses it. Defined before\n");
        w.push_str("# the bodies: created after them, deleting a body later segfaults in\n");
        w.push_str("# Multisphere::check_lost_atoms. Nothing is deleted there (a body goes when any member\n");
        w.push_str("# goes): the bodies are deleted lower down, below z_kill, after every chunk\n");
        w.push_str("# (massflow/mesh refuses delete_atoms with fix multisphere, and atoms lost through the\n");
        w.push_str("# box make fix multisphere segfault too)\n");
        w.push_str("fix             sink all mesh/surface file sink.stl type 1\n");
        w.push_str("fix             mf all massflow/mesh mesh sink vec_side 0 0 -1 count once file exits.txt writeTime\n");
    }
    // the offset bodies go below the sink, side by side along x (nothing else is there)
    let b = clumps
        .templates
        .iter()
        .map(|t| {
            t.members
                .iter()
                .map(|(c, r)| c.length() + r)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
        * 1.1;
    let (lo, hi) = (scene.domain_lo, scene.domain_hi);
    let (zlo, zhi) = (lo.z, scene.sink_z);
    if zhi - zlo < 4.0 * b || hi.y - lo.y < 2.0 * b || hi.x - lo.x < 2.0 * b * nt as f64 {
        return Err(invalid(
            "domain_lo",
            format!(
                "no room below the sink for the {nt} template offset bodies of radius {b:.3e} m"
            ),
        ));
    }
    let del_hi = DVec3::new(lo.x + 2.0 * b * nt as f64, hi.y, zhi);
    for ins in inserts {
        let t = &clumps.templates[ins.template];
        for (c, _) in &t.members {
            let x = ins.com + ins.q * *c;
            if x.x <= del_hi.x && x.z <= del_hi.z {
                return Err(invalid(
                    "packing",
                    format!(
                        "a clump member at {x} is below the sink plane z = {}, where the deck measures the template offsets",
                        scene.sink_z
                    ),
                ));
            }
        }
    }
    w.push_str(
        "# LIGGGHTS moves each template's members to its own Monte Carlo centre of mass d:\n",
    );
    w.push_str("# one body per template at identity (below the sink), d from its first member\n");
    let seed = liggghts_seed(scene.seed, 1);
    let ins_line = |w: &mut String, j: usize, reg: &str, v: DVec3, om: DVec3, q: DQuat| {
        let _ = writeln!(
            w,
            "fix             ins all insert/pack seed {seed} distributiontemplate pdd{} insert_every once overlapcheck no all_in no vel constant {} {} {} omega constant {} {} {} orientation constant {} {} {} {} particles_in_region 1 region {reg} ntry_mc 1000",
            j + 1,
            g(v.x), g(v.y), g(v.z),
            g(om.x), g(om.y), g(om.z),
            g(q.w), g(q.x), g(q.y), g(q.z)
        );
        w.push_str("run             1\nunfix           ins\n");
    };
    let mut atom = 1usize;
    for (j, t) in clumps.templates.iter().enumerate() {
        let p = DVec3::new(
            lo.x + (2 * j + 1) as f64 * b,
            0.5 * (lo.y + hi.y),
            0.5 * (zlo + zhi),
        );
        let _ = writeln!(
            w,
            "region          off{} sphere {} {} {} 1e-12 units box volume_limit 1e-40",
            j + 1,
            g(p.x),
            g(p.y),
            g(p.z)
        );
        ins_line(
            w,
            j,
            &format!("off{}", j + 1),
            DVec3::ZERO,
            DVec3::ZERO,
            DQuat::IDENTITY,
        );
        let a = t.members[0].0;
        for (ax, (ac, pc)) in ["x", "y", "z"]
            .iter()
            .zip([(a.x, p.x), (a.y, p.y), (a.z, p.z)])
        {
            let _ = writeln!(
                w,
                "variable        tmp equal {}-({ax}[{atom}]-{})",
                g(ac),
                g(pc)
            );
            let _ = writeln!(w, "variable        d{}{ax} equal ${{tmp}}", j + 1);
        }
        let _ = writeln!(
            w,
            "print           \"FRESHDEM_OFFSET {} ${{d{0}x}} ${{d{0}y}} ${{d{0}z}}\"",
            j + 1
        );
        atom += t.members.len();
    }
    let _ = writeln!(
        w,
        "# {} bodies, each at com + q d (q: body -> world, (w, x, y, z))",
        inserts.len()
    );
    for (k, ins) in inserts.iter().enumerate() {
        let r = DMat3::from_quat(ins.q);
        let j = ins.template + 1;
        for (i, ax) in ["x", "y", "z"].iter().enumerate() {
            let row = r.row(i);
            let _ = writeln!(
                w,
                "variable        p{ax} equal {}+({})*v_d{j}x+({})*v_d{j}y+({})*v_d{j}z",
                g(ins.com[i]),
                g(row.x),
                g(row.y),
                g(row.z)
            );
        }
        let _ = writeln!(
            w,
            "region          b{} sphere ${{px}} ${{py}} ${{pz}} 1e-12 units box volume_limit 1e-40",
            k + 1
        );
        ins_line(
            w,
            ins.template,
            &format!("b{}", k + 1),
            ins.vel,
            ins.omega,
            ins.q,
        );
    }
    let _ = writeln!(
        w,
        "region          offdel block {} {} {} {} {} {} units box",
        g(lo.x),
        g(del_hi.x),
        g(lo.y),
        g(hi.y),
        g(zlo),
        g(zhi)
    );
    w.push_str("delete_atoms    region offdel compress no\n");
    Ok(atom - 1)
}

/// A group of member atoms with the same mass share: (group name, share kg, atom count).
type ShareClass = (String, f64, usize);

/// Member masses = their shares of the body mass (module doc), set per group of equal
/// shares: a template of equal members is one atom type, otherwise one group per member
/// radius from the atom ids (the atoms of a body come in template member order).
fn write_shares(
    w: &mut String,
    clumps: &PeerClumps,
    inserts: &[Insert],
    first: usize,
) -> Result<Vec<ShareClass>, PeerError> {
    w.push_str(
        "# member atom mass = its share of the body mass (LIGGGHTS: the body mass, which is the\n",
    );
    w.push_str(
        "# effective mass of the member's contacts); one group per share for the counts below\n",
    );
    let mut classes: Vec<ShareClass> = Vec::new();
    for (k, t) in clumps.templates.iter().enumerate() {
        let shares = member_shares(t);
        let n_bodies = inserts.iter().filter(|i| i.template == k).count();
        if t.members.iter().all(|m| m.1 == t.members[0].1) {
            let name = format!("s{}", k + 1);
            let _ = writeln!(w, "group           {name} type {}", k + 1);
            classes.push((name, shares[0], n_bodies * shares.len()));
            continue;
        }
        // member index -> class of its radius
        let mut radii: Vec<f64> = Vec::new();
        for m in &t.members {
            if !radii.contains(&m.1) {
                radii.push(m.1);
            }
        }
        for (c, r) in radii.iter().enumerate() {
            let name = format!("s{}r{}", k + 1, c + 1);
            let mut ids = Vec::new();
            let mut atom = first + 1;
            for ins in inserts {
                let ti = &clumps.templates[ins.template];
                if ins.template == k {
                    for (j, m) in ti.members.iter().enumerate() {
                        if m.1 == *r {
                            ids.push(atom + j);
                        }
                    }
                }
                atom += ti.members.len();
            }
            let share = shares[t.members.iter().position(|m| m.1 == *r).unwrap_or(0)];
            if ids.is_empty() {
                continue;
            }
            for chunk in ids.chunks(40) {
                let list: Vec<String> = chunk.iter().map(|i| i.to_string()).collect();
                let _ = writeln!(w, "group           {name} id {}", list.join(" "));
            }
            classes.push((name, share, ids.len()));
        }
    }
    // LAMMPS allows 32 groups, `all` is one
    if classes.len() > 30 {
        return Err(unsupported(&format!(
            "{} distinct member mass shares (LIGGGHTS allows 32 groups)",
            classes.len()
        )));
    }
    for (name, share, _) in &classes {
        let _ = writeln!(w, "set             group {name} mass {}", g(*share));
    }
    Ok(classes)
}

fn write_probe_tail(w: &mut String, t: &PeerClumpTemplate, first: usize, p: &MultisphereProbe) {
    w.push_str("variable        t equal time\n");
    let mut line = String::from("${t}");
    for k in 1..=t.members.len() {
        let a = first + k;
        for q in ["x", "y", "z", "vx", "vy", "vz"] {
            let _ = writeln!(w, "variable        {q}{k} equal {q}[{a}]");
            let _ = write!(line, " ${{{q}{k}}}");
        }
    }
    // the first record after the insertion
    w.push_str("run             1\n");
    let _ = writeln!(
        w,
        "fix             rec all print {} \"{line}\" file traj.txt screen no",
        p.every.max(1)
    );
    let _ = writeln!(w, "thermo          {}", (p.steps / 10).max(1));
    w.push_str("thermo_style    custom step time atoms\nthermo_modify   norm no\n");
    w.push_str("print           \"FRESHDEM_PHASE discharge\"\n");
    let _ = writeln!(w, "run             {}", p.steps);
    w.push_str("print           \"FRESHDEM_DONE\"\n");
}

/// Bodies below this plane are deleted after every chunk: halfway between the scene's box
/// bottom and the sink (at least two body radii below the sink, checked with the offset
/// bodies). The deck's box reaches [`EXTRA_DEPTH`] lower, so that nothing leaves it within a
/// chunk.
fn kill_z(scene: &PeerScene) -> f64 {
    0.5 * (scene.domain_lo.z + scene.sink_z)
}

/// Extra depth of the deck's box below the scene's (m): 5 m/s for 0.02 s.
const EXTRA_DEPTH: f64 = 0.1;

/// Gate state, sink, discharge loop (module doc: exits).
fn write_funnel_tail(w: &mut String, scene: &PeerScene, n0: usize, classes: &[ShareClass]) {
    let nout = ((scene.output_interval / scene.dt).round() as u64).max(1);
    let nchunks = (scene.discharge_time / scene.output_interval)
        .ceil()
        .max(1.0) as u64;
    let stall = scene.stall_time.unwrap_or(scene.discharge_time);
    let _ = writeln!(
        w,
        "region          above block INF INF INF INF {} INF units box",
        g(scene.sink_z)
    );
    w.push_str("variable        nabove equal count(all,above)\n");
    let _ = writeln!(
        w,
        "if              \"${{nabove}} != {n0}\" then \"print 'FRESHDEM_ERROR ${{nabove}} member atoms above the sink after the insertion, the packing has {n0}'\" \"jump SELF freshdem_end\""
    );
    w.push_str("\n# Times from here on are relative to the gate opening\nreset_timestep  0\n");
    w.push_str("# State at the gate opening (full precision): id radius mass(share) x y z\n");
    w.push_str("dump            gst all custom 1 gate_state.dump id radius mass x y z\n");
    w.push_str("dump_modify     gst format \"%d %.17g %.17g %.17g %.17g %.17g\"\n");
    w.push_str("run             0\nundump          gst\n\n");
    let _ = writeln!(
        w,
        "region          low block INF INF INF INF INF {} units box",
        g(kill_z(scene))
    );
    w.push_str("variable        t equal time\nvariable        m0now equal mass(all)\nvariable        m0 equal ${m0now}\n");
    let _ = writeln!(w, "variable        nex equal {n0}-v_nabove");
    // exact: integer counts times the shares (0 when nothing has left, never decreasing)
    let terms: Vec<String> = classes
        .iter()
        .map(|(name, share, n)| format!("{}*({n}-count({name},above))", g(*share)))
        .collect();
    let _ = writeln!(w, "variable        mex equal {}", terms.join("+"));
    w.push_str("variable        frac equal v_mex/v_m0\n");
    let _ = writeln!(w, "fix             dis all print {nout} \"${{t}} ${{nex}} ${{mex}}\" file discharge.txt screen no title \"# t count mass\"");
    let _ = writeln!(w, "fix             disc all print {nout} \"${{t}},${{nex}},${{mex}},${{frac}}\" file discharge.csv screen no title \"time,particles_passed,mass_passed,mass_fraction\"");
    let _ = writeln!(w, "thermo          {nout}");
    w.push_str("thermo_style    custom step time atoms v_nex\n");
    w.push_str("thermo_modify   norm no lost ignore\n\n");
    let _ = writeln!(
        w,
        "# Discharge: at most {} s in chunks of one output interval; stop when nothing is above\n# the sink, or after {} s without an exit",
        g(scene.discharge_time),
        g(stall)
    );
    w.push_str("print           \"FRESHDEM_PHASE discharge\"\n");
    let _ = writeln!(w, "variable        nprev equal {n0}\nvariable        tlast equal 0\nvariable        quiet equal v_t-v_tlast");
    let _ = writeln!(w, "variable        k loop {nchunks}");
    w.push_str("label           dloop\n");
    let _ = writeln!(w, "run             {nout}");
    w.push_str("delete_atoms    region low compress no\n");
    w.push_str("if              \"${nabove} == 0\" then \"jump SELF dend\"\n");
    w.push_str("if              \"${nabove} < ${nprev}\" then \"variable nprev equal ${nabove}\" \"variable tlast equal ${t}\"\n");
    let _ = writeln!(
        w,
        "if              \"${{quiet}} >= {}\" then \"jump SELF dend\"",
        g(stall)
    );
    w.push_str("next            k\njump            SELF dloop\nlabel           dend\n");
    w.push_str("print           \"FRESHDEM_REMAINING ${nabove}\"\n");
    w.push_str("print           \"FRESHDEM_DONE\"\n");
    w.push_str("label           freshdem_end\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_rotation_and_a_permutation() {
        let a = [
            DVec3::new(0.002, 0.0, -0.0014),
            DVec3::new(-0.002, 0.0, -0.0014),
            DVec3::new(0.0, 0.002, 0.0014),
            DVec3::new(0.0, -0.002, 0.0014),
        ];
        let q = DQuat::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 1.1);
        let c = DVec3::new(0.01, -0.002, 0.1);
        let b: Vec<DVec3> = a.iter().map(|x| c + q * *x).collect();
        let (com, q2, res) = fit(&a, &b);
        assert!(res < 1e-15, "{res}");
        assert!((com - c).length() < 1e-15);
        assert!(q2.dot(q).abs() > 1.0 - 1e-12);
        // a line of members
        let a2 = [DVec3::new(-0.0015, 0.0, 0.0), DVec3::new(0.0015, 0.0, 0.0)];
        let b2: Vec<DVec3> = a2.iter().map(|x| c + q * *x).collect();
        assert!(fit(&a2, &b2).2 < 1e-15);
        assert_eq!(permutations(3).len(), 6);
        assert_eq!(permutations(3)[0], vec![0, 1, 2]);
    }
}
