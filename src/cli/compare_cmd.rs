//! `freshdem compare`: K seeds × engines, statistics, report.

use super::DEFAULT_SCENE;
use crate::analysis::beverloo::{BeverlooInput, C_SLOT_MYERS_SELLERS, K_HI, K_LO};
use crate::error::{Error, Result};
use crate::io::atomic::StagedDir;
use crate::report::compare::{analyze, ComparisonResult};
use crate::report::model::{ComparisonInput, RunRecord};
use crate::report::render::write_report;
use crate::run::campaign::{parse_engines, Campaign};
use crate::scene::{load_scene, LoadedScene, Setup};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct CompareArgs {
    #[arg(default_value = DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Engines, the first is the reference
    #[arg(long, default_value = "native,liggghts,yade")]
    pub engines: String,
    /// Number of replicate fills (seeds 1..K, offset by the scene's seed - 1)
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// Report directory (default reports/SCENE_NAME)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Each engine fills itself (adds fill-procedure differences); default: paired packings
    #[arg(long)]
    pub unpaired: bool,
    /// Equivalence margin as a fraction of t95 (default: the scene's comparison.margin_fraction)
    #[arg(long)]
    pub margin: Option<f64>,
    /// Where runs are cached (default runs/cache/SCENE_NAME); finished runs are reused
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Runs at once (0 counts as 1). Default 1: the report's costs are those of runs alone;
    /// with more, runs slow each other through the shared cores and caches (on the 2-core
    /// development machine two YADE runs at once took 1.45 times the CPU time of one)
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    #[arg(long)]
    pub quiet: bool,
}

/// Beverloo inputs of a funnel scene: the outlet, the mean diameter, bulk density from the
/// settled solid fraction.
pub fn beverloo_input(setup: &Setup) -> Option<BeverlooInput> {
    let v = setup.scene.geometry.vfunnel.as_ref()?;
    let d_mean: f64 = setup.size_classes.iter().map(|(r, f)| 2.0 * r * f).sum();
    Some(BeverlooInput {
        length: v.outlet_width.max(v.thickness),
        width: v.outlet_width.min(v.thickness),
        particle_diameter: d_mean,
        bulk_density: setup.density() * setup.scene.particles.settled_solid_fraction,
        c: C_SLOT_MYERS_SELLERS,
        k: 0.5 * (K_LO + K_HI),
        g: setup.gravity.length().max(1e-12),
    })
}

/// Runs (or reuses) a campaign and writes its report.
pub fn compare_into(
    loaded: &LoadedScene,
    args: &CompareArgs,
    out: &Path,
    cache: &Path,
) -> Result<ComparisonResult> {
    let setup = Setup::new(loaded)?;
    let engines = parse_engines(&args.engines)?;
    if args.seeds < 2 {
        return Err(Error::Other(
            "--seeds: at least 2 seeds are needed for confidence intervals".into(),
        ));
    }
    let base = setup.seed();
    let campaign = Campaign {
        loaded,
        engines: engines.clone(),
        seeds: (0..args.seeds).map(|k| base + k).collect(),
        paired: !args.unpaired,
        cache: cache.to_path_buf(),
        quiet: true,
        packing_from: None,
        jobs: args.jobs,
    };
    let quiet = args.quiet;
    let runs = campaign.run(|msg| {
        if !quiet {
            eprintln!("[compare] {msg}");
        }
    })?;
    let mut records = Vec::new();
    for r in &runs {
        records.push(RunRecord::from_dir(&r.dir)?);
    }
    let mut input = ComparisonInput::new(&setup.scene.name, &setup.hash, records);
    input.paired = !args.unpaired;
    input.margin_fraction = args
        .margin
        .unwrap_or(setup.scene.comparison.margin_fraction);
    input.reference_engine = engines[0].name().into();
    input.beverloo = beverloo_input(&setup);
    let result = analyze(&input).map_err(Error::Other)?;
    let staged = StagedDir::new(out)?;
    write_report(&result, staged.path())?;
    let _ = std::fs::copy(&loaded.path, staged.file("scene.toml"));
    staged.commit()?;
    Ok(result)
}

pub fn compare(a: CompareArgs) -> Result<i32> {
    if let Some(m) = a.margin {
        if !(m > 0.0 && m < 1.0) {
            return Err(Error::Other(format!(
                "--margin: expected a fraction in (0, 1), got {m}"
            )));
        }
    }
    let loaded = load_scene(&a.scene)?;
    let name = loaded.scene.name.clone();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("reports").join(&name));
    let cache = a
        .cache
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/cache").join(&name));
    let result = compare_into(&loaded, &a, &out, &cache)?;
    println!("{}", result.overall.sentence);
    println!("report: {}", out.join("report.html").display());
    Ok(0)
}
