//! The render loop: the integrator (compositing, shadows), parallel tiles, progress, and the one-pixel report.

pub mod integrator;
pub mod tiles;
pub mod progress;
pub mod debug_pixel;
