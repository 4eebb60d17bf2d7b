//! Runs a peer deck and parses its outputs into [`PeerOutput`].
//!
//! Robustness rules: the peer runs in its own process group (`process_group(0)`), with stdout
//! and stderr going to `stdout.txt`/`stderr.txt` in the run dir; on timeout the whole group is
//! killed (`killpg(SIGKILL)`). A crash, a hang, a peer-reported error, a run that did not reach
//! its final `FRESHDEM_DONE` marker, or a missing/truncated/malformed/inconsistent output file
//! gives a [`PeerError`] carrying the exit status and the last lines of the peer's log; nothing
//! in the run dir is deleted, so a failed run can be inspected.

use std::collections::HashMap;
use std::ffi::OsString;
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use glam::DVec3;

use crate::peers::scene::PeerParticle;
use crate::peers::{DeckFiles, Engine, PeerError, PeerOutput};

/// Lines of the peer's log quoted in errors.
pub const LOG_TAIL_LINES: usize = 20;

/// Output files a run produces (removed before a new run so that stale results are never read).
const LIGGGHTS_OUTPUTS: &[&str] = &[
    "screen.log",
    "log.lammps",
    "stdout.txt",
    "stderr.txt",
    "exits.txt",
    "discharge.txt",
    "gate_state.dump",
    "traj.txt",
];
const YADE_OUTPUTS: &[&str] = &[
    "stdout.txt",
    "stderr.txt",
    "exits.raw.csv",
    "discharge.raw.csv",
    "gate_state.raw.csv",
    "summary.json",
    "traj.txt",
];

/// Finds the executable for `engine`: `$FRESHDEM_LIGGGHTS`/`$FRESHDEM_YADE` if set (a path, or a
/// name looked up on PATH), otherwise `liggghts`/`yade` on PATH.
pub fn resolve_executable(engine: Engine) -> Result<PathBuf, PeerError> {
    let (name, from_env) = match std::env::var_os(engine.env_override()) {
        Some(v) if !v.is_empty() => (v, true),
        _ => (OsString::from(engine.name()), false),
    };
    let not_found = |detail: String| PeerError::NotFound {
        engine,
        detail,
        hint: engine.install_hint(),
    };
    let p = PathBuf::from(&name);
    if p.components().count() > 1 {
        return if is_executable(&p) {
            Ok(p)
        } else {
            Err(not_found(format!(
                "{}={} is not an executable file",
                engine.env_override(),
                p.display()
            )))
        };
    }
    if let Some(found) = which(&name) {
        return Ok(found);
    }
    Err(not_found(if from_env {
        format!("{}={:?} not found on PATH", engine.env_override(), name)
    } else {
        format!("`{}` not found on PATH", engine.name())
    }))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::metadata(p)
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// PATH lookup of a bare program name.
pub fn which(name: &std::ffi::OsStr) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| is_executable(p))
}

/// Last `n` lines of a text file ("" if it cannot be read).
pub fn tail_lines(path: &Path, n: usize) -> String {
    let Ok(bytes) = std::fs::read(path) else {
        return String::new();
    };
    let text = String::from_utf8_lossy(&bytes);
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Context for errors: the run dir, the main log and a tail of it (or of stderr when the log
/// is empty).
#[derive(Debug, Clone)]
struct Ctx {
    engine: Engine,
    run_dir: PathBuf,
    log: PathBuf,
    /// CPU seconds of the peer's processes run so far ([`run_process`]).
    cpu_time: std::cell::Cell<f64>,
}

impl Ctx {
    fn tail(&self) -> String {
        let mut t = tail_lines(&self.log, LOG_TAIL_LINES);
        let err = tail_lines(&self.run_dir.join("stderr.txt"), LOG_TAIL_LINES);
        if !err.trim().is_empty() && self.log != self.run_dir.join("stderr.txt") {
            if t.trim().is_empty() {
                t = format!("(log empty) stderr:\n{err}");
            } else {
                t = format!("{t}\n--- stderr:\n{err}");
            }
        }
        if t.trim().is_empty() {
            "(log empty)".into()
        } else {
            t
        }
    }
    fn bad_output(&self, file: &Path, problem: impl Into<String>) -> PeerError {
        PeerError::BadOutput {
            engine: self.engine,
            file: file.to_path_buf(),
            problem: problem.into(),
            run_dir: self.run_dir.clone(),
            log: self.log.clone(),
            tail: self.tail(),
        }
    }
    fn reported(&self, message: impl Into<String>) -> PeerError {
        PeerError::PeerReported {
            engine: self.engine,
            message: message.into(),
            run_dir: self.run_dir.clone(),
            log: self.log.clone(),
            tail: self.tail(),
        }
    }
}

/// CPU seconds (user + system) of the child `pid` once it has exited, with those of the
/// children it reaped (the ranks under `mpirun`); `None` while it runs. Read from the zombie
/// without reaping it: Linux's `waitid` system call with `WNOWAIT` fills a `rusage` of the
/// process and its reaped children (glibc's wrapper drops that argument), and the caller's wait
/// reaps it afterwards. Unlike differences of `getrusage(RUSAGE_CHILDREN)`, this stays the
/// child's own figure while other peers run beside it.
fn exited_cpu_time(pid: u32) -> std::io::Result<Option<f64>> {
    // SAFETY: plain system call writing into the two structs we own (zeroed: si_pid stays 0
    // when no child has exited, WNOHANG)
    let (mut info, mut usage): (libc::siginfo_t, libc::rusage) =
        unsafe { (std::mem::zeroed(), std::mem::zeroed()) };
    let r = unsafe {
        libc::syscall(
            libc::SYS_waitid,
            libc::P_PID,
            pid as libc::id_t,
            &mut info as *mut libc::siginfo_t,
            libc::WEXITED | libc::WNOWAIT | libc::WNOHANG,
            &mut usage as *mut libc::rusage,
        )
    };
    if r < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: a siginfo_t the kernel filled for a child state change (or left zeroed)
    if unsafe { info.si_pid() } == 0 {
        return Ok(None);
    }
    let seconds = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
    Ok(Some(seconds(usage.ru_utime) + seconds(usage.ru_stime)))
}

/// Runs `program args` in `dir` in a new process group, stdout/stderr to files, killing the
/// group on timeout. Returns the exit status description on success (exit code 0); the
/// child's CPU time is added to `ctx.cpu_time`.
fn run_process(
    ctx: &Ctx,
    program: &Path,
    args: &[&str],
    timeout: Duration,
) -> Result<(), PeerError> {
    let dir = &ctx.run_dir;
    let expr = duct::cmd(program, args)
        .dir(dir)
        .stdin_null()
        .stdout_path(dir.join("stdout.txt"))
        .stderr_path(dir.join("stderr.txt"))
        .unchecked()
        .before_spawn(|cmd| {
            cmd.process_group(0);
            Ok(())
        });
    let spawn_error = |source| PeerError::Spawn {
        engine: ctx.engine,
        program: program.to_path_buf(),
        source,
    };
    let handle = expr.start().map_err(spawn_error)?;
    let pids = handle.pids();
    let leader = *pids
        .first()
        .ok_or_else(|| spawn_error(std::io::Error::other("no process id")))?;
    let start = Instant::now();
    let status = loop {
        // its CPU time is read before it is reaped (the wait below)
        if let Some(cpu) = exited_cpu_time(leader).map_err(spawn_error)? {
            ctx.cpu_time.set(ctx.cpu_time.get() + cpu);
            break handle.wait().map_err(spawn_error)?.status;
        }
        if start.elapsed() >= timeout {
            for &pid in &pids {
                // SAFETY: plain syscall; pid is the leader of the group we created.
                unsafe {
                    libc::killpg(pid as libc::pid_t, libc::SIGKILL);
                }
            }
            let _ = handle.kill();
            let _ = handle.wait();
            return Err(PeerError::Timeout {
                engine: ctx.engine,
                after: timeout,
                run_dir: ctx.run_dir.clone(),
                log: ctx.log.clone(),
                tail: ctx.tail(),
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    if status.success() {
        return Ok(());
    }
    let desc = match (status.code(), status.signal()) {
        (Some(c), _) if c == 139 || c == 134 || c == 136 => {
            format!("exit status {c} (= 128 + signal {}, crashed)", c - 128)
        }
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => format!("{status}"),
    };
    Err(PeerError::Crashed {
        engine: ctx.engine,
        status: desc,
        run_dir: ctx.run_dir.clone(),
        log: ctx.log.clone(),
        tail: ctx.tail(),
    })
}

fn clean_outputs(dir: &Path, names: &[&str]) -> Result<(), PeerError> {
    for n in names {
        let p = dir.join(n);
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(PeerError::io(&p, e)),
        }
    }
    Ok(())
}

fn check_engine(deck: &DeckFiles, engine: Engine) -> Result<(), PeerError> {
    if deck.engine != engine {
        return Err(PeerError::InvalidScene {
            field: "deck.engine".into(),
            message: format!("a {} deck cannot be run by {}", deck.engine, engine),
        });
    }
    Ok(())
}

fn liggghts_ctx(deck: &DeckFiles) -> Ctx {
    Ctx {
        engine: Engine::Liggghts,
        run_dir: deck.dir.clone(),
        log: deck.dir.join("screen.log"),
        cpu_time: Default::default(),
    }
}

fn yade_ctx(deck: &DeckFiles) -> Ctx {
    Ctx {
        engine: Engine::Yade,
        run_dir: deck.dir.clone(),
        log: deck.dir.join("stdout.txt"),
        cpu_time: Default::default(),
    }
}

/// Runs the LIGGGHTS executable on a deck (see [`resolve_executable`]), `timeout` for the whole run.
fn exec_liggghts(deck: &DeckFiles, timeout: Duration) -> Result<Ctx, PeerError> {
    check_engine(deck, Engine::Liggghts)?;
    let exe = resolve_executable(Engine::Liggghts)?;
    clean_outputs(&deck.dir, LIGGGHTS_OUTPUTS)?;
    let ctx = liggghts_ctx(deck);
    let script = deck.manifest.script.clone();
    // `-screen none` segfaults in this build as soon as a mesh is read: screen goes to a file.
    let args = [
        "-in",
        &script,
        "-screen",
        "screen.log",
        "-log",
        "log.lammps",
    ];
    let ranks = deck.manifest.mpi_ranks;
    for k in 0..ranks.max(1) {
        let _ = std::fs::remove_file(deck.dir.join(format!("exits.txt.{k}")));
    }
    if ranks > 1 {
        // an MPI job: mpirun from PATH (or FRESHDEM_MPIRUN); root is allowed, as on CI
        let mpirun = std::env::var_os("FRESHDEM_MPIRUN")
            .map(PathBuf::from)
            .or_else(|| which(std::ffi::OsStr::new("mpirun")))
            .ok_or_else(|| PeerError::NotFound {
                engine: Engine::Liggghts,
                detail: "mpirun not found for an MPI run".into(),
                hint: "apt-get install -y openmpi-bin",
            })?;
        let n = ranks.to_string();
        let exe_s = exe.to_string_lossy().to_string();
        let mut full: Vec<&str> = vec!["--allow-run-as-root", "--oversubscribe", "-np", &n, &exe_s];
        full.extend_from_slice(&args);
        run_process(&ctx, &mpirun, &full, timeout)?;
    } else {
        run_process(&ctx, &exe, &args, timeout)?;
    }
    Ok(ctx)
}

fn exec_yade(deck: &DeckFiles, timeout: Duration) -> Result<Ctx, PeerError> {
    check_engine(deck, Engine::Yade)?;
    let exe = resolve_executable(Engine::Yade)?;
    clean_outputs(&deck.dir, YADE_OUTPUTS)?;
    let ctx = yade_ctx(deck);
    let script = deck.manifest.script.clone();
    // -n: no GUI, -x: exit when the script ends, -j1: one thread (deterministic, fair timing).
    run_process(&ctx, &exe, &["-n", "-x", "-j1", &script], timeout)?;
    Ok(ctx)
}

/// Runs a LIGGGHTS deck and parses the discharge into the common format.
pub fn run_liggghts(deck: &DeckFiles, timeout: Duration) -> Result<PeerOutput, PeerError> {
    let ctx = exec_liggghts(deck, timeout)?;
    parse_liggghts(deck, &ctx)
}

/// Runs a YADE deck and parses the discharge into the common format.
pub fn run_yade(deck: &DeckFiles, timeout: Duration) -> Result<PeerOutput, PeerError> {
    let ctx = exec_yade(deck, timeout)?;
    parse_yade(deck, &ctx)
}

/// Runs a probe deck (written by `write_*_probe_deck`) and returns its trajectory rows
/// (`t x1 y1 z1 vx1 vy1 vz1 ...`).
pub fn run_probe(deck: &DeckFiles, timeout: Duration) -> Result<Vec<Vec<f64>>, PeerError> {
    let ctx = match deck.engine {
        Engine::Liggghts => exec_liggghts(deck, timeout)?,
        Engine::Yade => exec_yade(deck, timeout)?,
    };
    let log = read_log(&ctx, &ctx.log)?;
    check_markers(&ctx, &log)?;
    let path = deck.dir.join("traj.txt");
    let text = read_text(&ctx, &path)?;
    let mut rows = Vec::new();
    let mut width = None;
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let r = parse_floats(l).ok_or_else(|| {
            ctx.bad_output(
                &path,
                format!("line {}: expected numbers, got {l:?}", i + 1),
            )
        })?;
        if *width.get_or_insert(r.len()) != r.len() {
            return Err(ctx.bad_output(&path, format!("line {}: ragged row", i + 1)));
        }
        rows.push(r);
    }
    if rows.is_empty() {
        return Err(ctx.bad_output(&path, "no trajectory rows"));
    }
    Ok(rows)
}

fn parse_floats(l: &str) -> Option<Vec<f64>> {
    l.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect()
}

/// A peer's log, decoded leniently: an aborting LIGGGHTS can leave non-UTF-8 bytes after its
/// ERROR line, and the line must still be found. A missing log is an error as for any output.
/// (Data files go through [`read_text`], which rejects garbage.)
fn read_log(ctx: &Ctx, path: &Path) -> Result<String, PeerError> {
    match std::fs::read(path) {
        Ok(b) => Ok(String::from_utf8_lossy(&b).into_owned()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(ctx.bad_output(path, "an expected output file was not written"))
        }
        Err(e) => Err(PeerError::io(path, e)),
    }
}

fn read_text(ctx: &Ctx, path: &Path) -> Result<String, PeerError> {
    match std::fs::read(path) {
        Ok(b) => String::from_utf8(b)
            .map_err(|_| ctx.bad_output(path, "the file is not valid UTF-8 text (garbage output)")),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(ctx.bad_output(path, "an expected output file was not written"))
        }
        Err(e) => Err(PeerError::io(path, e)),
    }
}

/// Peer-reported errors and the completion marker, common to both engines' logs.
fn check_markers(ctx: &Ctx, log: &str) -> Result<(), PeerError> {
    for l in log.lines() {
        let t = l.trim_start();
        if let Some(m) = t.strip_prefix("FRESHDEM_ERROR") {
            return Err(ctx.reported(m.trim().to_string()));
        }
        if t.starts_with("ERROR") {
            return Err(ctx.reported(t.to_string()));
        }
    }
    if !log.lines().any(|l| l.trim() == "FRESHDEM_DONE") {
        return Err(ctx.bad_output(
            &ctx.log,
            "the run did not reach its end (no FRESHDEM_DONE marker in the log)",
        ));
    }
    Ok(())
}

/// Splits a complete text file into lines; a last line without '\n' means the file was cut.
fn complete_lines<'a>(ctx: &Ctx, path: &Path, text: &'a str) -> Result<Vec<&'a str>, PeerError> {
    if !text.is_empty() && !text.ends_with('\n') {
        return Err(ctx.bad_output(
            path,
            "the last line is not terminated (truncated / half-written file)",
        ));
    }
    Ok(text.lines().collect())
}

fn parse_u64_exact(s: &str) -> Option<u64> {
    if let Ok(v) = s.parse::<u64>() {
        return Some(v);
    }
    let f: f64 = s.parse().ok()?;
    (f.is_finite() && f >= 0.0 && f.fract() == 0.0 && f < 9.0e15).then_some(f as u64)
}

/// (t, count, mass) rows; checks numbers, monotone time and count.
fn parse_discharge(ctx: &Ctx, path: &Path, text: &str) -> Result<Vec<(f64, u64, f64)>, PeerError> {
    let mut out = vec![(0.0, 0u64, 0.0)];
    for (i, l) in complete_lines(ctx, path, text)?.iter().enumerate() {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with("t,") {
            continue;
        }
        let f: Vec<&str> = l
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .collect();
        let row = (f.len() == 3)
            .then(|| {
                Some((
                    f[0].parse::<f64>().ok().filter(|x| x.is_finite())?,
                    parse_u64_exact(f[1])?,
                    f[2].parse::<f64>().ok().filter(|x| x.is_finite())?,
                ))
            })
            .flatten()
            .ok_or_else(|| {
                ctx.bad_output(
                    path,
                    format!("line {}: expected `t count mass`, got {l:?}", i + 1),
                )
            })?;
        let last = out[out.len() - 1];
        if row.0 <= last.0 || row.1 < last.1 || row.2 < last.2 * (1.0 - 1e-12) {
            return Err(ctx.bad_output(
                path,
                format!(
                    "line {}: time/count/mass not increasing ({:?} after {:?})",
                    i + 1,
                    row,
                    last
                ),
            ));
        }
        out.push(row);
    }
    Ok(out)
}

struct GateState {
    /// peer id -> (particle, mass)
    by_id: HashMap<u64, (PeerParticle, f64)>,
    order: Vec<u64>,
}

fn map_id(deck: &DeckFiles, ctx: &Ctx, file: &Path, peer_id: u64) -> Result<u64, PeerError> {
    match &deck.manifest.id_map {
        None => Ok(peer_id),
        Some(m) => peer_id
            .checked_sub(1)
            .and_then(|k| m.get(k as usize))
            .copied()
            .ok_or_else(|| ctx.bad_output(file, format!("unknown particle id {peer_id}"))),
    }
}

/// LIGGGHTS `dump custom` of `id radius mass x y z` (one snapshot).
fn parse_lammps_dump(ctx: &Ctx, path: &Path, text: &str) -> Result<GateState, PeerError> {
    let lines = complete_lines(ctx, path, text)?;
    let bad = |m: String| ctx.bad_output(path, m);
    let pos = |key: &str| lines.iter().position(|l| l.starts_with(key));
    let na = pos("ITEM: NUMBER OF ATOMS")
        .and_then(|k| lines.get(k + 1))
        .and_then(|s| s.trim().parse::<usize>().ok())
        .ok_or_else(|| bad("no `ITEM: NUMBER OF ATOMS`".into()))?;
    let start = pos("ITEM: ATOMS").ok_or_else(|| bad("no `ITEM: ATOMS` section".into()))?;
    if lines[start].split_whitespace().skip(2).collect::<Vec<_>>()
        != ["id", "radius", "mass", "x", "y", "z"]
    {
        return Err(bad(format!("unexpected columns {:?}", lines[start])));
    }
    let rows = &lines[start + 1..];
    if rows.len() != na {
        return Err(bad(format!("{} atom rows, header says {na}", rows.len())));
    }
    let mut st = GateState {
        by_id: HashMap::with_capacity(na),
        order: Vec::with_capacity(na),
    };
    for (i, l) in rows.iter().enumerate() {
        let f: Vec<&str> = l.split_whitespace().collect();
        let lineno = start + 2 + i;
        let id = f.first().and_then(|s| s.parse::<u64>().ok());
        let v = (f.len() == 6)
            .then(|| parse_floats(&f[1..].join(" ")))
            .flatten();
        let (Some(id), Some(v)) = (id, v) else {
            return Err(bad(format!(
                "line {lineno}: expected `id radius mass x y z`, got {l:?}"
            )));
        };
        let p = PeerParticle {
            id,
            pos: DVec3::new(v[2], v[3], v[4]),
            radius: v[0],
        };
        if st.by_id.insert(id, (p, v[1])).is_some() {
            return Err(bad(format!("line {lineno}: duplicate id {id}")));
        }
        st.order.push(id);
    }
    Ok(st)
}

/// Loop times per phase from a LIGGGHTS screen log: (settle s, discharge s, steps).
fn liggghts_timing(log: &str) -> (f64, f64, u64) {
    let (mut ts, mut td, mut steps) = (0.0, 0.0, 0u64);
    let mut discharge = false;
    for l in log.lines() {
        let t = l.trim();
        if t == "FRESHDEM_PHASE discharge" {
            discharge = true;
        } else if t == "FRESHDEM_PHASE settle" {
            discharge = false;
        } else if let Some(rest) = t.strip_prefix("Loop time of ") {
            // "Loop time of 0.0564907 on 1 procs for 20000 steps with 1 atoms, ..."
            let w: Vec<&str> = rest.split_whitespace().collect();
            let secs = w.first().and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
            let n = w
                .iter()
                .position(|s| *s == "for")
                .and_then(|k| w.get(k + 1))
                .and_then(|s| s.parse::<u64>().ok())
                .unwrap_or(0);
            steps += n;
            if discharge {
                td += secs;
            } else {
                ts += secs;
            }
        }
    }
    (ts, td, steps)
}

fn parse_liggghts(deck: &DeckFiles, ctx: &Ctx) -> Result<PeerOutput, PeerError> {
    let log = read_log(ctx, &ctx.log)?;
    check_markers(ctx, &log)?;
    let gpath = deck.dir.join("gate_state.dump");
    let gate = parse_lammps_dump(ctx, &gpath, &read_text(ctx, &gpath)?)?;
    if deck.manifest.id_map.is_some() && gate.order.len() != deck.manifest.expected_particles {
        return Err(ctx.bad_output(
            &gpath,
            format!(
                "{} particles at the gate opening, the packing has {}",
                gate.order.len(),
                deck.manifest.expected_particles
            ),
        ));
    }
    // Exits: "# ID time  diameter x y z u v w" then `id t d x y z vx vy vz`.
    let epath = deck.dir.join("exits.txt");
    let etext = if deck.manifest.mpi_ranks > 1 {
        // massflow/mesh writes one file per rank (exits.txt.0, .1, ...): merge them, one header
        let mut text = String::new();
        for k in 0..deck.manifest.mpi_ranks {
            let p = deck.dir.join(format!("exits.txt.{k}"));
            let t = read_text(ctx, &p)?;
            for (i, l) in t.lines().enumerate() {
                if i == 0 && k > 0 && l.starts_with('#') {
                    continue;
                }
                text.push_str(l);
                text.push('\n');
            }
        }
        text
    } else {
        read_text(ctx, &epath)?
    };
    let elines = complete_lines(ctx, &epath, &etext)?;
    if elines.first().map(|l| l.starts_with('#')) != Some(true) {
        return Err(ctx.bad_output(&epath, "missing the massflow/mesh header line"));
    }
    let mut exits = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (i, l) in elines.iter().enumerate().skip(1) {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        let id = f.first().and_then(|s| s.parse::<u64>().ok());
        let t = f
            .get(1)
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|x| x.is_finite());
        let ok = f.len() == 9 && parse_floats(&f[2..].join(" ")).is_some();
        let (Some(id), Some(t), true) = (id, t, ok) else {
            return Err(ctx.bad_output(
                &epath,
                format!(
                    "line {}: expected `id t d x y z vx vy vz`, got {l:?}",
                    i + 1
                ),
            ));
        };
        let Some((_, mass)) = gate.by_id.get(&id) else {
            return Err(ctx.bad_output(
                &epath,
                format!(
                    "line {}: particle {id} was not present at the gate opening",
                    i + 1
                ),
            ));
        };
        if !seen.insert(id) {
            return Err(ctx.bad_output(
                &epath,
                format!("line {}: particle {id} counted twice", i + 1),
            ));
        }
        if t < 0.0
            || t > deck.manifest.discharge_time + deck.manifest.output_interval + deck.manifest.dt
        {
            return Err(ctx.bad_output(
                &epath,
                format!("line {}: exit time {t} outside the run", i + 1),
            ));
        }
        exits.push((map_id(deck, ctx, &epath, id)?, t, *mass));
    }
    let dpath = deck.dir.join("discharge.txt");
    let discharge = parse_discharge(ctx, &dpath, &read_text(ctx, &dpath)?)?;
    let remaining = log
        .lines()
        .filter_map(|l| l.trim().strip_prefix("FRESHDEM_REMAINING "))
        .next_back()
        .and_then(|s| parse_u64_exact(s.trim()));
    match remaining {
        Some(r) if r as usize + exits.len() == gate.order.len() => {}
        Some(r) => {
            return Err(ctx.bad_output(
                &epath,
                format!(
                    "{} particles at the gate opening but {} discharged + {r} remaining (particles lost through the box?)",
                    gate.order.len(),
                    exits.len()
                ),
            ))
        }
        None => return Err(ctx.bad_output(&ctx.log, "no FRESHDEM_REMAINING line in the log")),
    }
    finish(
        deck,
        ctx,
        gate,
        exits,
        discharge,
        &dpath,
        liggghts_timing(&log),
    )
}

/// Common consistency checks and assembly.
fn finish(
    deck: &DeckFiles,
    ctx: &Ctx,
    gate: GateState,
    mut exits: Vec<(u64, f64, f64)>,
    discharge: Vec<(f64, u64, f64)>,
    dpath: &Path,
    timing: (f64, f64, u64),
) -> Result<PeerOutput, PeerError> {
    let last = *discharge.last().unwrap_or(&(0.0, 0, 0.0));
    if discharge.len() < 2 {
        return Err(ctx.bad_output(dpath, "no discharge record after the gate opening"));
    }
    if last.1 as usize != exits.len() {
        return Err(ctx.bad_output(
            dpath,
            format!(
                "the final discharged count is {} but the exit list has {} particles (truncated output?)",
                last.1,
                exits.len()
            ),
        ));
    }
    let msum: f64 = exits.iter().map(|e| e.2).sum();
    if (msum - last.2).abs() > 1e-9 * msum.max(last.2) + 1e-300 {
        return Err(ctx.bad_output(
            dpath,
            format!(
                "final discharged mass {} differs from the sum of exit masses {}",
                last.2, msum
            ),
        ));
    }
    exits.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut packing = Vec::with_capacity(gate.order.len());
    let mut total_mass = 0.0;
    for id in &gate.order {
        let (p, m) = gate.by_id[id];
        total_mass += m;
        packing.push(PeerParticle {
            id: map_id(deck, ctx, dpath, p.id)?,
            ..p
        });
    }
    Ok(PeerOutput {
        exits,
        discharge,
        total_mass,
        particle_count: gate.order.len(),
        steps: timing.2,
        wall_time_settle: timing.0,
        wall_time_discharge: timing.1,
        raw_log: ctx.log.clone(),
        cpu_time: ctx.cpu_time.get(),
        packing_at_gate: packing,
        run_dir: ctx.run_dir.clone(),
    })
}

/// YADE outputs: `gate_state.raw.csv` (id,x,y,z,radius,mass), `exits.raw.csv` (id,t,mass),
/// `discharge.raw.csv` (t,count,mass), `summary.json` ({steps, wall_settle, wall_discharge}).
/// YADE writes scene ids directly.
fn parse_yade(deck: &DeckFiles, ctx: &Ctx) -> Result<PeerOutput, PeerError> {
    let log = read_log(ctx, &ctx.log)?;
    check_markers(ctx, &log)?;
    let gpath = deck.dir.join("gate_state.raw.csv");
    let gtext = read_text(ctx, &gpath)?;
    let glines = complete_lines(ctx, &gpath, &gtext)?;
    if glines.first().map(|l| l.trim()) != Some("id,x,y,z,radius,mass") {
        return Err(ctx.bad_output(&gpath, "expected the header `id,x,y,z,radius,mass`"));
    }
    let mut gate = GateState {
        by_id: HashMap::new(),
        order: Vec::new(),
    };
    for (i, l) in glines.iter().enumerate().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let id = f.first().and_then(|s| s.parse::<u64>().ok());
        let v = (f.len() == 6)
            .then(|| parse_floats(&f[1..].join(" ")))
            .flatten();
        let (Some(id), Some(v)) = (id, v) else {
            return Err(ctx.bad_output(&gpath, format!("line {}: malformed row {l:?}", i + 1)));
        };
        let p = PeerParticle {
            id,
            pos: DVec3::new(v[0], v[1], v[2]),
            radius: v[3],
        };
        if gate.by_id.insert(id, (p, v[4])).is_some() {
            return Err(ctx.bad_output(&gpath, format!("line {}: duplicate id {id}", i + 1)));
        }
        gate.order.push(id);
    }
    let epath = deck.dir.join("exits.raw.csv");
    let etext = read_text(ctx, &epath)?;
    let elines = complete_lines(ctx, &epath, &etext)?;
    if elines.first().map(|l| l.trim()) != Some("id,t,mass") {
        return Err(ctx.bad_output(&epath, "expected the header `id,t,mass`"));
    }
    let mut exits = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (i, l) in elines.iter().enumerate().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let id = f.first().and_then(|s| s.parse::<u64>().ok());
        let v = (f.len() == 3)
            .then(|| parse_floats(&f[1..].join(" ")))
            .flatten();
        let (Some(id), Some(v)) = (id, v) else {
            return Err(ctx.bad_output(&epath, format!("line {}: malformed row {l:?}", i + 1)));
        };
        let Some((_, m)) = gate.by_id.get(&id) else {
            return Err(ctx.bad_output(
                &epath,
                format!(
                    "line {}: particle {id} was not present at the gate opening",
                    i + 1
                ),
            ));
        };
        if !seen.insert(id) {
            return Err(ctx.bad_output(
                &epath,
                format!("line {}: particle {id} counted twice", i + 1),
            ));
        }
        if (m - v[1]).abs() > 1e-12 * m {
            return Err(ctx.bad_output(
                &epath,
                format!(
                    "line {}: mass {} differs from the gate state {}",
                    i + 1,
                    v[1],
                    m
                ),
            ));
        }
        exits.push((id, v[0], v[1]));
    }
    let dpath = deck.dir.join("discharge.raw.csv");
    let discharge = parse_discharge(ctx, &dpath, &read_text(ctx, &dpath)?)?;
    let spath = deck.dir.join("summary.json");
    let stext = read_text(ctx, &spath)?;
    let sj: serde_json::Value = serde_json::from_str(&stext)
        .map_err(|e| ctx.bad_output(&spath, format!("not valid JSON: {e}")))?;
    let num = |k: &str| sj.get(k).and_then(|v| v.as_f64());
    let (Some(steps), Some(ws), Some(wd)) =
        (num("steps"), num("wall_settle"), num("wall_discharge"))
    else {
        return Err(ctx.bad_output(
            &spath,
            "expected numbers steps, wall_settle, wall_discharge",
        ));
    };
    if !deck.manifest.settles && gate.order.len() != deck.manifest.expected_particles {
        return Err(ctx.bad_output(
            &gpath,
            format!(
                "{} particles at the gate opening, the packing has {}",
                gate.order.len(),
                deck.manifest.expected_particles
            ),
        ));
    }
    finish(
        deck,
        ctx,
        gate,
        exits,
        discharge,
        &dpath,
        (ws, wd, steps as u64),
    )
}

#[cfg(test)]
mod tests {
    use super::exited_cpu_time;
    use std::process::{Child, Command};

    /// Polls until `child` has exited, then reaps it: its CPU seconds and its exit code.
    fn cpu_then_reap(child: &mut Child) -> (f64, Option<i32>) {
        loop {
            if let Some(cpu) = exited_cpu_time(child.id()).unwrap() {
                // still a zombie for its parent to reap
                return (cpu, child.wait().unwrap().code());
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    #[test]
    fn a_childs_cpu_time_is_its_own_and_it_is_still_reaped() {
        let sh = |script: &str| Command::new("sh").args(["-c", script]).spawn().unwrap();
        let mut busy = sh("i=0; while [ $i -lt 300000 ]; do i=$((i+1)); done; exit 3");
        let mut idle = sh("sleep 1; exit 4");
        assert_eq!(exited_cpu_time(idle.id()).unwrap(), None, "still running");
        let (busy_cpu, busy_code) = cpu_then_reap(&mut busy);
        // the idle child ends after the busy one was reaped: a difference of
        // getrusage(RUSAGE_CHILDREN) over its run would include the busy child's time
        let (idle_cpu, idle_code) = cpu_then_reap(&mut idle);
        assert_eq!((busy_code, idle_code), (Some(3), Some(4)));
        assert!(busy_cpu > 0.0, "{busy_cpu}");
        assert!(idle_cpu < 0.5 * busy_cpu, "{idle_cpu} against {busy_cpu}");
    }
}
