//! Conservation laws: energy without damping or friction, momentum in collisions.

mod common;
use common::*;
use glam::DVec3;
use rand::{Rng, SeedableRng};

fn box_planes(half: f64) -> String {
    let mut s = String::new();
    for (p, n) in [
        ([0.0, 0.0, -half], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, half], [0.0, 0.0, -1.0]),
        ([-half, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ([half, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ([0.0, -half, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, half, 0.0], [0.0, -1.0, 0.0]),
    ] {
        s.push_str(&format!(
            "[[geometry.planes]]\npoint = [{}, {}, {}]\nnormal = [{}, {}, {}]\n",
            p[0], p[1], p[2], n[0], n[1], n[2]
        ));
    }
    s
}

#[test]
fn energy_is_conserved_without_damping_over_1e5_steps() {
    // 60 elastic, frictionless spheres bouncing in a closed box with gravity off.
    let m = Mat {
        restitution: 1.0,
        friction: 0.0,
        ..Mat::mortar()
    };
    let dt_r = freshdem::laws::timestep::rayleigh_step(m.radius, m.density, m.young, m.poisson);
    let dt = 0.1 * dt_r;
    let s = setup(&scene_text(&m, dt, "", &box_planes(0.03)));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut spheres = Vec::new();
    for i in 0..4 {
        for j in 0..5 {
            for k in 0..3 {
                let pos = DVec3::new(
                    -0.02 + 0.013 * i as f64,
                    -0.02 + 0.01 * j as f64,
                    -0.02 + 0.02 * k as f64,
                );
                let vel = DVec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                spheres.push(sphere(spheres.len() as u64 + 1, pos, vel, &m));
            }
        }
    }
    let mut w = world(&s, FRICTIONLESS, &spheres);
    let e0 = w.energies().total();
    let mut worst: f64 = 0.0;
    let mut contacts_seen = 0usize;
    for step in 0..100_000 {
        w.step();
        if step % 100 == 0 {
            let e = w.energies().total();
            worst = worst.max((e - e0).abs() / e0);
            contacts_seen += w.walls.contact_count();
        }
    }
    assert!(
        contacts_seen > 100,
        "the test must actually bounce particles"
    );
    // velocity Verlet is symplectic: the energy error stays bounded (no drift) at O(dt^2);
    // at dt = 0.1 T_R it was measured at 4.5e-4 (bounded, not growing); the bound is 1e-3
    assert!(worst < 1e-3, "largest relative energy error {worst:e}");
    eprintln!("largest relative energy error over 1e5 steps: {worst:.2e}");
}

#[test]
fn momentum_is_conserved_in_oblique_frictional_collisions() {
    let m = Mat {
        restitution: 0.5,
        friction: 0.5,
        ..Mat::mortar()
    };
    let s = setup(&scene_text(&m, 1e-6, "\"friction\"", FAR_PLANE));
    let r = m.radius;
    let mut a = sphere(1, DVec3::new(-r, 0.0, 0.0), DVec3::new(1.0, 0.3, -0.2), &m);
    let mut b = sphere(
        2,
        DVec3::new(r * 1.001, 0.6 * r, 0.1 * r),
        DVec3::new(-0.5, 0.0, 0.1),
        &m,
    );
    a.omega = DVec3::new(10.0, -40.0, 3.0);
    b.omega = DVec3::new(-5.0, 0.0, 60.0);
    let b_radius = b.radius;
    let mut w = world(&s, FRICTIONAL, &[a, b]);
    let momenta = |w: &freshdem::engine::World<Frictional>| {
        let p = &w.particles;
        let mut lin = DVec3::ZERO;
        let mut ang = DVec3::ZERO;
        for i in 0..p.len() {
            lin += p.vel[i] * p.mass[i];
            ang += p.pos[i].cross(p.vel[i]) * p.mass[i] + p.omega[i] / p.inv_inertia[i];
        }
        (lin, ang)
    };
    let (l0, a0) = momenta(&w);
    let mut touched = false;
    for _ in 0..20_000 {
        w.step();
        let d = (w.particles.pos[0] - w.particles.pos[1]).length();
        touched |= d < r + b_radius;
    }
    assert!(touched, "the spheres must collide");
    let (l1, a1) = momenta(&w);
    // contact forces are equal and opposite and the torques balance r x F exactly
    // (lever arms r_i - delta/2 + r_j - delta/2 = distance), so only round-off remains
    assert!(
        (l1 - l0).length() <= 1e-12 * l0.length(),
        "linear {l0} -> {l1}"
    );
    assert!(
        (a1 - a0).length() <= 1e-10 * a0.length(),
        "angular {a0} -> {a1}"
    );
    // and the collision did change the individual motions
    assert!((w.particles.omega[0] - DVec3::new(10.0, -40.0, 3.0)).length() > 1.0);
}
