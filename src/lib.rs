//! # refshade
//!
//! An offline reference renderer for the classic real-time shading pipeline: the local
//! illumination model of OpenGL (ambient + diffuse + specular, Phong or Blinn; point,
//! directional and spot lights; flat, Gouraud and Phong shading) evaluated by a ray caster at
//! every pixel sample, exactly where mathematics allows.
//!
//! ## From scene file to pixel
//!
//! ```text
//! scene file (TOML)           scene_file.rs   parse: unknown keys and wrong types rejected
//!   -> validated scene        scene.rs        defaults, names -> indices, world space
//!        camera.rs  material.rs  light.rs  object.rs (transform.rs, obj.rs, shapes.rs,
//!        teapot.rs, normals.rs, mesh.rs)
//!   -> accelerator            geometry.rs     bvh.rs (obvhs nodes, own robust traversal),
//!                                             packet.rs (8/16-ray SIMD packets, grouped:
//!                                             packet/frustum.rs),
//!                                             triangle.rs (watertight test), analytic.rs
//!   -> camera rays            camera.rs, sampler.rs     one batch per tile and sample group,
//!                             raygen.rs                 generated in SIMD lanes, kept in
//!                             camera_rays.rs            lanes (f64 and f32 per field)
//!   -> hit                    ray.rs          (t, primitive) in a total order
//!   -> surface record         surface.rs      f64 refinement, normals, uv
//!   -> shading mode           shading.rs      flat / faceted / Gouraud / Phong, back faces
//!   -> lighting model         lighting.rs     OpenGL 2.1 section 2.14.1, in f64
//!   -> 16 hits at once        shade_lanes.rs  surface + shading + lighting over f64 lanes
//!                                             (wide.rs, loads: gather.rs), bit-identical
//!                                             to the three above
//!   -> compositing, shadows   integrator.rs   front-to-back through translucent surfaces;
//!                             shadow_lanes.rs 16 shadow rays at once, bit-identical
//!   -> film                   film.rs         box filter, f64 sums in sample order
//!   -> image files            output.rs       EXR float32 linear / PNG 8-bit sRGB
//! ```
//! `render.rs` runs the loop in parallel tiles, `bench.rs` times fixed scenes end to end, `export.rs` writes the resolved scene for the
//! Mitsuba and OpenGL cross-checks, `debug_pixel.rs` explains one pixel, `isa.rs` detects the
//! instruction sets the lane kernels run on, `memory.rs` refuses meshes and images that cannot
//! fit in the memory left.
//!
//! ## Conventions
//! - World space is right-handed; the camera's eye space is OpenGL's (looks down -z, +y up).
//! - Pixel (i, j) covers [i, i+1) x [j, j+1) in raster space, its centre at (i + 0.5, j + 0.5),
//!   row 0 at the top of the image.
//! - Colour is linear RGB throughout; sRGB is applied only when a PNG is written. Images are
//!   premultiplied RGBA with alpha = coverage.
//! - Geometry is stored and traversed in f32 (with an f64 fallback in the triangle test);
//!   camera rays, analytic shapes, surface records and lighting are f64.
//! - Angles are degrees in scene files (`fov_y_deg`, `cutoff_deg`) and radians inside.

pub mod accel;
pub mod base;
pub mod film;
pub mod render;
pub mod sample;
pub mod scene;
pub mod shade;
