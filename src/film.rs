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

    pub fn value(&self) -> [f32; 4] {
        if self.count == 0 {
            return [0.0; 4];
        }
        (self.sum / self.count as f64).as_vec4().to_array()
    }
}
