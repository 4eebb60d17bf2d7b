//! Software prefetch of the partners' data for the vector pair kernels
//! ([`super::avx512_pairs`], [`super::avx2_pairs`]), in fills too large for the cache.
//!
//! Why: the particles are sorted by cell, so the partners j of a row lie in a few index
//! ranges (the row's own cell row, the next row of cells, the next layer) that each move
//! forward as the rows do. The kick streamed every array through the cache before the force
//! pass, so in a large fill the first partner to reach a line of the layer ahead finds it in
//! memory, and the law waits for it: at 200,000 spheres on AMD Zen 5 the loads of v_j were
//! 40% of the law's samples (2026-12-24, `perf record -e cpu-clock`), at 4,000 none. The scan
//! therefore asks for the position, velocity, spin, force and torque of the partners a fixed
//! number of list entries ahead, and, with intent to write, the tangential histories of those
//! entries: the scan clears the histories of the entries that do not touch, and such a store
//! waits for its line when that is not in the cache. A prefetch changes no value: the bits are
//! the same either way.
//!
//! The wall kernels' face slots ([`super::avx512_walls`], [`super::avx2_walls`]) take the
//! same prefetch over their spheres: those lie apart in memory, so the hardware prefetcher does
//! not see them coming, and the pair pass has just pushed their lines out of the cache.

#![cfg(target_arch = "x86_64")]

use super::force_pass::{PassInput, PassOutput};
use core::arch::x86_64::{_mm_prefetch, _MM_HINT_ET0, _MM_HINT_T0};
use glam::DVec3;

/// How far ahead of the scan (list entries, about 20 rows of a settled fill) the partners are
/// prefetched: far enough for a load from memory to arrive before the scan gets there.
const AHEAD: usize = 128;

/// Fewer spheres than this and nothing is prefetched: their position, velocity, spin, force
/// and torque (120 B a sphere, 1.9 MiB at this count) stay in a 1–2 MiB L2 cache, where a
/// prefetch only costs an instruction.
pub const FROM_SPHERES: usize = 16_384;

/// Where the partners' data lies, for one pass; inert below [`FROM_SPHERES`].
pub(super) struct PartnerPrefetch {
    on: bool,
    pos: *const DVec3,
    vel: *const DVec3,
    omega: *const DVec3,
    force: *const DVec3,
    torque: *const DVec3,
    lo: usize,
    n_out: usize,
}

impl PartnerPrefetch {
    pub fn new(inp: &PassInput<'_>, out: &PassOutput<'_>) -> Self {
        Self::with_sums(inp, &*out.force, &*out.torque, out.lo)
    }

    /// As [`Self::new`], for a pass whose force and torque sums of spheres `lo..` are
    /// `force` and `torque`.
    pub fn with_sums(inp: &PassInput<'_>, force: &[DVec3], torque: &[DVec3], lo: usize) -> Self {
        PartnerPrefetch {
            on: inp.pos.len() >= FROM_SPHERES,
            pos: inp.pos.as_ptr(),
            vel: inp.vel.as_ptr(),
            omega: inp.omega.as_ptr(),
            force: force.as_ptr(),
            torque: torque.as_ptr(),
            lo,
            n_out: force.len().min(torque.len()),
        }
    }

    /// Prefetches, with intent to write, the tangential histories (three f64 each, contiguous
    /// from `hist` = entry `first`'s) of list entries `k + AHEAD .. k + AHEAD + L` (when they
    /// are below `last`): the scan clears those of the entries that do not touch, and a store
    /// to a line not in the cache waits for it. No line of the run is skipped: the addresses
    /// asked for, call after call, lie at most a line apart.
    ///
    /// # Safety
    /// `hist` must point at the histories of entries `first..last`.
    #[inline(always)]
    pub unsafe fn histories<const L: usize>(
        &self,
        hist: *mut f64,
        k: usize,
        first: usize,
        last: usize,
    ) {
        if !self.on || k + AHEAD + L > last {
            return;
        }
        // SAFETY: entries k + AHEAD .. + L lie in first..last (checked), so do their histories
        let h = unsafe { hist.add(3 * (k + AHEAD - first)) } as *const i8;
        for offset in (0..3 * 8 * L).step_by(64) {
            // SAFETY: offset < the 24 L bytes of those histories
            unsafe { _mm_prefetch::<_MM_HINT_ET0>(h.add(offset)) };
        }
    }

    /// Prefetches the data of the partners of list entries `k + AHEAD .. k + AHEAD + L` (those
    /// that exist), the force and torque only of partners in the pass's own range (a spill
    /// partner's sums go to a small buffer).
    ///
    /// # Safety
    /// Every `nbr` entry must index the pass input's particles.
    #[inline(always)]
    pub unsafe fn partners<const L: usize>(&self, nbr: &[u32], k: usize) {
        if !self.on {
            return;
        }
        let Some(js) = nbr.get(k + AHEAD..k + AHEAD + L) else {
            return;
        };
        for &j in js {
            let j = j as usize;
            // SAFETY: j indexes the input arrays (the caller's contract); the output ones only
            // where it lies in lo..lo + n_out
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(self.pos.add(j) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(self.vel.add(j) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(self.omega.add(j) as *const i8);
                let o = j.wrapping_sub(self.lo);
                if o < self.n_out {
                    _mm_prefetch::<_MM_HINT_ET0>(self.force.add(o) as *const i8);
                    _mm_prefetch::<_MM_HINT_ET0>(self.torque.add(o) as *const i8);
                }
            }
        }
    }
}
