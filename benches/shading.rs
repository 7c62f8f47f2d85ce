//! Shading cost per camera sample, one feature at a time: each light type, each shading mode,
//! the specular model, translucency and shadows. Each case is the same sphere-on-a-floor
//! scene (~4k triangles, 96 x 96 pixel centres) with one thing changed, traced through the
//! integrator in the renderer's tile batches on one thread; the difference to `point` is the
//! feature's cost.
//!
//! The `per_hit` group isolates what one shaded hit costs without traversal: the headline scene
//! (benches/scenes/sphere100k.toml: 99,224 triangles, one point light, Phong shading, Blinn
//! specular, shininess 50), its camera hits (4 jittered samples per pixel, in tile batches) traced
//! once beforehand; then the surface record alone, and the records of a batch followed by their
//! fragments, as the integrator calls them. The difference of the two is the lighting model.
//! The same hits through the shading lanes (src/shade/shade_lanes.rs), 16 at a time as the integrator
//! sends them: `lanes_refine/KERNEL` (the records alone) and `lanes_refine_and_shade/KERNEL`
//! (records, then colours without shadows), for the best kernel of this CPU and, when that is
//! avx512, for avx2 as well. Every case reports hits per second.
//!
//! `cargo bench --bench shading`

mod common;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec4;
use refshade::accel::batch::Rays;
use refshade::accel::ray::{Hit, HitKey, Ray};
use refshade::accel::traversal::Traversal;
use refshade::render::integrator::{Counters, Kernels, trace_batch};
use refshade::scene::resolved::Scene;
use refshade::shade::shade_lanes::{self, LANES, ShadingKernel};
use refshade::shade::shading::fragment;
use refshade::shade::surface::{Surface, surface};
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
        trace_batch(
            scene,
            Kernels::default(),
            rays,
            &mut out[..rays.len()],
            &mut counters,
        );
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

/// Samples per pixel of the `per_hit` group: each tile's batch is traced this many times with
/// jittered offsets, so, as in a render, consecutive batches reuse one tile's triangles.
const PER_HIT_SPP: usize = 4;

/// The headline scene's camera samples that hit, with their hits, one list per batch in the
/// renderer's order (tile by tile, sample index by sample index).
fn headline_hits() -> (Scene, Vec<Vec<(Ray, Hit)>>) {
    let scene = Scene::load(std::path::Path::new("benches/scenes/sphere100k.toml"))
        .expect("benches/scenes/sphere100k.toml");
    let mut r = common::rng(11);
    let mut batches = Vec::new();
    for centres in common::camera_batches(&scene.camera) {
        for _ in 0..PER_HIT_SPP {
            let rays: Vec<Ray> = centres
                .iter()
                .map(|c| {
                    let (dx, dy) = (r() - 0.5, r() - 0.5);
                    // Jitter the pixel-centre ray's direction within its pixel.
                    let x =
                        scene.camera.ray(0.5 + dx, 0.5 + dy).dir - scene.camera.ray(0.5, 0.5).dir;
                    Ray::new(c.origin, c.dir + x)
                })
                .collect();
            let mut hits = vec![Hit::MISS; rays.len()];
            let keys = vec![HitKey::START; rays.len()];
            scene
                .geometry
                .intersect_batch(Traversal::Auto, &rays, &keys, &mut hits);
            batches.push(
                rays.into_iter()
                    .zip(hits)
                    .filter(|(_, h)| h.is_hit())
                    .collect(),
            );
        }
    }
    (scene, batches)
}

/// One batch's hits as the shading lanes take them: rays and hits apart, and the (ray, hit)
/// index pairs of the eligible ones.
struct LaneBatch {
    rays: Vec<Ray>,
    hits: Vec<Hit>,
    items: Vec<(u32, u32)>,
}

fn per_hit(c: &mut Criterion) {
    let (scene, batches) = headline_hits();
    let hits: usize = batches.iter().map(Vec::len).sum();
    let mut g = c.benchmark_group("per_hit");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(3))
        .throughput(Throughput::Elements(hits as u64));
    g.bench_function("surface", |b| {
        b.iter(|| {
            for batch in &batches {
                for (r, h) in batch {
                    black_box(surface(&scene, r, h));
                }
            }
        })
    });
    // As the integrator does: a batch's records first, then their fragments.
    let mut list: Vec<Surface> = Vec::new();
    g.bench_function("surface_and_fragment", |b| {
        b.iter(|| {
            for batch in &batches {
                list.clear();
                list.extend(batch.iter().map(|(r, h)| surface(&scene, r, h)));
                for s in &list {
                    black_box(fragment(&scene, s, &|_| 1.0));
                }
            }
        })
    });
    let lane_batches: Vec<LaneBatch> = batches
        .iter()
        .map(|batch| {
            let (rays, hits): (Vec<Ray>, Vec<Hit>) = batch.iter().copied().unzip();
            let items = (0..hits.len() as u32)
                .filter(|&k| shade_lanes::eligible(&scene, scene.object_of(hits[k as usize].prim)))
                .map(|k| (k, k))
                .collect();
            LaneBatch { rays, hits, items }
        })
        .collect();
    let eligible: usize = lane_batches.iter().map(|b| b.items.len()).sum();
    assert_eq!(eligible, hits, "every headline hit is on a Phong mesh");
    let mut kernels = vec![ShadingKernel::best()];
    if kernels[0] == ShadingKernel::Avx512 {
        kernels.push(ShadingKernel::Avx2);
    }
    for kernel in kernels.into_iter().filter(|k| k.available()) {
        g.bench_function(BenchmarkId::new("lanes_refine", kernel.name()), |b| {
            b.iter(|| {
                for lb in &lane_batches {
                    for chunk in lb.items.chunks(LANES) {
                        black_box(shade_lanes::refine(
                            kernel,
                            &scene,
                            Rays::Structs(&lb.rays),
                            &lb.hits,
                            chunk,
                        ));
                    }
                }
            })
        });
        // As the integrator does without shadows: each chunk lit as soon as it is refined.
        g.bench_function(
            BenchmarkId::new("lanes_refine_and_shade", kernel.name()),
            |b| {
                b.iter(|| {
                    for lb in &lane_batches {
                        for chunk in lb.items.chunks(LANES) {
                            let sl = shade_lanes::refine(
                                kernel,
                                &scene,
                                Rays::Structs(&lb.rays),
                                &lb.hits,
                                chunk,
                            );
                            black_box(shade_lanes::shade(kernel, &scene, &sl, None));
                        }
                    }
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, per_hit, shading);
criterion_main!(benches);
