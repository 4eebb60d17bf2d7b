//! `freshdem nightly`: every reference scene through native and both peers, a dated report
//! per scene, the key metrics appended to a history CSV, and an index page with trend plots.
//!
//! Resumable: runs are cached under `OUT/cache/<scene>/` keyed by scene hash, engine, seed,
//! version and build, and written atomically; a killed nightly restarted skips what finished.
//! History rows of a (date, scene) are appended once: a restarted night does not duplicate
//! them.
//!
//! Scheduling, e.g. cron at 02:00 every night from the repository root:
//! `0 2 * * * cd /path/to/freshdem && target/release/freshdem nightly --suite reference_inputs/suite.toml --out reports/nightly >> runs/nightly.log 2>&1`

use super::compare_cmd::{compare_into, CompareArgs};
use crate::error::{Error, Result};
use crate::report::compare::ComparisonResult;
use crate::report::nightly::{
    append_history, history_rows, read_history, write_nightly_index, NightlyInput,
};
use crate::scene::load_scene;
use clap::Args;
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct NightlyArgs {
    #[arg(long, default_value = "reference_inputs/suite.toml")]
    pub suite: PathBuf,
    #[arg(long, default_value = "reports/nightly")]
    pub out: PathBuf,
    /// Date of this night, YYYY-MM-DD (default: today, UTC)
    #[arg(long)]
    pub date: Option<String>,
    #[arg(long)]
    pub quiet: bool,
}

/// `reference_inputs/suite.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    pub scenes: Vec<SuiteScene>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteScene {
    pub scene: PathBuf,
    #[serde(default = "default_engines")]
    pub engines: Vec<String>,
    #[serde(default = "default_seeds")]
    pub seeds: u64,
}

fn default_engines() -> Vec<String> {
    vec!["native".into(), "liggghts".into(), "yade".into()]
}

fn default_seeds() -> u64 {
    3
}

pub fn read_suite(path: &Path) -> Result<Suite> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::io::IoError::os(path, e))?;
    toml::from_str(&text).map_err(|e| {
        let line = e
            .span()
            .map(|s| crate::scene::locate::line_of_offset(&text, s.start))
            .unwrap_or(0);
        Error::Other(format!("{}:{line}: {}", path.display(), e.message()))
    })
}

/// Today's date (UTC) as YYYY-MM-DD (Hinnant's civil-from-days algorithm).
pub fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

pub fn nightly(a: NightlyArgs) -> Result<i32> {
    let suite = read_suite(&a.suite)?;
    let date = a.date.clone().unwrap_or_else(today);
    if !(date.len() == 10
        && date.chars().enumerate().all(|(i, c)| {
            if i == 4 || i == 7 {
                c == '-'
            } else {
                c.is_ascii_digit()
            }
        }))
    {
        return Err(Error::Other(format!(
            "--date: expected YYYY-MM-DD, got '{date}'"
        )));
    }
    let history = a.out.join("history.csv");
    let mut failures = Vec::new();
    for s in &suite.scenes {
        let loaded = load_scene(&s.scene)?;
        let name = loaded.scene.name.clone();
        let args = CompareArgs {
            scene: s.scene.clone(),
            engines: s.engines.join(","),
            seeds: s.seeds,
            out: None,
            unpaired: false,
            margin: None,
            cache: None,
            jobs: 1,
            quiet: a.quiet,
        };
        let report_dir = a.out.join(&date).join(&name);
        let cache = a.out.join("cache").join(&name);
        match compare_into(&loaded, &args, &report_dir, &cache) {
            Ok(result) => {
                if !a.quiet {
                    eprintln!("[nightly] {name}: {}", result.overall.sentence);
                }
                append_once(&history, &date, &name, &result)?;
            }
            Err(e) => {
                eprintln!("[nightly] {name}: FAILED: {e}");
                failures.push(name);
            }
        }
    }
    let rows = if history.is_file() {
        read_history(&history)?
    } else {
        Vec::new()
    };
    let index = NightlyInput::new("freshdem nightly", rows);
    write_nightly_index(&index, &a.out)?;
    println!(
        "nightly {date}: index {}",
        a.out.join("index.html").display()
    );
    if failures.is_empty() {
        Ok(0)
    } else {
        eprintln!("failed scenes: {}", failures.join(", "));
        Ok(1)
    }
}

/// Appends the rows of this (date, scene) unless they are already there (a resumed night).
fn append_once(history: &Path, date: &str, scene: &str, result: &ComparisonResult) -> Result<()> {
    if history.is_file()
        && read_history(history)?
            .iter()
            .any(|r| r.date == date && r.scene == scene)
    {
        return Ok(());
    }
    append_history(history, &history_rows(result, date))?;
    Ok(())
}
