//! Facts about the peers that the mapping relies on, each checked by running the real code.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use freshdem::peers::liggghts::ContactProbe;
use freshdem::peers::mapping::{damped_hertz_reference, e_star, measure_bounce};
use freshdem::peers::runner::{resolve_executable, run_probe};
use freshdem::peers::scene::{sphere_mass, PeerParticle};
use freshdem::peers::yade::write_yade_probe_deck;
use freshdem::peers::{testkit, Engine};
use glam::DVec3;

const R: f64 = 0.0025;

/// Gate bounce probe for YADE with the deck's script edited by `edit`; returns the bounce.
fn yade_gate_bounce(e: f64, edit: impl Fn(String) -> String) -> freshdem::peers::mapping::Bounce {
    let dir = tempfile::tempdir().unwrap();
    let p = PeerParticle {
        id: 1,
        pos: DVec3::new(0.004, -0.007, R + 2e-6),
        radius: R,
    };
    let scene = common::peers::probe_scene(&dir.path().join("in"), vec![p], e, 1e-7);
    let probe = ContactProbe {
        velocities: vec![DVec3::new(0.0, 0.0, -0.5)],
        steps: 14_000,
        every: 1,
    };
    let deck = write_yade_probe_deck(&scene, &probe, dir.path()).unwrap();
    let s = std::fs::read_to_string(&deck.script).unwrap();
    std::fs::write(&deck.script, edit(s)).unwrap();
    let rows = run_probe(&deck, Duration::from_secs(60)).unwrap_or_else(|e| panic!("{e}"));
    let samples: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[3] - R)).collect();
    measure_bounce(&samples, 0.5).expect("one contact")
}

#[test]
fn yade_facet_contact_uses_two_thirds_r() {
    // With the particle material on the facets (no correction), YADE's sphere-facet contact
    // must behave like Hertz with R* = 2r/3: the reason for the wall material.
    if !common::peers::peer_available(Engine::Yade) {
        return;
    }
    let b = yade_gate_bounce(0.9, |s| {
        s.replace("WALL_YOUNG = ", "WALL_YOUNG = YOUNG #")
            .replace("WALL_POISSON = ", "WALL_POISSON = POISSON #")
    });
    let m = sphere_mass(2650.0, R);
    let es = e_star(5e6, 0.3, 5e6, 0.3);
    let r23 = damped_hertz_reference(2.0 * R / 3.0, m, es, 0.9, 0.5, false);
    let r1 = damped_hertz_reference(R, m, es, 0.9, 0.5, false);
    println!(
        "MEASURED yade facet uncorrected: overlap {:.6e}, R*=2r/3 ref {:.6e}, R*=r ref {:.6e}",
        b.max_overlap, r23.max_overlap, r1.max_overlap
    );
    assert!(
        (b.max_overlap / r23.max_overlap - 1.0).abs() < 0.005,
        "{b:?} vs {r23:?}"
    );
    assert!((b.max_overlap / r1.max_overlap - 1.0).abs() > 0.05);
}

#[test]
fn yade_en_is_not_the_liggghts_mapping() {
    // `en` (Thornton 2013, B6) aims at the restitution of the clamped law itself, whereas
    // LIGGGHTS' beta mapping with limitForce gives e_eff = 0.397 for e = 0.3: never use `en`.
    if !common::peers::peer_available(Engine::Yade) {
        return;
    }
    let b = yade_gate_bounce(0.3, |s| s.replace("betan=BETA, betas=BETA,", "en=0.3,"));
    let lig = damped_hertz_reference(
        R,
        sphere_mass(2650.0, R),
        e_star(5e6, 0.3, 5e6, 0.3),
        0.3,
        0.5,
        false,
    );
    println!(
        "MEASURED yade en=0.3: restitution {:.5} (LIGGGHTS mapping, clamped: {:.5})",
        b.restitution, lig.restitution
    );
    assert!(
        (b.restitution / lig.restitution - 1.0).abs() > 0.05,
        "{b:?}"
    );
}

#[test]
fn clamped_restitution_differs_from_nominal() {
    // Reference only (no peer): with the force clamp the effective restitution exceeds e
    // (Schwager & Pöschel 2007); the attractive-force law gives e back (measured 0.30000 and
    // 0.90000: the beta mapping with the delta^{1/4} damping is velocity independent).
    let (m, es) = (sphere_mass(2650.0, R), e_star(5e6, 0.3, 5e6, 0.3));
    for e in [0.3, 0.9] {
        let c = damped_hertz_reference(R, m, es, e, 0.5, false);
        let a = damped_hertz_reference(R, m, es, e, 0.5, true);
        println!(
            "MEASURED reference e={e}: clamped {:.5}, attractive {:.5}",
            c.restitution, a.restitution
        );
        assert!(c.restitution > a.restitution);
    }
}

/// Runs a hand-written LIGGGHTS input in `dir`; returns (exit code, screen log).
fn liggghts_raw(dir: &Path, input: &str, screen: &str) -> (Option<i32>, String) {
    std::fs::write(dir.join("in.t"), input).unwrap();
    let exe = resolve_executable(Engine::Liggghts).unwrap();
    let _ = std::fs::remove_file(dir.join(screen));
    let out = Command::new(exe)
        .args(["-in", "in.t", "-screen", screen, "-log", "none"])
        .current_dir(dir)
        .output()
        .unwrap();
    // the screen file read as bytes: an aborting LIGGGHTS sometimes leaves non-UTF-8 bytes after
    // its ERROR line (seen in about 1 run in 4 here), which `read_to_string` turned into an empty
    // log; stdout/stderr are appended in case the message went there
    let text = format!(
        "{}{}{}",
        String::from_utf8_lossy(&std::fs::read(dir.join(screen)).unwrap_or_default()),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code(), text)
}

fn gate_input(dir: &Path, tail: &str, wall_kw_before_mesh: bool) -> String {
    freshdem::peers::stl::write_ascii_stl(&dir.join("gate.stl"), "gate", &testkit::gate()).unwrap();
    let wall = if wall_kw_before_mesh {
        "fix gw all wall/gran model hertz tangential history limitForce on mesh n_meshes 1 meshes gate"
    } else {
        "fix gw all wall/gran model hertz tangential history mesh n_meshes 1 meshes gate limitForce on"
    };
    format!(
        "atom_style granular\natom_modify map array\nboundary f f f\nnewton off\ncommunicate single vel yes\nunits si\n\
region b block -0.05 0.05 -0.05 0.05 -0.05 0.05 units box\ncreate_box 1 b\nneighbor 0.001 bin\n\
fix m1 all property/global youngsModulus peratomtype 5e6\nfix m2 all property/global poissonsRatio peratomtype 0.3\n\
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.5\nfix m4 all property/global coefficientFriction peratomtypepair 1 0.5\n\
pair_style gran model hertz tangential history\npair_coeff * *\ntimestep 1e-6\n\
create_atoms 1 single 0.004 0.004 0.01 units box\nset atom 1 diameter 0.005 density 2650\n\
fix gate all mesh/surface file gate.stl type 1\n{wall}\nfix 1 all nve/sphere\nfix 2 all gravity 9.81 vector 0 0 -1\n\
variable zz equal z[1]\n{tail}\n"
    )
}

#[test]
fn liggghts_pitfalls() {
    if !common::peers::peer_available(Engine::Liggghts) {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    // 1. run N pre no right after an unfix: no physics (the sphere stays put)
    let tail = "run 1000\nunfix gw\nunfix gate\nrun 20000 pre no\nprint \"ZFINAL ${zz}\"";
    let (c, log) = liggghts_raw(d.path(), &gate_input(d.path(), tail, false), "screen.log");
    let z: f64 = log
        .lines()
        .find_map(|l| l.strip_prefix("ZFINAL "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    println!(
        "MEASURED liggghts pre no after unfix: exit {c:?}, z after 0.02 s of 'free fall' = {z}"
    );
    assert_eq!(c, Some(0));
    assert!(z > 0.0099, "the sphere moved: {z}");
    // ... while the same with `pre yes` falls 0.5 g t^2 ≈ 2 mm
    let tail = "run 1000\nunfix gw\nunfix gate\nrun 20000\nprint \"ZFINAL ${zz}\"";
    let (_, log) = liggghts_raw(d.path(), &gate_input(d.path(), tail, false), "screen.log");
    let z2: f64 = log
        .lines()
        .find_map(|l| l.strip_prefix("ZFINAL "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(z2 < 0.0085, "{z2}");
    // 2. model keywords before the mesh arguments are an error
    let (c, log) = liggghts_raw(
        d.path(),
        &gate_input(d.path(), "run 10", true),
        "screen.log",
    );
    assert_eq!(c, Some(1));
    assert!(log.contains("wrong keyword order"), "{log}");
    // 3. check/timestep/gran period not fitting the thermo interval is an error
    let tail = "fix ts all check/timestep/gran 300 0.1 0.1\nthermo 1000\nthermo_style custom step f_ts[1]\nrun 2000";
    let (c, log) = liggghts_raw(d.path(), &gate_input(d.path(), tail, false), "screen.log");
    assert_eq!(c, Some(1));
    assert!(
        log.contains("Thermo and fix not computed at compatible times"),
        "{log}"
    );
    // 4. E < 5e6 is refused
    let inp = gate_input(d.path(), "run 10", false).replace(
        "youngsModulus peratomtype 5e6",
        "youngsModulus peratomtype 1e6",
    );
    let (c, log) = liggghts_raw(d.path(), &inp, "screen.log");
    assert_eq!(c, Some(1));
    assert!(log.contains("youngsModulus >= 5e6 required"), "{log}");
    // 5. -screen none segfaults once a mesh is read
    let (c, _) = liggghts_raw(d.path(), &gate_input(d.path(), "run 10", false), "none");
    println!("MEASURED liggghts -screen none: exit {c:?}");
    assert!(c == Some(139) || c.is_none(), "{c:?}");
}
