//! Funnel discharge of templated clumps (two- and four-sphere clumps,
//! `reference_inputs/vfunnel_clumps.toml`: 500 bodies, 1486–1500 member spheres), native
//! against YADE 2023.02a (`O.bodies.clump` with the matching `discretization`) from the same
//! packings and clump groups. Compared statistically: the times to 50 % and 90 % of the mass
//! and the discharge curve (as its mean over 0.05-0.8 s). Two scatters set the tolerances:
//! between fills (5 fill seeds), and between two equally valid simulations of the same packing
//! (native at dt and at 0.99 dt: the flow is chaotic, so paired runs drift apart after about
//! 0.2 s by as much as different fills do on t50, while their early discharge agrees to the
//! particle). The mean over the 3 YADE packings of the paired differences must be within the
//! Student-t factor (4 degrees of freedom, family-wise 1% over the three checks) times the
//! larger of the two over sqrt 3. Single packings are printed, not judged: a round-off change
//! re-draws every fill, and single draws then moved by more than 3 times an sd from 5 fills
//! (reports/performance.md).
//! LIGGGHTS (`fix multisphere`), same packings: `peers_clump_funnel_liggghts.rs` (probe: `peers_clump_drop.rs`).
//! Runs for real; needs yade.

mod common;

use common::curves::{
    assert_means_within, curve, mean_sd, mean_tolerance, rms, t_factor, time_mean, time_to,
};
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
    // the curve in one number: its mean over the sample times
    let pc = rms(&native
        .iter()
        .map(|n| time_mean(&n.6 .2) - time_mean(&n.5))
        .collect::<Vec<_>>());
    eprintln!("native paired (dt vs 0.99 dt) rms differences: t50 {p50:.4} s, t90 {p90:.4} s, curve mean {pc:.4}");
    let (m50, sd50) = mean_sd(&native.iter().map(|n| n.3).collect::<Vec<_>>());
    let (m90, sd90) = mean_sd(&native.iter().map(|n| n.4).collect::<Vec<_>>());
    let (mc, sdc) = mean_sd(&native.iter().map(|n| time_mean(&n.5)).collect::<Vec<_>>());
    eprintln!("native over 5 fills: t50 {m50:.4} +- {sd50:.4} s, t90 {m90:.4} +- {sd90:.4} s, curve mean {mc:.4} +- {sdc:.4}");
    let (mut d50, mut d90, mut dc) = (Vec::new(), Vec::new(), Vec::new());
    for (k, (s, pk, groups, t50, t90, nc, _)) in native.iter().take(3).enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let deck =
            write_deck_bodies(s, Engine::Yade, Some(pk), groups, &dir.path().join("deck")).unwrap();
        let (d, _) = run_deck(s, &deck, Duration::from_secs(1800)).unwrap();
        assert_eq!(d.exits.len(), pk.len(), "YADE empties the funnel");
        let y50 = time_to(&d.exits, d.total_mass, 0.5);
        let y90 = time_to(&d.exits, d.total_mass, 0.9);
        let yc = curve(&d.exits, d.total_mass, &ts);
        eprintln!("packing {}: t50 native {t50:.4} yade {y50:.4}; t90 native {t90:.4} yade {y90:.4}; curve mean native {:.4} yade {:.4} ({:.0} s YADE wall)", k + 1, time_mean(nc), time_mean(&yc), d.cost.wall_time_s);
        d50.push(y50 - t50);
        d90.push(y90 - t90);
        dc.push(time_mean(&yc) - time_mean(nc));
    }
    // judged on the means over the 3 packings (one run of a chaotic flow per packing is a
    // single draw: it says little alone). Three checks at a family-wise 1%, the sd of 5 fills
    // with its 4 degrees of freedom; plus 1% of the mass (about 5 clumps) for the curve's
    // discreteness
    let q = t_factor(0.01 / 3.0, 4.0);
    let tol50 = mean_tolerance(q, sd50, p50, 3);
    let tol90 = mean_tolerance(q, sd90, p90, 3);
    let tolc = mean_tolerance(q, sdc, pc, 3) + 0.01;
    let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (a, b, c) = (m(&d50), m(&d90), m(&dc));
    eprintln!("yade - native: t50 {d50:.4?} (mean {a:.4}, tolerance {tol50:.4}), t90 {d90:.4?} (mean {b:.4}, tolerance {tol90:.4}), curve mean {dc:.4?} (mean {c:.4}, tolerance {tolc:.4})");
    let checks = [
        ("t50", &d50[..], tol50),
        ("t90", &d90[..], tol90),
        ("curve mean", &dc[..], tolc),
    ];
    assert_means_within("yade", &checks);
}
