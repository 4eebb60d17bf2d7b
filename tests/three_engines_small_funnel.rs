//! A small funnel (300 spheres) discharges in all three engines from the same packings; the
//! curves agree within a tolerance set by the seed-to-seed scatter of the native engine.
//!
//! Tolerance, and why: a discharge is chaotic, so two engines with the same physics started
//! from one packing still drift apart, and by the end of the discharge (t95 rests on the last
//! 15 particles) two runs are as different as two packings: their difference then spreads like
//! sqrt(2) times the between-seed standard deviation sd. One run per packing is one draw, so
//! single packings are printed, not judged: what must hold is that the engine does not shift
//! the result systematically. The peers run K = 4 packings (seeds 1..4); the native engine
//! fills 10 (seeds 1..10, cheap at this size) for sd, with 9 degrees of freedom. Judged: the
//! mean over the 4 packings of the paired differences (peer - native) of t50, of t95 and of
//! the curve's mean over its sample times, each within the Student-t factor for 9 degrees of
//! freedom at a family-wise 1% (two peers, three checks each) times sqrt(2) sd / sqrt(K)
//! (`common::curves::mean_tolerance`); the curve mean also gets 2/300 for the curve's steps of
//! one sphere.

mod common;

use common::curves::{assert_means_within, mean_sd, mean_tolerance, t_factor, time_mean};
use common::peers::peer_available;
use freshdem::io::packing::PackedParticle;
use freshdem::io::results::{metrics, sample_curve, ExitRecord};
use freshdem::peers::Engine;
use freshdem::run::native::fill_and_settle;
use freshdem::run::peer::{default_timeout, run_deck, write_deck};
use freshdem::run::{discharge_from_packing, RunOptions};
use freshdem::scene::{parse_scene, Setup};
use std::path::Path;

fn setup(seed: u64) -> Setup {
    let text = std::fs::read_to_string("reference_inputs/vfunnel_small.toml")
        .unwrap()
        .replace("seed = 1 ", &format!("seed = {seed} "));
    Setup::new(&parse_scene(&text, Path::new("small.toml")).unwrap()).unwrap()
}

struct Run {
    t50: f64,
    t95: f64,
    curve: Vec<f64>,
}

fn summarize(exits: &[ExitRecord], total: f64) -> Run {
    let (t, _) = metrics(exits, total);
    let curve = sample_curve(exits, total, 0.005, 0.4)
        .iter()
        .map(|s| s.fraction)
        .collect();
    Run {
        t50: t[1].expect("t50"),
        t95: t[3].expect("t95"),
        curve,
    }
}

#[test]
fn native_liggghts_and_yade_agree_on_a_small_funnel() {
    let engines: Vec<Engine> = [Engine::Liggghts, Engine::Yade]
        .into_iter()
        .filter(|e| peer_available(*e))
        .collect();
    if engines.is_empty() {
        return;
    }
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    let mut native = Vec::new();
    let mut peers: Vec<Vec<Run>> = engines.iter().map(|_| Vec::new()).collect();
    const PEER_PACKINGS: u64 = 4;
    for seed in 1..=10u64 {
        let s = setup(seed);
        let (spheres, _) = fill_and_settle(&s, &opts).unwrap();
        let pk: Vec<PackedParticle> = spheres
            .iter()
            .map(|p| PackedParticle {
                id: p.id,
                pos: p.pos,
                radius: p.radius,
                material: 0,
            })
            .collect();
        let d = discharge_from_packing(&s, &pk, &opts).unwrap();
        native.push(summarize(&d.exits, d.total_mass));
        if seed > PEER_PACKINGS {
            continue;
        }
        for (k, e) in engines.iter().enumerate() {
            let dir = tempfile::tempdir().unwrap();
            let deck = write_deck(&s, *e, Some(&pk), dir.path()).unwrap();
            let (r, _) =
                run_deck(&s, &deck, default_timeout(&s, false)).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(r.count, 300);
            peers[k].push(summarize(&r.exits, r.total_mass));
        }
    }
    let (m50, sd50) = mean_sd(&native.iter().map(|r| r.t50).collect::<Vec<_>>());
    let (m95, sd95) = mean_sd(&native.iter().map(|r| r.t95).collect::<Vec<_>>());
    let (mc, sdc) = mean_sd(
        &native
            .iter()
            .map(|r| time_mean(&r.curve))
            .collect::<Vec<_>>(),
    );
    eprintln!(
        "native over {} fills: t50 {m50:.5} +- {sd50:.5} s, t95 {m95:.5} +- {sd95:.5} s, curve mean {mc:.4} +- {sdc:.4}",
        native.len()
    );
    assert!(
        sd50 > 0.0 && sd95 > 0.0 && sdc > 0.0,
        "the seeds must give different packings"
    );
    let k_packings = PEER_PACKINGS as usize;
    let q = t_factor(
        0.01 / (3.0 * engines.len() as f64),
        (native.len() - 1) as f64,
    );
    let tol50 = mean_tolerance(q, sd50, 0.0, k_packings);
    let tol95 = mean_tolerance(q, sd95, 0.0, k_packings);
    let tolc = mean_tolerance(q, sdc, 0.0, k_packings) + 2.0 / 300.0;
    for (k, e) in engines.iter().enumerate() {
        let (mut d50, mut d95, mut dc) = (Vec::new(), Vec::new(), Vec::new());
        for (seed, (n, p)) in native.iter().zip(&peers[k]).enumerate() {
            eprintln!(
                "{e} packing {}: t50 {:.5} vs native {:.5}; t95 {:.5} vs {:.5}; curve mean {:.4} vs {:.4}",
                seed + 1,
                p.t50,
                n.t50,
                p.t95,
                n.t95,
                time_mean(&p.curve),
                time_mean(&n.curve)
            );
            d50.push(p.t50 - n.t50);
            d95.push(p.t95 - n.t95);
            dc.push(time_mean(&p.curve) - time_mean(&n.curve));
        }
        let m = |v: &[f64]| mean_sd(v).0;
        eprintln!(
            "{e} - native: mean t50 {:.5} (tolerance {tol50:.5}), t95 {:.5} (tolerance {tol95:.5}), curve mean {:.4} (tolerance {tolc:.4})",
            m(&d50),
            m(&d95),
            m(&dc)
        );
        let name = e.to_string();
        assert_means_within(
            &name,
            &[
                ("t50", &d50[..], tol50),
                ("t95", &d95[..], tol95),
                ("curve mean", &dc[..], tolc),
            ],
        );
    }
}
