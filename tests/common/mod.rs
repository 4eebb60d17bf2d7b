//! Helpers shared by the integration tests: scenes from TOML text, worlds from explicit spheres.
#![allow(dead_code)]

use freshdem::engine::{Sphere, World};
use freshdem::laws::*;
use freshdem::run::native::{build_world, insertion_spheres};
use freshdem::scene::{load_scene, parse_scene, Setup};
use glam::DVec3;
use std::path::Path;

pub type Frictionless = ContactModel<HertzMindlin<false>, NoFriction, NoRolling>;
pub type Frictional = ContactModel<HertzMindlin<false>, TotalHistory, NoRolling>;

pub const FRICTIONLESS: Frictionless = ContactModel {
    normal: HertzMindlin::<false>,
    tangential: NoFriction,
    rolling: NoRolling,
};
pub const FRICTIONAL: Frictional = ContactModel {
    normal: HertzMindlin::<false>,
    tangential: TotalHistory,
    rolling: NoRolling,
};

/// Material and numerics of a test scene.
#[derive(Clone, Debug)]
pub struct Mat {
    pub density: f64,
    pub young: f64,
    pub poisson: f64,
    pub restitution: f64,
    pub friction: f64,
    pub radius: f64,
}

impl Mat {
    pub fn glass() -> Mat {
        Mat {
            density: 2800.0,
            young: 48e9,
            poisson: 0.2,
            restitution: 1.0,
            friction: 0.0,
            radius: 0.01,
        }
    }
    pub fn mortar() -> Mat {
        Mat {
            density: 2650.0,
            young: 5e6,
            poisson: 0.3,
            restitution: 0.3,
            friction: 0.5,
            radius: 0.0025,
        }
    }
}

/// A scene with the given material, time step, effects and extra TOML (planes, walls...).
pub fn scene_text(m: &Mat, dt: f64, effects: &str, extra: &str) -> String {
    format!(
        r#"
name = "test"
effects = [{effects}]
[geometry]
sink_z = -1e9
{extra}
[[materials]]
name = "m"
density = {d}
young = {e}
poisson = {nu}
restitution = {r}
friction = {f}
wall_friction = {f}
[particles]
radius = {rad}
count = 1
[time]
dt = {dt}
settle = 0.0
[watchdog]
check_every = 50
"#,
        d = m.density,
        e = m.young,
        nu = m.poisson,
        r = m.restitution,
        f = m.friction,
        rad = m.radius,
    )
}

/// A far-away floor so that a scene without walls still has geometry.
pub const FAR_PLANE: &str =
    "[[geometry.planes]]\npoint = [0.0, 0.0, -1000.0]\nnormal = [0.0, 0.0, 1.0]\n";

pub fn setup(text: &str) -> Setup {
    let loaded = parse_scene(text, Path::new("test.toml")).unwrap_or_else(|e| panic!("{e}"));
    Setup::new(&loaded).unwrap_or_else(|e| panic!("{e}"))
}

pub fn sphere(id: u64, pos: DVec3, vel: DVec3, m: &Mat) -> Sphere {
    Sphere {
        id,
        pos,
        vel,
        omega: DVec3::ZERO,
        radius: m.radius,
        density: m.density,
        material: 0,
    }
}

pub fn world<M: ContactLaw>(setup: &Setup, law: M, spheres: &[Sphere]) -> World<M> {
    build_world(setup, law, spheres).unwrap_or_else(|e| panic!("{e}"))
}

/// Hertz constant  2 * integral_0^1 dx / sqrt(1 - x^(5/2)): t_c = C * delta_max / v
/// (Johnson 1985, "Contact Mechanics", eq. 11.24), computed by quadrature here.
pub fn hertz_duration_constant() -> f64 {
    // substitute x = 1 - u^2 to remove the end singularity: dx = -2u du
    let n = 200_000;
    let mut s = 0.0;
    for k in 0..n {
        let u = (k as f64 + 0.5) / n as f64;
        let x: f64 = 1.0 - u * u;
        s += 2.0 * u / (1.0 - x.powf(2.5)).sqrt() / n as f64;
    }
    2.0 * s
}

/// Maximum overlap (m), maximum force (N) and duration (s) of an undamped Hertz impact of
/// effective mass m*, effective radius R*, effective modulus E*, approach speed v
/// (Johnson 1985, eqs. 11.22-11.24).
pub fn hertz_impact(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> (f64, f64, f64) {
    let delta = (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4);
    let force = 4.0 / 3.0 * e_star * r_eff.sqrt() * delta.powf(1.5);
    let tc = hertz_duration_constant() * delta / v;
    (delta, force, tc)
}
pub mod curves;
pub mod peers;

/// The regression gate's small funnel (reference_inputs/gate_small.toml).
pub fn gate_small_setup() -> Setup {
    let loaded = load_scene(Path::new("reference_inputs/gate_small.toml")).unwrap();
    Setup::new(&loaded).unwrap()
}

/// A settled packing of the small funnel (1200 spheres, many contacts and wall contacts):
/// 0.25 s from the insertion lattice with the gate closed.
pub fn gate_small_packed(setup: &Setup) -> Vec<Sphere> {
    let mut w = build_world(setup, FRICTIONAL, &insertion_spheres(setup)).unwrap();
    for _ in 0..(0.25 / w.dt) as usize {
        w.step();
    }
    w.spheres()
}

/// Runs the freshdem binary of this build; panics with its stderr if it fails.
pub fn freshdem_ok(args: &[&str]) {
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        r.status.success(),
        "freshdem {args:?} failed:\n{}",
        String::from_utf8_lossy(&r.stderr)
    );
}
