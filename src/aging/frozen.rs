//! The aged state frozen at the gate opening, for the peers (which cannot run the kinetics).
//!
//! [`freeze`] makes, from a scene with aging effects and a packing, exactly what
//! [`crate::run::native::discharge`] makes at the gate opening: every pair in contact bonded
//! (`[bonds]`, strength scatter drawn in the order of the pair ids), each bond's strength
//! multiplied by f_e N_f/N_d0 at the scene's elapsed time, and the clumps of the hydrated
//! particles (bonds inside a clump dropped); see [`super::apply`] and `docs/model.md` §10–§11.
//! It returns that state as data: the bonded pairs with each bond's constants, the clump
//! groups, and the scene *without* kinetics (no `flocculation`/`hydration` effects, no
//! `[aging]`; a `clumps` effect holding the groups, no formation rule). With it
//!
//! * [`FrozenState::discharge`] runs the native discharge from that very state, with no
//!   kinetics during the discharge: no re-formation of broken bonds, fixed clump membership;
//! * [`FrozenState::write_deck`] writes the peer deck with exactly those bonds (per-bond
//!   stiffnesses and adhesions) and clumps.
//!
//! The native run of the aging scene with `reform = false` is the same computation as
//! [`FrozenState::discharge`] (the kinetics act only at the gate opening then).

use super::apply::{apply_at_gate, Applied};
use crate::bodies::MassMethod;
use crate::engine::bonds::Bond;
use crate::error::{Error, Result};
use crate::io::packing::PackedParticle;
use crate::laws::parallel_bond::{BondParams, BondState, YadeBond};
use crate::laws::ContactLaw;
use crate::peers::bodies::{peer_bond, PeerBonds};
use crate::peers::{DeckFiles, Engine};
use crate::run::dispatch::{dispatch, WithLaw};
use crate::run::native::{build_world_with, discharge, spheres_from_packing, DischargeRun};
use crate::run::RunOptions;
use crate::scene::bonds_schema::{ClumpsSpec, MassMethodSpec};
use crate::scene::bonds_setup::ClumpsSetup;
use crate::scene::{Effect, Setup};
use std::collections::HashMap;
use std::path::Path;

/// One bond of the frozen state: the pair's ids (as the engine made it) and its constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrozenBond {
    pub a: u64,
    pub b: u64,
    /// Potyondy–Cundall parameters, strengths already multiplied by f_e N_f/N_d0.
    pub params: BondParams,
    /// Constants of the YADE-compatible law (adhesions = strengths x A).
    pub yade: YadeBond,
}

/// The aged state at the gate opening, and the scene that runs it without kinetics.
#[derive(Debug, Clone)]
pub struct FrozenState {
    /// The scene without kinetics (module doc).
    pub setup: Setup,
    /// Bonds in effect at the gate opening, sorted by (a, b).
    pub bonds: Vec<FrozenBond>,
    /// Member ids of every clump (hydration clumps, and any clumps of the packing or of a
    /// `[clumps.form]` rule), in the engine's clump order.
    pub groups: Vec<Vec<u64>>,
    /// The aging state that was applied (elapsed time, N_f/N_d0, alpha, counts).
    pub applied: Applied,
}

/// The scene without kinetics that holds a frozen state (module doc).
fn frozen_setup(setup: &Setup, has_groups: bool) -> Setup {
    let mut s = setup.clone();
    let clumps = match &setup.clumps {
        Some(c) => {
            let mut c = c.clone();
            c.spec.form = None; // the formed clumps are among the frozen groups
            Some(c)
        }
        None if has_groups => Some(ClumpsSetup {
            // as apply_at_gate: the sum of the members without a [clumps] section
            spec: ClumpsSpec {
                mass_properties: MassMethodSpec::Sum,
                resolution: 40,
                samples: 1_000_000,
                seed: 1,
                templates: Vec::new(),
                form: None,
            },
            method: MassMethod::Sum,
            templates: Vec::new(),
        }),
        None => None,
    };
    for sc in [&mut s.scene, &mut s.loaded.scene] {
        sc.effects
            .retain(|e| !matches!(e, Effect::Flocculation | Effect::Hydration));
        sc.aging = None;
        if clumps.is_some() && !sc.effects.contains(&Effect::Clumps) {
            sc.effects.push(Effect::Clumps);
        }
        sc.clumps = clumps.as_ref().map(|c| c.spec.clone());
    }
    s.clumps = clumps;
    s.hash = format!("{}-frozen", setup.hash);
    s
}

/// Freezes the aged state of `setup` (a scene with aging effects and bonds) on `packing` (with
/// the clump groups of the packing, if any) at the gate opening; see the module doc.
pub fn freeze(
    setup: &Setup,
    packing: &[PackedParticle],
    groups: &[Vec<u64>],
) -> Result<FrozenState> {
    if !(setup.has(Effect::Flocculation) || setup.has(Effect::Hydration)) {
        return Err(Error::Other(format!(
            "{}: nothing to freeze: the scene has no aging effects (flocculation, hydration)",
            setup.loaded.path.display()
        )));
    }
    if !setup.has(Effect::Bonds) {
        return Err(Error::Other(format!(
            "{}: the frozen state needs the bonds effect ([bonds]): flocculation acts on the bonds",
            setup.loaded.path.display()
        )));
    }
    if packing.is_empty() {
        return Err(Error::Other("the packing has no particles".into()));
    }
    struct Job<'a> {
        setup: &'a Setup,
        packing: &'a [PackedParticle],
        groups: &'a [Vec<u64>],
    }
    impl WithLaw for Job<'_> {
        type Out = Result<(Vec<FrozenBond>, Vec<Vec<u64>>, Applied)>;
        fn run<M: ContactLaw>(self, law: M) -> Self::Out {
            let spheres = spheres_from_packing(self.setup, self.packing);
            let mut world = build_world_with(self.setup, law, &spheres, self.groups)?;
            // the gate opening of run::native::discharge, without its first step
            world.open_gate();
            crate::run::bodies::form_by_rule(self.setup, &mut world)?;
            let applied = apply_at_gate(self.setup, &mut world)?
                .ok_or_else(|| Error::Other("freeze: no aging state".into()))?;
            let mut bonds: Vec<FrozenBond> = world
                .bonds
                .as_ref()
                .map(|b| {
                    b.bonds
                        .iter()
                        .map(|x| FrozenBond {
                            a: x.id_i,
                            b: x.id_j,
                            params: x.params,
                            yade: x.yade,
                        })
                        .collect()
                })
                .unwrap_or_default();
            bonds.sort_by_key(|x| (x.a, x.b));
            Ok((bonds, crate::run::bodies::groups_of(&world), applied))
        }
    }
    let (bonds, groups, applied) = dispatch(
        setup,
        Job {
            setup,
            packing,
            groups,
        },
    )?;
    Ok(FrozenState {
        setup: frozen_setup(setup, !groups.is_empty()),
        bonds,
        groups,
        applied,
    })
}

impl FrozenState {
    /// The native discharge from `packing` (the one frozen) with this state and no kinetics.
    /// Fails if the packing has a contact that is neither bonded nor inside a clump (then it is
    /// not the packing of this state).
    pub fn discharge(&self, packing: &[PackedParticle], opts: &RunOptions) -> Result<DischargeRun> {
        struct Job<'a> {
            f: &'a FrozenState,
            packing: &'a [PackedParticle],
            opts: &'a RunOptions,
        }
        impl WithLaw for Job<'_> {
            type Out = Result<DischargeRun>;
            fn run<M: ContactLaw>(self, law: M) -> Self::Out {
                let f = self.f;
                let spheres = spheres_from_packing(&f.setup, self.packing);
                let mut world = build_world_with(&f.setup, law, &spheres, &f.groups)?;
                let index: HashMap<u64, usize> = world
                    .particles
                    .id
                    .iter()
                    .enumerate()
                    .map(|(i, &id)| (id, i))
                    .collect();
                let set = world
                    .bonds
                    .as_mut()
                    .ok_or_else(|| Error::Other("frozen state: the scene has no [bonds]".into()))?;
                for x in &f.bonds {
                    let (Some(&i), Some(&j)) = (index.get(&x.a), index.get(&x.b)) else {
                        return Err(Error::Other(format!(
                            "frozen state: bonded pair ({}, {}) is not in the packing",
                            x.a, x.b
                        )));
                    };
                    set.bonds.push(Bond {
                        i: i as u32,
                        j: j as u32,
                        id_i: x.a,
                        id_j: x.b,
                        params: x.params,
                        yade: x.yade,
                        state: BondState::default(),
                    });
                }
                if set.excludes_pairs() {
                    set.release_pending = true; // the bonded pairs leave the neighbour list
                }
                world.rebuild();
                // every contact of the packing is bonded or inside a clump: nothing new to bond
                let extra = world.form_bonds();
                if extra > 0 {
                    return Err(Error::Other(format!(
                        "frozen state: {extra} contacts of the packing are neither bonded nor in a clump (not the packing that was frozen?)"
                    )));
                }
                discharge(&mut world, &f.setup, self.opts, &mut None)
            }
        }
        if packing.is_empty() {
            return Err(Error::Other("the packing has no particles".into()));
        }
        dispatch(
            &self.setup,
            Job {
                f: self,
                packing,
                opts,
            },
        )
    }

    /// The bonds for a peer deck (per-bond constants, `crate::peers::bodies`).
    pub fn peer_bonds(&self) -> Option<PeerBonds> {
        let b = self.setup.bonds.as_ref()?;
        let pp = self
            .setup
            .props
            .pair(self.setup.particle_material, self.setup.particle_material);
        Some(PeerBonds {
            mode: b.spec.mode,
            list: self
                .bonds
                .iter()
                .map(|x| peer_bond(b.spec.mode, x.a, x.b, &x.params, &x.yade))
                .collect(),
            kn: pp.kn,
            kt: pp.kt,
        })
    }

    /// Writes the deck of `engine` with exactly this state's bonds and clumps, from `packing`.
    pub fn write_deck(
        &self,
        engine: Engine,
        packing: &[PackedParticle],
        dir: &Path,
    ) -> Result<DeckFiles> {
        let bonds = self
            .peer_bonds()
            .ok_or_else(|| Error::Other("frozen state: the scene has no [bonds]".into()))?;
        crate::run::peer::write_deck_given_bonds(
            &self.setup,
            engine,
            Some(packing),
            &self.groups,
            bonds,
            dir,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::bonds::strength_factors;
    use glam::DVec3;

    fn setup_of(path: &str) -> Setup {
        let l = crate::scene::load_scene(Path::new(path)).expect("scene");
        Setup::new(&l).expect("setup")
    }

    /// Three spheres in the outlet, two contacts (slight overlaps).
    fn column() -> Vec<PackedParticle> {
        (0..3)
            .map(|k| PackedParticle {
                id: k + 1,
                pos: DVec3::new(0.0, 0.0, 0.01 + k as f64 * (0.005 - 1e-5)),
                radius: 0.0025,
                material: 0,
            })
            .collect()
    }

    #[test]
    fn frozen_bonds_carry_the_aged_strength_and_the_scene_loses_its_kinetics() {
        let s = setup_of("reference_inputs/aging_frozen_small.toml");
        let f = freeze(&s, &column(), &[]).expect("freeze");
        let factor = f.applied.strength_factor;
        assert!((factor - 0.1 * f.applied.flocculated_fraction).abs() < 1e-12);
        assert_eq!(f.bonds.len(), 2);
        assert!(f.groups.is_empty(), "no particle hydrated among 3");
        let b = s.bonds.as_ref().expect("bonds");
        let k = strength_factors(b.spec.scatter.as_ref().expect("scatter"), 2);
        for (x, kk) in f.bonds.iter().zip(&k) {
            let want = b.spec.sigma_c * kk * factor;
            assert!((x.params.sigma_c - want).abs() < 1e-9 * want);
            // the YADE-compatible law reads the adhesion: it carries the aged strength too
            assert!((x.yade.a_n - want * x.params.area).abs() < 1e-9 * x.yade.a_n);
        }
        let pb = f.peer_bonds().expect("peer bonds");
        assert_eq!(pb.list.len(), 2);
        assert_eq!(pb.list[0].a_n, f.bonds[0].yade.a_n);
        assert!(!f.setup.has(Effect::Flocculation) && !f.setup.has(Effect::Hydration));
        assert!(f.setup.scene.aging.is_none());
        assert!(crate::peers::convert::unsupported(&f.setup).is_none());
    }

    #[test]
    fn bad_inputs_are_errors() {
        // no aging effects
        let s = setup_of("reference_inputs/vfunnel_bonded.toml");
        assert!(freeze(&s, &column(), &[]).is_err());
        let s = setup_of("reference_inputs/aging_frozen_small.toml");
        assert!(freeze(&s, &[], &[]).is_err());
        // a packing that is not the frozen one: an unbonded contact, an unknown bonded id
        let f = freeze(&s, &column(), &[]).expect("freeze");
        let mut other = column();
        other.push(PackedParticle {
            id: 4,
            pos: DVec3::new(0.0, 0.0, 0.01 + 3.0 * (0.005 - 1e-5)),
            radius: 0.0025,
            material: 0,
        });
        let opts = RunOptions {
            quiet: true,
            ..Default::default()
        };
        assert!(f.discharge(&other, &opts).is_err());
        assert!(f.discharge(&column()[..2], &opts).is_err());
        assert!(f.discharge(&[], &opts).is_err());
    }
}
