//! Bonds in the engine: the list of bonded pairs, the bond stage of the step (after the
//! contact forces), bond formation, and the bookkeeping across neighbour-list rebuilds.
//! The force law is [`crate::laws::parallel_bond`].
//!
//! In the Potyondy–Cundall mode the bond acts in parallel with the pair's ordinary contact,
//! which stays in the neighbour list. In the YADE-compatible mode the bond replaces the
//! contact: bonded pairs are kept out of the neighbour list ([`BondFilter`]) while the bond
//! exists, and when it is gone the list is rebuilt at the next step, so the pair is back on its
//! contact law one step later (as YADE's collider re-creates an erased interaction).

use super::neighbour::PairFilter;
use super::particles::Particles;
use crate::laws::parallel_bond::{
    potyondy_cundall, potyondy_cundall_energy, yade_cohesive, yade_energy, BondForce,
    BondKinematics, BondOutcome, BondParams, BondState, Failure, YadeBond,
};
use crate::scene::bonds_schema::{BondModeSpec, BondsSpec, ScatterKind, ScatterSpec};
use rand::{Rng, SeedableRng};
use std::collections::HashSet;

/// One bonded pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bond {
    /// Particle indices (change at rebuilds).
    pub i: u32,
    pub j: u32,
    /// Particle ids (stable).
    pub id_i: u64,
    pub id_j: u64,
    pub params: BondParams,
    /// Constants of the YADE-compatible mode (unused in the P&C mode).
    pub yade: YadeBond,
    pub state: BondState,
}

/// A bond that broke (or, in the YADE mode, lost its cohesion).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BrokenBond {
    pub id_i: u64,
    pub id_j: u64,
    /// Simulated time (s).
    pub time: f64,
    pub failure: Failure,
}

/// Constants the YADE mode takes from the contact law of a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairContact {
    /// Linear contact stiffnesses (N/m) and friction coefficient.
    pub kn: f64,
    pub kt: f64,
    pub mu: f64,
}

/// The bonds of a world.
#[derive(Debug, Clone)]
pub struct BondSet {
    pub mode: BondModeSpec,
    pub bonds: Vec<Bond>,
    pub broken: Vec<BrokenBond>,
    /// Scene parameters for bonds formed by [`crate::engine::World::form_bonds`].
    pub spec: BondsSpec,
    /// YADE mode: a pair left the bond list and must rejoin the neighbour list.
    pub release_pending: bool,
    // filter buffers (YADE mode): sorted partner lists by particle index, CSR
    part_row: Vec<u32>,
    part: Vec<u32>,
}

/// Excludes bonded pairs (YADE mode; indices before the rebuild).
pub struct BondFilter<'a> {
    row: &'a [u32],
    part: &'a [u32],
}

impl PairFilter for BondFilter<'_> {
    #[inline]
    fn excluded(&self, i: u32, j: u32) -> bool {
        let i = i as usize;
        if i + 1 >= self.row.len() {
            return false;
        }
        self.part[self.row[i] as usize..self.row[i + 1] as usize].contains(&j)
    }
}

/// Strength factors of `n` bonds (mean 1), seeded; see [`ScatterSpec`].
pub fn strength_factors(s: &ScatterSpec, n: usize) -> Vec<f64> {
    use statrs::distribution::{Normal, Weibull};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s.seed);
    let cov = s.cov.unwrap_or(0.0);
    match s.distribution {
        ScatterKind::Normal => {
            if cov == 0.0 {
                return vec![1.0; n];
            }
            let d = Normal::new(1.0, cov).expect("cov checked in load");
            (0..n)
                .map(|_| loop {
                    let x: f64 = rng.sample(d);
                    if x > 0.0 {
                        break x;
                    }
                })
                .collect()
        }
        ScatterKind::Uniform => {
            let a = 3f64.sqrt() * cov;
            (0..n).map(|_| rng.gen_range(1.0 - a..=1.0 + a)).collect()
        }
        ScatterKind::Weibull => {
            let m = s.modulus.unwrap_or(1.0);
            // mean of Weibull(shape m, scale lambda) = lambda Gamma(1 + 1/m)
            let scale = 1.0 / statrs::function::gamma::gamma(1.0 + 1.0 / m);
            let d = Weibull::new(m, scale).expect("modulus checked in load");
            (0..n).map(|_| rng.sample(d)).collect()
        }
    }
}

impl BondSet {
    pub fn new(spec: BondsSpec) -> Self {
        BondSet {
            mode: spec.mode,
            bonds: Vec::new(),
            broken: Vec::new(),
            spec,
            release_pending: false,
            part_row: Vec::new(),
            part: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.bonds.len()
    }
    pub fn is_empty(&self) -> bool {
        self.bonds.is_empty()
    }

    /// True if bonded pairs must be kept out of the neighbour list.
    pub fn excludes_pairs(&self) -> bool {
        self.mode == BondModeSpec::YadeCompatible
    }

    /// Builds the partner lists of the current indices for [`Self::filter`].
    pub fn prepare_filter(&mut self, n: usize) {
        self.part_row.clear();
        self.part_row.resize(n + 1, 0);
        for b in &self.bonds {
            self.part_row[b.i as usize + 1] += 1;
            self.part_row[b.j as usize + 1] += 1;
        }
        for k in 0..n {
            self.part_row[k + 1] += self.part_row[k];
        }
        self.part.clear();
        self.part.resize(self.part_row[n] as usize, 0);
        let mut fill = self.part_row.clone();
        for b in &self.bonds {
            self.part[fill[b.i as usize] as usize] = b.j;
            fill[b.i as usize] += 1;
            self.part[fill[b.j as usize] as usize] = b.i;
            fill[b.j as usize] += 1;
        }
    }

    pub fn filter(&self) -> BondFilter<'_> {
        BondFilter {
            row: &self.part_row,
            part: &self.part,
        }
    }

    /// Adds bonds for the pairs (particle indices) with the scene constants and the strength
    /// factors (one per pair, in the given order; 1 without scatter). `contact(i, j)` gives the
    /// linear contact constants of a pair (YADE mode).
    pub fn add(
        &mut self,
        p: &Particles,
        pairs: &[(usize, usize)],
        factors: &[f64],
        contact: impl Fn(usize, usize) -> PairContact,
    ) {
        let s = &self.spec;
        for (k, &(i, j)) in pairs.iter().enumerate() {
            let f = factors.get(k).copied().unwrap_or(1.0);
            let params = BondParams::new(
                s.lambda,
                p.radius[i],
                p.radius[j],
                s.kn,
                s.ks,
                s.sigma_c * f,
                s.tau_c * f,
            );
            let pc = contact(i, j);
            self.bonds.push(Bond {
                i: i as u32,
                j: j as u32,
                id_i: p.id[i],
                id_j: p.id[j],
                params,
                yade: YadeBond::from_params(&params, pc.kn, pc.kt, pc.mu),
                state: BondState::default(),
            });
        }
        if self.excludes_pairs() {
            self.release_pending = true; // the new pairs leave the neighbour list
        }
    }

    /// The bond stage: evaluates every bond, applies its force and torques, removes broken
    /// bonds (logged in `broken` at `time`).
    pub fn forces(&mut self, p: &mut Particles, dt: f64, time: f64) {
        let yade = self.mode == BondModeSpec::YadeCompatible;
        let mut k = 0;
        while k < self.bonds.len() {
            let b = &mut self.bonds[k];
            let (i, j) = (b.i as usize, b.j as usize);
            let d = p.pos[i] - p.pos[j];
            let dist = d.length();
            let delta = p.radius[i] + p.radius[j] - dist;
            let kin = BondKinematics {
                n: d / dist,
                delta,
                v_rel: p.vel[i] - p.vel[j],
                omega_i: p.omega[i],
                omega_j: p.omega[j],
                c_i: p.radius[i] - 0.5 * delta,
                c_j: p.radius[j] - 0.5 * delta,
            };
            let out = if yade {
                yade_cohesive(&b.yade, &mut b.state, &kin, dt)
            } else {
                potyondy_cundall(&b.params, &mut b.state, &kin, dt)
            };
            let apply = |p: &mut Particles, f: BondForce| {
                p.force[i] += f.force_i;
                p.force[j] -= f.force_i;
                p.torque[i] += f.torque_i;
                p.torque[j] += f.torque_j;
            };
            match out {
                BondOutcome::Intact(f) => {
                    apply(p, f);
                    k += 1;
                }
                BondOutcome::CohesionLost(f) => {
                    self.broken.push(BrokenBond {
                        id_i: b.id_i,
                        id_j: b.id_j,
                        time,
                        failure: Failure::Shear,
                    });
                    apply(p, f);
                    k += 1;
                }
                BondOutcome::Broken(failure) => {
                    self.broken.push(BrokenBond {
                        id_i: b.id_i,
                        id_j: b.id_j,
                        time,
                        failure,
                    });
                    self.bonds.swap_remove(k);
                    self.release_pending |= yade;
                }
                BondOutcome::Separated => {
                    self.bonds.swap_remove(k);
                    self.release_pending = true;
                }
            }
        }
    }

    /// Elastic energy stored in the bonds (J).
    pub fn energy(&self, p: &Particles) -> f64 {
        let yade = self.mode == BondModeSpec::YadeCompatible;
        self.bonds
            .iter()
            .map(|b| {
                if yade {
                    let (i, j) = (b.i as usize, b.j as usize);
                    let delta = p.radius[i] + p.radius[j] - (p.pos[i] - p.pos[j]).length();
                    yade_energy(&b.yade, &b.state, delta)
                } else {
                    potyondy_cundall_energy(&b.params, &b.state)
                }
            })
            .sum()
    }

    /// Carries the indices through a rebuild (`order`: new -> old); bonds of removed
    /// (discharged) particles are dropped.
    pub fn remap(&mut self, order: &[u32], n_old: usize) {
        let mut new_of_old = vec![u32::MAX; n_old];
        for (new, &old) in order.iter().enumerate() {
            new_of_old[old as usize] = new as u32;
        }
        self.bonds.retain_mut(|b| {
            b.i = new_of_old[b.i as usize];
            b.j = new_of_old[b.j as usize];
            b.i != u32::MAX && b.j != u32::MAX
        });
        // follow the particles' cell order, so the bond stage walks memory forwards (the
        // sort is stable and keyed on indices: deterministic)
        self.bonds.sort_by_key(|b| (b.i.min(b.j), b.i.max(b.j)));
    }

    /// Removes bonds whose two particles are in the same group (`group(i)`, u32::MAX = none).
    pub fn drop_internal(&mut self, group: impl Fn(usize) -> u32) {
        self.bonds.retain(|b| {
            let g = group(b.i as usize);
            g == u32::MAX || g != group(b.j as usize)
        });
    }

    /// Ids of the bonded pairs (smaller id first), sorted.
    pub fn pairs(&self) -> Vec<(u64, u64)> {
        let mut v: Vec<(u64, u64)> = self
            .bonds
            .iter()
            .map(|b| (b.id_i.min(b.id_j), b.id_i.max(b.id_j)))
            .collect();
        v.sort_unstable();
        v
    }
}

/// Pairs (indices, i != j) with gap = |x_i - x_j| - r_i - r_j <= `tol` min(r_i, r_j), among
/// `keep`-ed particles, sorted by their ids (smaller id first) so that the strength factors
/// drawn in this order do not depend on the particle order. `skip(i, j)` excludes pairs
/// (members of one clump, pairs already bonded).
pub fn candidate_pairs(
    p: &Particles,
    keep: &[bool],
    tol: f64,
    skip: impl Fn(usize, usize) -> bool,
) -> Vec<(usize, usize)> {
    let n = p.len();
    let rmax = p.max_radius();
    // a cell search on a copy (the real list is untouched): cut-off r_i + r_j + tol r_max
    let mut q = p.clone();
    let mut nl = super::neighbour::NeighbourList::<()>::new((tol * rmax).max(1e-12 * rmax));
    let keep_all = vec![true; n];
    nl.rebuild(&mut q, &keep_all, None);
    let order = nl.order.clone();
    let mut out: Vec<(u64, u64, usize, usize)> = Vec::new();
    for a in 0..q.len() {
        for k in nl.row[a] as usize..nl.row[a + 1] as usize {
            let b = nl.nbr[k] as usize;
            let (i, j) = (order[a] as usize, order[b] as usize);
            if !(keep[i] && keep[j]) || skip(i, j) {
                continue;
            }
            let gap = (p.pos[i] - p.pos[j]).length() - p.radius[i] - p.radius[j];
            if gap <= tol * p.radius[i].min(p.radius[j]) {
                let (ia, ib) = (p.id[i], p.id[j]);
                let (lo, hi) = if ia < ib { (i, j) } else { (j, i) };
                out.push((ia.min(ib), ia.max(ib), lo, hi));
            }
        }
    }
    out.sort_unstable_by_key(|t| (t.0, t.1));
    out.dedup_by_key(|t| (t.0, t.1));
    out.into_iter().map(|t| (t.2, t.3)).collect()
}

/// Ids of already bonded pairs, for `skip` in [`candidate_pairs`].
pub fn bonded_set(b: &BondSet) -> HashSet<(u64, u64)> {
    b.pairs().into_iter().collect()
}

impl<M: crate::laws::ContactLaw> super::world::World<M> {
    /// Bonds every pair within the scene's gap tolerance (`[bonds]`, see [`BondSet::spec`])
    /// that is not bonded yet and not inside one clump; returns how many were made. The
    /// strength factors are drawn in the order of the pairs' ids.
    pub fn form_bonds(&mut self) -> usize {
        let Some(set) = self.bonds.as_ref() else {
            return 0;
        };
        let existing = bonded_set(set);
        let tol = set.spec.gap_tolerance;
        let clumps = self.clumps.as_ref();
        let p = &self.particles;
        let pairs = candidate_pairs(p, &self.alive, tol, |i, j| {
            let key = (p.id[i].min(p.id[j]), p.id[i].max(p.id[j]));
            existing.contains(&key)
                || clumps.is_some_and(|c| c.clump_of(i).is_some() && c.clump_of(i) == c.clump_of(j))
        });
        let factors = match &set.spec.scatter {
            Some(s) => strength_factors(s, pairs.len()),
            None => Vec::new(),
        };
        let props = &self.props;
        let mats = &p.material;
        let set = self.bonds.as_mut().expect("checked above");
        set.add(p, &pairs, &factors, |i, j| {
            let pp = props.pair(mats[i] as usize, mats[j] as usize);
            PairContact {
                kn: pp.kn,
                kt: pp.kt,
                mu: pp.mu,
            }
        });
        // (a new bond carries no force yet, so the forces of this step stand; in the YADE
        // mode the bonded pairs leave the neighbour list now)
        if set.excludes_pairs() {
            self.rebuild();
        }
        pairs.len()
    }
}
