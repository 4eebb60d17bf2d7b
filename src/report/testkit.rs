//! Synthetic runs with known answers, for tests and examples.
//!
//! [`uniform_run`]: `n` particles of equal mass `total_mass / n` leaving at
//! t_i = duration · i / n (i = 1..n). Hence exactly: t_f = duration · ⌈f n⌉ / n (so
//! t95 = 0.95 · duration for n = 100·k), and the 10–90 % mean flow rate is
//! 0.8 M / (t90 − t10) = M / duration.

use crate::io::results::{metrics, ExitRecord, Outcome, PhaseCost, Summary};
use crate::report::model::RunRecord;

/// A fully discharged run (see the module docs) with a nominal cost: `steps` discharge
/// steps over `wall_time_s`.
pub fn uniform_run(
    engine: &str,
    seed: u64,
    duration: f64,
    n: usize,
    total_mass: f64,
    wall_time_s: f64,
) -> RunRecord {
    let m = total_mass / n as f64;
    let exits: Vec<ExitRecord> = (1..=n)
        .map(|i| ExitRecord {
            id: i as u64,
            time: duration * i as f64 / n as f64,
            mass: m,
        })
        .collect();
    run_from_exits(engine, seed, exits, total_mass, Outcome::Empty, wall_time_s)
}

/// A run with the given exits; the summary's metrics come from
/// `crate::io::results::metrics`, as the engines write them.
pub fn run_from_exits(
    engine: &str,
    seed: u64,
    exits: Vec<ExitRecord>,
    total_mass: f64,
    outcome: Outcome,
    wall_time_s: f64,
) -> RunRecord {
    let (t, rate) = metrics(&exits, total_mass);
    let passed: f64 = exits.iter().map(|e| e.mass).sum();
    let steps = 100_000u64;
    let summary = Summary {
        engine: engine.into(),
        engine_version: "test".into(),
        scene: "synthetic".into(),
        scene_hash: "0".into(),
        seed,
        particle_count: exits.len(),
        total_mass_kg: total_mass,
        outcome,
        retained_mass_kg: (total_mass - passed).max(0.0),
        t10_s: t[0],
        t50_s: t[1],
        t90_s: t[2],
        t95_s: t[3],
        mean_flow_rate_kg_s: rate,
        dt_s: 1e-5,
        rayleigh_step_s: 5e-5,
        dt_fraction_of_rayleigh: 0.2,
        fill: None,
        settle: Some(PhaseCost {
            steps: steps / 2,
            wall_time_s: 0.5 * wall_time_s,
            particle_steps_per_s: exits.len() as f64 * (steps / 2) as f64 / (0.5 * wall_time_s),
            neighbour_rebuilds: 0,
            partial_neighbour_rebuilds: 0,
            cpu_time_s: 0.0,
        }),
        discharge: PhaseCost {
            steps,
            wall_time_s,
            particle_steps_per_s: exits.len() as f64 * steps as f64 / wall_time_s,
            neighbour_rebuilds: 0,
            partial_neighbour_rebuilds: 0,
            cpu_time_s: 0.0,
        },
        threads: 1,
        pair_kernel: None,
        freshdem_version: crate::VERSION.into(),
        aging: None,
    };
    RunRecord {
        engine: engine.into(),
        seed,
        summary,
        exits,
        total_mass,
    }
}

/// Checks that `s` is XML-ish well formed: every `<name ...>` is closed by `</name>` in
/// nesting order (self-closing `<.../>`, `<!...>` and `<?...?>` are skipped), and no
/// bare `<` / `&` appears in text. Returns the first problem with its byte offset.
pub fn check_xml_balanced(s: &str) -> Result<(), String> {
    let mut stack: Vec<String> = Vec::new();
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'<' => {
                let end = s[i..]
                    .find('>')
                    .map(|k| i + k)
                    .ok_or_else(|| format!("byte {i}: '<' without '>'"))?;
                let tag = &s[i + 1..end];
                if tag.starts_with('!') || tag.starts_with('?') || tag.ends_with('/') {
                    // declaration, processing instruction or self-closing
                } else if let Some(name) = tag.strip_prefix('/') {
                    match stack.pop() {
                        Some(open) if open == name.trim() => {}
                        other => {
                            return Err(format!("byte {i}: </{name}> closes {other:?}"));
                        }
                    }
                } else {
                    let name: String = tag.chars().take_while(|c| !c.is_whitespace()).collect();
                    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric()) {
                        return Err(format!("byte {i}: bad tag '<{tag}>'"));
                    }
                    // HTML void elements have no closing tag.
                    if !matches!(name.as_str(), "meta" | "br" | "hr" | "img" | "link") {
                        stack.push(name);
                    }
                }
                i = end + 1;
            }
            b'&' => {
                let semi = s[i..].find(';').map(|k| i + k);
                match semi {
                    Some(e)
                        if e - i <= 8
                            && s[i + 1..e]
                                .chars()
                                .all(|c| c.is_ascii_alphanumeric() || c == '#') =>
                    {
                        i = e + 1
                    }
                    _ => return Err(format!("byte {i}: bare '&'")),
                }
            }
            _ => i += 1,
        }
    }
    match stack.pop() {
        None => Ok(()),
        Some(open) => Err(format!("<{open}> never closed")),
    }
}
