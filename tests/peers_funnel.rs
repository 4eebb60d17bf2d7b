//! The tiny funnel (200 spheres, r = 2.5 mm, lattice packing at rest, outlet open) through each
//! real peer: completes well under a minute, everything is discharged, outputs are consistent.
//! Plus the fill path (peer fills and settles itself) on 120 spheres.

mod common;

use std::time::{Duration, Instant};

use freshdem::peers::scene::PeerFill;
use freshdem::peers::{
    run_liggghts, run_yade, testkit, write_common_outputs, write_liggghts_deck, write_yade_deck,
    Engine, PeerOutput,
};
use glam::DVec3;

fn check_output(engine: Engine, out: &PeerOutput, n: usize) {
    assert_eq!(out.particle_count, n, "{engine}");
    assert_eq!(
        out.exits.len(),
        n,
        "{engine}: everything should leave the funnel within 1 s"
    );
    let m: f64 = out.exits.iter().map(|e| e.2).sum();
    assert!(
        (m / out.total_mass - 1.0).abs() < 1e-12,
        "{engine}: {m} vs {}",
        out.total_mass
    );
    let last = out.discharge.last().unwrap();
    assert_eq!(last.1 as usize, n);
    // monotone series starting at (0, 0, 0)
    assert_eq!(out.discharge[0], (0.0, 0, 0.0));
    assert!(out
        .discharge
        .windows(2)
        .all(|w| w[1].0 > w[0].0 && w[1].1 >= w[0].1));
    // exit times sorted and non-negative
    assert!(out.exits.windows(2).all(|w| w[1].1 >= w[0].1) && out.exits[0].1 >= 0.0);
    // the free-fall time from the lowest layer (z = 2.6 mm) to the sink (z = -20 mm) is
    // sqrt(2 * 0.0226 / 9.81) = 0.068 s: nothing can exit earlier
    assert!(
        out.exits[0].1 > 0.06,
        "{engine}: first exit at {}",
        out.exits[0].1
    );
}

fn half_time(out: &PeerOutput) -> f64 {
    out.exits[out.exits.len() / 2].1
}

#[test]
fn tiny_funnel_both_peers() {
    let mut results = Vec::new();
    for engine in [Engine::Liggghts, Engine::Yade] {
        if !common::peers::peer_available(engine) {
            continue;
        }
        let dir = tempfile::Builder::new()
            .prefix(&format!("funnel_{engine}_"))
            .tempdir()
            .unwrap();
        let scene = testkit::tiny_funnel_scene(&dir.path().join("in"), 200).unwrap();
        let t0 = Instant::now();
        let out = match engine {
            Engine::Liggghts => run_liggghts(
                &write_liggghts_deck(&scene, dir.path()).unwrap(),
                Duration::from_secs(60),
            ),
            Engine::Yade => run_yade(
                &write_yade_deck(&scene, dir.path()).unwrap(),
                Duration::from_secs(60),
            ),
        }
        .unwrap_or_else(|e| panic!("{e}"));
        let wall = t0.elapsed();
        check_output(engine, &out, 200);
        write_common_outputs(&out, dir.path()).unwrap();
        assert!(dir.path().join("exits.csv").exists());
        // particle-steps: particles present in each output interval x steps of that interval
        let mut ps = 0.0;
        for w in out.discharge.windows(2) {
            ps += (out.particle_count as f64 - w[0].1 as f64) * (w[1].0 - w[0].0) / scene.dt;
        }
        println!(
            "MEASURED {engine} tiny funnel: {} steps, wall {:.2} s total ({:.3} s discharge loop), {:.3e} particle-steps/s, t50 {:.4} s, t_last {:.4} s",
            out.steps, wall.as_secs_f64(), out.wall_time_discharge, ps / out.wall_time_discharge, half_time(&out), out.exits.last().unwrap().1
        );
        results.push(half_time(&out));
    }
    if results.len() == 2 {
        // Same scene and contact law: the median exit times agree within 10 % (discharge of a
        // 200-sphere lattice is chaotic after the first collisions; measured difference ~1 %).
        assert!((results[0] / results[1] - 1.0).abs() < 0.10, "{results:?}");
    }
}

#[test]
fn fill_and_settle_both_peers() {
    for engine in [Engine::Liggghts, Engine::Yade] {
        if !common::peers::peer_available(engine) {
            continue;
        }
        let dir = tempfile::Builder::new()
            .prefix(&format!("fill_{engine}_"))
            .tempdir()
            .unwrap();
        let mut scene = testkit::tiny_funnel_scene(&dir.path().join("in"), 1).unwrap();
        scene.packing = None;
        scene.fill = Some(PeerFill {
            count: 120,
            radii: vec![(0.0025, 0.7), (0.002, 0.3)],
            region_lo: DVec3::new(-0.02, -0.012, 0.02),
            region_hi: DVec3::new(0.02, 0.012, 0.055),
        });
        scene.settle_time = 0.15;
        let out = match engine {
            Engine::Liggghts => run_liggghts(
                &write_liggghts_deck(&scene, dir.path()).unwrap(),
                Duration::from_secs(60),
            ),
            Engine::Yade => run_yade(
                &write_yade_deck(&scene, dir.path()).unwrap(),
                Duration::from_secs(60),
            ),
        }
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(out.particle_count, 120, "{engine}");
        assert_eq!(out.exits.len(), 120, "{engine}");
        // settled: every particle rests above the gate plane at the opening
        assert!(
            out.packing_at_gate
                .iter()
                .all(|p| p.pos.z > 0.0 && p.pos.z < 0.06),
            "{engine}"
        );
        assert!(out.wall_time_settle > 0.0);
        println!(
            "MEASURED {engine} fill: settle wall {:.2} s, discharge wall {:.2} s, t50 {:.4}",
            out.wall_time_settle,
            out.wall_time_discharge,
            half_time(&out)
        );
    }
}

#[test]
fn liggghts_model_variants_run() {
    // Every contact/rolling variant produces a deck LIGGGHTS accepts and runs to the end;
    // YADE refuses the ones it cannot represent with PeerError::Unsupported.
    use freshdem::peers::{PeerContact, PeerError, Rolling};
    let variants: Vec<(&str, PeerContact, Rolling)> = vec![
        (
            "cdt",
            PeerContact::default(),
            Rolling::ConstantTorque { mu_r: 0.1 },
        ),
        (
            "epsd2",
            PeerContact::default(),
            Rolling::Epsd2 { mu_r: 0.1 },
        ),
        (
            "attractive",
            PeerContact::HertzMindlin {
                keep_attractive_normal: true,
            },
            Rolling::None,
        ),
        (
            "linear",
            PeerContact::Linear {
                kn: 2000.0,
                kt: 1500.0,
            },
            Rolling::None,
        ),
    ];
    for (name, contact, rolling) in variants {
        let dir = tempfile::Builder::new()
            .prefix(&format!("variant_{name}_"))
            .tempdir()
            .unwrap();
        let mut scene = testkit::tiny_funnel_scene(&dir.path().join("in"), 100).unwrap();
        scene.contact = contact;
        scene.material.rolling = rolling;
        let y = write_yade_deck(&scene, &dir.path().join("yade"));
        assert!(
            matches!(y, Err(PeerError::Unsupported { .. })),
            "{name}: {y:?}"
        );
        if !common::peers::peer_available(Engine::Liggghts) {
            continue;
        }
        let deck = write_liggghts_deck(&scene, dir.path()).unwrap();
        let script = std::fs::read_to_string(&deck.script).unwrap();
        assert_eq!(
            script.contains("rolling_friction"),
            rolling != Rolling::None,
            "{name}"
        );
        let out =
            run_liggghts(&deck, Duration::from_secs(60)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(out.exits.len(), 100, "{name}");
        println!(
            "MEASURED liggghts variant {name}: t50 {:.4} s",
            half_time(&out)
        );
    }
}
