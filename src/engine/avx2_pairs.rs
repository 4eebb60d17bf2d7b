//! The particle–particle part of the force pass, four contacts per AVX2 vector: the kernel for
//! the x86-64 CPUs without AVX-512 (AMD Zen 1–3, Intel client cores).
//!
//! It implements the composition [`super::avx512_pairs`] implements, with that module's
//! equations, sign convention and units (the Hertz normal part, [`crate::laws::HertzMindlin`],
//! either clamp, with the total-history tangential part, [`crate::laws::TotalHistory`], and no
//! rolling part: LIGGGHTS `model hertz tangential history`; Hertz 1882, Mindlin 1949, Tsuji et
//! al. 1992 eq. 13, Cundall & Strack 1979):
//!
//! ```text
//!   n = (x_i - x_j)/|x_i - x_j|,  delta = r_i + r_j - |x_i - x_j|  (m, > 0 touching)
//!   S_n = 2 E* sqrt(R* delta),  S_t = 8 G* sqrt(R* delta),  k_n = 4/3 E* sqrt(R* delta)
//!   gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*),  gamma_t = gamma_n sqrt(S_t/S_n)
//!   F_n = max(0, k_n delta - gamma_n v_n)      (N, repulsion positive)
//!   xi <- xi + v_t dt, projected on the tangent plane;  F_t = -S_t xi, capped at mu |F_n|
//! ```
//!
//! Same operations, same order: every lane performs the scalar code's IEEE operations in the
//! scalar code's order (no fused multiply-add, correctly rounded square roots and divisions),
//! and the forces are added to the particles in the scalar code's order, so this kernel, the
//! AVX-512 one and the scalar loop give identical bits (`tests/vector_kernel.rs`).
//!
//! How, where AVX2 lacks what the AVX-512 kernel uses: the list entries are scanned four at a
//! time across row ends; a three-element row (x, y, z of a particle) is read by a masked load
//! and four rows are transposed into x, y and z vectors (no gathers for vector quantities); the
//! touching entries are compressed by a permutation from a 16-entry table (AVX2 has no
//! compress); the histories of the four entries, contiguous, are cleared for the entries that
//! do not touch by clearing the bits of three whole vectors; the law runs on two vectors of
//! queued contacts in lockstep (module `avx2_wide`), so that their chains of square roots
//! overlap.

#![cfg(target_arch = "x86_64")]

use super::avx2_wide::{abs, add3, blend3, cross, dot, neg, scale3, sub3, unzip3, zip3, Wide};
use super::avx512_pairs::{EqualSpheres, LawConsts};
use super::force_pass::{PassInput, PassOutput};
use super::pair_prefetch::PartnerPrefetch;
use super::pair_sums::{self, SumRecord};
use crate::laws::hertz_mindlin::SQRT_5_6;
use crate::laws::{PairProps, PropTable};
use core::arch::x86_64::*;
use glam::DVec3;

/// Whether this CPU runs the kernel (AVX2).
pub fn cpu_supports() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

pub(super) const LANES: usize = 4;
/// Touching pairs queued before they are evaluated.
const QUEUE: usize = 64;
/// Room for one more vector of entries past a full queue (and for a second vector's reads).
const QUEUE_CAP: usize = QUEUE + 2 * LANES;
// the rounds take whole pairs of vectors from a full queue
const _: () = assert!(QUEUE.is_multiple_of(2 * LANES));

/// f64 stride of [`PairProps`] in the property table, for gathers.
const PROPS_STRIDE: usize = core::mem::size_of::<PairProps>() / 8;

/// Queued touching pairs: particle indices i, j, list entry k (from the first entry of the
/// pass) and the separation x_i - x_j the scan computed, in list order.
struct Queue {
    len: usize,
    i: [i32; QUEUE_CAP],
    j: [i32; QUEUE_CAP],
    k: [i32; QUEUE_CAP],
    d: [[f64; QUEUE_CAP]; 3],
}

impl Queue {
    /// Moves the entries `from..to` to the front, the queue's only entries.
    fn carry(&mut self, from: usize, to: usize) {
        self.i.copy_within(from..to, 0);
        self.j.copy_within(from..to, 0);
        self.k.copy_within(from..to, 0);
        for d in &mut self.d {
            d.copy_within(from..to, 0);
        }
        self.len = to - from;
    }
}

/// For each 4-bit mask, the 32-bit lane indices that move the selected lanes to the front (in
/// order) under `_mm256_permutevar8x32_epi32`: as 32-bit lanes (i, j, k) and as pairs of them
/// (one f64).
pub(super) const COMPRESS32: [[i32; 8]; 16] = compress_table(false);
const COMPRESS64: [[i32; 8]; 16] = compress_table(true);

const fn compress_table(wide: bool) -> [[i32; 8]; 16] {
    let mut t = [[0i32; 8]; 16];
    let mut m = 0;
    while m < 16 {
        let mut w = 0;
        let mut l: i32 = 0;
        while l < 4 {
            if m & (1 << l) != 0 {
                if wide {
                    t[m][2 * w] = 2 * l;
                    t[m][2 * w + 1] = 2 * l + 1;
                } else {
                    t[m][w] = l;
                }
                w += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
}

/// The body forces (m g, no torque) and the pair contacts of rows `out.lo..out.lo +
/// out.force.len()`, exactly as the body loop and the scalar pair loop of
/// [`super::force_pass::run_pass`] compute them: it sets the force and torque of every particle
/// of the range (whatever they held) and adds to the spill. `owner[k]` is the row of entry `k`;
/// `hist` points at the history of list entry `row[lo]`, three f64 (the tangential
/// displacement, m) per entry.
///
/// # Safety
/// The CPU must support AVX2 ([`cpu_supports`]); `hist` must be valid for reads and writes of
/// 3 f64 per list entry of the rows; `row`, `nbr`, `owner` (as long as `nbr`) must index
/// `inp`'s arrays, which must have fewer than 2^31 / 3 entries.
#[target_feature(enable = "avx2")]
pub unsafe fn hertz_history_pairs<const KEEP_ATTRACTIVE: bool, const SPILL: bool>(
    props: &PropTable,
    inp: &PassInput<'_>,
    row: &[u32],
    nbr: &[u32],
    owner: &[u32],
    hist: *mut f64,
    out: &mut PassOutput<'_>,
) {
    // equal spheres of one material: a code path of their own (see [`EqualSpheres`])
    match EqualSpheres::of(props, inp, |x| _mm256_set1_pd(x)) {
        Some(eq) => {
            pairs::<KEEP_ATTRACTIVE, SPILL, true>(props, inp, &eq, row, nbr, owner, hist, out)
        }
        None => {
            let eq = EqualSpheres::unused(_mm256_setzero_pd());
            pairs::<KEEP_ATTRACTIVE, SPILL, false>(props, inp, &eq, row, nbr, owner, hist, out)
        }
    }
}

/// [`hertz_history_pairs`], for equal spheres of one material (`EQUAL`, whose values `eq`
/// holds) or any others.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2")]
unsafe fn pairs<const KEEP_ATTRACTIVE: bool, const SPILL: bool, const EQUAL: bool>(
    props: &PropTable,
    inp: &PassInput<'_>,
    eq: &EqualSpheres<__m256d>,
    row: &[u32],
    nbr: &[u32],
    owner: &[u32],
    hist: *mut f64,
    out: &mut PassOutput<'_>,
) {
    let lo = out.lo;
    let hi = lo + out.force.len();
    let hist_base = row[lo] as usize;
    let mut q = Queue {
        len: 0,
        i: [0; QUEUE_CAP],
        j: [0; QUEUE_CAP],
        k: [0; QUEUE_CAP],
        d: [[0.0; QUEUE_CAP]; 3],
    };
    // one material: the law's constants in every lane, once per pass
    let single = LawConsts::of(props.pair(0, 0))
        .in_law_order()
        .map(|x| _mm256_set1_pd(x));
    let pos = inp.pos.as_ptr() as *const f64;
    // which touch: the scalar test `dist2 >= rs^2` negated, NaN counting as touching as there
    let (first, last) = (row[lo] as usize, row[hi] as usize);
    // in a large fill, the partners' data and the histories of the entries ahead (see
    // [`PartnerPrefetch`])
    let prefetch = PartnerPrefetch::new(inp, out);
    // the sums go to records of force and torque (see [`SumRecord`]), written back at the end
    let mut sums = core::mem::take(out.pair_sums);
    pair_sums::body_records(inp, out, &mut sums);
    let mut k = first;
    while k < last {
        prefetch.partners::<LANES>(nbr, k);
        prefetch.histories::<LANES>(hist, k, first, last);
        let m = (last - k).min(LANES);
        if m == LANES {
            // whole vectors: four consecutive entries, loaded as they are
            let four = |a: &[u32]| -> [i32; LANES] {
                let s = &a[k..k + LANES];
                [s[0] as i32, s[1] as i32, s[2] as i32, s[3] as i32]
            };
            scan_vector::<EQUAL>(
                &mut q,
                inp,
                eq,
                pos,
                hist,
                k - hist_base,
                LANES,
                four(owner),
                four(nbr),
            );
        } else {
            // the lanes past the range's end repeat the last entry (valid indices) and are
            // dropped
            let lane = |a: &[u32], l: usize| a[k + l.min(m - 1)] as i32;
            let ia = [0, 1, 2, 3].map(|l| lane(owner, l));
            let ja = [0, 1, 2, 3].map(|l| lane(nbr, l));
            scan_vector::<EQUAL>(&mut q, inp, eq, pos, hist, k - hist_base, m, ia, ja);
        }
        if q.len >= QUEUE {
            // whole pairs of vectors now; the rest (at most three, QUEUE being a multiple of
            // eight) waits at the queue's front for the next round, still in queue order
            let len = q.len;
            q.len = len - len % (2 * LANES);
            evaluate::<KEEP_ATTRACTIVE, SPILL, EQUAL>(
                &q, &single, eq, props, inp, hist, &mut sums, out, hi,
            );
            q.carry(q.len, len);
        }
        k += LANES;
    }
    evaluate::<KEEP_ATTRACTIVE, SPILL, EQUAL>(
        &q, &single, eq, props, inp, hist, &mut sums, out, hi,
    );
    write_back(&sums, out);
    *out.pair_sums = sums;
}

/// One vector of list entries of the scan: list entries `k_rel..k_rel + m` from the pass's
/// first (`ia`, `ja` their particles; lanes from `m` on repeat a valid entry and are dropped).
/// The touching ones join the queue; the others' histories are cleared.
///
/// # Safety
/// The CPU must support AVX2; as [`hertz_history_pairs`] for the indices and `hist`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn scan_vector<const EQUAL: bool>(
    q: &mut Queue,
    inp: &PassInput<'_>,
    eq: &EqualSpheres<__m256d>,
    pos: *const f64,
    hist: *mut f64,
    k_rel: usize,
    m: usize,
    ia: [i32; LANES],
    ja: [i32; LANES],
) {
    let xi = load3(&ia, pos);
    let xj = load3(&ja, pos);
    let (ri, rj) = if EQUAL {
        (eq.r, eq.r)
    } else {
        (
            gather(&ia, inp.radius.as_ptr()),
            gather(&ja, inp.radius.as_ptr()),
        )
    };
    let d = sub3(&xi, &xj);
    let rs = ri.add(rj);
    let in_range = (1u32 << m) - 1;
    let touching = _mm256_cmp_pd::<_CMP_NGE_UQ>(dot(&d, &d), rs.mul(rs));
    let touch = _mm256_movemask_pd(touching) as u32 & in_range;
    // not touching: a new contact starts without history (LIGGGHTS)
    let h = hist.add(3 * k_rel);
    if m == LANES {
        // the four entries' histories are contiguous: 3 vectors, each f64 kept where its entry
        // touches (the lane masks spread by permutations: x y z of entry 0, then of 1, ...) and
        // +0.0 elsewhere, stored whole (a masked store, which a blend with zero is compiled to,
        // is slow on AMD cores: 25% of the scan); also when all four touch, as a branch on it
        // was mispredicted often enough to cost more, and without a table lookup by the
        // movemask, which lengthened each vector's chain of dependent instructions
        let keep = [
            _mm256_permute4x64_pd::<0b01_00_00_00>(touching), // e0 e0 e0 e1
            _mm256_permute4x64_pd::<0b10_10_01_01>(touching), // e1 e1 e2 e2
            _mm256_permute4x64_pd::<0b11_11_11_10>(touching), // e2 e3 e3 e3
        ];
        for (v, keep) in keep.iter().enumerate() {
            let p = h.add(LANES * v);
            _mm256_storeu_pd(p, _mm256_and_pd(*keep, _mm256_loadu_pd(p)));
        }
    } else {
        let apart = in_range & !touch;
        for l in (0..m).filter(|l| apart & (1 << l) != 0) {
            core::ptr::write_bytes(h.add(3 * l), 0, 3);
        }
    }
    // compressed in registers, stored whole (the queue has room)
    let n = q.len;
    let perm32 = _mm256_loadu_si256(COMPRESS32[touch as usize].as_ptr() as *const __m256i);
    let perm64 = _mm256_loadu_si256(COMPRESS64[touch as usize].as_ptr() as *const __m256i);
    let kv = [0, 1, 2, 3].map(|l| (k_rel + l) as i32);
    for (src, dst) in [(&ia, &mut q.i), (&ja, &mut q.j), (&kv, &mut q.k)] {
        let v = _mm256_castsi128_si256(_mm_loadu_si128(src.as_ptr() as *const __m128i));
        let c = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(v, perm32));
        _mm_storeu_si128(dst.as_mut_ptr().add(n) as *mut __m128i, c);
    }
    for (a, da) in d.iter().enumerate() {
        let c = _mm256_permutevar8x32_epi32(_mm256_castpd_si256(*da), perm64);
        _mm256_storeu_pd(q.d[a].as_mut_ptr().add(n), _mm256_castsi256_pd(c));
    }
    q.len += touch.count_ones() as usize;
}

/// The force on i (N) and the torques on i and j (N m) of one vector of contacts, x, y and z
/// each in a vector.
struct Results {
    f: [__m256d; 3],
    ti: [__m256d; 3],
    tj: [__m256d; 3],
}

#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2")]
unsafe fn evaluate<const KEEP_ATTRACTIVE: bool, const SPILL: bool, const EQUAL: bool>(
    q: &Queue,
    single: &[__m256d; 6],
    eq: &EqualSpheres<__m256d>,
    props: &PropTable,
    inp: &PassInput<'_>,
    hist: *mut f64,
    sums: &mut [SumRecord],
    out: &mut PassOutput<'_>,
    hi: usize,
) {
    assert!(
        pair_sums::sums_in_range::<SPILL>(&q.i[..q.len], &q.j[..q.len], out, hi)
            && sums.len() == out.force.len(),
        "a queued pair outside the pass's particles and spill"
    );
    // two vectors per round, their laws in lockstep (see [`contact_lanes2`]), the forces
    // still added in queue order; with whole pairs from a full queue (`pairs`), against three
    // vectors per round one after the other: about +3% on the settle, +5–9% on the discharge
    // (two pairs per round measured slower than one, `reports/performance.md`)
    let mut c = 0;
    while c < q.len {
        let m = (q.len - c).min(LANES);
        let c2 = c + LANES;
        let m2 = q.len.saturating_sub(c2).min(LANES);
        // SAFETY (the sums): checked above for the whole queue
        if m2 == 0 {
            let a = contact_lanes::<KEEP_ATTRACTIVE, EQUAL>(q, c, m, single, eq, props, inp, hist);
            add_sums::<SPILL>(&q.i[c..], &q.j[c..], m, &a, sums, out, hi);
        } else {
            let (a, b) =
                contact_lanes2::<KEEP_ATTRACTIVE, EQUAL>(q, c, m2, single, eq, props, inp, hist);
            add_sums::<SPILL>(&q.i[c..], &q.j[c..], m, &a, sums, out, hi);
            add_sums::<SPILL>(&q.i[c2..], &q.j[c2..], m2, &b, sums, out, hi);
        }
        c += 2 * LANES;
    }
}

/// Writes the sums of `records` to `out`'s particles: each record's force and torque as one
/// 32-byte store each, whose fourth lane the next particle's stores overwrite (they go in
/// increasing order), the last particle's by components.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
unsafe fn write_back(records: &[SumRecord], out: &mut PassOutput<'_>) {
    let n = records.len().min(out.force.len()).min(out.torque.len());
    let Some(last) = n.checked_sub(1) else {
        return;
    };
    let (f, t) = (
        out.force.as_mut_ptr() as *mut f64,
        out.torque.as_mut_ptr() as *mut f64,
    );
    for (k, r) in records[..last].iter().enumerate() {
        // SAFETY: k + 1 < n, so the four f64 from 3 k lie within the slices
        _mm256_storeu_pd(f.add(3 * k), _mm256_load_pd(r.f.as_ptr()));
        _mm256_storeu_pd(t.add(3 * k), _mm256_load_pd(r.t.as_ptr()));
    }
    let r = &records[last];
    out.force[last] = DVec3::new(r.f[0], r.f[1], r.f[2]);
    out.torque[last] = DVec3::new(r.t[0], r.t[1], r.t[2]);
}

/// The rows (x, y, z, +0.0) of the four lanes of `s` (x, y and z each in a vector).
#[inline(always)]
unsafe fn rows4(s: &[__m256d; 3]) -> [__m256d; 4] {
    let zero = _mm256_setzero_pd();
    let xy02 = _mm256_unpacklo_pd(s[0], s[1]); // x0 y0 x2 y2
    let xy13 = _mm256_unpackhi_pd(s[0], s[1]); // x1 y1 x3 y3
    let z02 = _mm256_unpacklo_pd(s[2], zero); // z0 0 z2 0
    let z13 = _mm256_unpackhi_pd(s[2], zero); // z1 0 z3 0
    [
        _mm256_permute2f128_pd::<0x20>(xy02, z02), // x0 y0 z0 0
        _mm256_permute2f128_pd::<0x20>(xy13, z13),
        _mm256_permute2f128_pd::<0x31>(xy02, z02),
        _mm256_permute2f128_pd::<0x31>(xy13, z13),
    ]
}

/// Adds the results of the first `m` contacts of `r`, between particles `i[l]` and `j[l]`, in
/// lane order, as [`pair_sums::add_lanes`] adds them: `f` to i and `-f` to j, `ti` to i and
/// `tj` to j; to the records `sums` of the pass's particles, and with `SPILL` to the spill
/// beyond the pass where `j >= hi`.
///
/// # Safety
/// The CPU must have AVX2; [`pair_sums::sums_in_range`] must hold for `i[..m]`, `j[..m]`,
/// `out` and `hi`, and `sums` must hold a record per particle of the pass.
#[inline(always)]
unsafe fn add_sums<const SPILL: bool>(
    i: &[i32],
    j: &[i32],
    m: usize,
    r: &Results,
    sums: &mut [SumRecord],
    out: &mut PassOutput<'_>,
    hi: usize,
) {
    let (f, ti, tj) = (rows4(&r.f), rows4(&r.ti), rows4(&r.tj));
    let (lo, base) = (out.lo, sums.as_mut_ptr());
    let add_to = |p: *mut f64, v: __m256d| _mm256_store_pd(p, _mm256_load_pd(p).add(v));
    for l in 0..LANES {
        if l >= m {
            break;
        }
        let i = *i.get_unchecked(l) as usize;
        let j = *j.get_unchecked(l) as usize;
        let si = base.add(i - lo);
        add_to((*si).f.as_mut_ptr(), f[l]);
        add_to((*si).t.as_mut_ptr(), ti[l]);
        if SPILL && j >= hi {
            let (mut fl, mut tl) = ([0.0; LANES], [0.0; LANES]);
            _mm256_storeu_pd(fl.as_mut_ptr(), f[l]);
            _mm256_storeu_pd(tl.as_mut_ptr(), tj[l]);
            let (f, tj) = (
                DVec3::new(fl[0], fl[1], fl[2]),
                DVec3::new(tl[0], tl[1], tl[2]),
            );
            pair_sums::add_to_spill(out, j - hi, f, tj);
        } else {
            let sj = base.add(j - lo);
            let fj = (*sj).f.as_mut_ptr();
            _mm256_store_pd(fj, _mm256_load_pd(fj).sub(f[l]));
            add_to((*sj).t.as_mut_ptr(), tj[l]);
        }
    }
}

/// `base[idx[l]]` in lane l.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn gather(idx: &[i32; LANES], base: *const f64) -> __m256d {
    let v = _mm_loadu_si128(idx.as_ptr() as *const __m128i);
    _mm256_i32gather_pd::<8>(base, v)
}

/// The x, y and z of `v[idx[l]]` in lane l, `v` a `[DVec3]` (repr(C): x, y, z) viewed as f64:
/// four masked three-element loads (the fourth element is not read) and a transpose.
///
/// # Safety
/// The CPU must have AVX2; `v + 3 idx[l]` must be valid for reads of 3 f64 for every lane.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn load3(idx: &[i32; LANES], v: *const f64) -> [__m256d; 3] {
    let three = _mm256_setr_epi64x(-1, -1, -1, 0);
    let row = |l: usize| _mm256_maskload_pd(v.add(3 * idx[l] as usize), three);
    let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
    let xz01 = _mm256_unpacklo_pd(r0, r1); // x0 x1 z0 z1
    let y01 = _mm256_unpackhi_pd(r0, r1); // y0 y1 0 0
    let xz23 = _mm256_unpacklo_pd(r2, r3);
    let y23 = _mm256_unpackhi_pd(r2, r3);
    [
        _mm256_permute2f128_pd::<0x20>(xz01, xz23),
        _mm256_permute2f128_pd::<0x20>(y01, y23),
        _mm256_permute2f128_pd::<0x31>(xz01, xz23),
    ]
}

/// Writes lane l of `s[0..3]` to the three f64 at `v + 3 idx[l]` for the lanes `l < m`.
///
/// # Safety
/// The CPU must have AVX2; `v + 3 idx[l]` valid for writes of 3 f64 for every lane `< m`, and
/// distinct.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn store3(m: usize, idx: &[i32; LANES], v: *mut f64, s: [__m256d; 3]) {
    let xy02 = _mm256_unpacklo_pd(s[0], s[1]); // x0 y0 x2 y2
    let xy13 = _mm256_unpackhi_pd(s[0], s[1]); // x1 y1 x3 y3
    let z02 = _mm256_unpacklo_pd(s[2], s[2]); // z0 z0 z2 z2
    let z13 = _mm256_unpackhi_pd(s[2], s[2]);
    let rows = [
        _mm256_permute2f128_pd::<0x20>(xy02, z02), // x0 y0 z0 z0
        _mm256_permute2f128_pd::<0x20>(xy13, z13),
        _mm256_permute2f128_pd::<0x31>(xy02, z02),
        _mm256_permute2f128_pd::<0x31>(xy13, z13),
    ];
    for (l, r) in rows.iter().enumerate().take(m) {
        let p = v.add(3 * idx[l] as usize);
        _mm_storeu_pd(p, _mm256_castpd256_pd128(*r));
        _mm_store_sd(p.add(2), _mm256_extractf128_pd::<1>(*r));
    }
}

/// What the law reads of one vector of queued contacts, before the kinematics: the separations
/// `d` = x_i - x_j (m), radii (m), masses (kg), relative velocity (m/s), spins (rad/s), the
/// pair constants (as [`hertz_history_law`] takes them) and the histories (m).
#[derive(Clone, Copy)]
struct Inputs<T = __m256d> {
    d: [T; 3],
    ri: T,
    rj: T,
    mi: T,
    mj: T,
    v_rel: [T; 3],
    wi: [T; 3],
    wj: [T; 3],
    k: [T; 6],
    xi0: [T; 3],
}

impl Inputs {
    /// The inputs of two vectors, side by side.
    #[inline(always)]
    fn zip(a: &Self, b: &Self) -> Inputs<[__m256d; 2]> {
        let one = |x: __m256d, y: __m256d| [x, y];
        Inputs {
            d: zip3(a.d, b.d),
            ri: one(a.ri, b.ri),
            rj: one(a.rj, b.rj),
            mi: one(a.mi, b.mi),
            mj: one(a.mj, b.mj),
            v_rel: zip3(a.v_rel, b.v_rel),
            wi: zip3(a.wi, b.wi),
            wj: zip3(a.wj, b.wj),
            k: [0, 1, 2, 3, 4, 5].map(|c| [a.k[c], b.k[c]]),
            xi0: zip3(a.xi0, b.xi0),
        }
    }
}

/// The inputs of queued contacts `c..c + 4` and their list entries (lanes past the queue's
/// length take its later slots: earlier entries or the initial zeros, valid indices whose
/// results are dropped).
///
/// # Safety
/// The CPU must support AVX2; as [`hertz_history_pairs`] for the indices and `hist`; `c + 4`
/// at most the queue's capacity.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn inputs<const EQUAL: bool>(
    q: &Queue,
    c: usize,
    single: &[__m256d; 6],
    eq: &EqualSpheres<__m256d>,
    props: &PropTable,
    inp: &PassInput<'_>,
    hist: *mut f64,
) -> (Inputs, [i32; LANES]) {
    let four = |a: &[i32; QUEUE_CAP]| -> [i32; LANES] {
        let mut v = [0; LANES];
        v.copy_from_slice(&a[c..c + LANES]);
        v
    };
    let (ia, ja, ka) = (four(&q.i), four(&q.j), four(&q.k));
    let (ri, rj, mi, mj) = if EQUAL {
        (eq.r, eq.r, eq.m, eq.m)
    } else {
        (
            gather(&ia, inp.radius.as_ptr()),
            gather(&ja, inp.radius.as_ptr()),
            gather(&ia, inp.mass.as_ptr()),
            gather(&ja, inp.mass.as_ptr()),
        )
    };
    // d = x_i - x_j as the scan computed it
    let d = [
        _mm256_loadu_pd(q.d[0].as_ptr().add(c)),
        _mm256_loadu_pd(q.d[1].as_ptr().add(c)),
        _mm256_loadu_pd(q.d[2].as_ptr().add(c)),
    ];
    let (vel, omega) = (
        inp.vel.as_ptr() as *const f64,
        inp.omega.as_ptr() as *const f64,
    );
    let v_rel = sub3(&load3(&ia, vel), &load3(&ja, vel));
    let (wi, wj) = (load3(&ia, omega), load3(&ja, omega));
    // pair constants
    let k = if EQUAL || props.n_materials() == 1 {
        *single
    } else {
        // offsets of the lanes' PairProps in the table viewed as f64
        let stride_row = (props.n_materials() + 1) * PROPS_STRIDE;
        let p4 = [0, 1, 2, 3].map(|l| {
            let (a, b) = (ia[l] as usize, ja[l] as usize);
            (inp.material[a] as usize * stride_row + inp.material[b] as usize * PROPS_STRIDE) as i32
        });
        let base = props.as_slice().as_ptr() as *const f64;
        let field = |off: usize| gather(&p4, base.add(off / 8));
        let e = field(core::mem::offset_of!(PairProps, e_star));
        let g = field(core::mem::offset_of!(PairProps, g_star));
        let beta = field(core::mem::offset_of!(PairProps, beta));
        [
            _mm256_set1_pd(2.0).mul(e),
            _mm256_set1_pd(8.0).mul(g),
            _mm256_set1_pd(4.0 / 3.0).mul(e),
            _mm256_set1_pd(-2.0 * SQRT_5_6).mul(beta),
            field(core::mem::offset_of!(PairProps, st_over_sn_sqrt)),
            field(core::mem::offset_of!(PairProps, mu)),
        ]
    };
    let xi0 = load3(&ka, hist);
    let inputs = Inputs {
        d,
        ri,
        rj,
        mi,
        mj,
        v_rel,
        wi,
        wj,
        k,
        xi0,
    };
    (inputs, ka)
}

/// The scalar kinematics of `run_pass` and the law ([`hertz_history_law`]) on one vector of
/// contacts or two in lockstep ([`Wide`]); `eq` broadcast to `T` where `EQUAL`. The force on
/// i, the torques on i and j and the new histories.
///
/// # Safety
/// The CPU must support AVX2.
#[inline(always)]
unsafe fn kinematics_and_law<const KEEP_ATTRACTIVE: bool, const EQUAL: bool, T: Wide>(
    c: &Inputs<T>,
    eq: &EqualSpheres<__m256d>,
    dt: T,
) -> ([T; 3], [T; 3], [T; 3], [T; 3]) {
    let Inputs {
        d, ri, rj, mi, mj, ..
    } = *c;
    let rs = ri.add(rj);
    let dist = dot(&d, &d).sqrt();
    let delta = rs.sub(dist);
    let inv_dist = T::splat(_mm256_set1_pd(1.0)).div(dist);
    let n = scale3(&d, inv_dist);
    let (r_eff, m_eff) = if EQUAL {
        (T::splat(eq.r_eff), T::splat(eq.m_eff))
    } else {
        (ri.mul(rj).div(rs), mi.mul(mj).div(mi.add(mj)))
    };
    let half = T::splat(_mm256_set1_pd(0.5));
    let kin = Kinematics {
        n,
        delta,
        r_eff,
        m_eff,
        v_rel: c.v_rel,
        c_i: ri.sub(half.mul(delta)),
        c_j: rj.sub(half.mul(delta)),
        wi: c.wi,
        wj: c.wj,
    };
    hertz_history_law::<KEEP_ATTRACTIVE, T>(&kin, &c.k, c.xi0, dt)
}

/// One vector of queued contacts `c..c + m` (lanes from `m` on are computed and dropped): the
/// scalar kinematics of `run_pass`, then [`crate::laws::ContactLaw::contact`] with
/// `HertzMindlin` and `TotalHistory`, operation for operation; the new histories stored.
#[allow(clippy::too_many_arguments)]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn contact_lanes<const KEEP_ATTRACTIVE: bool, const EQUAL: bool>(
    q: &Queue,
    c: usize,
    m: usize,
    single: &[__m256d; 6],
    eq: &EqualSpheres<__m256d>,
    props: &PropTable,
    inp: &PassInput<'_>,
    hist: *mut f64,
) -> Results {
    let (a, ka) = inputs::<EQUAL>(q, c, single, eq, props, inp, hist);
    let dt = _mm256_set1_pd(inp.dt);
    let (f, ti, tj, s) = kinematics_and_law::<KEEP_ATTRACTIVE, EQUAL, __m256d>(&a, eq, dt);
    store3(m, &ka, hist, s);
    Results { f, ti, tj }
}

/// Two vectors of queued contacts, `c..c + 4` (all four queued) and `c + 4..c + 4 + m2`, as
/// [`contact_lanes`] computes each, the two in lockstep ([`super::avx2_wide`]). The histories
/// are read for both before either is written: the queued entries are distinct, so only
/// dropped lanes could read a history the first vector writes.
#[allow(clippy::too_many_arguments)]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn contact_lanes2<const KEEP_ATTRACTIVE: bool, const EQUAL: bool>(
    q: &Queue,
    c: usize,
    m2: usize,
    single: &[__m256d; 6],
    eq: &EqualSpheres<__m256d>,
    props: &PropTable,
    inp: &PassInput<'_>,
    hist: *mut f64,
) -> (Results, Results) {
    let (a, ka) = inputs::<EQUAL>(q, c, single, eq, props, inp, hist);
    let (b, kb) = inputs::<EQUAL>(q, c + LANES, single, eq, props, inp, hist);
    let ab = Inputs::zip(&a, &b);
    let dt = <[__m256d; 2]>::splat(_mm256_set1_pd(inp.dt));
    let (f, ti, tj, s) = kinematics_and_law::<KEEP_ATTRACTIVE, EQUAL, [__m256d; 2]>(&ab, eq, dt);
    let ((fa, fb), (tia, tib), (tja, tjb), (sa, sb)) =
        (unzip3(f), unzip3(ti), unzip3(tj), unzip3(s));
    store3(LANES, &ka, hist, sa);
    store3(m2, &kb, hist, sb);
    (
        Results {
            f: fa,
            ti: tia,
            tj: tja,
        },
        Results {
            f: fb,
            ti: tib,
            tj: tjb,
        },
    )
}

/// The contact kinematics of one vector of contacts (or two in lockstep, [`Wide`]), in the
/// scalar [`crate::laws::ContactKinematics`]'s terms.
#[derive(Clone, Copy)]
pub(super) struct Kinematics<T = __m256d> {
    pub n: [T; 3],
    pub delta: T,
    pub r_eff: T,
    pub m_eff: T,
    pub v_rel: [T; 3],
    pub c_i: T,
    pub c_j: T,
    pub wi: [T; 3],
    pub wj: [T; 3],
}

/// [`crate::laws::ContactLaw::contact`] with `HertzMindlin` and `TotalHistory`, operation for
/// operation, on four contacts (`T = __m256d`) or eight (two vectors in lockstep, see
/// [`super::avx2_wide`]): the pair constants `k` (2 E*, 8 G*, 4/3 E*, -2 sqrt(5/6) beta,
/// sqrt(S_t/S_n), mu), the tangential history `xi0` (m) and the step `dt` (s) in; the force on
/// i (N), the torques on i and j (N m) and the new history out.
///
/// Always inlined, into the pair kernel and the wall law ([`super::avx2_walls`]): left to the
/// compiler with two callers it was called instead, passing its twelve result vectors through
/// memory (14.6% of the profile's samples in that call alone), and a `target_feature`
/// function cannot be forced inline.
///
/// # Safety
/// The CPU must support AVX2.
#[inline(always)]
pub(super) unsafe fn hertz_history_law<const KEEP_ATTRACTIVE: bool, T: Wide>(
    kin: &Kinematics<T>,
    k: &[T; 6],
    xi0: [T; 3],
    dt: T,
) -> ([T; 3], [T; 3], [T; 3], [T; 3]) {
    let [two_e, eight_g, four_thirds_e, mtsb, st_over_sn_sqrt, mu] = *k;
    let Kinematics {
        n,
        delta,
        r_eff,
        m_eff,
        v_rel,
        c_i,
        c_j,
        wi,
        wj,
    } = *kin;

    // ContactLaw::contact: normal part (HertzMindlin::normal)
    let vn = dot(&v_rel, &n);
    let sqrtval = r_eff.mul(delta).sqrt();
    let sn = two_e.mul(sqrtval);
    let st = eight_g.mul(sqrtval);
    let kn = four_thirds_e.mul(sqrtval);
    let gamma_n = mtsb.mul(sn.mul(m_eff).sqrt());
    let gamma_t = gamma_n.mul(st_over_sn_sqrt);
    let fn_elastic = kn.mul(delta);
    let mut fn_total = fn_elastic.sub(gamma_n.mul(vn));
    let zero = T::splat(_mm256_setzero_pd());
    if !KEEP_ATTRACTIVE {
        let attractive = fn_total.lt(zero);
        fn_total = fn_total.blend(zero, attractive);
    }
    let mut force = scale3(&n, fn_total);

    // tangential kinematics
    let vt = sub3(&v_rel, &scale3(&n, vn));
    let w = add3(&scale3(&wi, c_i), &scale3(&wj, c_j));
    let vtr = sub3(&vt, &cross(&w, &n));

    // TotalHistory::tangential
    let mut s = add3(&xi0, &scale3(&vtr, dt));
    s = sub3(&s, &scale3(&n, dot(&s, &n)));
    let mut ft = scale3(&s, neg(st));
    let ft_shear2 = dot(&ft, &ft);
    let ft_friction = mu.mul(abs(fn_total));
    let sliding = ft_shear2.gt(ft_friction.mul(ft_friction));
    // sticking: viscous damping
    let ft_stick = sub3(&ft, &scale3(&vtr, gamma_t));
    if sliding.none() {
        ft = ft_stick;
    } else {
        // sliding: scale back onto the Coulomb cone (the square root and the division only
        // when a lane slides; for the others they are computed and not taken); a zero
        // displacement stops the force instead
        let s_zero = s[0].eq(zero).and(s[1].eq(zero)).and(s[2].eq(zero));
        let capped = s_zero.andnot(sliding);
        let stopped = sliding.and(s_zero);
        let ratio = ft_friction.div(ft_shear2.sqrt());
        let ft_cap = scale3(&ft, ratio);
        let s_cap = scale3(&s, ratio);
        ft = blend3(&ft_stick, &ft_cap, sliding);
        ft = blend3(&ft, &[zero; 3], stopped);
        s = blend3(&s, &s_cap, capped);
    }

    force = add3(&force, &ft);
    let nxf = cross(&n, &ft);
    let mnxf = [neg(nxf[0]), neg(nxf[1]), neg(nxf[2])];
    let torque_i = scale3(&mnxf, c_i);
    let torque_j = scale3(&mnxf, c_j);
    (force, torque_i, torque_j, s)
}
