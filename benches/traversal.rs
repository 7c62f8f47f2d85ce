//! Traversal throughput (rays per second) on the ~100k-triangle UV sphere, per traversal
//! kernel: closest hit and occlusion, coherent camera rays and incoherent rays. Every kernel
//! returns the same hits (src/packet.rs tests); only the speed differs.
//!
//! `cargo bench --bench traversal`

mod common;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec3;
use refshade::bvh::{BuildQuality, Traversal};
use refshade::geometry::Geometry;
use refshade::ray::{Hit, HitKey, Ray};
use std::hint::black_box;
use std::time::Duration;

fn kernels() -> Vec<Traversal> {
    let mut v = vec![Traversal::Scalar];
    for t in &Traversal::ALL[2..] {
        if t.resolve() == *t {
            v.push(*t);
        }
    }
    v
}

fn closest(g: &Geometry, batches: &[Vec<Ray>]) {
    let mut hits = Vec::new();
    let mut keys = Vec::new();
    for rays in batches {
        hits.clear();
        hits.resize(rays.len(), Hit::MISS);
        keys.clear();
        keys.resize(rays.len(), HitKey::START);
        g.intersect_batch(rays, &keys, &mut hits);
        black_box(&hits);
    }
}

fn occluded(g: &Geometry, batches: &[Vec<Ray>]) {
    let mut out = Vec::new();
    let mut keys = Vec::new();
    for rays in batches {
        out.clear();
        out.resize(rays.len(), false);
        keys.clear();
        keys.resize(rays.len(), HitKey::START);
        g.occluded_batch(rays, &keys, &mut out);
        black_box(&out);
    }
}

/// Shadow rays toward the point light (1, 2, 3) from every camera hit, offset along the
/// normal, batched per tile like the integrator's.
fn shadow_batches(g: &Geometry, cam: &[Vec<Ray>]) -> Vec<Vec<Ray>> {
    let light = DVec3::new(1.0, 2.0, 3.0);
    cam.iter()
        .map(|rays| {
            let mut hits = vec![Hit::MISS; rays.len()];
            g.intersect_batch(rays, &vec![HitKey::START; rays.len()], &mut hits);
            rays.iter()
                .zip(&hits)
                .filter(|(_, h)| h.is_hit())
                .map(|(r, h)| {
                    let p = r.at(h.t);
                    let o = p + 1e-4 * p.normalize();
                    Ray {
                        origin: o,
                        dir: light - o,
                        t_max: 1.0,
                    }
                })
                .collect()
        })
        .filter(|b: &Vec<Ray>| !b.is_empty())
        .collect()
}

fn traversal(c: &mut Criterion) {
    let tris = common::sphere(common::HEADLINE_N);
    let mut geo = Geometry::new(&tris, Vec::new(), BuildQuality::Medium).unwrap();
    let cam = common::camera_batches(&common::camera(512, 512));
    let incoherent = common::incoherent_batches(1 << 16);
    let shadow = shadow_batches(&geo, &cam);
    let count = |b: &[Vec<Ray>]| b.iter().map(Vec::len).sum::<usize>() as u64;

    let mut g = c.benchmark_group("traversal");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for t in kernels() {
        geo.set_traversal(t);
        for (name, batches) in [("camera", &cam), ("incoherent", &incoherent)] {
            g.throughput(Throughput::Elements(count(batches)));
            g.bench_function(BenchmarkId::new(format!("closest/{name}"), t.name()), |b| {
                b.iter(|| closest(&geo, batches))
            });
        }
        for (name, batches) in [("shadow", &shadow), ("incoherent", &incoherent)] {
            g.throughput(Throughput::Elements(count(batches)));
            g.bench_function(
                BenchmarkId::new(format!("occluded/{name}"), t.name()),
                |b| b.iter(|| occluded(&geo, batches)),
            );
        }
    }
    g.finish();
}

criterion_group!(benches, traversal);
criterion_main!(benches);
