//! The AVX2 contact law's arithmetic on one vector of four contacts or on two vectors in
//! lockstep ([`Wide`]), so that one law ([`super::avx2_pairs::hertz_history_law`]) serves the
//! wall kernel (one vector) and the pair kernel (two).
//!
//! Why two in lockstep: the law's chain of dependent square roots and divisions (the distance,
//! sqrt(R* delta), sqrt(S_n m*), the Coulomb cap's) is long, and one vector's law is longer
//! than the core's reorder window, so the core barely overlaps one vector's chain with the
//! next one's (`perf`: most of the law's samples wait on a square root). Written as pairs of
//! instructions, the two chains run side by side within the window. Each lane still performs
//! the scalar code's IEEE operations in its order: the bits do not change. (The wall slots'
//! law in lockstep measured slower, 0.90–1.00 in alternation: it stays on one vector.)

#![cfg(target_arch = "x86_64")]

use core::arch::x86_64::*;

/// Four f64 lanes (one `__m256d`) or eight (two, in lockstep), with the IEEE operations the
/// law uses; a comparison gives a lane mask of the same shape.
///
/// # Safety
/// Every method needs a CPU with AVX2.
pub(super) trait Wide: Copy {
    unsafe fn splat(x: __m256d) -> Self;
    unsafe fn add(self, b: Self) -> Self;
    unsafe fn sub(self, b: Self) -> Self;
    unsafe fn mul(self, b: Self) -> Self;
    unsafe fn div(self, b: Self) -> Self;
    unsafe fn sqrt(self) -> Self;
    /// Bitwise and, and not-self-and-b (masks and sign bits).
    unsafe fn and(self, b: Self) -> Self;
    unsafe fn andnot(self, b: Self) -> Self;
    unsafe fn xor(self, b: Self) -> Self;
    /// Lane masks of self < b, self > b, self == b (ordered, quiet: NaN gives false).
    unsafe fn lt(self, b: Self) -> Self;
    unsafe fn gt(self, b: Self) -> Self;
    unsafe fn eq(self, b: Self) -> Self;
    /// b where `mask`'s lane is set, else self.
    unsafe fn blend(self, b: Self, mask: Self) -> Self;
    /// Whether no lane of the mask is set.
    unsafe fn none(self) -> bool;
}

impl Wide for __m256d {
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn splat(x: __m256d) -> Self {
        x
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn add(self, b: Self) -> Self {
        _mm256_add_pd(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn sub(self, b: Self) -> Self {
        _mm256_sub_pd(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn mul(self, b: Self) -> Self {
        _mm256_mul_pd(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn div(self, b: Self) -> Self {
        _mm256_div_pd(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn sqrt(self) -> Self {
        _mm256_sqrt_pd(self)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn and(self, b: Self) -> Self {
        _mm256_and_pd(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn andnot(self, b: Self) -> Self {
        _mm256_andnot_pd(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn xor(self, b: Self) -> Self {
        _mm256_xor_pd(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn lt(self, b: Self) -> Self {
        _mm256_cmp_pd::<_CMP_LT_OQ>(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn gt(self, b: Self) -> Self {
        _mm256_cmp_pd::<_CMP_GT_OQ>(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn eq(self, b: Self) -> Self {
        _mm256_cmp_pd::<_CMP_EQ_OQ>(self, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn blend(self, b: Self, mask: Self) -> Self {
        _mm256_blendv_pd(self, b, mask)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn none(self) -> bool {
        _mm256_movemask_pd(self) == 0
    }
}

/// Two vectors side by side: every operation is the one-vector operation on each.
impl Wide for [__m256d; 2] {
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn splat(x: __m256d) -> Self {
        [x, x]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn add(self, b: Self) -> Self {
        [self[0].add(b[0]), self[1].add(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn sub(self, b: Self) -> Self {
        [self[0].sub(b[0]), self[1].sub(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn mul(self, b: Self) -> Self {
        [self[0].mul(b[0]), self[1].mul(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn div(self, b: Self) -> Self {
        [self[0].div(b[0]), self[1].div(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn sqrt(self) -> Self {
        [self[0].sqrt(), self[1].sqrt()]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn and(self, b: Self) -> Self {
        [self[0].and(b[0]), self[1].and(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn andnot(self, b: Self) -> Self {
        [self[0].andnot(b[0]), self[1].andnot(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn xor(self, b: Self) -> Self {
        [self[0].xor(b[0]), self[1].xor(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn lt(self, b: Self) -> Self {
        [self[0].lt(b[0]), self[1].lt(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn gt(self, b: Self) -> Self {
        [self[0].gt(b[0]), self[1].gt(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn eq(self, b: Self) -> Self {
        [self[0].eq(b[0]), self[1].eq(b[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn blend(self, b: Self, mask: Self) -> Self {
        [self[0].blend(b[0], mask[0]), self[1].blend(b[1], mask[1])]
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn none(self) -> bool {
        _mm256_movemask_pd(_mm256_or_pd(self[0], self[1])) == 0
    }
}

/// -a by flipping the sign bit, as scalar negation does.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn neg<T: Wide>(a: T) -> T {
    a.xor(T::splat(_mm256_set1_pd(-0.0)))
}
/// |a| by clearing the sign bit, as `f64::abs` does.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn abs<T: Wide>(a: T) -> T {
    T::splat(_mm256_set1_pd(-0.0)).andnot(a)
}
/// (a·b) evaluated as glam does: (a_x b_x + a_y b_y) + a_z b_z.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn dot<T: Wide>(a: &[T; 3], b: &[T; 3]) -> T {
    a[0].mul(b[0]).add(a[1].mul(b[1])).add(a[2].mul(b[2]))
}
/// a × b as glam: (a_y b_z - b_y a_z, a_z b_x - b_z a_x, a_x b_y - b_x a_y).
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn cross<T: Wide>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [
        a[1].mul(b[2]).sub(b[1].mul(a[2])),
        a[2].mul(b[0]).sub(b[2].mul(a[0])),
        a[0].mul(b[1]).sub(b[0].mul(a[1])),
    ]
}
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn scale3<T: Wide>(a: &[T; 3], s: T) -> [T; 3] {
    [a[0].mul(s), a[1].mul(s), a[2].mul(s)]
}
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn sub3<T: Wide>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[0].sub(b[0]), a[1].sub(b[1]), a[2].sub(b[2])]
}
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn add3<T: Wide>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[0].add(b[0]), a[1].add(b[1]), a[2].add(b[2])]
}
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn blend3<T: Wide>(a: &[T; 3], b: &[T; 3], take_b: T) -> [T; 3] {
    [
        a[0].blend(b[0], take_b),
        a[1].blend(b[1], take_b),
        a[2].blend(b[2], take_b),
    ]
}

/// The two vectors of a pair of three-vectors, as a three-vector of pairs.
#[inline(always)]
pub(super) fn zip3(a: [__m256d; 3], b: [__m256d; 3]) -> [[__m256d; 2]; 3] {
    [[a[0], b[0]], [a[1], b[1]], [a[2], b[2]]]
}

/// The first and second vector of a three-vector of pairs.
#[inline(always)]
pub(super) fn unzip3(p: [[__m256d; 2]; 3]) -> ([__m256d; 3], [__m256d; 3]) {
    ([p[0][0], p[1][0], p[2][0]], [p[0][1], p[1][1], p[2][1]])
}
