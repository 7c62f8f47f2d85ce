//! Pixels: the film's sums and the image files.

pub mod film;
pub mod output;
