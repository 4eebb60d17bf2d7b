//! Time-dependent flow, checks that must hold: t95 rises with elapsed time at rest
//! (statistically, over paired seeds), faster when warmer; a re-mixing lowers t95 but not back
//! to the zero-age value once hydrate links have formed; zero elapsed time with the aging
//! effects on reproduces the zero-age result (the regression gate says unchanged); a funnel
//! that blocks is reported blocked with its retained mass; a scene where the hydrated
//! particles join into one big clump stays stable. The kinetics against closed forms are the
//! unit tests of `src/aging/`.

use std::path::Path;
use std::process::Command;

fn freshdem(args: &[&str]) -> (i32, String) {
    let r = Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args(args)
        .output()
        .unwrap();
    (
        r.status.code().unwrap_or(-1),
        format!(
            "{}{}",
            String::from_utf8_lossy(&r.stdout),
            String::from_utf8_lossy(&r.stderr)
        ),
    )
}

fn scene_with(dir: &Path, name: &str, edits: &[(&str, &str)]) -> String {
    let mut text = std::fs::read_to_string("reference_inputs/aging_small.toml").unwrap();
    for (a, b) in edits {
        assert!(text.contains(a), "{a}");
        text = text.replacen(a, b, 1);
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// A rise from `a` to `b`, paired over seeds, by either of two tests, each at a one-sided level
/// of at most 2.5% (so together at most 4.1%): the 95% t interval of the mean difference lies
/// above zero, or every seed rises (a sign test: under "no change" each difference is as likely
/// positive as negative, and all 6 positive has probability 1/64). The sign test is there for
/// the transient jams: now and then an arch holds for a while in one seed (t95 about 1.2 s
/// against 0.45-0.65 s), that seed's difference is many times the others', and its weight in
/// the sample sd puts the t interval across zero although every seed rises (seen after a
/// round-off change, reports/performance.md).
fn rises(a: &[f64], b: &[f64]) -> bool {
    assert_eq!(a.len(), b.len());
    assert!(a.len() >= 6, "the sign test needs 6 seeds for 1/64");
    let (_, lo, _) = paired(a, b);
    lo > 0.0 || a.iter().zip(b).all(|(x, y)| y > x)
}

/// Differences b - a per seed, for the messages.
fn diffs(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| y - x).collect()
}

/// Paired difference b - a over seeds: (mean, lower and upper 95% bounds).
fn paired(a: &[f64], b: &[f64]) -> (f64, f64, f64) {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    let ci = freshdem::analysis::stats::mean_ci(&d, 0.95).unwrap();
    (ci.mean, ci.lo, ci.hi)
}

fn series<'a>(v: &'a serde_json::Value, name: &str, elapsed: f64) -> &'a serde_json::Value {
    v["points"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| {
            p["series"].as_str().unwrap().starts_with(name)
                && p["elapsed_min"].as_f64() == Some(elapsed)
        })
        .unwrap_or_else(|| panic!("no point {name} at {elapsed} min"))
}

fn by_seed(p: &serde_json::Value) -> Vec<f64> {
    p["t95_by_seed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn flow_time_rises_with_elapsed_time_faster_when_warmer_and_remixing_recovers_part() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("age");
    let cache = dir.path().join("cache");
    let (code, text) = freshdem(&[
        "age",
        "reference_inputs/aging_small.toml",
        "--elapsed",
        "0,60,120",
        "--temperature",
        "20,10,30",
        "--remix-at",
        "60",
        // 6 seeds: with 4, one seed's transient jam at 60 min (t95 0.553 s against 0.45-0.48 s
        // for the others) put the paired 60 -> 120 min bound at -0.020 s, below the -1% line
        "--seeds",
        "6",
        "--out",
        out.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("aging.json")).unwrap()).unwrap();
    assert!(out.join("flow_time.svg").is_file() && out.join("aging.md").is_file());

    // at rest, 20 C: t95 does not decrease with elapsed time (paired over the same packings)
    let t0 = by_seed(series(&v, "20 C, at rest", 0.0));
    let t60 = by_seed(series(&v, "20 C, at rest", 60.0));
    let t120 = by_seed(series(&v, "20 C, at rest", 120.0));
    assert!(
        rises(&t0, &t120),
        "t95(120 min) - t95(0) per seed: {:?}",
        diffs(&t0, &t120)
    );
    // not lower by more than 1%: a jam at both times only widens this interval
    let (d, lo, _) = paired(&t60, &t120);
    assert!(
        d > 0.0 && lo > -0.01 * t60[0],
        "t95(120) - t95(60): {d} [{lo}, ..]"
    );
    let (d, _, _) = paired(&t0, &t60);
    assert!(d > 0.0, "t95(60) - t95(0): {d}");

    // warmer: hydration advances faster (equivalent age), so t95 rises faster
    let cold = by_seed(series(&v, "10 C, at rest", 120.0));
    let warm = by_seed(series(&v, "30 C, at rest", 120.0));
    assert!(
        rises(&cold, &warm),
        "t95 at 120 min, 30 C - 10 C per seed: {:?}",
        diffs(&cold, &warm)
    );
    let h = |name: &str| {
        series(&v, name, 120.0)["hydration_degree"]
            .as_f64()
            .unwrap()
    };
    assert!(h("30 C") > h("20 C") && h("20 C") > h("10 C"));

    // re-mixed at 60 min: at 120 min lower than at rest, higher than at zero age (the hydrate
    // links formed before the re-mix are gone for good, the new ones since then are not)
    let remixed = by_seed(series(&v, "20 C, re-mixed", 120.0));
    assert!(
        rises(&remixed, &t120),
        "at rest - re-mixed at 120 min per seed: {:?}",
        diffs(&remixed, &t120)
    );
    assert!(
        rises(&t0, &remixed),
        "re-mixed at 120 min - zero age per seed: {:?}",
        diffs(&t0, &remixed)
    );
    // right at the re-mix nothing is flocculated and no clump is left: the zero-age state
    let at_remix = series(&v, "20 C, re-mixed", 60.0);
    assert_eq!(at_remix["clumped_particles_mean"].as_f64(), Some(0.0));
    assert_eq!(
        by_seed(at_remix),
        t0,
        "same packings, same state: the same numbers"
    );
}

#[test]
fn zero_elapsed_time_reproduces_the_zero_age_result() {
    let dir = tempfile::tempdir().unwrap();
    // the zero-age scene: the same scene without the aging effects
    let zero = scene_with(
        dir.path(),
        "zero.toml",
        &[(
            "effects = [\"gravity\", \"friction\", \"bonds\", \"flocculation\", \"hydration\"]",
            "effects = [\"gravity\", \"friction\"]",
        )],
    );
    let zero_text = std::fs::read_to_string(&zero).unwrap();
    let cut = zero_text.find("[bonds]").unwrap();
    std::fs::write(&zero, &zero_text[..cut]).unwrap();
    let aged = scene_with(
        dir.path(),
        "aged0.toml",
        &[("elapsed = 3600.0", "elapsed = 0.0")],
    );
    let baseline = dir.path().join("zero.json");
    let b = baseline.to_str().unwrap();
    let (code, text) = freshdem(&[
        "gate",
        "--baseline",
        b,
        "--update",
        "--scene",
        &zero,
        "--seeds",
        "16",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = freshdem(&["gate", "--baseline", b, "--scene", &aged, "--quiet"]);
    assert_eq!(
        code, 0,
        "aging on at zero elapsed time must be unchanged:\n{text}"
    );
}

#[test]
fn a_funnel_that_blocks_is_reported_blocked_with_its_retained_mass() {
    let dir = tempfile::tempdir().unwrap();
    // strong flocculation bonds: twenty times the default force factor
    let s = scene_with(dir.path(), "strong.toml", &[("f_e = 1.0 ", "f_e = 20.0 ")]);
    let out = dir.path().join("run");
    let (code, text) = freshdem(&["run", &s, "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["outcome"], "blocked", "{v}");
    let retained = v["retained_mass_kg"].as_f64().unwrap();
    let total = v["total_mass_kg"].as_f64().unwrap();
    assert!(retained > 0.1 * total, "retained {retained} of {total}");
    assert!(v["t95_s"].is_null(), "a blocked funnel has no t95");
}

#[test]
fn hydrated_particles_joining_one_big_clump_stay_stable() {
    let dir = tempfile::tempdir().unwrap();
    // c_h = 20 at 2 h: about 60% of the particles hydrate and the touching ones merge into a
    // few large clumps that touch the walls and the gate
    let s = scene_with(
        dir.path(),
        "clumped.toml",
        &[
            ("elapsed = 3600.0", "elapsed = 7200.0"),
            ("c_h = 1.0 ", "c_h = 20.0 "),
        ],
    );
    let out = dir.path().join("run");
    let (code, text) = freshdem(&["run", &s, "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "the watchdog must not stop it:\n{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let a = &v["aging"];
    let clumped = a["clumped_particles"].as_f64().unwrap();
    let clumps = a["clumps"].as_f64().unwrap();
    assert!(
        clumped > 600.0,
        "most of the 1200 particles are in clumps: {clumped}"
    );
    assert!(
        clumped / clumps > 20.0,
        "large clumps: {clumped} particles in {clumps} clumps"
    );
    let outcome = v["outcome"].as_str().unwrap();
    assert!(outcome == "blocked" || outcome == "empty", "{outcome}");
}
