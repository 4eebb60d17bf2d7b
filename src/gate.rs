//! The regression gate: re-run the native engine on a baseline's scene and seeds and decide,
//! statistically, whether the results moved beyond tolerance.
//!
//! Decision, per metric (t50, t95, mean flow rate), on the paired differences current −
//! baseline over the baseline's seeds, with the two one-sided tests (TOST, Schuirmann 1987) at
//! level alpha against the margin ±(margin_fraction × baseline mean):
//! - identical bits, or the (1 − 2 alpha) CI inside the margin: unchanged;
//! - the CI entirely outside the margin, or the difference significant (two-sided t test,
//!   p < alpha) with |mean| beyond half the margin: regression;
//! - otherwise inconclusive.
//!
//! The gate passes when t50 and t95 (the gating metrics) are unchanged and nothing shows a
//! regression; the flow rate (noisier: it rests on t10 and t90) can fire a regression but
//! does not need to be proven equivalent. An inconclusive gating metric makes the gate fail
//! to decide (exit 2) and report the seeds it would need: a gate that cannot decide must not
//! pass silently.
//!
//! Exit status: 0 unchanged, 1 regression, 2 could not run (or could not decide).

use crate::analysis::stats::{tost_paired, Verdict};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::report::model::RunRecord;
use crate::run::campaign::{default_jobs, Campaign, EngineKind};
use crate::scene::{load_scene, LoadedScene};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Metrics of one baseline run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineRun {
    pub seed: u64,
    pub t50_s: f64,
    pub t95_s: f64,
    pub flow_rate_kg_s: f64,
    pub outcome: crate::io::results::Outcome,
}

/// `reference_inputs/baselines/NAME.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    pub format: u32,
    /// Scene file, relative to the working directory the gate runs in (the repository root).
    pub scene: PathBuf,
    pub scene_hash: String,
    pub freshdem_version: String,
    pub seeds: Vec<u64>,
    /// Tolerance: fraction of the baseline mean of each metric.
    pub margin_fraction: f64,
    pub alpha: f64,
    pub runs: Vec<BaselineRun>,
}

/// What moved, by how much and how sure.
#[derive(Debug, Clone, Serialize)]
pub struct MetricCheck {
    pub metric: String,
    pub baseline_mean: f64,
    pub current_mean: f64,
    pub difference: f64,
    pub ci_lo: f64,
    pub ci_hi: f64,
    pub margin: f64,
    pub p_tost: f64,
    pub p_difference: f64,
    pub identical: bool,
    pub decision: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct GateResult {
    pub baseline: PathBuf,
    pub scene_hash_baseline: String,
    pub scene_hash_current: String,
    pub checks: Vec<MetricCheck>,
    /// "unchanged", "regression" or "inconclusive"
    pub verdict: String,
    pub seeds_needed: Option<usize>,
}

impl GateResult {
    pub fn exit_code(&self) -> i32 {
        match self.verdict.as_str() {
            "unchanged" => 0,
            "regression" => 1,
            _ => 2,
        }
    }
}

fn metrics(r: &RunRecord) -> Result<BaselineRun> {
    let s = &r.summary;
    let need = |v: Option<f64>, what: &str| {
        v.ok_or_else(|| {
            Error::Other(format!(
                "seed {}: the run has no {what} (outcome {:?})",
                r.seed, s.outcome
            ))
        })
    };
    Ok(BaselineRun {
        seed: r.seed,
        t50_s: need(s.t50_s, "t50")?,
        t95_s: need(s.t95_s, "t95")?,
        flow_rate_kg_s: need(s.mean_flow_rate_kg_s, "flow rate")?,
        outcome: s.outcome,
    })
}

/// Runs the native engine on `loaded` for `seeds` in a fresh cache.
fn run_native(loaded: &LoadedScene, seeds: &[u64], quiet: bool) -> Result<Vec<BaselineRun>> {
    let cache = tempfile::tempdir().map_err(|e| crate::io::IoError::os(std::env::temp_dir(), e))?;
    let c = Campaign {
        loaded,
        engines: vec![EngineKind::Native],
        seeds: seeds.to_vec(),
        paired: false,
        cache: cache.path().to_path_buf(),
        quiet: true,
        packing_from: None,
        jobs: default_jobs(loaded),
    };
    let runs = c.run(|m| {
        if !quiet {
            eprintln!("[gate] {m}");
        }
    })?;
    runs.iter()
        .map(|r| metrics(&RunRecord::from_dir(&r.dir)?))
        .collect()
}

pub fn read_baseline(path: &Path) -> Result<Baseline> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::io::IoError::os(path, e))?;
    serde_json::from_str(&text).map_err(|e| {
        Error::Io(crate::io::IoError::Format {
            path: path.to_path_buf(),
            line: e.line(),
            message: format!("not a freshdem baseline: {e}"),
        })
    })
}

/// Creates or refreshes a baseline on purpose.
pub fn update_baseline(
    path: &Path,
    scene: &Path,
    seeds: &[u64],
    margin_fraction: f64,
    quiet: bool,
) -> Result<Baseline> {
    let loaded = load_scene(scene)?;
    let runs = run_native(&loaded, seeds, quiet)?;
    let b = Baseline {
        format: 1,
        scene: scene.to_path_buf(),
        scene_hash: loaded.hash(),
        freshdem_version: crate::VERSION.into(),
        seeds: seeds.to_vec(),
        margin_fraction,
        alpha: 0.05,
        runs,
    };
    let text = serde_json::to_string_pretty(&b).map_err(|e| Error::Other(e.to_string()))?;
    write_atomic(path, text.as_bytes())?;
    Ok(b)
}

/// Re-runs and decides. `scene_override` evaluates another scene against the baseline
/// (used to prove the gate fires on a physics change).
/// `threads` re-runs on that many native threads (the baseline is one thread's): the check that
/// a two-thread engine is equivalent to the one-thread one.
pub fn check(
    baseline_path: &Path,
    scene_override: Option<&Path>,
    threads: Option<usize>,
    quiet: bool,
) -> Result<GateResult> {
    let b = read_baseline(baseline_path)?;
    let scene = scene_override.unwrap_or(&b.scene);
    let loaded = crate::cli::run_cmd::with_threads(load_scene(scene)?, threads)?;
    let current = run_native(&loaded, &b.seeds, quiet)?;
    decide(baseline_path, &b, &loaded.hash(), &current)
}

/// The statistical decision (see the module doc).
pub fn decide(
    path: &Path,
    b: &Baseline,
    current_hash: &str,
    current: &[BaselineRun],
) -> Result<GateResult> {
    type Get = fn(&BaselineRun) -> f64;
    // (name, value, gating: must be shown equivalent)
    let getters: [(&str, Get, bool); 3] = [
        ("t50", |r| r.t50_s, true),
        ("t95", |r| r.t95_s, true),
        ("flow_rate", |r| r.flow_rate_kg_s, false),
    ];
    let mut checks = Vec::new();
    let mut any_regression = false;
    let mut any_inconclusive = false;
    let mut seeds_needed: Option<usize> = None;
    for (name, get, gating) in getters {
        let base: Vec<f64> = b.runs.iter().map(get).collect();
        let cur: Vec<f64> = current.iter().map(get).collect();
        if base.len() != cur.len() {
            return Err(Error::Other(format!(
                "baseline has {} runs, the re-run {}",
                base.len(),
                cur.len()
            )));
        }
        let bmean = base.iter().sum::<f64>() / base.len() as f64;
        let cmean = cur.iter().sum::<f64>() / cur.len() as f64;
        let margin = b.margin_fraction * bmean.abs();
        let identical = base
            .iter()
            .zip(&cur)
            .all(|(x, y)| x.to_bits() == y.to_bits());
        let (lo, hi, p_tost, p_diff, decision) = if identical {
            (0.0, 0.0, 0.0, 1.0, "identical".to_string())
        } else {
            let t = tost_paired(&cur, &base, margin, b.alpha)
                .map_err(|e| Error::Other(e.to_string()))?;
            let significant = t.p_difference < b.alpha && t.diff.mean.abs() > 0.5 * margin;
            let d = match t.verdict {
                Verdict::Equivalent if !significant => "equivalent".to_string(),
                Verdict::Different => "moved beyond tolerance".to_string(),
                _ if significant => "significant shift beyond half the tolerance".to_string(),
                Verdict::Inconclusive { seeds_needed: n } if gating => {
                    any_inconclusive = true;
                    seeds_needed = Some(seeds_needed.unwrap_or(0).max(n));
                    format!("inconclusive (about {n} seeds needed)")
                }
                Verdict::Inconclusive { seeds_needed: n } => {
                    format!("no shift shown; equivalence not shown (about {n} seeds needed), not gating")
                }
                Verdict::Equivalent => "equivalent".to_string(),
            };
            if d.starts_with("moved") || d.starts_with("significant") {
                any_regression = true;
            }
            (t.diff.lo, t.diff.hi, t.p_tost, t.p_difference, d)
        };
        checks.push(MetricCheck {
            metric: name.into(),
            baseline_mean: bmean,
            current_mean: cmean,
            difference: cmean - bmean,
            ci_lo: lo,
            ci_hi: hi,
            margin,
            p_tost,
            p_difference: p_diff,
            identical,
            decision,
        });
    }
    let verdict = if any_regression {
        "regression"
    } else if any_inconclusive {
        "inconclusive"
    } else {
        "unchanged"
    };
    Ok(GateResult {
        baseline: path.to_path_buf(),
        scene_hash_baseline: b.scene_hash.clone(),
        scene_hash_current: current_hash.into(),
        checks,
        verdict: verdict.into(),
        seeds_needed,
    })
}

/// Markdown report of a gate decision.
pub fn render(r: &GateResult) -> String {
    let mut s = String::new();
    let head = match r.verdict.as_str() {
        "unchanged" => "Unchanged: every metric is within tolerance of the baseline.".to_string(),
        "regression" => "REGRESSION: results moved beyond tolerance.".to_string(),
        _ => format!(
            "Inconclusive: the re-run could not show equivalence or a shift{}.",
            r.seeds_needed
                .map(|n| format!("; about {n} seeds needed"))
                .unwrap_or_default()
        ),
    };
    let _ = writeln!(
        s,
        "# Regression gate: {}\n\n**{head}**\n",
        r.baseline.display()
    );
    if r.scene_hash_baseline != r.scene_hash_current {
        let _ = writeln!(
            s,
            "Note: scene hash {} differs from the baseline's {}.\n",
            r.scene_hash_current, r.scene_hash_baseline
        );
    }
    let _ = writeln!(s, "| metric | baseline mean | current mean | difference | 90% CI | tolerance | p TOST | p (Δ = 0) | decision |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for c in &r.checks {
        let _ = writeln!(
            s,
            "| {} | {:.5} | {:.5} | {:+.5} ({:+.2}%) | [{:+.5}, {:+.5}] | ±{:.5} | {:.3} | {:.3} | {} |",
            c.metric,
            c.baseline_mean,
            c.current_mean,
            c.difference,
            100.0 * c.difference / c.baseline_mean,
            c.ci_lo,
            c.ci_hi,
            c.margin,
            c.p_tost,
            c.p_difference,
            c.decision
        );
    }
    s
}
