//! A single clump dropped on the gate of the default funnel (bounce and spin), native against
//! YADE 2023.02a (`O.bodies.clump`) and LIGGGHTS-PUBLIC 3.8.0 (`fix multisphere` with
//! `particletemplate/multisphere`). The clump is an L of three touching 2.5 mm spheres (no
//! overlap, so "sum" mass properties are exact in all three codes), tilted and spinning,
//! falling at 0.5 m/s from 1 mm above the gate; compared: the impact time, and the centre-of-
//! mass velocity and angular velocity once the bounce is over. Runs for real.

mod common;

use common::peers::peer_available;
use freshdem::engine::Sphere;
use freshdem::io::packing::PackedParticle;
use freshdem::laws::*;
use freshdem::peers::convert::peer_scene_bodies;
use freshdem::peers::liggghts_bodies::MultisphereProbe;
use freshdem::peers::runner::run_probe;
use freshdem::peers::yade_bodies::BodyProbe;
use freshdem::peers::Engine;
use freshdem::run::native::build_world_with;
use freshdem::scene::{parse_scene, Setup};
use glam::{DMat3, DQuat, DVec3};
use std::path::Path;
use std::time::Duration;

const R: f64 = 0.0025;
const DT: f64 = 1e-6;
const STEPS: u64 = 30_000;
const EVERY: u64 = 10;

fn scene(e: f64) -> Setup {
    let text = std::fs::read_to_string("reference_inputs/vfunnel_mortar.toml")
        .unwrap()
        .replace("effects = [\"gravity\", \"friction\"]", "effects = [\"gravity\", \"friction\", \"clumps\"]")
        .replace("dt = 4.0e-5 ", &format!("dt = {DT:e} "))
        .replace("restitution = 0.3 ", &format!("restitution = {e} "))
        .replace("count = 4000 ", "count = 10 ")
        .replace(
            "[comparison]",
            &format!(
                "[clumps]\nmass_properties = \"sum\"\n[[clumps.templates]]\nname = \"ell\"\nfraction = 1.0\nmembers = [{{ offset = [0.0, 0.0, 0.0], radius = {R} }}, {{ offset = [{d}, 0.0, 0.0], radius = {R} }}, {{ offset = [0.0, {d}, 0.0], radius = {R} }}]\n\n[comparison]",
                d = 2.0 * R
            ),
        );
    let loaded = parse_scene(&text, Path::new("clump_drop.toml")).unwrap();
    Setup::new(&loaded).unwrap_or_else(|e| panic!("{e}"))
}

/// Initial state: orientation, COM, velocity, spin. The turn about z is chosen so that every
/// member's footprint is at least 3 mm from both diagonals of the gate (YADE doubles the force
/// of a sphere over the edge shared by two facets, see docs/peer_mapping.md).
fn start(s: &Setup) -> (DQuat, DVec3, DVec3, DVec3, Vec<DVec3>) {
    let shape = &s.clumps.as_ref().unwrap().templates[0].shape;
    let tilt = DQuat::from_axis_angle(DVec3::new(1.0, 0.4, 0.0).normalize(), 0.35);
    let lowest = |q: DQuat| {
        shape
            .members
            .iter()
            .map(|m| (q * m.center).z)
            .fold(f64::MAX, f64::min)
    };
    let mut best = (0.0, DQuat::IDENTITY);
    for k in 0..72 {
        let q = tilt * DQuat::from_rotation_z(k as f64 * 5f64.to_radians());
        let com = DVec3::new(0.0085, 0.0, 0.0);
        let d = shape
            .members
            .iter()
            .map(|m| {
                let x = com + q * m.center;
                ((x.x - x.y).abs() / 2f64.sqrt()).min((x.x + x.y).abs() / 2f64.sqrt())
            })
            .fold(f64::MAX, f64::min);
        if d > best.0 {
            best = (d, q);
        }
    }
    assert!(best.0 > 3e-3, "{}", best.0);
    let q = best.1;
    let com = DVec3::new(0.0085, 0.0, R + 1e-3 - lowest(q));
    let members: Vec<DVec3> = shape.members.iter().map(|m| com + q * m.center).collect();
    (
        q,
        com,
        DVec3::new(0.05, -0.02, -0.5),
        DVec3::new(2.0, -3.0, 4.0),
        members,
    )
}

/// (t, COM, V, omega) every EVERY steps.
type Traj = Vec<(f64, DVec3, DVec3, DVec3)>;

fn native_with(e: f64, incremental: bool) -> Traj {
    let s = scene(e);
    let (q, _com, v, w, members) = start(&s);
    let spheres: Vec<Sphere> = members
        .iter()
        .enumerate()
        .map(|(k, x)| Sphere {
            id: k as u64 + 1,
            pos: *x,
            vel: DVec3::ZERO,
            omega: DVec3::ZERO,
            radius: R,
            density: 2650.0,
            material: 0,
        })
        .collect();
    macro_rules! run {
        ($t:expr) => {{
    let law = ContactModel { normal: HertzMindlin::<false>, tangential: $t, rolling: NoRolling };
    let mut world = build_world_with(&s, law, &spheres, &[vec![1, 2, 3]]).unwrap();
    {
        let b = &mut world.clumps.as_mut().unwrap().clumps[0].body;
        // (the body frame re-derived from the member positions may differ from the template's
        // principal frame by a flip of the axes; the members are where they were placed)
        let _ = q;
        b.vel = v;
        b.l = b.world_inertia() * w;
    }
    let mut out = Vec::new();
    for st in 1..=STEPS {
        world.step();
        if st.is_multiple_of(EVERY) {
            let b = &world.clumps.as_ref().unwrap().clumps[0].body;
            out.push((world.time, b.pos, b.vel, b.omega()));
        }
    }
    out
        }};
    }
    if incremental {
        run!(IncrementalHistory)
    } else {
        run!(TotalHistory)
    }
}

fn peer(engine: Engine, e: f64) -> Traj {
    let s = scene(e);
    let (q, com, v, w, members) = start(&s);
    let pk: Vec<PackedParticle> = members
        .iter()
        .enumerate()
        .map(|(k, x)| PackedParticle {
            id: k as u64 + 1,
            pos: *x,
            radius: R,
            material: 0,
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let ps = peer_scene_bodies(&s, Some(&pk), &[vec![1, 2, 3]], &dir.path().join("in")).unwrap();
    let deck_dir = dir.path().join("deck");
    match engine {
        Engine::Yade => {
            let probe = BodyProbe {
                sphere_velocities: vec![],
                clump_motion: vec![(v, w)],
                steps: STEPS,
                every: EVERY,
            };
            let deck =
                freshdem::peers::yade_bodies::write_deck(&ps, &deck_dir, Some(&probe)).unwrap();
            let rows = run_probe(&deck, Duration::from_secs(600)).unwrap_or_else(|e| panic!("{e}"));
            rows.iter()
                .map(|r| {
                    (
                        r[0],
                        DVec3::new(r[1], r[2], r[3]),
                        DVec3::new(r[4], r[5], r[6]),
                        DVec3::new(r[7], r[8], r[9]),
                    )
                })
                .collect()
        }
        Engine::Liggghts => {
            // the template's members are in the principal frame: the orientation is q
            let probe = MultisphereProbe {
                template: 0,
                com,
                q,
                vel: v,
                omega: w,
                steps: STEPS,
                every: EVERY,
            };
            let deck =
                freshdem::peers::liggghts_bodies::write_deck(&ps, &deck_dir, Some(&probe)).unwrap();
            let rows = run_probe(&deck, Duration::from_secs(600)).unwrap_or_else(|e| panic!("{e}"));
            // equal non-overlapping members: COM = mean, V = mean velocity; omega from the
            // member velocities by least squares, u_m = omega x d_m
            rows.iter()
                .map(|r| {
                    let n = (r.len() - 1) / 6;
                    let x: Vec<DVec3> = (0..n)
                        .map(|k| DVec3::new(r[1 + 6 * k], r[2 + 6 * k], r[3 + 6 * k]))
                        .collect();
                    let u: Vec<DVec3> = (0..n)
                        .map(|k| DVec3::new(r[4 + 6 * k], r[5 + 6 * k], r[6 + 6 * k]))
                        .collect();
                    let xc = x.iter().sum::<DVec3>() / n as f64;
                    let vc = u.iter().sum::<DVec3>() / n as f64;
                    let mut a = DMat3::ZERO;
                    let mut b = DVec3::ZERO;
                    for k in 0..n {
                        let d = x[k] - xc;
                        // omega x d = -[d]x omega ; normal equations with M = -[d]x
                        let m = DMat3::from_cols(
                            DVec3::new(0.0, d.z, -d.y),
                            DVec3::new(-d.z, 0.0, d.x),
                            DVec3::new(d.y, -d.x, 0.0),
                        );
                        a += m.transpose() * m;
                        b -= m.transpose() * (u[k] - vc);
                    }
                    (r[0], xc, vc, a.inverse() * b)
                })
                .collect()
        }
    }
}

/// Impact: first record where vz departs from free fall by more than 1 mm/s.
fn impact(t: &Traj) -> f64 {
    let (t0, _, v0, _) = t[0];
    t.iter()
        .find(|(tt, _, v, _)| (v.z - (v0.z - 9.81 * (tt - t0))).abs() > 1e-3)
        .map(|x| x.0)
        .expect("an impact")
}

fn at(t: &Traj, time: f64) -> (f64, DVec3, DVec3, DVec3) {
    *t.iter()
        .min_by(|a, b| (a.0 - time).abs().total_cmp(&(b.0 - time).abs()))
        .unwrap()
}

fn check(e: f64) {
    let (total, incremental) = (native_with(e, false), native_with(e, true));
    let ti = impact(&total);
    assert_eq!(impact(&incremental), ti);
    for (name, n) in [("total", &total), ("incremental", &incremental)] {
        for k in [3.0, 10.0, 28.0] {
            let r = at(n, ti + k * 1e-3);
            eprintln!(
                "e = {e}: native ({name} tangential) t_i + {k} ms: V {:.5} omega {:.4}",
                r.2, r.3
            );
        }
    }
    let end = *total.last().unwrap();
    if e == 1.0 {
        // a real bounce (the second member hits about 6 ms after the first) and a new spin
        assert!(at(&total, ti + 10e-3).2.z > 0.1, "the clump bounced");
    }
    assert!(
        (end.3 - DVec3::new(2.0, -3.0, 4.0)).length() > 5.0,
        "the spin changed: {}",
        end.3
    );
    // the two tangential laws differ in the stick phases of this oblique impact by several %:
    // each peer is compared with the native run on its own law (YADE: incremental, LIGGGHTS:
    // total displacement), see docs/peer_mapping.md
    let lw = (end.3 - incremental.last().unwrap().3).length() / end.3.length();
    eprintln!(
        "e = {e}: native total vs incremental tangential law: |domega|/|omega| = {:.2} %",
        100.0 * lw
    );
    for (engine, reference) in [(Engine::Yade, &incremental), (Engine::Liggghts, &total)] {
        if !peer_available(engine) {
            continue;
        }
        let p = peer(engine, e);
        let tp = impact(&p);
        // the impact time to 2 records (20 us of a 2 ms fall)
        assert!(
            (tp - ti).abs() <= 2.0 * EVERY as f64 * DT + 1e-12,
            "{engine}: impact {tp} vs {ti}"
        );
        // after the first contact (3 ms) and after both bounces (28 ms): V and omega within
        // 2.5 % of their magnitudes (measured: <= 0.7 % for LIGGGHTS, <= 2.2 % for YADE, whose
        // contact plane rotation is first order)
        for k in [3.0, 28.0] {
            let (_, _, vr, wr) = at(reference, ti + k * 1e-3);
            let (_, _, vp, wp) = at(&p, tp + k * 1e-3);
            let dv = (vp - vr).length() / vr.length();
            let dw = (wp - wr).length() / wr.length();
            eprintln!("e = {e}: {engine} t_i + {k} ms: V {vp:.5} omega {wp:.4}: |dV|/|V| = {:.3} %, |domega|/|omega| = {:.3} %", 100.0 * dv, 100.0 * dw);
            assert!(
                dv < 0.025 && dw < 0.025,
                "{engine} at t_i + {k} ms: V {vp} vs {vr}, omega {wp} vs {wr}"
            );
        }
    }
}

#[test]
fn clump_bounce_and_spin_against_yade_and_liggghts() {
    // restitution 1: no contact damping; 0.3: damped with the member's own mass (YADE's
    // convention and ours; the LIGGGHTS deck gives each member atom its share of the body
    // mass for that, see peers::liggghts_bodies)
    check(1.0);
    check(0.3);
}
