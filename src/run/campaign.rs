//! Many runs of one scene: engines × seeds, paired (every engine discharges from the same
//! native packing of each seed) or unpaired (each engine fills itself).
//!
//! Every result is kept in `CACHE/<engine>/seed<k>/` next to a `key.json` (scene hash, engine,
//! seed, freshdem version, engine version, paired). A run whose key matches is reused, so a
//! killed campaign restarted loses nothing and repeats nothing; a result directory is written
//! under a temporary name and renamed when complete, so a half-finished run is never read.
//!
//! Runs are independent, so up to `jobs` of them run at once, each on its own thread: a run's
//! results do not depend on what runs beside it (native runs are deterministic per scene and
//! seed), only its cost does. CPU times are counted per run (a native run's thread, a peer's
//! process: `peers::runner`, read as it exits), but runs sharing the cores and caches slow
//! each other, so the commands that report costs (`compare`, `study`, `age`) run one at a
//! time unless told otherwise, and the gate and the calibration, which report none, fill the
//! machine ([`default_jobs`]).

use super::discharge_from_packing;
use super::native::{fill_and_settle, DischargeRun, RunOptions};
use super::peer::{default_timeout, run_deck, write_deck};
use crate::cli::run_cmd::{native_summary, peer_summary, write_discharge_outputs};
use crate::error::{Error, Result};
use crate::io::atomic::{write_atomic, StagedDir};
use crate::io::packing::{read_packing, write_packing, PackedParticle};
use crate::io::results::{PhaseCost, Summary};
use crate::peers::Engine;
use crate::scene::{scene_hash, LoadedScene, Setup};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// An engine of a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EngineKind {
    Native,
    Liggghts,
    Yade,
}

impl EngineKind {
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Native => "native",
            EngineKind::Liggghts => "liggghts",
            EngineKind::Yade => "yade",
        }
    }
    pub fn parse(s: &str) -> Result<EngineKind> {
        match s.trim() {
            "native" => Ok(EngineKind::Native),
            "liggghts" => Ok(EngineKind::Liggghts),
            "yade" => Ok(EngineKind::Yade),
            o => Err(Error::Other(format!(
                "unknown engine '{o}': expected native, liggghts or yade"
            ))),
        }
    }
    pub fn peer(self) -> Option<Engine> {
        match self {
            EngineKind::Native => None,
            EngineKind::Liggghts => Some(Engine::Liggghts),
            EngineKind::Yade => Some(Engine::Yade),
        }
    }
}

/// Parses `native,liggghts,yade`.
pub fn parse_engines(list: &str) -> Result<Vec<EngineKind>> {
    let v: Vec<EngineKind> = list
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(EngineKind::parse)
        .collect::<Result<_>>()?;
    if v.is_empty() {
        return Err(Error::Other(
            "--engines: expected at least one engine".into(),
        ));
    }
    Ok(v)
}

/// Identity of a cached result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunKey {
    pub scene_hash: String,
    pub engine: String,
    pub seed: u64,
    pub freshdem_version: String,
    /// [`crate::build_id`]: a rebuilt engine does not reuse old results
    pub build: String,
    pub paired: bool,
}

/// The scene with another fill seed.
pub fn with_seed(loaded: &LoadedScene, seed: u64) -> Result<Setup> {
    let mut l = loaded.clone();
    l.scene.particles.seed = seed;
    Ok(Setup::new(&l)?)
}

/// How many runs of `loaded` a campaign runs at once by default: one per core this process may
/// use, divided by the native threads a run takes (a two-thread run's worker spins while it
/// waits, so two of them on two cores would stall each other).
pub fn default_jobs(loaded: &LoadedScene) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (cores / loaded.scene.parallel.threads.max(1)).max(1)
}

/// One campaign.
pub struct Campaign<'a> {
    pub loaded: &'a LoadedScene,
    pub engines: Vec<EngineKind>,
    pub seeds: Vec<u64>,
    pub paired: bool,
    pub cache: PathBuf,
    pub quiet: bool,
    /// Paired design: fill the packings from this scene, cached in this directory, instead
    /// (e.g. the zero-age scene of an aging sweep, so that every elapsed time discharges from
    /// the same packings).
    pub packing_from: Option<(&'a LoadedScene, PathBuf)>,
    /// Runs at once (at least 1; [`default_jobs`] fits them to the machine).
    pub jobs: usize,
}

/// A finished (or reused) run.
#[derive(Debug, Clone)]
pub struct CampaignRun {
    pub engine: EngineKind,
    pub seed: u64,
    pub dir: PathBuf,
    pub reused: bool,
}

impl Campaign<'_> {
    fn key(&self, setup: &Setup, engine: EngineKind, seed: u64) -> RunKey {
        RunKey {
            scene_hash: scene_hash(&setup.scene),
            engine: engine.name().into(),
            seed,
            freshdem_version: crate::VERSION.into(),
            build: crate::build_id().into(),
            paired: self.paired,
        }
    }

    fn dir(&self, engine: EngineKind, seed: u64) -> PathBuf {
        self.cache.join(engine.name()).join(format!("seed{seed}"))
    }

    fn done(dir: &Path, key: &RunKey) -> bool {
        let read = std::fs::read_to_string(dir.join("key.json")).ok();
        let k: Option<RunKey> = read.and_then(|t| serde_json::from_str(&t).ok());
        k.as_ref() == Some(key)
            && dir.join("summary.json").is_file()
            && dir.join("exits.csv").is_file()
    }

    /// The native packing of a seed (paired design), cached like a run.
    fn packing(&self, setup: &Setup, seed: u64) -> Result<Vec<PackedParticle>> {
        let dir = self.packings_root().join(format!("seed{seed}"));
        let key = RunKey {
            engine: "packing".into(),
            ..self.key(setup, EngineKind::Native, seed)
        };
        let file = dir.join("packing.csv");
        let cached = std::fs::read_to_string(dir.join("key.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<RunKey>(&t).ok());
        if cached.as_ref() == Some(&key) && file.is_file() {
            return Ok(read_packing(&file, setup.scene.materials.len())?);
        }
        let staged = StagedDir::new(&dir)?;
        let opts = RunOptions {
            quiet: self.quiet,
            ..Default::default()
        };
        let (spheres, cost) = fill_and_settle(setup, &opts)?;
        write_packing(&staged.file("packing.csv"), &spheres)?;
        write_json(&staged.file("settle_cost.json"), &cost)?;
        write_json(&staged.file("key.json"), &key)?;
        staged.commit()?;
        Ok(read_packing(&file, setup.scene.materials.len())?)
    }

    fn packings_root(&self) -> PathBuf {
        match &self.packing_from {
            Some((_, d)) => d.clone(),
            None => self.cache.join("packings"),
        }
    }

    fn settle_cost(&self, seed: u64) -> Option<PhaseCost> {
        let p = self
            .packings_root()
            .join(format!("seed{seed}"))
            .join("settle_cost.json");
        std::fs::read_to_string(p)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
    }

    /// Runs what is missing, up to `jobs` runs at once (the packings of the seeds first, for a
    /// paired campaign); returns every run directory in (seed, engine) order. On a failure no
    /// further run starts, the runs under way finish (and are kept), and the error of the
    /// first failed run in that order is returned.
    pub fn run(&self, progress: impl FnMut(&str) + Send) -> Result<Vec<CampaignRun>> {
        let progress = Mutex::new(progress);
        let say = |m: &str| (progress.lock().unwrap_or_else(PoisonError::into_inner))(m);
        let setups = (self.seeds.iter())
            .map(|&seed| with_seed(self.loaded, seed))
            .collect::<Result<Vec<_>>>()?;
        let mut out = Vec::new();
        let mut missing = Vec::new();
        for (&seed, setup) in self.seeds.iter().zip(&setups) {
            for &engine in &self.engines {
                let dir = self.dir(engine, seed);
                let reused = Self::done(&dir, &self.key(setup, engine, seed));
                if !reused {
                    missing.push(out.len());
                }
                out.push(CampaignRun {
                    engine,
                    seed,
                    dir,
                    reused,
                });
            }
        }
        let seed_of = |k: usize| k / self.engines.len();
        let mut packings: Vec<Option<Vec<PackedParticle>>> = vec![None; self.seeds.len()];
        if self.paired {
            let mut need: Vec<usize> = missing.iter().map(|&k| seed_of(k)).collect();
            need.dedup();
            let filled = self.in_parallel(&need, |&si| {
                let seed = self.seeds[si];
                say(&format!("seed {seed}: fill and settle (native)"));
                let fill_setup = match &self.packing_from {
                    Some((l, _)) => with_seed(l, seed)?,
                    None => setups[si].clone(),
                };
                self.packing(&fill_setup, seed)
            })?;
            for (si, p) in need.into_iter().zip(filled) {
                packings[si] = Some(p);
            }
        }
        self.in_parallel(&missing, |&k| {
            let r = &out[k];
            let si = seed_of(k);
            say(&format!("seed {}: {} discharge", r.seed, r.engine.name()));
            let key = self.key(&setups[si], r.engine, r.seed);
            let staged = StagedDir::new(&r.dir)?;
            let result = self.run_one(
                &staged,
                &setups[si],
                r.engine,
                r.seed,
                packings[si].as_deref(),
            );
            match result {
                Ok(()) => {
                    write_json(&staged.file("key.json"), &key)?;
                    staged.commit()?;
                    Ok(())
                }
                Err(e) => {
                    let kept = staged
                        .keep_as_failed()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default();
                    Err(Error::Other(format!(
                        "{} seed {} failed (kept in {kept}): {e}",
                        r.engine.name(),
                        r.seed
                    )))
                }
            }
        })?;
        Ok(out)
    }

    /// `f` of every item, on up to `jobs` threads taking the items in order; the results in
    /// the items' order, or the error of the first item (in that order) that failed. After a
    /// failure no item is started.
    fn in_parallel<T: Sync, R: Send>(
        &self,
        items: &[T],
        f: impl Fn(&T) -> Result<R> + Sync,
    ) -> Result<Vec<R>> {
        let results: Vec<Mutex<Option<Result<R>>>> =
            items.iter().map(|_| Mutex::new(None)).collect();
        let (next, failed) = (AtomicUsize::new(0), AtomicBool::new(false));
        let work = || {
            while !failed.load(Ordering::Relaxed) {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(k) else { break };
                let r = f(item);
                if r.is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
                *results[k].lock().unwrap_or_else(PoisonError::into_inner) = Some(r);
            }
        };
        let threads = self.jobs.clamp(1, items.len().max(1));
        std::thread::scope(|s| {
            for _ in 1..threads {
                s.spawn(work);
            }
            work();
        });
        // items are taken in order, so every item before the first failure ran
        let mut out = Vec::with_capacity(items.len());
        for r in results {
            match r.into_inner().unwrap_or_else(PoisonError::into_inner) {
                Some(r) => out.push(r?),
                None => break,
            }
        }
        Ok(out)
    }

    fn run_one(
        &self,
        staged: &StagedDir,
        setup: &Setup,
        engine: EngineKind,
        seed: u64,
        packing: Option<&[PackedParticle]>,
    ) -> Result<()> {
        let opts = RunOptions {
            quiet: self.quiet,
            ..Default::default()
        };
        let (d, summary): (DischargeRun, Summary) = match (engine.peer(), packing) {
            (None, Some(pk)) => {
                let d = discharge_from_packing(setup, pk, &opts)?;
                let s = native_summary(setup, &d, self.settle_cost(seed));
                (d, s)
            }
            (None, None) => {
                let (spheres, cost) = fill_and_settle(setup, &opts)?;
                write_packing(&staged.file("packing.csv"), &spheres)?;
                let pk = read_packing(&staged.file("packing.csv"), setup.scene.materials.len())?;
                let d = discharge_from_packing(setup, &pk, &opts)?;
                let s = native_summary(setup, &d, Some(cost));
                (d, s)
            }
            (Some(peer), pk) => {
                let deck = write_deck(setup, peer, pk, &staged.file("deck"))?;
                let settles = pk.is_none();
                let (d, out) = run_deck(setup, &deck, default_timeout(setup, settles))?;
                let _ = std::fs::copy(&out.raw_log, staged.file("peer.log"));
                let s = peer_summary(setup, peer, &d, out.wall_time_settle, settles);
                (d, s)
            }
        };
        write_discharge_outputs(staged, setup, &d, &summary)
    }
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| Error::Other(e.to_string()))?;
    Ok(write_atomic(path, text.as_bytes())?)
}
