//! Hard cases that must stay finite with bounded energy, or fail with a clear error where the
//! input is impossible.

mod common;
use common::*;
use freshdem::engine::{Watchdog, World};
use freshdem::geometry::TriMesh;
use freshdem::laws::timestep::rayleigh_step;
use freshdem::laws::ContactLaw;
use freshdem::scene::{parse_scene, Setup, WatchdogSpec};
use glam::DVec3;
use std::path::Path;

fn planes(list: &[([f64; 3], [f64; 3])]) -> String {
    list.iter()
        .map(|(p, n)| {
            format!(
                "[[geometry.planes]]\npoint = [{}, {}, {}]\nnormal = [{}, {}, {}]\n",
                p[0], p[1], p[2], n[0], n[1], n[2]
            )
        })
        .collect()
}

fn open_box(half_x: f64, half_y: f64) -> String {
    planes(&[
        ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([-half_x, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ([half_x, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ([0.0, -half_y, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, half_y, 0.0], [0.0, -1.0, 0.0]),
    ])
}

/// Runs `steps` steps under the watchdog; returns the largest kinetic energy seen.
fn run_watched<M: ContactLaw>(w: &mut World<M>, steps: u64) -> f64 {
    let mut dog = Watchdog::new(&WatchdogSpec::default(), w);
    let mut kmax: f64 = 0.0;
    for _ in 0..steps {
        w.step();
        dog.check(w).unwrap_or_else(|e| panic!("{e}"));
        if w.steps.is_multiple_of(1000) {
            kmax = kmax.max(w.particles.kinetic_energy());
        }
    }
    dog.check_now(w).unwrap_or_else(|e| panic!("{e}"));
    kmax
}

fn lattice(n: [usize; 3], spacing: f64, origin: DVec3, m: &Mat) -> Vec<freshdem::engine::Sphere> {
    let mut v = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let p = origin + DVec3::new(i as f64, j as f64, k as f64) * spacing;
                v.push(sphere(v.len() as u64 + 1, p, DVec3::ZERO, m));
            }
        }
    }
    v
}

#[test]
fn initial_overlaps_of_20_percent_relax_without_blowing_up() {
    let m = Mat::mortar();
    let dt = 0.1 * rayleigh_step(m.radius, m.density, m.young, m.poisson);
    let r = m.radius;
    let s = setup(&scene_text(
        &m,
        dt,
        "\"gravity\", \"friction\"",
        &open_box(0.02, 0.02),
    ));
    // 5x5x5 spheres 1.8 r apart: every neighbour pair overlaps by 0.2 r
    let spheres = lattice([5, 5, 5], 1.8 * r, DVec3::new(-3.6 * r, -3.6 * r, r), &m);
    let mut w = world(&s, FRICTIONAL, &spheres);
    let e0 = w.energies();
    assert!(e0.elastic > 0.0);
    let (frac, _, _) = w.max_overlap();
    assert!(
        (frac - 0.2).abs() < 1e-9,
        "the start has 20% overlaps: {frac}"
    );
    let kmax = run_watched(&mut w, 40_000);
    // the stored elastic energy can at most become kinetic energy (plus what gravity adds)
    let g_work: f64 = w.particles.mass.iter().sum::<f64>() * 9.81 * 10.0 * r;
    assert!(
        kmax <= e0.elastic + g_work,
        "kinetic {kmax} above the stored {}",
        e0.elastic
    );
    let (frac, _, _) = w.max_overlap();
    assert!(frac < 0.1, "overlaps relaxed: {frac}");
}

#[test]
fn wall_impact_at_20_m_per_s() {
    // steel-like sphere on a rigid plane: bounded rebound, overlap well below the radius
    let m = Mat {
        density: 7800.0,
        young: 200e9,
        poisson: 0.3,
        restitution: 0.5,
        friction: 0.3,
        radius: 0.0025,
    };
    let dt = 0.1 * rayleigh_step(m.radius, m.density, m.young, m.poisson);
    let floor = planes(&[([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])]);
    let s = setup(&scene_text(&m, dt, "\"friction\"", &floor));
    let mut a = sphere(
        1,
        DVec3::new(0.0, 0.0, 1.001 * m.radius),
        DVec3::new(3.0, 0.0, -20.0),
        &m,
    );
    a.omega = DVec3::new(0.0, 500.0, 0.0);
    let mut w = world(&s, FRICTIONAL, &[a]);
    let k0 = w.particles.kinetic_energy();
    run_watched(&mut w, 20_000);
    assert!(w.particles.vel[0].z > 0.0, "it bounced");
    assert!(w.particles.kinetic_energy() < k0, "no energy from nowhere");
    assert!(
        (w.particles.vel[0].z / 20.0 - 0.5).abs() < 0.01,
        "restitution kept: {}",
        w.particles.vel[0].z
    );

    // the default mortar stiffness cannot take 20 m/s: the Hertz overlap would exceed the
    // radius. The watchdog must stop the run with a clear message, not return nonsense.
    let mm = Mat::mortar();
    let dt = 0.1 * rayleigh_step(mm.radius, mm.density, mm.young, mm.poisson);
    let s = setup(&scene_text(&mm, dt, "", &floor));
    let b = sphere(
        1,
        DVec3::new(0.0, 0.0, mm.radius),
        DVec3::new(0.0, 0.0, -20.0),
        &mm,
    );
    let mut w = world(&s, FRICTIONLESS, &[b]);
    let mut dog = Watchdog::new(
        &WatchdogSpec {
            check_every: 1,
            ..Default::default()
        },
        &w,
    );
    let err = (0..10_000)
        .find_map(|_| {
            w.step();
            dog.check(&w).err()
        })
        .expect("the watchdog must fire");
    let msg = err.to_string();
    assert!(
        msg.contains("overlap") && msg.contains("particle 1 and a wall"),
        "{msg}"
    );
    assert!(err.last_good.is_some());
}

#[test]
fn column_of_10000_particles_at_rest_for_1e5_steps() {
    // 10 x 10 stacks of 100 spheres on a floor, each contact pre-compressed to the static Hertz
    // overlap of the weight it carries: an equilibrium that must hold for 1e5 steps.
    let m = Mat::mortar();
    let r = m.radius;
    let half = 10.0 * r;
    let s = setup(&scene_text(
        &m,
        4e-5,
        "\"gravity\", \"friction\"",
        &open_box(half, half),
    ));
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let e_star = m.young / (2.0 * (1.0 - m.poisson * m.poisson));
    // F = 4/3 E* sqrt(R*) delta^(3/2); R* = r on the floor (same E), r/2 between spheres
    let overlap = |f: f64, r_eff: f64| (3.0 * f / (4.0 * e_star * r_eff.sqrt())).powf(2.0 / 3.0);
    let n_layers = 100;
    let mut z = vec![r - overlap(n_layers as f64 * mass * 9.81, r)];
    for k in 1..n_layers {
        let carried = (n_layers - k) as f64 * mass * 9.81;
        let prev = z[k - 1];
        z.push(prev + 2.0 * r - overlap(carried, 0.5 * r));
    }
    let mut spheres = Vec::new();
    for zk in &z {
        for j in 0..10 {
            for i in 0..10 {
                let p = DVec3::new((i as f64 - 4.5) * 2.0 * r, (j as f64 - 4.5) * 2.0 * r, *zk);
                spheres.push(sphere(spheres.len() as u64 + 1, p, DVec3::ZERO, &m));
            }
        }
    }
    assert_eq!(spheres.len(), 10_000);
    let mut w = world(&s, FRICTIONAL, &spheres);
    let z0: Vec<(u64, f64)> = w
        .particles
        .id
        .iter()
        .copied()
        .zip(w.particles.pos.iter().map(|p| p.z))
        .collect();
    let kmax = run_watched(&mut w, 100_000);
    let weight = 10_000.0 * mass * 9.81;
    // at rest: the largest kinetic energy seen is a tiny fraction of m g r per particle
    assert!(kmax < 1e-6 * weight * r, "kinetic energy {kmax} J");
    let start: std::collections::HashMap<u64, f64> = z0.into_iter().collect();
    let drift = (0..w.particles.len())
        .map(|i| (w.particles.pos[i].z - start[&w.particles.id[i]]).abs())
        .fold(0.0, f64::max);
    // no particle moved by more than 1% of its radius
    assert!(drift < 0.01 * r, "largest vertical drift {drift} m");
}

#[test]
fn dt_at_0_9_of_the_stable_bound_stays_stable_and_above_is_rejected() {
    let m = Mat::mortar();
    let r = m.radius;
    let walls = open_box(0.02, 0.02);
    let probe = setup(&scene_text(&m, 1e-6, "\"gravity\", \"friction\"", &walls));
    let bound = probe.dt_bound;
    assert!(
        bound < probe.rayleigh,
        "the Hertz bound at 1 m/s is the tighter one here"
    );
    let s = setup(&scene_text(
        &m,
        0.9 * bound,
        "\"gravity\", \"friction\"",
        &walls,
    ));
    // 288 spheres dropped as a loose lattice into a box: impacts up to about 0.5 m/s
    let spheres = lattice(
        [6, 6, 8],
        2.2 * r,
        DVec3::new(-5.5 * r, -5.5 * r, 1.2 * r),
        &m,
    );
    let mut w = world(&s, FRICTIONAL, &spheres);
    let steps = (3.0 / s.dt) as u64;
    run_watched(&mut w, steps);
    let weight: f64 = w.particles.mass.iter().sum::<f64>() * 9.81;
    assert!(
        w.particles.kinetic_energy() < 1e-3 * weight * r,
        "settled: {}",
        w.particles.kinetic_energy()
    );
    assert!(
        w.particles.pos.iter().all(|p| p.z > 0.0 && p.z < 0.05),
        "nothing escaped"
    );
    // above the bound: a clear error naming the file and the key
    let text = scene_text(&m, 1.1 * bound, "", &walls);
    let loaded = parse_scene(&text, Path::new("fast.toml")).unwrap();
    let msg = Setup::new(&loaded).unwrap_err().to_string();
    assert!(
        msg.contains("fast.toml") && msg.contains("time.dt") && msg.contains("stable bound"),
        "{msg}"
    );
}

/// A flat square [-a, a]^2 at z = 0 made of 8 triangles around a centre vertex.
fn fan_square(a: f64) -> TriMesh {
    let c = DVec3::ZERO;
    let ring = [
        DVec3::new(a, 0.0, 0.0),
        DVec3::new(a, a, 0.0),
        DVec3::new(0.0, a, 0.0),
        DVec3::new(-a, a, 0.0),
        DVec3::new(-a, 0.0, 0.0),
        DVec3::new(-a, -a, 0.0),
        DVec3::new(0.0, -a, 0.0),
        DVec3::new(a, -a, 0.0),
    ];
    let tris: Vec<[DVec3; 3]> = (0..8).map(|k| [c, ring[k], ring[(k + 1) % 8]]).collect();
    TriMesh::from_triangles("fan", &tris, 1e-12).unwrap()
}

#[test]
fn sphere_resting_on_a_mesh_vertex_and_edge_feels_its_weight_once() {
    let m = Mat {
        restitution: 0.3,
        ..Mat::mortar()
    };
    let r = m.radius;
    let dt = 0.05 * rayleigh_step(r, m.density, m.young, m.poisson);
    let mut s = setup(&scene_text(&m, dt, "\"gravity\", \"friction\"", FAR_PLANE));
    s.meshes.push(fan_square(0.05));
    s.mesh_is_gate.push(false);
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    // static Hertz overlap on a wall of the same material: m g = 4/3 E* sqrt(R) delta^1.5
    let e_star = m.young / (2.0 * (1.0 - m.poisson * m.poisson));
    let delta = (3.0 * mass * 9.81 / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    for (what, xy) in [
        ("vertex", DVec3::ZERO),
        ("edge", DVec3::new(0.02, 0.0, 0.0)),
        ("diagonal edge", DVec3::new(0.01, 0.01, 0.0)),
    ] {
        let a = sphere(1, xy + DVec3::new(0.0, 0.0, r), DVec3::ZERO, &m);
        let mut w = world(&s, FRICTIONAL, &[a]);
        run_watched(&mut w, 60_000);
        let z = w.particles.pos[0].z;
        // a doubled contact would halve... it would give the overlap of half the weight
        assert!(
            ((r - z) / delta - 1.0).abs() < 0.01,
            "{what}: overlap {} vs {delta}",
            r - z
        );
        assert_eq!(w.walls.contact_count(), 1, "{what}: exactly one contact");
        assert!(
            (w.particles.pos[0] - xy).truncate().length() < 1e-9,
            "{what}: no sideways push"
        );
    }
}

#[test]
fn radius_ratio_1_to_10() {
    let big = Mat {
        radius: 0.01,
        restitution: 0.5,
        ..Mat::mortar()
    };
    let small = Mat {
        radius: 0.001,
        ..big.clone()
    };
    let dt = 0.1 * rayleigh_step(small.radius, small.density, small.young, small.poisson);
    let text = scene_text(
        &small,
        dt,
        "\"gravity\", \"friction\"",
        &open_box(0.05, 0.05),
    );
    let s = setup(&text);
    let mut spheres = vec![sphere(
        1,
        DVec3::new(0.0, 0.0, big.radius),
        DVec3::ZERO,
        &big,
    )];
    // ten small spheres raining onto the big one
    for k in 0..10 {
        let p = DVec3::new(
            0.002 * (k as f64 - 4.5),
            0.001 * (k % 3) as f64,
            2.0 * big.radius + 0.003 + 0.0025 * k as f64,
        );
        spheres.push(sphere(k + 2, p, DVec3::new(0.0, 0.0, -1.0), &small));
    }
    let mut w = world(&s, FRICTIONAL, &spheres);
    run_watched(&mut w, 200_000);
    let weight: f64 = w.particles.mass.iter().sum::<f64>() * 9.81;
    assert!(
        w.particles.kinetic_energy() < 1e-3 * weight * small.radius,
        "came to rest"
    );
    assert!(
        w.particles.pos.iter().all(|p| p.z > 0.0),
        "nothing fell through the floor"
    );
}
