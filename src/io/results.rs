//! The engine-agnostic result of a discharge: per-particle exit times, the sampled discharge
//! curve and the summary. Native and peer runs write exactly these files, so everything
//! downstream is the same whichever engine ran.
//!
//! - `exits.csv`: `id,time,mass` — each discharged particle, time since the gate opened (s).
//! - `discharge.csv`: `time,particles_passed,mass_passed,mass_fraction` every output interval.
//! - `summary.json`: [`Summary`].

use super::atomic::write_atomic;
use super::IoError;
use crate::analysis::curves::{fraction_times_from_exits, mean_flow_rate};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One discharged particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExitRecord {
    pub id: u64,
    /// Time since the gate opened (s).
    pub time: f64,
    /// kg
    pub mass: f64,
}

/// One row of `discharge.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub time: f64,
    pub particles: u64,
    pub mass: f64,
    pub fraction: f64,
}

/// How a discharge ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Every particle passed.
    Empty,
    /// Nothing passed for `time.stall_time`: the funnel is blocked, some mass retained.
    Blocked,
    /// The discharge time limit was reached while still flowing.
    TimeLimit,
}

/// Wall time and throughput of one phase.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseCost {
    pub steps: u64,
    pub wall_time_s: f64,
    /// Sum over steps of the particles present, divided by the wall time.
    pub particle_steps_per_s: f64,
    /// Neighbour-list rebuilds in the phase (native engine; 0 when not known).
    #[serde(default)]
    pub neighbour_rebuilds: u64,
    /// How many of them were partial (only the pairs of the spheres that moved scanned again;
    /// native engine; 0 when not known).
    #[serde(default)]
    pub partial_neighbour_rebuilds: u64,
    /// CPU time of the phase (s): the engine thread's for native, the peer process's for peers
    /// (0 when not measured). Unlike wall time it does not grow when other jobs share the
    /// machine, so costs compare across runs.
    #[serde(default)]
    pub cpu_time_s: f64,
}

impl PhaseCost {
    /// Particle-steps per second of CPU time (0 when CPU time was not measured).
    pub fn particle_steps_per_cpu_s(&self) -> f64 {
        if self.cpu_time_s > 0.0 && self.wall_time_s > 0.0 {
            self.particle_steps_per_s * self.wall_time_s / self.cpu_time_s
        } else {
            0.0
        }
    }
}

/// CPU time consumed so far by the calling thread (s).
pub fn thread_cpu_time() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if r == 0 {
        ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
    } else {
        0.0
    }
}

/// CPU time (user + system) of all terminated, waited-for child processes so far (s).
pub fn children_cpu_time() -> f64 {
    // SAFETY: getrusage writes into the struct we own.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    if r == 0 {
        let t = |v: libc::timeval| v.tv_sec as f64 + 1e-6 * v.tv_usec as f64;
        t(u.ru_utime) + t(u.ru_stime)
    } else {
        0.0
    }
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub engine: String,
    pub engine_version: String,
    pub scene: String,
    pub scene_hash: String,
    pub seed: u64,
    pub particle_count: usize,
    pub total_mass_kg: f64,
    pub outcome: Outcome,
    pub retained_mass_kg: f64,
    pub t10_s: Option<f64>,
    pub t50_s: Option<f64>,
    pub t90_s: Option<f64>,
    pub t95_s: Option<f64>,
    /// Mean mass flow rate between 10% and 90% passed (kg/s).
    pub mean_flow_rate_kg_s: Option<f64>,
    pub dt_s: f64,
    pub rayleigh_step_s: f64,
    pub dt_fraction_of_rayleigh: f64,
    pub fill: Option<PhaseCost>,
    pub settle: Option<PhaseCost>,
    pub discharge: PhaseCost,
    pub threads: usize,
    /// Native runs: the code of the particle–particle contacts ("scalar" or "avx512").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pair_kernel: Option<String>,
    pub freshdem_version: String,
    /// The aging state applied at the gate opening (scenes with aging effects).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aging: Option<serde_json::Value>,
}

/// Fractions reported as t10, t50, t90, t95.
pub const REPORTED_FRACTIONS: [f64; 4] = [0.10, 0.50, 0.90, 0.95];

/// Discharge-time metrics from exit records: (t10, t50, t90, t95) and the mean flow rate.
pub fn metrics(exits: &[ExitRecord], total_mass: f64) -> ([Option<f64>; 4], Option<f64>) {
    let t: Vec<f64> = exits.iter().map(|e| e.time).collect();
    let m: Vec<f64> = exits.iter().map(|e| e.mass).collect();
    let f = fraction_times_from_exits(&t, &m, total_mass, &REPORTED_FRACTIONS)
        .unwrap_or_else(|_| vec![None; 4]);
    let rate = mean_flow_rate(&t, &m, total_mass, 0.1, 0.9).ok().flatten();
    ([f[0], f[1], f[2], f[3]], rate)
}

/// Samples the discharge every `interval` from 0 to `end` (inclusive of the last full
/// interval): particles and mass with exit time <= t.
pub fn sample_curve(exits: &[ExitRecord], total_mass: f64, interval: f64, end: f64) -> Vec<Sample> {
    let mut times: Vec<(f64, f64)> = exits.iter().map(|e| (e.time, e.mass)).collect();
    times.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = (end / interval).floor() as usize;
    let mut out = Vec::with_capacity(n + 1);
    let (mut k, mut count, mut mass) = (0usize, 0u64, 0.0);
    for s in 0..=n {
        let t = s as f64 * interval;
        while k < times.len() && times[k].0 <= t {
            count += 1;
            mass += times[k].1;
            k += 1;
        }
        out.push(Sample {
            time: t,
            particles: count,
            mass,
            fraction: if total_mass > 0.0 {
                mass / total_mass
            } else {
                0.0
            },
        });
    }
    out
}

pub fn write_exits(path: &Path, exits: &[ExitRecord]) -> Result<(), IoError> {
    let mut s = String::from("id,time,mass\n");
    for e in exits {
        let _ = writeln!(s, "{},{},{}", e.id, e.time, e.mass);
    }
    write_atomic(path, s.as_bytes())
}

pub fn write_discharge(path: &Path, samples: &[Sample]) -> Result<(), IoError> {
    let mut s = String::from("time,particles_passed,mass_passed,mass_fraction\n");
    for r in samples {
        let _ = writeln!(s, "{},{},{},{}", r.time, r.particles, r.mass, r.fraction);
    }
    write_atomic(path, s.as_bytes())
}

pub fn write_summary(path: &Path, summary: &Summary) -> Result<(), IoError> {
    let json = serde_json::to_string_pretty(summary).map_err(|e| IoError::Format {
        path: path.to_path_buf(),
        line: 0,
        message: e.to_string(),
    })?;
    write_atomic(path, json.as_bytes())
}

pub fn read_summary(path: &Path) -> Result<Summary, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::os(path, e))?;
    serde_json::from_str(&text).map_err(|e| IoError::Format {
        path: path.to_path_buf(),
        line: e.line(),
        message: format!("not a freshdem summary: {e}"),
    })
}

/// Reads `exits.csv`.
pub fn read_exits(path: &Path) -> Result<Vec<ExitRecord>, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::os(path, e))?;
    let err = |line: usize, message: String| IoError::Format {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == "id,time,mass" => {}
        _ => return Err(err(1, "expected the header 'id,time,mass'".into())),
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed = (f.len() == 3).then(|| {
            (
                f[0].parse::<u64>(),
                f[1].parse::<f64>(),
                f[2].parse::<f64>(),
            )
        });
        match parsed {
            Some((Ok(id), Ok(time), Ok(mass)))
                if time.is_finite() && mass.is_finite() && mass > 0.0 =>
            {
                out.push(ExitRecord { id, time, mass })
            }
            _ => {
                return Err(err(
                    i + 1,
                    format!("expected 'id,time,mass' with a positive mass, found '{line}'"),
                ))
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_counts_exits_up_to_each_sample() {
        let ex = [
            ExitRecord {
                id: 1,
                time: 0.005,
                mass: 1.0,
            },
            ExitRecord {
                id: 2,
                time: 0.01,
                mass: 1.0,
            },
            ExitRecord {
                id: 3,
                time: 0.025,
                mass: 2.0,
            },
        ];
        let c = sample_curve(&ex, 4.0, 0.01, 0.03);
        assert_eq!(c.len(), 4);
        assert_eq!(c[0].particles, 0);
        assert_eq!(c[1].particles, 2);
        assert_eq!(c[2].particles, 2);
        assert_eq!(c[3].particles, 3);
        assert_eq!(c[3].fraction, 1.0);
        let (t, _) = metrics(&ex, 4.0);
        // 50% = 2 kg reached by the second exit at 0.01 s
        assert_eq!(t[1], Some(0.01));
    }
}
