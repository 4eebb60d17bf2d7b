//! A campaign's runs at once (`--jobs`) give the results of the runs one at a time, byte for
//! byte, and a failure is reported as the first failed run in (seed, engine) order.

use std::path::Path;
use std::process::Command;

fn study(knob: &str, values: &str, jobs: usize, dir: &Path) -> std::process::Output {
    let (out, cache) = (dir.join("report"), dir.join("cache"));
    Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args([
            "study",
            "reference_inputs/vfunnel_small.toml",
            "--knob",
            knob,
        ])
        .args(["--values", values, "--seeds", "3", "--quiet"])
        .args(["--jobs", &jobs.to_string()])
        .args(["--out", out.to_str().unwrap()])
        .args(["--cache", cache.to_str().unwrap()])
        .output()
        .unwrap()
}

/// Every file of every run directory under `root`, relative to it, sorted.
fn files(root: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut dirs = vec![root.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else {
                out.push(p.strip_prefix(root).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn two_jobs_give_the_runs_of_one_job_byte_for_byte() {
    let (one, two) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for (jobs, d) in [(1, &one), (2, &two)] {
        let r = study("skin", "0.25,0.5", jobs, d.path());
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let (c1, c2) = (one.path().join("cache"), two.path().join("cache"));
    let names = files(&c1);
    assert_eq!(names, files(&c2));
    // two settings x three seeds, each with its discharge curve and exit times
    assert_eq!(names.iter().filter(|n| n.ends_with("exits.csv")).count(), 6);
    for n in &names {
        let (a, b) = (
            std::fs::read(c1.join(n)).unwrap(),
            std::fs::read(c2.join(n)).unwrap(),
        );
        if n.ends_with("summary.json") {
            // the same run but for its timings
            let strip = |t: &[u8]| -> Vec<String> {
                (String::from_utf8_lossy(t).lines())
                    .filter(|l| !l.contains("time_s") && !l.contains("per_s"))
                    .map(String::from)
                    .collect()
            };
            assert_eq!(strip(&a), strip(&b), "{n}");
        } else {
            assert!(a == b, "{n} differs between --jobs 1 and --jobs 2");
        }
    }
}

#[test]
fn a_failure_among_parallel_runs_is_the_first_in_seed_order() {
    let (one, two) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut said = Vec::new();
    for (jobs, d) in [(1, &one), (2, &two)] {
        // E / 1000: the watchdog stops seed 1's fill (a sphere 76% of its radius into a wall)
        let r = study("stiffness", "1,1000", jobs, d.path());
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let md = std::fs::read_to_string(d.path().join("report").join("study.md")).unwrap();
        let line = md
            .lines()
            .find(|l| l.contains("E / 1000 could not run"))
            .unwrap_or_else(|| panic!("no failure reported with --jobs {jobs}:\n{md}"))
            .to_string();
        assert!(line.contains("native seed 1 failed"), "{line}");
        assert!(line.contains("watchdog stopped the run"), "{line}");
        said.push(line.replace(d.path().to_str().unwrap(), "DIR"));
        // the failed run is kept aside, never as a result
        let runs = d.path().join("cache").join("stiffness_1000").join("native");
        assert!(runs.join("seed1.failed").is_dir());
        assert!(!runs.join("seed1").exists());
    }
    assert_eq!(said[0], said[1]);
}
