//! Test support: a vector wall law ([`super::avx512_walls`], [`super::avx2_walls`]) against the
//! scalar wall contact of [`super::force_pass::run_pass`], bit for bit, on queues of every
//! length from empty to three vectors and one more (the padded or masked tail), with contacts
//! that stick and that slide, approaching and separating, equal and unequal spheres, and either
//! clamp of the normal force. The test runs it for each kernel the CPU has.

#![cfg(all(test, target_arch = "x86_64"))]

use super::force_pass::{PassInput, WallQueue};
use crate::laws::tangential::TotalHistory;
use crate::laws::{
    beta_from_restitution, ContactKinematics, ContactLaw, ContactModel, HertzMindlin, History,
    NoRolling, PairProps,
};
use glam::DVec3;
use rand::{Rng, SeedableRng};

/// `hertz_history_walls` of a vector wall module, with one clamp.
pub type WallLaw = unsafe fn(&PairProps, &PassInput<'_>, &mut WallQueue);

const SPHERES: usize = 7;

/// Checks `keep` (the attractive force kept) and `clamp` (clamped to zero), kernels of `lanes`
/// contacts per vector.
///
/// # Safety
/// The CPU must run the kernels' instructions.
pub unsafe fn check(lanes: usize, keep: WallLaw, clamp: WallLaw) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let (e_star, g_star, mu) = (5.0e7, 2.0e7, 0.5);
    let wall = PairProps::new(
        e_star,
        g_star,
        beta_from_restitution(0.4),
        mu,
        0.0,
        0.0,
        0.0,
    );
    let (mut stick, mut slide, mut pulled) = (0, 0, 0);
    for uniform in [true, false] {
        for n in 0..=3 * lanes + 1 {
            let (vel, omega) = (spread(&mut rng, 1.0), spread(&mut rng, 300.0));
            let (radius, mass): (Vec<f64>, Vec<f64>) = (0..SPHERES)
                .map(|_| match uniform {
                    true => (2.5e-3, 1.5e-4),
                    false => (rng.gen_range(1e-3..4e-3), rng.gen_range(1e-5..3e-4)),
                })
                .unzip();
            let pos = vec![DVec3::ZERO; SPHERES];
            let material = vec![0u16; SPHERES];
            let inp = PassInput {
                pos: &pos,
                vel: &vel,
                omega: &omega,
                radius: &radius,
                mass: &mass,
                material: &material,
                gravity: DVec3::ZERO,
                dt: 4e-5,
                vector: lanes == 8,
                avx2: lanes == 4,
                uniform: uniform.then_some((radius[0], mass[0])),
            };
            let mut q = WallQueue::default();
            // in particle order, as a pass queues them; a sphere may have several
            let mut spheres: Vec<usize> = (0..n).map(|_| rng.gen_range(0..SPHERES)).collect();
            spheres.sort_unstable();
            for &i in &spheres {
                let normal = unit(&mut rng);
                let delta = rng.gen_range(1e-4..2e-2) * radius[i];
                // |xi| up to twice the Coulomb limit mu k_n delta / S_t = mu E* delta / (6 G*)
                let limit = mu * e_star * delta / (6.0 * g_star);
                let xi = unit(&mut rng) * rng.gen_range(0.0..2.0 * limit);
                q.push(i, normal, delta, xi.to_array());
            }
            let before = (q.particle.clone(), q.delta.clone(), q.normal.clone());
            for keep_attractive in [true, false] {
                let mut qv = WallQueue {
                    particle: q.particle.clone(),
                    normal: q.normal.clone(),
                    delta: q.delta.clone(),
                    hist: q.hist.clone(),
                    ..Default::default()
                };
                let law = if keep_attractive { keep } else { clamp };
                law(&wall, &inp, &mut qv);
                assert_eq!(
                    (&qv.particle, &qv.delta, &qv.normal),
                    (&before.0, &before.1, &before.2),
                    "the queue's contacts are given back as they came, padding removed"
                );
                for c in 0..n {
                    let i = q.particle[c] as usize;
                    let at = |v: &[Vec<f64>; 3]| DVec3::new(v[0][c], v[1][c], v[2][c]);
                    let (normal, delta) = (at(&q.normal), q.delta[c]);
                    let mut hist = History {
                        tangential: at(&q.hist),
                        rolling: (),
                    };
                    let kin = ContactKinematics {
                        n: normal,
                        delta,
                        r_eff: radius[i],
                        m_eff: mass[i],
                        v_rel: vel[i],
                        c_i: radius[i] - 0.5 * delta,
                        c_j: 0.0,
                        omega_i: omega[i],
                        omega_j: DVec3::ZERO,
                    };
                    let r = if keep_attractive {
                        scalar_law::<true>().contact(&wall, &kin, &mut hist, inp.dt)
                    } else {
                        scalar_law::<false>().contact(&wall, &kin, &mut hist, inp.dt)
                    };
                    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
                    let what =
                        format!("contact {c} of {n}, uniform {uniform}, keep {keep_attractive}");
                    assert_eq!(bits(at(&qv.force)), bits(r.force_i), "force, {what}");
                    assert_eq!(bits(at(&qv.torque)), bits(r.torque_i), "torque, {what}");
                    assert_eq!(bits(at(&qv.hist)), bits(hist.tangential), "history, {what}");
                    // which branches the contacts took: sliding when the tangential force
                    // sits on the Coulomb cone, pulled when the normal force is attractive
                    let f_n = r.force_i.dot(normal);
                    let f_t = (r.force_i - f_n * normal).length();
                    let on_cone = (f_t - mu * f_n.abs()).abs() <= 1e-9 * f_t.max(1e-300);
                    if on_cone && f_t > 0.0 {
                        slide += 1;
                    } else {
                        stick += 1;
                    }
                    pulled += (f_n < 0.0) as usize;
                }
            }
        }
    }
    assert!(
        stick > 20 && slide > 20 && pulled > 5,
        "the contacts cover sticking ({stick}), sliding ({slide}) and attraction ({pulled})"
    );
}

fn scalar_law<const KEEP_ATTRACTIVE: bool>(
) -> impl ContactLaw<N = HertzMindlin<KEEP_ATTRACTIVE>, T = TotalHistory, R = NoRolling> {
    ContactModel {
        normal: HertzMindlin::<KEEP_ATTRACTIVE>,
        tangential: TotalHistory,
        rolling: NoRolling,
    }
}

/// A vector with components uniform in (-scale, scale).
fn cube(rng: &mut impl Rng, scale: f64) -> DVec3 {
    DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0 * scale - scale
}

/// `SPHERES` vectors of [`cube`].
fn spread(rng: &mut impl Rng, scale: f64) -> Vec<DVec3> {
    (0..SPHERES).map(|_| cube(rng, scale)).collect()
}

/// A unit vector (of a direction away from the cube's centre).
fn unit(rng: &mut impl Rng) -> DVec3 {
    loop {
        let v = cube(rng, 1.0);
        if v.length_squared() > 1e-4 {
            return v.normalize();
        }
    }
}

#[test]
fn the_vector_wall_laws_give_the_scalar_bits() {
    use super::{avx2_walls, avx512_walls};
    use std::arch::is_x86_feature_detected as has;
    let mut kernels = 0;
    if has!("avx2") {
        // SAFETY: the CPU has the instructions (checked)
        unsafe {
            check(
                4,
                avx2_walls::hertz_history_walls::<true>,
                avx2_walls::hertz_history_walls::<false>,
            )
        };
        kernels += 1;
    }
    if has!("avx512f") && has!("avx512vl") {
        // SAFETY: as above
        unsafe {
            check(
                8,
                avx512_walls::hertz_history_walls::<true>,
                avx512_walls::hertz_history_walls::<false>,
            )
        };
        kernels += 1;
    }
    if kernels == 0 {
        println!("NOT MEASURED: neither AVX2 nor AVX-512 on this CPU");
    }
}
