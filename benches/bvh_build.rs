//! BVH build throughput (triangles per second), 1 thousand to 1 million triangles.
//!
//! `cargo bench --bench bvh_build`

mod common;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use refshade::accel::bvh::{BuildQuality, Bvh};
use std::hint::black_box;
use std::time::Duration;

/// tess_sphere(n) sizes: 960, 9,800, 99,224 and 998,000 triangles.
const SIZES: [u32; 4] = [16, 50, 158, 500];

fn build(c: &mut Criterion) {
    let mut g = c.benchmark_group("bvh_build");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6));
    for n in SIZES {
        let tris = common::sphere(n);
        g.throughput(Throughput::Elements(tris.len() as u64));
        let q = BuildQuality::default();
        g.bench_with_input(BenchmarkId::new(q.name(), tris.len()), &tris, |b, t| {
            b.iter(|| Bvh::build(black_box(t), q).unwrap())
        });
    }
    // The other presets at 100k and 1M triangles, for the build-time target.
    for n in [158, 500] {
        let tris = common::sphere(n);
        g.throughput(Throughput::Elements(tris.len() as u64));
        for q in [
            BuildQuality::VeryFast,
            BuildQuality::Fast,
            BuildQuality::Medium,
        ]
        .into_iter()
        .filter(|&q| q != BuildQuality::default())
        {
            g.bench_with_input(BenchmarkId::new(q.name(), tris.len()), &tris, |b, t| {
                b.iter(|| Bvh::build(black_box(t), q).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, build);
criterion_main!(benches);
