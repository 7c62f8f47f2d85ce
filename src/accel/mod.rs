//! Rays, hits and the accelerator: the triangle and analytic-shape tests, the BVH and its SIMD packet traversal.

pub mod ray;
pub mod camera_rays;
pub mod triangle;
pub mod analytic;
pub mod bvh;
pub mod packet;
pub mod geometry;
