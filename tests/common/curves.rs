//! Discharge-curve statistics shared by the peer funnel tests.

use freshdem::io::results::ExitRecord;

/// Time at which the discharged mass first reaches `frac` of `total` (s; infinite if never).
pub fn time_to(exits: &[ExitRecord], total: f64, frac: f64) -> f64 {
    let mut e: Vec<&ExitRecord> = exits.iter().collect();
    e.sort_by(|a, b| a.time.total_cmp(&b.time));
    let mut m = 0.0;
    for x in e {
        m += x.mass;
        if m >= frac * total {
            return x.time;
        }
    }
    f64::INFINITY
}

/// Discharged mass fraction at each time of `ts` (s after the gate opening).
pub fn curve(exits: &[ExitRecord], total: f64, ts: &[f64]) -> Vec<f64> {
    ts.iter()
        .map(|&t| {
            exits
                .iter()
                .filter(|e| e.time <= t)
                .map(|e| e.mass)
                .sum::<f64>()
                / total
        })
        .collect()
}

/// Mean and sample standard deviation (n - 1).
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

/// Root mean square.
pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}
