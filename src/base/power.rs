//! x^s for the lighting model's exponents: the specular shininess (n.h)^s and the spot falloff
//! ((-l).s)^exponent (OpenGL 2.1 section 2.14.1). Both exponents are usually integers (50, 128,
//! 4), and an integer power by repeated squaring (Knuth, TAOCP vol. 2, 4.6.3, algorithm A) costs
//! at most 2 log2(s) multiplies, a fraction of `powf`. Other exponents use `powf`.
//!
//! Accuracy. With unit roundoff u = 2^-53, each product rounds once: fl(a b) = a b (1 + d),
//! |d| <= u. Squaring does not just add roundings: an error in x^k is squared with it, so the
//! factor (1 + d) of a squaring at level j appears 2^(K - j) times in the result. Over the whole
//! algorithm x^s = prod over the set bits j of s of x^(2^j), where the computed x^(2^j) carries
//! at most 2^j - 1 factors (1 + d) and the popcount(s) - 1 products of the bit terms one each:
//! s - 1 factors in all. So the relative error is at most gamma_(s-1) = (s-1) u / (1 - (s-1) u)
//! (Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed., lemma 3.1), not the
//! 2 log2(s) u a count of the multiplies suggests. That is the error of changing x by
//! (s - 1) u / s < 1 ulp before an exact power, less than the rounding x itself already carries
//! (n.h is a rounded dot product), and 1.1e-12 at the largest exponent, 1e4, far inside the
//! renderer's 1e-6. Near x = 1, where highlights are, the bound is nearly reached: squaring
//! 1 - d drops d^2 with the same sign every time, so the roundings add up (measured against
//! `powf` on 2e5 bases in [1 - 40/s, 1]: 43 u at s = 50, 552 u at s = 1000, 4,800 u at s = 1e4).
//!
//! Subnormal results lose relative accuracy (so does `powf`): below 2^-1022 each product adds
//! an absolute error of at most half the smallest subnormal, 2^-1075. The bases here are cosines
//! in [0, 1] (clamped at 0, at most a few ulps above 1), so earlier absolute errors do not grow.

use std::ops::Mul;

/// Largest exponent taken by repeated squaring; larger or non-integer ones use `powf`. The scene
/// accepts no larger shininess or spot exponent (scene/material.rs and scene/resolved.rs assert
/// it), so every exponent of a valid scene is squared.
pub const MAX_SQUARING_EXPONENT: f64 = 1e4;

/// gamma_(s-1) = (s-1) u / (1 - (s-1) u): the bound on the relative error of [`pow`] against
/// the exact x^s for an integer s in [1, MAX_SQUARING_EXPONENT] and a normal result (module
/// doc). 0 for s = 0 and s = 1 (no rounding).
pub fn squaring_rel_error_bound(s: f64) -> f64 {
    let m = (s - 1.0).max(0.0) * (f64::EPSILON / 2.0);
    m / (1.0 - m)
}

/// [`squaring_rel_error_bound`] at the largest exponent: 1.11e-12.
pub const MAX_SQUARING_REL_ERROR: f64 = {
    let m = (MAX_SQUARING_EXPONENT - 1.0) * (f64::EPSILON / 2.0);
    m / (1.0 - m)
};

/// x^s, with 0^0 = 1 (as OpenGL's lighting model and `powf`): by repeated squaring when s is an
/// integer in [0, MAX_SQUARING_EXPONENT], else `powf`. For x >= 0 (the model's clamped
/// cosines); the error bound is [`squaring_rel_error_bound`].
#[inline]
pub fn pow(x: f64, s: f64) -> f64 {
    match squaring_exponent(s) {
        Some(n) => powi(x, 1.0, n),
        None => x.powf(s),
    }
}

/// The integer n of an exponent s taken by repeated squaring (an integer in
/// [0, MAX_SQUARING_EXPONENT]), None for one that needs `powf`.
#[inline]
pub fn squaring_exponent(s: f64) -> Option<u32> {
    ((0.0..=MAX_SQUARING_EXPONENT).contains(&s) && s == s.trunc()).then_some(s as u32)
}

/// x^n by right-to-left binary exponentiation: the base is squared once per bit of n and
/// multiplied into the result at each set bit (the first of those products, by `one`, is
/// exact). Generic so that f64 lanes (`shade_lanes.rs`) run the very same products.
#[inline(always)]
pub fn powi<T: Copy + Mul<Output = T>>(x: T, one: T, mut n: u32) -> T {
    let mut result = one;
    let mut base = x;
    loop {
        if n & 1 == 1 {
            result = result * base;
        }
        n >>= 1;
        if n == 0 {
            return result;
        }
        base = base * base;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::sampler::uniform_stream;

    /// glibc's `pow` is within 1 ulp of x^s (its manual's table of errors), so against it the
    /// squaring bound widens by 1 ulp of the result: 2u relative.
    const POWF_REL_ERROR: f64 = f64::EPSILON;

    /// Absolute slack for subnormal results: at most 2 * 14 products for s < 2^14, each adding
    /// up to 2^-1075 (module doc), plus `powf`'s own half subnormal: 29 * 2^-1075 < 16 * 2^-1074.
    const SUBNORMAL_ABS_ERROR: f64 = 16.0 * f64::from_bits(1);

    /// |pow(x, s) - powf(x, s)| within the bound; returns the error in units of the bound.
    fn check(x: f64, s: f64) -> f64 {
        let (got, want) = (pow(x, s), x.powf(s));
        let tol = (squaring_rel_error_bound(s) + POWF_REL_ERROR) * want.abs() + SUBNORMAL_ABS_ERROR;
        let err = (got - want).abs();
        assert!(err <= tol, "pow({x:e}, {s}) = {got:e}, powf {want:e}");
        err / tol
    }

    fn exponents() -> Vec<f64> {
        let mut s: Vec<f64> = (0..=130).map(f64::from).collect();
        s.extend([
            255.0, 256.0, 511.0, 1000.0, 1023.0, 1024.0, 4095.0, 8191.0, 8192.0, 9999.0, 1e4,
        ]);
        let mut r = uniform_stream(21);
        s.extend((0..200).map(|_| (r() * MAX_SQUARING_EXPONENT).floor()));
        s
    }

    #[test]
    fn zero_to_the_zero_is_one() {
        assert_eq!(pow(0.0, 0.0), 1.0);
        assert_eq!(pow(0.3, 0.0), 1.0);
        assert_eq!(pow(0.0, 1.0), 0.0);
        assert_eq!(pow(0.0, 50.0), 0.0);
        assert_eq!(pow(1.0, 1e4), 1.0);
    }

    #[test]
    fn squaring_matches_powf_within_its_bound() {
        let mut r = uniform_stream(5);
        let mut bases: Vec<f64> = (0..300).map(|_| r()).collect();
        // Near 1, where the highlight is: 1 - k ulp and 1 + k ulp (cosines round above 1).
        for k in 0..64u64 {
            bases.push(f64::from_bits(1f64.to_bits() - k));
            bases.push(f64::from_bits(1f64.to_bits() + k));
            bases.push(1.0 - k as f64 * 1e-9);
        }
        // Near 0 and below the normal range.
        bases.extend([
            0.0, 1e-300, 2.2e-308, 1e-310, 5e-324, 1e-20, 1e-4, 0.5, 0.999,
        ]);
        let mut worst: f64 = 0.0;
        for s in exponents() {
            for &x in &bases {
                worst = worst.max(check(x, s));
            }
        }
        assert!(worst <= 1.0);
    }

    #[test]
    fn non_integer_exponents_are_powf() {
        for s in [0.5, 1.25, 49.999, 60.1, 1e4 - 0.5] {
            for x in [0.0, 1e-3, 0.5, 0.999] {
                assert_eq!(pow(x, s).to_bits(), x.powf(s).to_bits(), "{x} {s}");
            }
        }
    }

    #[test]
    fn bound_at_the_largest_exponent() {
        assert_eq!(
            squaring_rel_error_bound(MAX_SQUARING_EXPONENT),
            MAX_SQUARING_REL_ERROR
        );
        const { assert!(MAX_SQUARING_REL_ERROR < 1.2e-12) };
        assert_eq!(squaring_rel_error_bound(1.0), 0.0);
    }
}
