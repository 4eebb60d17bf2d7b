//! `freshdem bench`: the table it writes (a benchmark prints figures; nothing here checks a
//! speed), with LIGGGHTS serial and as an MPI job of 2 ranks on the identical packing, and its
//! argument errors.

mod common;

use common::peers::peer_available;
use freshdem::peers::Engine;
use std::process::Command;

/// `freshdem bench` on the small funnel with `args`.
fn bench_cmd(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_freshdem"));
    c.args(["bench", "reference_inputs/vfunnel_small.toml"])
        .args(args);
    c
}

fn bench(args: &[&str]) -> std::process::Output {
    bench_cmd(args).output().unwrap()
}

/// The native engine alone, scalar kernel, on fills of `sizes` settled for 0.01 s; its stdout.
fn native_scalar_bench(sizes: &str, steps: &str) -> String {
    let r = bench(&[
        "--sizes",
        sizes,
        "--steps",
        steps,
        "--settle",
        "0.01",
        "--kernels",
        "scalar",
        "--peers",
        "",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    String::from_utf8_lossy(&r.stdout).into_owned()
}

/// The cells of the table row whose engine column is `engine`.
fn row<'a>(table: &'a str, engine: &str) -> Vec<&'a str> {
    table
        .lines()
        .map(|l| l.split('|').map(str::trim).collect::<Vec<_>>())
        .find(|c| c.len() > 4 && c[4] == engine)
        .unwrap_or_else(|| panic!("no row `{engine}` in\n{table}"))
}

fn positive(cell: &str) -> f64 {
    let v: f64 = cell
        .parse()
        .unwrap_or_else(|_| panic!("`{cell}` is not a number"));
    assert!(
        v.is_finite() && v > 0.0,
        "`{cell}` is not a positive figure"
    );
    v
}

/// The scalar kernel against LIGGGHTS with `extra` arguments. The small funnel refined to 4000
/// spheres: over 1000 steps (or 4 or 16 times that, if the start-up outweighs them) it keeps
/// its spheres, where 300 spheres of 2.5 mm leave it within 0.2 s and leave a timed part
/// within the start-up's scatter.
fn scalar_against_liggghts(extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "--sizes",
        "4000",
        "--steps",
        "1000",
        "--settle",
        "0.01",
        "--kernels",
        "scalar",
        "--peers",
        "liggghts",
    ];
    args.extend_from_slice(extra);
    bench(&args)
}

#[test]
fn table_has_native_liggghts_and_its_mpi_job() {
    if !peer_available(Engine::Liggghts) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench.md");
    let r = scalar_against_liggghts(&["--mpi", "1,2", "--out", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let table = std::fs::read_to_string(&out).unwrap();
    assert!(
        table.contains("--peers liggghts --mpi 1,2`"),
        "the table names the command that reproduces it:\n{table}"
    );
    // columns: 1 N, 4 engine, 5/6 CPU, 7/8 ratio, 9/10 wall, 11 speed-up over 1 rank
    let native = row(&table, "native (1 thread, scalar)");
    let serial = row(&table, "liggghts");
    let mpi = row(&table, "liggghts (2 MPI ranks)");
    for r in [&native, &serial, &mpi] {
        assert_eq!(r[1], "4000");
        for c in [5, 6, 9, 10] {
            positive(r[c]);
        }
    }
    for r in [&serial, &mpi] {
        for c in [7, 8] {
            // the ratio printed is the native CPU figure over the peer's
            let want = positive(native[c - 2]) / positive(r[c - 2]);
            let got = positive(r[c]);
            assert!((got - want).abs() <= 0.006 * want + 0.005, "{r:?}");
        }
    }
    let (settle, discharge) = mpi[11].split_once(" / ").expect("a / b");
    assert!(
        (positive(settle) - positive(mpi[9]) / positive(serial[9])).abs() < 0.01,
        "settle speed-up over 1 rank: {mpi:?} against {serial:?}"
    );
    positive(discharge);
    assert_eq!(serial[11], "-", "the serial run has no speed-up of its own");
}

/// With two sizes the table ends with each native row's figures over the smaller size's.
#[test]
fn two_sizes_give_the_ratio_to_the_smaller() {
    let out = native_scalar_bench("300,600", "200");
    let (table, scaling) = out
        .split_once("Against N = 300")
        .unwrap_or_else(|| panic!("no ratio to N = 300 in\n{out}"));
    // the row of size `n` and engine `engine` (in column `col`) of table `t`
    let cells = |t: &str, n: &str, col: usize, engine: &str| -> Vec<String> {
        t.lines()
            .map(|l| {
                l.split('|')
                    .map(|c| c.trim().to_string())
                    .collect::<Vec<_>>()
            })
            .find(|c| c.len() > col && c[1] == n && c[col] == engine)
            .unwrap_or_else(|| panic!("no row {n} `{engine}` in\n{t}"))
    };
    let engine = "native (1 thread, scalar)";
    let (small, large) = (
        cells(table, "300", 4, engine),
        cells(table, "600", 4, engine),
    );
    let ratio = cells(scaling, "600", 2, engine);
    for (c, col) in [(5, 3), (6, 4)] {
        let want = positive(&large[c]) / positive(&small[c]);
        let got = positive(&ratio[col]);
        assert!(
            (got - want).abs() <= 0.006 * want + 0.005,
            "{ratio:?}: want {want}"
        );
    }
    // the fastest one-thread row is also timed against N = 300 in alternation: the ratio
    // of the totals, then the blocks' mean and interval (none over 200 steps: two pairs of
    // chunks make no whole block of four)
    for col in [5, 6] {
        let (whole, blocks) = ratio[col]
            .split_once(' ')
            .unwrap_or_else(|| panic!("{ratio:?}: no alternated ratio in column {col}"));
        positive(whole);
        assert_eq!(blocks, "(fewer than two whole blocks)", "{ratio:?}");
    }
    let stripped = cells(
        scaling,
        "600",
        2,
        "native (1 thread, scalar, optional effect stages compiled out)",
    );
    assert_eq!(&stripped[5..7], ["-", "-"], "{stripped:?}");
}

/// Over enough steps for whole blocks (1600: four blocks of four chunk pairs), the alternated
/// size ratio gives the blocks' mean with its interval around it.
#[test]
fn the_size_ratio_in_alternation_has_an_interval() {
    let out = native_scalar_bench("300,600", "1600");
    let (_, scaling) = out.split_once("Against N = 300").unwrap();
    let line = scaling
        .lines()
        .find(|l| l.starts_with("| 600 | native (1 thread, scalar) |"))
        .unwrap_or_else(|| panic!("no alternated row in\n{scaling}"));
    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
    for cell in &cells[5..7] {
        // "0.74 (0.741, 0.702–0.780)"
        let (whole, rest) = cell.split_once(" (").expect("ratio (blocks)");
        let (mean, range) = rest
            .trim_end_matches(')')
            .split_once(", ")
            .expect("mean, lo–hi");
        let (lo, hi) = range.split_once('–').expect("lo–hi");
        positive(whole);
        let (mean, lo, hi) = (positive(mean), positive(lo), positive(hi));
        assert!(lo <= mean && mean <= hi, "{cell}");
    }
}

/// `--rounds 2`: the native engine and LIGGGHTS timed one after the other twice; the note
/// gives native / LIGGGHTS per round and their mean with its interval.
#[test]
fn rounds_give_the_peer_ratio_per_round_and_its_mean() {
    if !peer_available(Engine::Liggghts) {
        return;
    }
    let r = scalar_against_liggghts(&["--rounds", "2"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(out.contains("--peers liggghts --rounds 2`"), "{out}");
    let note = out
        .lines()
        .find(|l| l.starts_with("liggghts at N = 4000, in 2 rounds"))
        .unwrap_or_else(|| panic!("no note of the rounds in\n{out}"));
    for phase in ["settle ", "discharge "] {
        // "settle 5.12 (95% interval 4.80–5.44; rounds 5.00, 5.24)"
        let (_, rest) = note.split_once(phase).unwrap_or_else(|| panic!("{note}"));
        let (mean, rest) = rest.split_once(" (95% interval ").expect("mean (interval");
        let (range, rest) = rest.split_once("; rounds ").expect("interval; rounds");
        let (lo, hi) = range.split_once('–').expect("lo–hi");
        let each: Vec<f64> = rest
            .split(')')
            .next()
            .unwrap()
            .split(", ")
            .map(positive)
            .collect();
        assert_eq!(each.len(), 2, "{note}");
        // two rounds leave one degree of freedom: the interval may reach below zero
        let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
        let mean = positive(mean);
        // each figure rounded to two decimals
        assert!((mean - (each[0] + each[1]) / 2.0).abs() <= 0.011, "{note}");
        assert!(lo <= mean && mean <= hi, "{note}");
    }
}

/// `freshdem bench args` fails with a message naming each of `wants`.
fn refused(args: &[&str], wants: &[&str]) {
    let r = bench(args);
    assert!(!r.status.success(), "{args:?} ran");
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(wants.iter().all(|w| e.contains(w)), "{args:?}: {e}");
}

#[test]
fn bad_rank_and_round_counts_are_refused() {
    refused(&["--peers", "liggghts", "--mpi", "0"], &["--mpi", ">= 1"]);
    refused(
        &["--peers", "yade", "--mpi", "1,2"],
        &["--mpi", "only LIGGGHTS"],
    );
    refused(&["--peers", "", "--rounds", "0"], &["--rounds", ">= 1"]);
    refused(
        &["--peers", "", "--rounds", "3"],
        &["--rounds 3", "expected a peer"],
    );
}

/// A peer whose start-up (here a LIGGGHTS behind a 1 s sleep) outweighs the run of `--steps`
/// steps is timed again over 4, 16, ... times the steps, and the table says so. The small
/// funnel refined to 4000 spheres (dt 1.7e-5 s) keeps its spheres over the longest of these
/// runs (12,800 steps, 0.22 s), so each longer run has about four times the work; its own 300
/// spheres leave it within about 0.2 s, after which longer runs add no work.
#[test]
fn a_start_up_longer_than_the_run_is_timed_over_more_steps() {
    if !peer_available(Engine::Liggghts) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let real = freshdem::peers::runner::resolve_executable(Engine::Liggghts).unwrap();
    let slow = dir.path().join("slow_liggghts");
    std::fs::write(
        &slow,
        format!("#!/bin/sh\nsleep 1\nexec '{}' \"$@\"\n", real.display()),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(&slow, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = dir.path().join("bench.md");
    let r = bench_cmd(&["--sizes", "4000", "--steps", "200", "--settle", "0.01"])
        .args(["--kernels", "scalar", "--peers", "liggghts", "--out"])
        .arg(&out)
        .env("FRESHDEM_LIGGGHTS", &slow)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let table = std::fs::read_to_string(&out).unwrap();
    let note = table
        .lines()
        .find(|l| l.starts_with("liggghts at N = 4000: its start-up outweighed"))
        .unwrap_or_else(|| panic!("no note on the longer runs in\n{table}"));
    let steps: Vec<u64> = note
        .split_whitespace()
        .filter_map(|w| w.trim_matches(|c: char| !c.is_ascii_digit()).parse().ok())
        .collect();
    // N, --steps, then the settle's and the discharge's steps: 200 times 4, 16 or 64 (200
    // steps of 4000 spheres take LIGGGHTS about 0.3 s, well under the 1.4-1.9 s start-up; 3200
    // steps about 4 s, clear of the start-up's scatter on a loaded machine)
    assert_eq!(steps[..2], [4000, 200], "{note}");
    for s in &steps[2..] {
        assert!([800, 3200, 12_800].contains(s), "{note}");
    }
    assert!(
        !table.contains("timed part stayed shorter than the start-up"),
        "the longer runs outgrew the start-up:\n{table}"
    );
    let serial = row(&table, "liggghts");
    for c in [5, 6, 9, 10] {
        positive(serial[c]);
    }
}

/// The note of the blocks of the ratio of row `engine` at N = `n`: for the settle and the
/// discharge, the mean of the blocks' ratios, its 95% interval and the number of blocks.
fn blocks_note(out: &str, engine: &str, n: usize) -> [(f64, f64, f64, f64); 2] {
    let head = format!("{engine} at N = {n}: the ratio per block of 4 chunk pairs");
    let note = out
        .lines()
        .find(|l| l.starts_with(&head))
        .unwrap_or_else(|| panic!("no note `{head}` in\n{out}"));
    ["settle ", "discharge "].map(|phase| {
        let rest = &note[note
            .find(phase)
            .unwrap_or_else(|| panic!("{phase}in {note}"))..];
        // "<phase><mean> (95% interval <lo>–<hi>, <n> blocks)", lo negative on a wide interval
        let nums: Vec<f64> = rest[phase.len()..]
            .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
            .filter(|s| !s.is_empty())
            .take(5)
            .map(|s| s.parse().unwrap_or_else(|_| panic!("{s} in {note}")))
            .collect();
        assert_eq!(nums[1], 95.0, "{note}");
        (nums[0], nums[2], nums[3], nums[4])
    })
}

/// A ratio timed in alternation comes with a note of its blocks: the mean of the blocks' ratios
/// inside its 95% interval, over every whole block of four chunk pairs (1600 steps: four).
#[test]
fn an_alternated_ratio_gives_its_blocks_interval() {
    let out = native_scalar_bench("300", "1600");
    let engine = "native (1 thread, scalar, optional effect stages compiled out)";
    for (mean, lo, hi, blocks) in blocks_note(&out, engine, 300) {
        assert!(lo <= mean && mean <= hi && mean > 0.0, "{out}");
        assert_eq!(blocks, 4.0, "{out}");
    }
}

/// Two threads are timed against one thread of the same kernel in alternation, on wall time:
/// the row's ratio columns give the speed-up over the whole phases, its note the blocks'.
#[test]
fn two_threads_are_timed_against_one_in_alternation() {
    let r = bench(&[
        "--sizes",
        "300",
        "--steps",
        "1600",
        "--settle",
        "0.01",
        "--threads",
        "1,2",
        "--kernels",
        "scalar",
        "--peers",
        "",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = String::from_utf8_lossy(&r.stdout);
    let engine = "native (2 threads, scalar)";
    let cells = row(&out, engine);
    let notes = blocks_note(&out, engine, 300);
    for ((mean, lo, hi, blocks), col) in notes.into_iter().zip([7, 8]) {
        positive(cells[col]);
        assert!(lo <= mean && mean <= hi && mean > 0.0, "{out}");
        assert_eq!(blocks, 4.0, "{out}");
    }
    assert_eq!(
        row(&out, "native (1 thread, scalar)")[7],
        "-",
        "one thread on the scalar kernel has no ratio of its own"
    );
}

/// `--control` times the fastest one-thread world against an identical one in alternation: a
/// row of its own whose ratio columns and blocks note read what the alternation gives with
/// nothing to tell apart, and the command line in the header names the flag.
#[test]
fn a_control_times_the_step_against_an_identical_world() {
    let r = bench(&[
        "--sizes",
        "300",
        "--steps",
        "1600",
        "--settle",
        "0.01",
        "--kernels",
        "scalar",
        "--peers",
        "",
        "--control",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(out.contains(" --control` ("), "{out}");
    let engine = "native (1 thread, scalar, control: against an identical world)";
    let cells = row(&out, engine);
    for col in [5, 6, 7, 8] {
        positive(cells[col]);
    }
    for (mean, lo, hi, blocks) in blocks_note(&out, engine, 300) {
        assert!(lo <= mean && mean <= hi && mean > 0.0, "{out}");
        assert_eq!(blocks, 4.0, "{out}");
    }
}
