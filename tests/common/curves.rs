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

/// Two-sided Student-t factor: a difference of zero mean exceeds `factor` times an sd
/// estimated with `dof` degrees of freedom (from dof + 1 runs) with probability `alpha`
/// (the quantile t_dof(1 - alpha / 2)). With 5 runs (4 degrees of freedom) 3 sd is exceeded
/// about 4% of the time, not 0.3%: what a tolerance of "3 sd" from a handful of runs means.
pub fn t_factor(alpha: f64, dof: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, dof)
        .expect("dof > 0")
        .inverse_cdf(1.0 - alpha / 2.0)
}

/// Tolerance of the mean over `n` packings of paired differences (a peer's run and native's
/// on the same packing): `factor` times the larger of sqrt(2) `sd_fill` (two independent
/// draws of the fill scatter) and `pair_rms` (the drift of two valid runs of one packing),
/// over sqrt(n).
pub fn mean_tolerance(factor: f64, sd_fill: f64, pair_rms: f64, n: usize) -> f64 {
    factor * (2f64.sqrt() * sd_fill).max(pair_rms) / (n as f64).sqrt()
}

/// The discharge curve's mean over its sample times (the discharged fraction averaged over
/// the window; a difference of it is the curve difference in one number).
pub fn time_mean(c: &[f64]) -> f64 {
    c.iter().sum::<f64>() / c.len() as f64
}

/// Asserts that the mean over packings of each set of paired differences (peer - native) lies
/// within its tolerance: `checks` holds (what, the differences, tolerance).
pub fn assert_means_within(peer: &str, checks: &[(&str, &[f64], f64)]) {
    for (what, d, tol) in checks {
        let m = d.iter().sum::<f64>() / d.len() as f64;
        assert!(
            m.abs() <= *tol,
            "{peer} - native, {what}: mean difference {m} of {d:?} (tolerance {tol})"
        );
    }
}
