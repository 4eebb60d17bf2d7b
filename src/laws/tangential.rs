//! Tangential (friction) parts of a contact law. Sign convention as in [`super`]: `vtr` is the
//! tangential velocity of the contact point of i relative to j (m/s); the returned force acts on
//! i (N) and opposes the accumulated tangential displacement.

use super::NormalResult;
use glam::DVec3;

/// A tangential part.
pub trait TangentialLaw: Copy + Send + Sync {
    /// False for the frictionless part: the engine then skips the whole tangential block.
    const ACTIVE: bool;
    /// True for [`TotalHistory`] only, the part the vector pair kernel implements.
    const TOTAL_HISTORY: bool = false;
    /// Per-contact state carried across steps and neighbour-list rebuilds.
    type Hist: Copy + Default + Send + Sync + std::fmt::Debug + PartialEq;
    fn tangential(
        &self,
        hist: &mut Self::Hist,
        vtr: DVec3,
        n: DVec3,
        nr: &NormalResult,
        mu: f64,
        dt: f64,
    ) -> DVec3;
}

/// No friction: the `friction` effect is off.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoFriction;

impl TangentialLaw for NoFriction {
    const ACTIVE: bool = false;
    type Hist = ();
    #[inline(always)]
    fn tangential(
        &self,
        _: &mut (),
        _: DVec3,
        _: DVec3,
        _: &NormalResult,
        _: f64,
        _: f64,
    ) -> DVec3 {
        DVec3::ZERO
    }
}

/// Mindlin tangential spring on the total tangential displacement with Coulomb cap, as LIGGGHTS
/// `tangential history` (LIGGGHTS-PUBLIC 3.8 `tangential_model_history.h`; Mindlin 1949,
/// Cundall & Strack 1979):
///
/// ```text
///   xi <- xi + vtr dt ;  xi <- xi - (xi·n) n          (displacement kept in the tangent plane, m)
///   F_t = -k_t(delta) xi                                (force from the TOTAL displacement)
///   if |F_t| > mu |F_n|:  F_t <- mu |F_n| F_t/|F_t| ,  xi <- -F_t/k_t   (sliding, no damping)
///   else:                 F_t <- F_t - gamma_t vtr      (sticking, viscous damping)
/// ```
/// With ratio = mu |F_n|/|F_t|, the sliding update xi <- -F_t/k_t is computed as xi <- ratio xi
/// (the same value, since F_t = -k_t xi, without three divisions; LIGGGHTS divides).
/// Because F_t = -k_t xi with the current k_t, the tangential force changes with the overlap
/// even without tangential motion (unlike YADE's incremental law, [`IncrementalHistory`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct TotalHistory;

impl TangentialLaw for TotalHistory {
    const ACTIVE: bool = true;
    const TOTAL_HISTORY: bool = true;
    type Hist = DVec3;
    #[inline(always)]
    fn tangential(
        &self,
        xi: &mut DVec3,
        vtr: DVec3,
        n: DVec3,
        nr: &NormalResult,
        mu: f64,
        dt: f64,
    ) -> DVec3 {
        let mut s = *xi + vtr * dt;
        s -= n * s.dot(n);
        let kt = nr.kt;
        let mut ft = -s * kt;
        let ft_shear2 = ft.length_squared();
        let ft_friction = mu * nr.fn_total.abs();
        if ft_shear2 > ft_friction * ft_friction {
            // sliding: scale back onto the Coulomb cone
            if s != DVec3::ZERO {
                let ratio = ft_friction / ft_shear2.sqrt();
                ft *= ratio;
                s *= ratio;
            } else {
                ft = DVec3::ZERO;
            }
        } else {
            ft -= vtr * nr.gamma_t;
        }
        *xi = s;
        ft
    }
}

/// Incremental tangential spring with Coulomb cap, as YADE `Law2_ScGeom_MindlinPhys_Mindlin`
/// (YADE 2023 `HertzMindlin.cpp`; Thornton & Yin 1991):
///
/// ```text
///   F_s <- rotate F_s into the new tangent plane, keeping |F_s|     (stored elastic force, N)
///   F_s <- F_s - k_t(delta) vtr dt                                   (increment with current k_t)
///   if |F_s| > mu |F_n|: F_s <- mu |F_n| F_s/|F_s|  (sliding, no damping)
///   else: F_t = F_s - gamma_t vtr
/// ```
/// A change of overlap alone leaves F_s unchanged, where [`TotalHistory`] rescales it.
#[derive(Debug, Clone, Copy, Default)]
pub struct IncrementalHistory;

impl TangentialLaw for IncrementalHistory {
    const ACTIVE: bool = true;
    type Hist = DVec3;
    #[inline(always)]
    fn tangential(
        &self,
        fs: &mut DVec3,
        vtr: DVec3,
        n: DVec3,
        nr: &NormalResult,
        mu: f64,
        dt: f64,
    ) -> DVec3 {
        let mag2 = fs.length_squared();
        let mut f = *fs - n * fs.dot(n);
        let proj2 = f.length_squared();
        if proj2 > 0.0 {
            f *= (mag2 / proj2).sqrt();
        }
        f -= vtr * (nr.kt * dt);
        let cap = mu * nr.fn_total.abs();
        let f2 = f.length_squared();
        let out = if f2 > cap * cap {
            f *= cap / f2.sqrt();
            f
        } else {
            f - vtr * nr.gamma_t
        };
        *fs = f;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nr(kt: f64, fnn: f64) -> NormalResult {
        NormalResult {
            fn_total: fnn,
            fn_elastic: fnn,
            kt,
            gamma_t: 0.0,
        }
    }

    #[test]
    fn sticks_below_cap_and_slides_on_it() {
        let n = DVec3::Z;
        let mut xi = DVec3::ZERO;
        // 1 mm/s for 1 ms at kt = 1000 N/m gives 1e-6 m, 1e-3 N: below mu Fn = 0.5 N
        let f = TotalHistory.tangential(&mut xi, DVec3::X * 1.0, n, &nr(1000.0, 1.0), 0.5, 1e-6);
        assert!((f.x + 1e-3).abs() < 1e-12 && f.y == 0.0);
        // a large slip saturates at mu Fn and the displacement is rescaled to F/kt
        let f = TotalHistory.tangential(&mut xi, DVec3::X * 1e4, n, &nr(1000.0, 1.0), 0.5, 1e-3);
        assert!((f.length() - 0.5).abs() < 1e-12);
        assert!((xi.x - 0.5 / 1000.0).abs() < 1e-15);
    }

    #[test]
    fn incremental_keeps_force_when_stiffness_changes() {
        let n = DVec3::Z;
        let mut fs_inc = DVec3::ZERO;
        let mut xi = DVec3::ZERO;
        let v = DVec3::X * 1e-3;
        IncrementalHistory.tangential(&mut fs_inc, v, n, &nr(1000.0, 10.0), 1.0, 1.0);
        TotalHistory.tangential(&mut xi, v, n, &nr(1000.0, 10.0), 1.0, 1.0);
        // stiffness doubles, no further slip
        let a =
            IncrementalHistory.tangential(&mut fs_inc, DVec3::ZERO, n, &nr(2000.0, 10.0), 1.0, 1.0);
        let b = TotalHistory.tangential(&mut xi, DVec3::ZERO, n, &nr(2000.0, 10.0), 1.0, 1.0);
        assert!(
            (a.x + 1.0).abs() < 1e-12,
            "incremental keeps -1 N, got {}",
            a.x
        );
        assert!(
            (b.x + 2.0).abs() < 1e-12,
            "total rescales to -2 N, got {}",
            b.x
        );
    }
}
