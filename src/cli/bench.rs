//! `freshdem bench`: throughput of the settle and of the discharge, native against the peers on
//! the identical scene and state, as ratios measured in the same invocation. A benchmark,
//! never a test: nothing here asserts a time.
//!
//! For each size N the scene is refined at constant total mass (radius r0 (N0/N)^(1/3), dt a
//! fixed fraction of the Rayleigh step). The native engine settles the fill for 0.3 s
//! (untimed); from that packing at rest every engine (the peers get it as a packing file) runs
//! `--steps` steps with the gate closed ("settle") and `--steps` steps with the gate open
//! ("discharge"). A peer's time is that of its run less that of a 20-step run (its start-up);
//! where the start-up outweighs the rest, the run is repeated with more steps and the table
//! says so.

use super::run_cmd::setup_of;
use super::DEFAULT_SCENE;
use crate::analysis::stats::{mean_ci, MeanCi};
use crate::engine::{KernelChoice, PairKernel, StepView, World};
use crate::engine::{Sphere, Watchdog};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::packing::PackedParticle;
use crate::io::results::{children_cpu_time, thread_cpu_time};
use crate::laws::ContactLaw;
use crate::peers::convert::peer_scene;
use crate::peers::{run_liggghts, run_yade, write_liggghts_deck, write_yade_deck, Engine};
use crate::run::dispatch::{dispatch, WithLaw};
use crate::run::native::{build_world, insertion_spheres};
use crate::scene::{load_scene, Setup};
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[arg(default_value = DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Particle counts (the scene is refined at constant total mass)
    #[arg(long, value_delimiter = ',', default_value = "4000")]
    pub sizes: Vec<usize>,
    /// Steps timed in each phase
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Untimed settling before the timing (s of simulated time); finer fills start denser
    #[arg(long, default_value_t = 0.3)]
    pub settle: f64,
    /// Peers to time against: liggghts, yade (comma separated; empty for native only)
    #[arg(long, value_delimiter = ',', default_value = "liggghts")]
    pub peers: Vec<String>,
    /// LIGGGHTS MPI rank counts to time (e.g. "1,2"; 1 is the serial run without mpirun)
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub mpi: Vec<usize>,
    /// Native thread counts to time (1, 2 or both: "1,2")
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub threads: Vec<usize>,
    /// Pair kernels to time: scalar, avx2, avx512, or auto (every one this CPU has)
    #[arg(long, value_delimiter = ',', default_value = "auto")]
    pub kernels: Vec<String>,
    /// Also time the fastest native kernel (1 thread) and each serial peer one after the other
    /// in this many rounds, the order alternating, for the ratio's spread (1: no rounds)
    #[arg(long, default_value_t = 1)]
    pub rounds: u32,
    /// Also time the fastest native kernel (1 thread) against an identical world in
    /// alternation, the two not trading roles (as two kernels cannot): what the alternated
    /// ratios read with nothing to tell apart (their offset and scatter)
    #[arg(long)]
    pub control: bool,
    /// Write the table as Markdown here
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instead: whole settle and discharge of the zero-age, bonded and clumps scenes side by
    /// side (or of the scenes given after --effects)
    #[arg(long, num_args = 0.., value_name = "SCENE")]
    pub effects: Option<Vec<PathBuf>>,
}

/// What the native timing gives.
struct NativeTimes {
    cpu: Throughput,
    wall: Throughput,
    /// One thread only: the full step and the step without the optional effect stages, timed
    /// in alternation (CPU throughput).
    compiled_out: Option<Alternation>,
    /// One thread, vector kernel with the scalar one also asked for: (this kernel, scalar),
    /// timed in alternation.
    against_scalar: Option<Alternation>,
    /// One thread: (this world, an identical one) timed in alternation, the control of the
    /// alternated ratios.
    control: Option<Alternation>,
    /// Two threads: (two threads, one thread) of the same kernel, timed in alternation on
    /// wall time.
    against_one_thread: Option<Alternation>,
    /// (this size, the smaller size) on one thread of the same kernel, timed in alternation
    /// (CPU throughput).
    against_smaller: Option<Alternation>,
    /// Peak resident memory over the timed runs (bytes).
    peak_rss: Option<f64>,
    /// Two threads: the mean empty fork–join time before the settle and after the discharge
    /// (ns), which tells how far apart the two CPUs are.
    round_trip_ns: Option<(f64, f64)>,
    packed: Vec<Sphere>,
}

/// The kernels `--kernels` names, in timing order (scalar first: the reference of the vector
/// kernels' speed-up; the fastest last).
fn kernels_of(names: &[String]) -> Result<Vec<PairKernel>> {
    let mut out = Vec::new();
    for s in names.iter().map(|s| s.trim()).filter(|s| !s.is_empty()) {
        let ks: Vec<PairKernel> = match s.parse::<KernelChoice>() {
            Ok(KernelChoice::Auto) => [PairKernel::Scalar, PairKernel::Avx2, PairKernel::Avx512]
                .into_iter()
                .filter(|k| k.cpu_supports())
                .collect(),
            Ok(KernelChoice::Fixed(k)) => vec![k],
            Err(e) => return Err(Error::Other(format!("--kernels: {e}"))),
        };
        for k in ks {
            if !out.contains(&k) {
                out.push(k);
            }
        }
    }
    if out.is_empty() {
        return Err(Error::Other(
            "--kernels: expected at least one kernel".into(),
        ));
    }
    out.sort_by_key(|k| k.rank());
    Ok(out)
}

/// "liggghts" for a serial run, "liggghts (2 MPI ranks)" for an MPI job.
fn peer_label(e: Engine, ranks: usize) -> String {
    match ranks {
        1 => e.name().into(),
        r => format!("{} ({r} MPI ranks)", e.name()),
    }
}

fn native_label(threads: usize, kernel: PairKernel) -> String {
    match threads {
        1 => format!("native (1 thread, {})", kernel.name()),
        t => format!("native ({t} threads, {})", kernel.name()),
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Throughput {
    settle: f64,
    discharge: f64,
}

/// Two worlds timed in alternating chunks: the throughputs of `a` and `b` over the whole phase
/// (per second of the alternation's [`Clock`]), and for the settle and the discharge the
/// ratio a / b per block of
/// [`BLOCK_PAIRS`] chunk pairs with the t interval of its mean (`None` with fewer than two
/// whole blocks). The blocks show how far a single reading of the ratio can be trusted: on a
/// virtual machine the same binary reads several percent apart from run to run.
#[derive(Debug, Clone, Copy)]
struct Alternation {
    a: Throughput,
    b: Throughput,
    blocks: [Option<MeanCi>; 2],
}

/// Chunk pairs per block of the ratio's spread: each order (a b, b a) and, for the compiled-out
/// comparison, each role of the two worlds once.
const BLOCK_PAIRS: u64 = 4;

/// The ratio a / b of the throughputs of two alternated worlds, per whole block of
/// [`BLOCK_PAIRS`] chunk pairs.
#[derive(Debug, Default)]
struct RatioBlocks {
    /// The totals (particle-steps and seconds of a, then of b) where the block began.
    start: [f64; 4],
    ratios: Vec<f64>,
}

impl RatioBlocks {
    /// After chunk pair `pair` (from 0), with the running totals `[ps_a, secs_a, ps_b,
    /// secs_b]`; `whole` is false for a shorter last chunk, which ends no block.
    fn after_pair(&mut self, pair: u64, whole: bool, totals: [f64; 4]) {
        if !whole || !(pair + 1).is_multiple_of(BLOCK_PAIRS) {
            return;
        }
        let [ps_a, secs_a, ps_b, secs_b] = totals;
        let [ps_a0, secs_a0, ps_b0, secs_b0] = self.start;
        let speed_a = (ps_a - ps_a0) / (secs_a - secs_a0).max(1e-9);
        let speed_b = (ps_b - ps_b0) / (secs_b - secs_b0).max(1e-9);
        self.ratios.push(speed_a / speed_b);
        self.start = totals;
    }

    /// The mean of the blocks' ratios with its 95% t interval; `None` below two blocks.
    fn interval(&self) -> Option<MeanCi> {
        mean_ci(&self.ratios, 0.95)
    }
}

struct Row {
    n: usize,
    radius: f64,
    dt: f64,
    engine: String,
    /// Particle-steps per second of CPU time (native: of the calling thread; 2 threads: none).
    t: Option<Throughput>,
    /// Particle-steps per second of wall time (native; LIGGGHTS with its MPI rank counts).
    wall: Option<Throughput>,
    /// Native rows whose ratio is timed in alternation: (numerator, denominator) — for the
    /// compiled-out row (full step, stripped step), for a vector kernel (it, scalar), for two
    /// threads (them, one thread) — with the ratio's blocks.
    ratio_pair: Option<Alternation>,
    peak_rss_per_particle: Option<f64>,
    /// Native rows: threads and pair kernel (the compiled-out row: none).
    native: Option<(usize, PairKernel)>,
    /// Peer rows: engine and MPI ranks.
    peer: Option<(Engine, usize)>,
    /// Peer rows: the figures of the settle and of the discharge with the steps they were timed
    /// over (more than `--steps` where the start-up outweighed the timed part, see [`peer`]).
    peer_runs: Option<[PeerFigures; 2]>,
    /// Native two-thread rows: the empty fork–join before and after the timed runs (ns).
    round_trip_ns: Option<(f64, f64)>,
    /// The fastest one-thread row of a larger size: (it, the same row at the smallest size),
    /// timed in alternation.
    against_smaller: Option<Alternation>,
}

/// Resets the peak resident memory of this process (Linux: `5` into /proc/self/clear_refs), so
/// that the next [`peak_rss`] covers what runs from now on. The heap memory that earlier rows'
/// worlds freed is handed back to the system first (glibc's `malloc_trim`): the allocator
/// keeps it otherwise, and it counted as resident in every later row (a two-thread row at
/// 200,000 particles read 1,637 B per particle after the one-thread rows, 1,111 B alone).
fn reset_peak_rss() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim takes no pointers; it only returns free heap pages to the system
    unsafe {
        libc::malloc_trim(0);
    }
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Peak resident memory of this process (bytes), from /proc/self/status.
fn peak_rss() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let l = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = l.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// The scene refined to `n` particles at constant total mass.
fn refined(base: &crate::scene::LoadedScene, base_setup: &Setup, n: usize) -> Result<Setup> {
    let mut l = base.clone();
    let r = base_setup.r_max * (base_setup.count as f64 / n as f64).cbrt();
    let frac = base_setup.dt / base_setup.rayleigh;
    l.scene.particles.radius = Some(r);
    l.scene.particles.size_distribution = None;
    l.scene.particles.count = Some(n);
    l.scene.particles.fill_height = None;
    l.scene.time.dt = None;
    l.scene.time.dt_fraction = Some(frac);
    if r < base_setup.r_max {
        // a finer fill needs a denser insertion lattice to fit
        l.scene.particles.insertion_spacing = l.scene.particles.insertion_spacing.min(1.02);
    }
    Setup::new(&l).map_err(|e| Error::Other(format!("size {n}: {e}")))
}

/// What one native timing does (see [`native`]).
struct NativeJob<'a> {
    setup: &'a Setup,
    steps: u64,
    settle: f64,
    threads: usize,
    kernel: PairKernel,
    with_compiled_out: bool,
    against_scalar: bool,
    /// One thread: also time the step against an identical world in alternation.
    control: bool,
    /// Two threads: also time them against one thread of the same kernel in alternation.
    against_one_thread: bool,
    /// One thread: also time this size against a smaller one, its setup and settled packing,
    /// in alternation (same kernel, one thread).
    against_smaller: Option<(&'a Setup, &'a [Sphere])>,
    /// The settled packing of an earlier timing of the same size (settled anew if `None`),
    /// handed over and back in [`NativeTimes::packed`]: a copy would count in the row's peak
    /// memory (104 B per sphere).
    packed: Option<Vec<Sphere>>,
}

/// Native: settles `settle` seconds from the insertion lattice (untimed, one thread) to a dense
/// packing (or takes `packed`), then times `steps` steps from that packing at rest with the gate closed ("settle":
/// a packed bed, as in the second half of the settling phase) and `steps` steps with the gate
/// open ("discharge") on `threads` threads. The peak resident memory is taken over these timed
/// runs only (the settling world is dropped and the peak reset first). With one thread it then
/// times the step against the same step compiled without the optional effect stages, on two
/// identical worlds in alternating chunks of 100 steps (so that both see the same machine load),
/// the worlds trading roles every two pairs of chunks; the two must end with the same bits.
/// With two threads it times them against one thread likewise, on wall time (the two worlds'
/// results part by round-off: a two-thread step sums some forces in another order). Against a
/// smaller size (`against_smaller`) the smaller world's chunks have as many particle-steps as
/// this world's chunks of 100 steps, and it starts again from its packing every `steps` steps:
/// the two sizes' ratio, which timings minutes apart read off a host whose pace drifts.
fn native(job: NativeJob<'_>) -> Result<NativeTimes> {
    dispatch(job.setup, job)
}

impl<'a> WithLaw for NativeJob<'a> {
    type Out = Result<NativeTimes>;
    fn run<M: ContactLaw>(self, law: M) -> Self::Out {
        let packed: Vec<Sphere> = if let Some(p) = self.packed {
            p
        } else {
            let start = insertion_spheres(self.setup);
            let mut w = build_world(self.setup, law, &start)?;
            w.set_threads(1).map_err(|e| Error::Other(e.to_string()))?;
            let mut dog = Watchdog::new(&self.setup.scene.watchdog, &w);
            let mut left = (self.settle / w.dt) as u64;
            while left > 0 {
                left -= w.advance(dog.steps_until_due(&w).min(left), |_| false);
                dog.check(&w)?;
            }
            w.spheres()
                .into_iter()
                .map(|s| Sphere {
                    vel: glam::DVec3::ZERO,
                    omega: glam::DVec3::ZERO,
                    ..s
                })
                .collect()
        };
        // a world of `setup` from `spheres` on `threads` threads with this kernel
        let make_of = |setup: &Setup, spheres: &[Sphere], threads: usize, open: bool| {
            let mut w = build_world(setup, law, spheres)?;
            w.set_threads(threads)
                .map_err(|e| Error::Other(e.to_string()))?;
            w.set_kernel(KernelChoice::Fixed(self.kernel))
                .map_err(|e| Error::Other(format!("--kernels: {e}")))?;
            if open {
                w.open_gate();
            }
            Ok::<_, Error>(w)
        };
        let make = |open: bool| make_of(self.setup, &packed, self.threads, open);
        // CPU time of this thread: not inflated by other jobs on the machine (but it
        // leaves out a worker thread: two threads are judged on wall time)
        // two threads: the empty join's time before the first timed run and after the last
        let mut round_trip = [None; 2];
        let mut timed = |open: bool| -> Result<(f64, f64)> {
            let mut w = make(open)?;
            if !open {
                round_trip[0] = w.team_round_trip_ns(ROUND_TRIPS);
            }
            let t0 = thread_cpu_time();
            let wall0 = Instant::now();
            let mut ps = 0.0;
            w.advance(self.steps, |v| {
                ps += v.particles() as f64;
                false
            });
            let wall = wall0.elapsed().as_secs_f64().max(1e-9);
            let cpu = (thread_cpu_time() - t0).max(1e-9);
            if open {
                round_trip[1] = w.team_round_trip_ns(ROUND_TRIPS);
            }
            Ok((ps / cpu, ps / wall))
        };
        reset_peak_rss();
        let (settle, settle_wall) = timed(false)?;
        let (discharge, discharge_wall) = timed(true)?;
        let rss = peak_rss();
        let round_trip_ns = round_trip[0].zip(round_trip[1]);
        // two worlds, `a` this job's with this kernel and the full step, `b` as `rival` says,
        // timed in alternating chunks so that both see the same machine load: throughputs of
        // (a, b) by `clock` for the settle and the discharge
        let alternating = |rival: Rival<'a>, clock: Clock| -> Result<Alternation> {
            // b: one thread, of this job's size or the rival's
            let make_b = |open: bool| -> Result<World<M>> {
                let (setup, spheres): (&Setup, &[Sphere]) = match rival.size {
                    Some(size) => size,
                    None => (self.setup, &packed),
                };
                let mut b = make_of(setup, spheres, 1, open)?;
                b.set_kernel(KernelChoice::Fixed(rival.kernel))
                    .map_err(|e| Error::Other(format!("--kernels: {e}")))?;
                Ok(b)
            };
            // b's chunk has as many particles-steps as a's: a smaller world takes more steps,
            // and starts again from its packing after `steps` of them, so that it stays in the
            // state its own row was timed in (a funnel left to discharge longer would empty)
            let b_steps_per_a_step = rival.size.map_or(1.0, |(_, spheres)| {
                packed.len() as f64 / spheres.len().max(1) as f64
            });
            let b_chunk = |wb: &mut World<M>,
                           open: bool,
                           steps: u64,
                           done_b: &mut u64,
                           ps: &mut f64,
                           secs: &mut f64|
             -> Result<()> {
                let mut left = steps;
                while left > 0 {
                    if *done_b == self.steps {
                        *wb = make_b(open)?;
                        *done_b = 0;
                    }
                    let k = left.min(self.steps - *done_b);
                    timed_chunk(wb, k, rival.strip, clock, ps, secs);
                    left -= k;
                    *done_b += k;
                }
                Ok(())
            };
            let mut phases = [(0.0, 0.0); 2];
            let mut blocks = [None; 2];
            for ((phase, spread), open) in phases.iter_mut().zip(&mut blocks).zip([false, true]) {
                let (mut a, mut b) = (make(open)?, make_b(open)?);
                let (mut secs_a, mut secs_b, mut ps_a, mut ps_b) = (0.0, 0.0, 0.0, 0.0);
                let mut block_ratios = RatioBlocks::default();
                const CHUNK: u64 = 100;
                let mut done = 0;
                let mut done_b = 0;
                while done < self.steps {
                    let k = CHUNK.min(self.steps - done);
                    let k_b = ((k as f64 * b_steps_per_a_step).round() as u64).max(1);
                    let pair = done / CHUNK;
                    // which world goes first in a pair of chunks biased the ratio at
                    // 200,000 particles (compiled out: 0.95 with the full step first, 1.02
                    // with it second, in the same run), so the order alternates: a b, b a
                    let a_first = pair.is_multiple_of(2);
                    // on one kernel the stripped step gives the full step's bits, so the
                    // two worlds trade roles every two pairs: whatever one world's memory
                    // placement costs then falls on both steps alike
                    let trade = rival.strip && (pair / 2) % 2 == 1;
                    let (wa, wb) = match trade {
                        false => (&mut a, &mut b),
                        true => (&mut b, &mut a),
                    };
                    if !a_first {
                        b_chunk(wb, open, k_b, &mut done_b, &mut ps_b, &mut secs_b)?;
                    }
                    timed_chunk(wa, k, false, clock, &mut ps_a, &mut secs_a);
                    if a_first {
                        b_chunk(wb, open, k_b, &mut done_b, &mut ps_b, &mut secs_b)?;
                    }
                    done += k;
                    block_ratios.after_pair(pair, k == CHUNK, [ps_a, secs_a, ps_b, secs_b]);
                }
                *spread = block_ratios.interval();
                if rival.strip && (a.particles.pos != b.particles.pos || a.time != b.time) {
                    return Err(Error::Other(format!(
                        "the step with the optional effect stages compiled out gave other \
                             results than the full step ({} and {} particles after {} steps): \
                             for this scene the two steps must agree bit for bit",
                        a.particles.len(),
                        b.particles.len(),
                        self.steps
                    )));
                }
                *phase = (ps_a / secs_a.max(1e-9), ps_b / secs_b.max(1e-9));
            }
            let [(sa, sb), (da, db)] = phases;
            Ok(Alternation {
                a: Throughput {
                    settle: sa,
                    discharge: da,
                },
                b: Throughput {
                    settle: sb,
                    discharge: db,
                },
                blocks,
            })
        };
        let same_size = |kernel: PairKernel, strip: bool| Rival {
            kernel,
            strip,
            size: None,
        };
        let compiled_out = match self.with_compiled_out {
            true => Some(alternating(same_size(self.kernel, true), Clock::ThreadCpu)?),
            false => None,
        };
        let against_scalar = match self.against_scalar {
            true => Some(alternating(
                same_size(PairKernel::Scalar, false),
                Clock::ThreadCpu,
            )?),
            false => None,
        };
        let control = match self.control {
            true => Some(alternating(
                same_size(self.kernel, false),
                Clock::ThreadCpu,
            )?),
            false => None,
        };
        let against_one_thread = match self.against_one_thread {
            true => Some(alternating(same_size(self.kernel, false), Clock::Wall)?),
            false => None,
        };
        let against_smaller = match self.against_smaller {
            Some(size) => Some(alternating(
                Rival {
                    size: Some(size),
                    ..same_size(self.kernel, false)
                },
                Clock::ThreadCpu,
            )?),
            None => None,
        };
        Ok(NativeTimes {
            cpu: Throughput { settle, discharge },
            wall: Throughput {
                settle: settle_wall,
                discharge: discharge_wall,
            },
            compiled_out,
            against_scalar,
            control,
            against_one_thread,
            against_smaller,
            peak_rss: rss,
            round_trip_ns,
            packed,
        })
    }
}

/// The second world of an alternation, on one thread: how it differs from the job's own.
#[derive(Clone, Copy)]
struct Rival<'s> {
    kernel: PairKernel,
    /// It steps without the optional effect stages (which must give the full step's bits).
    strip: bool,
    /// Another size: its setup and settled packing.
    size: Option<(&'s Setup, &'s [Sphere])>,
}

/// Empty joins timed for the two-thread rows' round trip (some milliseconds).
const ROUND_TRIPS: u32 = 20_000;

/// What an alternation times its chunks by: the CPU time of this thread (one-thread worlds:
/// not inflated by other jobs on the machine), or wall time (a two-thread world, whose worker's
/// time this thread's CPU time leaves out).
#[derive(Debug, Clone, Copy)]
enum Clock {
    ThreadCpu,
    Wall,
}

impl Clock {
    /// Seconds from a fixed origin.
    fn now(self) -> f64 {
        static ORIGIN: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
        match self {
            Clock::ThreadCpu => thread_cpu_time(),
            Clock::Wall => ORIGIN.get_or_init(Instant::now).elapsed().as_secs_f64(),
        }
    }
}

/// Steps `w` `k` times (without the optional effect stages if `strip`), adding its
/// particle-steps to `ps` and the seconds of `clock` to `secs`.
fn timed_chunk<M: ContactLaw>(
    w: &mut World<M>,
    k: u64,
    strip: bool,
    clock: Clock,
    ps: &mut f64,
    secs: &mut f64,
) {
    let t0 = clock.now();
    let count = |v: &StepView<'_, M>| {
        *ps += v.particles() as f64;
        false
    };
    if strip {
        w.advance_without_optional_effects(k, count);
    } else {
        w.advance(k, count);
    }
    *secs += clock.now() - t0;
}

fn packing_of(s: &[Sphere]) -> Vec<PackedParticle> {
    s.iter()
        .map(|p| PackedParticle {
            id: p.id,
            pos: p.pos,
            radius: p.radius,
            material: p.material,
        })
        .collect()
}

/// Particle-steps, CPU time (s, all ranks) and wall time (s) of one peer process.
struct PeerTiming {
    particle_steps: f64,
    cpu: f64,
    wall: f64,
}

/// A peer's figures: particle-steps per CPU second (all ranks) and per wall second, the steps
/// they were timed over, and why they are rough if they are.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PeerFigures {
    cpu: f64,
    wall: f64,
    steps: u64,
    rough: Option<Rough>,
}

/// Why a peer's timed part stayed within the start-up's scatter.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rough {
    /// [`PEER_STEP_GROWTH`] times the steps gave only this factor of particle-steps.
    Emptied(f64),
    /// [`PEER_RETRIES`] longer runs did not outgrow it.
    RetriesSpent,
}

/// How often a peer run whose start-up outweighs its timed part is repeated with
/// [`PEER_STEP_GROWTH`] times the steps, before its figures are kept as rough.
const PEER_RETRIES: u32 = 3;
const PEER_STEP_GROWTH: u64 = 4;
/// A run with [`PEER_STEP_GROWTH`] times the steps that gained less than this factor of
/// particle-steps is taken as emptied: the discharge lost its particles, so more steps add
/// little work and cannot outgrow the start-up.
const PEER_DRAINED_GAIN: f64 = 2.0;

/// What a peer run of more steps than the start-up run tells the bench.
#[derive(Debug, PartialEq)]
enum PeerVerdict {
    /// Figures: clear of the start-up (the timed part, the run less the start-up, outweighs
    /// the start-up in CPU and in wall time), or rough (see [`Rough`]).
    Figures(PeerFigures),
    /// The timed part is within the start-up's scatter: time more steps.
    Longer,
    /// No positive timed part is left after the start-up.
    Unmeasurable,
}

/// The verdict on `full` (a run of `steps` steps, the `attempt`-th of them, 0 first), given the
/// 20-step run `start` and the run before it (`previous`, `PEER_STEP_GROWTH` times fewer
/// steps) if any.
fn judge_peer_run(
    start: &PeerTiming,
    full: &PeerTiming,
    previous: Option<&PeerTiming>,
    steps: u64,
    attempt: u32,
) -> PeerVerdict {
    let ps = full.particle_steps - start.particle_steps;
    let (cpu, wall) = (full.cpu - start.cpu, full.wall - start.wall);
    let figures = |rough| {
        PeerVerdict::Figures(PeerFigures {
            cpu: ps / cpu,
            wall: ps / wall,
            steps,
            rough,
        })
    };
    let positive = ps > 0.0 && cpu > 0.0 && wall > 0.0;
    if positive && cpu >= start.cpu && wall >= start.wall {
        return figures(None);
    }
    let emptied = previous
        .map(|p| ps / (p.particle_steps - start.particle_steps).max(f64::MIN_POSITIVE))
        .filter(|&gain| gain < PEER_DRAINED_GAIN);
    match (emptied, attempt < PEER_RETRIES) {
        (None, true) => PeerVerdict::Longer,
        _ if !positive => PeerVerdict::Unmeasurable,
        (Some(gain), _) => figures(Some(Rough::Emptied(gain))),
        (None, false) => figures(Some(Rough::RetriesSpent)),
    }
}

/// A peer's figures from `state`: the times of a run of `steps` steps minus those of a run of
/// 20 steps (start-up, reading the packing and the mesh). The start-up of an MPI job varies by
/// tenths of a second with the machine's load, so a difference smaller than the start-up itself
/// is mostly that noise: then the run is repeated with more steps, unless the last such run
/// found the funnel emptied (see [`judge_peer_run`]).
fn peer(
    setup: &Setup,
    engine: Engine,
    ranks: usize,
    state: &[Sphere],
    steps: u64,
    gate_closed: bool,
) -> Result<PeerFigures> {
    let start = peer_run(setup, engine, ranks, state, 20, gate_closed)?;
    let mut steps = steps;
    let mut previous: Option<PeerTiming> = None;
    let mut attempt = 0;
    loop {
        let full = peer_run(setup, engine, ranks, state, steps, gate_closed)?;
        let took = format!(
            "{engine} ({ranks} rank(s), {} particles): {steps} steps took {:.3} s CPU / {:.3} s \
             wall ({:.3e} particle-steps), the 20-step start-up run {:.3} s / {:.3} s",
            state.len(),
            full.cpu,
            full.wall,
            full.particle_steps,
            start.cpu,
            start.wall
        );
        match judge_peer_run(&start, &full, previous.as_ref(), steps, attempt) {
            PeerVerdict::Figures(f) => {
                if f.rough.is_some() {
                    eprintln!(
                        "[bench] {took}; figures within the start-up's scatter, kept as rough"
                    );
                }
                return Ok(f);
            }
            PeerVerdict::Longer => eprintln!(
                "[bench] {took}; timing {} steps instead",
                steps * PEER_STEP_GROWTH
            ),
            PeerVerdict::Unmeasurable => {
                return Err(Error::Other(format!(
                    "bench: {took}; no time is left to measure: expected more --steps or a \
                     larger size (--sizes)"
                )))
            }
        }
        previous = Some(full);
        steps *= PEER_STEP_GROWTH;
        attempt += 1;
    }
}

fn peer_run(
    setup: &Setup,
    engine: Engine,
    ranks: usize,
    state: &[Sphere],
    steps: u64,
    gate_closed: bool,
) -> Result<PeerTiming> {
    let work = tempfile::tempdir().map_err(|e| crate::io::IoError::os(std::env::temp_dir(), e))?;
    let pk = packing_of(state);
    let mut ps = peer_scene(setup, Some(&pk), &work.path().join("in"))?;
    ps.discharge_time = steps as f64 * setup.dt;
    ps.output_interval = (ps.discharge_time / 10.0).max(setup.dt);
    ps.keep_gate_closed = gate_closed;
    ps.mpi_ranks = ranks;
    let dir = work.path().join("deck");
    let deck = match engine {
        Engine::Liggghts => write_liggghts_deck(&ps, &dir),
        Engine::Yade => write_yade_deck(&ps, &dir),
    }
    .map_err(|e| Error::Peer(e.to_string()))?;
    let timeout = Duration::from_secs_f64(60.0 + 5.0 * state.len() as f64 * steps as f64 / 1e6);
    let cpu0 = children_cpu_time();
    let wall0 = Instant::now();
    let out = match engine {
        Engine::Liggghts => run_liggghts(&deck, timeout),
        Engine::Yade => run_yade(&deck, timeout),
    }
    .map_err(|e| Error::Peer(e.to_string()))?;
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = children_cpu_time() - cpu0;
    let dur = out.discharge.last().map(|d| d.0).unwrap_or(0.0);
    let present: f64 =
        out.particle_count as f64 * dur - out.exits.iter().map(|e| dur - e.1).sum::<f64>();
    Ok(PeerTiming {
        particle_steps: present / setup.dt,
        cpu,
        wall,
    })
}

pub fn bench(a: BenchArgs) -> Result<i32> {
    if let Some(scenes) = &a.effects {
        return super::bench_effects::bench_effects(scenes, a.out.as_deref());
    }
    let base = load_scene(&a.scene)?;
    let base_setup = setup_of(&a.scene)?;
    let peers: Vec<Engine> = a
        .peers
        .iter()
        .filter(|s| !s.trim().is_empty())
        .map(|s| super::peers_cmd::engine_of(s.trim()))
        .collect::<Result<_>>()?;
    let kernels = kernels_of(&a.kernels)?;
    let mut ranks = a.mpi.clone();
    if ranks.is_empty() || ranks.contains(&0) {
        return Err(Error::Other(format!(
            "--mpi {:?}: expected MPI rank counts >= 1 (e.g. 1,2)",
            a.mpi
        )));
    }
    ranks.sort_unstable();
    ranks.dedup();
    if a.rounds == 0 {
        return Err(Error::Other(
            "--rounds 0: expected a count of rounds >= 1 (1: none beyond the table's runs)".into(),
        ));
    }
    if a.rounds > 1 && (peers.is_empty() || !a.threads.contains(&1)) {
        return Err(Error::Other(format!(
            "--rounds {}: rounds time one native thread against each peer: expected a peer \
             (--peers liggghts,yade) and 1 among --threads",
            a.rounds
        )));
    }
    if ranks.iter().any(|&r| r > 1) && peers.iter().any(|&e| e != Engine::Liggghts) {
        return Err(Error::Other(
            "--mpi: only LIGGGHTS runs as an MPI job; time YADE in a separate bench with --mpi 1"
                .into(),
        ));
    }
    let mut rows: Vec<Row> = Vec::new();
    let mut sizes = a.sizes.clone();
    sizes.sort_unstable();
    sizes.dedup();
    // the smallest size's setup and settled packing, which each larger size's fastest
    // one-thread world is timed against in alternation (its 104 B per sphere count in the
    // larger sizes' peak memory: 2 B per particle at 200,000 against 4,000)
    let mut smallest: Option<(Setup, Vec<Sphere>)> = None;
    let mut rounds: Vec<PeerRounds> = Vec::new();
    for &n in &sizes {
        let setup = if n == base_setup.count {
            base_setup.clone()
        } else {
            refined(&base, &base_setup, n)?
        };
        let mut packed: Option<Vec<Sphere>> = None;
        for &threads in &a.threads {
            for &kernel in &kernels {
                eprintln!(
                    "[bench] N = {n}: native, {threads} thread(s), {} kernel",
                    kernel.name()
                );
                // the compiled-out comparison and the one against the smallest size once per
                // size, with the fastest kernel on one thread
                let fastest_one_thread = threads == 1 && Some(&kernel) == kernels.last();
                let against_scalar = threads == 1
                    && kernel != PairKernel::Scalar
                    && kernels.contains(&PairKernel::Scalar);
                let against_smaller = smallest
                    .as_ref()
                    .filter(|_| fastest_one_thread)
                    .map(|(setup, spheres)| (setup, spheres.as_slice()));
                let nt = native(NativeJob {
                    setup: &setup,
                    steps: a.steps,
                    settle: a.settle,
                    threads,
                    kernel,
                    with_compiled_out: fastest_one_thread,
                    against_scalar,
                    control: fastest_one_thread && a.control,
                    against_one_thread: threads > 1,
                    against_smaller,
                    packed: packed.take(),
                })?;
                rows.push(Row {
                    n,
                    radius: setup.r_max,
                    dt: setup.dt,
                    engine: native_label(threads, kernel),
                    t: (threads == 1).then_some(nt.cpu),
                    wall: Some(nt.wall),
                    ratio_pair: nt.against_scalar.or(nt.against_one_thread),
                    peak_rss_per_particle: nt.peak_rss.map(|b| b / n as f64),
                    native: Some((threads, kernel)),
                    peer: None,
                    peer_runs: None,
                    round_trip_ns: nt.round_trip_ns,
                    against_smaller: nt.against_smaller,
                });
                let second_world = |engine: String, alt: Alternation| Row {
                    n,
                    radius: setup.r_max,
                    dt: setup.dt,
                    engine,
                    t: Some(alt.b),
                    wall: None,
                    ratio_pair: Some(alt),
                    peak_rss_per_particle: None,
                    native: None,
                    peer: None,
                    peer_runs: None,
                    round_trip_ns: None,
                    against_smaller: None,
                };
                if let Some(alt) = nt.compiled_out {
                    let what = "optional effect stages compiled out";
                    rows.push(second_world(
                        format!("native (1 thread, {}, {what})", kernel.name()),
                        alt,
                    ));
                }
                if let Some(alt) = nt.control {
                    let what = "control: against an identical world";
                    rows.push(second_world(
                        format!("native (1 thread, {}, {what})", kernel.name()),
                        alt,
                    ));
                }
                packed = Some(nt.packed);
            }
        }
        let mut packed = packed.unwrap_or_default();
        for &e in &peers {
            for &r in &ranks {
                eprintln!("[bench] N = {n}: {e}, {r} rank(s)");
                let settle = peer(&setup, e, r, &packed, a.steps, true)?;
                let discharge = peer(&setup, e, r, &packed, a.steps, false)?;
                rows.push(Row {
                    n,
                    radius: setup.r_max,
                    dt: setup.dt,
                    engine: peer_label(e, r),
                    t: Some(Throughput {
                        settle: settle.cpu,
                        discharge: discharge.cpu,
                    }),
                    wall: Some(Throughput {
                        settle: settle.wall,
                        discharge: discharge.wall,
                    }),
                    ratio_pair: None,
                    peak_rss_per_particle: None,
                    native: None,
                    peer: Some((e, r)),
                    peer_runs: Some([settle, discharge]),
                    round_trip_ns: None,
                    against_smaller: None,
                });
            }
        }
        // (kernels_of gives at least one kernel; the checks above, a peer and one thread)
        if let (true, Some(&kernel)) = (a.rounds > 1, kernels.last()) {
            let mut job = PeerRounds {
                n,
                kernel,
                peers: peers.clone(),
                native: Vec::new(),
                peer: vec![Vec::new(); peers.len()],
            };
            let time_peers = |packed: &[Sphere]| -> Result<Vec<Throughput>> {
                let time = |e: Engine| -> Result<Throughput> {
                    Ok(Throughput {
                        settle: peer(&setup, e, 1, packed, a.steps, true)?.cpu,
                        discharge: peer(&setup, e, 1, packed, a.steps, false)?.cpu,
                    })
                };
                peers.iter().map(|&e| time(e)).collect()
            };
            for round in 0..a.rounds {
                eprintln!("[bench] N = {n}: round {} of {}", round + 1, a.rounds);
                // which goes first alternates, so that a drift of the host's pace within a
                // round falls on both alike over the rounds
                let peer_first = round % 2 == 1;
                let early = match peer_first {
                    true => Some(time_peers(&packed)?),
                    false => None,
                };
                let nt = native(NativeJob {
                    setup: &setup,
                    steps: a.steps,
                    settle: a.settle,
                    threads: 1,
                    kernel,
                    with_compiled_out: false,
                    against_scalar: false,
                    control: false,
                    against_one_thread: false,
                    against_smaller: None,
                    packed: Some(packed),
                })?;
                packed = nt.packed;
                let peer_times = match early {
                    Some(t) => t,
                    None => time_peers(&packed)?,
                };
                job.native.push(nt.cpu);
                for (v, t) in job.peer.iter_mut().zip(peer_times) {
                    v.push(t);
                }
            }
            rounds.push(job);
        }
        if smallest.is_none() && sizes.len() > 1 {
            smallest = Some((setup, packed));
        }
    }
    let mut md = table(&a, &rows);
    peer_rounds(&mut md, &rounds);
    print!("{md}");
    if let Some(p) = &a.out {
        write_atomic(p, md.as_bytes())?;
    }
    Ok(0)
}

fn table(a: &BenchArgs, rows: &[Row]) -> String {
    let mut s = String::new();
    let list = |v: &[usize]| {
        v.iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let cmd = format!(
        "freshdem bench {} --sizes {} --steps {} --settle {} --threads {} --kernels {} --peers {}{}{}",
        a.scene.display(),
        list(&a.sizes),
        a.steps,
        a.settle,
        list(&a.threads),
        a.kernels.join(","),
        a.peers.join(","),
        if a.mpi == [1] {
            String::new()
        } else {
            format!(" --mpi {}", list(&a.mpi))
        },
        if a.rounds == 1 {
            String::new()
        } else {
            format!(" --rounds {}", a.rounds)
        } + if a.control { " --control" } else { "" }
    );
    let _ = writeln!(
        s,
        "Measured with `{cmd}` ({} steps per phase). Particle-steps per second of CPU time (the \
         native engine's calling thread, the peer's process). Ratios: for a peer, the fastest \
         native 1-thread row / the peer; for the native vector kernel, its speed over the scalar \
         kernel's (the two give identical bits); for the row with the optional effect stages \
         compiled out, the full step's fraction of that speed; for the control row, the step's \
         speed over that of an identical world, the two not trading roles as two kernels \
         cannot (what such a ratio reads with nothing to tell apart: its offset and \
         scatter); for 2 native threads, their \
         speed over 1 thread of the same kernel, on wall time. These ratios are timed on two \
         worlds from the same packing in alternating chunks of 100 steps (for the compiled-out \
         ratio the worlds trade roles every two pairs of chunks and must end with the same \
         bits); a note under the table gives each one's mean over blocks of {BLOCK_PAIRS} chunk \
         pairs with its 95% interval. For the native engine also per second of wall time: the \
         speed-up column divides a 2-thread row's separate timed run by the 1-thread row's of \
         the same kernel in the same invocation; LIGGGHTS as an MPI job likewise against its \
         serial run (its CPU time is that of all ranks). Peak resident memory over the timed \
         runs of that size.\n",
        a.steps
    );
    let _ = writeln!(s, "| N | radius (mm) | dt (s) | engine | settle (CPU) | discharge (CPU) | settle ratio | discharge ratio | settle (wall) | discharge (wall) | speed-up over 1 thread or rank (wall) | peak RSS per particle |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let e3 = |x: Option<f64>| x.map_or_else(|| "-".to_string(), |v| format!("{v:.3e}"));
    let one_thread =
        |n: usize, k: PairKernel| rows.iter().find(|x| x.n == n && x.native == Some((1, k)));
    let one_rank = |n: usize, e: Engine| rows.iter().find(|x| x.n == n && x.peer == Some((e, 1)));
    for r in rows {
        // the fastest kernel's 1-thread row is the reference of the peers' ratios
        let best = rows
            .iter()
            .filter(|x| x.n == r.n && matches!(x.native, Some((1, _))))
            .max_by(|x, y| {
                let t = |z: &Row| z.t.map_or(0.0, |t| t.settle + t.discharge);
                t(x).total_cmp(&t(y))
            });
        let pair = |num: Option<Throughput>, den: Option<Throughput>| {
            (
                ratio(num.map(|t| t.settle), den.map(|t| t.settle)),
                ratio(num.map(|t| t.discharge), den.map(|t| t.discharge)),
            )
        };
        let (rs, rd) = match r.native {
            _ if r.ratio_pair.is_some() => {
                let alt = r.ratio_pair.as_ref();
                pair(alt.map(|x| x.a), alt.map(|x| x.b))
            }
            Some(_) => ("-".into(), "-".into()),
            None => pair(best.and_then(|o| o.t), r.t),
        };
        let serial = match (r.native, r.peer) {
            (Some((t, k)), _) if t > 1 => one_thread(r.n, k),
            (_, Some((e, ranks))) if ranks > 1 => one_rank(r.n, e),
            _ => None,
        };
        let speedup = match (serial.and_then(|o| o.wall), r.wall) {
            (Some(o), Some(w)) => {
                let (a, b) = pair(Some(w), Some(o));
                format!("{a} / {b}")
            }
            _ => "-".into(),
        };
        let mem = r
            .peak_rss_per_particle
            .map(|b| format!("{:.0} B", b))
            .unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2e} | {} | {} | {} | {rs} | {rd} | {} | {} | {speedup} | {mem} |",
            r.n,
            1e3 * r.radius,
            r.dt,
            r.engine,
            e3(r.t.map(|t| t.settle)),
            e3(r.t.map(|t| t.discharge)),
            e3(r.wall.map(|t| t.settle)),
            e3(r.wall.map(|t| t.discharge)),
        );
    }
    longer_peer_runs(&mut s, a.steps, rows);
    ratio_blocks(&mut s, rows);
    round_trips(&mut s, rows);
    scaling(&mut s, a.steps, rows);
    s
}

/// `--rounds`: the fastest native kernel on one thread and each serial peer, timed one after
/// the other in each round at size `n`.
struct PeerRounds {
    n: usize,
    kernel: PairKernel,
    peers: Vec<Engine>,
    /// The native CPU throughput of each round.
    native: Vec<Throughput>,
    /// Per peer: its CPU throughput of each round.
    peer: Vec<Vec<Throughput>>,
}

/// The notes of `--rounds`: per size and peer, the mean native / peer ratio over the rounds
/// with its 95% t interval, and each round's ratio.
fn peer_rounds(s: &mut String, rounds: &[PeerRounds]) {
    for r in rounds {
        for (e, speeds) in r.peers.iter().zip(&r.peer) {
            // native / peer per round
            let ratios = |f: fn(&Throughput) -> f64| -> Vec<f64> {
                r.native
                    .iter()
                    .zip(speeds)
                    .map(|(n, p)| f(n) / f(p))
                    .collect()
            };
            let (settle, discharge) = (ratios(|t| t.settle), ratios(|t| t.discharge));
            let range = |f: fn(&Throughput) -> f64| {
                let lo = speeds.iter().map(f).fold(f64::INFINITY, f64::min);
                let hi = speeds.iter().map(f).fold(0.0, f64::max);
                format!("{lo:.2e}–{hi:.2e}")
            };
            let phase = |name: &str, v: &[f64]| {
                let each: Vec<String> = v.iter().map(|x| format!("{x:.2}")).collect();
                let each = each.join(", ");
                match mean_ci(v, 0.95) {
                    Some(c) => format!(
                        "{name} {:.2} (95% interval {:.2}–{:.2}; rounds {each})",
                        c.mean, c.lo, c.hi
                    ),
                    None => format!("{name}: rounds {each}"),
                }
            };
            let _ = writeln!(
                s,
                "\n{e} at N = {}, in {} rounds that each time native (1 thread, {}) and the \
                 serial peer on the same packing one after the other (which goes first \
                 alternating): native / {e}, mean of the rounds: {}; {}. {e} ran at {} / {} \
                 particle-steps per CPU second (settle / discharge) over the rounds.",
                r.n,
                settle.len(),
                r.kernel.name(),
                phase("settle", &settle),
                phase("discharge", &discharge),
                range(|t| t.settle),
                range(|t| t.discharge)
            );
        }
    }
}

/// A note under the table with the spread of each ratio timed in alternation, from its blocks
/// ([`Alternation`]).
fn ratio_blocks(s: &mut String, rows: &[Row]) {
    let phase = |name: &str, ci: &Option<MeanCi>| match ci {
        Some(c) => format!(
            "{name} {:.3} (95% interval {:.3}–{:.3}, {} blocks)",
            c.mean, c.lo, c.hi, c.n
        ),
        None => format!("{name}: fewer than two whole blocks"),
    };
    for r in rows {
        if let Some(alt) = &r.ratio_pair {
            let [settle, discharge] = &alt.blocks;
            let _ = writeln!(
                s,
                "\n{} at N = {}: the ratio per block of {BLOCK_PAIRS} chunk pairs, mean of the \
                 blocks: {}; {}.",
                r.engine,
                r.n,
                phase("settle", settle),
                phase("discharge", discharge)
            );
        }
    }
}

/// A note under the table with each two-thread row's empty fork–join time: a two-thread
/// figure is only as good as the path between the two CPUs it ran on (on a virtual machine the
/// host may move them apart and back between runs).
fn round_trips(s: &mut String, rows: &[Row]) {
    for r in rows {
        if let Some((before, after)) = r.round_trip_ns {
            let _ = writeln!(
                s,
                "\n{} at N = {}: an empty fork–join of the two threads took {before:.0} ns before \
                 the timed runs and {after:.0} ns after them (mean of {ROUND_TRIPS}).",
                r.engine, r.n
            );
        }
    }
}

/// A note under the table for each peer row timed over more than `steps` steps, and for each
/// of its figures whose timed part stayed within the start-up's scatter.
fn longer_peer_runs(s: &mut String, steps: u64, rows: &[Row]) {
    for r in rows {
        let Some([settle, discharge]) = r.peer_runs else {
            continue;
        };
        if (settle.steps, discharge.steps) != (steps, steps) {
            let _ = writeln!(
                s,
                "\n{} at N = {}: its start-up outweighed the timed part of {steps} steps, so it \
                 was timed over {} steps settling and {} discharging.",
                r.engine, r.n, settle.steps, discharge.steps
            );
        }
        for (phase, f) in [("settle", settle), ("discharge", discharge)] {
            let why = match f.rough {
                None => continue,
                Some(Rough::Emptied(gain)) => format!(
                    "{PEER_STEP_GROWTH} times the steps gave {gain:.2} times the particle-steps: \
                     the funnel emptied"
                ),
                Some(Rough::RetriesSpent) => format!("after {PEER_RETRIES} longer runs"),
            };
            let _ = writeln!(
                s,
                "\n{} at N = {}: the {phase}'s timed part stayed shorter than the start-up ({why}); \
                 its figures are within the start-up's scatter, rough.",
                r.engine, r.n
            );
        }
    }
}

/// With several sizes, each native row's figures over the same row's at the smallest size
/// (the performance issue's cost-linear-in-N check): CPU time, wall time for two threads; for
/// the rows timed against the smallest size in alternation, that ratio too.
fn scaling(s: &mut String, steps: u64, rows: &[Row]) {
    let Some(n0) = rows.iter().map(|r| r.n).min() else {
        return;
    };
    let native = |r: &&Row| r.peer.is_none();
    let figure = |r: &Row| r.t.or(r.wall);
    let pairs: Vec<(&Row, &Row)> = rows
        .iter()
        .filter(|r| r.n != n0)
        .filter(native)
        .filter_map(|r| {
            let base = rows.iter().find(|b| b.n == n0 && b.engine == r.engine)?;
            Some((r, base))
        })
        .collect();
    if pairs.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nAgainst N = {n0}: each native row's particle-steps per second over the same row's at \
         N = {n0} (CPU time; wall time for two threads), from the two rows' separate runs, \
         which a host whose pace drifts reads apart. For the fastest kernel on one thread \
         also in alternation: a world of each size from the rows' packings, timed on CPU time \
         in alternating chunks, 100 steps of the larger against as many particle-steps of the \
         smaller (which starts again from its packing every {steps} steps); the ratio of the \
         totals, then the mean and 95% interval of the ratio per block of {BLOCK_PAIRS} chunk \
         pairs.\n"
    );
    let _ = writeln!(
        s,
        "| N | engine | settle / N = {n0} | discharge / N = {n0} | settle / N = {n0}, in \
         alternation | discharge / N = {n0}, in alternation |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (r, base) in pairs {
        let (Some(t), Some(t0)) = (figure(r), figure(base)) else {
            continue;
        };
        let alternated = |phase: usize| {
            let Some(alt) = &r.against_smaller else {
                return "-".to_string();
            };
            let (a, b) = match phase {
                0 => (alt.a.settle, alt.b.settle),
                _ => (alt.a.discharge, alt.b.discharge),
            };
            let whole = ratio(Some(a), Some(b));
            match &alt.blocks[phase] {
                Some(c) => format!("{whole} ({:.3}, {:.3}–{:.3})", c.mean, c.lo, c.hi),
                None => format!("{whole} (fewer than two whole blocks)"),
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            r.n,
            r.engine,
            ratio(Some(t.settle), Some(t0.settle)),
            ratio(Some(t.discharge), Some(t0.discharge)),
            alternated(0),
            alternated(1)
        );
    }
}

/// A table cell `num / den` to two decimals, or "-" without both or with a zero denominator.
fn ratio(num: Option<f64>, den: Option<f64>) -> String {
    match (num, den) {
        (Some(a), Some(b)) if b > 0.0 => format!("{:.2}", a / b),
        _ => "-".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(particle_steps: f64, cpu: f64, wall: f64) -> PeerTiming {
        PeerTiming {
            particle_steps,
            cpu,
            wall,
        }
    }

    fn rough_of(v: PeerVerdict) -> Option<Rough> {
        match v {
            PeerVerdict::Figures(f) => f.rough,
            v => panic!("{v:?}"),
        }
    }

    #[test]
    fn a_timed_part_longer_than_the_start_up_is_measured() {
        let start = run(6e3, 0.13, 1.45);
        let full = run(3.6e6 + 6e3, 1.33, 2.95);
        let v = judge_peer_run(&start, &full, None, 12_000, 1);
        let want = PeerFigures {
            cpu: 3.6e6 / (1.33 - 0.13),
            wall: 3.6e6 / (2.95 - 1.45),
            steps: 12_000,
            rough: None,
        };
        assert_eq!(v, PeerVerdict::Figures(want));
    }

    #[test]
    fn a_timed_part_within_the_start_up_is_timed_longer_then_kept_as_rough() {
        let start = run(6e3, 0.13, 1.9);
        // CPU outweighs the start-up, wall does not (a sleeping start-up)
        let full = run(9e5, 0.44, 2.0);
        assert_eq!(
            judge_peer_run(&start, &full, None, 3000, 0),
            PeerVerdict::Longer
        );
        let longer = run(3.6e6, 1.4, 3.0);
        assert_eq!(
            judge_peer_run(&start, &longer, Some(&full), 12_000, 1),
            PeerVerdict::Longer
        );
        let v = judge_peer_run(&start, &longer, Some(&full), 12_000, PEER_RETRIES);
        assert_eq!(rough_of(v), Some(Rough::RetriesSpent));
        // a timed part at or below zero gives no figures at all
        let v = judge_peer_run(&start, &run(3.6e6, 1.4, 1.8), Some(&full), 12_000, 3);
        assert_eq!(v, PeerVerdict::Unmeasurable);
    }

    #[test]
    fn ratio_blocks_count_whole_blocks_only() {
        // a twice as fast as b in every pair: 2 particle-steps per CPU second against 1
        let mut blocks = RatioBlocks::default();
        let mut totals = [0.0; 4];
        for pair in 0..10 {
            totals = [
                totals[0] + 200.0,
                totals[1] + 100.0,
                totals[2] + 100.0,
                totals[3] + 100.0,
            ];
            blocks.after_pair(pair, true, totals);
        }
        // pairs 0-3 and 4-7 are whole blocks; 8 and 9 begin a third
        assert_eq!(blocks.ratios, vec![2.0, 2.0]);
        let ci = blocks.interval().expect("two blocks give an interval");
        assert_eq!((ci.n, ci.mean, ci.lo, ci.hi), (2, 2.0, 2.0, 2.0));
        // a shorter last chunk ends no block
        let mut short = RatioBlocks::default();
        short.after_pair(3, false, [1.0; 4]);
        assert!(short.ratios.is_empty() && short.interval().is_none());
    }

    #[test]
    fn ratio_blocks_measure_each_block_on_its_own() {
        // b twice as fast in the second block: the ratio is taken per block, not on the totals
        let mut blocks = RatioBlocks::default();
        let mut totals = [0.0; 4];
        for pair in 0..8 {
            let cpu_b = if pair < 4 { 100.0 } else { 50.0 };
            totals = [
                totals[0] + 100.0,
                totals[1] + 100.0,
                totals[2] + 100.0,
                totals[3] + cpu_b,
            ];
            blocks.after_pair(pair, true, totals);
        }
        assert_eq!(blocks.ratios, vec![1.0, 0.5]);
        let ci = blocks.interval().expect("two blocks give an interval");
        assert_eq!(ci.mean, 0.75);
        assert!(ci.lo < 0.5 && ci.hi > 1.0, "{ci:?}");
    }

    #[test]
    fn a_funnel_that_empties_is_not_timed_longer() {
        // measured on 2026-12-22: 300 spheres of 2.5 mm empty the small funnel in about
        // 0.2 s, so 4 times the steps gave the same particle-steps
        let start = run(6e3, 0.130, 0.444);
        let before = run(8.140e5, 0.364, 0.691);
        let full = run(8.133e5, 0.362, 0.690);
        let gain = (8.133e5 - 6e3) / (8.140e5 - 6e3);
        let v = judge_peer_run(&start, &full, Some(&before), 20_000, 1);
        assert_eq!(rough_of(v), Some(Rough::Emptied(gain)));
    }
}
