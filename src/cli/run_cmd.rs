//! `freshdem run`, `freshdem fill`, `freshdem check`.

use super::DEFAULT_SCENE;
use crate::error::{Error, Result};
use crate::io::atomic::StagedDir;
use crate::io::packing::{read_packing, write_packing, PackedParticle};
use crate::io::results::{
    metrics, sample_curve, write_discharge, write_exits, write_summary, PhaseCost, Summary,
};
use crate::peers::Engine;
use crate::run::native::DischargeRun;
use crate::run::peer::{default_timeout, run_deck, write_deck_full};
use crate::run::RunOptions;
use crate::scene::{load_scene, Setup};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML)
    #[arg(default_value = DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Output directory (replaced atomically when the run succeeds)
    #[arg(long)]
    pub out: PathBuf,
    /// Start the discharge from this packing instead of filling
    #[arg(long)]
    pub packing: Option<PathBuf>,
    /// Write VTK frames every this many simulated seconds (into OUT/vtk)
    #[arg(long, value_name = "SECONDS")]
    pub vtk: Option<f64>,
    /// Engine: native, liggghts or yade
    #[arg(long, default_value = "native")]
    pub engine: EngineArg,
    /// Run LIGGGHTS as an MPI job of N ranks (the domain split along the funnel's width)
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub mpi: usize,
    /// Native engine threads, 1 or 2 (overrides the scene's parallel.threads; two threads agree
    /// with one to round-off and statistically, not bit for bit)
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Code of the particle–particle contacts: auto, scalar, avx2 or avx512 (overrides the scene's
    /// parallel.kernel; all give identical bits)
    #[arg(long, value_name = "KERNEL")]
    pub kernel: Option<String>,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
}

/// Engine selection on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EngineArg {
    Native,
    Liggghts,
    Yade,
}

impl EngineArg {
    pub fn peer(self) -> Option<Engine> {
        match self {
            EngineArg::Native => None,
            EngineArg::Liggghts => Some(Engine::Liggghts),
            EngineArg::Yade => Some(Engine::Yade),
        }
    }
}

#[derive(Args, Debug)]
pub struct FillArgs {
    #[arg(default_value = DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Packing file to write
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub quiet: bool,
}

/// Loads and resolves a scene.
pub fn setup_of(scene: &Path) -> Result<Setup> {
    Ok(Setup::new(&load_scene(scene)?)?)
}

/// `--threads N` applied to a loaded scene (checked as the scene field would be).
pub fn with_threads(
    mut loaded: crate::scene::LoadedScene,
    threads: Option<usize>,
) -> Result<crate::scene::LoadedScene> {
    if let Some(t) = threads {
        if !(1..=2).contains(&t) {
            return Err(Error::Other(format!(
                "--threads {t}: expected 1 or 2 (the calling thread plus at most one worker)"
            )));
        }
        loaded.scene.parallel.threads = t;
    }
    Ok(loaded)
}

/// `--kernel K` applied to a loaded scene (checked as the scene field would be).
pub fn with_kernel(
    mut loaded: crate::scene::LoadedScene,
    kernel: Option<&str>,
) -> Result<crate::scene::LoadedScene> {
    if let Some(k) = kernel {
        k.parse::<crate::engine::KernelChoice>()
            .map_err(|e| Error::Other(format!("--kernel: {e}")))?;
        loaded.scene.parallel.kernel = k.into();
    }
    Ok(loaded)
}

pub fn check(scene: &Path) -> Result<i32> {
    let s = setup_of(scene)?;
    println!("{}: ok", scene.display());
    println!("  scene hash      {}", s.hash);
    println!(
        "  particles       {} (radius {}..{} m)",
        s.count, s.r_min, s.r_max
    );
    println!(
        "  dt              {:.4e} s = {:.3} of the Rayleigh step {:.4e} s (bound {:.4e} s)",
        s.dt,
        s.dt / s.rayleigh,
        s.rayleigh,
        s.dt_bound
    );
    let effects: Vec<&str> = s.scene.effects.iter().map(|e| e.name()).collect();
    println!("  effects         {}", effects.join(", "));
    Ok(0)
}

/// Summary of a native run.
pub fn native_summary(setup: &Setup, d: &DischargeRun, settle: Option<PhaseCost>) -> Summary {
    let (t, rate) = metrics(&d.exits, d.total_mass);
    let passed: f64 = d.exits.iter().map(|e| e.mass).sum();
    Summary {
        engine: "native".into(),
        engine_version: crate::VERSION.into(),
        scene: setup.scene.name.clone(),
        scene_hash: setup.hash.clone(),
        seed: setup.seed(),
        particle_count: d.count,
        total_mass_kg: d.total_mass,
        outcome: d.outcome,
        retained_mass_kg: (d.total_mass - passed).max(0.0),
        t10_s: t[0],
        t50_s: t[1],
        t90_s: t[2],
        t95_s: t[3],
        mean_flow_rate_kg_s: rate,
        dt_s: setup.dt,
        rayleigh_step_s: setup.rayleigh,
        dt_fraction_of_rayleigh: setup.dt / setup.rayleigh,
        fill: None,
        settle,
        discharge: d.cost,
        threads: setup.scene.parallel.threads,
        pair_kernel: d.pair_kernel.map(String::from),
        freshdem_version: crate::VERSION.into(),
        aging: d.aging.as_ref().and_then(|a| serde_json::to_value(a).ok()),
    }
}

/// Writes exits, discharge curve and summary of a discharge into `dir`.
pub fn write_discharge_outputs(
    dir: &StagedDir,
    setup: &Setup,
    d: &DischargeRun,
    summary: &Summary,
) -> Result<()> {
    write_exits(&dir.file("exits.csv"), &d.exits)?;
    let curve = sample_curve(
        &d.exits,
        d.total_mass,
        setup.scene.output.interval,
        d.duration,
    );
    write_discharge(&dir.file("discharge.csv"), &curve)?;
    write_summary(&dir.file("summary.json"), summary)?;
    Ok(())
}

fn opts(quiet: bool, vtk: Option<f64>, dir: &StagedDir) -> RunOptions {
    RunOptions {
        quiet,
        vtk_every: vtk,
        vtk_dir: vtk.map(|_| dir.file("vtk")),
    }
}

/// Saves what a failed run left (last good state, the error) and says where.
fn fail(staged: StagedDir, e: Error) -> Error {
    if let Error::Watchdog(w) = &e {
        if let Some((t, spheres)) = &w.last_good {
            let _ = write_packing(&staged.file("last_good_state.csv"), spheres);
            let _ = std::fs::write(staged.file("last_good_time.txt"), format!("{t}\n"));
        }
    }
    let _ = std::fs::write(staged.file("error.txt"), format!("{e}\n"));
    match staged.keep_as_failed() {
        Ok(p) => Error::Other(format!(
            "{e}\n(the failed run is kept in {}: last good state and error)",
            p.display()
        )),
        Err(_) => e,
    }
}

pub fn run(a: RunArgs) -> Result<i32> {
    if let Some(v) = a.vtk {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::Other(format!(
                "--vtk: expected a positive interval in seconds, got {v}"
            )));
        }
    }
    if a.mpi == 0 || (a.mpi > 1 && a.engine != EngineArg::Liggghts) {
        return Err(Error::Other(format!(
            "--mpi {}: expected N >= 1, and N > 1 only with --engine liggghts",
            a.mpi
        )));
    }
    if a.threads.is_some() && a.engine != EngineArg::Native {
        return Err(Error::Other(
            "--threads applies to the native engine (LIGGGHTS runs in parallel with --mpi N)"
                .into(),
        ));
    }
    if a.kernel.is_some() && a.engine != EngineArg::Native {
        return Err(Error::Other("--kernel applies to the native engine".into()));
    }
    let loaded = with_threads(load_scene(&a.scene)?, a.threads)?;
    let setup = Setup::new(&with_kernel(loaded, a.kernel.as_deref())?)?;
    let n_mat = setup.scene.materials.len();
    // read the packing before creating anything, so bad input leaves nothing behind
    let given: Option<Vec<PackedParticle>> = match &a.packing {
        Some(p) => Some(read_packing(p, n_mat)?),
        None => None,
    };
    // bonds issue: the clumps of a packing are in `<packing>.clumps.csv`
    let groups = match &a.packing {
        Some(p) if crate::run::bodies::clumps_path(p).exists() => {
            crate::run::bodies::read_groups(&crate::run::bodies::clumps_path(p))?
        }
        _ => Vec::new(),
    };
    let staged = StagedDir::new(&a.out)?;
    let o = opts(a.quiet, a.vtk, &staged);
    let result = match a.engine.peer() {
        None => run_into(&staged, &setup, given, groups, &o, &a.scene),
        Some(engine) => peer_run_into(
            &staged,
            &setup,
            engine,
            given.as_deref(),
            &groups,
            &a.scene,
            a.mpi,
        ),
    };
    match result {
        Ok(summary) => {
            let out = staged.commit()?;
            if !a.quiet {
                print_result(&out, &summary);
            }
            Ok(0)
        }
        Err(e) => Err(fail(staged, e)),
    }
}

fn run_into(
    staged: &StagedDir,
    setup: &Setup,
    given: Option<Vec<PackedParticle>>,
    mut groups: Vec<Vec<u64>>,
    o: &RunOptions,
    scene_path: &Path,
) -> Result<Summary> {
    let _ = std::fs::copy(scene_path, staged.file("scene.toml"));
    let (packing, settle_cost) = match given {
        Some(p) => (p, None),
        None => {
            let (spheres, g, c) = crate::run::native::fill_and_settle_bodies(setup, o)?;
            write_packing(&staged.file("packing.csv"), &spheres)?;
            if !g.is_empty() {
                crate::run::bodies::write_groups(&staged.file("packing.clumps.csv"), &g)?;
            }
            groups = g;
            // discharge from the packing exactly as written (positions, radii; at rest), the
            // start every engine gets
            (
                read_packing(&staged.file("packing.csv"), setup.scene.materials.len())?,
                Some(c),
            )
        }
    };
    let d = crate::run::native::discharge_from_packing_bodies(setup, &packing, &groups, o)?;
    let summary = native_summary(setup, &d, settle_cost);
    write_discharge_outputs(staged, setup, &d, &summary)?;
    Ok(summary)
}

/// Summary of a peer run.
pub fn peer_summary(
    setup: &Setup,
    engine: Engine,
    d: &DischargeRun,
    settle_wall: f64,
    settles: bool,
) -> Summary {
    let mut s = native_summary(setup, d, None);
    s.engine = engine.name().into();
    s.engine_version = crate::peers::detect_peers()
        .into_iter()
        .find(|p| p.name == engine.name())
        .and_then(|p| p.version)
        .unwrap_or_else(|| "unknown".into());
    if settles {
        let steps = (setup.scene.time.settle / setup.dt).round() as u64;
        s.settle = Some(PhaseCost {
            steps,
            wall_time_s: settle_wall,
            particle_steps_per_s: if settle_wall > 0.0 {
                steps as f64 * setup.count as f64 / settle_wall
            } else {
                0.0
            },
            neighbour_rebuilds: 0,
            partial_neighbour_rebuilds: 0,
            // the peer's CPU time was split between its phases in proportion to wall time
            cpu_time_s: if d.cost.wall_time_s > 0.0 {
                d.cost.cpu_time_s * settle_wall / d.cost.wall_time_s
            } else {
                0.0
            },
        });
    }
    s
}

fn peer_run_into(
    staged: &StagedDir,
    setup: &Setup,
    engine: Engine,
    packing: Option<&[PackedParticle]>,
    groups: &[Vec<u64>],
    scene_path: &Path,
    mpi: usize,
) -> Result<Summary> {
    let _ = std::fs::copy(scene_path, staged.file("scene.toml"));
    let deck = write_deck_full(setup, engine, packing, groups, &staged.file("deck"), mpi)?;
    let settles = packing.is_none();
    let (d, out) = run_deck(setup, &deck, default_timeout(setup, settles))?;
    if settles {
        let spheres: Vec<crate::engine::Sphere> = out
            .packing_at_gate
            .iter()
            .map(|p| crate::engine::Sphere {
                id: p.id,
                pos: p.pos,
                vel: glam::DVec3::ZERO,
                omega: glam::DVec3::ZERO,
                radius: p.radius,
                density: setup.density(),
                material: 0,
            })
            .collect();
        write_packing(&staged.file("packing.csv"), &spheres)?;
    }
    let _ = std::fs::copy(&out.raw_log, staged.file("peer.log"));
    let summary = peer_summary(setup, engine, &d, out.wall_time_settle, settles);
    write_discharge_outputs(staged, setup, &d, &summary)?;
    Ok(summary)
}

fn print_result(out: &Path, s: &Summary) {
    let f = |x: Option<f64>| x.map(|v| format!("{v:.3} s")).unwrap_or_else(|| "-".into());
    println!(
        "{}: {:?}, {} particles, t50 {}, t90 {}, t95 {}, {:.2e} particle-steps/s (discharge)",
        out.display(),
        s.outcome,
        s.particle_count,
        f(s.t50_s),
        f(s.t90_s),
        f(s.t95_s),
        s.discharge.particle_steps_per_s
    );
}

pub fn fill(a: FillArgs) -> Result<i32> {
    let setup = setup_of(&a.scene)?;
    let o = RunOptions {
        quiet: a.quiet,
        ..Default::default()
    };
    let (spheres, groups, c) = crate::run::native::fill_and_settle_bodies(&setup, &o)?;
    write_packing(&a.out, &spheres)?;
    if !groups.is_empty() {
        crate::run::bodies::write_groups(&crate::run::bodies::clumps_path(&a.out), &groups)?;
    }
    if !a.quiet {
        println!(
            "{}: {} particles settled in {:.1} s wall ({:.2e} particle-steps/s)",
            a.out.display(),
            spheres.len(),
            c.wall_time_s,
            c.particle_steps_per_s
        );
    }
    Ok(0)
}
