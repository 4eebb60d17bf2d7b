//! Two threads against one (performance issue): the two-thread force pass sums the same
//! contact forces in another order, so it must agree with one thread to round-off step by step,
//! be deterministic itself, and be statistically equivalent over whole discharges (that last
//! check is the regression gate's, in tests/gate.rs).

mod common;

use common::{freshdem_ok, gate_small_packed, gate_small_setup, Frictional, FRICTIONAL};
use freshdem::engine::{Sphere, World};
use freshdem::run::native::{build_world, insertion_spheres};
use freshdem::scene::Setup;
use std::process::Command;

fn world(setup: &Setup, spheres: &[Sphere], threads: usize) -> World<Frictional> {
    let mut w = build_world(setup, FRICTIONAL, spheres).unwrap();
    w.set_threads(threads).unwrap();
    w
}

/// Largest position difference between the two worlds over all spheres, matched by id, in
/// units of the radius.
fn max_gap(a: &World<Frictional>, b: &World<Frictional>, r: f64) -> f64 {
    let mut by_id = std::collections::HashMap::new();
    for s in b.spheres() {
        by_id.insert(s.id, s.pos);
    }
    a.spheres()
        .iter()
        .map(|s| (s.pos - by_id[&s.id]).length() / r)
        .fold(0.0, f64::max)
}

#[test]
fn two_threads_agree_with_one_to_round_off_over_the_first_steps() {
    let setup = gate_small_setup();
    let spheres = gate_small_packed(&setup);
    let mut one = world(&setup, &spheres, 1);
    let mut two = world(&setup, &spheres, 2);
    let n = two.particles.len();
    let m = two.thread_split().unwrap();
    assert!(
        m > n / 5 && m < 4 * n / 5,
        "split {m} of {n}: both threads work"
    );
    // the first force pass on two threads (the one in `build_world` ran on one): the same
    // forces up to the order of summation. Both worlds repeat the pass, so both histories move
    // on by the same one pass.
    one.compute_forces();
    two.compute_forces();
    let fmax = one
        .particles
        .force
        .iter()
        .map(|f| f.length())
        .fold(0.0, f64::max);
    let same_order = one
        .particles
        .force
        .iter()
        .zip(&two.particles.force)
        .filter(|(a, b)| a == b)
        .count();
    let worst = one
        .particles
        .force
        .iter()
        .zip(&two.particles.force)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max);
    println!("MEASURED first pass: {same_order}/{n} forces bit-identical, worst |dF| = {worst:.3e} N of max {fmax:.3e} N");
    assert!(
        worst <= 1e-13 * fmax,
        "forces differ beyond round-off: {worst:e}"
    );
    // and over 200 steps of a packed bed with the gate closed, then 200 after it opens
    let r = setup.r_max;
    for _ in 0..200 {
        one.step();
        two.step();
    }
    let settled = max_gap(&one, &two, r);
    one.open_gate();
    two.open_gate();
    for _ in 0..200 {
        one.step();
        two.step();
    }
    let flowing = max_gap(&one, &two, r);
    println!("MEASURED position gap / radius: {settled:.3e} after 200 steps closed, {flowing:.3e} after 200 more open");
    assert!(settled < 1e-9 && flowing < 1e-8, "{settled:e} {flowing:e}");
    assert_eq!(one.particles.len(), two.particles.len());
}

#[test]
fn two_thread_runs_are_deterministic_and_say_so() {
    let dir = tempfile::tempdir().unwrap();
    let scene = "reference_inputs/vfunnel_small.toml";
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    for d in [&a, &b] {
        freshdem_ok(&[
            "run",
            scene,
            "--threads",
            "2",
            "--out",
            d.to_str().unwrap(),
            "--quiet",
        ]);
    }
    for f in ["packing.csv", "discharge.csv", "exits.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between two identical two-thread runs"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["threads"], 2);
    assert_eq!(summary["outcome"], "empty");
}

#[test]
fn a_bad_thread_count_is_an_error_naming_the_field() {
    let out = Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args([
            "run",
            "reference_inputs/vfunnel_small.toml",
            "--threads",
            "3",
            "--out",
            "x",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--threads 3") && err.contains("1 or 2"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("reference_inputs/vfunnel_small.toml").unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, format!("{text}\n[parallel]\nthreads = 0\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args(["check", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("parallel.threads") && err.contains("bad.toml"),
        "{err}"
    );
}

/// The benchmark's baseline for "a scene without aging pays nothing for it" is the step compiled
/// without the optional effect stages; it must be the same physics, bit for bit.
#[test]
fn the_step_without_optional_effect_stages_is_the_same_physics() {
    let setup = gate_small_setup();
    let spheres = insertion_spheres(&setup);
    let mut full = world(&setup, &spheres, 1);
    let mut bare = world(&setup, &spheres, 1);
    for k in 0..3000 {
        if k == 2000 {
            full.open_gate();
            bare.open_gate();
        }
        full.step();
        bare.step_without_optional_effects();
    }
    assert_eq!(full.particles.pos, bare.particles.pos);
    assert_eq!(full.particles.vel, bare.particles.vel);
    assert_eq!(full.exits, bare.exits);
}
