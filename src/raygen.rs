//! Camera rays for a batch, in SIMD lanes.
//!
//! [`SamplerKind::offset`] and [`Camera::ray`] define every camera ray and stay the oracle.
//! Called once per ray they cost about 15 % of the headline 64-spp render: each ray waits on
//! two SplitMix64 hashes and two to four f64 divisions. Here the same computation runs over a
//! whole batch in one vectorised loop (8 rays per zmm register, 4 per ymm).
//!
//! **The same rays, bit for bit.** Each lane performs the scalar code's IEEE operations in the
//! scalar code's order: [`uniform2`] itself per lane (integer operations, exact at any lane
//! width), then the arithmetic of [`Camera::ray`] written out with glam's association. Its
//! `DVec3` operators are per component, so `sx * u + sy * v - w` is
//! `((sx * u.x) + (sy * v.x)) - w.x` for x. Divisions stay true divisions, there is no FMA
//! (Rust never contracts `a * b + c`) and no reciprocal approximation. Constants the scalar
//! code recomputes per ray (`width as f64`, `Camera::aspect`, the grid side `n as f64`) are
//! computed once, by the same expressions; the pixel-independent part of the center and grid
//! samplers is the oracle's own value, taken once per sample.
//!
//! **Kernels.** One generic body of per-lane loops over plain arrays, compiled for AVX-512 (F,
//! VL, DQ: zmm registers, `vpmullq` for the hash's 64-bit products), AVX2 (ymm; LLVM builds the
//! 64-bit product from `vpmuludq`) or the build's baseline (SSE2 on x86-64) through
//! `#[target_feature]` entry points, chosen at run time as the packet kernels are
//! (`packet.rs`). Every function the entry points call is `#[inline(always)]`, so it is
//! compiled with their features. The lane loops have a run-time trip count on purpose: LLVM
//! fully unrolls a fixed 8-lane loop first, and the center and grid loops then stayed scalar
//! (`objdump`: `vdivsd`), while the loop vectoriser takes the run-time loop in every variant.
//! The loops end in per-field arrays (SoA); only the last step, copying them into the `Ray`
//! structs (AoS, 56 bytes each) with the fields every lane shares, has an AVX-512 version
//! written with intrinsics (`x86::store_avx512`: seven whole-line stores per eight rays, two
//! permutes each), where LLVM's own transpose needed more shuffles and reloaded its index
//! vectors in every iteration.
//!
//! **Lanes for the packets.** The same loops also write the three varying fields in f32
//! ([`RayLanes`]), the values the packet kernels would otherwise convert from the `Ray`
//! structs; the structs stay for everything that reads a ray in f64 (the surface records,
//! the single-ray fallback).

use crate::camera::{Camera, Projection};
use crate::ray::{Ray, RayLanes};
use crate::sampler::{SamplerKind, grid_side, uniform2};
use glam::DVec3;
use std::mem::MaybeUninit;

/// Most rays of one vectorised loop: `render.rs`'s batch, inputs and rays in L1.
const RUN: usize = 256;

/// Most samples of one pixel in one call of [`RayGen::generate`] (`render.rs`'s sample
/// groups).
pub const MAX_GROUP: u32 = 16;

/// Which compiled generator runs: the instruction set it is compiled for.
pub use crate::isa::Isa as Kernel;

/// The camera and sampler constants of a render, ready for the lanes.
#[derive(Clone, Debug)]
pub struct RayGen {
    kernel: Kernel,
    sampler: SamplerKind,
    spp: u32,
    seed: u64,
    projection: Projection,
    eye: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    w: [f64; 3],
    /// `width as f64`, `height as f64`, [`Camera::aspect`], as `Camera::ray` computes them.
    width: f64,
    height: f64,
    aspect: f64,
    half_height: f64,
    /// The grid side `n as f64` of the grid and jittered samplers (1 for the others, unused).
    n: f64,
    /// `1 / width` and `1 / height` when both are powers of two, else None. Then `a / width`
    /// and `a * (1 / width)` are the same number: the reciprocal is exact, the product of a
    /// power of two is exact (`a`, twice a pixel coordinate plus its offset, is 0 or far above
    /// the subnormals), and a correctly rounded quotient of an exact value is that value. The
    /// product is 8 times cheaper.
    recip: Option<(f64, f64)>,
}

/// The pixel-independent lanes of one sample group (samples `s0..s0 + g` of each pixel), laid
/// out for [`RUN`] rays: lane `p * g + j` holds sample `s0 + j` and what it contributes
/// whatever the pixel, the offset itself (center, grid) or the stratum's corner `(k, l)`
/// (jittered). Built once per group and shared by all its batches.
pub struct Group {
    g: usize,
    index: [u32; RUN],
    a: [f64; RUN],
    b: [f64; RUN],
}

impl RayGen {
    /// The generator for `camera` and sampler `(sampler, spp, seed)`, running `kernel`, which
    /// must be [`available`](Kernel::available) (else this panics).
    pub fn new(
        camera: &Camera,
        sampler: SamplerKind,
        spp: u32,
        seed: u64,
        kernel: Kernel,
    ) -> RayGen {
        assert!(kernel.available(), "{kernel:?} does not run on this CPU");
        RayGen {
            kernel,
            sampler,
            spp,
            seed,
            projection: camera.projection,
            eye: camera.eye.to_array(),
            u: camera.u.to_array(),
            v: camera.v.to_array(),
            w: camera.w.to_array(),
            width: camera.width as f64,
            height: camera.height as f64,
            aspect: camera.aspect(),
            half_height: camera.half_height(),
            n: grid_side(spp).unwrap_or(1) as f64,
            recip: (camera.width.is_power_of_two() && camera.height.is_power_of_two())
                .then(|| (1.0 / camera.width as f64, 1.0 / camera.height as f64)),
        }
    }

    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The lanes of samples `s0..s0 + g` of a pixel, for [`RayGen::generate`]; needs
    /// `1 <= g <= MAX_GROUP`.
    pub fn group(&self, s0: u32, g: u32) -> Group {
        assert!((1..=MAX_GROUP).contains(&g), "group of {g} samples");
        let g = g as usize;
        let mut group = Group {
            g,
            index: [0; RUN],
            a: [0.0; RUN],
            b: [0.0; RUN],
        };
        for j in 0..g {
            let index = s0 + j as u32;
            let (a, b) = match self.sampler {
                // Pixel-independent: the oracle's value for any pixel.
                SamplerKind::Center | SamplerKind::Grid => {
                    self.sampler.offset(0, 0, index, self.spp, self.seed)
                }
                SamplerKind::Jittered => {
                    let n = self.n as u32;
                    ((index % n) as f64, (index / n) as f64)
                }
                SamplerKind::Random => (0.0, 0.0),
            };
            for lane in (j..RUN / g * g).step_by(g) {
                (group.index[lane], group.a[lane], group.b[lane]) = (index, a, b);
            }
        }
        group
    }

    /// The rays of `group`'s samples of each pixel of `pixels` (absolute raster coordinates),
    /// pixel after pixel and each pixel's in sample order, into `out` (of length
    /// `pixels.len() * g`): ray `p * g + j` is `camera.ray(x + ox, y + oy)` with
    /// `(ox, oy) = sampler.offset(x, y, s0 + j, spp, seed)` and `(x, y) = pixels[p]`; and
    /// the same rays as f32 lanes into `lanes` (rays `at..at + out.len()`, see [`RayLanes`]).
    pub fn generate(
        &self,
        group: &Group,
        pixels: &[(u32, u32)],
        out: &mut [Ray],
        lanes: &mut RayLanes,
        at: usize,
    ) {
        assert_eq!(out.len(), pixels.len() * group.g);
        // The shared fields in f32, as the packet kernels round a Ray's (t_max not a lane).
        let (first, fixed) = self.fixed();
        let shared = std::array::from_fn(|k| fixed[k] as f32);
        let lanes = lanes.fields_mut(first, shared, at..at + out.len());
        match self.kernel {
            Kernel::Portable => self.generate_inline::<false>(group, pixels, out, lanes),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `new` checked `kernel.available()`: the CPU has these features.
            Kernel::Avx2 => unsafe { x86::generate_avx2(self, group, pixels, out, lanes) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Kernel::Avx512 => unsafe { x86::generate_avx512(self, group, pixels, out, lanes) },
            #[cfg(not(target_arch = "x86_64"))]
            _ => self.generate_inline::<false>(group, pixels, out, lanes),
        }
    }

    /// [`RayGen::generate`]'s body, compiled into each entry point; `ZMM`: the `Ray` structs
    /// are written by the AVX-512 [`x86::store_avx512`].
    #[inline(always)]
    fn generate_inline<const ZMM: bool>(
        &self,
        group: &Group,
        pixels: &[(u32, u32)],
        out: &mut [Ray],
        lanes: Fields,
    ) {
        let ortho = self.projection == Projection::Orthographic;
        // One loop per sampler family and projection, so no lane loop carries a branch.
        match (self.sampler, ortho) {
            (SamplerKind::Center | SamplerKind::Grid, false) => {
                self.runs::<false, false, false, ZMM>(group, pixels, out, lanes)
            }
            (SamplerKind::Center | SamplerKind::Grid, true) => {
                self.runs::<false, false, true, ZMM>(group, pixels, out, lanes)
            }
            (SamplerKind::Random, false) => {
                self.runs::<true, false, false, ZMM>(group, pixels, out, lanes)
            }
            (SamplerKind::Random, true) => {
                self.runs::<true, false, true, ZMM>(group, pixels, out, lanes)
            }
            (SamplerKind::Jittered, false) => {
                self.runs::<true, true, false, ZMM>(group, pixels, out, lanes)
            }
            (SamplerKind::Jittered, true) => {
                self.runs::<true, true, true, ZMM>(group, pixels, out, lanes)
            }
        }
    }

    /// The `Ray` fields every lane shares, in `Ray`'s field order (origin, dir, t_max): all
    /// but `first..first + 3`. They are the eye (perspective) or -w (orthographic), and
    /// Ray::new's t_max.
    fn fixed(&self) -> (usize, [f64; 7]) {
        let (e, w) = (self.eye, self.w);
        match self.projection {
            Projection::Orthographic => (0, [0.0, 0.0, 0.0, -w[0], -w[1], -w[2], f64::INFINITY]),
            Projection::Perspective => (3, [e[0], e[1], e[2], 0.0, 0.0, 0.0, f64::INFINITY]),
        }
    }

    /// The rays of `pixels` in runs of at most [`RUN`] rays: each lane's pixel written out,
    /// then [`RayGen::run`] over all lanes.
    ///
    /// `HASH`: the offset comes from [`uniform2`]; `STRATA`: it is placed in stratum
    /// `(k, l)` (jittered); neither: the group's offset (center, grid).
    #[inline(always)]
    fn runs<const HASH: bool, const STRATA: bool, const ORTHO: bool, const ZMM: bool>(
        &self,
        group: &Group,
        pixels: &[(u32, u32)],
        out: &mut [Ray],
        lanes: Fields,
    ) {
        let g = group.g;
        let (mut px, mut py) = ([0; RUN], [0; RUN]);
        let (mut lanes, mut at) = (lanes, 0);
        for (pixels, rays) in pixels.chunks(RUN / g).zip(out.chunks_mut(RUN / g * g)) {
            let end = at + rays.len();
            let run_lanes = lanes.each_mut().map(|l| &mut l[at..end]);
            at = end;
            for ((&(x, y), px), py) in pixels.iter().zip(px.chunks_mut(g)).zip(py.chunks_mut(g)) {
                px.fill(x);
                py.fill(y);
            }
            if self.recip.is_some() {
                self.run::<HASH, STRATA, ORTHO, true, ZMM>(group, &px, &py, rays, run_lanes);
            } else {
                self.run::<HASH, STRATA, ORTHO, false, ZMM>(group, &px, &py, rays, run_lanes);
            }
        }
    }

    /// The rays of the first `rays.len()` lanes, each as `SamplerKind::offset` and then
    /// `Camera::ray` compute it (see the module doc), in three loops with a run-time trip
    /// count: the offsets, the camera arithmetic into per-field arrays, and the `Ray` structs.
    ///
    /// Split, because in one loop each lane's long dependency chain (four 64-bit products of
    /// the two hashes, then the f64 chain) filled the scheduler with waiting instructions and
    /// little more than one 8-ray iteration was in flight; the short loops overlap many.
    #[inline(always)]
    fn run<
        const HASH: bool,
        const STRATA: bool,
        const ORTHO: bool,
        const RECIP: bool,
        const ZMM: bool,
    >(
        &self,
        group: &Group,
        px: &[u32; RUN],
        py: &[u32; RUN],
        rays: &mut [Ray],
        ray_lanes: Fields,
    ) {
        let n = rays.len();
        // SamplerKind::offset.
        // Scratch lanes, not zeroed first: `[0.0; RUN]` was a memset of 2 KiB per array and call.
        let mut scratch = [[MaybeUninit::<f64>::uninit(); RUN]; 5];
        let [oxs, oys, c0, c1, c2] = &mut scratch;
        let (oxs, oys) = if !HASH {
            (&group.a[..n], &group.b[..n])
        } else {
            let lanes = px[..n].iter().zip(&py[..n]).zip(&group.index[..n]);
            let offsets = oxs[..n].iter_mut().zip(&mut oys[..n]);
            let abs = group.a[..n].iter().zip(&group.b[..n]);
            for (((&px, &py), &index), ((ox, oy), (&a, &b))) in lanes.zip(offsets.zip(abs)) {
                let (ua, ub) = uniform2(px, py, index, self.seed);
                let (x, y) = if STRATA {
                    ((a + ua) / self.n, (b + ub) / self.n)
                } else {
                    (ua, ub)
                };
                ox.write(x);
                oy.write(y);
            }
            // SAFETY: the loop wrote lanes 0..n of both.
            unsafe { (written(&oxs[..n]), written(&oys[..n])) }
        };
        // Camera::ray: the origin (orthographic) or direction (perspective), the fields that
        // differ between lanes.
        let lanes = px[..n]
            .iter()
            .zip(&py[..n])
            .zip(oxs[..n].iter().zip(&oys[..n]));
        let fields = c0[..n].iter_mut().zip(&mut c1[..n]).zip(&mut c2[..n]);
        for (((&px, &py), (&ox, &oy)), ((c0, c1), c2)) in lanes.zip(fields) {
            let x = px as f64 + ox;
            let y = py as f64 + oy;
            let (ndc_x, ndc_y) = if RECIP {
                let (rx, ry) = self.recip.unwrap_or((1.0, 1.0));
                (2.0 * x * rx - 1.0, 1.0 - 2.0 * y * ry)
            } else {
                (2.0 * x / self.width - 1.0, 1.0 - 2.0 * y / self.height)
            };
            let sx = ndc_x * self.half_height * self.aspect;
            let sy = ndc_y * self.half_height;
            let [e, u, v, w] = [self.eye, self.u, self.v, self.w];
            let (f0, f1, f2) = if ORTHO {
                (
                    e[0] + sx * u[0] + sy * v[0],
                    e[1] + sx * u[1] + sy * v[1],
                    e[2] + sx * u[2] + sy * v[2],
                )
            } else {
                (
                    sx * u[0] + sy * v[0] - w[0],
                    sx * u[1] + sy * v[1] - w[1],
                    sx * u[2] + sy * v[2] - w[2],
                )
            };
            c0.write(f0);
            c1.write(f1);
            c2.write(f2);
        }
        // SAFETY: the loop wrote lanes 0..n of all three.
        let c = unsafe { [written(&c0[..n]), written(&c1[..n]), written(&c2[..n])] };
        let (first, fixed) = self.fixed();
        store_lanes(c, ray_lanes);
        #[cfg(target_arch = "x86_64")]
        if ZMM {
            // SAFETY: ZMM is set only by `x86::generate_avx512`, which has the features.
            unsafe { x86::store_avx512(c, first, &fixed, rays) };
            return;
        }
        store_rays(c, first, &fixed, rays, 0);
    }
}

/// `lanes` as the f64 a loop wrote into them.
///
/// # Safety
/// Every element of `lanes` is initialised.
#[inline(always)]
unsafe fn written(lanes: &[MaybeUninit<f64>]) -> &[f64] {
    // SAFETY: MaybeUninit<f64> has the layout of f64; the caller says all are initialised.
    unsafe { &*(lanes as *const [MaybeUninit<f64>] as *const [f64]) }
}

/// The varying f32 fields of one run's rays (see [`RayLanes`]).
type Fields<'a> = [&'a mut [f32]; 3];

/// The lanes of the rays' varying fields (those [`store_rays`] takes from `c`): `c` rounded to
/// f32.
#[inline(always)]
fn store_lanes(c: [&[f64]; 3], mut lanes: Fields) {
    for (field, c) in lanes.iter_mut().zip(c) {
        for (l, &x) in field.iter_mut().zip(c) {
            *l = x as f32;
        }
    }
}

/// Ray `i` of `rays` from `from..`: fields `first..first + 3` (origin 0, direction 3) are
/// `c[0][i]`, `c[1][i]`, `c[2][i]`, the others are `fixed`'s, in `Ray`'s field order
/// (origin, dir, t_max).
#[inline(always)]
fn store_rays(c: [&[f64]; 3], first: usize, fixed: &[f64; 7], rays: &mut [Ray], from: usize) {
    for (i, r) in rays.iter_mut().enumerate().skip(from) {
        let mut f = *fixed;
        f[first..first + 3].copy_from_slice(&[c[0][i], c[1][i], c[2][i]]);
        *r = Ray {
            origin: DVec3::new(f[0], f[1], f[2]),
            dir: DVec3::new(f[3], f[4], f[5]),
            t_max: f[6],
        };
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx2")]
    pub(super) fn generate_avx2(
        raygen: &RayGen,
        group: &Group,
        pixels: &[(u32, u32)],
        out: &mut [Ray],
        lanes: Fields,
    ) {
        raygen.generate_inline::<false>(group, pixels, out, lanes)
    }

    #[target_feature(enable = "avx512f,avx512vl,avx512dq")]
    pub(super) fn generate_avx512(
        raygen: &RayGen,
        group: &Group,
        pixels: &[(u32, u32)],
        out: &mut [Ray],
        lanes: Fields,
    ) {
        raygen.generate_inline::<true>(group, pixels, out, lanes)
    }

    // `store_avx512` writes `Ray`s as seven f64 in this order.
    const _: () = assert!(
        std::mem::size_of::<Ray>() == 56
            && std::mem::offset_of!(Ray, origin) == 0
            && std::mem::offset_of!(Ray, dir) == 24
            && std::mem::offset_of!(Ray, t_max) == 48
    );

    /// [`store_rays`] with eight rays (seven zmm) per step: output register `q` holds words
    /// `8q..8q + 8` of the eight rays, word `k` being field `k % 7` of ray `k / 7`. It is
    /// `fixed`'s value, blended with the lanes' fields by two permutes (c0 and c1 from one
    /// two-table permute, c2 from a masked one).
    ///
    /// # Safety
    /// The CPU must have AVX-512 F; only `generate_avx512` calls it (inlined, so its
    /// intrinsics compile with that function's features).
    #[inline(always)]
    pub(super) unsafe fn store_avx512(
        c: [&[f64]; 3],
        first: usize,
        fixed: &[f64; 7],
        rays: &mut [Ray],
    ) {
        use std::arch::x86_64::*;
        let (mut base, mut idx01, mut idx2) = ([[0.0; 8]; 7], [[0i64; 8]; 7], [[0i64; 8]; 7]);
        let (mut m01, mut m2) = ([0u8; 7], [0u8; 7]);
        for q in 0..7 {
            for k in 0..8 {
                let (ray, field) = ((8 * q + k) / 7, (8 * q + k) % 7);
                base[q][k] = fixed[field];
                idx2[q][k] = ray as i64;
                idx01[q][k] = ray as i64 + if field == first + 1 { 8 } else { 0 };
                m01[q] |= ((field == first || field == first + 1) as u8) << k;
                m2[q] |= ((field == first + 2) as u8) << k;
            }
        }
        // Ray `from` starts a 64-byte line (64 divides 56 * 8, so then every step's seven
        // stores are whole lines: a store across two lines costs about two). `Ray`s are 8-byte
        // aligned and 56 * k runs through all multiples of 8 modulo 64 for k in 0..8.
        let line = (0..8).find(|k| (rays.as_ptr() as usize + 56 * k).is_multiple_of(64));
        let from = line.unwrap_or(0).min(rays.len());
        store_rays(c, first, fixed, &mut rays[..from], 0);
        let steps = (rays.len() - from) / 8;
        // SAFETY: every load reads 8 lanes of `c`'s slices below `from + steps * 8 <= n`, every
        // store writes 8 of the words of rays `i..i + 8`, inside `rays`: the seven f64
        // of each `Ray`, whose layout is asserted above.
        unsafe {
            // Plain loops, not `array::map`: a closure would not get this function's features.
            let mut regs = [(
                _mm512_setzero_pd(),
                _mm512_setzero_si512(),
                _mm512_setzero_si512(),
            ); 7];
            for (q, r) in regs.iter_mut().enumerate() {
                *r = (
                    _mm512_loadu_pd(base[q].as_ptr()),
                    _mm512_loadu_epi64(idx01[q].as_ptr()),
                    _mm512_loadu_epi64(idx2[q].as_ptr()),
                );
            }
            let out = rays.as_mut_ptr() as *mut f64;
            for j in 0..steps {
                let i = from + 8 * j;
                let c0 = _mm512_loadu_pd(c[0].as_ptr().add(i));
                let c1 = _mm512_loadu_pd(c[1].as_ptr().add(i));
                let c2 = _mm512_loadu_pd(c[2].as_ptr().add(i));
                for (q, &(base, idx01, idx2)) in regs.iter().enumerate() {
                    let f01 = _mm512_permutex2var_pd(c0, idx01, c1);
                    let words = _mm512_mask_permutexvar_pd(base, m2[q], idx2, c2);
                    let words = _mm512_mask_blend_pd(m01[q], words, f01);
                    _mm512_storeu_pd(out.add(7 * i + 8 * q), words);
                }
            }
        }
        store_rays(c, first, fixed, rays, from + steps * 8);
    }
}
