//! Funnel discharge of templated clumps (two- and four-sphere clumps,
//! `reference_inputs/vfunnel_clumps.toml`: 500 bodies, 1486–1500 member spheres), native
//! against YADE 2023.02a (`O.bodies.clump` with the matching `discretization`) from the same
//! packings and clump groups. Compared statistically: the times to 50 % and 90 % of the mass
//! and the discharge curve. Two scatters set the tolerances: between fills (5 fill seeds), and
//! between two equally valid simulations of the same packing (native at dt and at 0.99 dt:
//! the flow is chaotic, so paired runs drift apart after about 0.2 s by as much as different
//! fills do on t50, while their early discharge agrees to the particle). A paired difference
//! must be within 3 times the larger of the two.
//! LIGGGHTS (`fix multisphere`), same packings: `peers_clump_funnel_liggghts.rs` (probe: `peers_clump_drop.rs`).
//! Runs for real; needs yade.

mod common;

use common::curves::{curve, mean_sd, rms, time_to};
use common::peers::peer_available;
use freshdem::io::packing::PackedParticle;
use freshdem::peers::Engine;
use freshdem::run::native::{discharge_from_packing_bodies, fill_and_settle_bodies};
use freshdem::run::peer::{run_deck, write_deck_bodies};
use freshdem::run::RunOptions;
use freshdem::scene::{parse_scene, Setup};
use std::path::Path;
use std::time::Duration;

fn setup(seed: u64) -> Setup {
    let s = std::fs::read_to_string("reference_inputs/vfunnel_clumps.toml").unwrap();
    let s = s.replace(
        "seed = 1                # seed of the fill",
        &format!("seed = {seed}"),
    );
    let l = parse_scene(&s, Path::new("vfunnel_clumps.toml")).unwrap_or_else(|e| panic!("{e}"));
    Setup::new(&l).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn clump_funnel_native_against_yade() {
    if !peer_available(Engine::Yade) {
        return;
    }
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    let ts: Vec<f64> = (1..=16).map(|k| 0.05 * k as f64).collect();
    let mut native = Vec::new();
    for seed in 1..=5u64 {
        let s = setup(seed);
        let (spheres, groups, _) = fill_and_settle_bodies(&s, &opts).unwrap();
        let pk: Vec<PackedParticle> = spheres
            .iter()
            .map(|q| PackedParticle {
                id: q.id,
                pos: q.pos,
                radius: q.radius,
                material: q.material,
            })
            .collect();
        let d = discharge_from_packing_bodies(&s, &pk, &groups, &opts).unwrap();
        assert_eq!(d.exits.len(), pk.len(), "seed {seed}: the funnel empties");
        let t50 = time_to(&d.exits, d.total_mass, 0.5);
        let t90 = time_to(&d.exits, d.total_mass, 0.9);
        eprintln!(
            "native seed {seed}: {} clumps, {} spheres, t50 {t50:.4} s, t90 {t90:.4} s",
            groups.len(),
            pk.len()
        );
        // the same packing, dt x 0.99: how far two valid runs drift apart
        let mut s2 = s.clone();
        s2.dt *= 0.99;
        let d2 = discharge_from_packing_bodies(&s2, &pk, &groups, &opts).unwrap();
        let pair = (
            time_to(&d2.exits, d2.total_mass, 0.5) - t50,
            time_to(&d2.exits, d2.total_mass, 0.9) - t90,
            curve(&d2.exits, d2.total_mass, &ts),
        );
        native.push((
            s,
            pk,
            groups,
            t50,
            t90,
            curve(&d.exits, d.total_mass, &ts),
            pair,
        ));
    }
    let p50 = rms(&native.iter().map(|n| n.6 .0).collect::<Vec<_>>());
    let p90 = rms(&native.iter().map(|n| n.6 .1).collect::<Vec<_>>());
    let p_t: Vec<f64> = (0..ts.len())
        .map(|k| {
            rms(&native
                .iter()
                .map(|n| n.6 .2[k] - n.5[k])
                .collect::<Vec<_>>())
        })
        .collect();
    eprintln!("native paired (dt vs 0.99 dt) rms differences: t50 {p50:.4} s, t90 {p90:.4} s");
    let (m50, sd50) = mean_sd(&native.iter().map(|n| n.3).collect::<Vec<_>>());
    let (m90, sd90) = mean_sd(&native.iter().map(|n| n.4).collect::<Vec<_>>());
    let sd_t: Vec<f64> = (0..ts.len())
        .map(|k| mean_sd(&native.iter().map(|n| n.5[k]).collect::<Vec<_>>()).1)
        .collect();
    eprintln!("native over 5 fills: t50 {m50:.4} +- {sd50:.4} s, t90 {m90:.4} +- {sd90:.4} s");
    let (mut d50, mut d90) = (Vec::new(), Vec::new());
    let tol50 = 3.0 * (2f64.sqrt() * sd50).max(p50);
    let tol90 = 3.0 * (2f64.sqrt() * sd90).max(p90);
    for (k, (s, pk, groups, t50, t90, nc, _)) in native.iter().take(3).enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let deck =
            write_deck_bodies(s, Engine::Yade, Some(pk), groups, &dir.path().join("deck")).unwrap();
        let (d, _) = run_deck(s, &deck, Duration::from_secs(1800)).unwrap();
        assert_eq!(d.exits.len(), pk.len(), "YADE empties the funnel");
        let y50 = time_to(&d.exits, d.total_mass, 0.5);
        let y90 = time_to(&d.exits, d.total_mass, 0.9);
        let yc = curve(&d.exits, d.total_mass, &ts);
        eprintln!("packing {}: t50 native {t50:.4} yade {y50:.4}; t90 native {t90:.4} yade {y90:.4} ({:.0} s YADE wall)", k + 1, d.cost.wall_time_s);
        assert!(
            (y50 - t50).abs() <= tol50,
            "packing {}: t50 (tolerance {tol50})",
            k + 1
        );
        assert!(
            (y90 - t90).abs() <= tol90,
            "packing {}: t90 (tolerance {tol90})",
            k + 1
        );
        for (j, t) in ts.iter().enumerate() {
            // plus 1 % of the mass (about 5 clumps) for the discreteness
            let tol = 3.0 * (2f64.sqrt() * sd_t[j]).max(p_t[j]) + 0.01;
            assert!(
                (yc[j] - nc[j]).abs() <= tol,
                "packing {}: at {t:.2} s native {:.3} yade {:.3} (tolerance {tol:.3})",
                k + 1,
                nc[j],
                yc[j]
            );
        }
        d50.push(y50 - t50);
        d90.push(y90 - t90);
    }
    // the mean paired difference over the 3 packings: within 3 sd of a mean of 3 differences
    let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (a, b) = (m(&d50), m(&d90));
    eprintln!("yade - native: t50 {d50:?} (mean {a:.4}, tolerance {:.4}), t90 {d90:?} (mean {b:.4}, tolerance {:.4})", tol50 / 3f64.sqrt(), tol90 / 3f64.sqrt());
    assert!(a.abs() <= tol50 / 3f64.sqrt(), "mean t50 difference {a}");
    assert!(b.abs() <= tol90 / 3f64.sqrt(), "mean t90 difference {b}");
}
