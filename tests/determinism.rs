//! Determinism: the same scene and seed give byte-identical outputs single-threaded, and a
//! discharge from the written packing is the discharge of the full run.

mod common;

use common::freshdem_ok as freshdem;
use std::path::Path;

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn same_scene_and_seed_give_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let scene = "reference_inputs/vfunnel_small.toml";
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let c = dir.path().join("c");
    freshdem(&["run", scene, "--out", a.to_str().unwrap(), "--quiet"]);
    freshdem(&["run", scene, "--out", b.to_str().unwrap(), "--quiet"]);
    for f in ["packing.csv", "discharge.csv", "exits.csv"] {
        assert_eq!(
            read(&a.join(f)),
            read(&b.join(f)),
            "{f} differs between identical runs"
        );
    }
    // the discharge starts from the packing as written: re-running from it reproduces it
    let packing = a.join("packing.csv");
    freshdem(&[
        "run",
        scene,
        "--packing",
        packing.to_str().unwrap(),
        "--out",
        c.to_str().unwrap(),
        "--quiet",
    ]);
    for f in ["discharge.csv", "exits.csv"] {
        assert_eq!(
            read(&a.join(f)),
            read(&c.join(f)),
            "{f}: run --packing differs from the full run"
        );
    }
    // and the run did discharge the funnel
    let summary: serde_json::Value =
        serde_json::from_slice(&read(&a.join("summary.json"))).unwrap();
    assert_eq!(summary["outcome"], "empty");
    assert_eq!(summary["particle_count"], 300);
    let t95 = summary["t95_s"].as_f64().unwrap();
    assert!(t95 > 0.05 && t95 < 5.0, "t95 = {t95}");
}

#[test]
fn a_different_seed_gives_a_different_packing() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("reference_inputs/vfunnel_small.toml").unwrap();
    let scene2 = dir.path().join("seed2.toml");
    std::fs::write(&scene2, text.replace("seed = 1 ", "seed = 2 ")).unwrap();
    let p1 = dir.path().join("p1.csv");
    let p2 = dir.path().join("p2.csv");
    freshdem(&[
        "fill",
        "reference_inputs/vfunnel_small.toml",
        "--out",
        p1.to_str().unwrap(),
        "--quiet",
    ]);
    freshdem(&[
        "fill",
        scene2.to_str().unwrap(),
        "--out",
        p2.to_str().unwrap(),
        "--quiet",
    ]);
    assert_ne!(read(&p1), read(&p2));
}
