//! Bonds and clumps in native runs: insertion of templated clumps, the clump groups of a
//! packing (`<packing>.clumps.csv`), clumps formed by the `[clumps.form]` rule, and attaching
//! the bond stage to a world.

use crate::engine::bonds::{candidate_pairs, BondSet};
use crate::engine::clumps::{form_clumps, ClumpError};
use crate::engine::{Sphere, World};
use crate::error::{Error, Result};
use crate::laws::ContactLaw;
use crate::scene::bonds_schema::ClumpFormSpec;
use crate::scene::Setup;
use glam::{DQuat, DVec3};
use rand::{Rng, SeedableRng};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A uniformly distributed random rotation (Shoemake 1992, "Uniform random rotations",
/// Graphics Gems III, p. 124).
pub fn random_rotation(rng: &mut impl Rng) -> DQuat {
    let (u1, u2, u3): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
    let tau = 2.0 * std::f64::consts::PI;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
}

/// Insertion with clump templates: one body per lattice site, a template with its number
/// fraction (else a sphere drawn from the size classes as in
/// [`super::native::insertion_spheres`]), a uniformly random orientation, the centre of mass
/// at the jittered site. Returns the spheres (members have their own ids) and the groups of
/// member ids. Deterministic for a seed (particles.seed for sites and sizes, clumps.seed for
/// the orientations). Without templates this is `insertion_spheres` and no groups.
pub fn insertion_bodies(setup: &Setup) -> (Vec<Sphere>, Vec<Vec<u64>>) {
    let templates = match &setup.clumps {
        Some(c) if !c.templates.is_empty() => c,
        _ => return (super::native::insertion_spheres(setup), Vec::new()),
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(setup.seed());
    let mut orient = rand_chacha::ChaCha8Rng::seed_from_u64(templates.spec.seed);
    let spacing = 2.0 * setup.r_site * setup.scene.particles.insertion_spacing;
    let density = setup.density();
    let material = setup.particle_material as u16;
    let mut spheres = Vec::new();
    let mut groups = Vec::new();
    let mut next_id = 1u64;
    for site in &setup.insertion_sites() {
        let u: f64 = rng.gen();
        let mut acc = 0.0;
        let mut chosen = None;
        for t in &templates.templates {
            acc += t.fraction;
            if u < acc {
                chosen = Some(t);
                break;
            }
        }
        match chosen {
            Some(t) => {
                let br = t.shape.bounding_radius();
                let play =
                    0.45 * (spacing - 2.0 * setup.r_site).max(0.0) + (setup.r_site - br).max(0.0);
                let jitter = DVec3::new(
                    rng.gen_range(-1.0..=1.0),
                    rng.gen_range(-1.0..=1.0),
                    rng.gen_range(-1.0..=1.0),
                ) * play;
                let q = random_rotation(&mut orient);
                let mut g = Vec::with_capacity(t.given.len());
                for m in &t.given {
                    spheres.push(Sphere {
                        id: next_id,
                        pos: *site + jitter + q * (m.center - t.shape.props.com),
                        vel: DVec3::ZERO,
                        omega: DVec3::ZERO,
                        radius: m.radius,
                        density,
                        material,
                    });
                    g.push(next_id);
                    next_id += 1;
                }
                groups.push(g);
            }
            None => {
                let u: f64 = rng.gen();
                let mut acc = 0.0;
                let mut radius = setup.size_classes[setup.size_classes.len() - 1].0;
                for &(r, f) in &setup.size_classes {
                    acc += f;
                    if u < acc {
                        radius = r;
                        break;
                    }
                }
                let play = 0.45 * (spacing - 2.0 * setup.r_site).max(0.0) + (setup.r_site - radius);
                let jitter = DVec3::new(
                    rng.gen_range(-1.0..=1.0),
                    rng.gen_range(-1.0..=1.0),
                    rng.gen_range(-1.0..=1.0),
                ) * play;
                spheres.push(Sphere {
                    id: next_id,
                    pos: *site + jitter,
                    vel: DVec3::ZERO,
                    omega: DVec3::ZERO,
                    radius,
                    density,
                    material,
                });
                next_id += 1;
            }
        }
    }
    (spheres, groups)
}

/// Attaches the bond stage (empty: bonds are made at the gate opening) and forms the clumps
/// of `groups` (member ids).
pub fn attach<M: ContactLaw>(
    setup: &Setup,
    world: &mut World<M>,
    groups: &[Vec<u64>],
) -> Result<()> {
    if let Some(b) = &setup.bonds {
        world.bonds = Some(BondSet::new(b.spec.clone()));
    }
    if !groups.is_empty() {
        let method = setup
            .clumps
            .as_ref()
            .map(|c| c.method)
            .unwrap_or(crate::bodies::MassMethod::Sum);
        form_clumps(world, groups, method).map_err(clump_err)?;
    }
    Ok(())
}

fn clump_err(e: ClumpError) -> Error {
    Error::Other(format!("clumps: {e}"))
}

/// Groups for the `[clumps.form]` rule: particles are visited in a seeded random order; each
/// one not yet in a group starts a group that grows breadth-first over touching neighbours
/// (gap <= gap_tolerance x smaller radius) up to `max_members`; groups are kept until about
/// `fraction` of the particles are in groups. Singletons are not clumps.
pub fn rule_groups<M: ContactLaw>(world: &World<M>, rule: &ClumpFormSpec) -> Vec<Vec<u64>> {
    let p = &world.particles;
    let n = p.len();
    let taken_by_clump = |i: usize| world.clumps.as_ref().is_some_and(|c| c.is_member(i));
    let pairs = candidate_pairs(p, &world.alive, rule.gap_tolerance, |i, j| {
        taken_by_clump(i) || taken_by_clump(j)
    });
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j) in &pairs {
        adj[i].push(j);
        adj[j].push(i);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(rule.seed);
    // visit in id order shuffled by the seed, so the result does not depend on the memory order
    let mut visit: Vec<usize> = (0..n)
        .filter(|&i| world.alive[i] && !taken_by_clump(i))
        .collect();
    visit.sort_unstable_by_key(|&i| p.id[i]);
    for k in (1..visit.len()).rev() {
        let j = rng.gen_range(0..=k);
        visit.swap(k, j);
    }
    let target = (rule.fraction * visit.len() as f64).round() as usize;
    let mut used = vec![false; n];
    let mut groups = Vec::new();
    let mut in_groups = 0;
    for &s in &visit {
        if in_groups >= target {
            break;
        }
        if used[s] {
            continue;
        }
        let mut g = vec![s];
        used[s] = true;
        let mut head = 0;
        while head < g.len() && g.len() < rule.max_members {
            let a = g[head];
            head += 1;
            let mut nb: Vec<usize> = adj[a].iter().copied().filter(|&b| !used[b]).collect();
            nb.sort_unstable_by_key(|&b| p.id[b]);
            for b in nb {
                if g.len() >= rule.max_members {
                    break;
                }
                used[b] = true;
                g.push(b);
            }
        }
        if g.len() >= 2 {
            in_groups += g.len();
            groups.push(g.iter().map(|&i| p.id[i]).collect());
        } else {
            used[s] = false;
        }
    }
    groups
}

/// Forms the clumps of the `[clumps.form]` rule, if the scene has one (at the gate opening).
pub fn form_by_rule<M: ContactLaw>(setup: &Setup, world: &mut World<M>) -> Result<usize> {
    let Some(c) = &setup.clumps else { return Ok(0) };
    let Some(rule) = &c.spec.form else {
        return Ok(0);
    };
    let groups = rule_groups(world, rule);
    form_clumps(world, &groups, c.method).map_err(clump_err)?;
    Ok(groups.len())
}

/// Member ids of every clump of a world, in clump order.
pub fn groups_of<M: ContactLaw>(world: &World<M>) -> Vec<Vec<u64>> {
    world
        .clumps
        .as_ref()
        .map(|c| {
            c.clumps
                .iter()
                .map(|k| k.members.iter().map(|m| m.id).collect())
                .collect()
        })
        .unwrap_or_default()
}

/// The clump file that goes with a packing: `X.csv` -> `X.clumps.csv`.
pub fn clumps_path(packing: &Path) -> PathBuf {
    let stem = packing
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("packing");
    packing.with_file_name(format!("{stem}.clumps.csv"))
}

pub const CLUMPS_HEADER: &str = "clump,id";

/// Writes the groups as `clump,id` rows (one per member), atomically.
pub fn write_groups(path: &Path, groups: &[Vec<u64>]) -> Result<()> {
    let mut s = String::from(CLUMPS_HEADER);
    s.push('\n');
    for (k, g) in groups.iter().enumerate() {
        for id in g {
            let _ = writeln!(s, "{k},{id}");
        }
    }
    crate::io::atomic::write_atomic(path, s.as_bytes())?;
    Ok(())
}

/// Reads `clump,id` rows; errors name the file and line.
pub fn read_groups(path: &Path) -> Result<Vec<Vec<u64>>> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::io::IoError::os(path, e))?;
    let bad = |line: usize, m: String| Error::Other(format!("{}:{line}: {m}", path.display()));
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == CLUMPS_HEADER => {}
        other => {
            return Err(bad(
                1,
                format!(
                    "expected the header `{CLUMPS_HEADER}`, got {:?}",
                    other.map(|o| o.1)
                ),
            ));
        }
    }
    let mut by: HashMap<u64, Vec<u64>> = HashMap::new();
    let mut order = Vec::new();
    for (i, l) in lines {
        let l = l.trim();
        if l.is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != 2 {
            return Err(bad(
                i + 1,
                format!("expected 2 fields `clump,id`, got {}", f.len()),
            ));
        }
        let k: u64 = f[0].parse().map_err(|_| {
            bad(
                i + 1,
                format!("clump: expected an unsigned integer, got {:?}", f[0]),
            )
        })?;
        let id: u64 = f[1].parse().map_err(|_| {
            bad(
                i + 1,
                format!("id: expected an unsigned integer, got {:?}", f[1]),
            )
        })?;
        by.entry(k).or_insert_with(|| {
            order.push(k);
            Vec::new()
        });
        by.get_mut(&k).expect("inserted").push(id);
    }
    Ok(order
        .into_iter()
        .map(|k| by.remove(&k).unwrap_or_default())
        .collect())
}
