//! Camera rays for a batch, in SIMD lanes.
//!
//! [`SamplerKind::offset`] and [`Camera::ray`] define every camera ray and stay the oracle.
//! Called once per ray they are a sizeable share of a render: each ray waits on two SplitMix64
//! hashes and two to four f64 divisions. Here the same computation runs over a whole batch in
//! one vectorised loop (8 rays per zmm register, 4 per ymm).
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
//! fully unrolls a fixed 8-lane loop first, and the center and grid loops then stay scalar
//! (`objdump`: `vdivsd`), while the loop vectoriser takes the run-time loop in every variant.
//! The loops end in the batch's own per-field arrays ([`CameraRays`]): the three fields that
//! vary in f64 and rounded to f32, not `Ray` structs that the packet kernels would transpose
//! back (camera_rays.rs says why).

use crate::accel::camera_rays::CameraRays;
use crate::sample::sampler::uniform2;
use crate::scene::camera::{Camera, Projection};
use crate::scene::modes::{SamplerKind, grid_side};
use std::mem::MaybeUninit;

/// Most rays of one vectorised loop: `render.rs`'s batch, inputs and rays in L1.
const RUN: usize = 256;

/// Most samples of one pixel in one call of [`RayGen::generate`] (`render.rs`'s sample
/// groups).
pub const MAX_GROUP: u32 = 16;

/// Which compiled generator runs: the instruction set it is compiled for.
pub use crate::base::isa::Isa as Kernel;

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
    /// pixel after pixel and each pixel's in sample order, into rays `at..at + n` of `out`
    /// (`n = pixels.len() * g`): ray `at + p * g + j` is `camera.ray(x + ox, y + oy)` with
    /// `(ox, oy) = sampler.offset(x, y, s0 + j, spp, seed)` and `(x, y) = pixels[p]`.
    pub fn generate(&self, group: &Group, pixels: &[(u32, u32)], out: &mut CameraRays, at: usize) {
        let n = pixels.len() * group.g;
        let (first, shared) = self.shared();
        let fields = out.fields_mut(first, shared, at..at + n);
        match self.kernel {
            Kernel::Portable => self.generate_inline(group, pixels, fields),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `new` checked `kernel.available()`: the CPU has these features.
            Kernel::Avx2 => unsafe { x86::generate_avx2(self, group, pixels, fields) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Kernel::Avx512 => unsafe { x86::generate_avx512(self, group, pixels, fields) },
            #[cfg(not(target_arch = "x86_64"))]
            _ => self.generate_inline(group, pixels, fields),
        }
    }

    /// [`RayGen::generate`]'s body, compiled into each entry point.
    #[inline(always)]
    fn generate_inline(&self, group: &Group, pixels: &[(u32, u32)], fields: Fields) {
        let ortho = self.projection == Projection::Orthographic;
        // One loop per sampler family and projection, so no lane loop carries a branch.
        match (self.sampler, ortho) {
            (SamplerKind::Center | SamplerKind::Grid, false) => {
                self.runs::<false, false, false>(group, pixels, fields)
            }
            (SamplerKind::Center | SamplerKind::Grid, true) => {
                self.runs::<false, false, true>(group, pixels, fields)
            }
            (SamplerKind::Random, false) => self.runs::<true, false, false>(group, pixels, fields),
            (SamplerKind::Random, true) => self.runs::<true, false, true>(group, pixels, fields),
            (SamplerKind::Jittered, false) => self.runs::<true, true, false>(group, pixels, fields),
            (SamplerKind::Jittered, true) => self.runs::<true, true, true>(group, pixels, fields),
        }
    }

    /// The fields every ray shares (origin 0, 1, 2, direction 3, 4, 5): all but
    /// `first..first + 3`, the eye (perspective) or -w (orthographic), as `Camera::ray` sets
    /// them.
    fn shared(&self) -> (usize, [f64; 6]) {
        let (e, w) = (self.eye, self.w);
        match self.projection {
            Projection::Orthographic => (0, [0.0, 0.0, 0.0, -w[0], -w[1], -w[2]]),
            Projection::Perspective => (3, [e[0], e[1], e[2], 0.0, 0.0, 0.0]),
        }
    }

    /// The rays of `pixels` in runs of at most [`RUN`] rays: each lane's pixel written out,
    /// then [`RayGen::run`] over all lanes.
    ///
    /// `HASH`: the offset comes from [`uniform2`]; `STRATA`: it is placed in stratum
    /// `(k, l)` (jittered); neither: the group's offset (center, grid).
    #[inline(always)]
    fn runs<const HASH: bool, const STRATA: bool, const ORTHO: bool>(
        &self,
        group: &Group,
        pixels: &[(u32, u32)],
        fields: Fields,
    ) {
        let g = group.g;
        let (mut px, mut py) = ([0; RUN], [0; RUN]);
        let (mut fields, mut at) = (fields, 0);
        for pixels in pixels.chunks(RUN / g) {
            let end = at + pixels.len() * g;
            let (wide, narrow) = &mut fields;
            let run = (
                wide.each_mut().map(|f| &mut f[at..end]),
                narrow.each_mut().map(|f| &mut f[at..end]),
            );
            at = end;
            for ((&(x, y), px), py) in pixels.iter().zip(px.chunks_mut(g)).zip(py.chunks_mut(g)) {
                px.fill(x);
                py.fill(y);
            }
            if self.recip.is_some() {
                self.run::<HASH, STRATA, ORTHO, true>(group, &px, &py, run);
            } else {
                self.run::<HASH, STRATA, ORTHO, false>(group, &px, &py, run);
            }
        }
    }

    /// The rays of the first `n` lanes (the fields' length), each as `SamplerKind::offset` and
    /// then `Camera::ray` compute it (see the module doc), in three loops with a run-time trip
    /// count: the offsets, the camera arithmetic into the varying f64 fields, and their f32
    /// lanes.
    ///
    /// Split, because in one loop each lane's long dependency chain (four 64-bit products of
    /// the two hashes, then the f64 chain) fills the scheduler with waiting instructions and
    /// little more than one 8-ray iteration is in flight; the short loops overlap many.
    #[inline(always)]
    fn run<const HASH: bool, const STRATA: bool, const ORTHO: bool, const RECIP: bool>(
        &self,
        group: &Group,
        px: &[u32; RUN],
        py: &[u32; RUN],
        (mut wide, narrow): Fields,
    ) {
        let n = wide[0].len();
        // SamplerKind::offset.
        // Scratch lanes, not zeroed first: `[0.0; RUN]` was a memset of 2 KiB per array and call.
        let mut scratch = [[MaybeUninit::<f64>::uninit(); RUN]; 2];
        let [oxs, oys] = &mut scratch;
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
        let [c0, c1, c2] = &mut wide;
        let fields = c0.iter_mut().zip(c1.iter_mut()).zip(c2.iter_mut());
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
            (*c0, *c1, *c2) = if ORTHO {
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
        }
        // The f32 lanes: one vector conversion loop per field.
        for (narrow, wide) in narrow.into_iter().zip(&wide) {
            for (l, &x) in narrow.iter_mut().zip(wide.iter()) {
                *l = x as f32;
            }
        }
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

/// The varying fields of the rays being written (see [`CameraRays::fields_mut`]): f64 and
/// f32.
type Fields<'a> = ([&'a mut [f64]; 3], [&'a mut [f32]; 3]);

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx2")]
    pub(super) fn generate_avx2(
        raygen: &RayGen,
        group: &Group,
        pixels: &[(u32, u32)],
        fields: Fields,
    ) {
        raygen.generate_inline(group, pixels, fields)
    }

    #[target_feature(enable = "avx512f,avx512vl,avx512dq")]
    pub(super) fn generate_avx512(
        raygen: &RayGen,
        group: &Group,
        pixels: &[(u32, u32)],
        fields: Fields,
    ) {
        raygen.generate_inline(group, pixels, fields)
    }
}
