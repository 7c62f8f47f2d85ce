//! Samples and camera rays: the samplers (pure functions of pixel, sample index and seed) and the camera rays of a batch, generated in SIMD lanes.

pub mod raygen;
pub mod sampler;
