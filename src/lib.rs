//! # refshade
//!
//! An offline reference renderer for the classic real-time shading pipeline: the local
//! illumination model of OpenGL (ambient + diffuse + specular, Phong or Blinn; point,
//! directional and spot lights; flat, Gouraud and Phong shading) evaluated by a ray caster at
//! every pixel sample, exactly where mathematics allows.
//!
//! ## From scene file to pixel
//!
//! src/ has one folder per stage. A stage imports only from itself and the stages above it in
//! this list (tests/layering.rs checks it): the same order as the data's, except that the
//! accelerator comes before the scene, which builds it from its triangles and shapes.
//!
//! ```text
//! base/     error.rs  isa.rs (instruction sets)  wide.rs (f64 lanes)  power.rs (x^s)
//!           transform.rs  memory.rs (what fits)
//! accel/    rays and the accelerator, built from the scene's triangles and shapes:
//!           ray.rs (Ray, Hit in a total order)  camera_rays.rs (camera rays in lanes)
//!           batch.rs (a batch in either form)  triangle.rs (watertight test)  analytic.rs
//!           bvh.rs (obvhs nodes, own robust traversal)  packet.rs, packet/ (8/16-ray SIMD
//!           packets, grouped)  traversal.rs (batch queries, the traversal choice)  geometry.rs
//! scene/    scene file (TOML) -> validated, resolved scene in world space:
//!           scene_file.rs (parse)  validate.rs  modes.rs (shading, back faces, clamp,
//!           specular form, sampler)  material.rs  light.rs  camera.rs  mesh.rs  obj.rs
//!           shapes.rs  teapot.rs  normals.rs  object.rs  resolved.rs (Scene)  export.rs (JSON)
//! sample/   sampler.rs (where each sample goes)  raygen.rs (a batch's camera rays in lanes)
//! shade/    hit -> colour: surface.rs (f64 record, normals, uv)  shading.rs (flat / faceted /
//!           Gouraud / Phong, back faces)  lighting.rs (OpenGL 2.1 section 2.14.1, f64)
//!           shadow.rs (the shadow ray)  shade_lanes.rs, gather.rs, shadow_lanes.rs (the same
//!           for 16 hits in f64 lanes, bit-identical)
//! film/     image.rs (f64 sums in sample order, box filter)  output.rs (EXR / PNG)
//! render/   integrator.rs (layers, compositing, shadows; the kernels it runs)  tiles.rs (the
//!           parallel tile loop, render options)  progress.rs  debug_pixel.rs (one pixel)
//! ```
//! The command line (src/main.rs, src/cli/: the benchmark harness, which also starts Mitsuba)
//! is a separate crate on top of the library.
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
