//! `freshdem bench --effects`: throughput of the settle and of the discharge of the effect
//! scenes (a benchmark, never a test). Without a scene it runs the three reference scenes, zero age (`vfunnel_mortar`), bonded
//! (`vfunnel_bonded`) and clumps (`vfunnel_clumps`), and prints them side by side (bonds
//! issue).

use super::run_cmd::setup_of;
use crate::error::Result;
use crate::io::atomic::write_atomic;
use crate::io::packing::PackedParticle;
use crate::io::results::PhaseCost;
use crate::run::native::{discharge_from_packing_bodies, fill_and_settle_bodies};
use crate::run::RunOptions;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The reference scenes benched when none is given.
pub const REFERENCE_SCENES: [&str; 3] = [
    "reference_inputs/vfunnel_mortar.toml",
    "reference_inputs/vfunnel_bonded.toml",
    "reference_inputs/vfunnel_clumps.toml",
];

struct Row {
    name: String,
    spheres: usize,
    settle: PhaseCost,
    discharge: PhaseCost,
    outcome: String,
}

fn bench_one(scene: &Path) -> Result<Row> {
    let setup = setup_of(scene)?;
    let o = RunOptions {
        quiet: true,
        ..Default::default()
    };
    let (spheres, groups, settle) = fill_and_settle_bodies(&setup, &o)?;
    let packing: Vec<PackedParticle> = spheres
        .iter()
        .map(|s| PackedParticle {
            id: s.id,
            pos: s.pos,
            radius: s.radius,
            material: s.material,
        })
        .collect();
    let d = discharge_from_packing_bodies(&setup, &packing, &groups, &o)?;
    println!(
        "scene      {} ({} bodies, {} spheres, dt {:.3e} s)",
        setup.scene.name,
        setup.count,
        spheres.len(),
        setup.dt
    );
    println!(
        "settle     {:>8} steps {:>8.2} s CPU {:>10.3e} particle-steps per CPU s",
        settle.steps,
        settle.cpu_time_s,
        settle.particle_steps_per_cpu_s()
    );
    println!(
        "discharge  {:>8} steps {:>8.2} s CPU {:>10.3e} particle-steps per CPU s  ({:?})",
        d.cost.steps,
        d.cost.cpu_time_s,
        d.cost.particle_steps_per_cpu_s(),
        d.outcome
    );
    Ok(Row {
        name: setup.scene.name.clone(),
        spheres: spheres.len(),
        settle,
        discharge: d.cost,
        outcome: format!("{:?}", d.outcome),
    })
}

/// Benches the scenes (the reference ones when none is given) and prints a Markdown table of
/// particle-steps per CPU second, each relative to the first scene (the zero-age one by
/// default); with `out`, writes it there too (atomically).
pub fn bench_effects(scenes: &[PathBuf], out: Option<&Path>) -> Result<i32> {
    let scenes: Vec<PathBuf> = if scenes.is_empty() {
        REFERENCE_SCENES.iter().map(PathBuf::from).collect()
    } else {
        scenes.to_vec()
    };
    let mut rows = Vec::new();
    for s in &scenes {
        rows.push(bench_one(s)?);
    }
    let md = table(&scenes, &rows);
    println!();
    print!("{md}");
    if let Some(p) = out {
        write_atomic(p, md.as_bytes())?;
    }
    Ok(0)
}

fn table(scenes: &[PathBuf], rows: &[Row]) -> String {
    let mut s = String::new();
    let names: Vec<String> = scenes.iter().map(|p| p.display().to_string()).collect();
    let _ = writeln!(
        s,
        "Measured with `freshdem bench --effects {}`: the whole settle and discharge of each scene, particle-steps per second of the engine thread's CPU time; ratios against the first scene.\n",
        names.join(" ")
    );
    let _ = writeln!(
        s,
        "| scene | spheres | settle | discharge | settle ratio | discharge ratio | outcome |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    let base = rows.first().map(|r| {
        (
            r.settle.particle_steps_per_cpu_s(),
            r.discharge.particle_steps_per_cpu_s(),
        )
    });
    for r in rows {
        let (a, b) = (
            r.settle.particle_steps_per_cpu_s(),
            r.discharge.particle_steps_per_cpu_s(),
        );
        let (ra, rb) = base.map_or((1.0, 1.0), |(a0, b0)| (a / a0, b / b0));
        let _ = writeln!(
            s,
            "| {} | {} | {:.3e} | {:.3e} | {:.2} | {:.2} | {} |",
            r.name, r.spheres, a, b, ra, rb, r.outcome
        );
    }
    s
}
