//! The SIMD camera-ray generator (`raygen.rs`) equals its scalar definition,
//! `camera.ray(x + ox, y + oy)` with `(ox, oy) = sampler.offset(x, y, index, spp, seed)`, bit
//! for bit, with every kernel this CPU runs, for every sampler, both projections, odd and
//! non-square images and any seed.

use glam::DVec3;
use refshade::accel::camera_rays::CameraRays;
use refshade::accel::ray::Ray;
use refshade::base::isa::CpuKernel;
use refshade::sample::raygen::{Kernel, MAX_GROUP, RayGen};
use refshade::sample::sampler::uniform_stream;
use refshade::scene::camera::{Camera, Projection};
use refshade::scene::modes::SamplerKind;

/// Samples per pixel tried: squares for the grid samplers, and 5 and 20 (a last group of 4
/// samples after 16) where the sampler allows them.
const SPPS: [u32; 6] = [1, 4, 5, 16, 20, 64];

/// Image sizes: 1 x 1, odd and non-square ones, the headline 512 x 512 and a non-square
/// power-of-two one (powers of two on both axes take raygen's reciprocal path; 64 x 48 has
/// one power of two and takes the division).
const SIZES: [(u32, u32); 6] = [(1, 1), (7, 5), (13, 1), (64, 48), (512, 512), (2048, 8)];

const SEEDS: [u64; 3] = [0, 1, u64::MAX];

/// Bits of everything a ray carries, so -0.0 and 0.0 (or two NaNs) never compare equal.
fn bits(r: &Ray) -> [u64; 7] {
    let (o, d) = (r.origin, r.dir);
    [o.x, o.y, o.z, d.x, d.y, d.z, r.t_max].map(f64::to_bits)
}

/// The scalar definition, as `render_tile` computed it before `raygen.rs`.
fn oracle(
    cam: &Camera,
    kind: SamplerKind,
    spp: u32,
    seed: u64,
    pixels: &[(u32, u32)],
    s0: u32,
    g: u32,
) -> Vec<Ray> {
    let mut rays = Vec::new();
    for &(x, y) in pixels {
        for index in s0..s0 + g {
            let (ox, oy) = kind.offset(x, y, index, spp, seed);
            rays.push(cam.ray(x as f64 + ox, y as f64 + oy));
        }
    }
    rays
}

/// Cameras of both projections at `(w, h)`: an axis-aligned one and one with an arbitrary
/// eye, target, up and field of view (drawn from `rng`).
fn cameras(w: u32, h: u32, rng: &mut impl FnMut() -> f64) -> Vec<Camera> {
    let mut v = |s: f64| DVec3::new(rng() - 0.5, rng() - 0.5, rng() - 0.5) * s;
    let (eye, target, up) = (v(20.0), v(2.0), v(1.0) + DVec3::Y);
    let fov = 5.0 + 150.0 * rng();
    let vh = 0.1 + 10.0 * rng();
    let mut cams = Vec::new();
    for p in [Projection::Perspective, Projection::Orthographic] {
        cams.push(
            Camera::new(
                p,
                DVec3::new(0.0, 0.0, 4.0),
                DVec3::ZERO,
                DVec3::Y,
                40.0,
                2.0,
                w,
                h,
            )
            .unwrap(),
        );
        cams.push(Camera::new(p, eye, target, up, fov, vh, w, h).unwrap());
    }
    cams
}

/// Pixels to generate: every pixel of a small image, else the corners and a random few.
fn pixels(w: u32, h: u32, rng: &mut impl FnMut() -> f64) -> Vec<(u32, u32)> {
    if w * h <= 100 {
        return (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).collect();
    }
    let mut p = vec![(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)];
    p.extend((0..60).map(|_| ((rng() * w as f64) as u32, (rng() * h as f64) as u32)));
    p
}

/// Where in its batch a generated run starts.
const AT: usize = 3;

/// Checks `kernel` against the oracle over all cases; returns how many rays it compared.
fn check_kernel(kernel: Kernel) -> usize {
    let mut rng = uniform_stream(17);
    let mut compared = 0;
    for (w, h) in SIZES {
        let pixels = pixels(w, h, &mut rng);
        for cam in cameras(w, h, &mut rng) {
            for (_, kind) in SamplerKind::NAMES {
                for spp in SPPS.into_iter().filter(|&n| kind.check_spp(n).is_ok()) {
                    for seed in SEEDS {
                        let raygen = RayGen::new(&cam, kind, spp, seed, kernel);
                        assert_eq!(raygen.kernel(), kernel);
                        // The sample groups of render_tile, and a few other group sizes.
                        let groups = (0..spp)
                            .step_by(MAX_GROUP as usize)
                            .map(|s0| (s0, MAX_GROUP.min(spp - s0)));
                        let extra = [(0, 1), (spp - 1, 1), (spp / 2, spp - spp / 2)];
                        for (s0, g) in groups
                            .chain(extra)
                            .filter(|&(_, g)| (1..=MAX_GROUP).contains(&g))
                        {
                            let group = raygen.group(s0, g);
                            // Batches of 1, 3, 17 (past one 256-ray run at g = 16) and all pixels.
                            for chunk in [1, 3, 17, pixels.len()] {
                                for px in pixels.chunks(chunk) {
                                    let want = oracle(&cam, kind, spp, seed, px, s0, g);
                                    // Written after three rays of another call, as a
                                    // batch's later sample groups are.
                                    let mut rays = CameraRays::default();
                                    rays.set_len(AT + want.len());
                                    raygen.generate(&group, px, &mut rays, AT);
                                    assert!(rays.consistent(), "{kernel:?}: f32 lanes");
                                    let got: Vec<Ray> =
                                        (0..want.len()).map(|i| rays.ray(AT + i)).collect();
                                    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                                        assert_eq!(
                                            bits(a),
                                            bits(b),
                                            "{kernel:?} {:?} {w}x{h} sampler {} spp {spp} seed {seed} samples {s0}+{g}: ray {i} of pixel {:?}: {a:?} != {b:?}",
                                            cam.projection,
                                            kind.name(),
                                            px[i / g as usize]
                                        );
                                    }
                                    compared += want.len();
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    compared
}

/// Runs the check if the CPU has the kernel; says on stderr which ran and which did not.
fn check_if_available(kernel: Kernel) {
    let test = format!("raygen {}", kernel.name());
    for k in refshade::base::isa::exercised(&test, &[kernel]) {
        let n = check_kernel(k);
        assert!(n > 1_000_000, "only {n} rays compared");
    }
}

#[test]
fn portable_kernel_equals_scalar_rays_bitwise() {
    check_if_available(Kernel::Portable);
}

#[test]
fn avx2_kernel_equals_scalar_rays_bitwise() {
    check_if_available(Kernel::Avx2);
}

#[test]
fn avx512_kernel_equals_scalar_rays_bitwise() {
    check_if_available(Kernel::Avx512);
}

#[test]
fn best_kernel_is_available() {
    assert!(Kernel::best().available());
    assert!(
        Kernel::ALL
            .iter()
            .filter(|k| k.available())
            .any(|&k| k == Kernel::best())
    );
}
