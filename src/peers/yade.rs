//! YADE 2023.02a deck writer.
//!
//! One [`PeerScene`] becomes a directory with `freshdem.py` (a generated, commented parameter
//! block followed by the fixed body in `yade_template.py`), `walls.stl`, `gate.stl`,
//! `packing.csv` (packing case, common `id,x,y,z,radius,material` format, full precision) and
//! `deck.json`. Run: `yade -n -x -j1 freshdem.py` (see `crate::peers::runner`).
//!
//! Mapping (verified by running YADE 2023.02a here; see `crate::peers::mapping` and docs/peer_mapping.md):
//! - `Ip2_FrictMat_FrictMat_MindlinPhys(betan = betas = sqrt(5/6)|beta|)` +
//!   `Law2_ScGeom_MindlinPhys_Mindlin`, `NewtonIntegrator(damping = 0)`.
//! - STL walls and gate: `ymport.stl` facets with a wall material (E_w, nu_w) from
//!   [`yade_wall_material`] that compensates YADE's facet radius 2r/3 (LIGGGHTS: r).
//! - friction: `frictionAngle = atan(mu)` and a per-pair `frictAngle` MatchMaker.
//! - sink: a `PyRunner` every `CHECK_STEPS` (≤ 1 ms of simulated time) erases spheres below
//!   `sink_z` and logs their exit time, back-interpolated ballistically inside the check period
//!   (exact for free fall below the outlet).
//! - Not representable (→ `PeerError::Unsupported`): rolling friction (YADE's Mindlin moment
//!   law is a linear rolling spring with a plastic limit, neither `cdt` nor `epsd2`), the
//!   `Linear` contact and `keep_attractive_normal = true` (YADE always clamps the normal force).

use std::fmt::Write as _;
use std::path::Path;

use crate::peers::deck_dir::{self, check_probe_velocities, start_deck_dir, steps_for};
use crate::peers::liggghts::ContactProbe;
use crate::peers::mapping::{yade_beta, yade_wall_material};
use crate::peers::scene::{write_packing_csv, PeerContact, PeerScene, Rolling};
use crate::peers::{g, write_atomic, DeckFiles, DeckStart, Engine, PeerError};

/// Name of the script inside the deck dir.
pub const SCRIPT: &str = "freshdem.py";

const TEMPLATE: &str = include_str!("yade_template.py");

/// Writes a complete YADE deck for `scene` into `dir` (created if needed).
pub fn write_yade_deck(scene: &PeerScene, dir: &Path) -> Result<DeckFiles, PeerError> {
    // bonds issue: scenes with bonds or clumps have their own deck
    if scene.bonds.is_some() || scene.clumps.is_some() {
        return crate::peers::yade_bodies::write_deck(scene, dir, None);
    }
    write_deck(scene, dir, None)
}

/// Probe deck (see [`crate::peers::liggghts::ContactProbe`]): the scene physics, walls and gate
/// as walls, packing with start velocities, trajectory to `traj.txt`.
pub fn write_yade_probe_deck(
    scene: &PeerScene,
    probe: &ContactProbe,
    dir: &Path,
) -> Result<DeckFiles, PeerError> {
    write_deck(scene, dir, Some(probe))
}

pub(super) fn unsupported(feature: &str) -> PeerError {
    deck_dir::unsupported(Engine::Yade, feature)
}

/// Number of spheres per radius class from mass fractions (number ∝ w/r³), largest remainder
/// rounding so that the counts add up to `count`; sorted by decreasing radius.
pub fn fill_counts(count: usize, radii: &[(f64, f64)]) -> Vec<(f64, usize)> {
    let mut cls: Vec<(f64, f64)> = radii.iter().map(|&(r, w)| (r, w / (r * r * r))).collect();
    let s: f64 = cls.iter().map(|c| c.1).sum();
    for c in cls.iter_mut() {
        c.1 = c.1 / s * count as f64;
    }
    let mut n: Vec<usize> = cls.iter().map(|c| c.1.floor() as usize).collect();
    let mut left = count - n.iter().sum::<usize>();
    let mut order: Vec<usize> = (0..cls.len()).collect();
    order.sort_by(|&a, &b| (cls[b].1 - cls[b].1.floor()).total_cmp(&(cls[a].1 - cls[a].1.floor())));
    for &k in order.iter().cycle() {
        if left == 0 {
            break;
        }
        n[k] += 1;
        left -= 1;
    }
    let mut out: Vec<(f64, usize)> = cls
        .iter()
        .zip(n)
        .map(|(c, n)| (c.0, n))
        .filter(|c| c.1 > 0)
        .collect();
    out.sort_by(|a, b| b.0.total_cmp(&a.0));
    out
}

/// A Python tuple `(x, y, z)` of `v`, each exact ([`g`]).
pub(super) fn py_vec(v: glam::DVec3) -> String {
    format!("({}, {}, {})", g(v.x), g(v.y), g(v.z))
}

/// The facet material `wall` (E_w in Pa, nu_w) after the comment `facet_comment`, then the
/// Mindlin damping constant `BETA` from `restitution`, as both YADE templates read them.
pub(super) fn write_facets_and_beta(
    w: &mut String,
    facet_comment: &str,
    wall: (f64, f64),
    restitution: f64,
) {
    let _ = writeln!(w, "# {facet_comment}");
    let _ = writeln!(
        w,
        "WALL_YOUNG = {}\nWALL_POISSON = {}",
        g(wall.0),
        g(wall.1)
    );
    let _ = writeln!(
        w,
        "# restitution e = {}: betan = betas = sqrt(5/6)|ln e|/sqrt(ln^2 e + pi^2)",
        g(restitution)
    );
    let _ = writeln!(w, "BETA = {}", g(yade_beta(restitution)));
}

fn write_deck(
    scene: &PeerScene,
    dir: &Path,
    probe: Option<&ContactProbe>,
) -> Result<DeckFiles, PeerError> {
    scene.validate()?;
    let m = &scene.material;
    match scene.contact {
        PeerContact::HertzMindlin {
            keep_attractive_normal: true,
        } => {
            return Err(unsupported(
                "keep_attractive_normal = true (Law2_ScGeom_MindlinPhys_Mindlin always clamps the normal force at zero)",
            ))
        }
        PeerContact::Linear { .. } => {
            return Err(unsupported(
                "the Linear contact in this deck (only Hertz-Mindlin is mapped)",
            ))
        }
        PeerContact::HertzMindlin { .. } => {}
    }
    if m.rolling != Rolling::None {
        return Err(unsupported(
            "rolling friction (Mindlin's includeMoment is a linear rolling spring with a plastic limit, neither cdt nor epsd2)",
        ));
    }
    let (wall_e, wall_nu) =
        yade_wall_material(m.young, m.poisson, 1.5f64.sqrt()).ok_or_else(|| {
            unsupported(&format!(
                "a facet material reproducing the LIGGGHTS wall stiffness for E = {}, nu = {}",
                m.young, m.poisson
            ))
        })?;
    if let Some(p) = probe {
        check_probe_velocities(scene, p.velocities.len())?;
    }
    let mut files = start_deck_dir(scene, dir, SCRIPT, &[])?;
    if let Some(pk) = &scene.packing {
        write_packing_csv(&dir.join("packing.csv"), pk)?;
        files.push("packing.csv".to_string());
    }

    let out_steps = steps_for(scene.output_interval, scene.dt).max(1);
    // sink check period: <= 1 ms of simulated time and a divisor of the output period, so that
    // every record sees all exits up to its time
    let target = steps_for(scene.output_interval.min(1e-3), scene.dt).max(1);
    let mut k = out_steps.div_ceil(target);
    while !out_steps.is_multiple_of(k) {
        k += 1;
    }
    let check_steps = out_steps / k;
    let nchunks = (scene.discharge_time / scene.output_interval)
        .ceil()
        .max(1.0) as u64;
    let settle_steps = if scene.packing.is_none() && probe.is_none() {
        steps_for(scene.settle_time, scene.dt)
    } else {
        0
    };

    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "# freshdem peer deck for YADE 2023.02a -- scene \"{}\"",
        scene.name
    );
    let _ = writeln!(
        w,
        "# Generated by freshdem_peers (crate::peers::yade); SI units."
    );
    let _ = writeln!(w, "# Run: yade -n -x -j1 {SCRIPT}");
    w.push_str("# ---------------- parameters ----------------\n");
    let _ = writeln!(
        w,
        "YOUNG = {}\nPOISSON = {}\nDENSITY = {}",
        g(m.young),
        g(m.poisson),
        g(m.density)
    );
    let _ = writeln!(
        w,
        "FRICTION_PP = {}\nFRICTION_PW = {}",
        g(m.friction_pp),
        g(m.friction_pw)
    );
    write_facets_and_beta(
        w,
        "facet material: YADE uses R = 2r/3 for sphere-facet, LIGGGHTS R = r for sphere-wall;\n# (E_w, nu_w) restore k_no = 4/3 E* sqrt(R) and k_so = 8 G* sqrt(R) of LIGGGHTS' wall contact",
        (wall_e, wall_nu),
        m.restitution,
    );
    let _ = writeln!(w, "GRAVITY = {}", py_vec(scene.gravity));
    let _ = writeln!(
        w,
        "DT = {}\nSINK_Z = {}\nSEED = {}",
        g(scene.dt),
        g(scene.sink_z),
        scene.seed % (1 << 31)
    );
    let use_gate = probe.is_some() || scene.packing.is_none() || scene.keep_gate_closed;
    let _ = writeln!(w, "USE_GATE = {}", if use_gate { "True" } else { "False" });
    if scene.keep_gate_closed {
        w.push_str("KEEP_GATE = True  # benchmark: the gate stays closed\n");
    }
    let expected;
    if let Some(pk) = &scene.packing {
        expected = pk.len();
        w.push_str("PACKING_FILE = 'packing.csv'\nFILL_CLASSES = []\nFILL_LO = FILL_HI = None\n");
    } else {
        let fill = scene.fill.as_ref().ok_or_else(|| PeerError::InvalidScene {
            field: "fill".into(),
            message: "neither packing nor fill".into(),
        })?;
        expected = fill.count;
        let cls: Vec<String> = fill_counts(fill.count, &fill.radii)
            .iter()
            .map(|(r, n)| format!("({}, {n})", g(*r)))
            .collect();
        let _ = writeln!(
            w,
            "PACKING_FILE = None\n# (radius, count) from the mass fractions"
        );
        let _ = writeln!(w, "FILL_CLASSES = [{}]", cls.join(", "));
        let _ = writeln!(
            w,
            "FILL_LO = {}\nFILL_HI = {}",
            py_vec(fill.region_lo),
            py_vec(fill.region_hi)
        );
    }
    match probe {
        Some(p) => {
            let v: Vec<String> = p.velocities.iter().map(|v| py_vec(*v)).collect();
            let _ = writeln!(w, "INITIAL_VELOCITIES = [{}]", v.join(", "));
            let _ = writeln!(
                w,
                "PROBE = {{'steps': {}, 'every': {}}}",
                p.steps,
                p.every.max(1)
            );
        }
        None => w.push_str("INITIAL_VELOCITIES = []\nPROBE = None\n"),
    }
    let _ = writeln!(w, "SETTLE_STEPS = {settle_steps}");
    let _ = writeln!(w, "OUT_STEPS = {out_steps}\nCHECK_STEPS = {check_steps}");
    let _ = writeln!(
        w,
        "DISCHARGE_STEPS = {}  # at most {} s",
        nchunks * out_steps,
        g(scene.discharge_time)
    );
    w.push_str("# ---------------- end of parameters ----------------\n\n");
    w.push_str(TEMPLATE);
    write_atomic(&dir.join(SCRIPT), s.as_bytes())?;

    DeckFiles::finish(
        Engine::Yade,
        scene,
        dir,
        SCRIPT,
        files,
        DeckStart {
            id_map: None,
            expected_particles: expected,
            settles: scene.packing.is_none() && probe.is_none(),
            mpi_ranks: 1,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_counts_add_up() {
        // two classes, equal mass fractions, radii 2 and 1: number ratio 1:8 -> 200 = 22.2 + 177.8
        let c = fill_counts(200, &[(1.0, 0.5), (2.0, 0.5)]);
        assert_eq!(c, vec![(2.0, 22), (1.0, 178)]);
        assert_eq!(fill_counts(7, &[(1.0, 1.0)]), vec![(1.0, 7)]);
    }
}
