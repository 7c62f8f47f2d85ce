//! Packet traversal: `N` rays (8 or 16) walk obvhs' BVH2 node array together, for the batch
//! queries of [`Bvh`](crate::accel::bvh::Bvh) (one tile's camera rays, their continuation rays and
//! their shadow rays).
//!
//! Wald, Slusallek, Benthin & Wagner, "Interactive Rendering with Coherent Ray Tracing"
//! (EG 2001): the rays of a packet fetch every node once, test it in SIMD over all lanes and
//! descend while any lane hits it. The design follows notes/coherent-traversal.md §2 ("BVH2
//! packet 8 / 16") and §6 (determinism):
//!
//! - **The same answer as the single-ray traversal, bit for bit.** A query's answer is defined
//!   by the triangle test alone (the smallest `(t, original id)` after the key), and box culling
//!   is conservative (the far-plane scale and the culling slack of `bvh.rs`), so the visiting
//!   order cannot change it. Per lane, the slab test gives the single-ray test's entry
//!   distance and verdict (NaN terms dropped, the far plane scaled by `FAR_SCALE`), and the
//!   watertight test computes the same IEEE operations in the same order (Rust never contracts
//!   `a * b + c` into an FMA), so a SIMD lane and the scalar code round identically; its
//!   inside test reads the edge functions' sign bits, which decides as the scalar comparisons
//!   do for every lane whose `t` can be accepted (`Packet::triangle`). Lanes whose edge
//!   functions hit exactly 0 take the scalar test itself (its f64 fallback). A hit is accepted
//!   by the scalar f64 rule (`t`, the key, ties on the id), or, in packets with one key and no
//!   `t_max` (camera rays), by f32 comparisons in the lanes that decide exactly as it does,
//!   ties left to it (`Packet::take`).
//! - **Kernels** are one generic body over a lane vector type (`lanes.rs`: 16 lanes in
//!   AVX-512 registers with `k`-register masks, 8 in AVX2 registers, 8 in plain arrays),
//!   compiled for AVX-512, AVX2 or plain SSE2 through `#[target_feature]` entry points; which
//!   one runs is decided at run time ([`Kernel`]), never by build flags, so reference images
//!   do not depend on the build.
//! - **Traversal**: a shared stack of (node, per-lane entry distance); a lane is alive at a node
//!   while its entry distance is within its own current bound; the nearer child along the
//!   packet's direction (its first valid lane's) is visited first and the other pushed. When every valid lane has
//!   the same direction signs (nearly every camera and point-light shadow packet) the near and
//!   far slab planes are chosen once per packet, as Embree's `nearX`/`farX` offsets. A leaf's
//!   triangles are tested against all alive lanes; the division for `t` is done only when a
//!   lane is inside a triangle (notes/coherent-traversal.md §4.1), `u` and `v` only for a hit
//!   that is taken.
//! - **Groups** (`frustum.rs`): up to 16 consecutive coherent packets of one octant walk the
//!   inner nodes together under one conservative interval test and meet the leaves with their
//!   own slab tests: a 4 x 4 pixel block of 64-sample pixels fetches each inner node once.

mod frustum;
mod lanes;

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb;
use smallvec::SmallVec;

#[cfg(target_arch = "x86_64")]
use lanes::{Avx2x8, Avx512x16};
use lanes::{Lanes, MAX_LANES, Mask, Portable8};

use crate::accel::batch::Rays;
use crate::accel::bvh::{Bvh, FAR_SCALE, UPPER_SCALE, lower_bound, upper_bound};
use crate::accel::camera_rays::{CameraRays, PacketLanes, varying_field};
use crate::accel::ray::{Hit, HitKey, NO_PRIM, Ray};
use crate::accel::triangle::{self, TriRay};
use crate::base::isa::Isa;

/// Which compiled packet kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// 8 lanes, generic x86-64 (SSE2) or whatever the target baseline is.
    Portable8,
    /// 8 lanes compiled for AVX2.
    Avx2x8,
    /// 16 lanes compiled for AVX-512 (F, VL, BW, DQ).
    Avx512x16,
}

impl Kernel {
    /// Whether this CPU can run the kernel: the instruction set of `isa.rs`, and for the
    /// 16-lane kernel also AVX-512 BW (its 16-bit mask moves).
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable8 => true,
            Kernel::Avx2x8 => Isa::Avx2.available(),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512x16 => {
                Isa::Avx512.available() && std::arch::is_x86_feature_detected!("avx512bw")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Kernel::Avx512x16 => false,
        }
    }

    /// The CPU features it needs, as a user reads them.
    pub fn features(self) -> &'static str {
        match self {
            Kernel::Portable8 => "",
            Kernel::Avx2x8 => Isa::Avx2.features(),
            Kernel::Avx512x16 => "AVX-512 F/VL/DQ/BW",
        }
    }

    /// The widest kernel this CPU runs.
    pub fn best() -> Kernel {
        [Kernel::Avx512x16, Kernel::Avx2x8]
            .into_iter()
            .find(|k| k.available())
            .unwrap_or(Kernel::Portable8)
    }
}

/// Closest hits of `rays` (see [`Bvh::intersect`]) with `kernel`, which must be available.
/// Camera rays ([`Rays::Camera`]) are camera queries: every key is [`HitKey::START`].
pub(crate) fn intersect(kernel: Kernel, bvh: &Bvh, rays: Rays, after: &[HitKey], hits: &mut [Hit]) {
    debug_assert!(kernel.available());
    debug_assert!(matches!(rays, Rays::Structs(_)) || after.iter().all(|&k| k == HitKey::START));
    let mut deferred = Vec::new();
    let n = dispatch::<false>(kernel, bvh, rays, after, hits, &mut deferred);
    for &c in &deferred {
        let r = c as usize * n..(c as usize * n + n).min(rays.len());
        rays.with_structs(r, |start, rs| {
            let r = start..start + rs.len();
            bvh.intersect_scalar(rs, &after[r.clone()], &mut hits[r]);
        });
    }
}

/// Runs `kernel`; returns its lane count. Incoherent packets are left out and their chunk
/// indices put in `deferred`, for the caller's single-ray loop: that loop then runs outside
/// the `#[target_feature]` kernel, as the same code as [`Traversal::Scalar`] (called from
/// inside the AVX-512 kernel it ran about twice as slow).
///
/// [`Traversal::Scalar`]: crate::accel::traversal::Traversal::Scalar
fn dispatch<const ANY_HIT: bool>(
    kernel: Kernel,
    bvh: &Bvh,
    rays: Rays,
    after: &[HitKey],
    hits: &mut [Hit],
    deferred: &mut Vec<u32>,
) -> usize {
    match kernel {
        Kernel::Portable8 => {
            run::<Portable8, ANY_HIT>(bvh, rays, after, hits, deferred);
            8
        }
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2x8 => {
            // SAFETY: the caller checked `kernel.available()`: the CPU has these features.
            unsafe { x86::run_avx2::<ANY_HIT>(bvh, rays, after, hits, deferred) };
            8
        }
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512x16 => {
            // SAFETY: as above.
            unsafe { x86::run_avx512::<ANY_HIT>(bvh, rays, after, hits, deferred) };
            16
        }
        #[cfg(not(target_arch = "x86_64"))]
        _ => {
            run::<Portable8, ANY_HIT>(bvh, rays, after, hits, deferred);
            8
        }
    }
}

/// Any-hit queries of `rays` (see [`Bvh::occluded`]) with `kernel`, which must be available.
pub(crate) fn occluded(
    kernel: Kernel,
    bvh: &Bvh,
    rays: &[Ray],
    after: &[HitKey],
    out: &mut [bool],
) {
    debug_assert!(kernel.available());
    // The any-hit kernel reports a hit with prim != NO_PRIM; reuse the hit buffer chunk by
    // chunk so no per-call allocation grows with the batch.
    const CHUNK: usize = 256;
    let mut hits = [Hit::MISS; CHUNK];
    let mut deferred = Vec::new();
    for ((r, a), o) in rays
        .chunks(CHUNK)
        .zip(after.chunks(CHUNK))
        .zip(out.chunks_mut(CHUNK))
    {
        let h = &mut hits[..r.len()];
        deferred.clear();
        let n = dispatch::<true>(kernel, bvh, Rays::Structs(r), a, h, &mut deferred);
        for (o, h) in o.iter_mut().zip(h.iter()) {
            *o = h.is_hit();
        }
        for &c in &deferred {
            let s = c as usize * n..(c as usize * n + n).min(r.len());
            bvh.occluded_scalar(&r[s.clone()], &a[s.clone()], &mut o[s]);
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx2")]
    pub(super) fn run_avx2<const ANY_HIT: bool>(
        bvh: &Bvh,
        rays: Rays,
        after: &[HitKey],
        hits: &mut [Hit],
        deferred: &mut Vec<u32>,
    ) {
        run::<Avx2x8, ANY_HIT>(bvh, rays, after, hits, deferred)
    }

    #[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq")]
    pub(super) fn run_avx512<const ANY_HIT: bool>(
        bvh: &Bvh,
        rays: Rays,
        after: &[HitKey],
        hits: &mut [Hit],
        deferred: &mut Vec<u32>,
    ) {
        run::<Avx512x16, ANY_HIT>(bvh, rays, after, hits, deferred)
    }
}

/// Each lane's axis permutation `(kx, ky, kz)` of the watertight test, as masks: `x0` holds
/// the lanes with `kx == 0`, `x1` those with `kx == 1` (the rest have `kx == 2`), and so on.
#[derive(Clone, Copy)]
struct Perm<M> {
    x0: M,
    x1: M,
    y0: M,
    y1: M,
    z0: M,
    z1: M,
}

/// The per-lane constants and running results of one packet.
struct Packet<V: Lanes> {
    /// Origin and `1 / d` for the slab test, and the lanes where `1 / d < 0` (the near slab
    /// plane is the box's max).
    ox: V,
    oy: V,
    oz: V,
    ix: V,
    iy: V,
    iz: V,
    neg_x: V::M,
    neg_y: V::M,
    neg_z: V::M,
    /// The origin's components in each lane's (kx, ky, kz) order, and the shear.
    okx: V,
    oky: V,
    okz: V,
    sx: V,
    sy: V,
    sz: V,
    perm: Perm<V::M>,
    /// One permutation for the whole packet (the common case for camera rays).
    uniform: Option<[usize; 3]>,
    /// Culling bounds: `t_hi` is `-inf` for lanes without a query or (any hit) already done.
    t_lo: V,
    t_hi: V,
    /// Whether the valid lanes point roughly the same way (see [`spread`]).
    coherent: bool,
    /// When every valid lane has the same direction signs: for each axis, the offsets (in
    /// f32s, into an [`Aabb`]) of the near and the far slab plane (Embree's `nearX`/`farX`).
    octant: Option<[usize; 6]>,
    /// The packet's direction, for ordering children and grouping packets: its first valid
    /// lane's, as that lane holds it (a sum over the lanes cost three horizontal reductions
    /// per packet, and the lanes of a coherent packet are within [`COHERENT_COS`] of it).
    mean_dir: Vec3A,
    /// Lanes still looking for a hit.
    pending: u32,
    /// Every `t_max` is `+inf`: the lanes' bests started as [`Hit::MISS`] and need no
    /// resetting after the walk.
    unbounded: bool,
    /// The closest-hit acceptance runs in the lanes ([`Packet::take`]): the packet is
    /// unbounded, so every lane's best `t` is `+inf` or a triangle's f32 `t`, and its one key's
    /// `t` is an f32 too (`after_t`), so f32 comparisons decide exactly what the scalar rule's
    /// f64 ones do.
    lane_accept: bool,
    /// With `lane_accept`: each lane's best `t` so far, an f32 value (for any-hit queries it
    /// mirrors `q.best[l].t`; for closest hits it is the record, with the three below).
    best_t: V,
    /// With `lane_accept`, for closest hits: each lane's best hit so far lives here, not in
    /// `q.best`, and is written there once after the walk ([`Packet::write_hits`]): `best_t`
    /// and these, the prim id's bits in an f32 lane.
    best_prim: V,
    best_u: V,
    best_v: V,
    /// With `lane_accept`: the key's `t`.
    after_t: f32,
}

/// Where `Aabb::max` starts, in f32s: `Aabb` is `#[repr(C)] { min: Vec3A, max: Vec3A }` and a
/// `Vec3A` is 16 bytes (x, y, z, padding).
const AABB_MAX: usize = 4;
const _: () = assert!(std::mem::size_of::<Aabb>() == 8 * std::mem::size_of::<f32>());

const _: () = assert!(std::mem::size_of::<[Vec3; 3]>() == 9 * std::mem::size_of::<f32>());

/// Coordinate `k % 3` of vertex `k / 3` of `tri`.
#[inline(always)]
fn coordinate(tri: &[Vec3; 3], k: usize) -> f32 {
    debug_assert!(k < 9);
    // SAFETY: `Vec3` is `#[repr(C)] { x, y, z: f32 }`, so `[Vec3; 3]` is 9 contiguous f32s
    // (size asserted above) and `k < 9` names one of them.
    unsafe { *(tri as *const [Vec3; 3] as *const f32).add(k) }
}

/// The f32 at offset `k` of `b` (`k < 3`: `min[k]`; `4 <= k < 7`: `max[k - 4]`).
#[inline(always)]
fn plane(b: &Aabb, k: usize) -> f32 {
    debug_assert!(k % AABB_MAX < 3);
    // SAFETY: `Aabb` is 8 f32s (asserted above) of which `k` names one of the six
    // coordinates; `Aabb` is plain old data (`bytemuck::Pod`), so reading an f32 is valid.
    unsafe { *(b as *const Aabb as *const f32).add(k) }
}

/// The near and far slab planes of `b` in `octant`'s order (`Packet::octant`), broadcast.
#[inline(always)]
fn octant_planes<V: Lanes>(b: &Aabb, k: &[usize; 6]) -> [V; 6] {
    // Written out: a closure passed to `array::map` would not inline into the kernel.
    [
        V::splat(plane(b, k[0])),
        V::splat(plane(b, k[1])),
        V::splat(plane(b, k[2])),
        V::splat(plane(b, k[3])),
        V::splat(plane(b, k[4])),
        V::splat(plane(b, k[5])),
    ]
}

/// `+inf`: the entry distance of a lane that missed a box.
const MISSED: f32 = f32::INFINITY;

/// `if k == 0 { x } else if k == 1 { y } else { z }` per lane, `k` given as the masks
/// `k == 0` and `k == 1`.
#[inline(always)]
fn pick<V: Lanes>(k0: V::M, k1: V::M, x: V, y: V, z: V) -> V {
    V::select(k0, x, V::select(k1, y, z))
}

/// The near and far slab terms `(plane - o) * (1 / d)` of `b` per axis, each lane choosing
/// its planes by the sign of its `1 / d` (`neg`).
#[inline(always)]
fn slab_terms<V: Lanes>(b: &Aabb, o: [V; 3], inv: [V; 3], neg: [V::M; 3]) -> ([V; 3], [V; 3]) {
    let (lo, hi) = (b.min.to_array(), b.max.to_array());
    let (mut near, mut far) = ([V::splat(0.0); 3], [V::splat(0.0); 3]);
    for k in 0..3 {
        let t0 = V::splat(lo[k]).sub(o[k]).mul(inv[k]);
        let t1 = V::splat(hi[k]).sub(o[k]).mul(inv[k]);
        near[k] = V::select(neg[k], t1, t0);
        far[k] = V::select(neg[k], t0, t1);
    }
    (near, far)
}

/// [`QueryRay::slab`]'s fold of the slab terms into the entry and exit distances, within the
/// culling bounds `t_lo`, `t_hi`.
///
/// [`QueryRay::slab`]: crate::accel::bvh::QueryRay::slab
#[inline(always)]
fn fold<V: Lanes>(t_lo: V, t_hi: V, near: [V; 3], far: [V; 3]) -> (V, V) {
    let [nx, ny, nz] = near;
    let [fx, fy, fz] = far;
    // `max(a, b)` keeps `b` when `a` is NaN: the NaN term drops out, as in the scalar fold.
    let t_near = nz.max(ny.max(nx.max(t_lo)));
    let t_far = fz.min(fy.min(fx.min(V::splat(f32::INFINITY))));
    let t_far = t_hi.min(t_far.mul(V::splat(FAR_SCALE)));
    (t_near, t_far)
}

/// Whether the `pending` lanes of directions `d` spread wider than [`COHERENT_COS`]: some
/// lane's cosine to `m` (the packet's direction) is below it. Tested squared
/// (`d.m >= 0` and `(d.m)^2 >= cos^2 |d|^2 |m|^2`), so no square root or division is needed.
/// Only the speed depends on it.
#[inline(always)]
fn spread<V: Lanes>(d: [V; 3], m: Vec3A, pending: u32) -> bool {
    let m2 = m.length_squared();
    if m2.is_nan() || m2 <= 0.0 {
        return false;
    }
    let [dx, dy, dz] = d;
    let dm = dx
        .mul(V::splat(m.x))
        .add(dy.mul(V::splat(m.y)))
        .add(dz.mul(V::splat(m.z)));
    let d2 = dx.mul(dx).add(dy.mul(dy)).add(dz.mul(dz));
    let bound = d2.mul(V::splat(COHERENT_COS * COHERENT_COS * m2));
    let wide = dm.lt(V::splat(0.0)).or(dm.mul(dm).lt(bound));
    V::mask(pending).and(wide).bits() != 0
}

impl<V: Lanes> Packet<V> {
    /// The packet of `rays` (at most `V::N`). The per-lane constants are `TriRay::from_ray`'s
    /// and `QueryRay::new`'s, computed lane-parallel with the same operations (so the
    /// divisions run in SIMD); lanes without a valid ray get `t_hi = -inf` and never take part.
    #[inline(always)]
    /// `best` (the caller's hit slots) starts at `(t_max, NO_PRIM)`.
    ///
    /// None when no lane meets `root` (the BVH's root box) by its own slab test, the first
    /// test of the single-ray traversal too: every answer is then a miss, and `best` holds
    /// [`Hit::MISS`]. Background rays (most of the headline's) stop here, before the
    /// permutation, the shear and the coherence test are set up.
    fn new(
        rays: &PacketRays,
        after: &[HitKey],
        best: &mut [Hit],
        root: &Aabb,
    ) -> Option<Packet<V>> {
        let n = rays.len();
        debug_assert!(n <= V::N && n == after.len());
        debug_assert!(n == best.len());
        // f64 -> f32 as glam's as_vec3 (round to nearest). Missing lanes get d = (0, 0, 1).
        let ([ox, oy, oz, dx, dy, dz], (t_lo, t_hi, unbounded)) = match *rays {
            PacketRays::Structs(r) => (V::load_rays(r), Self::bounds(r, after)),
            // Camera queries: t_max = +inf and the key HitKey::START in every lane.
            PacketRays::Camera { rays, first, len } => {
                let lanes = if len == V::N {
                    camera_lanes(&rays.lanes(first))
                } else {
                    let r: SmallVec<[Ray; MAX_LANES]> =
                        (first..first + len).map(|i| rays.ray(i)).collect();
                    V::load_rays(&r)
                };
                let bounds = (
                    V::splat(lower_bound(HitKey::START)),
                    V::splat(upper_bound(f64::INFINITY)),
                    true,
                );
                (lanes, bounds)
            }
        };
        let (zero, inf) = (V::splat(0.0), V::splat(f32::INFINITY));

        // TriRay::from_ray: a lane hits nothing unless its origin and direction are finite
        // and the direction is not zero.
        let finite = |v: V| v.abs().lt(inf);
        let ok = finite(ox)
            .and(finite(oy))
            .and(finite(oz))
            .and(finite(dx))
            .and(finite(dy))
            .and(finite(dz))
            .and_not(dx.eq(zero).and(dy.eq(zero)).and(dz.eq(zero)));
        let present = if n >= 32 { u32::MAX } else { (1u32 << n) - 1 };
        let pending = ok.bits() & present;
        let on = V::mask(pending);
        let t_hi = V::select(on, t_hi, V::splat(f32::NEG_INFINITY));
        let one = V::splat(1.0);
        // QueryRay::new: 1 / d, +-inf for a zero component.
        let (ix, iy, iz) = (one.div(dx), one.div(dy), one.div(dz));
        let (neg_x, neg_y, neg_z) = (ix.lt(zero), iy.lt(zero), iz.lt(zero));
        // The root's slab test, as `traverse` does it first (`slab_terms` is `slab`'s
        // per-lane form: the same values).
        let (near, far) = slab_terms(root, [ox, oy, oz], [ix, iy, iz], [neg_x, neg_y, neg_z]);
        let (near, far) = fold(t_lo, t_hi, near, far);
        let pending = pending & near.le(far).bits();
        let t_hi = V::select(V::mask(pending), t_hi, V::splat(f32::NEG_INFINITY));
        if pending == 0 {
            best.fill(Hit::MISS);
            return None;
        }
        match rays {
            PacketRays::Structs(r) if !unbounded => {
                for (r, b) in r.iter().zip(best.iter_mut()) {
                    *b = Hit {
                        t: r.t_max,
                        ..Hit::MISS
                    };
                }
            }
            _ => best.fill(Hit::MISS),
        }

        // TriRay::new: kz = argmax |d| (ties to the later axis), kx, ky the next two,
        // swapped when d[kz] < 0.
        let (ax, ay, az) = (dx.abs(), dy.abs(), dz.abs());
        let (x_gt_y, x_gt_z, y_gt_z) = (ax.gt(ay), ax.gt(az), ay.gt(az));
        let z0 = x_gt_y.and(x_gt_z);
        let z1 = y_gt_z.and_not(x_gt_y);
        // kz == 2: neither of the above (z0 | z1 is never both).
        let all = V::mask(u32::MAX);
        let z2 = all.and_not(z0.or(z1));
        let dkz = pick::<V>(z0, z1, dx, dy, dz);
        let swap = dkz.lt(zero);
        let keep = all.and_not(swap);
        // Unswapped, kx = kz + 1 and ky = kz + 2 (mod 3); swapped, the other way round.
        let perm = Perm {
            x0: z2.and(keep).or(z1.and(swap)),
            x1: z0.and(keep).or(z2.and(swap)),
            y0: z1.and(keep).or(z2.and(swap)),
            y1: z2.and(keep).or(z0.and(swap)),
            z0,
            z1,
        };
        let dkx = pick::<V>(perm.x0, perm.x1, dx, dy, dz);
        let dky = pick::<V>(perm.y0, perm.y1, dx, dy, dz);

        // One permutation for the packet if every valid lane has the same.
        let same = |m: V::M| {
            let b = m.bits() & pending;
            b == 0 || b == pending
        };
        let uniform = if pending != 0
            && same(perm.x0)
            && same(perm.x1)
            && same(perm.y0)
            && same(perm.y1)
            && same(perm.z0)
            && same(perm.z1)
        {
            let l = pending.trailing_zeros();
            let k = |m0: V::M, m1: V::M| {
                if m0.bits() >> l & 1 != 0 {
                    0
                } else if m1.bits() >> l & 1 != 0 {
                    1
                } else {
                    2
                }
            };
            Some([
                k(perm.x0, perm.x1),
                k(perm.y0, perm.y1),
                k(perm.z0, perm.z1),
            ])
        } else {
            None
        };

        // The near plane is max where 1 / d < 0 (-0 included), as QueryRay::slab selects.
        let sign = |m: V::M| match m.bits() & pending {
            0 => Some(false),
            b if b == pending => Some(true),
            _ => None,
        };
        let octant = match (sign(neg_x), sign(neg_y), sign(neg_z)) {
            (Some(x), Some(y), Some(z)) => {
                let near = |neg: bool, k: usize| if neg { AABB_MAX + k } else { k };
                let far = |neg: bool, k: usize| if neg { k } else { AABB_MAX + k };
                Some([
                    near(x, 0),
                    near(y, 1),
                    near(z, 2),
                    far(x, 0),
                    far(y, 1),
                    far(z, 2),
                ])
            }
            _ => None,
        };
        // `pending != 0` here, and that lane's direction is finite and not zero.
        let mean_dir = rays.dir_f32(pending.trailing_zeros() as usize);
        Some(Packet {
            ox,
            oy,
            oz,
            ix,
            iy,
            iz,
            neg_x,
            neg_y,
            neg_z,
            okx: pick::<V>(perm.x0, perm.x1, ox, oy, oz),
            oky: pick::<V>(perm.y0, perm.y1, ox, oy, oz),
            okz: pick::<V>(perm.z0, perm.z1, ox, oy, oz),
            sx: dkx.div(dkz),
            sy: dky.div(dkz),
            // 1 / d[kz] is the slab test's reciprocal of that component.
            sz: pick::<V>(perm.z0, perm.z1, ix, iy, iz),
            perm,
            uniform,
            t_lo,
            t_hi,
            coherent: !spread([dx, dy, dz], mean_dir, pending),
            octant,
            mean_dir,
            pending,
            unbounded,
            lane_accept: unbounded && f64::from(after[0].t as f32) == after[0].t,
            best_t: inf,
            best_prim: V::splat(f32::from_bits(NO_PRIM)),
            best_u: zero,
            best_v: zero,
            after_t: after[0].t as f32,
        })
    }

    /// Each lane's culling bounds: [`lower_bound`] of its key and [`upper_bound`] of its
    /// `t_max` (lanes past `rays.len()`: 0 and `-inf`), and whether every `t_max` is `+inf`
    /// (camera rays: a lane's starting best is then [`Hit::MISS`] itself). A batch's first
    /// layer has one key and one `t_max` for every ray: one conversion, splat, instead of
    /// sixteen scalar stores that the vector load then waits for (store forwarding fails
    /// across them).
    #[inline(always)]
    fn bounds(rays: &[Ray], after: &[HitKey]) -> (V, V, bool) {
        let (t0, k0) = (rays[0].t_max, after[0]);
        if rays.iter().all(|r| r.t_max.to_bits() == t0.to_bits())
            && after
                .iter()
                .all(|k| k.t.to_bits() == k0.t.to_bits() && k.prim == k0.prim)
        {
            let unbounded = t0 == Hit::MISS.t;
            return (
                V::splat(lower_bound(k0)),
                V::splat(upper_bound(t0)),
                unbounded,
            );
        }
        let mut lo = [0.0f32; MAX_LANES];
        let mut hi = [f32::NEG_INFINITY; MAX_LANES];
        for (l, (r, &k)) in rays.iter().zip(after).enumerate() {
            lo[l] = lower_bound(k);
            hi[l] = upper_bound(r.t_max);
        }
        (V::load(&lo), V::load(&hi), false)
    }

    /// Whether the packet goes as a packet (else ray by ray, with the same hits).
    #[inline(always)]
    fn coherent(&self) -> bool {
        #[cfg(test)]
        if FORCE_PACKETS.with(|f| f.get()) {
            return true;
        }
        self.coherent
    }

    /// The conservative slab test of the `live` lanes against `b`, with [`QueryRay::slab`]'s
    /// values (NaN terms, from a zero direction component with the origin on a slab plane,
    /// leave their axis unconstrained): each lane's entry distance, or [`MISSED`] where the
    /// lane is not live or misses; and the lanes that meet the box.
    ///
    /// [`QueryRay::slab`]: crate::accel::bvh::QueryRay::slab
    #[inline(always)]
    fn slab<const OCTANT: bool>(&self, b: &Aabb, live: V::M) -> (V, V::M) {
        if let (true, Some(k)) = (OCTANT, self.octant) {
            // Every valid lane picks the same planes, so pick them once: the same
            // `(plane - o) * (1 / d)` per lane as below, without the selects.
            return self.slab_planes(&octant_planes(b, &k), live);
        }
        let (t_near, t_far) = self.slab_terms(b);
        let hit = live.and(t_near.le(t_far));
        (V::select(hit, t_near, V::splat(MISSED)), hit)
    }

    /// [`Packet::slab`] of a box whose near and far planes the caller has broadcast already
    /// (`planes`: near x, y, z, far x, y, z in the packet's octant): a group's packets share
    /// the octant, so at a leaf the planes are loaded once for all of them.
    #[inline(always)]
    fn slab_planes(&self, planes: &[V; 6], live: V::M) -> (V, V::M) {
        let t = |k: usize, o: V, i: V| planes[k].sub(o).mul(i);
        let (nx, ny, nz) = (
            t(0, self.ox, self.ix),
            t(1, self.oy, self.iy),
            t(2, self.oz, self.iz),
        );
        let (fx, fy, fz) = (
            t(3, self.ox, self.ix),
            t(4, self.oy, self.iy),
            t(5, self.oz, self.iz),
        );
        let (t_near, t_far) = self.fold(nx, ny, nz, fx, fy, fz);
        let hit = live.and(t_near.le(t_far));
        (V::select(hit, t_near, V::splat(MISSED)), hit)
    }

    /// The per-lane entry and exit distances of `b`, near and far planes chosen per lane.
    #[inline(always)]
    fn slab_terms(&self, b: &Aabb) -> (V, V) {
        let o = [self.ox, self.oy, self.oz];
        let (near, far) = slab_terms(
            b,
            o,
            [self.ix, self.iy, self.iz],
            [self.neg_x, self.neg_y, self.neg_z],
        );
        fold(self.t_lo, self.t_hi, near, far)
    }

    #[inline(always)]
    fn fold(&self, nx: V, ny: V, nz: V, fx: V, fy: V, fz: V) -> (V, V) {
        fold(self.t_lo, self.t_hi, [nx, ny, nz], [fx, fy, fz])
    }

    /// Vertex `i` of `tri` in every lane's (kx, ky, kz) order.
    #[inline(always)]
    fn permuted(&self, tri: &[Vec3; 3], i: usize) -> (V, V, V) {
        if let Some([kx, ky, kz]) = self.uniform {
            // A load at a packet-constant offset (`v[k]` compiles to a chain of branches).
            let c = |k: usize| V::splat(coordinate(tri, 3 * i + k));
            return (c(kx), c(ky), c(kz));
        }
        let v = tri[i];
        let (x, y, z) = (V::splat(v.x), V::splat(v.y), V::splat(v.z));
        let p = &self.perm;
        (
            pick::<V>(p.x0, p.x1, x, y, z),
            pick::<V>(p.y0, p.y1, x, y, z),
            pick::<V>(p.z0, p.z1, x, y, z),
        )
    }

    /// The watertight test (`triangle::intersect`) of one triangle against the `live` lanes.
    /// Returns the lanes inside with `det != 0` (as far as the f32 edge functions tell), the
    /// lanes needing the exact fallback (an edge function is exactly 0), and the edge
    /// functions and vertex depths for the inside lanes' `t`.
    #[inline(always)]
    fn triangle(&self, tri: &[Vec3; 3], live: V::M) -> (u32, u32, Edges<V>) {
        let (p0x, p0y, p0z) = self.permuted(tri, 0);
        let (p1x, p1y, p1z) = self.permuted(tri, 1);
        let (p2x, p2y, p2z) = self.permuted(tri, 2);
        // a = p0 - org in the lane's axis order: the scalar test subtracts all three
        // components and then picks, which gives the same values.
        let akz = p0z.sub(self.okz);
        let bkz = p1z.sub(self.okz);
        let ckz = p2z.sub(self.okz);
        let ax = p0x.sub(self.okx).sub(self.sx.mul(akz));
        let ay = p0y.sub(self.oky).sub(self.sy.mul(akz));
        let bx = p1x.sub(self.okx).sub(self.sx.mul(bkz));
        let by = p1y.sub(self.oky).sub(self.sy.mul(bkz));
        let cx = p2x.sub(self.okx).sub(self.sx.mul(ckz));
        let cy = p2y.sub(self.oky).sub(self.sy.mul(ckz));
        let e0 = cx.mul(by).sub(cy.mul(bx));
        let e1 = ax.mul(cy).sub(ay.mul(cx));
        let e2 = bx.mul(ay).sub(by.mul(ax));
        let zero = V::splat(0.0);
        let on_edge = e0.eq(zero).or(e1.eq(zero)).or(e2.eq(zero));
        // The scalar rule: inside when no edge function is 0 and all three are >= 0 or all
        // <= 0, and det != 0. With none 0, that is one sign bit for all three, and then det
        // (a sum of three terms of one sign) is not 0 either. A NaN edge function can pass
        // this sign test where the scalar comparisons fail it; its t is then NaN, which
        // `leaf` rejects before any lane can take the triangle.
        let det = e0.add(e1).add(e2);
        let inside = live.and(V::same_sign(e0, e1, e2)).and_not(on_edge);
        let e = Edges {
            e0,
            e1,
            e2,
            det,
            akz,
            bkz,
            ckz,
        };
        (inside.bits(), live.and(on_edge).bits(), e)
    }

    /// The single-ray acceptance rule for lane `l`.
    #[inline(always)]
    /// `t` is the triangle test's; `uv` gives its `u`, `v`, computed only for a hit taken.
    fn accept<const ANY_HIT: bool>(
        &mut self,
        q: &mut Query<'_>,
        l: usize,
        t: f32,
        id: u32,
        uv: impl FnOnce() -> (f32, f32),
    ) {
        // f32 -> f64 is exact, so these comparisons see the triangle's own t.
        let t = f64::from(t);
        let in_lanes = !ANY_HIT && self.lane_accept;
        let (best_t, best_prim) = if in_lanes {
            let (mut bt, mut bp) = ([0.0f32; MAX_LANES], [0.0f32; MAX_LANES]);
            self.best_t.store(&mut bt);
            self.best_prim.store(&mut bp);
            (f64::from(bt[l]), bp[l].to_bits())
        } else {
            (q.best[l].t, q.best[l].prim)
        };
        let better = t < best_t || (t == best_t && id < best_prim);
        if !(better && q.after[l].precedes(t, id)) {
            return;
        }
        let (u, v) = uv();
        let lane = V::mask(1 << l);
        if in_lanes {
            self.best_prim = V::select(lane, V::splat(f32::from_bits(id)), self.best_prim);
            self.best_u = V::select(lane, V::splat(u), self.best_u);
            self.best_v = V::select(lane, V::splat(v), self.best_v);
        } else {
            q.best[l] = Hit { t, prim: id, u, v };
        }
        if self.lane_accept {
            self.best_t = V::select(lane, V::splat(t as f32), self.best_t);
        }
        if ANY_HIT {
            self.t_hi = V::select(lane, V::splat(f32::NEG_INFINITY), self.t_hi);
            self.pending &= !(1 << l);
        } else {
            self.t_hi = V::select(lane, V::splat(upper_bound(t)), self.t_hi);
        }
    }

    /// The acceptance rule of [`Packet::accept`] for the `inside` lanes at once (`lane_accept`
    /// packets): a lane takes triangle `id` at its `t` when `after_t < t < best_t`, which is
    /// the rule's verdict wherever neither comparison ties. Returns the lanes where one ties
    /// (`t == after_t` or `t == best_t`: the id decides), for [`Packet::accept`] itself.
    #[inline(always)]
    fn take(&mut self, inside: u32, t: V, u: V, v: V, id: u32) -> u32 {
        let inside = V::mask(inside);
        let tie = inside.and(t.eq(V::splat(self.after_t)).or(t.eq(self.best_t)));
        let take = inside
            .and(t.gt(V::splat(self.after_t)))
            .and(t.lt(self.best_t));
        if take.bits() != 0 {
            self.best_t = V::select(take, t, self.best_t);
            self.best_prim = V::select(take, V::splat(f32::from_bits(id)), self.best_prim);
            self.best_u = V::select(take, u, self.best_u);
            self.best_v = V::select(take, v, self.best_v);
            // upper_bound of each lane's t (t is an f32, so its `as f32` is t itself).
            let bound = t.mul(V::splat(UPPER_SCALE)).min(V::splat(f32::MAX));
            self.t_hi = V::select(take, bound, self.t_hi);
        }
        tie.bits()
    }

    /// Writes the hits a closest-hit `lane_accept` packet kept in its lanes to `best` (one per
    /// ray; a lane that took none writes [`Hit::MISS`], which its starting lanes hold).
    #[inline(always)]
    fn write_hits(&self, best: &mut [Hit]) {
        V::store_hits(self.best_t, self.best_prim, self.best_u, self.best_v, best);
    }

    /// Tests the triangles `first..first + count` of the leaf order against the `live` lanes.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn leaf<const ANY_HIT: bool>(
        &mut self,
        q: &mut Query<'_>,
        tris: &[[Vec3; 3]],
        ids: &[u32],
        first: usize,
        count: usize,
        live: V::M,
    ) {
        for (tri, &id) in tris[first..first + count]
            .iter()
            .zip(&ids[first..first + count])
        {
            let (mut inside, mut zero, e) = self.triangle(tri, live);
            if ANY_HIT {
                inside &= self.pending;
                zero &= self.pending;
            }
            // Leaf early-out (notes/coherent-traversal.md §4.1): no lane is in the triangle,
            // so no division.
            if inside | zero == 0 {
                continue;
            }
            let mut t = [0.0f32; MAX_LANES];
            let (mut u, mut v) = ([0.0f32; MAX_LANES], [0.0; MAX_LANES]);
            if inside != 0 {
                // triangle::intersect's t: the same products, sums and quotient.
                let t_scaled =
                    e.e0.mul(self.sz.mul(e.akz))
                        .add(e.e1.mul(self.sz.mul(e.bkz)))
                        .add(e.e2.mul(self.sz.mul(e.ckz)));
                let tq = t_scaled.div(e.det);
                // Rejects t < 0 (opposite signs), NaN and overflow.
                let ok = tq.ge(V::splat(0.0)).and(tq.le(V::splat(f32::MAX)));
                inside &= ok.bits();
                let tq = tq.abs();
                if !ANY_HIT && self.lane_accept {
                    // Every lane that is inside and needs no tie-break is decided here; the
                    // rest join the exact-fallback lanes below.
                    let (uq, vq) = (e.e1.div(e.det), e.e2.div(e.det));
                    inside = self.take(inside, tq, uq, vq, id);
                    if inside | zero == 0 {
                        continue;
                    }
                    uq.store(&mut u);
                    vq.store(&mut v);
                }
                tq.store(&mut t);
                // triangle::intersect's u and v, the same quotients: two vector divisions
                // here cost less than two scalar ones per hit taken, because several lanes of
                // a packet take their hit from each triangle some lane is inside. Any-hit callers
                // read only whether there is a hit (`occluded`): no u and v.
                if !ANY_HIT && !self.lane_accept {
                    e.e1.div(e.det).store(&mut u);
                    e.e2.div(e.det).store(&mut v);
                }
            }
            let mut todo = inside | zero;
            while todo != 0 {
                let l = todo.trailing_zeros() as usize;
                todo &= todo - 1;
                if zero & (1 << l) != 0 {
                    // The lane is valid, so from_ray gives its TriRay (the scalar test's own).
                    let ray = q.rays.ray(l);
                    let h = TriRay::from_ray(&ray).and_then(|r| triangle::intersect(&r, tri));
                    if let Some(h) = h {
                        self.accept::<ANY_HIT>(q, l, h.t, id, || (h.u, h.v));
                    }
                } else {
                    self.accept::<ANY_HIT>(q, l, t[l], id, || (u[l], v[l]));
                }
            }
        }
    }
}

/// One packet's rays, keys and (running) closest hits, as the caller passed them.
struct Query<'a> {
    rays: PacketRays<'a>,
    after: &'a [HitKey],
    best: &'a mut [Hit],
}

/// The rays of one packet: structs, or camera rays `first..first + len` in lanes.
#[derive(Clone, Copy)]
enum PacketRays<'a> {
    Structs(&'a [Ray]),
    Camera {
        rays: &'a CameraRays,
        first: usize,
        len: usize,
    },
}

impl<'a> PacketRays<'a> {
    #[inline(always)]
    fn of(rays: Rays<'a>, first: usize, len: usize) -> PacketRays<'a> {
        match rays {
            Rays::Structs(r) => PacketRays::Structs(&r[first..first + len]),
            Rays::Camera(rays) => PacketRays::Camera { rays, first, len },
        }
    }

    #[inline(always)]
    fn len(&self) -> usize {
        match *self {
            PacketRays::Structs(r) => r.len(),
            PacketRays::Camera { len, .. } => len,
        }
    }

    /// Lane `l`'s direction in f32 (`as f32` of each component).
    #[inline(always)]
    fn dir_f32(&self, l: usize) -> Vec3A {
        match *self {
            PacketRays::Structs(r) => {
                let d = r[l].dir;
                Vec3A::new(d.x as f32, d.y as f32, d.z as f32)
            }
            PacketRays::Camera { rays, first, .. } => Vec3A::from_array(rays.dir_f32(first + l)),
        }
    }

    /// Lane `l`'s ray.
    #[inline(always)]
    fn ray(&self, l: usize) -> Ray {
        match *self {
            PacketRays::Structs(r) => r[l],
            PacketRays::Camera { rays, first, .. } => rays.ray(first + l),
        }
    }
}

/// Edge functions, their sum and the unscaled vertex depths of one triangle in every lane.
struct Edges<V> {
    e0: V,
    e1: V,
    e2: V,
    det: V,
    akz: V,
    bkz: V,
    ckz: V,
}

/// Packets whose directions spread wider than this (the cosine of every lane's direction to
/// their mean) are traced one ray at a time: their lanes would part at the first nodes and
/// the packet would pay for every lane at every node, so incoherent rays are slower as
/// packets than one by one (results/performance.md).
const COHERENT_COS: f32 = 0.9;

#[cfg(test)]
thread_local! {
    /// Tests trace every packet as a packet, however incoherent, to exercise the kernels on
    /// lanes with mixed axis permutations and signs.
    static FORCE_PACKETS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    /// Packets traced under a shared interval test (frustum.rs), for the tests to see that
    /// they exercised it.
    static GROUPED: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// The lanes `[ox, oy, oz, dx, dy, dz]` of a packet of camera rays.
#[inline(always)]
fn camera_lanes<V: Lanes>(l: &PacketLanes) -> [V; 6] {
    let mut f = [V::splat(0.0); 6];
    for (k, f) in f.iter_mut().enumerate() {
        *f = match varying_field(l.first, k) {
            Some(j) => V::load(l.varying[j]),
            None => V::splat(l.shared[k]),
        };
    }
    f
}

/// The driver: packets of `V::N` consecutive rays; incoherent ones are left to the caller
/// (their chunk indices in `deferred`).
#[inline(always)]
fn run<V: Lanes, const ANY_HIT: bool>(
    bvh: &Bvh,
    rays: Rays,
    after: &[HitKey],
    hits: &mut [Hit],
    deferred: &mut Vec<u32>,
) {
    assert!(V::N <= MAX_LANES);
    assert_eq!(rays.len(), after.len());
    assert_eq!(rays.len(), hits.len());
    let Some(root) = bvh.nodes().first().map(|n| n.aabb()) else {
        hits.fill(Hit::MISS);
        return;
    };
    // A depth-first walk that descends into one child and pushes the other holds at most one
    // entry per level.
    // On this call's stack frame, so a call (one per batch of up to 1024 rays) allocates
    // nothing: where rays meet little, a heap buffer per call is a measurable share of the work.
    // Built when a packet first goes alone: grouped batches (nearly every camera batch)
    // never touch it, so they do not pay for filling it.
    let depth = bvh.stats().depth + 1;
    let mut stack = None;
    let mut group_stack = frustum::GroupStack::new();
    assert!(V::GROUP <= frustum::MAX_GROUP);
    let mut packets: SmallVec<[Packet<V>; frustum::MAX_GROUP]> = SmallVec::new();
    let group = V::N * V::GROUP;
    for (g, (ag, hg)) in after.chunks(group).zip(hits.chunks_mut(group)).enumerate() {
        packets.clear();
        let mut queries: SmallVec<[Query<'_>; frustum::MAX_GROUP]> = SmallVec::new();
        for (c, (a, h)) in ag.chunks(V::N).zip(hg.chunks_mut(V::N)).enumerate() {
            let first = g * group + c * V::N;
            let r = PacketRays::of(rays, first, a.len());
            let Some(p) = Packet::<V>::new(&r, a, h, root) else {
                continue;
            };
            if !p.coherent() {
                deferred.push((g * V::GROUP + c) as u32);
                continue;
            }
            packets.push(p);
            queries.push(Query {
                rays: r,
                after: a,
                best: h,
            });
        }
        // The whole group under one interval test; if its packets cannot share one, each run
        // of `frustum::SUBGROUP` packets under its own (a 64-packet group of shadow rays
        // toward several lights is rarely coherent, its quarters often are); else packet by
        // packet.
        let n = packets.len();
        let whole = if n >= 2 {
            frustum::Frustum::of(&packets)
        } else {
            None
        };
        if let Some(f) = whole {
            frustum::traverse::<V, ANY_HIT>(bvh, &f, &mut packets, &mut queries, &mut group_stack);
        } else {
            let runs = packets
                .chunks_mut(frustum::SUBGROUP)
                .zip(queries.chunks_mut(frustum::SUBGROUP));
            for (ps, qs) in runs {
                let sub = if ps.len() >= 2 && ps.len() < n {
                    frustum::Frustum::of(ps)
                } else {
                    None
                };
                if let Some(f) = sub {
                    frustum::traverse::<V, ANY_HIT>(bvh, &f, ps, qs, &mut group_stack);
                    continue;
                }
                for (p, q) in ps.iter_mut().zip(qs.iter_mut()) {
                    let stack = stack.get_or_insert_with(|| Stack {
                        node: smallvec::smallvec![0; depth],
                        t_near: smallvec::smallvec![V::splat(MISSED); depth],
                    });
                    if p.octant.is_some() {
                        traverse::<V, ANY_HIT, true>(bvh, p, q, stack);
                    } else {
                        traverse::<V, ANY_HIT, false>(bvh, p, q, stack);
                    }
                }
            }
        }
        // A lane that took no hit still holds its (t_max, NO_PRIM) start: make it a miss.
        for (p, q) in packets.iter().zip(&mut queries) {
            if !ANY_HIT && p.lane_accept {
                p.write_hits(q.best);
                continue;
            }
            if p.unbounded {
                continue;
            }
            for h in q.best.iter_mut() {
                if h.prim == NO_PRIM {
                    *h = Hit::MISS;
                }
            }
        }
    }
}

/// The traversal stack: nodes and each lane's entry distance (`MISSED` for lanes that missed
/// it), allocated once per batch.
struct Stack<V> {
    node: SmallVec<[u32; 64]>,
    t_near: SmallVec<[V; 64]>,
}

#[inline(always)]
fn traverse<V: Lanes, const ANY_HIT: bool, const OCTANT: bool>(
    bvh: &Bvh,
    p: &mut Packet<V>,
    q: &mut Query<'_>,
    stack: &mut Stack<V>,
) {
    let nodes = bvh.nodes();
    let (tris, ids) = (bvh.leaf_triangles(), bvh.original_ids());
    let Some(root) = nodes.first() else {
        return;
    };
    if p.pending == 0 {
        return;
    }
    let (mut t_near, _) = p.slab::<OCTANT>(root.aabb(), V::mask(u32::MAX));
    let mut index = 0usize;
    let mut depth = 0usize;
    loop {
        // The lanes for which the node can still hold an accepted hit (the bound may have
        // shrunk since it was pushed).
        let live = t_near.le(p.t_hi);
        if live.bits() != 0 {
            let node = &nodes[index];
            if node.is_leaf() {
                let (first, count) = (node.first_index as usize, node.prim_count as usize);
                p.leaf::<ANY_HIT>(q, tris, ids, first, count, live);
                if ANY_HIT && p.pending == 0 {
                    return;
                }
            } else {
                let left = node.first_index as usize;
                let (bl, br) = (nodes[left].aabb(), nodes[left + 1].aabb());
                let (tl, hit_l) = p.slab::<OCTANT>(bl, live);
                let (tr, hit_r) = p.slab::<OCTANT>(br, live);
                match (hit_l.bits() != 0, hit_r.bits() != 0) {
                    (true, true) => {
                        // Nearer child first along the packet's mean direction.
                        let gap = (bl.min + bl.max - br.min - br.max).dot(p.mean_dir);
                        let (near, far) = if gap <= 0.0 {
                            ((left, tl), (left + 1, tr))
                        } else {
                            ((left + 1, tr), (left, tl))
                        };
                        stack.node[depth] = far.0 as u32;
                        stack.t_near[depth] = far.1;
                        depth += 1;
                        (index, t_near) = near;
                        continue;
                    }
                    (true, false) => {
                        (index, t_near) = (left, tl);
                        continue;
                    }
                    (false, true) => {
                        (index, t_near) = (left + 1, tr);
                        continue;
                    }
                    (false, false) => {}
                }
            }
        }
        if depth == 0 {
            return;
        }
        depth -= 1;
        index = stack.node[depth] as usize;
        t_near = stack.t_near[depth];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::bvh::{BuildQuality, QueryRay};
    use crate::accel::traversal::Traversal;
    use crate::scene::resolved::Scene;
    use glam::DVec3;

    use crate::sample::sampler::uniform_stream as rng;

    /// Every traversal this CPU runs, the scalar oracle first.
    fn traversals() -> Vec<Traversal> {
        let mut all = vec![Traversal::Scalar];
        all.extend(
            crate::base::isa::exercised("packet traversals", &Traversal::ALL)
                .into_iter()
                .filter(|&t| t != Traversal::Scalar),
        );
        all
    }

    /// A hit as bits, so -0 vs +0 or a changed rounding shows.
    fn bits_of(h: &Hit) -> (u64, u32, u32, u32) {
        (h.t.to_bits(), h.prim, h.u.to_bits(), h.v.to_bits())
    }

    fn sphere_triangles(n: u32) -> Vec<[Vec3; 3]> {
        let mesh = crate::scene::shapes::tess_sphere(n).unwrap();
        crate::scene::object::triangles(&mesh).collect()
    }

    /// Rays that stress exactness: aimed at every vertex and edge midpoint from inside and
    /// outside (cracks and ties at shared edges), axis-aligned rays through vertex
    /// coordinates (zero direction components, origins on slab planes), random incoherent
    /// rays, and bounded rays.
    fn hard_rays(tris: &[[Vec3; 3]]) -> Vec<Ray> {
        let mut r = rng(11);
        let mut targets: Vec<DVec3> = Vec::new();
        for t in tris {
            for k in 0..3 {
                let (a, b) = (t[k].as_dvec3(), t[(k + 1) % 3].as_dvec3());
                targets.push(a);
                targets.push(0.5 * (a + b));
            }
        }
        let mut rays = Vec::new();
        let origins = [
            DVec3::new(0.1, 0.2, -0.05),
            DVec3::ZERO,
            DVec3::new(0.0, 0.0, 4.0),
            DVec3::new(-2.5, 1.5, 2.0),
        ];
        for o in origins {
            for &t in &targets {
                rays.push(Ray::new(o, t - o));
            }
        }
        // Axis-aligned rays through vertex coordinates, both signs, with -0 components.
        for t in tris.iter().step_by(3) {
            let p = t[0].as_dvec3();
            for (o, d) in [
                (DVec3::new(p.x, p.y, 3.0), DVec3::new(0.0, 0.0, -1.0)),
                (DVec3::new(p.x, p.y, -3.0), DVec3::new(-0.0, 0.0, 1.0)),
                (DVec3::new(3.0, p.y, p.z), DVec3::new(-1.0, -0.0, 0.0)),
                (DVec3::new(p.x, -3.0, p.z), DVec3::new(0.0, 2.0, -0.0)),
            ] {
                rays.push(Ray::new(o, d));
            }
        }
        // Incoherent rays, some bounded, some degenerate.
        for i in 0..20_000 {
            let o = DVec3::new(r() * 6.0 - 3.0, r() * 6.0 - 3.0, r() * 6.0 - 3.0);
            let d = DVec3::new(r() - 0.5, r() - 0.5, r() - 0.5);
            let mut ray = Ray::new(o, d);
            if i % 3 == 0 {
                ray.t_max = r() * 8.0;
            }
            rays.push(ray);
        }
        rays.push(Ray::new(DVec3::ZERO, DVec3::ZERO));
        rays.push(Ray::new(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::Z));
        rays
    }

    /// [`check_paths`] with the packets chosen by coherence, then with every packet forced
    /// through the kernels; for the rays in their order and shuffled.
    fn check_all_paths(tris: &[[Vec3; 3]], rays: &[Ray]) -> usize {
        let mut shuffled = rays.to_vec();
        let mut r = rng(5);
        for i in (1..shuffled.len()).rev() {
            let j = (r() * (i + 1) as f64) as usize;
            shuffled.swap(i, j);
        }
        let mut compared = 0;
        for force in [false, true] {
            FORCE_PACKETS.with(|f| f.set(force));
            compared += check_paths(tris, rays) + check_paths(tris, &shuffled);
        }
        FORCE_PACKETS.with(|f| f.set(false));
        compared
    }

    thread_local! {
        /// Batches `check_paths` also traced from their f32 lanes.
        static LANE_BATCHES: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    }

    /// Steps every ray through all its hits with the scalar traversal and checks that each
    /// other traversal gives the same hit bits for the same keys, and the same occlusion.
    fn check_paths(tris: &[[Vec3; 3]], rays: &[Ray]) -> usize {
        let bvh = Bvh::build(tris, BuildQuality::Medium).unwrap();
        let mut keys = vec![HitKey::START; rays.len()];
        let mut compared = 0;
        for _layer in 0..4 {
            let mut reference = vec![Hit::MISS; rays.len()];
            let mut blocked_ref = vec![false; rays.len()];
            bvh.intersect_batch(Traversal::Scalar, rays, &keys, &mut reference);
            bvh.occluded_batch(Traversal::Scalar, rays, &keys, &mut blocked_ref);
            // The first layer of rays from one origin, all unbounded, is a camera query: the
            // kernels also take it from the rays' f32 lanes.
            let lanes = (_layer == 0).then(|| CameraRays::from_rays(rays)).flatten();
            for t in traversals().into_iter().skip(1) {
                let mut hits = vec![Hit::MISS; rays.len()];
                bvh.intersect_batch(t, rays, &keys, &mut hits);
                for (i, (a, b)) in hits.iter().zip(&reference).enumerate() {
                    assert_eq!(bits_of(a), bits_of(b), "{t:?} ray {i} {:?}", rays[i]);
                }
                if let Some(lanes) = &lanes {
                    hits.fill(Hit::MISS);
                    bvh.intersect_rays(t, Rays::Camera(lanes), &keys, &mut hits);
                    for (i, (a, b)) in hits.iter().zip(&reference).enumerate() {
                        assert_eq!(bits_of(a), bits_of(b), "{t:?} lanes, ray {i} {:?}", rays[i]);
                    }
                    LANE_BATCHES.with(|c| c.set(c.get() + 1));
                }
                let mut blocked = vec![false; rays.len()];
                bvh.occluded_batch(t, rays, &keys, &mut blocked);
                assert_eq!(blocked, blocked_ref, "{t:?} occlusion");
                compared += hits.iter().filter(|h| h.is_hit()).count();
            }
            for (k, h) in keys.iter_mut().zip(&reference) {
                if h.is_hit() {
                    *k = h.key();
                }
            }
        }
        compared
    }

    #[test]
    fn packet_slab_test_gives_the_single_ray_entry_distances() {
        // Exact boxes (no padding), zero direction components, origins on slab planes and
        // bounded rays: each lane's entry distance equals QueryRay::slab's, miss for miss.
        let mut r = rng(17);
        let pick = |r: &mut dyn FnMut() -> f64| match (r() * 4.0) as u32 {
            0 => 0.0,
            1 => 1.0,
            _ => r() * 4.0 - 2.0,
        };
        let (mut checked, mut octants) = (0, 0);
        for round in 0..4000 {
            // Every other packet has one direction sign per axis (zero components as +-0),
            // for the shared-octant plane choice.
            let signs = DVec3::new(
                if r() < 0.5 { -1.0 } else { 1.0 },
                if r() < 0.5 { -1.0 } else { 1.0 },
                if r() < 0.5 { -1.0 } else { 1.0 },
            );
            let lo = Vec3::new(
                pick(&mut r) as f32,
                pick(&mut r) as f32,
                pick(&mut r) as f32,
            );
            let size = Vec3::new(r() as f32, r() as f32, r() as f32) * 3.0;
            let b = Aabb::new(lo.into(), (lo + size).into());
            let corner = |k: u32| {
                let (a, c) = (b.min.as_dvec3(), b.max.as_dvec3());
                DVec3::new(
                    if k & 1 == 0 { a.x } else { c.x },
                    if k & 2 == 0 { a.y } else { c.y },
                    if k & 4 == 0 { a.z } else { c.z },
                )
            };
            let rays: Vec<Ray> = (0..16)
                .map(|l| {
                    let o = DVec3::new(pick(&mut r), pick(&mut r), pick(&mut r));
                    // Half the lanes graze a corner, where t_near meets t_far.
                    let d = if l % 2 == 0 {
                        corner((r() * 8.0) as u32) - o
                    } else {
                        DVec3::new(pick(&mut r), pick(&mut r), pick(&mut r))
                    };
                    let d = if round % 2 == 1 { d.abs() * signs } else { d };
                    Ray {
                        t_max: if r() < 0.5 { f64::INFINITY } else { r() * 8.0 },
                        ..Ray::new(o, d)
                    }
                })
                .collect();
            let keys: Vec<HitKey> = (0..16)
                .map(|_| HitKey {
                    t: if r() < 0.5 { 0.0 } else { r() },
                    prim: 0,
                })
                .collect();
            let mut best = [Hit::MISS; 8];
            // A root box holding everything, so that only the bounds can drop a lane.
            let everywhere = Aabb::new(Vec3A::NEG_INFINITY, Vec3A::INFINITY);
            let Some(p) = Packet::<Portable8>::new(
                &PacketRays::Structs(&rays[..8]),
                &keys[..8],
                &mut best,
                &everywhere,
            ) else {
                continue;
            };
            let all = Portable8::mask(u32::MAX);
            let mut got = [[0.0; MAX_LANES]; 2];
            p.slab::<false>(&b, all).0.store(&mut got[0]);
            p.slab::<true>(&b, all).0.store(&mut got[1]);
            octants += p.octant.is_some() as usize;
            let (mut lo, mut hi) = ([0.0; MAX_LANES], [0.0; MAX_LANES]);
            p.t_lo.store(&mut lo);
            p.t_hi.store(&mut hi);
            for l in 0..8 {
                if p.pending & (1 << l) == 0 {
                    continue;
                }
                // Equal as numbers: the sign of a zero entry distance may differ (glam's
                // max of -0 and +0), which no comparison sees.
                let want = QueryRay::new(&rays[l])
                    .and_then(|q| q.slab(&b, lo[l], hi[l]))
                    .unwrap_or(MISSED);
                assert_eq!(got[0][l], want, "lane {l}: {:?} {b:?}", rays[l]);
                assert_eq!(got[1][l], want, "octant, lane {l}: {:?} {b:?}", rays[l]);
                checked += (want != MISSED) as usize;
            }
        }
        assert!(checked > 2000, "{checked}");
        assert!(octants > 1500, "{octants}");
    }

    #[test]
    fn simd_ray_loads_equal_the_scalar_conversion() {
        // The AVX-512 transpose against `as f32`, bit for bit, for every packet length.
        #[cfg(target_arch = "x86_64")]
        if !crate::base::isa::exercised(
            "packet AVX-512 ray loads",
            &[Traversal::Packet(Kernel::Avx512x16)],
        )
        .is_empty()
        {
            let mut r = rng(23);
            let rays: Vec<Ray> = (0..16)
                .map(|_| {
                    let v = |r: &mut dyn FnMut() -> f64| (r() - 0.5) * 1e3;
                    Ray::new(
                        DVec3::new(v(&mut r), v(&mut r), v(&mut r)),
                        DVec3::new(v(&mut r), -0.0, v(&mut r)),
                    )
                })
                .collect();
            for n in 0..=16 {
                let got = Avx512x16::load_rays(&rays[..n]);
                let mut lanes = [[0.0f32; MAX_LANES]; 6];
                for (v, a) in got.iter().zip(&mut lanes) {
                    v.store(a);
                }
                for l in 0..16 {
                    let want = match rays[..n].get(l) {
                        Some(r) => [r.origin.as_vec3(), r.dir.as_vec3()],
                        None => [Vec3::ZERO, Vec3::Z],
                    };
                    let want = [want[0].to_array(), want[1].to_array()].concat();
                    for (c, (got, want)) in lanes.iter().zip(&want).enumerate() {
                        assert_eq!(got[l].to_bits(), want.to_bits(), "n {n} lane {l} c {c}");
                    }
                }
            }
        }
    }

    #[test]
    fn every_kernel_gives_the_scalar_hits_on_hard_rays() {
        let tris = sphere_triangles(24);
        let rays = hard_rays(&tris);
        let compared = check_all_paths(&tris, &rays);
        assert!(compared > 50_000, "{compared}");
    }

    /// Triangles and origins around 1e20, where the edge functions' products overflow
    /// (1e40 is past f32::MAX) and `inf - inf` makes them NaN, which the kernels' sign test
    /// lets through and the scalar comparisons do not (packet.rs `triangle`): a counter put
    /// in once saw about 120,000 such lanes here. Every kernel must still give the scalar
    /// hits.
    #[test]
    fn every_kernel_gives_the_scalar_hits_when_edge_functions_overflow() {
        let m = 1.0e20f32;
        let tris = vec![
            [
                Vec3::new(-m, -m, m),
                Vec3::new(m, -m, m),
                Vec3::new(0.0, m, m),
            ],
            [
                Vec3::new(-m, m, -m),
                Vec3::new(m, m, -m),
                Vec3::new(m, -m, 0.0),
            ],
            [
                Vec3::new(-m, -m, 0.0),
                Vec3::new(m, -m, 0.0),
                Vec3::new(0.0, m, 0.0),
            ],
        ];
        let mut r = rng(41);
        let mut rays = Vec::new();
        for _ in 0..2048 {
            let mut c = || (r() * 2.0 - 1.0) * 0.5e20;
            let o = DVec3::new(c(), c(), c());
            for t in &tris {
                let w = [r(), r(), r()];
                let p = (w[0] * t[0].as_dvec3() + w[1] * t[1].as_dvec3() + w[2] * t[2].as_dvec3())
                    / (w[0] + w[1] + w[2]);
                rays.push(Ray::new(o, p - o));
            }
        }
        let compared = check_all_paths(&tris, &rays);
        assert!(compared > 300, "{compared}");
    }

    /// Camera-like batches as render.rs makes them (16 rays per pixel, 16 pixels per batch)
    /// aimed at vertices and edge midpoints, where a shared edge ties and a too tight interval
    /// would lose a hit; also from an origin inside the sphere and with bounded rays.
    #[test]
    fn grouped_packets_give_the_scalar_hits() {
        let tris = sphere_triangles(24);
        let mut rays = Vec::new();
        let mut r = rng(29);
        for (o, t_max) in [
            (DVec3::new(0.0, 0.0, 4.0), f64::INFINITY),
            (DVec3::new(0.1, -0.2, 0.05), f64::INFINITY),
            (DVec3::new(-2.0, 1.5, 3.0), 4.2),
        ] {
            for t in &tris {
                for k in 0..3 {
                    let (a, b) = (t[k].as_dvec3(), t[(k + 1) % 3].as_dvec3());
                    for target in [a, 0.5 * (a + b)] {
                        // 16 samples within about a pixel of the target; the first exact.
                        for s in 0..16 {
                            let j = if s == 0 { 0.0 } else { 1e-3 };
                            let jitter = DVec3::new(r() - 0.5, r() - 0.5, r() - 0.5) * j;
                            let mut ray = Ray::new(o, target + jitter - o);
                            ray.t_max = t_max;
                            rays.push(ray);
                        }
                    }
                }
            }
        }
        GROUPED.with(|g| g.set(0));
        LANE_BATCHES.with(|c| c.set(0));
        // The batches of each origin alone: those of the first two are camera queries.
        let per_origin = rays.len() / 3;
        let mut compared = 0;
        for batch in rays.chunks(per_origin) {
            compared += check_paths(&tris, batch);
        }
        let lane_batches = LANE_BATCHES.with(|c| c.get());
        assert_eq!(
            lane_batches,
            2 * (traversals().len() - 1),
            "batches traced from lanes"
        );
        let grouped = GROUPED.with(|g| g.get());
        assert!(compared > 100_000, "{compared}");
        // Most packets are grouped (the kernels of this CPU, layer by layer).
        assert!(grouped > rays.len() / 16, "only {grouped} packets grouped");
    }

    #[test]
    fn every_kernel_breaks_exact_ties_by_the_lower_id() {
        // Each triangle twice (the same t on both copies) and a few flat quads in axis
        // planes, so ties and zero edge functions are everywhere.
        let mut tris = sphere_triangles(8);
        let copy = tris.clone();
        tris.extend(copy.iter().rev());
        for k in 0..4 {
            let z = k as f32 * 0.25 - 0.5;
            let (a, b, c, d) = (
                Vec3::new(-1.0, -1.0, z),
                Vec3::new(1.0, -1.0, z),
                Vec3::new(1.0, 1.0, z),
                Vec3::new(-1.0, 1.0, z),
            );
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
        let rays = hard_rays(&tris);
        check_all_paths(&tris, &rays);
    }

    #[test]
    fn every_kernel_gives_the_scalar_image_bits() {
        let scenes = [
            // The default teapot, small.
            include_str!("../../scenes/default.toml")
                .replace("width = 512", "width = 40")
                .replace("height = 512", "height = 36")
                .replace("spp = 16", "spp = 4"),
            // Translucency, shadows, several light types and analytic shapes.
            r#"
            [camera]
            eye = [0.3, 1.2, 4.0]
            width = 37
            height = 29
            [render]
            spp = 4
            shadows = true
            back_faces = "two_sided"
            seed = 3
            [materials.glass]
            diffuse = [0.3, 0.6, 0.9, 0.4]
            specular = [1.0, 1.0, 1.0]
            shininess = 40.0
            [[lights]]
            position = [1.0, 2.0, 3.0, 1.0]
            [[lights]]
            position = [-1.0, 1.0, 0.5, 0.0]
            diffuse = [0.3, 0.3, 0.5]
            [[lights]]
            position = [0.0, 3.0, 0.0, 1.0]
            spot_direction = [0.0, -1.0, 0.0]
            spot_cutoff_deg = 30.0
            [[objects]]
            shape = "tess_sphere"
            tessellation = 12
            material = "glass"
            [[objects]]
            shape = "sphere"
            scale = [0.3, 0.3, 0.3]
            translate = [-0.9, 0.0, 0.8]
            [[objects]]
            shape = "torus"
            tessellation = 10
            translate = [0.6, 0.2, 0.5]
            [[objects]]
            shape = "box"
            tessellation = 2
            scale = [3.0, 0.1, 3.0]
            translate = [0.0, -1.2, 0.0]
            "#
            .to_string(),
        ];
        for text in scenes {
            let scene = Scene::from_str(&text, std::path::Path::new("inline.toml")).unwrap();
            let mut reference = None;
            for t in traversals() {
                let opts = crate::render::tiles::RenderOptions {
                    threads: Some(2),
                    kernels: crate::render::integrator::Kernels {
                        traversal: t,
                        ..Default::default()
                    },
                    ..Default::default()
                };
                let (img, _) = crate::render::tiles::render(&scene, &opts).unwrap();
                let bits: Vec<u32> = img.pixels.iter().flatten().map(|v| v.to_bits()).collect();
                match &reference {
                    None => reference = Some(bits),
                    Some(r) => assert!(r == &bits, "{t:?} changes the image"),
                }
            }
        }
    }
}
