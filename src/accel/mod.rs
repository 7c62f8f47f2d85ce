//! Rays, hits and the accelerator: the triangle and analytic-shape tests, the BVH and its SIMD packet traversal.

pub mod analytic;
pub mod batch;
pub mod bvh;
pub mod camera_rays;
pub mod geometry;
pub mod packet;
pub mod ray;
pub mod traversal;
pub mod triangle;
