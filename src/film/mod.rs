//! Pixels: the film's sums and the image files.

pub mod image;
pub mod output;
