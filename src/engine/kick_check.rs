//! Test support: a vector kick loop ([`super::avx512_kick`], [`super::avx2_kick`]) against the
//! scalar loop of [`super::world`], bit for bit, and its moved test.

#![cfg(all(test, target_arch = "x86_64"))]

use glam::DVec3;
use rand::{Rng, SeedableRng};

/// `kick_drift` of a vector kick module.
pub type KickDrift = unsafe fn(
    &[DVec3],
    &[DVec3],
    &[f64],
    &[f64],
    &mut [DVec3],
    &mut [DVec3],
    &mut [DVec3],
    &[DVec3],
    f64,
    f64,
    f64,
) -> (usize, bool);
/// `kick` of a vector kick module.
pub type Kick =
    unsafe fn(&[DVec3], &[DVec3], &[f64], &[f64], &mut [DVec3], &mut [DVec3], f64) -> usize;

/// Checks the loops of a kernel of `lanes` spheres per iteration on `2 lanes + 3` spheres (the
/// loops do the first `2 lanes`, the caller the tail): the same bits as the scalar loop, and
/// the moved test true just below the largest displacement and false just above it. `kick2_drift`
/// is the fused pass (two half kicks with the same force, then the drift): the bits of a half
/// kick followed by `kick_drift`.
///
/// # Safety
/// The CPU must run the kernel's instructions.
pub unsafe fn check(lanes: usize, kick_drift: KickDrift, kick2_drift: KickDrift, kick: Kick) {
    let n = 2 * lanes + 3;
    let mut r = rand::rngs::StdRng::seed_from_u64(7);
    let v3 = |r: &mut rand::rngs::StdRng| -> Vec<DVec3> {
        (0..n)
            .map(|_| DVec3::new(r.gen(), r.gen(), r.gen()) - 0.5)
            .collect()
    };
    let (f, t, built) = (v3(&mut r), v3(&mut r), v3(&mut r));
    let im: Vec<f64> = (0..n).map(|_| r.gen_range(1.0..9.0)).collect();
    let ii: Vec<f64> = (0..n).map(|_| r.gen_range(1.0..9.0)).collect();
    let (v0, w0, x0) = (v3(&mut r), v3(&mut r), built.clone());
    let (h, dt) = (0.37, 0.74);
    let bits = |a: &[DVec3]| {
        a.iter()
            .map(|v| v.to_array().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    let head = 2 * lanes;
    let scalar_kicks = |lim2: f64, kicks: usize| {
        let (mut vs, mut ws, mut xs) = (v0.clone(), w0.clone(), x0.clone());
        let mut moved = false;
        for a in 0..head {
            for _ in 0..kicks {
                vs[a] += f[a] * (h * im[a]);
                ws[a] += t[a] * (h * ii[a]);
            }
            xs[a] += vs[a] * dt;
            moved |= (xs[a] - built[a]).length_squared() > lim2;
        }
        (vs, ws, xs, moved)
    };
    let scalar = |lim2: f64| scalar_kicks(lim2, 1);
    // limits just above and below the largest displacement of the head (whichever lane it is
    // in); the tail's spheres are not tested
    let moved_to = scalar(0.0).2;
    let d2 = moved_to
        .iter()
        .zip(&built)
        .map(|(x, b)| (*x - *b).length_squared());
    let head_max = d2.take(head).fold(0.0, f64::max);
    for (lim2, want) in [(head_max * 1.01, false), (head_max * 0.99, true)] {
        let (vs, ws, xs, moved_s) = scalar(lim2);
        assert_eq!(moved_s, want);
        let (mut vv, mut wv, mut xv) = (v0.clone(), w0.clone(), x0.clone());
        let done = kick_drift(
            &f, &t, &im, &ii, &mut vv, &mut wv, &mut xv, &built, h, dt, lim2,
        );
        assert_eq!(done, (head, want), "lim2 {lim2}");
        assert_eq!(
            (bits(&vv), bits(&wv), bits(&xv)),
            (bits(&vs), bits(&ws), bits(&xs))
        );
    }
    // the fused pass: a half kick then a half kick and drift, in one pass
    let (vs, ws, xs, _) = scalar_kicks(0.0, 2);
    let (mut vv, mut wv, mut xv) = (v0.clone(), w0.clone(), x0.clone());
    let done = kick2_drift(
        &f, &t, &im, &ii, &mut vv, &mut wv, &mut xv, &built, h, dt, 0.0,
    );
    assert_eq!(done.0, head);
    assert_eq!(
        (bits(&vv), bits(&wv), bits(&xv)),
        (bits(&vs), bits(&ws), bits(&xs))
    );
    assert_ne!(
        bits(&xs),
        bits(&scalar(0.0).2),
        "two kicks moved as far as one"
    );
    let (vs, ws, _, _) = scalar(0.0);
    let (mut vv, mut wv) = (v0.clone(), w0.clone());
    assert_eq!(kick(&f, &t, &im, &ii, &mut vv, &mut wv, h), head);
    assert_eq!((bits(&vv), bits(&wv)), (bits(&vs), bits(&ws)));
}
