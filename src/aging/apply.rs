//! The aging state of a scene at its elapsed time, applied to the engine at the gate opening,
//! and the re-formation of flocculation bonds at rest during the discharge.
//!
//! - Flocculation (reversible): every bond made at the gate opening carries the force
//!   F_b = f_e · F_ave · N_f(t)/N_d0, with F_ave the strength of a fully flocculated bond
//!   (`[bonds]` sigma_c and tau_c times the bond area); the bond's strengths are scaled by
//!   f_e · N_f/N_d0. A bond broken by the flow re-forms between particles that stay in contact
//!   at rest, its strength growing again from zero by the same law of the rest time.
//! - Hydration (irreversible): N_h = round(N c_h alpha) hydrated particles, drawn with a seed;
//!   each joins the particles it touches into a rigid clump (overlapping groups merge). Those
//!   hydrated before the last re-mix are released for good and never re-clump; only the
//!   increment since then forms clumps.
//!
//! See `docs/model.md` for the equations and their sources.

use super::activation::Binder;
use super::equivalent_age::TemperatureHistory;
use super::flocculation::{AnyFlocculationLaw, FlocculationLaw, LinearBuildUp, Perikinetic};
use super::history::{state_at, AgingModel, AgingState, Event, History};
use super::hydration::{AnyHydrationLaw, ExponentialThreeParam, NucleationGrowth};
use crate::engine::bonds::{bonded_set, candidate_pairs, PairContact};
use crate::engine::World;
use crate::error::{Error, Result};
use crate::laws::ContactLaw;
use crate::scene::aging_schema::{AgingSpec, FlocculationLawKind, HydrationLawKind};
use crate::scene::{Effect, Setup};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use std::collections::HashMap;

fn err(e: impl std::fmt::Display) -> Error {
    Error::Other(format!("[aging]: {e}"))
}

/// The kinetics model of an `[aging]` section.
pub fn model_of(spec: &AgingSpec) -> Result<AgingModel<AnyHydrationLaw, AnyFlocculationLaw>> {
    let temperature = match &spec.temperature_table {
        Some(t) => TemperatureHistory::table(t.time.clone(), t.kelvin.clone()).map_err(err)?,
        None => TemperatureHistory::Constant(spec.temperature),
    };
    temperature.validate().map_err(err)?;
    let b = &spec.binder;
    let binder = Binder {
        p_c3a: b.p_c3a,
        p_c4af: b.p_c4af,
        blaine: b.blaine,
        p_fa: b.p_fa,
        p_fa_cao: b.p_fa_cao,
        p_slag: b.p_slag,
    };
    let activation_energy = match spec.activation_energy {
        Some(e) => e,
        None => binder.activation_energy().map_err(err)?,
    };
    let h = &spec.hydration;
    let hydration = match h.law {
        HydrationLawKind::NucleationGrowth => match (h.a, h.b) {
            (Some(a), Some(bb)) => {
                AnyHydrationLaw::NucleationGrowth(NucleationGrowth::new(a, bb).map_err(err)?)
            }
            (None, None) => AnyHydrationLaw::NucleationGrowth(NucleationGrowth::default()),
            _ => return Err(err("hydration: give both a and b, or neither (defaults)")),
        },
        HydrationLawKind::Exponential => {
            let d = ExponentialThreeParam::illustrative_opc();
            AnyHydrationLaw::ExponentialThreeParam(
                ExponentialThreeParam::new(
                    h.alpha_u.unwrap_or(d.alpha_u),
                    h.tau.unwrap_or(d.tau),
                    h.beta.unwrap_or(d.beta),
                )
                .map_err(err)?,
            )
        }
    };
    let f = &spec.flocculation;
    // the flocculation clock uses the material temperature at mixing
    let t_k = temperature.temperature_at(0.0);
    let flocculation = match f.law {
        FlocculationLawKind::Perikinetic => AnyFlocculationLaw::Perikinetic(match f.tau_f {
            Some(t) => Perikinetic::new(t).map_err(err)?,
            None => Perikinetic::from_mix(
                f.viscosity,
                t_k,
                f.binder_content,
                spec.binder.blaine,
                f.binder_density,
                f.tau_multiplier,
            )
            .map_err(err)?,
        }),
        FlocculationLawKind::Linear => AnyFlocculationLaw::LinearBuildUp(
            LinearBuildUp::new(
                f.rate
                    .ok_or_else(|| err("flocculation: the linear law needs rate (1/s)"))?,
            )
            .map_err(err)?,
        ),
    };
    Ok(AgingModel {
        temperature,
        activation_energy,
        t_ref: spec.t_ref,
        hydration,
        flocculation,
    })
}

/// The re-mixing events as a time line.
pub fn history_of(spec: &AgingSpec) -> History {
    let mut events: Vec<Event> = spec
        .remix
        .iter()
        .map(|r| Event::Remix {
            at: r.at,
            intensity: r.intensity,
        })
        .collect();
    events.sort_by(|a, b| match (a, b) {
        (Event::Remix { at: x, .. }, Event::Remix { at: y, .. }) => x.total_cmp(y),
        _ => std::cmp::Ordering::Equal,
    });
    History { events }
}

/// The aging state at the scene's elapsed time (None without aging effects).
pub fn state_of(setup: &Setup) -> Result<Option<AgingState>> {
    if !(setup.has(Effect::Flocculation) || setup.has(Effect::Hydration)) {
        return Ok(None);
    }
    let spec = setup.scene.aging.clone().unwrap_or_default();
    let model = model_of(&spec)?;
    let hist = history_of(&spec);
    Ok(Some(state_at(spec.elapsed, &hist, &model).map_err(err)?))
}

/// What was applied at the gate opening.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Applied {
    pub elapsed_s: f64,
    pub equivalent_age_s: f64,
    pub hydration_degree: f64,
    pub flocculated_fraction: f64,
    /// f_e N_f/N_d0: bond strength against a fully flocculated bond.
    pub strength_factor: f64,
    pub bonds: usize,
    pub hydrated_particles: usize,
    pub released_particles: usize,
    pub clumps: usize,
    pub clumped_particles: usize,
    /// Bonds re-formed at rest during the discharge.
    pub reformed_bonds: usize,
}

/// Applies the aging state to a world whose gate has just opened (bonds formed).
pub fn apply_at_gate<M: ContactLaw>(
    setup: &Setup,
    world: &mut World<M>,
) -> Result<Option<Applied>> {
    let Some(state) = state_of(setup)? else {
        return Ok(None);
    };
    let spec = setup.scene.aging.clone().unwrap_or_default();
    let mut a = Applied {
        elapsed_s: spec.elapsed,
        equivalent_age_s: state.equivalent_age,
        hydration_degree: state.hydration_degree,
        flocculated_fraction: state.flocculated_fraction,
        ..Default::default()
    };
    if setup.has(Effect::Flocculation) {
        let factor = spec.flocculation.f_e * state.flocculated_fraction;
        a.strength_factor = factor;
        if let Some(b) = world.bonds.as_mut() {
            for bond in b.bonds.iter_mut() {
                bond.params.sigma_c *= factor;
                bond.params.tau_c *= factor;
                // the YADE-compatible law reads its adhesions a = strength x A (laws::parallel_bond)
                bond.yade.a_n = bond.params.sigma_c * bond.params.area;
                bond.yade.a_s = bond.params.tau_c * bond.params.area;
            }
            a.bonds = b.bonds.len();
        }
    }
    if setup.has(Effect::Hydration) {
        let h = &spec.hydration;
        let n = world.particles.len();
        let released = state.released_hydrated_count(n, h.c_h);
        let active = state
            .active_hydrated_count(n, h.c_h)
            .min(n - released.min(n));
        // the draw: a seeded permutation of the particles by id; the first `released` were
        // hydrated before the last re-mix (free for good), the next `active` clump now
        let mut ids: Vec<u64> = world.particles.id.clone();
        ids.sort_unstable();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(h.seed ^ setup.seed().rotate_left(17));
        ids.shuffle(&mut rng);
        let released_ids: std::collections::HashSet<u64> =
            ids[..released.min(n)].iter().copied().collect();
        let hydrated: Vec<u64> = ids[released.min(n)..(released + active).min(n)].to_vec();
        a.hydrated_particles = hydrated.len();
        a.released_particles = released_ids.len();
        let groups = hydrate_groups(world, &hydrated, &released_ids);
        a.clumps = groups.len();
        a.clumped_particles = groups.iter().map(|g| g.len()).sum();
        if !groups.is_empty() {
            let method = setup
                .clumps
                .as_ref()
                .map(|c| c.method)
                .unwrap_or(crate::bodies::MassMethod::Sum);
            crate::engine::clumps::form_clumps(world, &groups, method)
                .map_err(|e| Error::Other(e.to_string()))?;
        }
    }
    Ok(Some(a))
}

/// Each hydrated particle with the particles it touches, overlapping groups merged
/// (union-find); released particles do not take part; groups of one are dropped. The touching
/// pairs come from a cell search of their own ([`candidate_pairs`], gap <= 0), not from the
/// neighbour list: in the YADE-compatible bond mode the bonded pairs (every contact at the gate
/// opening) are kept out of that list.
fn hydrate_groups<M: ContactLaw>(
    world: &World<M>,
    hydrated: &[u64],
    released: &std::collections::HashSet<u64>,
) -> Vec<Vec<u64>> {
    let p = &world.particles;
    let n = p.len();
    let index: HashMap<u64, usize> = (0..n).map(|i| (p.id[i], i)).collect();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let is_h: std::collections::HashSet<usize> = hydrated
        .iter()
        .filter_map(|id| index.get(id).copied())
        .collect();
    let mut in_group = vec![false; n];
    let clumps = world.clumps.as_ref();
    let pairs = candidate_pairs(p, &world.alive, 0.0, |i, j| {
        !(is_h.contains(&i) || is_h.contains(&j))
            || released.contains(&p.id[i])
            || released.contains(&p.id[j])
            // pairs inside one clump are not in the neighbour list either
            || clumps.is_some_and(|c| c.clump_of(i).is_some() && c.clump_of(i) == c.clump_of(j))
    });
    for (i, j) in pairs {
        let (a, b) = (find(&mut parent, i), find(&mut parent, j));
        if a != b {
            parent[a] = b;
        }
        in_group[i] = true;
        in_group[j] = true;
    }
    let mut groups: HashMap<usize, Vec<u64>> = HashMap::new();
    for (i, _) in in_group.iter().enumerate().filter(|(_, g)| **g) {
        let r = find(&mut parent, i);
        groups.entry(r).or_default().push(p.id[i]);
    }
    let mut out: Vec<Vec<u64>> = groups.into_values().filter(|g| g.len() > 1).collect();
    for g in out.iter_mut() {
        g.sort_unstable();
    }
    out.sort();
    out
}

/// Re-formation of flocculation bonds during the discharge (the aging stage of the step
/// pipeline, run every `reform_every` steps): pairs in contact, not bonded, whose relative
/// speed is below `rest_speed` get a bond whose strength then grows with its own rest
/// time by the flocculation law.
pub struct Reformer {
    law: AnyFlocculationLaw,
    f_e: f64,
    rest_speed: f64,
    every: u64,
    /// bond (smaller id, larger id) -> simulated time it formed, and its full strengths
    formed: HashMap<(u64, u64), (f64, f64, f64)>,
    pub reformed: usize,
}

impl Reformer {
    pub fn new(setup: &Setup) -> Result<Option<Reformer>> {
        if !setup.has(Effect::Flocculation) {
            return Ok(None);
        }
        let spec = setup.scene.aging.clone().unwrap_or_default();
        if !spec.flocculation.reform {
            return Ok(None);
        }
        Ok(Some(Reformer {
            law: model_of(&spec)?.flocculation,
            f_e: spec.flocculation.f_e,
            rest_speed: spec.flocculation.rest_speed,
            every: spec.flocculation.reform_every.max(1),
            formed: HashMap::new(),
            reformed: 0,
        }))
    }

    /// Called after each step; acts every `every` steps.
    pub fn after_step<M: ContactLaw>(&mut self, world: &mut World<M>) {
        if !world.steps.is_multiple_of(self.every) || world.bonds.is_none() {
            return;
        }
        let now = world.time;
        // grow the strengths of the re-formed bonds with their rest time
        let law = &self.law;
        let f_e = self.f_e;
        if let Some(b) = world.bonds.as_mut() {
            for bond in b.bonds.iter_mut() {
                let key = (bond.id_i.min(bond.id_j), bond.id_i.max(bond.id_j));
                if let Some(&(t0, s_full, t_full)) = self.formed.get(&key) {
                    let f = f_e * law.flocculated_fraction(now - t0);
                    bond.params.sigma_c = s_full * f;
                    bond.params.tau_c = t_full * f;
                    bond.yade.a_n = bond.params.sigma_c * bond.params.area;
                    bond.yade.a_s = bond.params.tau_c * bond.params.area;
                }
            }
        }
        // new bonds between particles at rest in contact
        let Some(set) = world.bonds.as_ref() else {
            return;
        };
        let existing = bonded_set(set);
        let v2 = self.rest_speed * self.rest_speed;
        let p = &world.particles;
        let clumps = world.clumps.as_ref();
        let pairs = candidate_pairs(p, &world.alive, 0.0, |i, j| {
            let key = (p.id[i].min(p.id[j]), p.id[i].max(p.id[j]));
            existing.contains(&key)
                || (p.vel[i] - p.vel[j]).length_squared() > v2
                || clumps.is_some_and(|c| c.clump_of(i).is_some() && c.clump_of(i) == c.clump_of(j))
        });
        if pairs.is_empty() {
            return;
        }
        let dt_pass = self.every as f64 * world.dt;
        let start = f_e * law.flocculated_fraction(dt_pass);
        let factors = vec![start; pairs.len()];
        let props = world.props.clone();
        let mats = p.material.clone();
        let keys: Vec<(u64, u64)> = pairs
            .iter()
            .map(|&(i, j)| (p.id[i].min(p.id[j]), p.id[i].max(p.id[j])))
            .collect();
        let set = world.bonds.as_mut().expect("checked above");
        let (s_full, t_full) = (set.spec.sigma_c, set.spec.tau_c);
        set.add(&world.particles, &pairs, &factors, |i, j| {
            let pp = props.pair(mats[i] as usize, mats[j] as usize);
            PairContact {
                kn: pp.kn,
                kt: pp.kt,
                mu: pp.mu,
            }
        });
        let excludes = set.excludes_pairs();
        for k in keys {
            self.formed.insert(k, (now - dt_pass, s_full, t_full));
        }
        self.reformed += pairs.len();
        if excludes {
            world.rebuild();
        }
    }
}
