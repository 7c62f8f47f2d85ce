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

    pub fn get(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[(y * self.width + x) as usize]
    }
}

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

    /// [`PixelSum::add`] of each of `cs`, in order: the same sums bit for bit, with one
    /// finiteness test for all of them and the running sum in registers (per-sample `add`
    /// stored and reloaded the sum, and glam's `is_finite` compiled to four integer tests and
    /// branches). `c - c` is +0.0 in each finite component and NaN in the others (inf - inf,
    /// NaN - NaN), so the sum of all `c - c` is +0.0 exactly when every sample is finite;
    /// otherwise the samples are added one by one.
    #[allow(clippy::eq_op)] // `c - c` is the test, on purpose.
    pub fn add_all(&mut self, cs: &[DVec4]) {
        let test = cs.iter().fold(DVec4::ZERO, |acc, &c| acc + (c - c));
        if test == DVec4::ZERO {
            let mut sum = self.sum;
            for &c in cs {
                sum += c;
            }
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
        let mut rng = crate::sampler::uniform_stream(3);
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
}
