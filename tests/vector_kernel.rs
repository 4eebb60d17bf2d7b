//! The vector kernels against the scalar one (performance issue): the AVX-512 kernel (the pair
//! contacts and, with one material, the wall contact law and the kicks) and the AVX2 kernel
//! (the pair contacts and the list rebuild's distance test). Each performs the scalar code's IEEE operations in the scalar code's
//! order, so they must give identical bits: step by step (positions, velocities, forces,
//! torques, contact histories) and over a whole discharge (identical output files). Identical
//! bits are the strongest form of "agree to round-off and are statistically equivalent"; the
//! regression gate needs no separate check.
//!
//! A kernel the CPU lacks cannot run: its comparisons then say so on stdout and check only
//! that asking for it is a clear error.

mod common;

use common::{gate_small_packed, gate_small_setup, Frictional, FRICTIONAL};
use freshdem::engine::{KernelChoice, PairKernel, Sphere, World};
use freshdem::laws::*;
use freshdem::run::native::{build_world, insertion_spheres};
use freshdem::scene::{load_scene, Setup};
use std::path::Path;
use std::process::Command;

fn with_kernel<M: ContactLaw>(
    setup: &Setup,
    law: M,
    spheres: &[Sphere],
    kernel: PairKernel,
    threads: usize,
) -> World<M> {
    let mut w = build_world(setup, law, spheres).unwrap();
    w.set_threads(threads).unwrap();
    assert_eq!(w.set_kernel(KernelChoice::Fixed(kernel)), Ok(kernel));
    w
}

/// The vector kernels that can run here; for each one that cannot, prints why and checks the
/// error.
fn vector_kernels_here<M: ContactLaw>(setup: &Setup, law: M) -> Vec<PairKernel> {
    let mut here = Vec::new();
    for (kernel, feature) in [(PairKernel::Avx512, "AVX-512"), (PairKernel::Avx2, "AVX2")] {
        if kernel.cpu_supports() {
            here.push(kernel);
            continue;
        }
        let mut w = build_world(setup, law, &insertion_spheres(setup)).unwrap();
        let before = w.kernel();
        let err = w.set_kernel(KernelChoice::Fixed(kernel)).unwrap_err();
        assert!(err.contains(feature), "{err}");
        assert_eq!(
            w.kernel(),
            before,
            "a refused kernel must leave the kernel unchanged"
        );
        println!("NOT MEASURED: this CPU has no {feature}, that kernel was not compared");
    }
    here
}

/// Steps both worlds `closed` steps with the gate closed and `open` steps after it opens,
/// asserting identical state after every step. Returns the touching pairs seen (summed over
/// the steps), to show that the comparison exercised contacts.
fn assert_same_bits<M: ContactLaw>(
    a: &mut World<M>,
    b: &mut World<M>,
    closed: usize,
    open: usize,
) -> usize {
    let (mut touching, mut slots) = (0, 0);
    for k in 0..closed + open {
        if k == closed {
            a.open_gate();
            b.open_gate();
        }
        a.step();
        b.step();
        let (p, q) = (&a.particles, &b.particles);
        assert!(
            p.pos == q.pos && p.vel == q.vel && p.omega == q.omega,
            "state differs after step {k}"
        );
        assert!(
            p.force == q.force && p.torque == q.torque,
            "forces differ after step {k}"
        );
        assert!(
            a.nlist.hist == b.nlist.hist,
            "histories differ after step {k}"
        );
        // the wall contacts too, those of the face slots with them
        let walls = |w: &World<M>| {
            let c = w.walls.contacts();
            c.map(|c| (c.particle, c.key, c.overlap.to_bits(), c.hist))
                .collect::<Vec<_>>()
        };
        assert!(walls(a) == walls(b), "wall contacts differ after step {k}");
        slots += a.walls.face_slots();
        touching += a
            .nlist
            .hist
            .iter()
            .filter(|h| **h != Default::default())
            .count();
    }
    assert!(
        slots > 0,
        "no sphere had a face slot: their wall path was not compared"
    );
    touching
}

#[test]
fn the_vector_kernel_gives_the_scalar_bits_step_by_step() {
    let setup = gate_small_setup();
    let kernels = vector_kernels_here(&setup, FRICTIONAL);
    let spheres = gate_small_packed(&setup);
    // the default law of a zero-age scene is the one the kernels implement: auto picks the
    // fastest this CPU has
    let auto: World<Frictional> = build_world(&setup, FRICTIONAL, &spheres).unwrap();
    assert_eq!(
        auto.kernel(),
        kernels.first().copied().unwrap_or(PairKernel::Scalar)
    );
    for kernel in kernels {
        let mut s = with_kernel(&setup, FRICTIONAL, &spheres, PairKernel::Scalar, 1);
        let mut v = with_kernel(&setup, FRICTIONAL, &spheres, kernel, 1);
        let touching = assert_same_bits(&mut s, &mut v, 300, 3000);
        let exits = v.exits.len();
        println!(
            "MEASURED {}: 3300 steps, {touching} contact-steps with history, {exits} exits: \
             identical bits",
            kernel.name()
        );
        assert!(
            touching > 3300 * 1000,
            "too few contacts exercised: {touching}"
        );
        assert!(
            exits > 0,
            "the discharge did not start: no flowing contacts compared"
        );
    }
}

#[test]
fn the_vector_kernel_gives_the_scalar_bits_on_two_threads_and_with_the_attractive_force_kept() {
    let setup = gate_small_setup();
    let spheres = gate_small_packed(&setup);
    for kernel in vector_kernels_here(&setup, FRICTIONAL) {
        let mut s = with_kernel(&setup, FRICTIONAL, &spheres, PairKernel::Scalar, 2);
        let mut v = with_kernel(&setup, FRICTIONAL, &spheres, kernel, 2);
        assert_same_bits(&mut s, &mut v, 100, 200);
        // LIGGGHTS `limitForce off`: the other instantiation of the kernel
        let keep = ContactModel {
            normal: HertzMindlin::<true>,
            tangential: TotalHistory,
            rolling: NoRolling,
        };
        let mut s = with_kernel(&setup, keep, &spheres, PairKernel::Scalar, 1);
        let mut v = with_kernel(&setup, keep, &spheres, kernel, 1);
        assert_same_bits(&mut s, &mut v, 100, 200);
    }
}

/// Two particle materials: the kernel gathers the pair constants per lane.
#[test]
fn the_vector_kernel_gives_the_scalar_bits_with_two_materials() {
    let setup = gate_small_setup();
    let spheres = gate_small_packed(&setup);
    let two_materials = |w: &mut World<Frictional>| {
        let p = *w.props.pair(0, 0);
        let wall = *w.props.wall(0);
        let other = |mu: f64, beta: f64, e: f64| {
            PairProps::new(e * p.e_star, p.g_star, beta, mu, 0.0, 0.0, 0.0)
        };
        // rows: material 0, material 1, walls
        let m01 = other(0.3, 0.5 * p.beta, 1.5);
        let m11 = other(0.2, 0.25 * p.beta, 2.0);
        let w1 = PairProps { mu: 0.1, ..wall };
        w.props = PropTable::new(2, vec![p, m01, wall, m01, m11, w1, wall, w1, wall]);
        for (i, m) in w.particles.material.iter_mut().enumerate() {
            *m = (i % 3 == 0) as u16;
        }
    };
    for kernel in vector_kernels_here(&setup, FRICTIONAL) {
        let mut s = with_kernel(&setup, FRICTIONAL, &spheres, PairKernel::Scalar, 1);
        let mut v = with_kernel(&setup, FRICTIONAL, &spheres, kernel, 1);
        two_materials(&mut s);
        two_materials(&mut v);
        assert_same_bits(&mut s, &mut v, 100, 200);
    }
}

/// Unequal spheres: the kernel gathers radii and masses per lane (with equal spheres it
/// broadcasts them, as in every other test here).
#[test]
fn the_vector_kernel_gives_the_scalar_bits_with_unequal_spheres() {
    let setup = gate_small_setup();
    let mut spheres = gate_small_packed(&setup);
    for s in spheres.iter_mut().step_by(3) {
        s.radius *= 0.9;
    }
    for kernel in vector_kernels_here(&setup, FRICTIONAL) {
        let mut s = with_kernel(&setup, FRICTIONAL, &spheres, PairKernel::Scalar, 1);
        let mut v = with_kernel(&setup, FRICTIONAL, &spheres, kernel, 1);
        let touching = assert_same_bits(&mut s, &mut v, 100, 400);
        assert!(touching > 500 * 200, "too few contacts: {touching}");
    }
}

/// A fill large enough for the kernels to prefetch the partners' data
/// ([`freshdem::engine::PREFETCH_FROM_SPHERES`]): the small funnel's scene with 20,000 finer
/// spheres, each 12% larger than its insertion site so that every lattice neighbour touches at
/// the start. Same bits on one thread and on two (where a partner past the first range is not
/// prefetched).
#[cfg(target_arch = "x86_64")]
#[test]
fn the_vector_kernel_gives_the_scalar_bits_in_a_fill_large_enough_to_prefetch() {
    let mut scene = load_scene(Path::new("reference_inputs/gate_small.toml")).unwrap();
    let n = 20_000;
    let p = &mut scene.scene.particles;
    p.radius = Some(p.radius.unwrap() * (p.count.unwrap() as f64 / n as f64).cbrt());
    p.count = Some(n);
    scene.scene.time.dt = None;
    scene.scene.time.dt_fraction = Some(0.13);
    let setup = Setup::new(&scene).unwrap();
    let mut spheres = insertion_spheres(&setup);
    assert!(spheres.len() >= freshdem::engine::PREFETCH_FROM_SPHERES);
    for s in &mut spheres {
        s.radius *= 1.12;
    }
    for kernel in vector_kernels_here(&setup, FRICTIONAL) {
        for threads in [1, 2] {
            let mut s = with_kernel(&setup, FRICTIONAL, &spheres, PairKernel::Scalar, threads);
            let mut v = with_kernel(&setup, FRICTIONAL, &spheres, kernel, threads);
            let touching = assert_same_bits(&mut s, &mut v, 150, 0);
            println!(
                "MEASURED {} on {threads} thread(s), {n} spheres: {touching} contact-steps \
                 with history over 150 steps: identical bits",
                kernel.name()
            );
            assert!(touching > 150 * n, "too few contacts: {touching}");
        }
    }
}

fn freshdem(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_freshdem"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_whole_discharge_is_identical_with_either_kernel() {
    let dir = tempfile::tempdir().unwrap();
    let scene = "reference_inputs/vfunnel_small.toml";
    let run = |kernel: &str| {
        let out = dir.path().join(kernel);
        let r = freshdem(&[
            "run",
            scene,
            "--kernel",
            kernel,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        out
    };
    let s = run("scalar");
    let kernels = [PairKernel::Avx512, PairKernel::Avx2];
    for kernel in kernels.into_iter().filter(|k| k.cpu_supports()) {
        let v = run(kernel.name());
        for f in ["packing.csv", "discharge.csv", "exits.csv"] {
            assert_eq!(
                std::fs::read(s.join(f)).unwrap(),
                std::fs::read(v.join(f)).unwrap(),
                "{f} differs between the scalar and the {} kernel",
                kernel.name()
            );
        }
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(v.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["pair_kernel"], kernel.name());
        assert_eq!(summary["outcome"], "empty");
        println!(
            "MEASURED {}: whole discharge, identical output files",
            kernel.name()
        );
    }
    for kernel in kernels.into_iter().filter(|k| !k.cpu_supports()) {
        println!(
            "NOT MEASURED: this CPU cannot run the {} kernel, it was not compared",
            kernel.name()
        );
    }
}

#[test]
fn a_law_the_kernel_does_not_implement_runs_scalar_and_a_bad_kernel_is_an_error() {
    let setup = gate_small_setup();
    // YADE's incremental tangential law: not in the kernel
    let incremental = ContactModel {
        normal: HertzMindlin::<false>,
        tangential: IncrementalHistory,
        rolling: NoRolling,
    };
    let mut w = build_world(&setup, incremental, &insertion_spheres(&setup)).unwrap();
    assert_eq!(
        w.kernel(),
        PairKernel::Scalar,
        "auto must fall back to scalar"
    );
    for kernel in [PairKernel::Avx512, PairKernel::Avx2] {
        let err = w.set_kernel(KernelChoice::Fixed(kernel)).unwrap_err();
        assert!(err.contains(kernel.name()), "{err}");
        assert_eq!(w.kernel(), PairKernel::Scalar);
    }

    let r = freshdem(&[
        "run",
        "reference_inputs/vfunnel_small.toml",
        "--kernel",
        "gpu",
        "--out",
        "not_written",
    ]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("--kernel") && err.contains("auto, scalar, avx2 or avx512"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("reference_inputs/vfunnel_small.toml").unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, format!("{text}\n[parallel]\nkernel = \"fast\"\n")).unwrap();
    let r = freshdem(&["check", bad.to_str().unwrap()]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("parallel.kernel") && err.contains("bad.toml") && err.contains("fast"),
        "{err}"
    );
}
