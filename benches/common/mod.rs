//! Scenes and ray sets shared by the benches.
#![allow(dead_code)]

use glam::{DVec3, Vec3};
use refshade::accel::ray::Ray;
use refshade::scene::camera::{Camera, Projection};

/// `tess_sphere(n)` has 4 n (n - 1) triangles: n = 158 gives 99,224 (the headline ~100k).
pub const HEADLINE_N: u32 = 158;

/// The triangles of the unit UV sphere `tess_sphere(n)`.
pub fn sphere(n: u32) -> Vec<[Vec3; 3]> {
    let mesh = refshade::scene::shapes::tess_sphere(n).expect("sphere");
    refshade::scene::object::triangles(&mesh).collect()
}

/// The headline camera: distance 4 on +z, vertical fov 40 degrees.
pub fn camera(width: u32, height: u32) -> Camera {
    Camera::new(
        Projection::Perspective,
        DVec3::new(0.0, 0.0, 4.0),
        DVec3::ZERO,
        DVec3::Y,
        40.0,
        2.0,
        width,
        height,
    )
    .expect("camera")
}

/// Pixel-centre camera rays in the renderer's batches: 16 x 16 tiles, each tile's rays in
/// 4 x 4 pixel blocks (src/render/tiles.rs).
pub fn camera_batches(cam: &Camera) -> Vec<Vec<Ray>> {
    let ts = 16;
    let mut batches = Vec::new();
    for y0 in (0..cam.height).step_by(ts) {
        for x0 in (0..cam.width).step_by(ts) {
            let (w, h) = (16.min(cam.width - x0), 16.min(cam.height - y0));
            let mut rays = Vec::new();
            for by in (0..h).step_by(4) {
                for bx in (0..w).step_by(4) {
                    for y in by..(by + 4).min(h) {
                        for x in bx..(bx + 4).min(w) {
                            let (px, py) = ((x0 + x) as f64 + 0.5, (y0 + y) as f64 + 0.5);
                            rays.push(cam.ray(px, py));
                        }
                    }
                }
            }
            batches.push(rays);
        }
    }
    batches
}

/// The renderer's batches at 16 or more samples per pixel (src/render/tiles.rs): 4 x 4 pixel blocks,
/// each pixel's 16 samples (uniform in the pixel) consecutive, over the pixels `x0..x0 + w`,
/// `y0..y0 + h` of `cam`'s image.
pub fn sample_batches(cam: &Camera, (x0, y0): (u32, u32), (w, h): (u32, u32)) -> Vec<Vec<Ray>> {
    let mut r = rng(3);
    let mut batches = Vec::new();
    for by in (y0..y0 + h).step_by(4) {
        for bx in (x0..x0 + w).step_by(4) {
            let mut rays = Vec::new();
            for y in by..by + 4 {
                for x in bx..bx + 4 {
                    for _ in 0..16 {
                        rays.push(cam.ray(x as f64 + r(), y as f64 + r()));
                    }
                }
            }
            batches.push(rays);
        }
    }
    batches
}

pub use refshade::sample::sampler::uniform_stream as rng;

/// Incoherent rays: origins uniform in [-1.5, 1.5]^3, directions uniform on the sphere, in
/// batches of 256 (the size of a tile's batch).
pub fn incoherent_batches(count: usize) -> Vec<Vec<Ray>> {
    let mut r = rng(7);
    let rays: Vec<Ray> = (0..count)
        .map(|_| {
            let o = DVec3::new(r() * 3.0 - 1.5, r() * 3.0 - 1.5, r() * 3.0 - 1.5);
            let z = 2.0 * r() - 1.0;
            let phi = std::f64::consts::TAU * r();
            let s = (1.0 - z * z).sqrt();
            Ray::new(o, DVec3::new(s * phi.cos(), s * phi.sin(), z))
        })
        .collect();
    rays.chunks(256).map(|c| c.to_vec()).collect()
}
