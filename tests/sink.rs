//! The sink discharges a particle at the end of the first step its centre is below `sink_z`,
//! whether or not the neighbour list is rebuilt at that step (between rebuilds the engine tests
//! only the particles that were within a skin above the sink at the last build).

mod common;
use common::*;
use glam::DVec3;
use std::collections::HashMap;

#[test]
fn each_particle_leaves_at_the_first_step_below_the_sink() {
    let m = Mat::mortar();
    let r = m.radius;
    // a skin of 2 r: the list lasts until a particle has moved r
    let extra = format!("{FAR_PLANE}[neighbour]\nskin = 2.0\n");
    let text = scene_text(&m, 1e-5, "\"gravity\"", &extra).replace("sink_z = -1e9", "sink_z = 0.0");
    let s = setup(&text);
    // spheres 4 r apart (no contacts) from the sink up to 16 r above it, falling at 3-4 m/s:
    // between two rebuilds (at most 51 steps apart once they leave) one falls up to 2 mm, more
    // than half the skin, so a watch list of less than skin/2 above the sink would miss some
    let mut spheres = Vec::new();
    for k in 0..40u64 {
        let x = DVec3::new(4.0 * r * k as f64, 0.0, 0.0);
        let (z, vz) = (1e-3 * k as f64, -3.0 - 0.025 * k as f64);
        spheres.push(sphere(k + 1, x + DVec3::Z * z, DVec3::Z * vz, &m));
    }
    let mut w = world(&s, FRICTIONLESS, &spheres);
    let mut z_before: HashMap<u64, f64> = HashMap::new();
    let mut seen = 0;
    let rebuilds0 = w.nlist.rebuilds;
    for _ in 0..1500 {
        for (id, x) in w.particles.id.iter().zip(&w.particles.pos) {
            z_before.insert(*id, x.z);
        }
        w.step();
        let z_now: HashMap<u64, f64> = w
            .particles
            .id
            .iter()
            .zip(&w.particles.pos)
            .map(|(id, x)| (*id, x.z))
            .collect();
        // the exits of this step: below the sink now (if not yet dropped), not before
        for e in &w.exits[seen..] {
            assert_eq!(
                e.time, w.time,
                "sphere {} left at {} s, not at this step",
                e.id, e.time
            );
            assert!(
                z_before[&e.id] >= 0.0,
                "sphere {} was below the sink a step earlier",
                e.id
            );
            if let Some(&z) = z_now.get(&e.id) {
                assert!(z < 0.0, "sphere {} left above the sink (z = {z})", e.id);
            }
        }
        seen = w.exits.len();
        // every sphere below the sink has left
        for (id, z) in &z_now {
            if *z < 0.0 {
                assert!(
                    w.exits.iter().any(|e| e.id == *id),
                    "sphere {id} is below the sink (z = {z}) at step {} and has not left",
                    w.steps
                );
            }
        }
    }
    assert_eq!(w.exits.len(), 40, "every sphere crosses the sink in 15 ms");
    // both ways were taken: most steps had no rebuild, some had one
    let rebuilds = w.nlist.rebuilds - rebuilds0;
    assert!(
        (5..150).contains(&rebuilds),
        "{rebuilds} rebuilds in 1500 steps"
    );
}
