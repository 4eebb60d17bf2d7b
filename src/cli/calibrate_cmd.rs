//! `freshdem calibrate SCENE --measured funnel_times.csv`: fits the calibration constants of
//! the aging model, f_e (the bond force factor; F_ave enters only as the product f_e F_ave, so
//! the two cannot be told apart and F_ave stays the scene's `[bonds]` strength) and c_h (the
//! hydrated-particle constant), to measured funnel flow times at several elapsed times.
//!
//! Method: the model flow time at each measured elapsed time is the mean t95 over K seeds
//! (every elapsed time from the same packings). The misfit is the sum of squared relative
//! errors. A grid over (f_e, c_h) is searched, then a finer grid around the best point. The
//! uncertainty is the set of grid points whose misfit is not distinguishable from the best
//! one: a point is accepted when its predicted times lie within two standard errors (seed
//! scatter of the model plus the stated measurement uncertainty) of the measured times at
//! every elapsed time. Finished runs are reused from the cache.

use crate::error::{Error, Result};
use crate::io::atomic::{write_atomic, StagedDir};
use crate::report::model::RunRecord;
use crate::run::campaign::{default_jobs, Campaign, EngineKind};
use crate::scene::{load_scene, LoadedScene};
use clap::Args;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    pub scene: PathBuf,
    /// CSV with header `elapsed_min,funnel_time_s` and optionally `,uncertainty_s`
    #[arg(long)]
    pub measured: PathBuf,
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Starting grid of f_e
    #[arg(long, value_delimiter = ',', default_value = "0.25,0.5,1,2,4")]
    pub f_e: Vec<f64>,
    /// Starting grid of c_h
    #[arg(long, value_delimiter = ',', default_value = "0,1,2,4")]
    pub c_h: Vec<f64>,
    /// Refine around the best grid point (a finer grid, steps of sqrt 2)
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub refine: bool,
    /// Report directory (default runs/calibration/<scene>); the calibrated scene is written there
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub cache: Option<PathBuf>,
    #[arg(long)]
    pub quiet: bool,
}

/// One measured point.
#[derive(Debug, Clone, Serialize)]
pub struct Measured {
    pub elapsed_min: f64,
    pub time_s: f64,
    pub uncertainty_s: f64,
}

/// Reads the measurements; errors name the file and the line.
pub fn read_measured(path: &Path) -> Result<Vec<Measured>> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::io::IoError::os(path, e))?;
    let bad = |line: usize, m: String| {
        Error::Io(crate::io::IoError::Format {
            path: path.to_path_buf(),
            line,
            message: m,
        })
    };
    let mut lines = text.lines().enumerate();
    let header = lines
        .next()
        .map(|(_, h)| h.trim().to_string())
        .unwrap_or_default();
    let with_unc = match header.as_str() {
        "elapsed_min,funnel_time_s" => false,
        "elapsed_min,funnel_time_s,uncertainty_s" => true,
        h => {
            return Err(bad(
                1,
                format!(
                    "expected the header 'elapsed_min,funnel_time_s[,uncertainty_s]', found '{h}'"
                ),
            ))
        }
    };
    let mut out = Vec::new();
    for (i, l) in lines {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        let n = if with_unc { 3 } else { 2 };
        if f.len() != n || f.iter().any(|x| !x.is_finite()) || f[0] < 0.0 || f[1] <= 0.0 {
            return Err(bad(
                i + 1,
                format!(
                    "expected {n} numbers: elapsed >= 0 min, funnel time > 0 s{}; found '{l}'",
                    if with_unc { ", uncertainty >= 0 s" } else { "" }
                ),
            ));
        }
        out.push(Measured {
            elapsed_min: f[0],
            time_s: f[1],
            uncertainty_s: if with_unc { f[2].max(0.0) } else { 0.0 },
        });
    }
    if out.len() < 2 {
        return Err(bad(2, "expected at least two measured points".into()));
    }
    Ok(out)
}

#[derive(Debug, Clone, Serialize)]
pub struct GridPoint {
    pub f_e: f64,
    pub c_h: f64,
    /// model mean t95 and its standard error at each measured elapsed time (s)
    pub predicted_s: Vec<f64>,
    pub se_s: Vec<f64>,
    /// sum of squared relative errors
    pub misfit: f64,
    pub accepted: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    pub scene: String,
    pub measured: Vec<Measured>,
    pub seeds: usize,
    pub best: GridPoint,
    pub grid: Vec<GridPoint>,
    pub f_e_range: (f64, f64),
    pub c_h_range: (f64, f64),
}

fn with_params(base: &LoadedScene, f_e: f64, c_h: f64, elapsed_min: f64) -> LoadedScene {
    let mut l = base.clone();
    let a = l.scene.aging.get_or_insert_with(Default::default);
    a.flocculation.f_e = f_e;
    a.hydration.c_h = c_h;
    a.elapsed = 60.0 * elapsed_min;
    l
}

pub fn calibrate(a: CalibrateArgs) -> Result<i32> {
    let base = load_scene(&a.scene)?;
    let meas = read_measured(&a.measured)?;
    if a.seeds < 2 {
        return Err(Error::Other("--seeds: at least 2".into()));
    }
    let name = base.scene.name.clone();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/calibration").join(&name));
    let cache = a
        .cache
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/cache").join(format!("calibrate_{name}")));
    let seeds: Vec<u64> = (0..a.seeds)
        .map(|k| base.scene.particles.seed + k)
        .collect();
    let fill = with_params(&base, 1.0, 0.0, 0.0);
    let mut evaluated: Vec<GridPoint> = Vec::new();
    let eval = |f_e: f64, c_h: f64, evaluated: &mut Vec<GridPoint>| -> Result<GridPoint> {
        if let Some(g) = evaluated.iter().find(|g| g.f_e == f_e && g.c_h == c_h) {
            return Ok(g.clone());
        }
        let (mut pred, mut se) = (Vec::new(), Vec::new());
        for m in &meas {
            let l = with_params(&base, f_e, c_h, m.elapsed_min);
            let c = Campaign {
                loaded: &l,
                engines: vec![EngineKind::Native],
                seeds: seeds.clone(),
                paired: true,
                cache: cache.join(format!("fe{f_e}_ch{c_h}_t{}", m.elapsed_min)),
                quiet: true,
                packing_from: Some((&fill, cache.join("packings"))),
                jobs: default_jobs(&l),
            };
            let runs = c.run(|_| {})?;
            let t95: Vec<f64> = runs
                .iter()
                .map(|r| {
                    let rec = RunRecord::from_dir(&r.dir)?;
                    // a blocked run counts at its stop time (a lower bound of its flow time)
                    Ok(rec.summary.t95_s.unwrap_or_else(|| {
                        rec.exits.iter().map(|e| e.time).fold(0.0, f64::max)
                            + l.scene.time.stall_time
                    }))
                })
                .collect::<Result<_>>()?;
            let ci = crate::analysis::stats::mean_ci(&t95, 0.95)
                .ok_or_else(|| Error::Other("too few runs".into()))?;
            pred.push(ci.mean);
            se.push(ci.sd / (t95.len() as f64).sqrt());
        }
        let misfit = meas
            .iter()
            .zip(&pred)
            .map(|(m, p)| ((p - m.time_s) / m.time_s).powi(2))
            .sum();
        let accepted = meas.iter().zip(pred.iter().zip(&se)).all(|(m, (p, s))| {
            (p - m.time_s).abs() <= 2.0 * (s * s + m.uncertainty_s * m.uncertainty_s).sqrt()
        });
        let g = GridPoint {
            f_e,
            c_h,
            predicted_s: pred,
            se_s: se,
            misfit,
            accepted,
        };
        evaluated.push(g.clone());
        Ok(g)
    };
    let total = a.f_e.len() * a.c_h.len();
    let mut k = 0;
    for &f in &a.f_e {
        for &c in &a.c_h {
            k += 1;
            let g = eval(f, c, &mut evaluated)?;
            if !a.quiet {
                eprintln!(
                    "[calibrate {k}/{total}] f_e = {f}, c_h = {c}: misfit {:.4}",
                    g.misfit
                );
            }
        }
    }
    // refine around the best point: half and double steps in each parameter, geometric
    let best0 = evaluated
        .iter()
        .min_by(|x, y| x.misfit.total_cmp(&y.misfit))
        .cloned()
        .expect("grid is not empty");
    let fs = [best0.f_e / 2f64.sqrt(), best0.f_e, best0.f_e * 2f64.sqrt()];
    let cs = if best0.c_h > 0.0 {
        vec![best0.c_h / 2f64.sqrt(), best0.c_h, best0.c_h * 2f64.sqrt()]
    } else {
        vec![0.0, 0.5]
    };
    for &f in fs.iter().filter(|_| a.refine) {
        for &c in &cs {
            let g = eval(f, c, &mut evaluated)?;
            if !a.quiet {
                eprintln!(
                    "[calibrate refine] f_e = {f:.3}, c_h = {c:.3}: misfit {:.4}",
                    g.misfit
                );
            }
        }
    }
    let best = evaluated
        .iter()
        .min_by(|x, y| x.misfit.total_cmp(&y.misfit))
        .cloned()
        .expect("not empty");
    let acc: Vec<&GridPoint> = evaluated.iter().filter(|g| g.accepted).collect();
    let range = |f: fn(&GridPoint) -> f64| {
        if acc.is_empty() {
            (f(&best), f(&best))
        } else {
            (
                acc.iter().map(|g| f(g)).fold(f64::MAX, f64::min),
                acc.iter().map(|g| f(g)).fold(f64::MIN, f64::max),
            )
        }
    };
    let cal = Calibration {
        scene: name,
        measured: meas.clone(),
        seeds: seeds.len(),
        f_e_range: range(|g| g.f_e),
        c_h_range: range(|g| g.c_h),
        best: best.clone(),
        grid: evaluated.clone(),
    };
    let staged = StagedDir::new(&out)?;
    // the calibrated scene: the input text with f_e and c_h replaced (comments kept)
    let text =
        std::fs::read_to_string(&a.scene).map_err(|e| crate::io::IoError::os(&a.scene, e))?;
    let calibrated = set_key(&set_key(&text, "f_e", best.f_e), "c_h", best.c_h);
    write_atomic(&staged.file("calibrated.toml"), calibrated.as_bytes())?;
    write_atomic(
        &staged.file("calibration.json"),
        serde_json::to_string_pretty(&cal)
            .map_err(|e| Error::Other(e.to_string()))?
            .as_bytes(),
    )?;
    let mut md = String::new();
    let _ = writeln!(md, "# Calibration of {}\n", cal.scene);
    let _ = writeln!(
        md,
        "**Best fit: f_e = {:.3}, c_h = {:.3} (sum of squared relative errors {:.4}); accepted ranges f_e {:.3}..{:.3}, c_h {:.3}..{:.3}{}.**\n",
        best.f_e, best.c_h, best.misfit, cal.f_e_range.0, cal.f_e_range.1, cal.c_h_range.0, cal.c_h_range.1,
        if acc.is_empty() { " (no grid point within two standard errors of every measurement: the model or the grid does not reach the data)" } else { "" }
    );
    let _ = writeln!(md, "F_ave enters only as f_e F_ave: it stays the scene's [bonds] strength. {} seeds per point, every elapsed time from the same packings.\n", cal.seeds);
    let _ = writeln!(
        md,
        "| elapsed (min) | measured (s) | best model t95 (s) | SE (s) |\n|---|---|---|---|"
    );
    for (m, (p, s)) in meas.iter().zip(best.predicted_s.iter().zip(&best.se_s)) {
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.3} | {:.3} |",
            m.elapsed_min, m.time_s, p, s
        );
    }
    let _ = writeln!(md, "\n| f_e | c_h | misfit | accepted |\n|---|---|---|---|");
    for g in &evaluated {
        let _ = writeln!(
            md,
            "| {:.3} | {:.3} | {:.4} | {} |",
            g.f_e, g.c_h, g.misfit, g.accepted
        );
    }
    write_atomic(&staged.file("calibration.md"), md.as_bytes())?;
    staged.commit()?;
    println!(
        "best fit f_e = {:.3}, c_h = {:.3}; calibrated scene {}",
        best.f_e,
        best.c_h,
        out.join("calibrated.toml").display()
    );
    Ok(0)
}

/// Replaces the value of the first `key = ...` line (keeping a trailing comment).
fn set_key(text: &str, key: &str, value: f64) -> String {
    let mut done = false;
    text.lines()
        .map(|l| {
            let t = l.trim_start();
            if !done && t.starts_with(key) && t[key.len()..].trim_start().starts_with('=') {
                done = true;
                let comment = l
                    .find('#')
                    .map(|i| format!("  {}", &l[i..]))
                    .unwrap_or_default();
                format!("{key} = {value:?}{comment}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}
