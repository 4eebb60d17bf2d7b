//! The regression gate in both directions: a physics change (friction +10%) fires it; a
//! harmless change (another output interval) and a change that only perturbs round-off
//! (dt -0.25%, which makes the chaotic discharge differ bit for bit) do not; the committed
//! baseline passes with the current engine, and so does the engine on two threads. Exit status 0 unchanged, 1 regression, 2 could not
//! run.
//!
//! The baseline has 16 seeds of a 1200-sphere funnel and a 3% tolerance. Measured when it was
//! made: friction +10% moved t50 by +2.0%, t95 by +1.7% and the flow rate by -1.9%
//! (p < 0.005 each: regression); dt -0.25% moved them by -0.04%, -0.24%, -0.18% (90% CIs within
//! +-0.9%: unchanged). After an engine change that alters round-off the re-run differs from
//! the baseline chaotically but stays equivalent; refresh the baseline on purpose with
//! `freshdem gate --baseline reference_inputs/baselines/gate_small.json --update`.

use std::process::Command;

const BASELINE: &str = "reference_inputs/baselines/gate_small.json";

fn gate(scene: Option<&str>) -> (i32, String) {
    gate_with(scene, &[])
}

fn gate_with(scene: Option<&str>, extra: &[&str]) -> (i32, String) {
    let mut args = vec!["gate", "--baseline", BASELINE, "--quiet"];
    if let Some(s) = scene {
        args.extend(["--scene", s]);
    }
    args.extend_from_slice(extra);
    let r = Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args(&args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr)
    );
    (r.status.code().unwrap_or(-1), text)
}

fn variant(dir: &std::path::Path, name: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string("reference_inputs/gate_small.toml").unwrap();
    assert!(text.contains(from), "{from}");
    let p = dir.join(name);
    std::fs::write(&p, text.replace(from, to)).unwrap();
    p.to_str().unwrap().to_string()
}

/// The table rows of the metrics (baseline mean, current mean, ...).
fn table(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with("| t") || l.starts_with("| flow"))
        .map(String::from)
        .collect()
}

#[test]
fn committed_baseline_passes_and_the_output_interval_changes_nothing() {
    let (code, text) = gate(None);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("Unchanged"), "{text}");
    let dir = tempfile::tempdir().unwrap();
    let s = variant(
        dir.path(),
        "i.toml",
        "interval = 0.01 ",
        "interval = 0.005 ",
    );
    let (code_i, text_i) = gate(Some(&s));
    assert_eq!(code_i, 0, "output interval: {text_i}");
    // the output interval does not touch the dynamics: the very same numbers
    assert_eq!(table(&text), table(&text_i));
}

#[test]
fn friction_plus_10_percent_fires() {
    let dir = tempfile::tempdir().unwrap();
    let s = variant(
        dir.path(),
        "f.toml",
        "friction = 0.5          # particle-particle",
        "friction = 0.55         # particle-particle",
    );
    let s2 = std::fs::read_to_string(&s)
        .unwrap()
        .replace("wall_friction = 0.5 ", "wall_friction = 0.55 ");
    std::fs::write(&s, s2).unwrap();
    let (code, text) = gate(Some(&s));
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("REGRESSION"), "{text}");
}

#[test]
fn a_round_off_change_does_not_fire() {
    let dir = tempfile::tempdir().unwrap();
    let s = variant(dir.path(), "dt.toml", "dt = 4.0e-5 ", "dt = 3.99e-5 ");
    let (code, text) = gate(Some(&s));
    assert_eq!(code, 0, "round-off-level change: {text}");
    assert!(
        !text.contains("identical"),
        "the dt change must actually perturb the runs: {text}"
    );
}

/// Performance issue: the two-thread engine sums forces in another order (round-off), so its
/// discharges differ from the one-thread baseline bit for bit, and must stay equivalent.
#[test]
fn two_threads_are_equivalent_to_the_one_thread_baseline() {
    let (code, text) = gate_with(None, &["--threads", "2"]);
    assert_eq!(
        code, 0,
        "two threads against the one-thread baseline: {text}"
    );
    assert!(
        !text.contains("identical"),
        "two threads must actually perturb the runs: {text}"
    );
}

#[test]
fn a_missing_baseline_is_exit_2() {
    let r = Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args([
            "gate",
            "--baseline",
            "reference_inputs/baselines/none.json",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("none.json"));
}
