//! refshade: an offline reference renderer for the classic OpenGL shading pipeline.
//!
//! (The crate documentation, with the path from scene file to pixel and the conventions, is
//! written as the modules land.)

pub mod analytic;
pub mod bvh;
pub mod geometry;
pub mod mesh;
pub mod ray;
pub mod transform;
pub mod triangle;

// Geometry (shapes, normals) and intersection (triangle, bvh, analytic, geometry) modules are
// being written; they are declared here as they land.
