//! The render loop: the integrator (compositing, shadows), parallel tiles, progress, and the one-pixel report.

pub mod debug_pixel;
pub mod integrator;
pub mod progress;
pub mod tiles;
