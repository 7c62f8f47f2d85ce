//! Shading cost per camera sample, one feature at a time: each light type, each shading mode,
//! the specular model, translucency and shadows. Each case is the same sphere-on-a-floor
//! scene (~4k triangles, 96 x 96 pixel centres) with one thing changed, traced through the
//! integrator in the renderer's tile batches on one thread; the difference to `point` is the
//! feature's cost.
//!
//! `cargo bench --bench shading`

mod common;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec4;
use refshade::integrator::{Counters, trace_batch};
use refshade::ray::Ray;
use refshade::scene::Scene;
use std::hint::black_box;
use std::time::Duration;

const POINT: &str = "position = [1.0, 2.0, 3.0, 1.0]";
const DIRECTIONAL: &str = "position = [1.0, 2.0, 3.0, 0.0]";
const SPOT: &str = "position = [1.0, 2.0, 3.0, 1.0]\nspot_direction = [-1.0, -2.0, -3.0]\n\
                    spot_cutoff_deg = 25.0\nspot_exponent = 4.0";

/// The scene with `render` lines added, one light, the sphere's shading mode and alpha.
fn scene_text(render: &str, light: &str, shading: &str, alpha: f64) -> String {
    format!(
        r#"
[camera]
eye = [0.0, 1.0, 4.0]
width = 96
height = 96
[render]
{render}
[materials.m]
diffuse = [0.8, 0.6, 0.2, {alpha}]
specular = [1.0, 1.0, 1.0]
shininess = 60.0
[[lights]]
{light}
[[objects]]
shape = "tess_sphere"
tessellation = 32
material = "m"
shading = "{shading}"
[[objects]]
shape = "box"
tessellation = 1
scale = [3.0, 0.05, 3.0]
translate = [0.0, -1.05, 0.0]
"#
    )
}

fn cases() -> Vec<(&'static str, String)> {
    let four_lights =
        [POINT, DIRECTIONAL, SPOT, "position = [-2.0, 1.0, 1.0, 1.0]"].join("\n[[lights]]\n");
    vec![
        ("point", scene_text("", POINT, "phong", 1.0)),
        ("directional", scene_text("", DIRECTIONAL, "phong", 1.0)),
        ("spot", scene_text("", SPOT, "phong", 1.0)),
        ("four_lights", scene_text("", &four_lights, "phong", 1.0)),
        ("flat", scene_text("", POINT, "flat", 1.0)),
        ("faceted", scene_text("", POINT, "faceted", 1.0)),
        ("gouraud", scene_text("", POINT, "gouraud", 1.0)),
        (
            "specular_phong",
            scene_text("specular = \"phong\"", POINT, "phong", 1.0),
        ),
        ("translucent", scene_text("", POINT, "phong", 0.5)),
        ("shadows", scene_text("shadows = true", POINT, "phong", 1.0)),
        (
            "shadows_translucent",
            scene_text("shadows = true", POINT, "phong", 0.5),
        ),
    ]
}

fn shade_all(scene: &Scene, batches: &[Vec<Ray>], out: &mut Vec<DVec4>) -> Counters {
    let mut counters = Counters::default();
    for rays in batches {
        out.resize(rays.len(), DVec4::ZERO);
        trace_batch(scene, rays, &mut out[..rays.len()], &mut counters);
        black_box(&out);
    }
    counters
}

fn shading(c: &mut Criterion) {
    let mut g = c.benchmark_group("shading");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    for (name, text) in cases() {
        let scene = Scene::from_str(&text, std::path::Path::new("benches/inline.toml"))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let batches = common::camera_batches(&scene.camera);
        let samples: usize = batches.iter().map(Vec::len).sum();
        g.throughput(Throughput::Elements(samples as u64));
        let mut out = Vec::new();
        g.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| shade_all(&scene, &batches, &mut out))
        });
    }
    g.finish();
}

criterion_group!(benches, shading);
criterion_main!(benches);
