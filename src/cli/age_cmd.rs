//! `freshdem age`: the funnel flow at several elapsed times after mixing (and temperatures, and
//! with a re-mixing), K seeds each, every discharge from the same K packings (paired), and the
//! report with the flow time against elapsed time.

use crate::analysis::stats::mean_ci;
use crate::error::{Error, Result};
use crate::io::atomic::{write_atomic, StagedDir};
use crate::io::results::Outcome;
use crate::report::model::RunRecord;
use crate::report::svg::{series_color, Axis, Plot};
use crate::run::campaign::{Campaign, EngineKind};
use crate::scene::aging_schema::RemixSpec;
use crate::scene::{load_scene, Effect, LoadedScene};
use clap::Args;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The default aging scene.
pub const DEFAULT_AGING_SCENE: &str = "reference_inputs/vfunnel_aging.toml";

#[derive(Args, Debug)]
pub struct AgeArgs {
    #[arg(default_value = DEFAULT_AGING_SCENE)]
    pub scene: PathBuf,
    /// Elapsed times after mixing (minutes)
    #[arg(long, value_delimiter = ',', default_value = "0,30,60,90,120")]
    pub elapsed: Vec<f64>,
    /// Temperatures (degrees C); default: the scene's
    #[arg(long, value_delimiter = ',')]
    pub temperature: Option<Vec<f64>>,
    /// Add the same sweep with a full re-mixing at this time (minutes after mixing)
    #[arg(long)]
    pub remix_at: Option<f64>,
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Report directory (default reports/aging)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run cache (default runs/cache/age_<scene>)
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

/// One point of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct AgePoint {
    pub series: String,
    pub temperature_c: f64,
    pub remix_at_min: Option<f64>,
    pub elapsed_min: f64,
    pub runs: usize,
    pub blocked: usize,
    pub t95_mean_s: Option<f64>,
    pub t95_lo_s: Option<f64>,
    pub t95_hi_s: Option<f64>,
    pub t50_mean_s: Option<f64>,
    pub flow_rate_mean_kg_s: Option<f64>,
    pub retained_mass_mean_kg: f64,
    pub hydration_degree: f64,
    pub flocculated_fraction: f64,
    pub clumped_particles_mean: f64,
    pub mean_cpu_time_s: f64,
    /// t95 of each seed (s; blocked runs: the time at which the run stopped)
    pub t95_by_seed: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct AgeReport {
    pub scene: String,
    pub scene_hash: String,
    pub seeds: Vec<u64>,
    pub points: Vec<AgePoint>,
}

fn variant(
    base: &LoadedScene,
    elapsed_s: f64,
    kelvin: Option<f64>,
    remix_s: Option<f64>,
) -> LoadedScene {
    let mut l = base.clone();
    let a = l.scene.aging.get_or_insert_with(Default::default);
    a.elapsed = elapsed_s;
    if let Some(k) = kelvin {
        a.temperature = k;
        a.temperature_table = None;
    }
    if let Some(r) = remix_s {
        a.remix = vec![RemixSpec {
            at: r,
            intensity: 1.0,
        }];
    }
    l
}

/// The sweep: returns the report (also written to `out`).
pub fn age(a: AgeArgs) -> Result<i32> {
    let base = load_scene(&a.scene)?;
    if !(base.scene.effects.contains(&Effect::Flocculation)
        || base.scene.effects.contains(&Effect::Hydration))
    {
        return Err(Error::Other(format!(
            "{}: the scene has neither the 'flocculation' nor the 'hydration' effect: nothing ages",
            a.scene.display()
        )));
    }
    if a.seeds < 2 {
        return Err(Error::Other("--seeds: at least 2 seeds".into()));
    }
    if a.elapsed.iter().any(|e| !(e.is_finite() && *e >= 0.0)) {
        return Err(Error::Other(
            "--elapsed: expected times >= 0 minutes".into(),
        ));
    }
    let name = base.scene.name.clone();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("reports/aging"));
    let cache = a
        .cache
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/cache").join(format!("age_{name}")));
    let base_seed = base.scene.particles.seed;
    let seeds: Vec<u64> = (0..a.seeds).map(|k| base_seed + k).collect();
    // the packings: the same fill for every elapsed time (aging acts at the gate opening)
    let fill_scene = variant(&base, 0.0, None, None);
    let temps: Vec<Option<f64>> = match &a.temperature {
        Some(t) => t.iter().map(|c| Some(c + 273.15)).collect(),
        None => vec![None],
    };
    let mut series: Vec<(String, Option<f64>, Option<f64>)> = temps
        .iter()
        .map(|t| {
            let c =
                t.unwrap_or(base.scene.aging.as_ref().map_or(293.15, |x| x.temperature)) - 273.15;
            (format!("{c:.0} C, at rest"), *t, None)
        })
        .collect();
    if let Some(r) = a.remix_at {
        let t0 = temps[0];
        let c = t0.unwrap_or(base.scene.aging.as_ref().map_or(293.15, |x| x.temperature)) - 273.15;
        series.push((format!("{c:.0} C, re-mixed at {r} min"), t0, Some(60.0 * r)));
    }
    let mut points = Vec::new();
    for (label, kelvin, remix) in &series {
        for &e_min in &a.elapsed {
            if remix.is_some_and(|r| 60.0 * e_min < r) {
                continue; // the re-mixed series starts at the re-mixing
            }
            let l = variant(&base, 60.0 * e_min, *kelvin, *remix);
            let key = format!(
                "{}_{}_{}",
                kelvin.map_or("scene".into(), |k| format!("{k:.2}K")),
                remix.map_or("rest".into(), |r| format!("remix{r}")),
                e_min
            );
            let c = Campaign {
                loaded: &l,
                engines: vec![EngineKind::Native],
                seeds: seeds.clone(),
                paired: true,
                cache: cache.join(key),
                quiet: true,
                packing_from: Some((&fill_scene, cache.join("packings"))),
                jobs: a.jobs,
            };
            let quiet = a.quiet;
            let runs = c.run(|m| {
                if !quiet {
                    eprintln!("[age {label}, {e_min} min] {m}");
                }
            })?;
            let recs: Vec<RunRecord> = runs
                .iter()
                .map(|r| RunRecord::from_dir(&r.dir))
                .collect::<std::result::Result<_, _>>()?;
            points.push(point(label, *kelvin, *remix, e_min, &recs, &base));
        }
    }
    let report = AgeReport {
        scene: name,
        scene_hash: base.hash(),
        seeds,
        points,
    };
    let staged = StagedDir::new(&out)?;
    write_report(&report, &staged)?;
    staged.commit()?;
    println!("aging report: {}", out.join("aging.md").display());
    Ok(0)
}

fn point(
    label: &str,
    kelvin: Option<f64>,
    remix: Option<f64>,
    e_min: f64,
    recs: &[RunRecord],
    base: &LoadedScene,
) -> AgePoint {
    let t95: Vec<f64> = recs
        .iter()
        .map(|r| match (r.summary.t95_s, r.summary.outcome) {
            (Some(t), _) => t,
            // a blocked run never reaches 95%: count it at its stop time (a lower bound)
            _ => r.exits.iter().map(|e| e.time).fold(0.0, f64::max) + base.scene.time.stall_time,
        })
        .collect();
    let ci = mean_ci(&t95, 0.95);
    let mean = |v: Vec<f64>| {
        if v.is_empty() {
            None
        } else {
            Some(v.iter().sum::<f64>() / v.len() as f64)
        }
    };
    let aging_f = |k: &str| -> f64 {
        let v: Vec<f64> = recs
            .iter()
            .filter_map(|r| r.summary.aging.as_ref().and_then(|a| a[k].as_f64()))
            .collect();
        mean(v).unwrap_or(0.0)
    };
    AgePoint {
        series: label.into(),
        temperature_c: kelvin
            .unwrap_or(base.scene.aging.as_ref().map_or(293.15, |x| x.temperature))
            - 273.15,
        remix_at_min: remix.map(|r| r / 60.0),
        elapsed_min: e_min,
        runs: recs.len(),
        blocked: recs
            .iter()
            .filter(|r| r.summary.outcome == Outcome::Blocked)
            .count(),
        t95_mean_s: ci.map(|c| c.mean),
        t95_lo_s: ci.map(|c| c.lo),
        t95_hi_s: ci.map(|c| c.hi),
        t50_mean_s: mean(recs.iter().filter_map(|r| r.summary.t50_s).collect()),
        flow_rate_mean_kg_s: mean(
            recs.iter()
                .filter_map(|r| r.summary.mean_flow_rate_kg_s)
                .collect(),
        ),
        retained_mass_mean_kg: mean(recs.iter().map(|r| r.summary.retained_mass_kg).collect())
            .unwrap_or(0.0),
        hydration_degree: aging_f("hydration_degree"),
        flocculated_fraction: aging_f("flocculated_fraction"),
        clumped_particles_mean: aging_f("clumped_particles"),
        mean_cpu_time_s: mean(
            recs.iter()
                .map(crate::report::compare::total_cpu_time)
                .collect(),
        )
        .unwrap_or(0.0),
        t95_by_seed: t95,
    }
}

fn plot(r: &AgeReport) -> String {
    let xs: Vec<f64> = r.points.iter().map(|p| p.elapsed_min).collect();
    let ys: Vec<f64> = r
        .points
        .iter()
        .flat_map(|p| {
            if p.blocked == 0 {
                [p.t95_lo_s.unwrap_or(0.0), p.t95_hi_s.unwrap_or(0.0)]
            } else {
                [p.t95_mean_s.unwrap_or(0.0); 2]
            }
        })
        .collect();
    let (x0, x1) = (
        xs.iter().cloned().fold(f64::MAX, f64::min),
        xs.iter().cloned().fold(f64::MIN, f64::max),
    );
    let (y0, y1) = crate::report::svg::padded_range(ys, 0.1);
    let mut pl = Plot::new(
        "Funnel flow time against elapsed time after mixing",
        Axis::linear(x0 - 5.0, x1 + 5.0, "elapsed time after mixing (min)"),
        Axis::linear(y0, y1, "t95 (s), mean and 95% CI over seeds"),
    );
    let mut names: Vec<&str> = Vec::new();
    for p in &r.points {
        if !names.contains(&p.series.as_str()) {
            names.push(&p.series);
        }
    }
    for (k, name) in names.iter().enumerate() {
        let pts: Vec<&AgePoint> = r.points.iter().filter(|p| p.series == *name).collect();
        let color = series_color(name, k);
        // the line joins the points whose every run emptied the funnel; a point with a
        // blocked run is a lower bound only: a hollow marker, no CI
        let flowing: Vec<&&AgePoint> = pts.iter().filter(|p| p.blocked == 0).collect();
        let x: Vec<f64> = flowing.iter().map(|p| p.elapsed_min).collect();
        let y: Vec<f64> = flowing
            .iter()
            .map(|p| p.t95_mean_s.unwrap_or(f64::NAN))
            .collect();
        pl.line(&x, &y, color, 2.0, name.contains("re-mixed"));
        pl.points(&x, &y, color, 3.5, true);
        for p in &flowing {
            if let (Some(lo), Some(hi)) = (p.t95_lo_s, p.t95_hi_s) {
                pl.error_bar(p.elapsed_min, lo, hi, color);
            }
        }
        let (bx, by): (Vec<f64>, Vec<f64>) = pts
            .iter()
            .filter(|p| p.blocked > 0)
            .map(|p| (p.elapsed_min, p.t95_mean_s.unwrap_or(f64::NAN)))
            .unzip();
        if !bx.is_empty() {
            pl.points(&bx, &by, color, 4.5, false);
        }
        pl.legend(color, name);
    }
    pl.finish()
}

fn write_report(r: &AgeReport, staged: &StagedDir) -> Result<()> {
    let svg = plot(r);
    write_atomic(&staged.file("flow_time.svg"), svg.as_bytes())?;
    let json = serde_json::to_string_pretty(r).map_err(|e| Error::Other(e.to_string()))?;
    write_atomic(&staged.file("aging.json"), json.as_bytes())?;
    let mut md = String::new();
    let first = r.points.first();
    let last = r
        .points
        .iter()
        .rev()
        .find(|p| first.is_some_and(|f| f.series == p.series));
    let _ = writeln!(
        md,
        "# Funnel flow against elapsed time after mixing: {}\n",
        r.scene
    );
    if let (Some(f), Some(l)) = (first, last) {
        let _ = writeln!(
            md,
            "**{}: t95 goes from {:.3} s at {} min to {}{:.3} s at {} min ({} seeds, every elapsed time from the same packings).**\n",
            f.series,
            f.t95_mean_s.unwrap_or(f64::NAN),
            f.elapsed_min,
            if l.blocked > 0 { "at least " } else { "" },
            l.t95_mean_s.unwrap_or(f64::NAN),
            l.elapsed_min,
            r.seeds.len()
        );
    }
    for p in r.points.iter().filter(|p| p.blocked > 0) {
        let _ = writeln!(
            md,
            "- {}, {} min: the funnel blocks in {} of {} runs, {:.3} kg retained on average.",
            p.series, p.elapsed_min, p.blocked, p.runs, p.retained_mass_mean_kg
        );
    }
    if r.points.iter().any(|p| p.blocked > 0) {
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "Scene hash {}; seeds {:?}. Flocculation (reversible) sets the parallel-bond strength f_e N_f/N_d0; hydration (irreversible) joins N c_h alpha hydrated particles with the particles they touch into clumps; a re-mixing disperses the flocs and releases the particles hydrated so far for good (`docs/model.md`).\n", r.scene_hash, r.seeds);
    let _ = writeln!(md, "![t95 against elapsed time](flow_time.svg)\n");
    let _ = writeln!(md, "| series | elapsed (min) | runs | blocked | t95 (s) [95% CI] | t50 (s) | flow rate (kg/s) | retained (kg) | hydration degree | flocculated fraction | clumped particles | CPU time per run (s) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let f = |x: Option<f64>, d: usize| x.map(|v| format!("{v:.d$}")).unwrap_or_else(|| "–".into());
    for p in &r.points {
        // with a blocked run the mean is a lower bound and a CI would mean nothing
        let t95 = if p.blocked == 0 {
            format!(
                "{} [{}, {}]",
                f(p.t95_mean_s, 4),
                f(p.t95_lo_s, 4),
                f(p.t95_hi_s, 4)
            )
        } else {
            format!("≥ {} (blocked)", f(p.t95_mean_s, 3))
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {:.3} | {:.0} | {:.1} |",
            p.series,
            p.elapsed_min,
            p.runs,
            p.blocked,
            t95,
            f(p.t50_mean_s, 4),
            f(p.flow_rate_mean_kg_s, 4),
            p.retained_mass_mean_kg,
            p.hydration_degree,
            p.flocculated_fraction,
            p.clumped_particles_mean,
            p.mean_cpu_time_s
        );
    }
    let _ = writeln!(md, "\nA blocked run (nothing passed for `time.stall_time`) never reaches 95%: its t95 is counted as the time it stopped, so the mean is only a lower bound (shown as ≥, without a CI, and as a hollow marker off the line in the plot); its retained mass is in the table.");
    write_atomic(&staged.file("aging.md"), md.as_bytes())?;
    let html = format!(
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>freshdem aging: {}</title><style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 6px}}</style></head><body><pre style=\"white-space:pre-wrap\">{}</pre>{}</body></html>",
        crate::report::svg::esc(&r.scene),
        crate::report::svg::esc(&md),
        crate::report::svg::inline(&svg)
    );
    write_atomic(&staged.file("aging.html"), html.as_bytes())?;
    Ok(())
}
