//! The aged funnel frozen at the gate opening, native against YADE 2023.02a from the same
//! packings and the same frozen state (`freshdem::aging::frozen`): the flocculation bonds of the
//! elapsed time with their strengths (f_e N_f/N_d0 times the Weibull scatter), the clumps of the
//! hydrated particles, and no kinetics during the discharge (no re-formation of bonds, fixed
//! clump membership). Runs for real; needs yade.
//!
//! Scene: `reference_inputs/aging_frozen_small.toml` (1200 spheres, 90 min after mixing, about
//! 2480 bonds and 18 clumps; the funnel empties in about 0.7 s). Checked: the deck holds the
//! frozen state (the bond and clump counts of `bonds.csv` and `clumps.csv`, and the number of
//! bonds YADE made, equal native's); the native frozen run is the aged run with `reform = false`,
//! exit for exit; t50, t90 and the discharge curve (its mean over the times, with the final
//! fraction), YADE against native, as means over the 3 YADE fills with tolerances from two
//! measured scatters as in `peers_clump_funnel.rs`: between fills (5 fills), and between two
//! equally valid runs of the same packing (native at dt and at 0.99 dt), with the Student-t
//! factor for 4 degrees of freedom. A native fill that blocks (the aged state arches for good
//! now and then) is counted and replaced by the next seed, at most 2 of 7. For scale, the native run of
//! the same fills without the clumps (flocculation only) is printed: the clumps slow the
//! discharge by about 0.05 s in t50 (docs/model.md §11).

mod common;

use common::curves::{
    assert_means_within, mean_sd, mean_tolerance, rms, t_factor, time_mean, time_to,
};
use common::peers::peer_available;
use freshdem::aging::frozen::{freeze, FrozenState};
use freshdem::io::packing::PackedParticle;
use freshdem::io::results::{ExitRecord, Outcome};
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
const FILLS: u64 = 5;
const YADE_FILLS: usize = 3;
/// Fills that may block (arch for good) before the test gives up: the scene is meant to
/// empty, and 2 blocked of at most 7 is a blocking rate the comparison can live with.
const MAX_BLOCKED: u64 = 2;

/// The scene with fill seed `seed`; `reform`: re-formation of bonds (the scene has it);
/// `clumps`: with the hydration clumps (false: flocculation only, the size of their effect).
fn setup(seed: u64, reform: bool, clumps: bool) -> Setup {
    let s = std::fs::read_to_string(SCENE).unwrap();
    let s = if clumps {
        s
    } else {
        s.replace("\"flocculation\", \"hydration\"]", "\"flocculation\"]")
    };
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
    let mut c = common::curves::curve(exits, total, ts);
    c.push(common::curves::curve(exits, total, &[f64::INFINITY])[0]);
    c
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
    /// native at dt and at 0.99 dt: discharged fraction at the times (then at the end),
    /// t50, t90
    c: Vec<f64>,
    c_pair: Vec<f64>,
    t: (f64, f64),
    t_pair: (f64, f64),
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
    let ts: Vec<f64> = (1..=16).map(|k| 0.05 * k as f64).collect();
    let t5090 = |d: &freshdem::run::native::DischargeRun| {
        (
            time_to(&d.exits, d.total_mass, 0.5),
            time_to(&d.exits, d.total_mass, 0.9),
        )
    };
    let mut fills = Vec::new();
    let mut no_clumps = Vec::new();
    let mut blocked = Vec::new();
    for seed in 1..=FILLS + MAX_BLOCKED {
        if fills.len() == FILLS as usize {
            break;
        }
        let s = setup(seed, true, true);
        let pk = packing(&s, &opts);
        let frozen = freeze(&s, &pk, &[]).unwrap();
        let a = &frozen.applied;
        // the frozen state: the gate-opening bonds minus those inside clumps
        assert_eq!(frozen.groups.len(), a.clumps, "fill {seed}");
        assert!(
            a.clumps > 5 && frozen.bonds.len() > pk.len(),
            "fill {seed}: a fair number of bonds and clumps"
        );
        assert!(frozen.bonds.len() < a.bonds, "fill {seed}");
        let d = frozen.discharge(&pk, &opts).unwrap();
        let mut f2 = frozen.clone();
        f2.setup.dt *= 0.99;
        let d2 = f2.discharge(&pk, &opts).unwrap();
        // an aged state arches now and then: such a fill is counted, not compared
        if d.outcome != Outcome::Empty || d2.outcome != Outcome::Empty {
            eprintln!(
                "fill {seed}: blocked (at dt {:?}, at 0.99 dt {:?})",
                d.outcome, d2.outcome
            );
            blocked.push(seed);
            continue;
        }
        let (t, t_pair) = (t5090(&d), t5090(&d2));
        eprintln!(
            "fill {seed}: N_f/N_d0 {:.4}, alpha {:.4}: {} bonds ({} at the gate), {} clumps of {} particles; native t50 {:.3} t90 {:.3} s (0.99 dt: {:.3} {:.3}) ({:.0} s elapsed)",
            a.flocculated_fraction,
            a.hydration_degree,
            frozen.bonds.len(),
            a.bonds,
            a.clumps,
            a.clumped_particles,
            t.0,
            t.1,
            t_pair.0,
            t_pair.1,
            clock.elapsed().as_secs_f64()
        );
        if fills.is_empty() {
            // the aged run without re-formation is the frozen run: same exits, same times
            let aged = discharge_from_packing(&setup(seed, false, true), &pk, &opts).unwrap();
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
        // for scale: the same fill without the clumps
        let nc = freeze(&setup(seed, true, false), &pk, &[]).unwrap();
        let dn = nc.discharge(&pk, &opts).unwrap();
        no_clumps.push(t5090(&dn));
        fills.push(Fill {
            c: curve(&d.exits, d.total_mass, &ts),
            c_pair: curve(&d2.exits, d2.total_mass, &ts),
            t,
            t_pair,
            pk,
            frozen,
        });
    }
    assert_eq!(
        fills.len(),
        FILLS as usize,
        "{} of {} fills blocked: {blocked:?}",
        blocked.len(),
        FILLS + MAX_BLOCKED
    );
    let k = ts.len() + 1; // the last entry of a curve is the final discharged fraction
    let (m50, sd50) = mean_sd(&fills.iter().map(|f| f.t.0).collect::<Vec<_>>());
    let (m90, sd90) = mean_sd(&fills.iter().map(|f| f.t.1).collect::<Vec<_>>());
    let p50 = rms(&fills.iter().map(|f| f.t_pair.0 - f.t.0).collect::<Vec<_>>());
    let p90 = rms(&fills.iter().map(|f| f.t_pair.1 - f.t.1).collect::<Vec<_>>());
    let nc50 = mean_sd(&no_clumps.iter().map(|t| t.0).collect::<Vec<_>>());
    let nc90 = mean_sd(&no_clumps.iter().map(|t| t.1).collect::<Vec<_>>());
    eprintln!(
        "native over {FILLS} fills: t50 {m50:.4} +- {sd50:.4} s, t90 {m90:.4} +- {sd90:.4} s; paired (dt vs 0.99 dt) rms t50 {p50:.4} s, t90 {p90:.4} s; without the clumps: t50 {:.4} +- {:.4} s, t90 {:.4} +- {:.4} s {no_clumps:?}",
        nc50.0, nc50.1, nc90.0, nc90.1
    );
    let sdc = mean_sd(&fills.iter().map(|f| time_mean(&f.c)).collect::<Vec<_>>()).1;
    let pc = rms(&fills
        .iter()
        .map(|f| time_mean(&f.c_pair) - time_mean(&f.c))
        .collect::<Vec<_>>());
    // judged on the means over the YADE fills (one run of a chaotic flow per packing is a
    // single draw): three checks at a family-wise 1%, the sd of 5 fills with its 4 degrees of
    // freedom; plus 0.5% of the mass (one clump) for the curve's discreteness
    let q = t_factor(0.01 / 3.0, (FILLS - 1) as f64);
    let tol50 = mean_tolerance(q, sd50, p50, YADE_FILLS);
    let tol90 = mean_tolerance(q, sd90, p90, YADE_FILLS);
    let tolc = mean_tolerance(q, sdc, pc, YADE_FILLS) + 0.005;

    let (mut d50, mut d90, mut dc) = (Vec::new(), Vec::new(), Vec::new());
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
        let log =
            String::from_utf8_lossy(&std::fs::read(&out.raw_log).unwrap_or_default()).into_owned();
        let n_bonds: usize = log
            .lines()
            .find_map(|l| {
                l.strip_prefix("FRESHDEM_BONDS ")
                    .and_then(|x| x.trim().parse().ok())
            })
            .expect("YADE reports its bonds");
        assert_eq!(n_bonds, f.frozen.bonds.len(), "bonds made by YADE");
        assert_eq!(d.outcome, Outcome::Empty, "fill {}: YADE empties", n + 1);
        let (y50, y90) = t5090(&d);
        let yc = curve(&d.exits, d.total_mass, &ts);
        eprintln!(
            "fill {}: {n_bonds} bonds, {} clumps in YADE; t50 native {:.4} yade {y50:.4}; t90 native {:.4} yade {y90:.4}; retained native {:.3} yade {:.3} ({:.0} s YADE wall; {:.0} s elapsed)",
            n + 1,
            clump_ids.len(),
            f.t.0,
            f.t.1,
            1.0 - f.c[k - 1],
            1.0 - yc[k - 1],
            d.cost.wall_time_s,
            clock.elapsed().as_secs_f64()
        );
        d50.push(y50 - f.t.0);
        d90.push(y90 - f.t.1);
        dc.push(time_mean(&yc) - time_mean(&f.c));
    }
    let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (a, b, c) = (m(&d50), m(&d90), m(&dc));
    eprintln!(
        "yade - native: t50 {d50:.4?} (mean {a:.4}, tolerance {tol50:.4}), t90 {d90:.4?} (mean {b:.4}, tolerance {tol90:.4}), curve mean {dc:.4?} (mean {c:.4}, tolerance {tolc:.4}); {} native fills blocked {blocked:?}; {:.0} s in all",
        blocked.len(),
        clock.elapsed().as_secs_f64()
    );
    let checks = [
        ("t50", &d50[..], tol50),
        ("t90", &d90[..], tol90),
        ("curve mean", &dc[..], tolc),
    ];
    assert_means_within("yade", &checks);
}
