//! The film: per-pixel accumulation of samples and the finished image.
//!
//! Reconstruction is a box filter of radius 1/2 (each sample counts for its own pixel with
//! weight 1). Samples are summed in f64 in sample-index order, so the result is independent of
//! threads and tiles. A sample with a non-finite component is discarded and counted; the pixel
//! is the mean of the remaining samples (0 if none remain).

use glam::DVec4;

/// A linear RGBA image, premultiplied alpha (alpha = coverage), row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 4]>,
    /// Extra layers (EXR only).
    pub layers: Vec<LayerData>,
}

/// An extra image layer: named channels, one value per pixel each.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerData {
    pub name: &'static str,
    pub channels: Vec<(&'static str, Channel)>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Channel {
    F32(Vec<f32>),
    U32(Vec<u32>),
}

impl Image {
    pub fn new(width: u32, height: u32) -> Image {
        Image {
            width,
            height,
            pixels: vec![[0.0; 4]; width as usize * height as usize],
            layers: Vec::new(),
        }
    }

    /// [`Image::new`], with an error instead of an abort when the memory cannot be had.
    pub fn try_new(width: u32, height: u32) -> Result<Image, String> {
        Ok(Image {
            width,
            height,
            pixels: crate::base::memory::try_vec(
                width as usize * height as usize,
                [0.0; 4],
                "the image's pixels",
            )?,
            layers: Vec::new(),
        })
    }

    pub fn get(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[(y * self.width + x) as usize]
    }
}

/// Pixels whose sums [`PixelSum::add_rows`] advances side by side: four chains of additions
/// in flight hide the adder's 4-cycle latency (two registers per `DVec4` in SSE2, so eight
/// chains).
const LOCKSTEP: usize = 4;

/// The running sum of one pixel's samples.
#[derive(Clone, Copy, Debug, Default)]
pub struct PixelSum {
    sum: DVec4,
    count: u32,
    pub discarded: u32,
}

impl PixelSum {
    pub fn add(&mut self, c: DVec4) {
        if c.is_finite() {
            self.sum += c;
            self.count += 1;
        } else {
            self.discarded += 1;
        }
    }

    /// [`PixelSum::add`] of each of `cs`, in order: the same sums bit for bit, with the running
    /// sum in registers and no test per sample (per-sample `add` stored and reloaded the sum,
    /// and glam's `is_finite` compiled to four integer tests and branches). A sum that ends
    /// finite had only finite terms (an infinity or a NaN among them would leave the sum
    /// infinite or NaN), so every sample counts; a sum that does not is done again sample by
    /// sample from the old value.
    pub fn add_all(&mut self, cs: &[DVec4]) {
        let sum = cs.iter().fold(self.sum, |sum, &c| sum + c);
        self.commit_or_add(sum, cs);
    }

    /// [`PixelSum::add_all`] of `cs.chunks(g)` to `sums` (pixel `p` takes `cs[p * g..][..g]`),
    /// the same sums bit for bit. The sum of one pixel is a chain of `g` dependent additions
    /// (4 cycles each); here [`LOCKSTEP`] pixels add their `j`-th samples side by side, so the
    /// chains overlap while each pixel's samples are still added in order.
    pub fn add_rows(sums: &mut [PixelSum], cs: &[DVec4], g: usize) {
        assert_eq!(cs.len(), sums.len() * g);
        let mut sums_left = sums.chunks_exact_mut(LOCKSTEP);
        let mut cs_left = cs.chunks_exact(LOCKSTEP * g);
        for (sums, cs) in (&mut sums_left).zip(&mut cs_left) {
            let mut acc: [DVec4; LOCKSTEP] = std::array::from_fn(|p| sums[p].sum);
            for j in 0..g {
                for (p, acc) in acc.iter_mut().enumerate() {
                    *acc += cs[p * g + j];
                }
            }
            for (p, sum) in sums.iter_mut().enumerate() {
                sum.commit_or_add(acc[p], &cs[p * g..(p + 1) * g]);
            }
        }
        let rest = sums_left.into_remainder().iter_mut();
        for (sum, cs) in rest.zip(cs_left.remainder().chunks(g.max(1))) {
            sum.add_all(cs);
        }
    }

    /// `sum`, the running sum plus every one of `cs` in order, if it is finite (see
    /// [`PixelSum::add_all`]); else [`PixelSum::add`] of each.
    fn commit_or_add(&mut self, sum: DVec4, cs: &[DVec4]) {
        if sum.is_finite() {
            self.sum = sum;
            self.count += cs.len() as u32;
        } else {
            for &c in cs {
                self.add(c);
            }
        }
    }

    pub fn value(&self) -> [f32; 4] {
        if self.count == 0 {
            return [0.0; 4];
        }
        (self.sum / self.count as f64).as_vec4().to_array()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bits of a sum, so +0.0 and -0.0 differ.
    fn bits(p: &PixelSum) -> ([u64; 4], u32, u32) {
        (p.sum.to_array().map(f64::to_bits), p.count, p.discarded)
    }

    #[test]
    fn add_all_equals_add_per_sample_bitwise() {
        let special = [
            0.0,
            -0.0,
            1e308,
            -1e308,
            1e-310,
            f64::INFINITY,
            f64::NAN,
            0.1,
        ];
        let mut rng = crate::sample::sampler::uniform_stream(3);
        let mut value = || {
            let r = rng();
            if r < 0.5 {
                special[(r * 16.0) as usize]
            } else {
                (r - 0.75) * 1e3
            }
        };
        for len in 0..=16 {
            for _ in 0..200 {
                let cs: Vec<DVec4> = (0..len)
                    .map(|_| DVec4::new(value(), value(), value(), value()))
                    .collect();
                let (mut one, mut all) = (PixelSum::default(), PixelSum::default());
                for &c in &cs {
                    one.add(c);
                }
                all.add_all(&cs);
                assert_eq!(bits(&one), bits(&all), "{cs:?}");
            }
        }
    }

    #[test]
    fn add_rows_equals_add_all_per_pixel_bitwise() {
        let mut rng = crate::sample::sampler::uniform_stream(5);
        let mut value = || {
            let r = rng();
            // One sample in 64 not finite, so some pixels of a row take add_all's slow path.
            match (r * 128.0) as u32 {
                0 => f64::NAN,
                1 => f64::NEG_INFINITY,
                _ => (r - 0.5) * 1e3,
            }
        };
        for pixels in 0..=9 {
            for g in 1..=16 {
                let start: Vec<PixelSum> = (0..pixels)
                    .map(|_| {
                        let mut p = PixelSum::default();
                        p.add(DVec4::new(value(), value(), value(), value()));
                        p
                    })
                    .collect();
                let cs: Vec<DVec4> = (0..pixels * g)
                    .map(|_| DVec4::new(value(), value(), value(), value()))
                    .collect();
                let mut rows = start.clone();
                PixelSum::add_rows(&mut rows, &cs, g);
                for (p, (row, mut one)) in rows.iter().zip(start).enumerate() {
                    one.add_all(&cs[p * g..(p + 1) * g]);
                    assert_eq!(bits(row), bits(&one), "pixel {p} of {pixels}, g = {g}");
                }
            }
        }
    }
}
