//! `freshdem study`: what accuracy costs in time. One knob at a time, K seeds per setting,
//! error in t95 and in the whole curve against the most accurate setting, against wall time.

use super::DEFAULT_SCENE;
use crate::error::{Error, Result};
use crate::io::atomic::StagedDir;
use crate::report::model::RunRecord;
use crate::report::study::{analyze_study, write_study, StudyInput, StudySetting};
use crate::run::campaign::{Campaign, EngineKind};
use crate::scene::{load_scene, LoadedScene, Setup};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[arg(default_value = DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// dt (fraction of the Rayleigh step), stiffness (E scaled down), resolution (radius at
    /// constant total mass) or skin (fraction of the radius)
    #[arg(long)]
    pub knob: String,
    /// Settings to run (default: the knob's standard sweep)
    #[arg(long, value_delimiter = ',')]
    pub values: Option<Vec<f64>>,
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Report directory (default reports/study_<knob>)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run cache (default runs/cache/study_<scene>_<knob>)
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

/// A knob: how a setting changes the scene, and which setting is the most accurate.
struct Knob {
    name: &'static str,
    default_values: &'static [f64],
    /// the most accurate value of the sweep
    best: fn(&[f64]) -> f64,
    label: fn(f64) -> String,
}

fn min(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::MAX, f64::min)
}

fn knob(name: &str) -> Result<Knob> {
    Ok(match name {
        // dt as a fraction of the Rayleigh step; the smallest is the most accurate
        "dt" => Knob {
            name: "dt",
            default_values: &[0.05, 0.1, 0.2, 0.3],
            best: min,
            label: |v| format!("dt = {v} T_R"),
        },
        // E divided by this factor (dt follows the Rayleigh step); the stiffest is the reference
        "stiffness" => Knob {
            name: "stiffness",
            default_values: &[1.0, 3.0, 10.0, 30.0, 100.0],
            best: min,
            label: |v| format!("E / {v}"),
        },
        // particle radius (m) at constant total mass; the finest is the reference
        "resolution" => Knob {
            name: "resolution",
            default_values: &[0.0015, 0.002, 0.0025, 0.003],
            best: min,
            label: |v| format!("r = {:.1} mm", 1e3 * v),
        },
        // Verlet skin as a fraction of the radius: changes only cost (and round-off)
        "skin" => Knob {
            name: "skin",
            default_values: &[0.1, 0.25, 0.5, 1.0],
            best: |v| if v.contains(&0.25) { 0.25 } else { v[0] },
            label: |v| format!("skin = {v} r"),
        },
        other => {
            return Err(Error::Other(format!(
                "--knob: expected dt, stiffness, resolution or skin, got '{other}'"
            )))
        }
    })
}

/// The scene at one setting of the knob.
fn apply(base: &LoadedScene, setup: &Setup, knob: &str, v: f64) -> Result<LoadedScene> {
    let mut l = base.clone();
    let sc = &mut l.scene;
    let frac = setup.dt / setup.rayleigh;
    match knob {
        "dt" => {
            sc.time.dt = None;
            sc.time.dt_fraction = Some(v);
        }
        "stiffness" => {
            for m in sc.materials.iter_mut() {
                m.young /= v;
            }
            sc.time.dt = None;
            sc.time.dt_fraction = Some(frac);
        }
        "resolution" => {
            let r0 = setup.r_max;
            sc.particles.radius = Some(v);
            sc.particles.size_distribution = None;
            sc.particles.count = Some(((setup.count as f64) * (r0 / v).powi(3)).round() as usize);
            sc.particles.fill_height = None;
            sc.time.dt = None;
            sc.time.dt_fraction = Some(frac);
        }
        "skin" => sc.neighbour.skin = v,
        _ => unreachable!(),
    }
    // check the setting resolves (dt bound, fill capacity) before running anything
    Setup::new(&l).map_err(|e| Error::Other(format!("setting {knob} = {v}: {e}")))?;
    Ok(l)
}

pub fn study(a: StudyArgs) -> Result<i32> {
    let k = knob(&a.knob)?;
    let base = load_scene(&a.scene)?;
    let setup = Setup::new(&base)?;
    let values = a
        .values
        .clone()
        .unwrap_or_else(|| k.default_values.to_vec());
    if values.is_empty() || a.seeds < 2 {
        return Err(Error::Other(
            "a study needs at least one value and 2 seeds".into(),
        ));
    }
    let name = base.scene.name.clone();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("reports").join(format!("study_{}", k.name)));
    let cache = a
        .cache
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/cache").join(format!("study_{name}_{}", k.name)));
    // a setting that cannot run (rejected dt, fill that does not fit, a watchdog stop) is
    // reported as such, not silently dropped
    let mut failed: Vec<String> = Vec::new();
    let mut scenes: Vec<(f64, LoadedScene)> = Vec::new();
    for &v in &values {
        match apply(&base, &setup, k.name, v) {
            Ok(l) => scenes.push((v, l)),
            Err(e) => failed.push(format!("{} could not run: {e}", (k.label)(v))),
        }
    }
    let mut settings = Vec::new();
    for (v, l) in &scenes {
        let label = (k.label)(*v);
        let c = Campaign {
            loaded: l,
            engines: vec![EngineKind::Native],
            seeds: (0..a.seeds).map(|s| setup.seed() + s).collect(),
            paired: false,
            cache: cache.join(format!("{}_{v}", k.name)),
            quiet: true,
            packing_from: None,
            jobs: a.jobs,
        };
        let quiet = a.quiet;
        let runs = match c.run(|m| {
            if !quiet {
                eprintln!("[study {label}] {m}");
            }
        }) {
            Ok(r) => r,
            Err(e) => {
                failed.push(format!("{label} could not run: {e}"));
                continue;
            }
        };
        let records = runs
            .iter()
            .map(|r| RunRecord::from_dir(&r.dir))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        settings.push(StudySetting {
            label,
            value: *v,
            runs: records,
        });
    }
    let best = (k.best)(&values);
    let input = StudyInput {
        scene_name: name,
        knob: k.name.into(),
        settings,
        reference_label: (k.label)(best),
    };
    let mut result = analyze_study(&input).map_err(Error::Other)?;
    for f in &failed {
        eprintln!("[study] {f}");
    }
    result.notes.extend(failed);
    let staged = StagedDir::new(&out)?;
    write_study(&result, staged.path())?;
    staged.commit()?;
    println!("study written: {}", out.join("study.html").display());
    Ok(0)
}
