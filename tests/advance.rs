//! `World::advance` fuses a step's second half kick with the next step's first (the same force,
//! added one after the other in one pass over the arrays): it must give the bits of as many
//! single steps, with exits, with two threads, with clumps (whose bodies are kicked between
//! the two), and stop at the step its test names.

mod common;

use common::{gate_small_packed, gate_small_setup, Frictional, FRICTIONAL};
use freshdem::engine::World;
use freshdem::run::bodies::insertion_bodies;
use freshdem::run::native::build_world_with;
use freshdem::scene::{load_scene, Setup};
use std::path::Path;

fn assert_same_bits(a: &World<Frictional>, b: &World<Frictional>, what: &str) {
    assert_eq!(a.steps, b.steps, "{what}: steps");
    assert_eq!(a.time.to_bits(), b.time.to_bits(), "{what}: time");
    assert_eq!(a.particles.id, b.particles.id, "{what}: order");
    assert_eq!(a.particles.pos, b.particles.pos, "{what}: positions");
    assert_eq!(a.particles.vel, b.particles.vel, "{what}: velocities");
    assert_eq!(a.particles.omega, b.particles.omega, "{what}: spins");
    assert_eq!(a.particles.force, b.particles.force, "{what}: forces");
    assert_eq!(a.exits, b.exits, "{what}: exits");
}

/// Stretches of uneven lengths, one of them a single step.
const STRETCHES: [u64; 6] = [1, 7, 250, 93, 1, 3648];

fn gate_small_pair(threads: usize) -> (World<Frictional>, World<Frictional>) {
    let setup = gate_small_setup();
    let spheres = gate_small_packed(&setup);
    let make = || {
        let mut w = build_world_with(&setup, FRICTIONAL, &spheres, &[]).unwrap();
        w.set_threads(threads).unwrap();
        w.open_gate();
        w
    };
    (make(), make())
}

fn stretches_give_the_single_steps_bits(threads: usize) {
    let (mut single, mut stretched) = gate_small_pair(threads);
    for n in STRETCHES {
        for _ in 0..n {
            single.step();
        }
        assert_eq!(stretched.advance(n, |_| false), n);
        assert_same_bits(
            &single,
            &stretched,
            &format!("{threads} thread(s), after {n}"),
        );
    }
    assert!(
        single.exits.len() > 50,
        "the discharge is under way: {} exits",
        single.exits.len()
    );
    for n in STRETCHES {
        for _ in 0..n {
            single.step_without_optional_effects();
        }
        assert_eq!(stretched.advance_without_optional_effects(n, |_| false), n);
    }
    assert_same_bits(&single, &stretched, "without the optional stages");
}

#[test]
fn stretches_give_the_single_steps_bits_on_one_thread() {
    stretches_give_the_single_steps_bits(1);
}

#[test]
fn stretches_give_the_single_steps_bits_on_two_threads() {
    stretches_give_the_single_steps_bits(2);
}

#[test]
fn the_stop_test_ends_the_stretch_at_its_step() {
    let (mut single, mut stretched) = gate_small_pair(1);
    let mut tested = 0;
    let taken = stretched.advance(100_000, |v| {
        tested += 1;
        assert_eq!(v.steps(), tested, "the test sees every step");
        v.exits().len() >= 20
    });
    assert_eq!(taken, tested);
    while single.exits.len() < 20 {
        single.step();
    }
    assert_same_bits(&single, &stretched, "at the 20th exit");
    // a test never true sees every step of the stretch, the last one too
    let mut seen = 0;
    assert_eq!(
        stretched.advance(37, |_| {
            seen += 1;
            false
        }),
        37
    );
    assert_eq!(seen, 37);
    for _ in 0..37 {
        single.step();
    }
    assert_same_bits(&single, &stretched, "after a stretch of 37");
    // a test true at once: one step, with its second half kick
    assert_eq!(stretched.advance(100, |_| true), 1);
    single.step();
    assert_same_bits(&single, &stretched, "a stretch stopped at its first step");
}

#[test]
fn stretches_with_clumps_give_the_single_steps_bits() {
    let loaded = load_scene(Path::new("reference_inputs/vfunnel_clumps.toml")).unwrap();
    let setup = Setup::new(&loaded).unwrap();
    let (spheres, groups) = insertion_bodies(&setup);
    assert!(!groups.is_empty());
    let make = || build_world_with(&setup, FRICTIONAL, &spheres, &groups).unwrap();
    let (mut single, mut stretched) = (make(), make());
    assert!(single.clumps.is_some());
    for n in STRETCHES {
        for _ in 0..n {
            single.step();
        }
        stretched.advance(n, |_| false);
        assert_same_bits(&single, &stretched, &format!("clumps, after {n}"));
    }
    let (a, b) = (single.clumps.unwrap(), stretched.clumps.unwrap());
    for (x, y) in a.clumps.iter().zip(&b.clumps) {
        assert_eq!(x.body.omega(), y.body.omega());
    }
}

/// `remaining()` is a count kept at the sink: after every step it must be the spheres the
/// world started with less those that left, single spheres and clump members alike.
fn remaining_follows_the_exits(
    mut world: World<Frictional>,
    steps: u64,
    what: &str,
) -> World<Frictional> {
    let start = world.remaining();
    assert_eq!(
        start,
        world.particles.len(),
        "{what}: all alive at the start"
    );
    let mut checked = 0;
    world.advance(steps, |v| {
        checked += 1;
        assert_eq!(
            v.remaining(),
            start - v.exits().len(),
            "{what}: step {}",
            v.steps()
        );
        false
    });
    assert_eq!(checked, steps);
    assert!(
        world.exits.len() > 20,
        "{what}: the discharge is under way: {} exits",
        world.exits.len()
    );
    assert_eq!(
        world.remaining(),
        start - world.exits.len(),
        "{what}: at the end"
    );
    world
}

#[test]
fn remaining_follows_the_exits_of_spheres_and_clumps() {
    let (spheres_world, _) = gate_small_pair(1);
    let _ = remaining_follows_the_exits(spheres_world, 4000, "spheres");
    let loaded = load_scene(Path::new("reference_inputs/vfunnel_clumps.toml")).unwrap();
    let setup = Setup::new(&loaded).unwrap();
    let (spheres, groups) = insertion_bodies(&setup);
    let mut clumps_world = build_world_with(&setup, FRICTIONAL, &spheres, &groups).unwrap();
    clumps_world.open_gate();
    let clumps_at_start = clumps_world.clumps.as_ref().unwrap().clumps.len();
    let after = remaining_follows_the_exits(clumps_world, 20_000, "clumps");
    let clumps_left = after.clumps.as_ref().unwrap().clumps.iter();
    let clumps_left = clumps_left.filter(|c| c.alive).count();
    assert!(
        clumps_left < clumps_at_start,
        "some clumps left through the sink: {clumps_left} of {clumps_at_start} still in"
    );
}
