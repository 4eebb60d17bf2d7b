//! Command line: `freshdem run|fill|check|bench ...`.

mod age_cmd;
mod bench;
mod bench_effects;
mod calibrate_cmd;
pub mod compare_cmd;
mod gate_cmd;
mod nightly_cmd;
mod peers_cmd;
pub mod run_cmd;
mod study_cmd;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// The default scene: the mortar V-funnel.
pub const DEFAULT_SCENE: &str = "reference_inputs/vfunnel_mortar.toml";

#[derive(Parser, Debug)]
#[command(
    name = "freshdem",
    version,
    about = "DEM of fresh concrete and mortar funnel flow, cross-validated against LIGGGHTS and YADE"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Fill, settle, open the gate and record the discharge (or discharge from --packing).
    Run(run_cmd::RunArgs),
    /// Fill and settle only; write the packing.
    Fill(run_cmd::FillArgs),
    /// Check a scene file and print what it resolves to.
    Check {
        /// Scene file (TOML)
        #[arg(default_value = DEFAULT_SCENE)]
        scene: PathBuf,
    },
    /// Particle-steps per second of the settle and the discharge of a scene.
    Bench(bench::BenchArgs),
    /// Write a complete LIGGGHTS or YADE deck for a scene.
    Deck(peers_cmd::DeckArgs),
    /// Which peers are installed, their versions, and how to install a missing one.
    Peers,
    /// Run K seeds through several engines and compare them statistically (report).
    Compare(compare_cmd::CompareArgs),
    /// Regression gate against a baseline (exit 0 unchanged, 1 regression, 2 could not run).
    Gate(gate_cmd::GateArgs),
    /// Accuracy against cost: sweep one knob (dt, stiffness, resolution, skin).
    Study(study_cmd::StudyArgs),
    /// Every reference scene through native and the peers; dated reports, history, index.
    Nightly(nightly_cmd::NightlyArgs),
    /// Funnel flow at several elapsed times after mixing (aging: flocculation and hydration).
    Age(age_cmd::AgeArgs),
    /// Fit the aging calibration constants (f_e, c_h) to measured funnel times.
    Calibrate(calibrate_cmd::CalibrateArgs),
}

/// Runs the command line; returns the process exit status.
pub fn main() -> i32 {
    fixed_mmap_threshold();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run_cmd::run(a),
        Command::Fill(a) => run_cmd::fill(a),
        Command::Check { scene } => run_cmd::check(&scene),
        Command::Bench(a) => bench::bench(a),
        Command::Deck(a) => peers_cmd::deck(a),
        Command::Peers => peers_cmd::peers(),
        Command::Compare(a) => compare_cmd::compare(a),
        Command::Gate(a) => gate_cmd::gate(a),
        Command::Study(a) => study_cmd::study(a),
        Command::Nightly(a) => nightly_cmd::nightly(a),
        Command::Age(a) => age_cmd::age(a),
        Command::Calibrate(a) => calibrate_cmd::calibrate(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                crate::Error::Scene(_) => 2,
                _ => 1,
            }
        }
    }
}

/// Serves every heap block of 128 KiB or more from its own `mmap` for the whole run (glibc's
/// `M_MMAP_THRESHOLD`; elsewhere nothing is done). By default glibc raises this threshold up
/// to 32 MiB each time such a block is freed, after which the engine's large arrays (at
/// 200,000 spheres, 1 to 25 MB each) come from the main heap: a block that grows is then
/// copied instead of remapped, and the freed old block stays resident. With a fixed threshold
/// a grown array is moved by `mremap` and a freed one goes back to the system at once.
fn fixed_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt takes two integers and changes only the allocator's policy; it runs
    // before any other thread exists
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}
