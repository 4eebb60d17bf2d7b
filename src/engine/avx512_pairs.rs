//! The particle–particle part of the force pass, eight contacts per AVX-512 vector.
//!
//! It implements one composition of [`crate::laws`]: the Hertz normal part
//! ([`crate::laws::HertzMindlin`], either clamp) with the total-history tangential part
//! ([`crate::laws::TotalHistory`]) and no rolling part, which is LIGGGHTS
//! `model hertz tangential history` and the default of every zero-age scene. The equations, sign
//! convention and units are those of the scalar parts (see their doc comments; Hertz 1882,
//! Mindlin 1949, Tsuji et al. 1992 eq. 13, Cundall & Strack 1979):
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
//! scalar code's order (no fused multiply-add, correctly rounded square roots and divisions,
//! no reciprocal estimates), and the forces are added to the particles in the scalar code's
//! order. The two paths therefore give identical bits, which `tests/vector_kernel.rs` checks;
//! the speed comes from doing eight contacts' arithmetic at once, not from cheaper arithmetic.
//!
//! How: the list entries of the pass's rows are scanned eight at a time across row ends (the
//! row of each entry from the list's `owner` array; gathered positions and radii, the radii
//! broadcast instead when all spheres are equal; a pair that does not touch gets its history
//! zeroed, as in the scalar path); the touching pairs, with the separation the scan
//! computed, are compressed into a queue on the stack; every eight queued pairs are gathered
//! into vectors and evaluated, and their forces and torques added in queue order.

#![cfg(target_arch = "x86_64")]

use super::force_pass::{PassInput, PassOutput};
use super::pair_prefetch::PartnerPrefetch;
use super::pair_sums;
use crate::laws::hertz_mindlin::SQRT_5_6;
use crate::laws::{PairProps, PropTable};
use core::arch::x86_64::*;

/// Whether this CPU runs the kernel (AVX-512 F and VL).
pub fn cpu_supports() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
}

/// Touching pairs queued before they are evaluated (a multiple of 8).
const QUEUE: usize = 64;
/// Room for one more vector of entries past a full queue.
const QUEUE_CAP: usize = QUEUE + LANES;
const LANES: usize = 8;

/// f64 stride of [`PairProps`] in the property table, for gathers.
const PROPS_STRIDE: usize = core::mem::size_of::<PairProps>() / 8;

/// Queued touching pairs: particle indices i, j, list entry k (from the first entry of the
/// pass) and the separation x_i - x_j the scan computed (kept so that the evaluation does not
/// gather both positions again), in list order.
struct Queue {
    len: usize,
    i: [i32; QUEUE_CAP],
    j: [i32; QUEUE_CAP],
    k: [i32; QUEUE_CAP],
    d: [[f64; QUEUE_CAP]; 3],
}

/// Per-pair constants in the form the scalar law computes them (same roundings).
#[derive(Clone, Copy)]
pub(super) struct LawConsts {
    pub two_e: f64,
    pub eight_g: f64,
    pub four_thirds_e: f64,
    pub minus_two_sqrt56_beta: f64,
    pub st_over_sn_sqrt: f64,
    pub mu: f64,
}

impl LawConsts {
    pub fn of(p: &PairProps) -> Self {
        LawConsts {
            two_e: 2.0 * p.e_star,
            eight_g: 8.0 * p.g_star,
            four_thirds_e: (4.0 / 3.0) * p.e_star,
            minus_two_sqrt56_beta: -2.0 * SQRT_5_6 * p.beta,
            st_over_sn_sqrt: p.st_over_sn_sqrt,
            mu: p.mu,
        }
    }

    /// The constants in the order the vector laws take them (`k` of `hertz_history_law`).
    pub fn in_law_order(&self) -> [f64; 6] {
        [
            self.two_e,
            self.eight_g,
            self.four_thirds_e,
            self.minus_two_sqrt56_beta,
            self.st_over_sn_sqrt,
            self.mu,
        ]
    }
}

/// The pair contacts of rows `out.lo..out.lo + out.force.len()`, exactly as the scalar pair
/// loop of [`super::force_pass::run_pass`] computes them. `owner[k]` is the row of entry `k`;
/// `hist` points at the history of list entry `row[lo]`, three f64 (the tangential
/// displacement, m) per entry.
///
/// # Safety
/// The CPU must support AVX-512 F and VL ([`cpu_supports`]); `hist` must be valid for reads
/// and writes of 3 f64 per list entry of the rows; `row`, `nbr`, `owner` (as long as `nbr`)
/// must index `inp`'s arrays,
/// which must have fewer than 2^31 / 3 entries.
#[target_feature(enable = "avx512f,avx512vl")]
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
    match EqualSpheres::of(props, inp, |x| _mm512_set1_pd(x)) {
        Some(eq) => {
            pairs::<KEEP_ATTRACTIVE, SPILL, true>(props, inp, &eq, row, nbr, owner, hist, out)
        }
        None => {
            let eq = EqualSpheres::unused(_mm512_setzero_pd());
            pairs::<KEEP_ATTRACTIVE, SPILL, false>(props, inp, &eq, row, nbr, owner, hist, out)
        }
    }
}

/// The radius (m), mass (kg), effective radius r r / (r + r) and effective mass m m / (m + m)
/// of equal spheres of one material, in every lane of a vector `V`: the vector kernels' own code
/// path for them takes these once per pass, the quotients as the scalar code takes them of equal
/// inputs, and reads the law's constants as broadcast (with a run-time choice per vector the
/// compiler took both sides' quotients and copied the constants to the stack: AVX2,
/// 2026-12-22).
pub(super) struct EqualSpheres<V> {
    pub r: V,
    pub m: V,
    pub r_eff: V,
    pub m_eff: V,
}

impl<V: Copy> EqualSpheres<V> {
    /// The values broadcast by `splat` if every sphere of the pass has the same radius and
    /// mass and there is one material, else `None`.
    pub fn of(props: &PropTable, inp: &PassInput<'_>, splat: impl Fn(f64) -> V) -> Option<Self> {
        let (r, m) = inp.uniform.filter(|_| props.n_materials() == 1)?;
        Some(EqualSpheres {
            r: splat(r),
            m: splat(m),
            r_eff: splat(r * r / (r + r)),
            m_eff: splat(m * m / (m + m)),
        })
    }

    /// Placeholder values for the code path of unequal spheres, which reads none of them.
    pub fn unused(zero: V) -> Self {
        EqualSpheres {
            r: zero,
            m: zero,
            r_eff: zero,
            m_eff: zero,
        }
    }
}

/// [`hertz_history_pairs`], for equal spheres of one material (`EQUAL`, whose values `eq`
/// holds) or any others.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn pairs<const KEEP_ATTRACTIVE: bool, const SPILL: bool, const EQUAL: bool>(
    props: &PropTable,
    inp: &PassInput<'_>,
    eq: &EqualSpheres<__m512d>,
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
        .map(|x| _mm512_set1_pd(x));
    let pos = inp.pos.as_ptr() as *const f64;
    // the entries of the range eight at a time, across row ends (a branch per row end would
    // be mispredicted about once per row)
    let (first, last) = (row[lo] as usize, row[hi] as usize);
    // in a large fill, the partners' data and the histories of the entries ahead (see
    // [`PartnerPrefetch`])
    let prefetch = PartnerPrefetch::new(inp, out);
    let mut k = first;
    while k < last {
        prefetch.partners::<LANES>(nbr, k);
        prefetch.histories::<LANES>(hist, k, first, last);
        let m = (last - k).min(LANES);
        if m == LANES {
            scan_vector::<EQUAL, true>(&mut q, inp, eq, pos, hist, owner, nbr, k, hist_base, 0xff);
        } else {
            let mask = (1u8 << m) - 1;
            scan_vector::<EQUAL, false>(&mut q, inp, eq, pos, hist, owner, nbr, k, hist_base, mask);
        }
        if q.len >= QUEUE {
            evaluate::<KEEP_ATTRACTIVE, SPILL, EQUAL>(&q, &single, eq, props, inp, hist, out, hi);
            q.len = 0;
        }
        k += LANES;
    }
    evaluate::<KEEP_ATTRACTIVE, SPILL, EQUAL>(&q, &single, eq, props, inp, hist, out, hi);
}

/// One vector of the scan: list entries `k..k + 8` (those in `mask`; `ALL` when all eight
/// are). The touching ones join the queue with the separation computed here; the others'
/// histories are cleared. Which touch: the scalar test `dist2 >= rs^2` negated, NaN counting
/// as touching as it does there.
///
/// # Safety
/// The CPU must support AVX-512 F and VL; as [`hertz_history_pairs`] for the indices and
/// `hist`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn scan_vector<const EQUAL: bool, const ALL: bool>(
    q: &mut Queue,
    inp: &PassInput<'_>,
    eq: &EqualSpheres<__m512d>,
    pos: *const f64,
    hist: *mut f64,
    owner: &[u32],
    nbr: &[u32],
    k: usize,
    hist_base: usize,
    mask: __mmask8,
) {
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let (jv, iv) = if ALL {
        (
            _mm256_loadu_si256(nbr.as_ptr().add(k) as *const __m256i),
            _mm256_loadu_si256(owner.as_ptr().add(k) as *const __m256i),
        )
    } else {
        (
            _mm256_maskz_loadu_epi32(mask, nbr.as_ptr().add(k) as *const i32),
            _mm256_maskz_loadu_epi32(mask, owner.as_ptr().add(k) as *const i32),
        )
    };
    let kv = _mm256_add_epi32(_mm256_set1_epi32((k - hist_base) as i32), lane);
    let xi = load3(mask, &lanes_of(iv), pos);
    let xj = load3(mask, &lanes_of(jv), pos);
    let (ri, rj) = if EQUAL {
        (eq.r, eq.r)
    } else {
        (
            gather(mask, iv, inp.radius.as_ptr()),
            gather(mask, jv, inp.radius.as_ptr()),
        )
    };
    let d = sub3(&xi, &xj);
    let rs = add(ri, rj);
    let touch = _mm512_mask_cmp_pd_mask::<_CMP_NGE_UQ>(mask, dot(&d, &d), mul(rs, rs));
    // not touching: a new contact starts without history (LIGGGHTS)
    let apart = mask & !touch;
    if apart != 0 {
        // the entries' histories are contiguous: three masked stores of 8 f64 each
        let h = hist.add(3 * (k - hist_base));
        let bits = SPREAD3[apart as usize];
        let zero = _mm512_setzero_pd();
        _mm512_mask_storeu_pd(h, bits as u8, zero);
        _mm512_mask_storeu_pd(h.add(8), (bits >> 8) as u8, zero);
        _mm512_mask_storeu_pd(h.add(16), (bits >> 16) as u8, zero);
    }
    // compressed in registers, stored whole (the queue has room): a compressing store to
    // memory is slow on Intel cores
    let n = q.len;
    let (ic, jc, kc) = (
        _mm256_maskz_compress_epi32(touch, iv),
        _mm256_maskz_compress_epi32(touch, jv),
        _mm256_maskz_compress_epi32(touch, kv),
    );
    _mm256_storeu_si256(q.i.as_mut_ptr().add(n) as *mut __m256i, ic);
    _mm256_storeu_si256(q.j.as_mut_ptr().add(n) as *mut __m256i, jc);
    _mm256_storeu_si256(q.k.as_mut_ptr().add(n) as *mut __m256i, kc);
    for (a, da) in d.iter().enumerate() {
        let dc = _mm512_maskz_compress_pd(touch, *da);
        _mm512_storeu_pd(q.d[a].as_mut_ptr().add(n), dc);
    }
    q.len += touch.count_ones() as usize;
}

/// Bit l of the index set bits 3l, 3l + 1, 3l + 2: a mask over 8 entries of 3 f64 each.
const SPREAD3: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut m = 0;
    while m < 256 {
        let mut l = 0;
        while l < 8 {
            if m & (1 << l) != 0 {
                t[m] |= 7 << (3 * l);
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// Forces and torques of one vector of contacts.
type Lanes = pair_sums::Lanes<LANES>;

#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn evaluate<const KEEP_ATTRACTIVE: bool, const SPILL: bool, const EQUAL: bool>(
    q: &Queue,
    single: &[__m512d; 6],
    eq: &EqualSpheres<__m512d>,
    props: &PropTable,
    inp: &PassInput<'_>,
    hist: *mut f64,
    out: &mut PassOutput<'_>,
    hi: usize,
) {
    let (mut a, mut b) = (Lanes::new(), Lanes::new());
    assert!(
        pair_sums::sums_in_range::<SPILL>(&q.i[..q.len], &q.j[..q.len], out, hi),
        "a queued pair outside the pass's particles and spill"
    );
    let mask_of = |m: usize| -> __mmask8 {
        if m >= LANES {
            0xff
        } else {
            (1u8 << m) - 1
        }
    };
    // two vectors per round: their square-root and division chains are independent, so the
    // core overlaps them; the forces are still added in queue order
    let mut c = 0;
    while c < q.len {
        let m = (q.len - c).min(LANES);
        let (k, e) = (single, eq);
        contact_lanes::<KEEP_ATTRACTIVE, EQUAL>(q, c, mask_of(m), k, e, props, inp, hist, &mut a);
        let m2 = (q.len - c - m).min(LANES);
        let c2 = c + LANES;
        if m2 > 0 {
            let mask = mask_of(m2);
            contact_lanes::<KEEP_ATTRACTIVE, EQUAL>(q, c2, mask, k, e, props, inp, hist, &mut b);
        }
        // SAFETY: checked above for the whole queue
        pair_sums::add_lanes::<SPILL, LANES>(&q.i[c..], &q.j[c..], m, &a, out, hi);
        pair_sums::add_lanes::<SPILL, LANES>(&q.i[c2..], &q.j[c2..], m2, &b, out, hi);
        c += 2 * LANES;
    }
}

#[inline]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn gather(mask: __mmask8, idx: __m256i, base: *const f64) -> __m512d {
    _mm512_mask_i32gather_pd::<8>(_mm512_setzero_pd(), mask, idx, base)
}

/// The eight lanes of an index vector, for [`load3`] and [`store3`].
#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
pub(super) unsafe fn lanes_of(v: __m256i) -> [i32; LANES] {
    let mut a = [0i32; LANES];
    _mm256_storeu_si256(a.as_mut_ptr() as *mut __m256i, v);
    a
}

/// The x, y and z of `v[idx[l]]` for the lanes `l` in `mask` (zero in the others), `v` a
/// `[DVec3]` (repr(C): x, y, z) viewed as f64: the values three gathers at the offsets 3 idx
/// give, by eight masked three-element loads and a transpose. The loads are what make it
/// cheap: on this AMD Zen 5 machine a vector of three gathers took 8-10 ns, this 3 ns (the
/// throw-away micro-benchmark of reports/performance.md, 2026-12-20).
///
/// # Safety
/// The CPU must have AVX-512 F and VL; `v + 3 idx[l]` must be valid for reads of 3 f64 for
/// every lane in `mask` (the others are not read).
#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
pub(super) unsafe fn load3(mask: __mmask8, idx: &[i32; LANES], v: *const f64) -> [__m512d; 3] {
    // the lane masks are constants when all lanes are in (nearly always)
    if mask == 0xff {
        load3_lanes::<true>(mask, idx, v)
    } else {
        load3_lanes::<false>(mask, idx, v)
    }
}

#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn load3_lanes<const ALL: bool>(
    mask: __mmask8,
    idx: &[i32; LANES],
    v: *const f64,
) -> [__m512d; 3] {
    let p = |l: usize| {
        let m = if ALL {
            0b111
        } else {
            ((mask >> l) & 1) * 0b111
        };
        _mm256_maskz_loadu_pd(m, v.wrapping_add(3 * idx[l] as usize))
    };
    // a_l = [x_l y_l z_l 0 | x_l+4 y_l+4 z_l+4 0]
    let pair = |l: usize| _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(p(l)), p(l + 4));
    let (a0, a1, a2, a3) = (pair(0), pair(1), pair(2), pair(3));
    let xz01 = _mm512_unpacklo_pd(a0, a1); // x0 x1 z0 z1 | x4 x5 z4 z5
    let y01 = _mm512_unpackhi_pd(a0, a1); // y0 y1 0 0 | y4 y5 0 0
    let xz23 = _mm512_unpacklo_pd(a2, a3);
    let y23 = _mm512_unpackhi_pd(a2, a3);
    let low = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
    let high = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    [
        _mm512_permutex2var_pd(xz01, low, xz23),
        _mm512_permutex2var_pd(y01, low, y23),
        _mm512_permutex2var_pd(xz01, high, xz23),
    ]
}

/// Writes `s[0..3]` lane `l` to the three f64 at `v + 3 idx[l]` for the lanes in `mask` (the
/// others untouched): what three scatters at the offsets 3 idx do when no two lanes share an
/// index, by a transpose and eight masked stores (3.3 ns against 9-11 ns for the scatters on
/// this machine, same micro-benchmark).
///
/// # Safety
/// The CPU must have AVX-512 F and VL; `v + 3 idx[l]` valid for writes of 3 f64 for every
/// lane in `mask`, and distinct.
#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
pub(super) unsafe fn store3(mask: __mmask8, idx: &[i32; LANES], v: *mut f64, s: [__m512d; 3]) {
    if mask == 0xff {
        store3_lanes::<true>(mask, idx, v, s)
    } else {
        store3_lanes::<false>(mask, idx, v, s)
    }
}

#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn store3_lanes<const ALL: bool>(
    mask: __mmask8,
    idx: &[i32; LANES],
    v: *mut f64,
    s: [__m512d; 3],
) {
    let xy_even = _mm512_unpacklo_pd(s[0], s[1]); // x0 y0 x2 y2 | x4 y4 x6 y6
    let xy_odd = _mm512_unpackhi_pd(s[0], s[1]); // x1 y1 x3 y3 | x5 y5 x7 y7
    let z_even = _mm512_unpacklo_pd(s[2], s[2]); // z0 z0 z2 z2 | ...
    let z_odd = _mm512_unpackhi_pd(s[2], s[2]);
    let first = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
    let second = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
    // [x y z z] of lanes (0, 2), (4, 6), (1, 3), (5, 7)
    let e0 = _mm512_permutex2var_pd(xy_even, first, z_even);
    let e1 = _mm512_permutex2var_pd(xy_even, second, z_even);
    let o0 = _mm512_permutex2var_pd(xy_odd, first, z_odd);
    let o1 = _mm512_permutex2var_pd(xy_odd, second, z_odd);
    let put = |l: usize, r: __m256d| {
        let m = if ALL {
            0b111
        } else {
            ((mask >> l) & 1) * 0b111
        };
        _mm256_mask_storeu_pd(v.wrapping_add(3 * idx[l] as usize), m, r)
    };
    put(0, _mm512_castpd512_pd256(e0));
    put(2, _mm512_extractf64x4_pd::<1>(e0));
    put(4, _mm512_castpd512_pd256(e1));
    put(6, _mm512_extractf64x4_pd::<1>(e1));
    put(1, _mm512_castpd512_pd256(o0));
    put(3, _mm512_extractf64x4_pd::<1>(o0));
    put(5, _mm512_castpd512_pd256(o1));
    put(7, _mm512_extractf64x4_pd::<1>(o1));
}

/// Eight queue entries from `c` (the queue arrays have room past `len`).
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn load8(a: &[i32; QUEUE_CAP], c: usize) -> __m256i {
    debug_assert!(c + LANES <= QUEUE_CAP);
    _mm256_loadu_si256(a.as_ptr().add(c) as *const __m256i)
}

/// -a by flipping the sign bit, as scalar negation does.
#[inline]
#[target_feature(enable = "avx512f")]
fn neg(a: __m512d) -> __m512d {
    _mm512_castsi512_pd(_mm512_xor_si512(
        _mm512_castpd_si512(a),
        _mm512_set1_epi64(i64::MIN),
    ))
}

#[inline]
#[target_feature(enable = "avx512f")]
fn add(a: __m512d, b: __m512d) -> __m512d {
    _mm512_add_pd(a, b)
}
#[inline]
#[target_feature(enable = "avx512f")]
fn sub(a: __m512d, b: __m512d) -> __m512d {
    _mm512_sub_pd(a, b)
}
#[inline]
#[target_feature(enable = "avx512f")]
fn mul(a: __m512d, b: __m512d) -> __m512d {
    _mm512_mul_pd(a, b)
}
#[inline]
#[target_feature(enable = "avx512f")]
fn div(a: __m512d, b: __m512d) -> __m512d {
    _mm512_div_pd(a, b)
}
/// (a·b) evaluated as glam does: (a_x b_x + a_y b_y) + a_z b_z.
#[inline]
#[target_feature(enable = "avx512f")]
fn dot(a: &[__m512d; 3], b: &[__m512d; 3]) -> __m512d {
    add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
}
/// a × b as glam: (a_y b_z - b_y a_z, a_z b_x - b_z a_x, a_x b_y - b_x a_y).
#[inline]
#[target_feature(enable = "avx512f")]
fn cross(a: &[__m512d; 3], b: &[__m512d; 3]) -> [__m512d; 3] {
    [
        sub(mul(a[1], b[2]), mul(b[1], a[2])),
        sub(mul(a[2], b[0]), mul(b[2], a[0])),
        sub(mul(a[0], b[1]), mul(b[0], a[1])),
    ]
}
#[inline]
#[target_feature(enable = "avx512f")]
fn scale3(a: &[__m512d; 3], s: __m512d) -> [__m512d; 3] {
    [mul(a[0], s), mul(a[1], s), mul(a[2], s)]
}
#[inline]
#[target_feature(enable = "avx512f")]
fn sub3(a: &[__m512d; 3], b: &[__m512d; 3]) -> [__m512d; 3] {
    [sub(a[0], b[0]), sub(a[1], b[1]), sub(a[2], b[2])]
}
#[inline]
#[target_feature(enable = "avx512f")]
fn add3(a: &[__m512d; 3], b: &[__m512d; 3]) -> [__m512d; 3] {
    [add(a[0], b[0]), add(a[1], b[1]), add(a[2], b[2])]
}

/// One vector of queued contacts `c..c + 8` (lanes outside `mask` are computed on zeros and
/// dropped): the scalar kinematics of `run_pass`, then [`crate::laws::ContactLaw::contact`]
/// with `HertzMindlin` and `TotalHistory`, operation for operation.
#[allow(clippy::too_many_arguments)]
#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn contact_lanes<const KEEP_ATTRACTIVE: bool, const EQUAL: bool>(
    q: &Queue,
    c: usize,
    mask: __mmask8,
    single: &[__m512d; 6],
    eq: &EqualSpheres<__m512d>,
    props: &PropTable,
    inp: &PassInput<'_>,
    hist: *mut f64,
    lanes: &mut Lanes,
) {
    let (i1, j1) = (load8(&q.i, c), load8(&q.j, c));
    let eight = |a: &[i32; QUEUE_CAP]| -> [i32; LANES] { a[c..c + LANES].try_into().unwrap() };
    let (ia, ja, ka) = (eight(&q.i), eight(&q.j), eight(&q.k));

    let (ri, rj, mi, mj) = if EQUAL {
        (eq.r, eq.r, eq.m, eq.m)
    } else {
        (
            gather(mask, i1, inp.radius.as_ptr()),
            gather(mask, j1, inp.radius.as_ptr()),
            gather(mask, i1, inp.mass.as_ptr()),
            gather(mask, j1, inp.mass.as_ptr()),
        )
    };

    // kinematics (force_pass::run_pass); d = x_i - x_j as the scan computed it
    let d = [
        _mm512_maskz_loadu_pd(mask, q.d[0].as_ptr().add(c)),
        _mm512_maskz_loadu_pd(mask, q.d[1].as_ptr().add(c)),
        _mm512_maskz_loadu_pd(mask, q.d[2].as_ptr().add(c)),
    ];
    let rs = add(ri, rj);
    let dist = _mm512_sqrt_pd(dot(&d, &d));
    let delta = sub(rs, dist);
    let inv_dist = div(_mm512_set1_pd(1.0), dist);
    let n = scale3(&d, inv_dist);
    let (r_eff, m_eff) = if EQUAL {
        (eq.r_eff, eq.m_eff)
    } else {
        (div(mul(ri, rj), rs), div(mul(mi, mj), add(mi, mj)))
    };
    let (vel, omega) = (
        inp.vel.as_ptr() as *const f64,
        inp.omega.as_ptr() as *const f64,
    );
    let vi = load3(mask, &ia, vel);
    let vj = load3(mask, &ja, vel);
    let v_rel = sub3(&vi, &vj);
    let half = _mm512_set1_pd(0.5);
    let c_i = sub(ri, mul(half, delta));
    let c_j = sub(rj, mul(half, delta));
    let wi = load3(mask, &ia, omega);
    let wj = load3(mask, &ja, omega);

    // pair constants
    let k = if EQUAL || props.n_materials() == 1 {
        *single
    } else {
        // offsets of the lanes' PairProps in the table viewed as f64
        let mut p8 = [0i32; LANES];
        let stride_row = (props.n_materials() + 1) * PROPS_STRIDE;
        for (l, p) in p8.iter_mut().enumerate().take((q.len - c).min(LANES)) {
            let (a, b) = (q.i[c + l] as usize, q.j[c + l] as usize);
            *p = (inp.material[a] as usize * stride_row + inp.material[b] as usize * PROPS_STRIDE)
                as i32;
        }
        let p8 = _mm256_loadu_si256(p8.as_ptr() as *const __m256i);
        let base = props.as_slice().as_ptr() as *const f64;
        let field = |off: usize| base.add(off / 8);
        let e = gather(mask, p8, field(core::mem::offset_of!(PairProps, e_star)));
        let g = gather(mask, p8, field(core::mem::offset_of!(PairProps, g_star)));
        let beta = gather(mask, p8, field(core::mem::offset_of!(PairProps, beta)));
        [
            mul(_mm512_set1_pd(2.0), e),
            mul(_mm512_set1_pd(8.0), g),
            mul(_mm512_set1_pd(4.0 / 3.0), e),
            mul(_mm512_set1_pd(-2.0 * SQRT_5_6), beta),
            gather(
                mask,
                p8,
                field(core::mem::offset_of!(PairProps, st_over_sn_sqrt)),
            ),
            gather(mask, p8, field(core::mem::offset_of!(PairProps, mu))),
        ]
    };
    let kin = Kinematics {
        n,
        delta,
        r_eff,
        m_eff,
        v_rel,
        c_i,
        c_j,
        wi,
        wj,
    };
    let xi0 = load3(mask, &ka, hist);
    let (force, torque_i, torque_j, s) =
        hertz_history_law::<KEEP_ATTRACTIVE>(&kin, &k, xi0, _mm512_set1_pd(inp.dt));
    store3(mask, &ka, hist, s);
    for a in 0..3 {
        _mm512_storeu_pd(lanes.f[a].as_mut_ptr(), force[a]);
        _mm512_storeu_pd(lanes.ti[a].as_mut_ptr(), torque_i[a]);
        _mm512_storeu_pd(lanes.tj[a].as_mut_ptr(), torque_j[a]);
    }
}

/// The contact kinematics of one vector of contacts, in the scalar
/// [`crate::laws::ContactKinematics`]'s terms (a wall contact has `c_j` and `wj` zero).
#[derive(Clone, Copy)]
pub(super) struct Kinematics {
    pub n: [__m512d; 3],
    pub delta: __m512d,
    pub r_eff: __m512d,
    pub m_eff: __m512d,
    pub v_rel: [__m512d; 3],
    pub c_i: __m512d,
    pub c_j: __m512d,
    pub wi: [__m512d; 3],
    pub wj: [__m512d; 3],
}

/// [`crate::laws::ContactLaw::contact`] with `HertzMindlin` and `TotalHistory`, operation for
/// operation, on eight contacts: the pair constants `k` (2 E*, 8 G*, 4/3 E*,
/// -2 sqrt(5/6) beta, sqrt(S_t/S_n), mu), the tangential history `xi0` (m) and the step `dt`
/// (s) in; the force on i (N), the torques on i and j (N m) and the new history out.
#[inline]
#[target_feature(enable = "avx512f,avx512vl")]
pub(super) fn hertz_history_law<const KEEP_ATTRACTIVE: bool>(
    kin: &Kinematics,
    k: &[__m512d; 6],
    xi0: [__m512d; 3],
    dt: __m512d,
) -> ([__m512d; 3], [__m512d; 3], [__m512d; 3], [__m512d; 3]) {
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
    let sqrtval = _mm512_sqrt_pd(mul(r_eff, delta));
    let sn = mul(two_e, sqrtval);
    let st = mul(eight_g, sqrtval);
    let kn = mul(four_thirds_e, sqrtval);
    let gamma_n = mul(mtsb, _mm512_sqrt_pd(mul(sn, m_eff)));
    let gamma_t = mul(gamma_n, st_over_sn_sqrt);
    let fn_elastic = mul(kn, delta);
    let mut fn_total = sub(fn_elastic, mul(gamma_n, vn));
    let zero = _mm512_setzero_pd();
    if !KEEP_ATTRACTIVE {
        let attractive = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(fn_total, zero);
        fn_total = _mm512_mask_blend_pd(attractive, fn_total, zero);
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
    let ft_friction = mul(mu, _mm512_abs_pd(fn_total));
    let sliding = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(ft_shear2, mul(ft_friction, ft_friction));
    let s_zero = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(s[0], zero)
        & _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(s[1], zero)
        & _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(s[2], zero);
    let capped = sliding & !s_zero;
    let stopped = sliding & s_zero;
    // sticking: viscous damping
    let ft_stick = sub3(&ft, &scale3(&vtr, gamma_t));
    if sliding == 0 {
        ft = ft_stick;
    } else {
        // sliding: scale back onto the Coulomb cone (the square root and the division only
        // when a lane slides)
        let ratio = div(ft_friction, _mm512_sqrt_pd(ft_shear2));
        let ft_cap = scale3(&ft, ratio);
        let s_cap = scale3(&s, ratio);
        for a in 0..3 {
            ft[a] = _mm512_mask_blend_pd(sliding, ft_stick[a], ft_cap[a]);
            ft[a] = _mm512_mask_blend_pd(stopped, ft[a], zero);
            s[a] = _mm512_mask_blend_pd(capped, s[a], s_cap[a]);
        }
    }

    force = add3(&force, &ft);
    let nxf = cross(&n, &ft);
    let mnxf = [neg(nxf[0]), neg(nxf[1]), neg(nxf[2])];
    let torque_i = scale3(&mnxf, c_i);
    let torque_j = scale3(&mnxf, c_j);
    (force, torque_i, torque_j, s)
}
