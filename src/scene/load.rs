//! Reading a scene file: TOML parse, schema, field checks, scene hash.

use super::error::SceneError;
use super::locate::{line_of_offset, KeyLocator};
use super::schema::*;
use sha2::{Digest, Sha256};
use std::fmt;
use std::path::{Path, PathBuf};

/// All problems found in one scene file.
#[derive(Debug, Clone)]
pub struct SceneErrors(pub Vec<SceneError>);

impl fmt::Display for SceneErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for SceneErrors {}

/// A parsed, field-checked scene with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    pub scene: Scene,
    pub path: PathBuf,
    pub locator: KeyLocator,
}

impl LoadedScene {
    /// Directory that relative paths in the scene are resolved against.
    pub fn base_dir(&self) -> PathBuf {
        self.path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."))
    }

    /// An error at `key`, with its line.
    pub fn error(&self, key: &str, message: impl Into<String>) -> SceneError {
        SceneError::new(&self.path, self.locator.line_of(key), key, message)
    }

    /// Hash of the scene's content (not of its formatting or comments): 16 hex digits of the
    /// SHA-256 of its canonical JSON form.
    pub fn hash(&self) -> String {
        scene_hash(&self.scene)
    }
}

/// Canonical content hash of a scene.
pub fn scene_hash(scene: &Scene) -> String {
    let json = serde_json::to_string(scene).unwrap_or_default();
    let digest = Sha256::digest(json.as_bytes());
    digest.iter().take(8).map(|b| format!("{b:02x}")).collect()
}

/// Reads and checks a scene file.
pub fn load_scene(path: &Path) -> Result<LoadedScene, SceneErrors> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        SceneErrors(vec![SceneError::new(
            path,
            None,
            "",
            format!("cannot read the scene file: {e}"),
        )])
    })?;
    parse_scene(&text, path)
}

/// Parses and checks scene text; `path` is used in messages and to resolve relative paths.
pub fn parse_scene(text: &str, path: &Path) -> Result<LoadedScene, SceneErrors> {
    let locator = KeyLocator::new(text);
    let scene: Scene = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of_offset(text, s.start));
        let key = line
            .and_then(|l| locator.key_at_line(l))
            .unwrap_or("")
            .to_string();
        let message = e.message().trim().replace('\n', " ");
        SceneErrors(vec![SceneError::new(path, line, &key, message)])
    })?;
    let loaded = LoadedScene {
        scene,
        path: path.to_path_buf(),
        locator,
    };
    let errors = check_fields(&loaded);
    if errors.is_empty() {
        Ok(loaded)
    } else {
        Err(SceneErrors(errors))
    }
}

fn finite_positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// Checks of single fields and of fields that must be given together. Checks that need the
/// geometry or the time-step bound are in `setup`.
fn check_fields(s: &LoadedScene) -> Vec<SceneError> {
    let sc = &s.scene;
    let mut err = Vec::new();
    let mut bad = |key: &str, msg: String| err.push(s.error(key, msg));

    if sc.name.trim().is_empty() {
        bad("name", "must not be empty".into());
    }
    let mut seen = Vec::new();
    for e in &sc.effects {
        if seen.contains(e) {
            bad("effects", format!("'{}' is listed twice", e.name()));
        }
        seen.push(*e);
        if !e.implemented() {
            bad(
                "effects",
                format!(
                    "effect '{}' is not available in this version; available: gravity, friction, rolling_resistance, bonds, clumps, flocculation, hydration",
                    e.name()
                ),
            );
        }
    }

    // geometry
    let g = &sc.geometry;
    match (&g.vfunnel, &g.stl) {
        (Some(_), Some(_)) => bad(
            "geometry",
            "give either [geometry.vfunnel] or [geometry.stl], not both".into(),
        ),
        (None, None) if g.planes.is_empty() => bad(
            "geometry",
            "expected [geometry.vfunnel], [geometry.stl] or at least one [[geometry.planes]]"
                .into(),
        ),
        _ => {}
    }
    if let Some(v) = &g.vfunnel {
        for (k, val) in [
            ("top_width", v.top_width),
            ("thickness", v.thickness),
            ("wedge_height", v.wedge_height),
            ("outlet_width", v.outlet_width),
            ("outlet_height", v.outlet_height),
        ] {
            if !finite_positive(val) {
                bad(
                    &format!("geometry.vfunnel.{k}"),
                    format!("expected a length > 0 m, got {val}"),
                );
            }
        }
        if !(v.extension_height.is_finite() && v.extension_height >= 0.0) {
            bad(
                "geometry.vfunnel.extension_height",
                format!("expected a length >= 0 m, got {}", v.extension_height),
            );
        }
        if v.top_width < v.outlet_width {
            bad(
                "geometry.vfunnel.top_width",
                format!(
                    "the top ({} m) must be at least as wide as the outlet ({} m)",
                    v.top_width, v.outlet_width
                ),
            );
        }
    }
    if let Some(st) = &g.stl {
        if st.walls.is_empty() {
            bad(
                "geometry.stl.walls",
                "expected at least one STL file".into(),
            );
        }
        for i in 0..3 {
            if !(st.fill_lo[i].is_finite() && st.fill_hi[i].is_finite())
                || st.fill_hi[i] <= st.fill_lo[i]
            {
                bad(
                    "geometry.stl.fill_hi",
                    "expected fill_hi > fill_lo in every coordinate".into(),
                );
                break;
            }
        }
    }
    if let Some(z) = g.sink_z {
        if !z.is_finite() {
            bad(
                "geometry.sink_z",
                format!("expected a finite height, got {z}"),
            );
        }
    }
    if g.gravity.iter().any(|c| !c.is_finite()) {
        bad("geometry.gravity", "expected three finite numbers".into());
    }
    for (i, p) in g.planes.iter().enumerate() {
        let n = glam::DVec3::from(p.normal);
        if !(n.is_finite() && n.length() > 0.0) {
            bad(
                &format!("geometry.planes[{i}].normal"),
                "expected a non-zero finite vector".into(),
            );
        }
        if !glam::DVec3::from(p.point).is_finite() {
            bad(
                &format!("geometry.planes[{i}].point"),
                "expected three finite numbers".into(),
            );
        }
    }

    // materials
    if sc.materials.is_empty() {
        bad(
            "materials",
            "expected at least one [[materials]] entry".into(),
        );
    }
    for (i, m) in sc.materials.iter().enumerate() {
        let k = |f: &str| format!("materials[{i}].{f}");
        if m.name.trim().is_empty() {
            bad(&k("name"), "must not be empty".into());
        }
        if sc.materials[..i].iter().any(|o| o.name == m.name) {
            bad(
                &k("name"),
                format!("material '{}' is defined twice", m.name),
            );
        }
        if !finite_positive(m.density) {
            bad(
                &k("density"),
                format!("expected a density > 0 kg/m3, got {}", m.density),
            );
        }
        if !finite_positive(m.young) {
            bad(
                &k("young"),
                format!("expected a Young's modulus > 0 Pa, got {}", m.young),
            );
        }
        if !(m.poisson.is_finite() && m.poisson > -1.0 && m.poisson < 0.5) {
            bad(
                &k("poisson"),
                format!("expected a Poisson ratio in (-1, 0.5), got {}", m.poisson),
            );
        }
        if !(m.restitution.is_finite() && m.restitution > 0.0 && m.restitution <= 1.0) {
            bad(
                &k("restitution"),
                format!("expected a restitution in (0, 1], got {}", m.restitution),
            );
        }
        for (f, v) in [
            ("friction", m.friction),
            ("wall_friction", m.wall_friction),
            ("rolling_friction", m.rolling_friction),
            (
                "wall_rolling_friction",
                m.wall_rolling_friction.unwrap_or(0.0),
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                bad(&k(f), format!("expected a coefficient >= 0, got {v}"));
            }
        }
    }
    if let Some(e) = sc.walls.young {
        if !finite_positive(e) {
            bad(
                "walls.young",
                format!("expected a Young's modulus > 0 Pa, got {e}"),
            );
        }
    }
    if let Some(nu) = sc.walls.poisson {
        if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
            bad(
                "walls.poisson",
                format!("expected a Poisson ratio in (-1, 0.5), got {nu}"),
            );
        }
    }

    // particles
    let p = &sc.particles;
    if let Some(name) = &p.material {
        if !sc.materials.iter().any(|m| &m.name == name) {
            bad(
                "particles.material",
                format!("no material named '{name}' in [[materials]]"),
            );
        }
    }
    match (p.radius, &p.size_distribution) {
        (Some(_), Some(_)) => bad(
            "particles.radius",
            "give either radius or size_distribution, not both".into(),
        ),
        (None, None) => bad(
            "particles",
            "expected radius (monodisperse) or size_distribution".into(),
        ),
        (Some(r), None) if !finite_positive(r) => bad(
            "particles.radius",
            format!("expected a radius > 0 m, got {r}"),
        ),
        (None, Some(classes)) => {
            if classes.is_empty() {
                bad(
                    "particles.size_distribution",
                    "expected at least one {radius, mass_fraction}".into(),
                );
            }
            let mut sum = 0.0;
            for (i, c) in classes.iter().enumerate() {
                if !finite_positive(c.radius) {
                    bad(
                        &format!("particles.size_distribution[{i}].radius"),
                        format!("expected a radius > 0 m, got {}", c.radius),
                    );
                }
                if !finite_positive(c.mass_fraction) {
                    bad(
                        &format!("particles.size_distribution[{i}].mass_fraction"),
                        format!("expected a mass fraction > 0, got {}", c.mass_fraction),
                    );
                }
                sum += c.mass_fraction;
            }
            if !classes.is_empty() && (sum - 1.0).abs() > 1e-6 {
                bad(
                    "particles.size_distribution",
                    format!("mass fractions must sum to 1, they sum to {sum}"),
                );
            }
        }
        _ => {}
    }
    match (p.count, p.fill_height) {
        (Some(_), Some(_)) => bad(
            "particles.count",
            "give either count or fill_height, not both".into(),
        ),
        (None, None) => bad("particles", "expected count or fill_height".into()),
        (Some(0), None) => bad("particles.count", "expected at least 1 particle".into()),
        (None, Some(h)) if !finite_positive(h) => bad(
            "particles.fill_height",
            format!("expected a height > 0 m, got {h}"),
        ),
        _ => {}
    }
    if !(p.settled_solid_fraction > 0.0 && p.settled_solid_fraction <= 0.74) {
        bad(
            "particles.settled_solid_fraction",
            format!(
                "expected a solid fraction in (0, 0.74], got {}",
                p.settled_solid_fraction
            ),
        );
    }
    if !(p.insertion_spacing.is_finite() && p.insertion_spacing >= 1.0) {
        bad(
            "particles.insertion_spacing",
            format!(
                "expected a multiple of the diameter >= 1 (no initial overlaps), got {}",
                p.insertion_spacing
            ),
        );
    }

    // contact
    match (&sc.contact.model, &sc.contact.linear) {
        (NormalKind::Linear, None) => bad(
            "contact.linear",
            "the linear law needs [contact.linear] with kn (N/m)".into(),
        ),
        (_, Some(l)) => {
            if !finite_positive(l.kn) {
                bad(
                    "contact.linear.kn",
                    format!("expected a stiffness > 0 N/m, got {}", l.kn),
                );
            }
            if let Some(kt) = l.kt {
                if !(kt.is_finite() && kt >= 0.0) {
                    bad(
                        "contact.linear.kt",
                        format!("expected a stiffness >= 0 N/m, got {kt}"),
                    );
                }
            }
        }
        _ => {}
    }

    // time
    let t = &sc.time;
    match (t.dt, t.dt_fraction) {
        (Some(_), Some(_)) => bad("time.dt", "give either dt or dt_fraction, not both".into()),
        (None, None) => bad(
            "time",
            "expected dt (s) or dt_fraction (of the Rayleigh step)".into(),
        ),
        (Some(dt), None) if !finite_positive(dt) => {
            bad("time.dt", format!("expected a time step > 0 s, got {dt}"))
        }
        (None, Some(f)) if !(f.is_finite() && f > 0.0 && f <= 1.0) => bad(
            "time.dt_fraction",
            format!("expected a fraction of the Rayleigh step in (0, 1], got {f}"),
        ),
        _ => {}
    }
    if !(t.settle.is_finite() && t.settle >= 0.0) {
        bad(
            "time.settle",
            format!("expected a duration >= 0 s, got {}", t.settle),
        );
    }
    if !finite_positive(t.discharge) {
        bad(
            "time.discharge",
            format!("expected a duration > 0 s, got {}", t.discharge),
        );
    }
    if !finite_positive(t.stall_time) {
        bad(
            "time.stall_time",
            format!("expected a duration > 0 s, got {}", t.stall_time),
        );
    }
    if let Some(v) = t.impact_speed {
        if !finite_positive(v) {
            bad(
                "time.impact_speed",
                format!("expected a speed > 0 m/s, got {v}"),
            );
        }
    }
    if !finite_positive(sc.output.interval) {
        bad(
            "output.interval",
            format!("expected an interval > 0 s, got {}", sc.output.interval),
        );
    }
    if !(sc.neighbour.skin.is_finite() && sc.neighbour.skin > 0.0 && sc.neighbour.skin <= 2.0) {
        bad(
            "neighbour.skin",
            format!(
                "expected a skin in (0, 2] times the largest radius, got {}",
                sc.neighbour.skin
            ),
        );
    }
    if !(1..=2).contains(&sc.parallel.threads) {
        bad(
            "parallel.threads",
            format!(
                "expected 1 or 2 threads (the engine's team is the calling thread plus at most one worker), got {}",
                sc.parallel.threads
            ),
        );
    }
    if let Err(e) = sc.parallel.kernel.parse::<crate::engine::KernelChoice>() {
        bad("parallel.kernel", e);
    }
    let w = &sc.watchdog;
    if !(w.max_overlap_fraction > 0.0 && w.max_overlap_fraction <= 1.0) {
        bad(
            "watchdog.max_overlap_fraction",
            format!(
                "expected a fraction in (0, 1], got {}",
                w.max_overlap_fraction
            ),
        );
    }
    if !finite_positive(w.energy_tolerance) {
        bad(
            "watchdog.energy_tolerance",
            format!("expected a tolerance > 0, got {}", w.energy_tolerance),
        );
    }
    if w.check_every == 0 {
        bad("watchdog.check_every", "expected at least 1 step".into());
    }
    if !(sc.comparison.margin_fraction > 0.0 && sc.comparison.margin_fraction < 1.0) {
        bad(
            "comparison.margin_fraction",
            format!(
                "expected a fraction of t95 in (0, 1), got {}",
                sc.comparison.margin_fraction
            ),
        );
    }
    super::bonds_schema::check(s, &mut err); // bonds issue: [bonds] and [clumps]
    super::aging_schema::check(s, &mut err);
    err
}
