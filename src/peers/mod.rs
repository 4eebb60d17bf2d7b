//! Peer layer: writes input decks for LIGGGHTS-PUBLIC 3.8.0 and YADE 2023.02a from one
//! engine-neutral [`PeerScene`], runs them robustly and parses their outputs into
//! [`PeerOutput`]. The physics mapping (and how each fact was verified) is documented in
//! `crate::peers::mapping` and in `docs/peer_mapping.md`.

pub mod bodies; // bonds issue
pub mod convert;
mod deck_dir;
pub mod detect;
pub mod golden;
pub mod liggghts;
pub mod liggghts_bodies; // bonds issue
pub mod mapping;
pub mod runner;
pub mod scene;
pub mod stl;
pub mod testkit;
pub mod yade;
pub mod yade_bodies; // bonds issue

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

pub use detect::{detect_peers, PeerInfo};
pub use golden::check_golden;
pub use liggghts::write_liggghts_deck;
pub use runner::{run_liggghts, run_yade};
pub use scene::{PeerContact, PeerFill, PeerMaterial, PeerParticle, PeerScene, Rolling};
pub use yade::write_yade_deck;

/// Which peer code a deck is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Engine {
    Liggghts,
    Yade,
}

impl Engine {
    pub fn name(self) -> &'static str {
        match self {
            Engine::Liggghts => "liggghts",
            Engine::Yade => "yade",
        }
    }
    /// Environment variable that overrides the executable.
    pub fn env_override(self) -> &'static str {
        match self {
            Engine::Liggghts => "FRESHDEM_LIGGGHTS",
            Engine::Yade => "FRESHDEM_YADE",
        }
    }
    pub fn install_hint(self) -> &'static str {
        match self {
            Engine::Liggghts => "apt-get update && apt-get install -y liggghts",
            Engine::Yade => "apt-get update && apt-get install -y yade",
        }
    }
}

impl std::fmt::Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What the runner needs to know about a written deck; also stored as `deck.json` in the deck dir.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeckManifest {
    pub engine: Engine,
    pub scene_name: String,
    /// Script file name inside the deck dir.
    pub script: String,
    pub dt: f64,
    pub sink_z: f64,
    pub discharge_time: f64,
    pub output_interval: f64,
    /// LIGGGHTS atom ids are 1..=N; `id_map[k-1]` is the scene id of LIGGGHTS atom k.
    /// None: the peer's ids are reported as they are (fill case, or YADE which writes scene ids).
    pub id_map: Option<Vec<u64>>,
    /// Particle count the deck starts the discharge with (packing) or asks for (fill).
    pub expected_particles: usize,
    /// True when the peer fills and settles itself before opening the gate.
    pub settles: bool,
    /// MPI ranks of a LIGGGHTS run (1: serial, no mpirun).
    #[serde(default = "one_rank")]
    pub mpi_ranks: usize,
}

fn one_rank() -> usize {
    1
}

/// A deck written to a directory: the script, everything it reads, and its manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct DeckFiles {
    pub engine: Engine,
    /// Deck (and run) directory.
    pub dir: PathBuf,
    /// Absolute path of the main script (`in.freshdem` or `freshdem.py`).
    pub script: PathBuf,
    /// Every file written into `dir` by the deck writer (file names, sorted).
    pub files: Vec<String>,
    pub manifest: DeckManifest,
}

/// How a written deck starts, as its manifest records it (the rest comes from the scene).
pub struct DeckStart {
    pub id_map: Option<Vec<u64>>,
    pub expected_particles: usize,
    pub settles: bool,
    pub mpi_ranks: usize,
}

impl DeckFiles {
    /// Completes a deck whose script (`script`, inside `dir`) and input `files` are written:
    /// writes its `deck.json` manifest atomically and returns the deck.
    pub fn finish(
        engine: Engine,
        scene: &PeerScene,
        dir: &Path,
        script: &str,
        mut files: Vec<String>,
        start: DeckStart,
    ) -> Result<DeckFiles, PeerError> {
        let manifest = DeckManifest {
            engine,
            scene_name: scene.name.clone(),
            script: script.to_string(),
            dt: scene.dt,
            sink_z: scene.sink_z,
            discharge_time: scene.discharge_time,
            output_interval: scene.output_interval,
            id_map: start.id_map,
            expected_particles: start.expected_particles,
            settles: start.settles,
            mpi_ranks: start.mpi_ranks,
        };
        let json =
            serde_json::to_string_pretty(&manifest).map_err(|e| PeerError::InvalidScene {
                field: "manifest".into(),
                message: e.to_string(),
            })?;
        write_atomic(&dir.join("deck.json"), json.as_bytes())?;
        files.sort();
        Ok(DeckFiles {
            engine,
            dir: dir.to_path_buf(),
            script: dir.join(script),
            files,
            manifest,
        })
    }

    /// Re-opens a deck directory written earlier (reads `deck.json`).
    pub fn open(dir: &Path) -> Result<DeckFiles, PeerError> {
        let mpath = dir.join("deck.json");
        let text = std::fs::read_to_string(&mpath).map_err(|e| PeerError::io(&mpath, e))?;
        let manifest: DeckManifest = serde_json::from_str(&text).map_err(|e| PeerError::Parse {
            file: mpath.clone(),
            line: e.line(),
            message: format!("deck manifest: {e}"),
        })?;
        let mut files = Vec::new();
        for e in std::fs::read_dir(dir).map_err(|e| PeerError::io(dir, e))? {
            let e = e.map_err(|e| PeerError::io(dir, e))?;
            if let Some(n) = e.file_name().to_str() {
                files.push(n.to_string());
            }
        }
        files.sort();
        Ok(DeckFiles {
            engine: manifest.engine,
            dir: dir.to_path_buf(),
            script: dir.join(&manifest.script),
            files,
            manifest,
        })
    }
}

/// Parsed result of one peer run, in the common format.
#[derive(Debug, Clone, PartialEq)]
pub struct PeerOutput {
    /// (scene id, exit time since the gate opening (s), mass (kg)), sorted by time.
    pub exits: Vec<(u64, f64, f64)>,
    /// (t since the gate opening (s), discharged count, discharged mass (kg)) every
    /// output_interval, starting with (0, 0, 0).
    pub discharge: Vec<(f64, u64, f64)>,
    /// Mass of all particles present at the gate opening (kg).
    pub total_mass: f64,
    /// Number of particles present at the gate opening.
    pub particle_count: usize,
    /// Time steps done (settling + discharge).
    pub steps: u64,
    /// Wall-clock seconds spent in the settling phase (0 without settling).
    pub wall_time_settle: f64,
    /// Wall-clock seconds spent in the discharge phase.
    pub wall_time_discharge: f64,
    /// The peer's main log (LIGGGHTS screen.log, YADE stdout).
    pub raw_log: PathBuf,
    /// CPU seconds (user + system) of the peer's process, with the children it reaped (the
    /// ranks of an MPI job), read when it exited.
    pub cpu_time: f64,
    /// The particles present at the gate opening (for the fill case: the peer's settled packing).
    pub packing_at_gate: Vec<PeerParticle>,
    /// The run directory (= deck dir).
    pub run_dir: PathBuf,
}

/// Every failure of the peer layer. Run failures carry the run dir (kept) and the log tail.
#[derive(Debug, thiserror::Error)]
pub enum PeerError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("invalid peer scene: field `{field}`: {message}")]
    InvalidScene { field: String, message: String },
    #[error("{engine} cannot represent {feature}")]
    Unsupported { engine: Engine, feature: String },
    #[error("{file}, line {line}: {message}")]
    Parse {
        file: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{engine} executable not found ({detail}); install it with: {hint}")]
    NotFound {
        engine: Engine,
        detail: String,
        hint: &'static str,
    },
    #[error("{engine} could not be started ({program}): {source}")]
    Spawn {
        engine: Engine,
        program: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{engine} failed ({status}) in {run_dir}; last lines of {log}:\n{tail}")]
    Crashed {
        engine: Engine,
        status: String,
        run_dir: PathBuf,
        log: PathBuf,
        tail: String,
    },
    #[error("{engine} timed out after {after:?} (process group killed) in {run_dir}; last lines of {log}:\n{tail}")]
    Timeout {
        engine: Engine,
        after: Duration,
        run_dir: PathBuf,
        log: PathBuf,
        tail: String,
    },
    #[error("{engine} reported an error in {run_dir}: {message}; last lines of {log}:\n{tail}")]
    PeerReported {
        engine: Engine,
        message: String,
        run_dir: PathBuf,
        log: PathBuf,
        tail: String,
    },
    #[error("{engine} exited with status 0 but {problem} ({file}) in {run_dir}; last lines of {log}:\n{tail}")]
    BadOutput {
        engine: Engine,
        file: PathBuf,
        problem: String,
        run_dir: PathBuf,
        log: PathBuf,
        tail: String,
    },
}

impl PeerError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> PeerError {
        PeerError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Writes `bytes` to `path` atomically (temp file in the same directory, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PeerError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| PeerError::io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| PeerError::io(path, e))?;
    tmp.flush().map_err(|e| PeerError::io(path, e))?;
    tmp.persist(path)
        .map_err(|e| PeerError::io(path, e.error))?;
    Ok(())
}

/// Formats an f64 so that it parses back to the same value (shortest round-trip form,
/// never in a locale- or precision-dependent way).
pub(crate) fn g(x: f64) -> String {
    // `{:?}` is the shortest representation that round-trips; LIGGGHTS (strtod) and Python
    // both read it exactly, including exponents like 5e-7.
    format!("{x:?}")
}

/// Writes the common-format CSVs of an output (`exits.csv`: id,t,mass; `discharge.csv`:
/// t,count,mass) into `dir`, atomically, full precision.
pub fn write_common_outputs(out: &PeerOutput, dir: &Path) -> Result<(), PeerError> {
    let mut s = String::from("id,t,mass\n");
    for (id, t, m) in &out.exits {
        s.push_str(&format!("{id},{},{}\n", g(*t), g(*m)));
    }
    write_atomic(&dir.join("exits.csv"), s.as_bytes())?;
    let mut s = String::from("t,count,mass\n");
    for (t, n, m) in &out.discharge {
        s.push_str(&format!("{},{n},{}\n", g(*t), g(*m)));
    }
    write_atomic(&dir.join("discharge.csv"), s.as_bytes())
}
