//! Hertz–Mindlin normal law with viscous damping, as LIGGGHTS `model hertz`
//! (LIGGGHTS-PUBLIC 3.8 `normal_model_hertz.h`; Hertz 1882, Mindlin 1949, damping after
//! Tsuji, Tanaka & Ishida 1992, Powder Technol. 71:239, eq. 13).
//!
//! With the overlap delta (m), the effective radius R* = r_i r_j/(r_i + r_j) (R* = r_i on a
//! wall), effective mass m* = m_i m_j/(m_i + m_j) (m* = m_i on a wall):
//!
//! ```text
//!   S_n = 2 E* sqrt(R* delta)            S_t = 8 G* sqrt(R* delta)
//!   k_n = 4/3 E* sqrt(R* delta)          k_t = S_t
//!   gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*)    gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*)
//!   F_n = k_n delta - gamma_n v_n        (N, repulsion positive, v_n < 0 approaching)
//! ```
//! beta = ln e / sqrt(ln^2 e + pi^2) <= 0, so gamma >= 0. Unless `keep_attractive` is set
//! (LIGGGHTS `limitForce off`), F_n is clamped at 0: the damping term cannot pull the bodies
//! together at the end of a contact (YADE's convention).

use super::{NormalLaw, NormalResult, PairProps};

pub(crate) const SQRT_5_6: f64 = 0.912_870_929_175_276_9;

/// Hertz–Mindlin normal part. `KEEP_ATTRACTIVE` is a compile-time switch so that the clamp is
/// not a run-time branch on a scene flag.
#[derive(Debug, Clone, Copy, Default)]
pub struct HertzMindlin<const KEEP_ATTRACTIVE: bool>;

impl<const KEEP_ATTRACTIVE: bool> NormalLaw for HertzMindlin<KEEP_ATTRACTIVE> {
    const HERTZ_KEEP_ATTRACTIVE: Option<bool> = Some(KEEP_ATTRACTIVE);
    #[inline(always)]
    fn normal(&self, p: &PairProps, delta: f64, r_eff: f64, m_eff: f64, vn: f64) -> NormalResult {
        let sqrtval = (r_eff * delta).sqrt();
        let sn = 2.0 * p.e_star * sqrtval;
        let st = 8.0 * p.g_star * sqrtval;
        let kn = (4.0 / 3.0) * p.e_star * sqrtval;
        let gamma_n = -2.0 * SQRT_5_6 * p.beta * (sn * m_eff).sqrt();
        // gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*) = gamma_n sqrt(S_t/S_n), S_t/S_n = 4G*/E*
        // is constant per material pair: one square root fewer per contact
        let gamma_t = gamma_n * p.st_over_sn_sqrt;
        let fn_elastic = kn * delta;
        let mut fn_total = fn_elastic - gamma_n * vn;
        if !KEEP_ATTRACTIVE && fn_total < 0.0 {
            fn_total = 0.0;
        }
        NormalResult {
            fn_total,
            fn_elastic,
            kt: st,
            gamma_t,
        }
    }

    /// Hertz elastic energy: W = (8/15) E* sqrt(R*) delta^(5/2) (J).
    fn elastic_energy(&self, p: &PairProps, delta: f64, r_eff: f64) -> f64 {
        (8.0 / 15.0) * p.e_star * (r_eff * delta).sqrt() * delta * delta
    }
}

/// Effective moduli of two materials (Hertz; LIGGGHTS `MODEL_PARAMS::createYeff/createGeff`):
/// E* = 1/((1-nu_1^2)/E_1 + (1-nu_2^2)/E_2), G* = 1/(2(2-nu_1)(1+nu_1)/E_1 + 2(2-nu_2)(1+nu_2)/E_2).
/// A rigid body is passed as `e = f64::INFINITY` and drops out. Units Pa.
pub fn effective_moduli(e1: f64, nu1: f64, e2: f64, nu2: f64) -> (f64, f64) {
    let inv = |e: f64, x: f64| if e.is_infinite() { 0.0 } else { x / e };
    let e_star = 1.0 / (inv(e1, 1.0 - nu1 * nu1) + inv(e2, 1.0 - nu2 * nu2));
    let g_star =
        1.0 / (inv(e1, 2.0 * (2.0 - nu1) * (1.0 + nu1)) + inv(e2, 2.0 * (2.0 - nu2) * (1.0 + nu2)));
    (e_star, g_star)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn effective_moduli_match_hand_values() {
        // Identical materials E = 5 MPa, nu = 0.3: E* = E/(2(1-nu^2)) = 2.747253e6,
        // G* = E/(4(2-nu)(1+nu)) = 5e6/8.84 = 5.656109e5.
        let (e, g) = effective_moduli(5e6, 0.3, 5e6, 0.3);
        assert!((e - 5e6 / 1.82).abs() < 1e-6 * e);
        assert!((g - 5e6 / 8.84).abs() < 1e-6 * g);
        // Rigid partner: E* = E/(1-nu^2).
        let (e, _) = effective_moduli(70e9, 0.3, f64::INFINITY, 0.3);
        assert!((e - 70e9 / 0.91).abs() < 1e-6 * e);
    }

    #[test]
    fn clamp_removes_attraction_only_when_asked() {
        let p = PairProps {
            e_star: 1e7,
            g_star: 4e6,
            st_over_sn_sqrt: (4.0 * 4e6 / 1e7f64).sqrt(),
            beta: super::super::beta_from_restitution(0.3),
            ..Default::default()
        };
        // separating fast with a tiny overlap: damping dominates and pulls
        let a = HertzMindlin::<true>.normal(&p, 1e-9, 1e-3, 1e-4, 1.0);
        let c = HertzMindlin::<false>.normal(&p, 1e-9, 1e-3, 1e-4, 1.0);
        assert!(a.fn_total < 0.0);
        assert_eq!(c.fn_total, 0.0);
    }
}
