//! LIGGGHTS-PUBLIC 3.8.0 deck writer.
//!
//! One [`PeerScene`] becomes a self-contained directory: `in.freshdem` (commented input
//! script), `walls.stl`, `gate.stl`, `sink.stl`, `data.freshdem` (packing case, exact to
//! full f64 precision) and `deck.json` (manifest for the runner).
//!
//! Physics mapping (verified by running LIGGGHTS 3.8.0 on this machine, see `docs/peer_mapping.md` and
//! `crate::peers::mapping`):
//! - `PeerContact::HertzMindlin` → `pair_style gran model hertz tangential history` and the same
//!   model in `fix wall/gran`. LIGGGHTS maps the restitution e itself: gamma_n =
//!   2 sqrt(5/6) |beta| sqrt(S_n m*), beta = ln e / sqrt(ln² e + pi²), S_n = 2 E* sqrt(R* delta)
//!   (LIGGGHTS `normal_model_hertz.h`; Tsuji et al. 1992). A wall counts as R* = r, m* = m.
//! - `keep_attractive_normal = false` → `limitForce on` on the pair style and on every wall.
//! - friction → `coefficientFriction` 2x2 matrix: type 1 = particles, type 2 = walls.
//! - `PeerContact::Linear` → `model hooke/stiffness` with `kn`, `kt` and
//!   gamma = 2 zeta sqrt(k / m*), zeta = -ln e / sqrt(ln² e + pi²) (LIGGGHTS multiplies gamma by
//!   m* when `absolute_damping off`); m* is evaluated for the mass-mean particle (exact for
//!   monodisperse packings only).
//!
//! Pitfalls of this build, each checked on this machine (LIGGGHTS 3.8.0, Debian):
//! - `run N pre no` right after an `unfix` (or a new fix) silently does no physics (rc 0, the
//!   particle does not move): every `run` here keeps the default `pre yes`.
//! - model keywords (`limitForce on`) must come after the `mesh ...`/`primitive ...` arguments of
//!   `fix wall/gran`, otherwise: "Unknown argument or wrong keyword order: 'mesh'".
//! - the `check/timestep/gran` period must be a multiple of the thermo interval it is printed at,
//!   otherwise "Thermo and fix not computed at compatible times": both use the output interval.
//! - Young's modulus < 5e6 (SI) is an error ("youngsModulus >= 5e6 required for SI units"):
//!   the writer rejects it up front.
//! - `-screen none` segfaults (exit 139) as soon as a mesh is read: the runner uses
//!   `-screen screen.log`.
//! - the gate's `fix wall/gran` must be unfixed before its `fix mesh/surface` ("can not unfix
//!   while fix wall/gran command is active on mesh").
//! - `fix massflow/mesh ... file` writes the exit time with `%4.4g` (4 significant digits, see
//!   LIGGGHTS `fix_massflow_mesh.cpp`): the time step counter is reset at the gate opening
//!   (`reset_timestep 0`, verified to reset `time` and the massflow times), so exit times are
//!   relative to the gate opening with a resolution of 1e-3 relative (e.g. 1 ms at t = 1..10 s).
//!   The (t, count, mass) series comes from `fix print` at full precision.

use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;

use crate::peers::deck_dir::{check_probe_velocities, start_deck_dir, steps_for, write_sink_mesh};
use crate::peers::scene::{sphere_mass, PeerContact, PeerScene, Rolling};
use crate::peers::{g, write_atomic, DeckFiles, DeckStart, Engine, PeerError};

/// Name of the input script inside the deck dir.
pub const SCRIPT: &str = "in.freshdem";

/// Writes a complete LIGGGHTS deck for `scene` into `dir` (created if needed).
pub fn write_liggghts_deck(scene: &PeerScene, dir: &Path) -> Result<DeckFiles, PeerError> {
    write_deck(scene, dir, None)
}

/// A single-contact probe: start velocities for the packing particles (same order), and a
/// trajectory record every `every` steps for `steps` steps. Used by the verification tests
/// (bounce on the gate, on a funnel facet, head-on pair) so that they exercise the very same
/// physics lines as a real deck.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactProbe {
    pub velocities: Vec<DVec3>,
    pub steps: u64,
    pub every: u64,
}

/// Writes a probe deck: the physics of `scene` (materials, contact model, walls + gate as
/// walls, gravity), particles of `scene.packing` with `probe.velocities`, no sink, and a
/// trajectory file `traj.txt` (`t x1 y1 z1 vx1 vy1 vz1 x2 ...` per record).
pub fn write_liggghts_probe_deck(
    scene: &PeerScene,
    probe: &ContactProbe,
    dir: &Path,
) -> Result<DeckFiles, PeerError> {
    write_deck(scene, dir, Some(probe))
}

/// The prime seeds LIGGGHTS asks for ("prime number greater than 10000"), derived
/// deterministically from the scene seed: the `k`-th prime at or above 10007 + (seed mod 1e7) + k·1000.
pub fn liggghts_seed(seed: u64, k: u64) -> u64 {
    let mut n = 10_007 + (seed % 10_000_000) + k * 1000;
    loop {
        if is_prime(n) {
            return n;
        }
        n += 1;
    }
}

fn is_prime(n: u64) -> bool {
    if n < 2 {
        return false;
    }
    let mut d = 2;
    while d * d <= n {
        if n.is_multiple_of(d) {
            return false;
        }
        d += 1;
    }
    true
}

/// Damping ratio zeta = -ln e / sqrt(ln² e + pi²) of a linear spring-dashpot with
/// restitution e (e.g. Schäfer, Dippel & Wolf 1996, eq. 2.14). Returns 0 for e = 1.
pub fn damping_ratio(e: f64) -> f64 {
    let l = e.ln();
    -l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

fn write_deck(
    scene: &PeerScene,
    dir: &Path,
    probe: Option<&ContactProbe>,
) -> Result<DeckFiles, PeerError> {
    scene.validate()?;
    // bonds issue: no bond styles in this build (`liggghts -h` lists none; the granular bond
    // package is not part of LIGGGHTS-PUBLIC 3.8); clumps go to `fix multisphere`
    if scene.bonds.is_some() {
        return Err(PeerError::Unsupported {
            engine: Engine::Liggghts,
            feature:
                "parallel bonds (LIGGGHTS-PUBLIC 3.8.0 has no bond style: `liggghts -h` lists none)"
                    .into(),
        });
    }
    if scene.clumps.is_some() {
        return crate::peers::liggghts_bodies::write_deck(scene, dir, None);
    }
    let m = &scene.material;
    if m.young < 5e6 {
        return Err(PeerError::InvalidScene {
            field: "material.young".into(),
            message: format!(
                "LIGGGHTS requires youngsModulus >= 5e6 in SI units (got {}); it stops with an error otherwise",
                m.young
            ),
        });
    }
    if let Some(p) = probe {
        check_probe_velocities(scene, p.velocities.len())?;
    }
    let mut files = start_deck_dir(scene, dir, SCRIPT, &[])?;
    if probe.is_none() {
        write_sink_mesh(scene, dir, &mut files)?;
    }

    let nout = steps_for(scene.output_interval, scene.dt).max(1);
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "# freshdem peer deck for LIGGGHTS-PUBLIC 3.8.0 -- scene \"{}\"",
        scene.name
    );
    let _ = writeln!(
        w,
        "# Generated by freshdem_peers (crate::peers::liggghts); SI units."
    );
    let _ = writeln!(
        w,
        "# Run: liggghts -in {SCRIPT} -screen screen.log -log log.lammps"
    );
    let _ = writeln!(
        w,
        "#   (-screen none segfaults in this build as soon as a mesh is read)"
    );
    let _ = writeln!(
        w,
        "# Atom type 1 = particles, type 2 = walls/gate (same E, nu; own friction)."
    );
    w.push('\n');
    w.push_str("units           si\natom_style      granular\natom_modify     map array\n");
    w.push_str("boundary        f f f\nnewton          off\ncommunicate     single vel yes\n");
    if scene.mpi_ranks > 1 {
        // split along x, the long axis of the funnel (width 270 mm against 30 mm thickness)
        let _ = writeln!(w, "processors      {} 1 1\n", scene.mpi_ranks);
    } else {
        w.push_str("processors      1 1 1\n\n");
    }

    let mut id_map = None;
    let expected;
    if let Some(pk) = &scene.packing {
        // Exact packing: diameter = 2 r is exact in binary, density given per atom.
        let mut d = String::new();
        let _ = writeln!(
            d,
            "LIGGGHTS data file written by freshdem_peers, scene {}\n",
            scene.name
        );
        let _ = writeln!(d, "{} atoms\n2 atom types\n", pk.len());
        let _ = writeln!(
            d,
            "{} {} xlo xhi",
            g(scene.domain_lo.x),
            g(scene.domain_hi.x)
        );
        let _ = writeln!(
            d,
            "{} {} ylo yhi",
            g(scene.domain_lo.y),
            g(scene.domain_hi.y)
        );
        let _ = writeln!(
            d,
            "{} {} zlo zhi\n",
            g(scene.domain_lo.z),
            g(scene.domain_hi.z)
        );
        d.push_str("Atoms\n\n");
        for (k, p) in pk.iter().enumerate() {
            // atom-ID atom-type diameter density x y z
            let _ = writeln!(
                d,
                "{} 1 {} {} {} {} {}",
                k + 1,
                g(2.0 * p.radius),
                g(m.density),
                g(p.pos.x),
                g(p.pos.y),
                g(p.pos.z)
            );
        }
        write_atomic(&dir.join("data.freshdem"), d.as_bytes())?;
        files.push("data.freshdem".to_string());
        id_map = Some(pk.iter().map(|p| p.id).collect::<Vec<_>>());
        expected = pk.len();
        let _ = writeln!(
            w,
            "# Packing: {} particles at rest, LIGGGHTS atom k = scene particle k-1 of the packing",
            pk.len()
        );
        let _ = writeln!(
            w,
            "# (the id map is in deck.json); columns: id type diameter density x y z."
        );
        w.push_str("read_data       data.freshdem\n\n");
    } else {
        let fill = scene.fill.as_ref().ok_or_else(|| PeerError::InvalidScene {
            field: "fill".into(),
            message: "neither packing nor fill".into(),
        })?;
        expected = fill.count;
        w.push_str("# Simulation box\n");
        let _ = writeln!(
            w,
            "region          domain block {} {} {} {} {} {} units box",
            g(scene.domain_lo.x),
            g(scene.domain_hi.x),
            g(scene.domain_lo.y),
            g(scene.domain_hi.y),
            g(scene.domain_lo.z),
            g(scene.domain_hi.z)
        );
        w.push_str("create_box      2 domain\n\n");
    }

    let skin = scene.max_radius();
    let _ = writeln!(w, "# Neighbour skin = largest radius");
    let _ = writeln!(
        w,
        "neighbor        {} bin\nneigh_modify    delay 0\n",
        g(skin)
    );

    // ---------------- materials and contact model ----------------
    w.push_str("# Material (type 1 particles, type 2 walls). Rigid walls: same E and nu as the particles.\n");
    let _ = writeln!(
        w,
        "fix             m1 all property/global youngsModulus peratomtype {0} {0}",
        g(m.young)
    );
    let _ = writeln!(
        w,
        "fix             m2 all property/global poissonsRatio peratomtype {0} {0}",
        g(m.poisson)
    );
    let e = g(m.restitution);
    let _ = writeln!(w, "# LIGGGHTS maps e to the damping itself: beta = ln e/sqrt(ln^2 e+pi^2), gamma_n = 2 sqrt(5/6)|beta| sqrt(S_n m*).");
    let _ = writeln!(w, "# freshdem passes the e whose beta makes the clamped Hertz contact rebound with the scene's");
    let _ = writeln!(w, "# restitution exactly (LIGGGHTS' own formula would bounce e = 0.3 at 0.397; see docs/peer_mapping.md).");
    let _ = writeln!(w, "fix             m3 all property/global coefficientRestitution peratomtypepair 2 {e} {e} {e} {e}");
    let (fpp, fpw) = (g(m.friction_pp), g(m.friction_pw));
    let _ = writeln!(w, "fix             m4 all property/global coefficientFriction peratomtypepair 2 {fpp} {fpw} {fpw} {fpw}");
    let rolling = match m.rolling {
        Rolling::None => "",
        Rolling::ConstantTorque { .. } => " rolling_friction cdt",
        Rolling::Epsd2 { .. } => " rolling_friction epsd2",
    };
    if let Rolling::ConstantTorque { mu_r } | Rolling::Epsd2 { mu_r } = m.rolling {
        let r = g(mu_r);
        let _ = writeln!(w, "fix             m5 all property/global coefficientRollingFriction peratomtypepair 2 {r} {r} {r} {r}");
    }
    let (model, model_kw) = match scene.contact {
        PeerContact::HertzMindlin {
            keep_attractive_normal,
        } => {
            let kw = if keep_attractive_normal {
                "# limitForce off (default): attractive normal force allowed at the end of a contact"
            } else {
                "limitForce on"
            };
            (
                format!("model hertz tangential history{rolling}"),
                kw.to_string(),
            )
        }
        PeerContact::Linear { kn, kt } => {
            // gamma (per unit mass, absolute_damping off) = 2 zeta sqrt(k/m*).
            let zeta = damping_ratio(m.restitution);
            let mref = mean_mass(scene);
            let meff_pp = mref / 2.0;
            let meff_pw = mref;
            let gn = |meff: f64| 2.0 * zeta * (kn / meff).sqrt();
            let gt = |meff: f64| 2.0 * zeta * (kt / meff).sqrt();
            let _ = writeln!(w, "# Linear spring-dashpot: kn, kt in N/m; gamma = 2 zeta sqrt(k/m*), zeta = {} (from e),", g(zeta));
            let _ = writeln!(
                w,
                "# m* of the mass-mean particle: particle-particle {}, particle-wall {} kg",
                g(meff_pp),
                g(meff_pw)
            );
            let _ = writeln!(
                w,
                "fix             m6 all property/global kn peratomtypepair 2 {0} {0} {0} {0}",
                g(kn)
            );
            let _ = writeln!(
                w,
                "fix             m7 all property/global kt peratomtypepair 2 {0} {0} {0} {0}",
                g(kt)
            );
            let _ = writeln!(
                w,
                "fix             m8 all property/global gamman peratomtypepair 2 {} {} {} {}",
                g(gn(meff_pp)),
                g(gn(meff_pw)),
                g(gn(meff_pw)),
                g(gn(meff_pw))
            );
            let _ = writeln!(
                w,
                "fix             m9 all property/global gammat peratomtypepair 2 {} {} {} {}",
                g(gt(meff_pp)),
                g(gt(meff_pw)),
                g(gt(meff_pw)),
                g(gt(meff_pw))
            );
            // Same convention as Hertz: no attractive normal force.
            let kw = "limitForce on";
            (
                format!("model hooke/stiffness tangential history{rolling}"),
                kw.to_string(),
            )
        }
    };
    let pair_kw = if model_kw.starts_with('#') {
        String::new()
    } else {
        format!(" {model_kw}")
    };
    if model_kw.starts_with('#') {
        let _ = writeln!(w, "{model_kw}");
    }
    let _ = writeln!(w, "pair_style      gran {model}{pair_kw}");
    w.push_str("pair_coeff      * *\n\n");
    let _ = writeln!(w, "timestep        {}", g(scene.dt));
    w.push_str("fix             integr all nve/sphere\n");
    let gmag = scene.gravity.length();
    if gmag > 0.0 {
        let gd = scene.gravity / gmag;
        let _ = writeln!(
            w,
            "fix             grav all gravity {} vector {} {} {}",
            g(gmag),
            g(gd.x),
            g(gd.y),
            g(gd.z)
        );
    } else {
        w.push_str("# no gravity\n");
    }
    w.push('\n');

    // Walls: model keywords (limitForce) go AFTER the mesh arguments. This build accepts only
    // one `fix wall/gran` of style mesh ("More than one wall of type 'mesh' is not supported"),
    // so the gate is a second mesh of the same wall fix while it is closed.
    let wall = |id: &str, meshes: &[&str]| {
        format!(
            "fix             {id} all wall/gran {model} mesh n_meshes {} meshes {}{pair_kw}\n",
            meshes.len(),
            meshes.join(" ")
        )
    };
    w.push_str("# Funnel side walls (rigid STL mesh, material type 2)\n");
    w.push_str("fix             walls all mesh/surface file walls.stl type 2\n");
    let gate_closed = probe.is_some() || scene.packing.is_none() || scene.keep_gate_closed;
    if gate_closed {
        w.push_str(
            "# Gate closing the outlet (same material); one wall/gran fix holds all meshes\n",
        );
        w.push_str("fix             gate all mesh/surface file gate.stl type 2\n");
        w.push_str(&wall("wallsg", &["walls", "gate"]));
    } else {
        w.push_str(&wall("wallsg", &["walls"]));
    }

    if let Some(p) = probe {
        write_probe_tail(w, scene, p);
    } else {
        if scene.packing.is_none() {
            let fill = scene.fill.as_ref().expect("checked above");
            w.push_str("\n# Fill: insert/pack with the scene seed, then settle\n");
            let _ = writeln!(
                w,
                "region          insreg block {} {} {} {} {} {} units box",
                g(fill.region_lo.x),
                g(fill.region_hi.x),
                g(fill.region_lo.y),
                g(fill.region_hi.y),
                g(fill.region_lo.z),
                g(fill.region_hi.z)
            );
            let mut pdd = String::new();
            for (k, (r, frac)) in fill.radii.iter().enumerate() {
                let _ = writeln!(
                    w,
                    "fix             pts{} all particletemplate/sphere {} atom_type 1 density constant {} radius constant {}",
                    k + 1,
                    liggghts_seed(scene.seed, k as u64 + 2),
                    g(m.density),
                    g(*r)
                );
                let _ = write!(pdd, " pts{} {}", k + 1, g(*frac));
            }
            let _ = writeln!(
                w,
                "# weights are mass fractions (particledistribution/discrete = massbased)"
            );
            let _ = writeln!(
                w,
                "fix             pdd all particledistribution/discrete {} {}{}",
                liggghts_seed(scene.seed, 0),
                fill.radii.len(),
                pdd
            );
            let _ = writeln!(
                w,
                "fix             ins all insert/pack seed {} distributiontemplate pdd maxattempt 1000 insert_every once overlapcheck yes all_in yes vel constant 0 0 0 particles_in_region {} region insreg ntry_mc 100000",
                liggghts_seed(scene.seed, 1),
                fill.count
            );
        }
        let wl = wall("wallsg", &["walls"]);
        write_discharge_tail(w, scene, nout, expected, &wl);
    }

    write_atomic(&dir.join(SCRIPT), s.as_bytes())?;
    DeckFiles::finish(
        Engine::Liggghts,
        scene,
        dir,
        SCRIPT,
        files,
        DeckStart {
            id_map,
            expected_particles: expected,
            settles: scene.packing.is_none() && probe.is_none(),
            mpi_ranks: scene.mpi_ranks.max(1),
        },
    )
}

/// Mean particle mass (number mean), used for the Linear model's damping only.
fn mean_mass(scene: &PeerScene) -> f64 {
    let rho = scene.material.density;
    match (&scene.packing, &scene.fill) {
        (Some(p), _) => p.iter().map(|q| sphere_mass(rho, q.radius)).sum::<f64>() / p.len() as f64,
        (None, Some(f)) => {
            // mass fractions w_i: number fraction ∝ w_i / m_i; mean mass = 1 / sum(w_i / m_i)
            let s: f64 = f.radii.iter().map(|(r, w)| w / sphere_mass(rho, *r)).sum();
            1.0 / s
        }
        _ => 0.0,
    }
}

fn write_probe_tail(w: &mut String, scene: &PeerScene, p: &ContactProbe) {
    w.push_str("\n# Probe start velocities\n");
    for (k, v) in p.velocities.iter().enumerate() {
        let _ = writeln!(w, "group           p{0} id {0}", k + 1);
        let _ = writeln!(
            w,
            "velocity        p{} set {} {} {} units box",
            k + 1,
            g(v.x),
            g(v.y),
            g(v.z)
        );
    }
    w.push_str("variable        t equal time\n");
    let mut line = String::from("${t}");
    for k in 1..=p.velocities.len() {
        for q in ["x", "y", "z", "vx", "vy", "vz"] {
            let _ = writeln!(w, "variable        {q}{k} equal {q}[{k}]");
            let _ = write!(line, " ${{{q}{k}}}");
        }
    }
    let _ = writeln!(
        w,
        "fix             rec all print {} \"{line}\" file traj.txt screen no",
        p.every.max(1)
    );
    let _ = writeln!(w, "thermo          {}", (p.steps / 10).max(1));
    w.push_str("thermo_style    custom step time atoms ke\nthermo_modify   norm no\n");
    let _ = writeln!(w, "print           \"FRESHDEM_PHASE discharge\"");
    let _ = writeln!(w, "run             {}", p.steps);
    w.push_str("print           \"FRESHDEM_DONE\"\n");
    let _ = scene;
}

fn write_discharge_tail(
    w: &mut String,
    scene: &PeerScene,
    nout: u64,
    expected: usize,
    wall_line: &str,
) {
    let settle_steps = steps_for(scene.settle_time, scene.dt);
    w.push_str(
        "\n# Time-step check every output interval (its period must fit the thermo interval)\n",
    );
    let _ = writeln!(
        w,
        "fix             ts all check/timestep/gran {nout} 0.2 0.2"
    );
    w.push_str("variable        na equal atoms\n");
    let _ = writeln!(w, "thermo          {nout}");
    w.push_str("thermo_style    custom step time atoms ke f_ts[1] f_ts[2]\n");
    w.push_str("thermo_modify   norm no lost error\n\n");
    if scene.packing.is_none() {
        let _ = writeln!(w, "print           \"FRESHDEM_PHASE settle\"");
        let _ = writeln!(w, "run             {}", settle_steps.max(1));
        let _ = writeln!(w, "print           \"FRESHDEM_INSERTED ${{na}}\"");
        let _ = writeln!(
            w,
            "if              \"${{na}} < {expected}\" then \"print 'FRESHDEM_ERROR insert/pack inserted ${{na}} of {expected} particles (region too small or too dense)'\" \"jump SELF freshdem_end\""
        );
        w.push_str("\n# Gate opening: unfix the wall fix first, then the gate mesh, then re-create the wall\n");
        w.push_str("# fix on the side walls only (this resets the particle-wall tangential history once).\n");
        w.push_str("unfix           wallsg\nunfix           gate\n");
        w.push_str(wall_line);
    } else if scene.keep_gate_closed {
        w.push_str(
            "# Benchmark: packing given and the gate stays closed (a settle from this packing)\n",
        );
    } else {
        w.push_str("# Packing given: discharge starts at rest with the outlet open (no gate, no settling)\n");
    }
    w.push_str("\n# Times from here on are relative to the gate opening\nreset_timestep  0\n");
    w.push_str("# State at the gate opening (full precision): id radius mass x y z\n");
    w.push_str("dump            gst all custom 1 gate_state.dump id radius mass x y z\n");
    w.push_str("dump_modify     gst format \"%d %.17g %.17g %.17g %.17g %.17g\"\n");
    w.push_str("run             0\nundump          gst\n\n");
    w.push_str("# Sink plane: particles crossing it downwards are counted once and deleted\n");
    w.push_str(
        "# (type 1: LIGGGHTS stops with \"Atom types must start from 1\" at a run setup when no\n",
    );
    w.push_str("# particle is left and only type-2 meshes remain; the sink is no wall, its type is inert)\n");
    w.push_str("fix             sink all mesh/surface file sink.stl type 1\n");
    w.push_str("fix             mf all massflow/mesh mesh sink vec_side 0 0 -1 count once file exits.txt writeTime delete_atoms yes\n");
    w.push_str("variable        t equal time\nvariable        nex equal f_mf[2]\nvariable        mex equal f_mf[1]\n");
    let _ = writeln!(w, "fix             dis all print {nout} \"${{t}} ${{nex}} ${{mex}}\" file discharge.txt screen no title \"# t count mass\"");
    w.push_str(
        "# the same series in the common freshdem format (m0: the mass at the gate opening)\n",
    );
    w.push_str("variable        m0now equal mass(all)\nvariable        m0 equal ${m0now}\n");
    w.push_str("variable        frac equal v_mex/v_m0\n");
    let _ = writeln!(w, "fix             disc all print {nout} \"${{t}},${{nex}},${{mex}},${{frac}}\" file discharge.csv screen no title \"time,particles_passed,mass_passed,mass_fraction\"");
    w.push_str("thermo_style    custom step time atoms ke f_mf[2] f_ts[1] f_ts[2]\n");
    w.push_str(
        "# massflow/mesh deletes atoms without telling the lost-atom check: ignore it here; the\n",
    );
    w.push_str(
        "# runner checks remaining + discharged == particles at the gate opening instead.\n",
    );
    w.push_str("thermo_modify   norm no lost ignore\n\n");
    let nchunks = (scene.discharge_time / scene.output_interval)
        .ceil()
        .max(1.0) as u64;
    let _ = writeln!(
        w,
        "# Discharge: at most {} s in chunks of one output interval; stop when empty",
        g(scene.discharge_time)
    );
    w.push_str("print           \"FRESHDEM_PHASE discharge\"\n");
    let _ = writeln!(w, "variable        k loop {nchunks}");
    w.push_str("label           dloop\n");
    let _ = writeln!(w, "run             {nout}");
    w.push_str("if              \"${na} == 0\" then \"jump SELF dend\"\n");
    w.push_str("next            k\njump            SELF dloop\nlabel           dend\n");
    // massflow/mesh deletes a particle that crossed the sink only at the next re-neighbouring:
    // count what is still above the sink plane, not the atoms left in the box
    let _ = writeln!(
        w,
        "region          above block INF INF INF INF {} INF units box",
        g(scene.sink_z)
    );
    w.push_str("variable        nabove equal count(all,above)\n");
    w.push_str("print           \"FRESHDEM_REMAINING ${nabove}\"\n");
    w.push_str("print           \"FRESHDEM_DONE\"\n");
    w.push_str("label           freshdem_end\n");
}
