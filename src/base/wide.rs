//! Sixteen f64 lanes, and 3-vectors of them: the arithmetic of [`crate::shade::shade_lanes`], which
//! shades sixteen hits at once.
//!
//! Every operation is the scalar operation of glam and `f64`, lane by lane, so a lane rounds
//! exactly as the scalar code does:
//! - `+ - * /` and `sqrt` are the correctly rounded IEEE operations; Rust never contracts a
//!   product and a sum into an FMA, and no reciprocal approximation is used.
//! - [`V3::dot`], [`V3::cross`], [`V3::try_normalize`] are glam 0.34's formulas with their
//!   association order: `dot = (x x' + y y') + z z'`, `cross.x = y z' - y' z`, ...,
//!   `try_normalize = v * (1 / sqrt(dot(v, v)))` when that factor is finite and positive.
//! - [`F::max0`] is `f64::max(x, 0.0)` (IEEE maxNum: a NaN gives 0), the scalar lighting's
//!   `cos.max(0.0)`; [`F::gt_or`] is glam's `if a > b { a } else { b }`.
//! - Comparisons are Rust's: `<`, `>`, `<=`, `>=` false when either side is NaN, `!=` true.
//!
//! Two implementations ([`Lanes`]) carry the same operations:
//! - [`Arrays`]: plain `[f64; 16]` with `#[inline(always)]` lane loops, for the portable and
//!   the AVX2 kernels, where LLVM vectorises the loops (and is the layout the rest of the
//!   renderer reads: [`crate::shade::shade_lanes::SurfaceLanes`]).
//! - [`Avx512`]: two zmm registers and two `k` masks per value, written with intrinsics. Why:
//!   left to the auto-vectoriser, the AVX-512 build of the lighting model ran a quarter of its
//!   samples in xmm and scalar remnants (selects turned into per-lane branches, 16-lane values
//!   split into 2 + 4 + 8), the same failure packet/lanes.rs documents for the f32 traversal.
//!   Its values may only be made inside the `#[target_feature]` entry points of
//!   `shade_lanes.rs` and `shadow_lanes.rs`, which run after the CPU was checked.

// Lane loops index every array by the lane: the form LLVM vectorises, and the clearest.
#![allow(clippy::needless_range_loop)]

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Lane count.
pub const N: usize = 16;

/// One implementation of sixteen f64 lanes and their masks (module documentation).
pub trait Lanes: Copy {
    /// Sixteen f64.
    type R: Copy;
    /// Sixteen booleans.
    type K: Copy;
    fn splat(x: f64) -> Self::R;
    fn load(a: [f64; N]) -> Self::R;
    fn store(r: Self::R) -> [f64; N];
    fn add(a: Self::R, b: Self::R) -> Self::R;
    fn sub(a: Self::R, b: Self::R) -> Self::R;
    fn mul(a: Self::R, b: Self::R) -> Self::R;
    fn div(a: Self::R, b: Self::R) -> Self::R;
    fn sqrt(a: Self::R) -> Self::R;
    /// `-x` (the sign bit flipped).
    fn neg(a: Self::R) -> Self::R;
    /// `x.abs()` (the sign bit cleared).
    fn abs(a: Self::R) -> Self::R;
    /// `f64::max(x, 0.0)`.
    fn max0(a: Self::R) -> Self::R;
    /// `if a > b { a } else { b }`.
    fn gt_or(a: Self::R, b: Self::R) -> Self::R;
    /// `if a < b { a } else { b }`.
    fn lt_or(a: Self::R, b: Self::R) -> Self::R;
    fn lt(a: Self::R, b: Self::R) -> Self::K;
    fn gt(a: Self::R, b: Self::R) -> Self::K;
    fn le(a: Self::R, b: Self::R) -> Self::K;
    fn ge(a: Self::R, b: Self::R) -> Self::K;
    fn ne(a: Self::R, b: Self::R) -> Self::K;
    /// `if m { a } else { b }` per lane.
    fn select(m: Self::K, a: Self::R, b: Self::R) -> Self::R;
    /// The mask of the lanes whose bit is set in `b`.
    fn mask(b: u32) -> Self::K;
    /// Every lane `b`.
    fn splat_mask(b: bool) -> Self::K;
    /// Whether some lane is true.
    fn any(m: Self::K) -> bool;
    /// Lane `i` in bit `i`.
    fn bits(m: Self::K) -> u32;
    fn and(a: Self::K, b: Self::K) -> Self::K;
    fn or(a: Self::K, b: Self::K) -> Self::K;
    fn inv(a: Self::K) -> Self::K;
}

/// Sixteen f64 lanes.
#[derive(Clone, Copy)]
pub struct F<L: Lanes = Arrays>(pub L::R);

/// Sixteen lane booleans.
#[derive(Clone, Copy)]
pub struct M<L: Lanes = Arrays>(pub L::K);

/// A 3-vector of lanes (structure of arrays).
#[derive(Clone, Copy)]
pub struct V3<L: Lanes = Arrays> {
    pub x: F<L>,
    pub y: F<L>,
    pub z: F<L>,
}

impl<L: Lanes> std::fmt::Debug for F<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "F({:?})", self.to_array())
    }
}

impl<L: Lanes> std::fmt::Debug for M<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "M({:016b})", self.bits())
    }
}

impl<L: Lanes> std::fmt::Debug for V3<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "V3 {{ x: {:?}, y: {:?}, z: {:?} }}",
            self.x, self.y, self.z
        )
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident) => {
        impl<L: Lanes> $tr for F<L> {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, o: F<L>) -> F<L> {
                F(L::$f(self.0, o.0))
            }
        }
    };
}
lane_op!(Add, add);
lane_op!(Sub, sub);
lane_op!(Mul, mul);
lane_op!(Div, div);

impl<L: Lanes> F<L> {
    #[inline(always)]
    pub fn splat(x: f64) -> F<L> {
        F(L::splat(x))
    }

    #[inline(always)]
    pub fn from_array(a: [f64; N]) -> F<L> {
        F(L::load(a))
    }

    #[inline(always)]
    pub fn to_array(self) -> [f64; N] {
        L::store(self.0)
    }

    /// The same lanes in another implementation.
    #[inline(always)]
    pub fn to<K: Lanes>(self) -> F<K> {
        F::from_array(self.to_array())
    }

    #[inline(always)]
    pub fn sqrt(self) -> F<L> {
        F(L::sqrt(self.0))
    }

    #[inline(always)]
    pub fn abs(self) -> F<L> {
        F(L::abs(self.0))
    }

    /// `f64::max(x, 0.0)`.
    #[inline(always)]
    pub fn max0(self) -> F<L> {
        F(L::max0(self.0))
    }

    /// `if self > o { self } else { o }` (glam's `max`).
    #[inline(always)]
    pub fn gt_or(self, o: F<L>) -> F<L> {
        F(L::gt_or(self.0, o.0))
    }

    /// `if self < o { self } else { o }` (glam's `min`).
    #[inline(always)]
    pub fn lt_or(self, o: F<L>) -> F<L> {
        F(L::lt_or(self.0, o.0))
    }

    /// `surface::usable_reciprocal`: glam's `r.is_finite() && r > 0.0` as two compares.
    /// 0 < r <= MAX is false for NaN and both infinities, so it is the same test. LLVM turns
    /// `is_finite` (and a compare with infinity) into a class test that AVX-512 code took lane
    /// by lane through integer registers; a compare with MAX stays a vector compare.
    #[inline(always)]
    pub fn usable_reciprocal(self) -> M<L> {
        self.gt(F::splat(0.0)).and(self.le(F::splat(f64::MAX)))
    }

    #[inline(always)]
    pub fn lt(self, o: F<L>) -> M<L> {
        M(L::lt(self.0, o.0))
    }

    #[inline(always)]
    pub fn gt(self, o: F<L>) -> M<L> {
        M(L::gt(self.0, o.0))
    }

    #[inline(always)]
    pub fn le(self, o: F<L>) -> M<L> {
        M(L::le(self.0, o.0))
    }

    #[inline(always)]
    pub fn ge(self, o: F<L>) -> M<L> {
        M(L::ge(self.0, o.0))
    }

    #[inline(always)]
    pub fn ne(self, o: F<L>) -> M<L> {
        M(L::ne(self.0, o.0))
    }

    /// Lane-wise `if m { a } else { b }`.
    #[inline(always)]
    pub fn select(m: M<L>, a: F<L>, b: F<L>) -> F<L> {
        F(L::select(m.0, a.0, b.0))
    }
}

impl<L: Lanes> M<L> {
    #[inline(always)]
    pub fn splat(b: bool) -> M<L> {
        M(L::splat_mask(b))
    }

    /// The lanes whose bit is set in `b`.
    #[inline(always)]
    pub fn from_bits(b: u32) -> M<L> {
        M(L::mask(b))
    }

    /// Lane `i`.
    #[inline(always)]
    pub fn get(self, i: usize) -> bool {
        self.bits() >> i & 1 != 0
    }

    /// Sets lane `i`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, b: bool) {
        let bits = self.bits() & !(1 << i) | (b as u32) << i;
        *self = M::from_bits(bits);
    }

    #[inline(always)]
    pub fn and(self, o: M<L>) -> M<L> {
        M(L::and(self.0, o.0))
    }

    #[inline(always)]
    pub fn or(self, o: M<L>) -> M<L> {
        M(L::or(self.0, o.0))
    }

    #[inline(always)]
    pub fn inv(self) -> M<L> {
        M(L::inv(self.0))
    }

    #[inline(always)]
    pub fn any(self) -> bool {
        L::any(self.0)
    }

    /// Bit `i` set where lane `i` is true.
    #[inline(always)]
    pub fn bits(self) -> u32 {
        L::bits(self.0)
    }

    /// The same lanes in another implementation.
    #[inline(always)]
    pub fn to<K: Lanes>(self) -> M<K> {
        M::from_bits(self.bits())
    }
}

/// The lane loops: masks are all bits set (-1) in a true lane and 0 in a false one, the
/// layout of a vector compare's result, so LLVM keeps them in vector registers.
#[derive(Clone, Copy, Debug)]
pub struct Arrays;

/// `r[i] = f(a[i], b[i])` for every lane.
#[inline(always)]
fn zip<T: Copy, U: Copy + Default>(a: [T; N], b: [T; N], f: impl Fn(T, T) -> U) -> [U; N] {
    let mut r = [U::default(); N];
    for i in 0..N {
        r[i] = f(a[i], b[i]);
    }
    r
}

/// `r[i] = f(a[i])` for every lane.
#[inline(always)]
fn each<T: Copy + Default>(a: [T; N], f: impl Fn(T) -> T) -> [T; N] {
    let mut r = [T::default(); N];
    for i in 0..N {
        r[i] = f(a[i]);
    }
    r
}

impl Lanes for Arrays {
    type R = [f64; N];
    type K = [i64; N];
    #[inline(always)]
    fn splat(x: f64) -> [f64; N] {
        [x; N]
    }
    #[inline(always)]
    fn load(a: [f64; N]) -> [f64; N] {
        a
    }
    #[inline(always)]
    fn store(r: [f64; N]) -> [f64; N] {
        r
    }
    #[inline(always)]
    fn add(a: [f64; N], b: [f64; N]) -> [f64; N] {
        zip(a, b, |x, y| x + y)
    }
    #[inline(always)]
    fn sub(a: [f64; N], b: [f64; N]) -> [f64; N] {
        zip(a, b, |x, y| x - y)
    }
    #[inline(always)]
    fn mul(a: [f64; N], b: [f64; N]) -> [f64; N] {
        zip(a, b, |x, y| x * y)
    }
    #[inline(always)]
    fn div(a: [f64; N], b: [f64; N]) -> [f64; N] {
        zip(a, b, |x, y| x / y)
    }
    #[inline(always)]
    fn sqrt(a: [f64; N]) -> [f64; N] {
        each(a, f64::sqrt)
    }
    #[inline(always)]
    fn neg(a: [f64; N]) -> [f64; N] {
        each(a, |x| -x)
    }
    #[inline(always)]
    fn abs(a: [f64; N]) -> [f64; N] {
        each(a, f64::abs)
    }
    #[inline(always)]
    fn max0(a: [f64; N]) -> [f64; N] {
        each(a, |x| x.max(0.0))
    }
    #[inline(always)]
    fn gt_or(a: [f64; N], b: [f64; N]) -> [f64; N] {
        zip(a, b, |x, y| if x > y { x } else { y })
    }
    #[inline(always)]
    fn lt_or(a: [f64; N], b: [f64; N]) -> [f64; N] {
        zip(a, b, |x, y| if x < y { x } else { y })
    }
    #[inline(always)]
    fn lt(a: [f64; N], b: [f64; N]) -> [i64; N] {
        zip(a, b, |x, y| -((x < y) as i64))
    }
    #[inline(always)]
    fn gt(a: [f64; N], b: [f64; N]) -> [i64; N] {
        zip(a, b, |x, y| -((x > y) as i64))
    }
    #[inline(always)]
    fn le(a: [f64; N], b: [f64; N]) -> [i64; N] {
        zip(a, b, |x, y| -((x <= y) as i64))
    }
    #[inline(always)]
    fn ge(a: [f64; N], b: [f64; N]) -> [i64; N] {
        zip(a, b, |x, y| -((x >= y) as i64))
    }
    #[inline(always)]
    fn ne(a: [f64; N], b: [f64; N]) -> [i64; N] {
        zip(a, b, |x, y| -((x != y) as i64))
    }
    /// A bitwise blend: written as an `if`, LLVM turns some of these selects into a branch
    /// per lane around the operand's arithmetic, which slows the AVX2 lanes where every ray
    /// hits (results/performance.md).
    #[inline(always)]
    fn select(m: [i64; N], a: [f64; N], b: [f64; N]) -> [f64; N] {
        let mut r = [0.0; N];
        for i in 0..N {
            let k = m[i] as u64;
            r[i] = f64::from_bits((a[i].to_bits() & k) | (b[i].to_bits() & !k));
        }
        r
    }
    #[inline(always)]
    fn mask(b: u32) -> [i64; N] {
        let mut r = [0; N];
        for i in 0..N {
            r[i] = -((b >> i & 1) as i64);
        }
        r
    }
    #[inline(always)]
    fn splat_mask(b: bool) -> [i64; N] {
        [-(b as i64); N]
    }
    #[inline(always)]
    fn any(m: [i64; N]) -> bool {
        m.iter().fold(0, |a, &b| a | b) != 0
    }
    #[inline(always)]
    fn bits(m: [i64; N]) -> u32 {
        let mut b = 0;
        for i in 0..N {
            b |= ((m[i] != 0) as u32) << i;
        }
        b
    }
    #[inline(always)]
    fn and(a: [i64; N], b: [i64; N]) -> [i64; N] {
        zip(a, b, |x, y| x & y)
    }
    #[inline(always)]
    fn or(a: [i64; N], b: [i64; N]) -> [i64; N] {
        zip(a, b, |x, y| x | y)
    }
    #[inline(always)]
    fn inv(a: [i64; N]) -> [i64; N] {
        each(a, |x| !x)
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::Avx512;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Lanes, N};
    use std::arch::x86_64::*;

    /// Two zmm registers (lanes 0-7, 8-15) and a `k` mask for each. Only for code inside an
    /// AVX-512 F/DQ `#[target_feature]` entry point (module documentation): its methods are
    /// `#[inline(always)]` so that they, and the intrinsics in them, inline there.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx512;

    /// Both halves through `f`. Not `array::map`, which is not inlined: its closure, and the
    /// intrinsics in it, would run outside the entry point's features.
    #[inline(always)]
    fn halves<T: Copy, U>(a: [T; 2], b: [T; 2], f: impl Fn(T, T) -> U) -> [U; 2] {
        [f(a[0], b[0]), f(a[1], b[1])]
    }

    /// Each half through `f`.
    #[inline(always)]
    fn each<T: Copy, U>(a: [T; 2], f: impl Fn(T) -> U) -> [U; 2] {
        [f(a[0]), f(a[1])]
    }

    // SAFETY (every `unsafe` block below): the intrinsics need AVX-512 F (and DQ for the mask
    // moves), which the entry points enable and `ShadingKernel::available` checked; the
    // loads and stores read and write whole local arrays of 16 f64 through unaligned
    // intrinsics.
    impl Lanes for Avx512 {
        type R = [__m512d; 2];
        type K = [__mmask8; 2];
        #[inline(always)]
        fn splat(x: f64) -> [__m512d; 2] {
            let v = unsafe { _mm512_set1_pd(x) };
            [v, v]
        }
        #[inline(always)]
        fn load(a: [f64; N]) -> [__m512d; 2] {
            unsafe {
                [
                    _mm512_loadu_pd(a.as_ptr()),
                    _mm512_loadu_pd(a.as_ptr().add(8)),
                ]
            }
        }
        #[inline(always)]
        fn store(r: [__m512d; 2]) -> [f64; N] {
            let mut a = [0.0; N];
            unsafe {
                _mm512_storeu_pd(a.as_mut_ptr(), r[0]);
                _mm512_storeu_pd(a.as_mut_ptr().add(8), r[1]);
            }
            a
        }
        #[inline(always)]
        fn add(a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
            halves(a, b, |x, y| unsafe { _mm512_add_pd(x, y) })
        }
        #[inline(always)]
        fn sub(a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
            halves(a, b, |x, y| unsafe { _mm512_sub_pd(x, y) })
        }
        #[inline(always)]
        fn mul(a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
            halves(a, b, |x, y| unsafe { _mm512_mul_pd(x, y) })
        }
        #[inline(always)]
        fn div(a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
            halves(a, b, |x, y| unsafe { _mm512_div_pd(x, y) })
        }
        #[inline(always)]
        fn sqrt(a: [__m512d; 2]) -> [__m512d; 2] {
            each(a, |x| unsafe { _mm512_sqrt_pd(x) })
        }
        #[inline(always)]
        fn neg(a: [__m512d; 2]) -> [__m512d; 2] {
            let sign = Self::splat(-0.0);
            halves(a, sign, |x, s| unsafe { _mm512_xor_pd(x, s) })
        }
        #[inline(always)]
        fn abs(a: [__m512d; 2]) -> [__m512d; 2] {
            each(a, |x| unsafe { _mm512_abs_pd(x) })
        }
        /// `maxpd(x, 0)` returns its second operand, 0, when `x` is NaN (maxNum's answer)
        /// and when both are zeros, as the scalar `f64::max` does (-0 gives +0; tested).
        #[inline(always)]
        fn max0(a: [__m512d; 2]) -> [__m512d; 2] {
            each(a, |x| unsafe { _mm512_max_pd(x, _mm512_setzero_pd()) })
        }
        /// `maxpd(a, b)` is `if a > b { a } else { b }`, NaN and signed zeros included.
        #[inline(always)]
        fn gt_or(a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
            halves(a, b, |x, y| unsafe { _mm512_max_pd(x, y) })
        }
        /// `minpd(a, b)` is `if a < b { a } else { b }`.
        #[inline(always)]
        fn lt_or(a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
            halves(a, b, |x, y| unsafe { _mm512_min_pd(x, y) })
        }
        #[inline(always)]
        fn lt(a: [__m512d; 2], b: [__m512d; 2]) -> [__mmask8; 2] {
            halves(a, b, |x, y| unsafe {
                _mm512_cmp_pd_mask::<_CMP_LT_OQ>(x, y)
            })
        }
        #[inline(always)]
        fn gt(a: [__m512d; 2], b: [__m512d; 2]) -> [__mmask8; 2] {
            halves(a, b, |x, y| unsafe {
                _mm512_cmp_pd_mask::<_CMP_GT_OQ>(x, y)
            })
        }
        #[inline(always)]
        fn le(a: [__m512d; 2], b: [__m512d; 2]) -> [__mmask8; 2] {
            halves(a, b, |x, y| unsafe {
                _mm512_cmp_pd_mask::<_CMP_LE_OQ>(x, y)
            })
        }
        #[inline(always)]
        fn ge(a: [__m512d; 2], b: [__m512d; 2]) -> [__mmask8; 2] {
            halves(a, b, |x, y| unsafe {
                _mm512_cmp_pd_mask::<_CMP_GE_OQ>(x, y)
            })
        }
        /// Rust's `!=` is true when either side is NaN: the unordered predicate.
        #[inline(always)]
        fn ne(a: [__m512d; 2], b: [__m512d; 2]) -> [__mmask8; 2] {
            halves(a, b, |x, y| unsafe {
                _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(x, y)
            })
        }
        #[inline(always)]
        fn select(m: [__mmask8; 2], a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
            unsafe {
                [
                    _mm512_mask_blend_pd(m[0], b[0], a[0]),
                    _mm512_mask_blend_pd(m[1], b[1], a[1]),
                ]
            }
        }
        #[inline(always)]
        fn mask(b: u32) -> [__mmask8; 2] {
            [b as u8, (b >> 8) as u8]
        }
        #[inline(always)]
        fn splat_mask(b: bool) -> [__mmask8; 2] {
            let k = if b { u8::MAX } else { 0 };
            [k, k]
        }
        #[inline(always)]
        fn any(m: [__mmask8; 2]) -> bool {
            m[0] | m[1] != 0
        }
        #[inline(always)]
        fn bits(m: [__mmask8; 2]) -> u32 {
            m[0] as u32 | (m[1] as u32) << 8
        }
        #[inline(always)]
        fn and(a: [__mmask8; 2], b: [__mmask8; 2]) -> [__mmask8; 2] {
            [a[0] & b[0], a[1] & b[1]]
        }
        #[inline(always)]
        fn or(a: [__mmask8; 2], b: [__mmask8; 2]) -> [__mmask8; 2] {
            [a[0] | b[0], a[1] | b[1]]
        }
        #[inline(always)]
        fn inv(a: [__mmask8; 2]) -> [__mmask8; 2] {
            [!a[0], !a[1]]
        }
    }
}

impl<L: Lanes> Add for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn add(self, o: V3<L>) -> V3<L> {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<L: Lanes> Sub for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn sub(self, o: V3<L>) -> V3<L> {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

/// Component-wise product (glam's `DVec3 * DVec3`).
impl<L: Lanes> Mul for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn mul(self, o: V3<L>) -> V3<L> {
        V3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
}

/// Scalar lanes times a vector (glam's `f64 * DVec3`).
impl<L: Lanes> Mul<V3<L>> for F<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn mul(self, v: V3<L>) -> V3<L> {
        V3::new(self * v.x, self * v.y, self * v.z)
    }
}

impl<L: Lanes> Neg for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn neg(self) -> V3<L> {
        let z = |f: F<L>| F(L::neg(f.0));
        V3::new(z(self.x), z(self.y), z(self.z))
    }
}

impl<L: Lanes> V3<L> {
    #[inline(always)]
    pub fn new(x: F<L>, y: F<L>, z: F<L>) -> V3<L> {
        V3 { x, y, z }
    }

    #[inline(always)]
    pub fn splat(v: DVec3) -> V3<L> {
        V3::new(F::splat(v.x), F::splat(v.y), F::splat(v.z))
    }

    /// The same lanes in another implementation.
    #[inline(always)]
    pub fn to<K: Lanes>(self) -> V3<K> {
        V3::new(self.x.to(), self.y.to(), self.z.to())
    }

    #[inline(always)]
    pub fn dot(self, o: V3<L>) -> F<L> {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }

    #[inline(always)]
    pub fn cross(self, o: V3<L>) -> V3<L> {
        V3::new(
            self.y * o.z - o.y * self.z,
            self.z * o.x - o.z * self.x,
            self.x * o.y - o.x * self.y,
        )
    }

    #[inline(always)]
    pub fn length(self) -> F<L> {
        self.dot(self).sqrt()
    }

    /// glam's `try_normalize`: the unit vector and the lanes where it exists.
    #[inline(always)]
    pub fn try_normalize(self) -> (V3<L>, M<L>) {
        let rcp = F::splat(1.0) / self.length();
        (rcp * self, rcp.usable_reciprocal())
    }

    /// Lane-wise `if m { a } else { b }`.
    #[inline(always)]
    pub fn select(m: M<L>, a: V3<L>, b: V3<L>) -> V3<L> {
        V3::new(
            F::select(m, a.x, b.x),
            F::select(m, a.y, b.y),
            F::select(m, a.z, b.z),
        )
    }

    /// Lanes where some component differs from `o`'s (glam's `!=`).
    #[inline(always)]
    pub fn ne(self, o: V3<L>) -> M<L> {
        self.x.ne(o.x).or(self.y.ne(o.y)).or(self.z.ne(o.z))
    }
}

impl V3<Arrays> {
    /// Lane `i` of `self` set to `v`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, v: DVec3) {
        self.x.0[i] = v.x;
        self.y.0[i] = v.y;
        self.z.0[i] = v.z;
    }

    #[inline(always)]
    pub fn lane(&self, i: usize) -> DVec3 {
        DVec3::new(self.x.0[i], self.y.0[i], self.z.0[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::sampler::uniform_stream;

    /// Random vectors with components in [-2, 2), some zero and some huge, so rounding,
    /// zero lengths and overflow are all met.
    fn vectors(seed: u64, n: usize) -> Vec<DVec3> {
        let mut u = uniform_stream(seed);
        (0..n)
            .map(|k| {
                let mut v = DVec3::new(4.0 * u() - 2.0, 4.0 * u() - 2.0, 4.0 * u() - 2.0);
                match k % 11 {
                    0 => v = DVec3::ZERO,
                    1 => v *= 1e200,
                    2 => v.y = 0.0,
                    _ => {}
                }
                v
            })
            .collect()
    }

    fn vb(v: DVec3) -> [u64; 3] {
        v.to_array().map(f64::to_bits)
    }

    fn lanes<L: Lanes>(v: &[DVec3]) -> V3<L> {
        let mut r = V3::<Arrays>::splat(DVec3::ZERO);
        for (i, &x) in v.iter().enumerate() {
            r.set(i, x);
        }
        r.to()
    }

    /// Runs `check::<L>` for every implementation this CPU has.
    macro_rules! for_every_lanes {
        ($check:ident) => {{
            use crate::base::isa::{Isa, exercised};
            let isas = exercised(
                concat!("wide ", stringify!($check)),
                &[Isa::Portable, Isa::Avx512],
            );
            $check::<Arrays>();
            #[cfg(target_arch = "x86_64")]
            if isas.contains(&Isa::Avx512) {
                #[target_feature(enable = "avx512f,avx512dq")]
                fn avx512() {
                    $check::<Avx512>();
                }
                // SAFETY: the CPU has AVX-512 F and DQ (checked just above).
                unsafe { avx512() }
            }
        }};
    }

    #[inline(always)]
    fn rounds_as_glam<L: Lanes>() {
        let a = vectors(1, 8 * 200);
        let b = vectors(2, 8 * 200);
        for (ca, cb) in a.chunks(N).zip(b.chunks(N)) {
            let (la, lb) = (lanes::<L>(ca), lanes::<L>(cb));
            let (nrm, ok) = la.try_normalize();
            let (dot, cross, len) = (la.dot(lb), la.cross(lb), la.length());
            let (nrm, dot, cross, len) = (nrm.to::<Arrays>(), dot.to_array(), cross.to(), len);
            let sum = (la + lb).to::<Arrays>();
            let diff = (la - lb).to::<Arrays>();
            let scaled = (la.x * lb).to::<Arrays>();
            let neg = (-la).to::<Arrays>();
            let abs = la.y.abs().to_array();
            let quot = (la.x / lb.y).to_array();
            let (lt, le, gt, ge, ne) = (
                la.x.lt(lb.x).bits(),
                la.x.le(lb.x).bits(),
                la.x.gt(lb.x).bits(),
                la.x.ge(lb.x).bits(),
                la.x.ne(lb.x).bits(),
            );
            let pick = F::select(la.x.lt(lb.x), la.y, lb.z).to_array();
            let len = len.to_array();
            for i in 0..N {
                let (x, y) = (ca[i], cb[i]);
                assert_eq!(dot[i].to_bits(), x.dot(y).to_bits());
                assert_eq!(len[i].to_bits(), x.length().to_bits());
                assert_eq!(vb(cross.lane(i)), vb(x.cross(y)));
                assert_eq!(vb(sum.lane(i)), vb(x + y));
                assert_eq!(vb(diff.lane(i)), vb(x - y));
                assert_eq!(vb(scaled.lane(i)), vb(x.x * y));
                assert_eq!(vb(neg.lane(i)), vb(-x));
                assert_eq!(abs[i].to_bits(), x.y.abs().to_bits());
                assert_eq!(quot[i].to_bits(), (x.x / y.y).to_bits());
                assert_eq!(lt >> i & 1 != 0, x.x < y.x);
                assert_eq!(le >> i & 1 != 0, x.x <= y.x);
                assert_eq!(gt >> i & 1 != 0, x.x > y.x);
                assert_eq!(ge >> i & 1 != 0, x.x >= y.x);
                assert_eq!(ne >> i & 1 != 0, x.x != y.x);
                let want = if x.x < y.x { x.y } else { y.z };
                assert_eq!(pick[i].to_bits(), want.to_bits());
                assert_eq!(ok.get(i), x.try_normalize().is_some());
                if let Some(n) = x.try_normalize() {
                    assert_eq!(vb(nrm.lane(i)), vb(n));
                }
            }
        }
    }

    #[test]
    fn every_operation_rounds_as_glam() {
        for_every_lanes!(rounds_as_glam);
    }

    /// The edges of `try_normalize`'s test: a length whose reciprocal overflows or vanishes,
    /// infinite and NaN components, subnormal and tiny ones.
    #[inline(always)]
    fn normalize_edges<L: Lanes>() {
        let edges = [
            DVec3::ZERO,
            DVec3::new(1e-310, 0.0, 0.0),
            DVec3::new(1e-160, 0.0, 0.0),
            DVec3::new(3e-155, -2e-155, 1e-155),
            DVec3::new(1e154, 1e154, 1e154),
            DVec3::new(1e200, 0.0, 0.0),
            DVec3::new(f64::INFINITY, 0.0, 0.0),
            DVec3::new(f64::NAN, 1.0, 0.0),
            DVec3::new(-0.0, -0.0, -1e-300),
            DVec3::new(f64::MAX, 0.0, 0.0),
            DVec3::new(f64::MIN_POSITIVE, 0.0, 0.0),
            DVec3::new(1.0, 2.0, 3.0),
        ];
        let (_, ok) = lanes::<L>(&edges).try_normalize();
        for (i, v) in edges.iter().enumerate() {
            assert_eq!(ok.get(i), v.try_normalize().is_some(), "{v}");
        }
    }

    #[test]
    fn try_normalize_exists_where_glams_does() {
        for_every_lanes!(normalize_edges);
    }

    #[inline(always)]
    fn max_and_min_edges<L: Lanes>() {
        let mut a = [0.5; N];
        a[..10].copy_from_slice(&[
            f64::NAN,
            -0.0,
            0.0,
            -1.0,
            2.0,
            f64::INFINITY,
            -f64::INFINITY,
            1e-310,
            -1e-310,
            -f64::NAN,
        ]);
        let mut b = [0.0; N];
        b[..6].copy_from_slice(&[0.0, 0.0, -0.0, f64::NAN, -0.0, 3.0]);
        let (x, y) = (F::<L>::from_array(a), F::<L>::from_array(b));
        let m = x.max0().to_array();
        let g = x.gt_or(y).to_array();
        let l = x.lt_or(y).to_array();
        let black_box = std::hint::black_box;
        for i in 0..N {
            // The scalar code's own max, not folded at compile time.
            assert_eq!(
                m[i].to_bits(),
                black_box(a[i]).max(0.0).to_bits(),
                "max0 {}",
                a[i]
            );
            let glam = DVec3::splat(a[i]).max(DVec3::splat(b[i])).x;
            assert_eq!(g[i].to_bits(), glam.to_bits(), "gt_or {} {}", a[i], b[i]);
            let glam = DVec3::splat(a[i]).min(DVec3::splat(b[i])).x;
            assert_eq!(l[i].to_bits(), glam.to_bits(), "lt_or {} {}", a[i], b[i]);
        }
    }

    #[test]
    fn max0_is_f64_max_and_gt_or_lt_or_are_glams() {
        for_every_lanes!(max_and_min_edges);
    }

    #[inline(always)]
    fn masks_round_trip<L: Lanes>() {
        for b in [0u32, 1, 0x8000, 0x00ff, 0xff00, 0xffff, 0x5a5a, 0x1234] {
            let m = M::<L>::from_bits(b);
            assert_eq!(m.bits(), b);
            assert_eq!(m.inv().bits(), !b & 0xffff);
            assert_eq!(m.and(M::from_bits(0x0ff0)).bits(), b & 0x0ff0);
            assert_eq!(m.or(M::from_bits(0x0ff0)).bits(), b | 0x0ff0);
            assert_eq!(m.any(), b != 0);
            let mut s = m;
            s.set(3, true);
            s.set(12, false);
            assert_eq!(s.bits(), (b | 8) & !(1 << 12));
            assert_eq!(M::<L>::splat(true).bits(), 0xffff);
        }
    }

    #[test]
    fn masks_keep_their_bits() {
        for_every_lanes!(masks_round_trip);
    }
}
