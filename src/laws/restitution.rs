//! From a coefficient of restitution to the damping constant of a contact law, so that an
//! isolated impact rebounds with exactly that restitution.
//!
//! Both normal laws use LIGGGHTS' damping form: gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*)
//! (Hertz) or gamma_n = -2 beta sqrt(k_n m*) (linear). LIGGGHTS computes beta from e with
//! beta = ln e / sqrt(ln^2 e + pi^2), which is exact only for the linear spring without the
//! attraction clamp; for the Hertz spring it gives a restitution up to 0.12 too high at e = 0.2
//! (measured in `tests/impact_benchmarks.rs`, see also Thornton, Cummins & Cleary 2013, Powder
//! Technol. 233:30). So beta is found here by solving the impact itself.
//!
//! In the scaled variables delta = L x, t = T tau, the Hertz impact is
//! x'' = -(x^{3/2} + sqrt(5) b x^{1/4} x'),   b = -beta,   x(0) = 0, x'(0) = 1,
//! (the linear one x'' = -(x + 2 b x')), independent of the impact speed; with the clamp the
//! bracket is replaced by max(0, bracket). e(b) = -x'(tau_end) is decreasing in b; we invert it
//! by bisection. To give a peer the same damping, pass it the restitution
//! e_L = exp(pi beta / sqrt(1 - beta^2)), which its own formula maps back to beta
//! ([`liggghts_restitution`]).

use crate::scene::NormalKind;

/// Restitution of the scaled impact with damping constant `b >= 0`.
pub fn restitution_of(law: NormalKind, b: f64, clamp: bool) -> f64 {
    let s5 = 5f64.sqrt();
    let accel = |x: f64, v: f64| -> f64 {
        let xp = x.max(0.0);
        let f = match law {
            NormalKind::HertzMindlin => {
                let q = xp.sqrt();
                xp * q + s5 * b * q.sqrt() * v
            }
            NormalKind::Linear => xp + 2.0 * b * v,
        };
        if clamp {
            -f.max(0.0)
        } else {
            -f
        }
    };
    // RK4 in tau; the contact lasts about 3.2 scaled units for Hertz, pi for linear
    let h = 2e-4;
    let (mut x, mut v) = (0.0f64, 1.0f64);
    for _ in 0..200_000 {
        let (k1x, k1v) = (v, accel(x, v));
        let (k2x, k2v) = (
            v + 0.5 * h * k1v,
            accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * h * k2v,
            accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v),
        );
        let (k4x, k4v) = (v + h * k3v, accel(x + h * k3x, v + h * k3v));
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if xn <= 0.0 {
            // interpolate the exit velocity at x = 0
            let s = x / (x - xn);
            return -(v + s * (vn - v));
        }
        if vn >= 0.0 && xn > 0.0 && clamp && accel(xn, vn) == 0.0 && vn.abs() < 1e-12 {
            // stuck with zero force and zero speed: fully damped
            return 0.0;
        }
        x = xn;
        v = vn;
    }
    0.0
}

/// beta (<= 0) such that `law` with the attraction clamp `clamp` rebounds with restitution `e`.
/// Results are memoised: a scene asks for the same few values many times.
pub fn beta_for_restitution(law: NormalKind, e: f64, clamp: bool) -> f64 {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type Memo = Mutex<HashMap<(u8, u64, bool), f64>>;
    static MEMO: OnceLock<Memo> = OnceLock::new();
    let key = (law as u8, e.to_bits(), clamp);
    let memo = MEMO.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(b) = memo.lock().ok().and_then(|m| m.get(&key).copied()) {
        return b;
    }
    let b = solve_beta(law, e, clamp);
    if let Ok(mut m) = memo.lock() {
        m.insert(key, b);
    }
    b
}

fn solve_beta(law: NormalKind, e: f64, clamp: bool) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut bracketed = restitution_of(law, hi, clamp) <= e;
    while !bracketed && hi < 1e3 {
        hi *= 2.0;
        bracketed = restitution_of(law, hi, clamp) <= e;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        // e(lo) > e >= e(hi): once lo and hi are adjacent floats, mid is one of them and no
        // later round changes either (each impact costs about 1 ms)
        if bracketed && (mid == lo || mid == hi) {
            break;
        }
        if restitution_of(law, mid, clamp) > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    -0.5 * (lo + hi)
}

/// The restitution a LIGGGHTS deck must be given so that LIGGGHTS' own mapping
/// beta = ln e / sqrt(ln^2 e + pi^2) returns `beta`.
pub fn liggghts_restitution(beta: f64) -> f64 {
    if beta >= 0.0 {
        1.0
    } else {
        (std::f64::consts::PI * beta / (1.0 - beta * beta).sqrt()).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::beta_from_restitution;

    #[test]
    fn linear_without_clamp_matches_the_closed_form() {
        // the closed form is exact for the linear oscillator: checks the solver
        for e in [0.1, 0.3, 0.5, 0.9] {
            let b = beta_for_restitution(NormalKind::Linear, e, false);
            assert!((b - beta_from_restitution(e)).abs() < 1e-6, "e {e}: {b}");
        }
    }

    #[test]
    fn liggghts_input_round_trips() {
        for e in [0.2, 0.5, 0.95] {
            let b = beta_from_restitution(e);
            assert!((liggghts_restitution(b) - e).abs() < 1e-12);
        }
    }

    #[test]
    fn the_bisection_stops_early_with_the_same_bits() {
        // all 60 rounds, as before the early stop
        let full = |law, e: f64, clamp| {
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            while restitution_of(law, hi, clamp) > e && hi < 1e3 {
                hi *= 2.0;
            }
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if restitution_of(law, mid, clamp) > e {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            -0.5 * (lo + hi)
        };
        for (law, e, clamp) in [
            (NormalKind::HertzMindlin, 0.3, true),
            (NormalKind::HertzMindlin, 0.05, false),
            (NormalKind::Linear, 0.6, true),
        ] {
            assert_eq!(
                solve_beta(law, e, clamp).to_bits(),
                full(law, e, clamp).to_bits()
            );
        }
    }

    #[test]
    fn hertz_needs_more_damping_than_the_linear_formula() {
        let b = beta_for_restitution(NormalKind::HertzMindlin, 0.3, true);
        assert!(b < beta_from_restitution(0.3));
        assert!((restitution_of(NormalKind::HertzMindlin, -b, true) - 0.3).abs() < 1e-9);
    }
}
