//! Running a scene through a peer (LIGGGHTS or YADE): deck, run, and the result in the same
//! form as a native discharge.

use super::native::DischargeRun;
use crate::error::{Error, Result};
use crate::io::packing::PackedParticle;
use crate::io::results::{ExitRecord, Outcome, PhaseCost};
use crate::peers::bodies::PeerBonds;
use crate::peers::{
    run_liggghts, run_yade, write_liggghts_deck, write_yade_deck, DeckFiles, Engine, PeerOutput,
};
use crate::scene::Setup;
use std::path::Path;
use std::time::Duration;

/// Writes the deck of `engine` for the scene into `dir`.
pub fn write_deck(
    setup: &Setup,
    engine: Engine,
    packing: Option<&[PackedParticle]>,
    dir: &Path,
) -> Result<DeckFiles> {
    write_deck_full(setup, engine, packing, &[], dir, 1)
}

/// [`write_deck`] with the clump groups (member ids) of the packing (bonds issue).
pub fn write_deck_bodies(
    setup: &Setup,
    engine: Engine,
    packing: Option<&[PackedParticle]>,
    groups: &[Vec<u64>],
    dir: &Path,
) -> Result<DeckFiles> {
    write_deck_full(setup, engine, packing, groups, dir, 1)
}

/// As [`write_deck`], as an MPI job of `ranks` processes (LIGGGHTS only).
pub fn write_deck_mpi(
    setup: &Setup,
    engine: Engine,
    packing: Option<&[PackedParticle]>,
    dir: &Path,
    ranks: usize,
) -> Result<DeckFiles> {
    write_deck_full(setup, engine, packing, &[], dir, ranks)
}

/// The deck with clump groups and MPI ranks.
pub fn write_deck_full(
    setup: &Setup,
    engine: Engine,
    packing: Option<&[PackedParticle]>,
    groups: &[Vec<u64>],
    dir: &Path,
    ranks: usize,
) -> Result<DeckFiles> {
    write_deck_inner(setup, engine, packing, groups, None, dir, ranks)
}

/// [`write_deck_bodies`] with the bonds given (e.g. a frozen aged state,
/// `crate::aging::frozen`) instead of made from the packing by the scene's `[bonds]`.
pub fn write_deck_given_bonds(
    setup: &Setup,
    engine: Engine,
    packing: Option<&[PackedParticle]>,
    groups: &[Vec<u64>],
    bonds: PeerBonds,
    dir: &Path,
) -> Result<DeckFiles> {
    write_deck_inner(setup, engine, packing, groups, Some(bonds), dir, 1)
}

fn write_deck_inner(
    setup: &Setup,
    engine: Engine,
    packing: Option<&[PackedParticle]>,
    groups: &[Vec<u64>],
    bonds: Option<PeerBonds>,
    dir: &Path,
    ranks: usize,
) -> Result<DeckFiles> {
    if ranks > 1 && engine != Engine::Liggghts {
        return Err(Error::Peer(format!(
            "--mpi: only LIGGGHTS runs as an MPI job, not {engine}"
        )));
    }
    let work = tempfile::tempdir().map_err(|e| crate::io::IoError::os(std::env::temp_dir(), e))?;
    let mut ps = crate::peers::convert::peer_scene_bodies(setup, packing, groups, work.path())?;
    ps.mpi_ranks = ranks.max(1);
    if let Some(b) = bonds {
        ps.bonds = Some(b);
    }
    let deck = match engine {
        Engine::Liggghts => write_liggghts_deck(&ps, dir),
        Engine::Yade => write_yade_deck(&ps, dir),
    }
    .map_err(|e| Error::Peer(e.to_string()))?;
    Ok(deck)
}

/// A generous time limit for a peer run: YADE does about 1e6 particle-steps per second here,
/// so allow five times that plus start-up.
pub fn default_timeout(setup: &Setup, settles: bool) -> Duration {
    let t = setup.scene.time.discharge
        + if settles {
            setup.scene.time.settle
        } else {
            0.0
        };
    let particle_steps = setup.count as f64 * t / setup.dt;
    Duration::from_secs_f64(60.0 + 5.0 * particle_steps / 1e6)
}

/// Runs a written deck and converts its output.
pub fn run_deck(
    setup: &Setup,
    deck: &DeckFiles,
    timeout: Duration,
) -> Result<(DischargeRun, PeerOutput)> {
    let out = match deck.engine {
        Engine::Liggghts => run_liggghts(deck, timeout),
        Engine::Yade => run_yade(deck, timeout),
    }
    .map_err(|e| Error::Peer(e.to_string()))?;
    // the peer's CPU time, split between its phases in proportion to their wall times
    let cpu = out.cpu_time;
    let wall = out.wall_time_settle + out.wall_time_discharge;
    let cpu_discharge = if wall > 0.0 {
        cpu * out.wall_time_discharge / wall
    } else {
        cpu
    };
    let exits: Vec<ExitRecord> = out
        .exits
        .iter()
        .map(|&(id, time, mass)| ExitRecord { id, time, mass })
        .collect();
    let duration = out.discharge.last().map(|d| d.0).unwrap_or(0.0);
    let last_exit = exits.iter().map(|e| e.time).fold(0.0, f64::max);
    let outcome = if exits.len() == out.particle_count {
        Outcome::Empty
    } else if duration - last_exit >= setup.scene.time.stall_time {
        Outcome::Blocked
    } else {
        Outcome::TimeLimit
    };
    // particle-steps of the discharge: the particles present at each step
    let steps = (duration / setup.dt).round() as u64;
    let present_time: f64 =
        out.particle_count as f64 * duration - exits.iter().map(|e| duration - e.time).sum::<f64>();
    let particle_steps = present_time / setup.dt;
    let cost = PhaseCost {
        steps,
        wall_time_s: out.wall_time_discharge,
        particle_steps_per_s: if out.wall_time_discharge > 0.0 {
            particle_steps / out.wall_time_discharge
        } else {
            0.0
        },
        neighbour_rebuilds: 0,
        partial_neighbour_rebuilds: 0,
        cpu_time_s: cpu_discharge,
    };
    let run = DischargeRun {
        aging: None,
        exits,
        total_mass: out.total_mass,
        count: out.particle_count,
        outcome,
        duration,
        cost,
        pair_kernel: None,
    };
    Ok((run, out))
}
