//! Where in a pixel each camera sample goes. Samplers are pure functions of (pixel, sample
//! index, seed), as pbrt's are, so the image never depends on thread count or tile size.
//!
//! The full set of samplers and reconstruction filters comes with the anti-aliasing work; the
//! core has these four, averaged with a box filter of radius 1/2 (each sample counts for its
//! own pixel only, with weight 1).

pub use crate::scene::modes::{SamplerKind, grid_side};

impl SamplerKind {
    /// The offset in [0, 1)^2 of sample `index` of `spp` within pixel (px, py).
    pub fn offset(self, px: u32, py: u32, index: u32, spp: u32, seed: u64) -> (f64, f64) {
        match self {
            SamplerKind::Center => (0.5, 0.5),
            SamplerKind::Grid => {
                let n = grid_side(spp).unwrap_or(1);
                let (k, l) = (index % n, index / n);
                ((k as f64 + 0.5) / n as f64, (l as f64 + 0.5) / n as f64)
            }
            SamplerKind::Jittered => {
                let n = grid_side(spp).unwrap_or(1);
                let (k, l) = (index % n, index / n);
                let (a, b) = uniform2(px, py, index, seed);
                ((k as f64 + a) / n as f64, (l as f64 + b) / n as f64)
            }
            SamplerKind::Random => uniform2(px, py, index, seed),
        }
    }
}

/// Two uniform numbers in [0, 1) for (pixel, sample, seed): a stateless hash, never 1.0.
///
/// These three are `#[inline(always)]` so that `raygen.rs` can call them per SIMD lane: inlined
/// into its lane loops they vectorise, and every lane computes exactly this function.
#[inline(always)]
pub fn uniform2(px: u32, py: u32, index: u32, seed: u64) -> (f64, f64) {
    let h =
        hash64(seed ^ (px as u64) << 32 ^ (py as u64) << 12 ^ index as u64 ^ 0x9E37_79B9_7F4A_7C15);
    let h = hash64(h ^ (py as u64).rotate_left(47) ^ (index as u64).rotate_left(23));
    (to_unit(h >> 32), to_unit(h & 0xFFFF_FFFF))
}

/// A 32-bit integer to [0, 1): the top 24 bits times 2^-24, so 1.0 is never produced
/// (hard-cases E1) and the value is exact in f32 and f64.
#[inline(always)]
fn to_unit(x: u64) -> f64 {
    ((x as u32) >> 8) as f64 * (1.0 / (1u64 << 24) as f64)
}

/// SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mix.
#[inline(always)]
pub fn hash64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The SplitMix64 stream from `seed` as uniform f64 in [0, 1) (53 bits): a fixed, seeded
/// sequence for tests and benchmarks, with no external RNG.
pub fn uniform_stream(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        let z = hash64(s);
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_are_cell_centres() {
        let pts: Vec<_> = (0..4)
            .map(|i| SamplerKind::Grid.offset(3, 4, i, 4, 9))
            .collect();
        assert_eq!(
            pts,
            vec![(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)]
        );
    }

    #[test]
    fn jittered_samples_stay_in_their_strata_and_below_one() {
        for i in 0..16 {
            let (x, y) = SamplerKind::Jittered.offset(7, 1, i, 16, 3);
            let (k, l) = ((i % 4) as f64, (i / 4) as f64);
            assert!(x >= k / 4.0 && x < (k + 1.0) / 4.0, "{i}: {x}");
            assert!(y >= l / 4.0 && y < (l + 1.0) / 4.0, "{i}: {y}");
        }
        assert!(to_unit(u32::MAX as u64) < 1.0);
    }

    #[test]
    fn random_sampler_mean_is_one_half() {
        // 4 sigma of the mean of n uniforms: 4 * sqrt(1/12 / n).
        let n = 100_000;
        let tol = 4.0 * (1.0 / 12.0 / n as f64).sqrt();
        let mean: f64 = (0..n)
            .map(|i| SamplerKind::Random.offset(i % 97, i / 97, i, 1, 5).0)
            .sum::<f64>()
            / n as f64;
        assert!((mean - 0.5).abs() < tol, "{mean}");
    }

    #[test]
    fn spp_rules() {
        assert!(SamplerKind::Center.check_spp(1).is_ok());
        assert!(SamplerKind::Center.check_spp(4).is_err());
        assert!(SamplerKind::Grid.check_spp(9).is_ok());
        assert!(SamplerKind::Jittered.check_spp(8).is_err());
        assert!(SamplerKind::Random.check_spp(7).is_ok());
    }
}
