//! Sixteen f64 lanes, and 3-vectors of them: the arithmetic of [`crate::shade_lanes`], which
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
//!
//! The lanes are plain arrays with `#[inline(always)]` lane loops. They are compiled inside the
//! `#[target_feature]` entry points of `shade_lanes.rs`, where LLVM turns each loop into one or
//! four vector instructions (16 f64 = two zmm registers or four ymm: two independent
//! chains per operation, which hides some of the latency of the divisions and square roots).

// Lane loops index every array by the lane: the form LLVM vectorises, and the clearest.
#![allow(clippy::needless_range_loop)]

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Lane count.
pub const N: usize = 16;

/// Sixteen f64 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F(pub [f64; N]);

/// A lane mask: all bits set (-1) in a true lane, 0 in a false one, the layout of a vector
/// compare's result, so LLVM keeps masks in vector registers instead of bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M(pub [i64; N]);

/// A 3-vector of lanes (structure of arrays).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3 {
    pub x: F,
    pub y: F,
    pub z: F,
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                let mut r = [0.0; N];
                for i in 0..N {
                    r[i] = self.0[i] $op o.0[i];
                }
                F(r)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl F {
    #[inline(always)]
    pub fn splat(x: f64) -> F {
        F([x; N])
    }

    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> F {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = f(self.0[i]);
        }
        F(r)
    }

    #[inline(always)]
    pub fn sqrt(self) -> F {
        self.map(f64::sqrt)
    }

    /// `f64::max(x, 0.0)`.
    #[inline(always)]
    pub fn max0(self) -> F {
        self.map(|x| x.max(0.0))
    }

    /// `if self > o { self } else { o }` (glam's `max`).
    #[inline(always)]
    pub fn gt_or(self, o: F) -> F {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = if self.0[i] > o.0[i] {
                self.0[i]
            } else {
                o.0[i]
            };
        }
        F(r)
    }

    /// `if self < o { self } else { o }` (glam's `min`).
    #[inline(always)]
    pub fn lt_or(self, o: F) -> F {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = if self.0[i] < o.0[i] {
                self.0[i]
            } else {
                o.0[i]
            };
        }
        F(r)
    }

    #[inline(always)]
    pub fn cmp(self, o: F, f: impl Fn(f64, f64) -> bool) -> M {
        let mut r = [0; N];
        for i in 0..N {
            r[i] = -(f(self.0[i], o.0[i]) as i64);
        }
        M(r)
    }

    /// `surface::usable_reciprocal`: glam's `r.is_finite() && r > 0.0` as two compares.
    /// 0 < r <= MAX is false for NaN and both infinities, so it is the same test. LLVM turns
    /// `is_finite` (and a compare with infinity) into a class test that AVX-512 code took lane
    /// by lane through integer registers; a compare with MAX stays a vector compare.
    #[inline(always)]
    pub fn usable_reciprocal(self) -> M {
        self.gt(F::splat(0.0))
            .and(self.cmp(F::splat(f64::MAX), |r, m| r <= m))
    }

    #[inline(always)]
    pub fn lt(self, o: F) -> M {
        self.cmp(o, |a, b| a < b)
    }

    #[inline(always)]
    pub fn gt(self, o: F) -> M {
        self.cmp(o, |a, b| a > b)
    }

    #[inline(always)]
    pub fn ne(self, o: F) -> M {
        self.cmp(o, |a, b| a != b)
    }

    /// Lane-wise `if m { a } else { b }`.
    #[inline(always)]
    pub fn select(m: M, a: F, b: F) -> F {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = if m.0[i] != 0 { a.0[i] } else { b.0[i] };
        }
        F(r)
    }
}

impl M {
    #[inline(always)]
    pub fn splat(b: bool) -> M {
        M([-(b as i64); N])
    }

    /// Lane `i`.
    #[inline(always)]
    pub fn get(self, i: usize) -> bool {
        self.0[i] != 0
    }

    /// Sets lane `i`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, b: bool) {
        self.0[i] = -(b as i64);
    }

    #[inline(always)]
    pub fn and(self, o: M) -> M {
        let mut r = [0; N];
        for i in 0..N {
            r[i] = self.0[i] & o.0[i];
        }
        M(r)
    }

    #[inline(always)]
    pub fn or(self, o: M) -> M {
        let mut r = [0; N];
        for i in 0..N {
            r[i] = self.0[i] | o.0[i];
        }
        M(r)
    }

    #[inline(always)]
    pub fn inv(self) -> M {
        let mut r = [0; N];
        for i in 0..N {
            r[i] = !self.0[i];
        }
        M(r)
    }

    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(0, |a, &b| a | b) != 0
    }

    /// Bit `i` set where lane `i` is true.
    #[inline(always)]
    pub fn bits(self) -> u32 {
        let mut b = 0;
        for i in 0..N {
            b |= ((self.0[i] != 0) as u32) << i;
        }
        b
    }
}

impl Add for V3 {
    type Output = V3;
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl Sub for V3 {
    type Output = V3;
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

/// Component-wise product (glam's `DVec3 * DVec3`).
impl Mul for V3 {
    type Output = V3;
    #[inline(always)]
    fn mul(self, o: V3) -> V3 {
        V3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
}

/// Scalar lanes times a vector (glam's `f64 * DVec3`).
impl Mul<V3> for F {
    type Output = V3;
    #[inline(always)]
    fn mul(self, v: V3) -> V3 {
        V3::new(self * v.x, self * v.y, self * v.z)
    }
}

impl Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        let z = |f: F| f.map(|x| -x);
        V3::new(z(self.x), z(self.y), z(self.z))
    }
}

impl V3 {
    #[inline(always)]
    pub fn new(x: F, y: F, z: F) -> V3 {
        V3 { x, y, z }
    }

    #[inline(always)]
    pub fn splat(v: DVec3) -> V3 {
        V3::new(F::splat(v.x), F::splat(v.y), F::splat(v.z))
    }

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

    #[inline(always)]
    pub fn dot(self, o: V3) -> F {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }

    #[inline(always)]
    pub fn cross(self, o: V3) -> V3 {
        V3::new(
            self.y * o.z - o.y * self.z,
            self.z * o.x - o.z * self.x,
            self.x * o.y - o.x * self.y,
        )
    }

    #[inline(always)]
    pub fn length(self) -> F {
        self.dot(self).sqrt()
    }

    /// glam's `try_normalize`: the unit vector and the lanes where it exists.
    #[inline(always)]
    pub fn try_normalize(self) -> (V3, M) {
        let rcp = F::splat(1.0) / self.length();
        (rcp * self, rcp.usable_reciprocal())
    }

    /// Lane-wise `if m { a } else { b }`.
    #[inline(always)]
    pub fn select(m: M, a: V3, b: V3) -> V3 {
        V3::new(
            F::select(m, a.x, b.x),
            F::select(m, a.y, b.y),
            F::select(m, a.z, b.z),
        )
    }

    /// Lanes where some component differs from `o`'s (glam's `!=`).
    #[inline(always)]
    pub fn ne(self, o: V3) -> M {
        self.x.ne(o.x).or(self.y.ne(o.y)).or(self.z.ne(o.z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::uniform_stream;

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

    fn lanes(v: &[DVec3]) -> V3 {
        let mut r = V3::splat(DVec3::ZERO);
        for (i, &x) in v.iter().enumerate() {
            r.set(i, x);
        }
        r
    }

    #[test]
    fn every_operation_rounds_as_glam() {
        let a = vectors(1, 8 * 200);
        let b = vectors(2, 8 * 200);
        for (ca, cb) in a.chunks(N).zip(b.chunks(N)) {
            let (la, lb) = (lanes(ca), lanes(cb));
            let (nrm, ok) = la.try_normalize();
            let (dot, cross, len) = (la.dot(lb), la.cross(lb), la.length());
            let sum = la + lb;
            let diff = la - lb;
            let scaled = la.x * lb;
            for i in 0..N {
                let (x, y) = (ca[i], cb[i]);
                assert_eq!(dot.0[i].to_bits(), x.dot(y).to_bits());
                assert_eq!(len.0[i].to_bits(), x.length().to_bits());
                assert_eq!(vb(cross.lane(i)), vb(x.cross(y)));
                assert_eq!(vb(sum.lane(i)), vb(x + y));
                assert_eq!(vb(diff.lane(i)), vb(x - y));
                assert_eq!(vb(scaled.lane(i)), vb(x.x * y));
                assert_eq!(ok.get(i), x.try_normalize().is_some());
                if let Some(n) = x.try_normalize() {
                    assert_eq!(vb(nrm.lane(i)), vb(n));
                }
            }
        }
    }

    /// The edges of `try_normalize`'s test: a length whose reciprocal overflows or vanishes,
    /// infinite and NaN components, subnormal and tiny ones.
    #[test]
    fn try_normalize_exists_where_glams_does() {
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
        let (_, ok) = lanes(&edges).try_normalize();
        for (i, v) in edges.iter().enumerate() {
            assert_eq!(ok.get(i), v.try_normalize().is_some(), "{v}");
        }
    }

    #[test]
    fn max0_is_f64_max_and_gt_or_is_glams() {
        let mut x = F::splat(0.5);
        x.0[..8].copy_from_slice(&[
            f64::NAN,
            -0.0,
            0.0,
            -1.0,
            2.0,
            f64::INFINITY,
            -f64::INFINITY,
            1e-310,
        ]);
        let m = x.max0();
        let g = x.gt_or(F::splat(0.0));
        for i in 0..N {
            assert_eq!(m.0[i].to_bits(), x.0[i].max(0.0).to_bits());
            let glam = DVec3::splat(x.0[i]).max(DVec3::ZERO).x;
            assert_eq!(g.0[i].to_bits(), glam.to_bits());
        }
    }
}
