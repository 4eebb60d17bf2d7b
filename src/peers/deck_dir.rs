//! What every peer deck directory is started with, whichever writer makes it (LIGGGHTS or
//! YADE, plain or with bonds and clumps): the directory, its file list, the scene's wall and
//! gate meshes copied in, LIGGGHTS' sink mesh, and the checks and small conversions the
//! writers share. Each writer adds its own script and data files.

use std::path::Path;

use crate::peers::scene::PeerScene;
use crate::peers::stl::{horizontal_rectangle, read_ascii_stl, write_ascii_stl};
use crate::peers::{write_atomic, Engine, PeerError};

/// Creates `dir` and copies the scene's wall and gate meshes into it as `walls.stl` and
/// `gate.stl`, each checked to be an ASCII STL first. Returns the deck's file list: `script`,
/// `deck.json`, then `extra` (files the caller writes itself), then the two meshes.
pub(crate) fn start_deck_dir(
    scene: &PeerScene,
    dir: &Path,
    script: &str,
    extra: &[&str],
) -> Result<Vec<String>, PeerError> {
    std::fs::create_dir_all(dir).map_err(|e| PeerError::io(dir, e))?;
    let mut files = vec![script.to_string(), "deck.json".to_string()];
    files.extend(extra.iter().map(|f| f.to_string()));
    for (src, name) in [
        (&scene.walls_stl, "walls.stl"),
        (&scene.gate_stl, "gate.stl"),
    ] {
        read_ascii_stl(src)?;
        let bytes = std::fs::read(src).map_err(|e| PeerError::io(src, e))?;
        write_atomic(&dir.join(name), &bytes)?;
        files.push(name.to_string());
    }
    Ok(files)
}

/// Writes `sink.stl` into `dir` and adds it to `files`: the horizontal plane at the scene's
/// `sink_z` over the domain's x–y extent, a thousandth of it inside on each side (LIGGGHTS
/// wants meshes inside the domain).
pub(crate) fn write_sink_mesh(
    scene: &PeerScene,
    dir: &Path,
    files: &mut Vec<String>,
) -> Result<(), PeerError> {
    let ext = scene.domain_hi - scene.domain_lo;
    let (lo, hi) = (scene.domain_lo + ext * 1e-3, scene.domain_hi - ext * 1e-3);
    write_ascii_stl(
        &dir.join("sink.stl"),
        "sink",
        &horizontal_rectangle((lo.x, lo.y), (hi.x, hi.y), scene.sink_z),
    )?;
    files.push("sink.stl".to_string());
    Ok(())
}

/// Checks that a contact probe gives one start velocity per packing particle
/// (`velocities` of them) and that there is a packing at all.
pub(crate) fn check_probe_velocities(
    scene: &PeerScene,
    velocities: usize,
) -> Result<(), PeerError> {
    let n = scene.packing.as_ref().map(|p| p.len()).unwrap_or(0);
    if velocities != n || n == 0 {
        return Err(PeerError::InvalidScene {
            field: "probe.velocities".into(),
            message: format!(
                "a probe needs a packing and one velocity per particle ({velocities} velocities, {n} particles)"
            ),
        });
    }
    Ok(())
}

/// The error for a scene feature `engine`'s deck cannot represent.
pub(crate) fn unsupported(engine: Engine, feature: &str) -> PeerError {
    PeerError::Unsupported {
        engine,
        feature: feature.to_string(),
    }
}

/// The number of time steps `dt` (s) in the duration `t` (s), rounded, at least 0.
pub(crate) fn steps_for(t: f64, dt: f64) -> u64 {
    (t / dt).round().max(0.0) as u64
}
