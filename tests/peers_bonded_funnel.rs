//! The bonded funnel, native (YADE-compatible bond mode) against YADE 2023.02a from the same
//! packings: the default mortar funnel with 1000 spheres (for test time), every contact bonded
//! at the gate opening, a strength at which part of the fill discharges and part stays
//! bridged. Compared: the discharged mass over time (as its mean over 0.05-1 s) and the final
//! retained mass, as means over the 3 packings, with tolerances from the native seed scatter
//! (a Student-t factor for its 5 degrees of freedom). Single packings are printed, not judged
//! (see `peers_clump_funnel.rs`). Runs for real; needs yade.
//!
//! The scene is `reference_inputs/vfunnel_bonded.toml` with the YADE-compatible choices:
//! `bonds.mode = "yade_compatible"`, `contact.model = "linear"` (kn = 2000 N/m, about the
//! Hertz stiffness of the mortar grains at their settled overlap), restitution 1
//! (CohFrictPhys has no viscous damping), sigma_c = tau_c = 1.5 kPa with a Weibull scatter
//! (modulus 4): about a quarter of the fill discharges before an arch of bonds holds the
//! rest (measured: 19–30 % discharged over 6 native runs).

mod common;

use common::curves::{assert_means_within, curve, mean_sd, mean_tolerance, t_factor, time_mean};
use common::peers::peer_available;
use freshdem::io::packing::PackedParticle;
use freshdem::peers::Engine;
use freshdem::run::native::{discharge_from_packing, fill_and_settle};
use freshdem::run::peer::{run_deck, write_deck};
use freshdem::run::RunOptions;
use freshdem::scene::{parse_scene, Setup};
use std::path::Path;
use std::time::Duration;

fn bonded_text(scatter_seed: u64) -> String {
    let s = std::fs::read_to_string("reference_inputs/vfunnel_bonded.toml").unwrap();
    let mut out = String::new();
    for line in s.lines() {
        let t = line.trim_start();
        let l = if t.starts_with("count = ") {
            "count = 1000".to_string()
        } else if t.starts_with("restitution = ") {
            "restitution = 1.0".to_string()
        } else if t.starts_with("model = \"hertz_mindlin\"") {
            "model = \"linear\"".to_string()
        } else if t.starts_with("rolling_model = ") {
            format!("{line}\n[contact.linear]\nkn = 2000.0")
        } else if t.starts_with("mode = \"potyondy_cundall\"") {
            "mode = \"yade_compatible\"".to_string()
        } else if t.starts_with("sigma_c = ") {
            "sigma_c = 1.5e3".to_string()
        } else if t.starts_with("tau_c = ") {
            "tau_c = 1.5e3".to_string()
        } else if t.starts_with("scatter = ") {
            format!(
                "scatter = {{ distribution = \"weibull\", modulus = 4.0, seed = {scatter_seed} }}"
            )
        } else {
            line.to_string()
        };
        out.push_str(&l);
        out.push('\n');
    }
    out
}

fn setup_of(text: &str, name: &str) -> Setup {
    let l = parse_scene(text, Path::new(name)).unwrap_or_else(|e| panic!("{e}"));
    Setup::new(&l).unwrap_or_else(|e| panic!("{e}"))
}

/// A settled 1000-sphere packing of the mortar funnel (the default scene, count 1000).
fn packing(seed: u64) -> Vec<PackedParticle> {
    let s = std::fs::read_to_string("reference_inputs/vfunnel_mortar.toml").unwrap();
    let s = s
        .replace("count = 4000 ", "count = 1000 ")
        .replace("seed = 1 ", &format!("seed = {seed} "));
    let setup = setup_of(&s, "fill.toml");
    let (spheres, _) = fill_and_settle(
        &setup,
        &RunOptions {
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap();
    spheres
        .iter()
        .map(|s| PackedParticle {
            id: s.id,
            pos: s.pos,
            radius: s.radius,
            material: s.material,
        })
        .collect()
}

/// Discharged mass fraction at the times `ts` (s after the gate opening).
#[test]
fn bonded_funnel_native_yade_compatible_against_yade() {
    if !peer_available(Engine::Yade) {
        return;
    }
    let ts: Vec<f64> = (1..=20).map(|k| 0.05 * k as f64).collect();
    let packings: Vec<Vec<PackedParticle>> = (1..=3).map(packing).collect();
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    // native seed scatter: 4 strength-scatter seeds on packing 1, seed 1 on packings 2 and 3
    let mut native_curves = Vec::new();
    for (pk, seed) in [(0usize, 1u64), (0, 2), (0, 3), (0, 4), (1, 1), (2, 1)] {
        let s = setup_of(&bonded_text(seed), "vfunnel_bonded_yade.toml");
        let d = discharge_from_packing(&s, &packings[pk], &opts).unwrap();
        native_curves.push((pk, seed, curve(&d.exits, d.total_mass, &ts)));
    }
    let finals: Vec<f64> = native_curves.iter().map(|c| *c.2.last().unwrap()).collect();
    let (m_final, sd_final) = mean_sd(&finals);
    eprintln!("native discharged fraction at 1 s over 6 runs: mean {m_final:.3}, sd {sd_final:.3}: {finals:?}");
    // part discharges, part stays bridged
    assert!(finals.iter().all(|&f| f > 0.05 && f < 0.6), "{finals:?}");
    // the curve in one number: its mean over the sample times
    let sd_c = mean_sd(
        &native_curves
            .iter()
            .map(|c| time_mean(&c.2))
            .collect::<Vec<_>>(),
    )
    .1;

    // YADE from packings 1..3 with strength seed 1, paired with the native runs
    let s = setup_of(&bonded_text(1), "vfunnel_bonded_yade.toml");
    let (mut diffs_final, mut diffs_curve) = (Vec::new(), Vec::new());
    for (k, pk) in packings.iter().enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let deck = write_deck(&s, Engine::Yade, Some(pk), &dir.path().join("deck")).unwrap();
        let (d, out) = run_deck(&s, &deck, Duration::from_secs(1200)).unwrap();
        let log =
            String::from_utf8_lossy(&std::fs::read(&out.raw_log).unwrap_or_default()).into_owned();
        let n_bonds: usize = log
            .lines()
            .find_map(|l| {
                l.strip_prefix("FRESHDEM_BONDS ")
                    .and_then(|x| x.trim().parse().ok())
            })
            .expect("YADE reports its bonds");
        let yc = curve(&d.exits, d.total_mass, &ts);
        let nc = &native_curves
            .iter()
            .find(|c| c.0 == k && c.1 == 1)
            .unwrap()
            .2;
        diffs_curve.push(time_mean(&yc) - time_mean(nc));
        let retained_n = 1.0 - nc.last().unwrap();
        let retained_y = 1.0 - yc.last().unwrap();
        eprintln!(
            "packing {}: {n_bonds} bonds; discharged at 0.1 s native {:.3} yade {:.3}; curve mean native {:.3} yade {:.3}; retained native {retained_n:.3} yade {retained_y:.3} ({:?}, {:.0} s YADE wall)",
            k + 1,
            nc[1],
            yc[1],
            time_mean(nc),
            time_mean(&yc),
            d.outcome,
            d.cost.wall_time_s
        );
        diffs_final.push(retained_y - retained_n);
    }
    // judged on the means over the three packings (one run per packing is a single draw of
    // where the bridge forms): two checks at a family-wise 1%, the sd of 6 native runs with
    // its 5 degrees of freedom, sqrt 2 for a difference of independent draws, over sqrt 3;
    // plus 2 particles of 1000 for the discreteness of the counts
    let q = t_factor(0.01 / 2.0, 5.0);
    let tol = mean_tolerance(q, sd_final, 0.0, 3) + 0.002;
    let tol_c = mean_tolerance(q, sd_c, 0.0, 3) + 0.002;
    let mean_diff = diffs_final.iter().sum::<f64>() / 3.0;
    let mean_c = diffs_curve.iter().sum::<f64>() / 3.0;
    eprintln!("retained mass, yade - native: {diffs_final:.3?}, mean {mean_diff:.3} (tolerance {tol:.3}); curve mean {diffs_curve:.3?}, mean {mean_c:.3} (tolerance {tol_c:.3})");
    let checks = [
        ("retained mass", &diffs_final[..], tol),
        ("curve mean", &diffs_curve[..], tol_c),
    ];
    assert_means_within("yade", &checks);
}
