//! `freshdem gate`: exit 0 unchanged, 1 regression, 2 could not run or could not decide.

use crate::error::Result;
use crate::gate::{check, read_baseline, render, update_baseline};
use crate::io::atomic::write_atomic;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct GateArgs {
    /// Baseline file, e.g. reference_inputs/baselines/gate_small.json
    #[arg(long)]
    pub baseline: PathBuf,
    /// Refresh the baseline on purpose (re-runs and overwrites it)
    #[arg(long)]
    pub update: bool,
    /// Scene to run instead of the baseline's (with --update: the scene of the new baseline)
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Seeds of a new baseline (with --update), 1..K
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Tolerance of a new baseline, fraction of each metric's mean (with --update)
    #[arg(long)]
    pub margin: Option<f64>,
    /// Re-run on this many native threads (1 or 2): with 2, the gate checks that the two-thread
    /// engine is statistically equivalent to the (one-thread) baseline
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Write gate.md and gate.json here
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub quiet: bool,
}

pub fn gate(a: GateArgs) -> Result<i32> {
    match run(&a) {
        Ok(code) => Ok(code),
        Err(e) => {
            eprintln!("error: the gate could not run: {e}");
            Ok(2)
        }
    }
}

fn run(a: &GateArgs) -> Result<i32> {
    if a.update {
        let old = read_baseline(&a.baseline).ok();
        let scene = a
            .scene
            .clone()
            .or_else(|| old.as_ref().map(|b| b.scene.clone()))
            .ok_or_else(|| {
                crate::Error::Other("--update needs --scene for a new baseline".into())
            })?;
        let seeds: Vec<u64> = match (a.seeds, &old) {
            (Some(k), _) => (1..=k).collect(),
            (None, Some(b)) => b.seeds.clone(),
            (None, None) => (1..=16).collect(),
        };
        let margin = a
            .margin
            .or(old.as_ref().map(|b| b.margin_fraction))
            .unwrap_or(0.03);
        let b = update_baseline(&a.baseline, &scene, &seeds, margin, a.quiet)?;
        println!(
            "{}: baseline of {} seeds written (scene {}, hash {})",
            a.baseline.display(),
            b.seeds.len(),
            b.scene.display(),
            b.scene_hash
        );
        return Ok(0);
    }
    let r = check(&a.baseline, a.scene.as_deref(), a.threads, a.quiet)?;
    let md = render(&r);
    print!("{md}");
    if let Some(dir) = &a.out {
        write_atomic(&dir.join("gate.md"), md.as_bytes())?;
        let json =
            serde_json::to_string_pretty(&r).map_err(|e| crate::Error::Other(e.to_string()))?;
        write_atomic(&dir.join("gate.json"), json.as_bytes())?;
    }
    Ok(r.exit_code())
}
