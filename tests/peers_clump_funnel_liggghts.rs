//! Funnel discharge of templated clumps (`reference_inputs/vfunnel_clumps.toml`: 500 two- and
//! four-sphere clumps), native against LIGGGHTS-PUBLIC 3.8.0 (`fix multisphere`,
//! `particletemplate/multisphere`) from the same packings: every clump is inserted at its
//! native centre of mass and orientation (checked: the members at the gate opening are where
//! the packing has them) and each member's mass is its share of the template's mass (checked:
//! the total is the templates'; the native clumps, voxelised each in its own orientation, are
//! about 0.1 % lighter). The statistics are those of `peers_clump_funnel.rs` (native vs YADE): the
//! times to 50 % and 90 % of the mass and the discharge curve (its mean over 0.05-0.8 s); the
//! mean over the 3 LIGGGHTS packings of the paired differences must be within the Student-t
//! factor (4 degrees of freedom, family-wise 1% over the three checks) times the larger of
//! the between-fill scatter (sd of 5 fills, times sqrt 2 for a difference) and the paired
//! drift of two valid native runs of one packing (dt vs 0.99 dt, rms over the 5 packings),
//! over sqrt 3. Single packings are printed, not judged (see `peers_clump_funnel.rs`).
//! Runs for real; needs liggghts.

mod common;

use common::curves::{assert_means_within, mean_tolerance, t_factor, time_mean};
use common::peers::peer_available;
use freshdem::analysis::curves::fraction_times_from_exits;
use freshdem::analysis::stats::{mean, sample_sd};
use freshdem::io::packing::PackedParticle;
use freshdem::peers::Engine;
use freshdem::run::native::{discharge_from_packing_bodies, fill_and_settle_bodies, DischargeRun};
use freshdem::run::peer::{run_deck, write_deck_bodies};
use freshdem::run::RunOptions;
use freshdem::scene::{parse_scene, Setup};
use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

const FILLS: u64 = 5;
const PEER_RUNS: usize = 3;

fn scene(seed: u64) -> Setup {
    let text = std::fs::read_to_string("reference_inputs/vfunnel_clumps.toml")
        .expect("reference_inputs/vfunnel_clumps.toml")
        .replace(
            "seed = 1                # seed of the fill",
            &format!("seed = {seed}                # seed of the fill"),
        );
    let loaded =
        parse_scene(&text, Path::new("vfunnel_clumps.toml")).unwrap_or_else(|e| panic!("{e}"));
    Setup::new(&loaded).unwrap_or_else(|e| panic!("{e}"))
}

/// (t50, t90, mass fraction passed at each of `grid`).
fn summary(d: &DischargeRun, grid: &[f64]) -> (f64, f64, Vec<f64>) {
    let t: Vec<f64> = d.exits.iter().map(|e| e.time).collect();
    let m: Vec<f64> = d.exits.iter().map(|e| e.mass).collect();
    let f = fraction_times_from_exits(&t, &m, d.total_mass, &[0.5, 0.9]).unwrap();
    let passed = grid
        .iter()
        .map(|&x| {
            t.iter()
                .zip(&m)
                .filter(|(te, _)| **te <= x)
                .map(|(_, me)| me)
                .sum::<f64>()
                / d.total_mass
        })
        .collect();
    (
        f[0].expect("50 % passed"),
        f[1].expect("90 % passed"),
        passed,
    )
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

struct Native {
    setup: Setup,
    packing: Vec<PackedParticle>,
    groups: Vec<Vec<u64>>,
    total_mass: f64,
    s: (f64, f64, Vec<f64>),
    /// the dt x 0.99 run of the same packing
    s99: (f64, f64, Vec<f64>),
}

#[test]
fn clump_funnel_native_against_liggghts() {
    if !peer_available(Engine::Liggghts) {
        return;
    }
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    let grid: Vec<f64> = (1..=16).map(|k| 0.05 * k as f64).collect();
    let clock = Instant::now();
    let mut native = Vec::new();
    for seed in 1..=FILLS {
        let setup = scene(seed);
        let (spheres, groups, _) = fill_and_settle_bodies(&setup, &opts).unwrap();
        let packing: Vec<PackedParticle> = spheres
            .iter()
            .map(|q| PackedParticle {
                id: q.id,
                pos: q.pos,
                radius: q.radius,
                material: q.material,
            })
            .collect();
        let d = discharge_from_packing_bodies(&setup, &packing, &groups, &opts).unwrap();
        assert_eq!(
            d.exits.len(),
            packing.len(),
            "seed {seed}: the funnel empties"
        );
        let mut s2 = setup.clone();
        s2.dt *= 0.99;
        let d2 = discharge_from_packing_bodies(&s2, &packing, &groups, &opts).unwrap();
        assert_eq!(
            d2.exits.len(),
            packing.len(),
            "seed {seed} (0.99 dt): the funnel empties"
        );
        let n = Native {
            total_mass: d.total_mass,
            s: summary(&d, &grid),
            s99: summary(&d2, &grid),
            setup,
            packing,
            groups,
        };
        eprintln!(
            "native seed {seed}: {} clumps, {} spheres, t50 {:.4} s, t90 {:.4} s (0.99 dt: {:.4}, {:.4})",
            n.groups.len(),
            n.packing.len(),
            n.s.0,
            n.s.1,
            n.s99.0,
            n.s99.1
        );
        native.push(n);
    }
    let native_wall = clock.elapsed().as_secs_f64();
    let p50 = rms(native.iter().map(|n| n.s99.0 - n.s.0));
    let p90 = rms(native.iter().map(|n| n.s99.1 - n.s.1));
    // the curve in one number: its mean over the sample times
    let pc = rms(native
        .iter()
        .map(|n| time_mean(&n.s99.2) - time_mean(&n.s.2)));
    let col = |f: &dyn Fn(&Native) -> f64| native.iter().map(f).collect::<Vec<f64>>();
    let (m50, sd50) = (
        mean(&col(&|n| n.s.0)).unwrap(),
        sample_sd(&col(&|n| n.s.0)).unwrap(),
    );
    let (m90, sd90) = (
        mean(&col(&|n| n.s.1)).unwrap(),
        sample_sd(&col(&|n| n.s.1)).unwrap(),
    );
    let sdc = sample_sd(&col(&|n| time_mean(&n.s.2))).unwrap();
    // the means over the peer packings: three checks at a family-wise 1%, the sd of 5 fills
    // with its 4 degrees of freedom; plus 1% of the mass (about 5 clumps) for the curve's
    // discreteness
    let q = t_factor(0.01 / 3.0, (FILLS - 1) as f64);
    let tol50 = mean_tolerance(q, sd50, p50, PEER_RUNS);
    let tol90 = mean_tolerance(q, sd90, p90, PEER_RUNS);
    let tolc = mean_tolerance(q, sdc, pc, PEER_RUNS) + 0.01;
    eprintln!(
        "native over {FILLS} fills: t50 {m50:.4} +- {sd50:.4} s, t90 {m90:.4} +- {sd90:.4} s, curve mean sd {sdc:.4}; paired dt vs 0.99 dt rms: t50 {p50:.4} s, t90 {p90:.4} s, curve mean {pc:.4}; tolerances of the means t50 {tol50:.4} s, t90 {tol90:.4} s, curve {tolc:.4} ({native_wall:.0} s native wall)"
    );

    let (mut d50, mut d90, mut dc) = (Vec::new(), Vec::new(), Vec::new());
    for (k, n) in native.iter().take(PEER_RUNS).enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let deck = write_deck_bodies(
            &n.setup,
            Engine::Liggghts,
            Some(&n.packing),
            &n.groups,
            &dir.path().join("deck"),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let t0 = Instant::now();
        let (d, out) =
            run_deck(&n.setup, &deck, Duration::from_secs(900)).unwrap_or_else(|e| panic!("{e}"));
        let wall = t0.elapsed().as_secs_f64();
        assert_eq!(
            d.exits.len(),
            n.packing.len(),
            "LIGGGHTS empties the funnel"
        );
        // paired design: the very same start, and the member shares add up to the same mass
        let start: HashMap<u64, &PackedParticle> = n.packing.iter().map(|p| (p.id, p)).collect();
        let dev = out
            .packing_at_gate
            .iter()
            .map(|p| (p.pos - start[&p.id].pos).length())
            .fold(0.0, f64::max);
        assert_eq!(out.packing_at_gate.len(), n.packing.len());
        assert!(
            dev < 1e-9,
            "packing {}: LIGGGHTS starts {dev:e} m away from the packing",
            k + 1
        );
        // LIGGGHTS bodies carry their template's mass; a native clump formed from the packing
        // is voxelised in its own orientation, which moves its mass by about 0.1 %
        let templates = &n.setup.clumps.as_ref().unwrap().templates;
        let template_mass: f64 = n
            .groups
            .iter()
            .map(|g| {
                let t = templates
                    .iter()
                    .find(|t| t.shape.members.len() == g.len())
                    .unwrap();
                t.shape.mass
            })
            .sum();
        assert!(
            (d.total_mass - template_mass).abs() <= 1e-12 * template_mass,
            "packing {}: total mass {} vs the templates' {template_mass}",
            k + 1,
            d.total_mass
        );
        let dm = d.total_mass / n.total_mass - 1.0;
        assert!(
            dm.abs() < 5e-3,
            "packing {}: total mass {dm:e} off the native one",
            k + 1
        );
        let (l50, l90, lc) = summary(&d, &grid);
        eprintln!(
            "packing {}: t50 native {:.4} liggghts {l50:.4}; t90 native {:.4} liggghts {l90:.4} (start within {dev:.1e} m, mass {:+.3} %; {wall:.1} s LIGGGHTS wall, {:.1} s in its loops)",
            k + 1,
            n.s.0,
            n.s.1,
            100.0 * dm,
            out.wall_time_settle + out.wall_time_discharge
        );
        d50.push(l50 - n.s.0);
        d90.push(l90 - n.s.1);
        dc.push(time_mean(&lc) - time_mean(&n.s.2));
    }
    let (a, b, c) = (mean(&d50).unwrap(), mean(&d90).unwrap(), mean(&dc).unwrap());
    eprintln!(
        "liggghts - native: t50 {d50:.4?} (mean {a:.4}, tolerance {tol50:.4}), t90 {d90:.4?} (mean {b:.4}, tolerance {tol90:.4}), curve mean {dc:.4?} (mean {c:.4}, tolerance {tolc:.4}); {:.0} s in all",
        clock.elapsed().as_secs_f64()
    );
    let checks = [
        ("t50", &d50[..], tol50),
        ("t90", &d90[..], tol90),
        ("curve mean", &dc[..], tolc),
    ];
    assert_means_within("liggghts", &checks);
}

/// The deck writer refuses what LIGGGHTS cannot start from, naming it (no LIGGGHTS run).
#[test]
fn clump_deck_refuses_free_spheres_and_unknown_shapes() {
    let setup = scene(1);
    let (spheres, groups) = freshdem::run::bodies::insertion_bodies(&setup);
    let mut packing: Vec<PackedParticle> = spheres
        .iter()
        .map(|q| PackedParticle {
            id: q.id,
            pos: q.pos,
            radius: q.radius,
            material: q.material,
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    // the insertion lattice itself is a valid start: every clump is recognised
    let deck = write_deck_bodies(
        &setup,
        Engine::Liggghts,
        Some(&packing),
        &groups,
        &dir.path().join("ok"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let map = deck.manifest.id_map.as_ref().unwrap();
    assert_eq!(deck.manifest.expected_particles, packing.len());
    let mut mapped: Vec<u64> = map.iter().copied().filter(|&i| i != 0).collect();
    mapped.sort_unstable();
    let mut ids: Vec<u64> = packing.iter().map(|p| p.id).collect();
    ids.sort_unstable();
    assert_eq!(mapped, ids, "every packing sphere is one LIGGGHTS atom");
    // a free sphere alongside the clumps
    let mut free = packing.clone();
    free.push(PackedParticle {
        id: 1_000_000,
        pos: packing[0].pos + glam::DVec3::new(0.0, 0.0, 0.05),
        ..packing[0]
    });
    let e = write_deck_bodies(
        &setup,
        Engine::Liggghts,
        Some(&free),
        &groups,
        &dir.path().join("free"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("free spheres alongside clumps"), "{e}");
    // a clump whose members moved apart is no template
    packing[groups[3][0] as usize - 1].pos.x += 1e-4;
    let e = write_deck_bodies(
        &setup,
        Engine::Liggghts,
        Some(&packing),
        &groups,
        &dir.path().join("bad"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("clumps.groups[3]") && e.contains("match no template"),
        "{e}"
    );
    // no packing: LIGGGHTS does not fill with clumps
    let e = write_deck_bodies(
        &setup,
        Engine::Liggghts,
        None,
        &[],
        &dir.path().join("fill"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("clump fill"), "{e}");
}
