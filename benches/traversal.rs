//! Traversal throughput (rays per second) on the ~100k-triangle UV sphere, per traversal
//! kernel: closest hit and occlusion, coherent camera rays and incoherent rays. Every kernel
//! returns the same hits (src/accel/packet.rs tests); only the speed differs.
//!
//! `cargo bench --bench traversal`
//!
//! Times are wall time by default; `REFSHADE_BENCH_CPU=1 cargo bench --bench traversal` measures
//! the thread's CPU time instead (`CLOCK_THREAD_CPUTIME_ID`), which on a shared machine does not
//! count the time the benchmark spends descheduled behind other processes (the traversal is
//! single-threaded, so on a quiet machine the two agree).

mod common;

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{BenchmarkId, Criterion, Throughput};
use glam::DVec3;
use refshade::accel::bvh::BuildQuality;
use refshade::accel::geometry::Geometry;
use refshade::accel::ray::{Hit, HitKey, Ray};
use refshade::accel::traversal::Traversal;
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

fn closest(g: &Geometry, t: Traversal, batches: &[Vec<Ray>]) {
    let mut hits = Vec::new();
    let mut keys = Vec::new();
    for rays in batches {
        hits.clear();
        hits.resize(rays.len(), Hit::MISS);
        keys.clear();
        keys.resize(rays.len(), HitKey::START);
        g.intersect_batch(t, rays, &keys, &mut hits);
        black_box(&hits);
    }
}

fn occluded(g: &Geometry, t: Traversal, batches: &[Vec<Ray>]) {
    let mut out = Vec::new();
    let mut keys = Vec::new();
    for rays in batches {
        out.clear();
        out.resize(rays.len(), false);
        keys.clear();
        keys.resize(rays.len(), HitKey::START);
        g.occluded_batch(t, rays, &keys, &mut out);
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
            g.intersect_batch(
                Traversal::Auto,
                rays,
                &vec![HitKey::START; rays.len()],
                &mut hits,
            );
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

fn traversal<M: Measurement>(c: &mut Criterion<M>) {
    let tris = common::sphere(common::HEADLINE_N);
    let geo = Geometry::new(&tris, Vec::new(), BuildQuality::Medium).unwrap();
    let cam = common::camera_batches(&common::camera(512, 512));
    // 16 samples per pixel over 128 x 128 pixels of the headline image, from its centre to
    // past the sphere's right edge (x 441): the packets of the 16- and 64-spp rows.
    let samples = common::sample_batches(&common::camera(512, 512), (320, 192), (128, 128));
    let incoherent = common::incoherent_batches(1 << 16);
    let shadow = shadow_batches(&geo, &cam);
    let count = |b: &[Vec<Ray>]| b.iter().map(Vec::len).sum::<usize>() as u64;

    let mut g = c.benchmark_group("traversal");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for t in kernels() {
        for (name, batches) in [
            ("camera", &cam),
            ("samples16", &samples),
            ("incoherent", &incoherent),
        ] {
            g.throughput(Throughput::Elements(count(batches)));
            g.bench_function(BenchmarkId::new(format!("closest/{name}"), t.name()), |b| {
                b.iter(|| closest(&geo, t, batches))
            });
        }
        for (name, batches) in [("shadow", &shadow), ("incoherent", &incoherent)] {
            g.throughput(Throughput::Elements(count(batches)));
            g.bench_function(
                BenchmarkId::new(format!("occluded/{name}"), t.name()),
                |b| b.iter(|| occluded(&geo, t, batches)),
            );
        }
    }
    g.finish();
}

/// The calling thread's CPU time.
struct ThreadCpuTime;

fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant Linux defines.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

impl Measurement for ThreadCpuTime {
    type Intermediate = Duration;
    type Value = Duration;
    fn start(&self) -> Duration {
        thread_cpu_time()
    }
    fn end(&self, start: Duration) -> Duration {
        thread_cpu_time() - start
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &NanosFormatter
    }
}

/// Nanoseconds shown as ms, throughput as Melem/s (the units of the wall-time reports).
struct NanosFormatter;

impl ValueFormatter for NanosFormatter {
    fn scale_values(&self, _typical_ns: f64, values: &mut [f64]) -> &'static str {
        values.iter_mut().for_each(|v| *v *= 1e-6);
        "ms (cpu)"
    }
    fn scale_throughputs(&self, _typical: f64, t: &Throughput, values: &mut [f64]) -> &'static str {
        let n = match *t {
            Throughput::Elements(n) | Throughput::ElementsAndBytes { elements: n, .. } => n,
            Throughput::Bytes(n) | Throughput::BytesDecimal(n) | Throughput::Bits(n) => n,
        };
        values.iter_mut().for_each(|v| *v = n as f64 * 1e3 / *v);
        "Melem/s"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

fn main() {
    if std::env::var_os("REFSHADE_BENCH_CPU").is_some_and(|v| v == "1") {
        let mut c = Criterion::default()
            .with_measurement(ThreadCpuTime)
            .configure_from_args();
        traversal(&mut c);
        c.final_summary();
    } else {
        let mut c = Criterion::default().configure_from_args();
        traversal(&mut c);
        c.final_summary();
    }
}
