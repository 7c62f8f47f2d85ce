//! Helpers shared by the integration tests.
#![allow(dead_code)]

use refshade::film::image::Image;
use refshade::render::tiles::{RenderOptions, render};
use refshade::scene::resolved::Scene;
use std::path::Path;

/// A scene from TOML text; relative paths resolve against tests/.
pub fn scene(text: &str) -> Scene {
    match Scene::from_str(text, Path::new("tests/inline.toml")) {
        Ok(s) => s,
        Err(e) => panic!("scene did not load: {e}"),
    }
}

pub fn render_with(scene: &Scene, threads: usize, tile_size: u32) -> Image {
    let opts = RenderOptions {
        threads: Some(threads),
        tile_size,
        progress: false,
        ..RenderOptions::default()
    };
    render(scene, &opts).expect("render").0
}

pub fn render_scene(scene: &Scene) -> Image {
    render_with(scene, 2, 16)
}

/// Relative difference |a - b| / max(|b|, tiny).
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}
