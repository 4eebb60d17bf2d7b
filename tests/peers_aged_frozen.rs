//! The aged funnel frozen at the gate opening, native against YADE 2023.02a from the same
//! packings and the same frozen state (`freshdem::aging::frozen`): the flocculation bonds of the
//! elapsed time with their strengths (f_e N_f/N_d0 times the Weibull scatter), the clumps of the
//! hydrated particles, and no kinetics during the discharge (no re-formation of bonds, fixed
//! clump membership). Runs for real; needs yade.
//!
//! Scene: `reference_inputs/aging_frozen_small.toml` (1200 spheres, 90 min after mixing).
//! Checked: the deck holds the frozen state (bond and clump counts of `bonds.csv`,
//! `clumps.csv` and of the bonds YADE made equal native's); the native frozen run is the aged run
//! with `reform = false`; discharged mass over time and final retained mass, YADE against native,
//! with tolerances from two measured scatters: between fills, and between two equally valid runs of
//! the same packing (native at dt and 0.99 dt), as in `peers_clump_funnel.rs`.

mod common;

use common::peers::peer_available;
use freshdem::aging::frozen::{freeze, FrozenState};
use freshdem::io::packing::PackedParticle;
use freshdem::io::results::ExitRecord;
use freshdem::peers::Engine;
use freshdem::run::native::{discharge_from_packing, fill_and_settle};
use freshdem::run::peer::run_deck;
use freshdem::run::RunOptions;
use freshdem::scene::{parse_scene, Setup};
use std::collections::HashSet;
use std::path::Path;
use std::time::{Duration, Instant};

const SCENE: &str = "reference_inputs/aging_frozen_small.toml";
/// Fills for the native scatter; YADE runs on the first `YADE_FILLS` of them.
const FILLS: u64 = 4;
const YADE_FILLS: usize = 2;

fn setup(seed: u64, reform: bool) -> Setup {
    let s = std::fs::read_to_string(SCENE).unwrap();
    let s = s.replace(
        "seed = 1                # seed of the fill",
        &format!("seed = {seed}                # seed of the fill"),
    );
    let s = if reform {
        s
    } else {
        s.replace("reform = true ", "reform = false ")
    };
    let l = parse_scene(&s, Path::new(SCENE)).unwrap_or_else(|e| panic!("{e}"));
    Setup::new(&l).unwrap_or_else(|e| panic!("{e}"))
}

fn packing(s: &Setup, opts: &RunOptions) -> Vec<PackedParticle> {
    let (spheres, _) = fill_and_settle(s, opts).unwrap();
    spheres
        .iter()
        .map(|q| PackedParticle {
            id: q.id,
            pos: q.pos,
            radius: q.radius,
            material: q.material,
        })
        .collect()
}

/// Discharged mass fraction at the times `ts` (s after the gate opening), then at the end.
fn curve(exits: &[ExitRecord], total: f64, ts: &[f64]) -> Vec<f64> {
    ts.iter()
        .chain(std::iter::once(&f64::INFINITY))
        .map(|&t| {
            exits
                .iter()
                .filter(|e| e.time <= t)
                .map(|e| e.mass)
                .sum::<f64>()
                / total
        })
        .collect()
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Data rows of a deck CSV.
fn csv_rows(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(str::to_string)
        .collect()
}

struct Fill {
    pk: Vec<PackedParticle>,
    frozen: FrozenState,
    /// discharged fraction at the times, native at dt and at 0.99 dt
    c: Vec<f64>,
    c_pair: Vec<f64>,
}

#[test]
fn aged_state_frozen_native_against_yade() {
    if !peer_available(Engine::Yade) {
        return;
    }
    let clock = Instant::now();
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    let ts: Vec<f64> = (1..=12).map(|k| 0.05 * k as f64).collect();
    let mut fills = Vec::new();
    for seed in 1..=FILLS {
        let s = setup(seed, true);
        let pk = packing(&s, &opts);
        let frozen = freeze(&s, &pk, &[]).unwrap();
        let a = &frozen.applied;
        // the frozen state: its bonds are the gate-opening bonds minus those inside clumps
        assert_eq!(frozen.groups.len(), a.clumps, "seed {seed}");
        assert!(frozen.bonds.len() <= a.bonds, "seed {seed}");
        let d = frozen.discharge(&pk, &opts).unwrap();
        let mut f2 = frozen.clone();
        f2.setup.dt *= 0.99;
        let d2 = f2.discharge(&pk, &opts).unwrap();
        let c = curve(&d.exits, d.total_mass, &ts);
        let c_pair = curve(&d2.exits, d2.total_mass, &ts);
        eprintln!(
            "fill {seed}: N_f/N_d0 {:.4}, alpha {:.4}: {} bonds ({} at the gate), {} clumps of {} particles; native discharged in all {:.3} (0.99 dt: {:.3}), {:?} ({:.0} s elapsed)",
            a.flocculated_fraction,
            a.hydration_degree,
            frozen.bonds.len(),
            a.bonds,
            a.clumps,
            a.clumped_particles,
            c.last().unwrap(),
            c_pair.last().unwrap(),
            d.outcome,
            clock.elapsed().as_secs_f64()
        );
        if seed == 1 {
            // the aged run without re-formation is the frozen run: same exits, same times
            let aged = discharge_from_packing(&setup(seed, false), &pk, &opts).unwrap();
            let ag = aged.aging.as_ref().unwrap();
            assert_eq!((ag.clumps, ag.reformed_bonds), (a.clumps, 0));
            assert_eq!(
                aged.exits.len(),
                d.exits.len(),
                "aged (no reform) vs frozen"
            );
            for (x, y) in aged.exits.iter().zip(&d.exits) {
                assert_eq!(x.id, y.id);
                assert!((x.time - y.time).abs() < 1e-9, "{} vs {}", x.time, y.time);
            }
        }
        fills.push(Fill {
            pk,
            frozen,
            c,
            c_pair,
        });
    }
    // the last entry of a curve is the final discharged fraction
    let k = ts.len() + 1;
    let sd_t: Vec<f64> = (0..k)
        .map(|j| mean_sd(&fills.iter().map(|f| f.c[j]).collect::<Vec<_>>()).1)
        .collect();
    let p_t: Vec<f64> = (0..k)
        .map(|j| {
            rms(&fills
                .iter()
                .map(|f| f.c_pair[j] - f.c[j])
                .collect::<Vec<_>>())
        })
        .collect();
    let finals: Vec<f64> = fills.iter().map(|f| f.c[k - 1]).collect();
    let (m_final, sd_final) = mean_sd(&finals);
    let p_final = p_t[k - 1];
    eprintln!(
        "native final discharged fraction over {FILLS} fills: mean {m_final:.3}, sd {sd_final:.3} {finals:?}; paired (dt vs 0.99 dt) rms {p_final:.3}"
    );
    // the funnel discharges a part, not nothing
    assert!(finals.iter().all(|&f| f > 0.05), "{finals:?}");

    let mut diffs = Vec::new();
    let mut worst_z: f64 = 0.0;
    for (n, f) in fills.iter().take(YADE_FILLS).enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let deck = f
            .frozen
            .write_deck(Engine::Yade, &f.pk, &dir.path().join("deck"))
            .unwrap();
        // the deck holds exactly the frozen state
        let bonds = csv_rows(&deck.dir.join("bonds.csv"));
        assert_eq!(bonds.len(), f.frozen.bonds.len(), "bonds.csv");
        let clumps = csv_rows(&deck.dir.join("clumps.csv"));
        let clump_ids: HashSet<&str> = clumps.iter().filter_map(|l| l.split(',').next()).collect();
        assert_eq!(clump_ids.len(), f.frozen.groups.len(), "clumps.csv");
        assert_eq!(
            clumps.len(),
            f.frozen.groups.iter().map(Vec::len).sum::<usize>(),
            "clump members"
        );
        let (d, out) = run_deck(&f.frozen.setup, &deck, Duration::from_secs(1200)).unwrap();
        let log = std::fs::read_to_string(&out.raw_log).unwrap_or_default();
        let n_bonds: usize = log
            .lines()
            .find_map(|l| {
                l.strip_prefix("FRESHDEM_BONDS ")
                    .and_then(|x| x.trim().parse().ok())
            })
            .expect("YADE reports its bonds");
        assert_eq!(n_bonds, f.frozen.bonds.len(), "bonds made by YADE");
        let yc = curve(&d.exits, d.total_mass, &ts);
        for (j, t) in ts.iter().chain(std::iter::once(&f64::INFINITY)).enumerate() {
            // 3 times the larger of the two scatters of a paired difference, plus 2 particles
            // of 1200 for the discreteness
            let s = (2f64.sqrt() * sd_t[j]).max(p_t[j]);
            let tol = 3.0 * s + 0.002;
            let diff = (yc[j] - f.c[j]).abs();
            worst_z = worst_z.max(diff / s.max(1e-3));
            assert!(
                diff <= tol,
                "fill {}: at t = {t:.2} s native {:.3}, yade {:.3} (tolerance {tol:.3})",
                n + 1,
                f.c[j],
                yc[j]
            );
        }
        eprintln!(
            "fill {}: {n_bonds} bonds, {} clumps in YADE; discharged at 0.2 s native {:.3} yade {:.3}; retained native {:.3} yade {:.3} ({:?}, {:.0} s YADE wall; {:.0} s elapsed)",
            n + 1,
            clump_ids.len(),
            f.c[3],
            yc[3],
            1.0 - f.c[k - 1],
            1.0 - yc[k - 1],
            d.outcome,
            d.cost.wall_time_s,
            clock.elapsed().as_secs_f64()
        );
        diffs.push((1.0 - yc[k - 1]) - (1.0 - f.c[k - 1]));
    }
    // the mean difference of the final retained mass: within 3 sd of a mean of YADE_FILLS
    // paired differences
    let nf = diffs.len() as f64;
    let mean_diff = diffs.iter().sum::<f64>() / nf;
    let tol = 3.0 * (2f64.sqrt() * sd_final).max(p_final) / nf.sqrt();
    eprintln!(
        "retained mass, yade - native: {diffs:?}, mean {mean_diff:.3} (tolerance {tol:.3}); largest curve difference {worst_z:.2} sd; {:.0} s in all",
        clock.elapsed().as_secs_f64()
    );
    assert!(
        mean_diff.abs() <= tol,
        "mean retained difference {mean_diff} > {tol}"
    );
}
