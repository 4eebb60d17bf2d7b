//! Native runs: fill and settle with the gate closed, then discharge from a packing.

use super::dispatch::{dispatch, WithLaw};
use crate::engine::neighbour::MAX_ALLOWANCE;
use crate::engine::walls::WallSet;
use crate::engine::{Sphere, Watchdog, World};
use crate::error::{Error, Result};
use crate::io::packing::PackedParticle;
use crate::io::progress::Progress;
use crate::io::results::{thread_cpu_time, ExitRecord, Outcome, PhaseCost};
use crate::io::vtk::VtkSeries;
use crate::laws::ContactLaw;
use crate::scene::Setup;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::path::PathBuf;
use std::time::Instant;

/// Options that do not change the physics.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub quiet: bool,
    /// Write a VTK frame every this many simulated seconds into `vtk_dir`.
    pub vtk_every: Option<f64>,
    pub vtk_dir: Option<PathBuf>,
}

/// What a discharge produced.
#[derive(Debug, Clone)]
pub struct DischargeRun {
    /// The aging state applied at the gate opening (scenes with aging effects).
    pub aging: Option<crate::aging::apply::Applied>,
    pub exits: Vec<ExitRecord>,
    pub total_mass: f64,
    pub count: usize,
    pub outcome: Outcome,
    /// Simulated duration of the discharge (s).
    pub duration: f64,
    pub cost: PhaseCost,
    /// The code of the particle–particle contacts (native runs).
    pub pair_kernel: Option<&'static str>,
}

/// Insertion: one sphere per lattice site, lowest sites first, radius drawn from the size
/// classes by number fraction, position jittered within the free space of the site, at rest.
/// Deterministic for a seed (ChaCha8).
pub fn insertion_spheres(setup: &Setup) -> Vec<Sphere> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(setup.seed());
    let spacing = 2.0 * setup.r_site * setup.scene.particles.insertion_spacing; // bonds issue
    let density = setup.density();
    let mut out = Vec::with_capacity(setup.count);
    for (k, site) in setup.insertion_sites().iter().enumerate() {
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
        // free play around the site: neighbours are `spacing` apart, walls >= r_max away
        let play = 0.45 * (spacing - 2.0 * setup.r_site).max(0.0) + (setup.r_site - radius);
        let jitter = DVec3::new(
            rng.gen_range(-1.0..=1.0),
            rng.gen_range(-1.0..=1.0),
            rng.gen_range(-1.0..=1.0),
        ) * play;
        out.push(Sphere {
            id: k as u64 + 1,
            pos: *site + jitter,
            vel: DVec3::ZERO,
            omega: DVec3::ZERO,
            radius,
            density,
            material: setup.particle_material as u16,
        });
    }
    out
}

/// Spheres at rest from a packing.
pub fn spheres_from_packing(setup: &Setup, packing: &[PackedParticle]) -> Vec<Sphere> {
    packing
        .iter()
        .map(|p| Sphere {
            id: p.id,
            pos: p.pos,
            vel: DVec3::ZERO,
            omega: DVec3::ZERO,
            radius: p.radius,
            density: setup.scene.materials[p.material as usize].density,
            material: p.material,
        })
        .collect()
}

/// Builds the world for a law.
pub fn build_world<M: ContactLaw>(setup: &Setup, law: M, spheres: &[Sphere]) -> Result<World<M>> {
    build_world_with(setup, law, spheres, &[])
}

/// Builds the world for a law, with the bond stage if the scene has bonds and the clumps of
/// `groups` (member ids) (bonds issue).
pub fn build_world_with<M: ContactLaw>(
    setup: &Setup,
    law: M,
    spheres: &[Sphere],
    groups: &[Vec<u64>],
) -> Result<World<M>> {
    let mut particles = crate::engine::Particles::default();
    for s in spheres {
        particles.push(*s);
    }
    let walls = WallSet::new(
        setup.meshes.clone(),
        setup.mesh_is_gate.clone(),
        setup.planes.clone(),
        (2.0 * setup.r_max + setup.skin).max(1e-6),
        // a sphere's wall row reaches its radius + twice its allowance (at most
        // MAX_ALLOWANCE skin/2)
        setup.r_max + MAX_ALLOWANCE * setup.skin,
    )?;
    let mut world = World::new(
        particles,
        law,
        setup.props.clone(),
        walls,
        setup.gravity,
        setup.dt,
        setup.skin,
        setup.sink_z,
    );
    super::bodies::attach(setup, &mut world, groups)?;
    world
        .set_threads(setup.scene.parallel.threads)
        .map_err(|e| crate::error::Error::Other(format!("cannot start the worker thread: {e}")))?;
    let choice = (setup.scene.parallel.kernel.parse())
        .map_err(|e| crate::error::Error::Other(format!("parallel.kernel: {e}")))?;
    world
        .set_kernel(choice)
        .map_err(|e| crate::error::Error::Other(format!("parallel.kernel: {e}")))?;
    Ok(world)
}

/// `rebuilds`: (all, partial) neighbour-list rebuilds of the phase.
fn cost(steps: u64, particle_steps: f64, wall: f64, rebuilds: (u64, u64), cpu: f64) -> PhaseCost {
    PhaseCost {
        cpu_time_s: cpu,
        steps,
        wall_time_s: wall,
        particle_steps_per_s: if wall > 0.0 {
            particle_steps / wall
        } else {
            0.0
        },
        neighbour_rebuilds: rebuilds.0,
        partial_neighbour_rebuilds: rebuilds.1,
    }
}

/// Runs `duration` seconds with the gate closed.
pub fn settle<M: ContactLaw>(
    world: &mut World<M>,
    setup: &Setup,
    duration: f64,
    opts: &RunOptions,
    vtk: &mut Option<VtkSeries>,
) -> Result<PhaseCost> {
    let mut dog = Watchdog::new(&setup.scene.watchdog, world);
    let rebuilds0 = (world.nlist.rebuilds, world.nlist.partial_rebuild_count());
    let steps = (duration / world.dt).round() as u64;
    let mut progress = Progress::new("settle", duration, opts.quiet);
    let start = Instant::now();
    let cpu0 = thread_cpu_time();
    let t0 = world.time;
    let mut particle_steps = 0.0;
    let mut next_vtk = t0;
    // stretches of steps up to the watchdog's next check (VTK frames read the velocities
    // after every step: then single steps)
    let single = opts.vtk_every.is_some() && vtk.is_some();
    let mut s = 0;
    while s < steps {
        let n = if single {
            1
        } else {
            dog.steps_until_due(world).min(steps - s)
        };
        world.advance(n, |v| {
            particle_steps += v.particles() as f64;
            if s.is_multiple_of(500) {
                let el = start.elapsed().as_secs_f64().max(1e-9);
                progress.update(v.time() - t0, s as f64 / el, None);
            }
            s += 1;
            false
        });
        dog.check(world)?;
        if let (Some(every), Some(v)) = (opts.vtk_every, vtk.as_mut()) {
            if world.time >= next_vtk {
                v.write_frame(world.time, &world.spheres())?;
                next_vtk += every;
            }
        }
    }
    progress.finish();
    dog.check_now(world)?;
    Ok(cost(
        steps,
        particle_steps,
        start.elapsed().as_secs_f64(),
        (
            world.nlist.rebuilds - rebuilds0.0,
            world.nlist.partial_rebuild_count() - rebuilds0.1,
        ),
        thread_cpu_time() - cpu0,
    ))
}

/// Opens the gate and runs until empty, blocked, or the time limit.
pub fn discharge<M: ContactLaw>(
    world: &mut World<M>,
    setup: &Setup,
    opts: &RunOptions,
    vtk: &mut Option<VtkSeries>,
) -> Result<DischargeRun> {
    let total_mass = world.particles.total_mass();
    let count = world.particles.len();
    world.open_gate(); // (bonds with form = "gate_opening" are made here)
    super::bodies::form_by_rule(setup, world)?; // bonds issue: [clumps.form]
                                                // aging: bond strengths from the flocculated fraction, clumps from hydration, at the
                                                // scene's elapsed time; then the re-formation stage of flocculation bonds at rest
    let aging = crate::aging::apply::apply_at_gate(setup, world)?;
    let mut reformer = crate::aging::apply::Reformer::new(setup)?;
    let t0 = world.time;
    let steps0 = world.steps;
    let rebuilds0 = (world.nlist.rebuilds, world.nlist.partial_rebuild_count());
    let exits_before = world.exits.len();
    let mut dog = Watchdog::new(&setup.scene.watchdog, world);
    let ts = &setup.scene.time;
    let mut progress = Progress::new("discharge", ts.discharge, opts.quiet);
    let start = Instant::now();
    let cpu0 = thread_cpu_time();
    let mut particle_steps = 0.0;
    let mut last_exit_time = t0;
    let mut seen = exits_before;
    let mut next_vtk = t0;
    // stretches of steps up to the watchdog's next check (the re-formation stage and VTK
    // frames read the velocities after every step: then single steps); the stop tests run
    // after every step
    let single = reformer.is_some() || (opts.vtk_every.is_some() && vtk.is_some());
    let outcome = loop {
        let n = if single {
            1
        } else {
            dog.steps_until_due(world)
        };
        let mut outcome = None;
        world.advance(n, |v| {
            particle_steps += v.particles() as f64;
            if v.exits().len() > seen {
                seen = v.exits().len();
                last_exit_time = v.time();
            }
            let t = v.time() - t0;
            if v.steps().is_multiple_of(500) {
                let el = start.elapsed().as_secs_f64().max(1e-9);
                let passed = (seen - exits_before) as f64 / count.max(1) as f64;
                progress.update(t, (v.steps() - steps0) as f64 / el, Some(passed));
            }
            outcome = if ts.stop_when_empty && v.remaining() == 0 {
                Some(Outcome::Empty)
            } else if v.time() - last_exit_time > ts.stall_time {
                Some(Outcome::Blocked)
            } else if t >= ts.discharge {
                Some(Outcome::TimeLimit)
            } else {
                None
            };
            outcome.is_some()
        });
        if let Some(r) = reformer.as_mut() {
            r.after_step(world);
        }
        dog.check(world)?;
        if let (Some(every), Some(v)) = (opts.vtk_every, vtk.as_mut()) {
            if world.time >= next_vtk {
                v.write_frame(world.time, &world.spheres())?;
                next_vtk += every;
            }
        }
        if let Some(o) = outcome {
            break o;
        }
    };
    progress.finish();
    let exits: Vec<ExitRecord> = world.exits[exits_before..]
        .iter()
        .map(|e| ExitRecord {
            id: e.id,
            time: e.time - t0,
            mass: e.mass,
        })
        .collect();
    let steps = world.steps - steps0;
    Ok(DischargeRun {
        aging: aging.map(|mut a| {
            a.reformed_bonds = reformer.as_ref().map_or(0, |r| r.reformed);
            a
        }),
        exits,
        total_mass,
        count,
        outcome,
        duration: world.time - t0,
        pair_kernel: Some(world.kernel().name()),
        cost: cost(
            steps,
            particle_steps,
            start.elapsed().as_secs_f64(),
            (
                world.nlist.rebuilds - rebuilds0.0,
                world.nlist.partial_rebuild_count() - rebuilds0.1,
            ),
            thread_cpu_time() - cpu0,
        ),
    })
}

/// Fills the funnel and settles it; returns the settled spheres and the phase cost.
pub fn fill_and_settle(setup: &Setup, opts: &RunOptions) -> Result<(Vec<Sphere>, PhaseCost)> {
    let (spheres, _, cost) = fill_and_settle_bodies(setup, opts)?;
    Ok((spheres, cost))
}

/// [`fill_and_settle`], also returning the clump groups (member ids) (bonds issue).
pub fn fill_and_settle_bodies(
    setup: &Setup,
    opts: &RunOptions,
) -> Result<(Vec<Sphere>, Vec<Vec<u64>>, PhaseCost)> {
    struct Job<'a> {
        setup: &'a Setup,
        opts: &'a RunOptions,
    }
    impl WithLaw for Job<'_> {
        type Out = Result<(Vec<Sphere>, Vec<Vec<u64>>, PhaseCost)>;
        fn run<M: ContactLaw>(self, law: M) -> Self::Out {
            let (spheres, groups) = super::bodies::insertion_bodies(self.setup);
            let mut world = build_world_with(self.setup, law, &spheres, &groups)?;
            let mut vtk = vtk_series(self.setup, self.opts, "fill")?;
            let c = settle(
                &mut world,
                self.setup,
                self.setup.scene.time.settle,
                self.opts,
                &mut vtk,
            )?;
            Ok((world.spheres(), super::bodies::groups_of(&world), c))
        }
    }
    dispatch(setup, Job { setup, opts })
}

/// Discharges from a packing (particles at rest, no contact history).
pub fn discharge_from_packing(
    setup: &Setup,
    packing: &[PackedParticle],
    opts: &RunOptions,
) -> Result<DischargeRun> {
    discharge_from_packing_bodies(setup, packing, &[], opts)
}

/// [`discharge_from_packing`] with the clumps of `groups` (member ids) (bonds issue).
pub fn discharge_from_packing_bodies(
    setup: &Setup,
    packing: &[PackedParticle],
    groups: &[Vec<u64>],
    opts: &RunOptions,
) -> Result<DischargeRun> {
    struct Job<'a> {
        setup: &'a Setup,
        packing: &'a [PackedParticle],
        groups: &'a [Vec<u64>],
        opts: &'a RunOptions,
    }
    impl WithLaw for Job<'_> {
        type Out = Result<DischargeRun>;
        fn run<M: ContactLaw>(self, law: M) -> Self::Out {
            let spheres = spheres_from_packing(self.setup, self.packing);
            let mut world = build_world_with(self.setup, law, &spheres, self.groups)?;
            let mut vtk = vtk_series(self.setup, self.opts, "discharge")?;
            discharge(&mut world, self.setup, self.opts, &mut vtk)
        }
    }
    if packing.is_empty() {
        return Err(Error::Other("the packing has no particles".into()));
    }
    dispatch(
        setup,
        Job {
            setup,
            packing,
            groups,
            opts,
        },
    )
}

fn vtk_series(setup: &Setup, opts: &RunOptions, phase: &str) -> Result<Option<VtkSeries>> {
    match (&opts.vtk_dir, opts.vtk_every) {
        (Some(dir), Some(_)) => {
            let s = VtkSeries::new(&dir.join(phase))?;
            s.write_walls(setup.meshes.iter())?;
            Ok(Some(s))
        }
        _ => Ok(None),
    }
}
