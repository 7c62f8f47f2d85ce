//! Packet traversal: `N` rays (8 or 16) walk obvhs' BVH2 node array together, for the batch
//! queries of [`Bvh`](crate::bvh::Bvh) (one tile's camera rays, their continuation rays and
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
//!   `a * b + c` into an FMA), so a SIMD lane and the scalar code round identically. Lanes whose
//!   edge functions hit exactly 0 take the scalar test itself (its f64 fallback), and the
//!   acceptance of a hit (`t`, the key, ties on the id) is the scalar f64 code.
//! - **Kernels** are one generic body instantiated per lane count and compiled for AVX-512,
//!   AVX2 or plain SSE2 through `#[target_feature]`; which one runs is decided at run time
//!   ([`Kernel`]), never by build flags, so reference images do not depend on the build.
//! - **Traversal**: a shared stack of (node, per-lane entry distance); a lane is alive at a node
//!   while its entry distance is within its own current bound; the nearer child (for the first
//!   alive lane) is visited first; a leaf's triangles are tested against all alive lanes, and
//!   the division for `t` is done only for the lanes inside a triangle.

use glam::Vec3;
use obvhs::aabb::Aabb;

use crate::bvh::{Bvh, FAR_SCALE, lower_bound, upper_bound};
use crate::ray::{Hit, HitKey, NO_PRIM, Ray};
use crate::triangle::{self, TriHit, TriRay};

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
    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable8 => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2x8 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512x16 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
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
pub(crate) fn intersect(
    kernel: Kernel,
    bvh: &Bvh,
    rays: &[Ray],
    after: &[HitKey],
    hits: &mut [Hit],
) {
    debug_assert!(kernel.available());
    let mut deferred = Vec::new();
    let n = dispatch::<false>(kernel, bvh, rays, after, hits, &mut deferred);
    for &c in &deferred {
        let r = c as usize * n..(c as usize * n + n).min(rays.len());
        bvh.intersect_scalar(&rays[r.clone()], &after[r.clone()], &mut hits[r]);
    }
}

/// Runs `kernel`; returns its lane count. Incoherent packets are left out and their chunk
/// indices put in `deferred`, for the caller's single-ray loop: that loop then runs outside
/// the `#[target_feature]` kernel, as the same code as [`Traversal::Scalar`] (called from
/// inside the AVX-512 kernel it ran about twice as slow).
///
/// [`Traversal::Scalar`]: crate::bvh::Traversal::Scalar
fn dispatch<const ANY_HIT: bool>(
    kernel: Kernel,
    bvh: &Bvh,
    rays: &[Ray],
    after: &[HitKey],
    hits: &mut [Hit],
    deferred: &mut Vec<u32>,
) -> usize {
    match kernel {
        Kernel::Portable8 => {
            run::<8, ANY_HIT>(bvh, rays, after, hits, deferred);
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
            run::<8, ANY_HIT>(bvh, rays, after, hits, deferred);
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
        let n = dispatch::<true>(kernel, bvh, r, a, h, &mut deferred);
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
        rays: &[Ray],
        after: &[HitKey],
        hits: &mut [Hit],
        deferred: &mut Vec<u32>,
    ) {
        run::<8, ANY_HIT>(bvh, rays, after, hits, deferred)
    }

    #[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq")]
    pub(super) fn run_avx512<const ANY_HIT: bool>(
        bvh: &Bvh,
        rays: &[Ray],
        after: &[HitKey],
        hits: &mut [Hit],
        deferred: &mut Vec<u32>,
    ) {
        run::<16, ANY_HIT>(bvh, rays, after, hits, deferred)
    }
}

/// One stack entry: a node and each lane's entry distance (`+inf` for lanes that missed it).
#[derive(Clone, Copy)]
struct Entry<const N: usize> {
    node: u32,
    t_near: [f32; N],
}

/// The per-lane constants and running results of one packet, in SoA form.
struct Packet<const N: usize> {
    /// Origin and `1 / d` for the slab test.
    ox: [f32; N],
    oy: [f32; N],
    oz: [f32; N],
    ix: [f32; N],
    iy: [f32; N],
    iz: [f32; N],
    /// The f32 direction (for the fallback's `TriRay` and the coherence test).
    dx: [f32; N],
    dy: [f32; N],
    dz: [f32; N],
    /// The origin's components in each lane's (kx, ky, kz) order, and the shear.
    okx: [f32; N],
    oky: [f32; N],
    okz: [f32; N],
    sx: [f32; N],
    sy: [f32; N],
    sz: [f32; N],
    /// Each lane's axis permutation, or one for the whole packet.
    kx: [u32; N],
    ky: [u32; N],
    kz: [u32; N],
    uniform: Option<[usize; 3]>,
    /// Culling bounds: `t_hi` is `-inf` for lanes without a query or (any hit) already done.
    t_lo: [f32; N],
    t_hi: [f32; N],
    after: [HitKey; N],
    best: [Hit; N],
    /// Lanes still looking for a hit.
    pending: u32,
}

/// `+inf`: the entry distance of a lane that missed a box.
const MISSED: f32 = f32::INFINITY;

impl<const N: usize> Packet<N> {
    /// The packet of `rays` (at most `N`). The per-lane constants are `TriRay::from_ray`'s and
    /// `QueryRay::new`'s, computed lane-parallel with the same operations (so the divisions
    /// run in SIMD); lanes without a valid ray get `t_hi = -inf` and never take part.
    #[inline(always)]
    fn new(rays: &[Ray], after: &[HitKey]) -> Packet<N> {
        let n = rays.len();
        let (mut dx, mut dy, mut dz) = ([0.0f32; N], [0.0f32; N], [1.0f32; N]);
        let (mut ox, mut oy, mut oz) = ([0.0f32; N], [0.0f32; N], [0.0f32; N]);
        for (l, r) in rays.iter().enumerate() {
            // f64 -> f32 as glam's as_vec3 (round to nearest).
            ox[l] = r.origin.x as f32;
            oy[l] = r.origin.y as f32;
            oz[l] = r.origin.z as f32;
            dx[l] = r.dir.x as f32;
            dy[l] = r.dir.y as f32;
            dz[l] = r.dir.z as f32;
        }
        let mut p = Packet {
            ox,
            oy,
            oz,
            dx,
            dy,
            dz,
            ix: [1.0; N],
            iy: [1.0; N],
            iz: [1.0; N],
            okx: [0.0; N],
            oky: [0.0; N],
            okz: [0.0; N],
            sx: [0.0; N],
            sy: [0.0; N],
            sz: [1.0; N],
            kx: [0; N],
            ky: [1; N],
            kz: [2; N],
            uniform: None,
            t_lo: [0.0; N],
            t_hi: [f32::NEG_INFINITY; N],
            after: [HitKey::START; N],
            best: [Hit::MISS; N],
            pending: 0,
        };
        let pick = |k: u32, x: f32, y: f32, z: f32| {
            if k == 0 {
                x
            } else if k == 1 {
                y
            } else {
                z
            }
        };
        for l in 0..N {
            // TriRay::new: kz = argmax |d| (ties to the later axis), kx, ky the next two,
            // swapped when d[kz] < 0.
            let (ax, ay, az) = (dx[l].abs(), dy[l].abs(), dz[l].abs());
            let kz: u32 = if ax > ay {
                if ax > az { 0 } else { 2 }
            } else if ay > az {
                1
            } else {
                2
            };
            let k1 = if kz == 2 { 0 } else { kz + 1 };
            let k2 = if k1 == 2 { 0 } else { k1 + 1 };
            let dkz = pick(kz, dx[l], dy[l], dz[l]);
            let (kx, ky) = if dkz < 0.0 { (k2, k1) } else { (k1, k2) };
            let dkx = pick(kx, dx[l], dy[l], dz[l]);
            let dky = pick(ky, dx[l], dy[l], dz[l]);
            p.kx[l] = kx;
            p.ky[l] = ky;
            p.kz[l] = kz;
            p.sx[l] = dkx / dkz;
            p.sy[l] = dky / dkz;
            p.sz[l] = 1.0 / dkz;
            p.okx[l] = pick(kx, ox[l], oy[l], oz[l]);
            p.oky[l] = pick(ky, ox[l], oy[l], oz[l]);
            p.okz[l] = pick(kz, ox[l], oy[l], oz[l]);
            // QueryRay::new: 1 / d, +-inf for a zero component.
            p.ix[l] = 1.0 / dx[l];
            p.iy[l] = 1.0 / dy[l];
            p.iz[l] = 1.0 / dz[l];
        }
        let mut perm: Option<[u32; 3]> = None;
        let mut same = true;
        for (l, (ray, &a)) in rays.iter().zip(after).enumerate().take(n) {
            let o = Vec3::new(ox[l], oy[l], oz[l]);
            let d = Vec3::new(dx[l], dy[l], dz[l]);
            // TriRay::from_ray: such a ray hits nothing.
            if !o.is_finite() || !d.is_finite() || d == Vec3::ZERO {
                continue;
            }
            let k = [p.kx[l], p.ky[l], p.kz[l]];
            match perm {
                None => perm = Some(k),
                Some(k0) => same &= k0 == k,
            }
            p.t_lo[l] = lower_bound(a);
            p.t_hi[l] = upper_bound(ray.t_max);
            p.after[l] = a;
            p.best[l].t = ray.t_max;
            p.pending |= 1 << l;
        }
        if same {
            p.uniform = perm.map(|k| k.map(|k| k as usize));
        }
        p
    }

    /// Lane `l`'s `TriRay`, for the exact fallback of the triangle test: the same values
    /// `TriRay::new` computes.
    #[inline(always)]
    fn tri_ray(&self, l: usize) -> TriRay {
        TriRay {
            org: Vec3::new(self.ox[l], self.oy[l], self.oz[l]),
            dir: Vec3::new(self.dx[l], self.dy[l], self.dz[l]),
            kx: self.kx[l] as usize,
            ky: self.ky[l] as usize,
            kz: self.kz[l] as usize,
            sx: self.sx[l],
            sy: self.sy[l],
            sz: self.sz[l],
        }
    }

    /// Whether the valid lanes point roughly the same way (see [`COHERENT_COS`]).
    #[inline(always)]
    fn coherent(&self) -> bool {
        #[cfg(test)]
        if FORCE_PACKETS.with(|f| f.get()) {
            return true;
        }
        let (mut ux, mut uy, mut uz) = ([0.0f32; N], [0.0f32; N], [0.0f32; N]);
        let (mut mx, mut my, mut mz) = (0.0f32, 0.0f32, 0.0f32);
        for l in 0..N {
            let on = self.pending & (1 << l) != 0;
            let (x, y, z) = (self.dx[l], self.dy[l], self.dz[l]);
            let len = (x * x + y * y + z * z).sqrt();
            let s = if on && len > 0.0 { 1.0 / len } else { 0.0 };
            ux[l] = x * s;
            uy[l] = y * s;
            uz[l] = z * s;
            mx += ux[l];
            my += uy[l];
            mz += uz[l];
        }
        let len = (mx * mx + my * my + mz * mz).sqrt();
        if len.is_nan() || len <= 0.0 {
            return true;
        }
        let (mx, my, mz) = (mx / len, my / len, mz / len);
        let mut worst = 1.0f32;
        for l in 0..N {
            let on = self.pending & (1 << l) != 0;
            let c = ux[l] * mx + uy[l] * my + uz[l] * mz;
            worst = if on && c < worst { c } else { worst };
        }
        worst >= COHERENT_COS
    }

    /// The packet's mean direction's sign per axis, for ordering children.
    #[inline(always)]
    fn mean_dir(&self) -> Vec3 {
        let (mut x, mut y, mut z) = (0.0f32, 0.0f32, 0.0f32);
        for l in 0..N {
            let on = self.pending & (1 << l) != 0;
            x += if on { self.dx[l] } else { 0.0 };
            y += if on { self.dy[l] } else { 0.0 };
            z += if on { self.dz[l] } else { 0.0 };
        }
        Vec3::new(x, y, z)
    }

    /// The conservative slab test of every lane against `b`, with [`QueryRay::slab`]'s values
    /// (NaN terms, from a zero direction component with the origin on a slab plane, leave
    /// their axis unconstrained): each lane's entry distance, or [`MISSED`] where the lane is
    /// not alive or misses.
    #[inline(always)]
    fn slab(&self, b: &Aabb, alive: &Mask<N>) -> [f32; N] {
        let (lo, hi) = (b.min, b.max);
        let mut out = [MISSED; N];
        for l in 0..N {
            let x0 = (lo.x - self.ox[l]) * self.ix[l];
            let x1 = (hi.x - self.ox[l]) * self.ix[l];
            let y0 = (lo.y - self.oy[l]) * self.iy[l];
            let y1 = (hi.y - self.oy[l]) * self.iy[l];
            let z0 = (lo.z - self.oz[l]) * self.iz[l];
            let z1 = (hi.z - self.oz[l]) * self.iz[l];
            let (nx, fx) = if self.ix[l] < 0.0 { (x1, x0) } else { (x0, x1) };
            let (ny, fy) = if self.iy[l] < 0.0 { (y1, y0) } else { (y0, y1) };
            let (nz, fz) = if self.iz[l] < 0.0 { (z1, z0) } else { (z0, z1) };
            let mut t_near = self.t_lo[l];
            t_near = if nx > t_near { nx } else { t_near };
            t_near = if ny > t_near { ny } else { t_near };
            t_near = if nz > t_near { nz } else { t_near };
            let mut t_far = f32::INFINITY;
            t_far = if fx < t_far { fx } else { t_far };
            t_far = if fy < t_far { fy } else { t_far };
            t_far = if fz < t_far { fz } else { t_far };
            t_far *= FAR_SCALE;
            t_far = if self.t_hi[l] < t_far {
                self.t_hi[l]
            } else {
                t_far
            };
            out[l] = if alive[l] != 0 && t_near <= t_far {
                t_near
            } else {
                MISSED
            };
        }
        out
    }

    /// Vertex `v` in every lane's (kx, ky, kz) order.
    #[inline(always)]
    fn permuted(&self, v: Vec3) -> ([f32; N], [f32; N], [f32; N]) {
        if let Some([kx, ky, kz]) = self.uniform {
            let a = v.to_array();
            return ([a[kx]; N], [a[ky]; N], [a[kz]; N]);
        }
        let pick = |k: u32| {
            if k == 0 {
                v.x
            } else if k == 1 {
                v.y
            } else {
                v.z
            }
        };
        let (mut x, mut y, mut z) = ([0.0; N], [0.0; N], [0.0; N]);
        for l in 0..N {
            x[l] = pick(self.kx[l]);
            y[l] = pick(self.ky[l]);
            z[l] = pick(self.kz[l]);
        }
        (x, y, z)
    }

    /// The watertight test (`triangle::intersect`) of one triangle against the alive lanes.
    /// Returns (lanes inside with `det != 0`, lanes needing the exact fallback, and the edge
    /// functions and sheared z of the vertices for the candidates' `t`).
    #[inline(always)]
    fn triangle(&self, tri: &[Vec3; 3], alive: &Mask<N>) -> (u32, u32, Edges<N>) {
        let (p0x, p0y, p0z) = self.permuted(tri[0]);
        let (p1x, p1y, p1z) = self.permuted(tri[1]);
        let (p2x, p2y, p2z) = self.permuted(tri[2]);
        let mut e = Edges {
            e0: [0.0; N],
            e1: [0.0; N],
            e2: [0.0; N],
            az: [0.0; N],
            bz: [0.0; N],
            cz: [0.0; N],
        };
        let mut inside = [0u32; N];
        let mut zero = [0u32; N];
        for l in 0..N {
            // a = p0 - org, in the lane's axis order (the same subtractions as the scalar
            // test, which subtracts all three components and then picks).
            let akx = p0x[l] - self.okx[l];
            let aky = p0y[l] - self.oky[l];
            let akz = p0z[l] - self.okz[l];
            let bkx = p1x[l] - self.okx[l];
            let bky = p1y[l] - self.oky[l];
            let bkz = p1z[l] - self.okz[l];
            let ckx = p2x[l] - self.okx[l];
            let cky = p2y[l] - self.oky[l];
            let ckz = p2z[l] - self.okz[l];
            let ax = akx - self.sx[l] * akz;
            let ay = aky - self.sy[l] * akz;
            let bx = bkx - self.sx[l] * bkz;
            let by = bky - self.sy[l] * bkz;
            let cx = ckx - self.sx[l] * ckz;
            let cy = cky - self.sy[l] * ckz;
            let e0 = cx * by - cy * bx;
            let e1 = ax * cy - ay * cx;
            let e2 = bx * ay - by * ax;
            let z = e0 == 0.0 || e1 == 0.0 || e2 == 0.0;
            let inner =
                (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
            let det = e0 + e1 + e2;
            inside[l] = alive[l] & (!z && inner && det != 0.0) as u32;
            zero[l] = alive[l] & z as u32;
            e.e0[l] = e0;
            e.e1[l] = e1;
            e.e2[l] = e2;
            e.az[l] = self.sz[l] * akz;
            e.bz[l] = self.sz[l] * bkz;
            e.cz[l] = self.sz[l] * ckz;
        }
        (bits(&inside), bits(&zero), e)
    }

    /// The rest of the watertight test for a lane inside the triangle: `t`, `u`, `v` exactly
    /// as `triangle::intersect` computes them.
    #[inline(always)]
    fn finish(e: &Edges<N>, l: usize) -> Option<TriHit> {
        let (e0, e1, e2) = (e.e0[l], e.e1[l], e.e2[l]);
        let det = e0 + e1 + e2;
        let t_scaled = e0 * e.az[l] + e1 * e.bz[l] + e2 * e.cz[l];
        let t = t_scaled / det;
        if !(0.0..=f32::MAX).contains(&t) {
            return None;
        }
        Some(TriHit {
            t: t.abs(),
            u: e1 / det,
            v: e2 / det,
        })
    }

    /// The single-ray acceptance rule for lane `l`: true when the hit was taken.
    #[inline(always)]
    fn accept<const ANY_HIT: bool>(&mut self, l: usize, h: TriHit, id: u32) -> bool {
        // f32 -> f64 is exact, so these comparisons see the triangle's own t.
        let t = f64::from(h.t);
        let best = &mut self.best[l];
        let better = t < best.t || (t == best.t && id < best.prim);
        if !(better && self.after[l].precedes(t, id)) {
            return false;
        }
        *best = Hit {
            t,
            prim: id,
            u: h.u,
            v: h.v,
        };
        if ANY_HIT {
            self.t_hi[l] = f32::NEG_INFINITY;
            self.pending &= !(1 << l);
        } else {
            self.t_hi[l] = upper_bound(t);
        }
        true
    }
}

/// Edge functions and scaled vertex depths of one triangle in every lane.
struct Edges<const N: usize> {
    e0: [f32; N],
    e1: [f32; N],
    e2: [f32; N],
    az: [f32; N],
    bz: [f32; N],
    cz: [f32; N],
}

/// A lane mask, 0 or 1 per lane. (`[bool; N]` would read better, but with it LLVM's cost
/// model leaves the AVX2 kernel's lane loops scalar.)
type Mask<const N: usize> = [u32; N];

/// The mask as bits, lane `l` in bit `l`.
#[inline(always)]
fn bits<const N: usize>(m: &Mask<N>) -> u32 {
    let mut b = 0u32;
    for (l, &x) in m.iter().enumerate() {
        b |= x << l;
    }
    b
}

/// Lanes whose entry distance is within their bound.
#[inline(always)]
fn alive<const N: usize>(t_near: &[f32; N], t_hi: &[f32; N]) -> Mask<N> {
    let mut a = [0u32; N];
    for l in 0..N {
        a[l] = (t_near[l] <= t_hi[l]) as u32;
    }
    a
}

/// Packets whose directions spread wider than this (the cosine of every lane's direction to
/// their mean) are traced one ray at a time: their lanes would part at the first nodes and
/// the packet would pay for every lane at every node (random rays ran 1.5-2.5 times slower as
/// packets than one by one in `cargo bench --bench traversal`).
const COHERENT_COS: f32 = 0.9;

#[cfg(test)]
thread_local! {
    /// Tests trace every packet as a packet, however incoherent, to exercise the kernels on
    /// lanes with mixed axis permutations and signs.
    static FORCE_PACKETS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The driver: packets of `N` consecutive rays; incoherent ones are left to the caller
/// (their chunk indices in `deferred`).
#[inline(always)]
fn run<const N: usize, const ANY_HIT: bool>(
    bvh: &Bvh,
    rays: &[Ray],
    after: &[HitKey],
    hits: &mut [Hit],
    deferred: &mut Vec<u32>,
) {
    assert!(N <= 32);
    assert_eq!(rays.len(), after.len());
    assert_eq!(rays.len(), hits.len());
    let mut stack: Vec<Entry<N>> = Vec::with_capacity(bvh.stats().depth + 2);
    for (c, ((r, a), h)) in rays
        .chunks(N)
        .zip(after.chunks(N))
        .zip(hits.chunks_mut(N))
        .enumerate()
    {
        let mut p = Packet::<N>::new(r, a);
        if !p.coherent() {
            deferred.push(c as u32);
            continue;
        }
        traverse::<N, ANY_HIT>(bvh, &mut p, &mut stack);
        for (h, best) in h.iter_mut().zip(&p.best) {
            *h = if best.prim == NO_PRIM {
                Hit::MISS
            } else {
                *best
            };
        }
    }
}

#[inline(always)]
fn traverse<const N: usize, const ANY_HIT: bool>(
    bvh: &Bvh,
    p: &mut Packet<N>,
    stack: &mut Vec<Entry<N>>,
) {
    let nodes = bvh.nodes();
    let (tris, ids) = (bvh.leaf_triangles(), bvh.original_ids());
    let Some(root) = nodes.first() else {
        return;
    };
    if p.pending == 0 {
        return;
    }
    stack.clear();
    let dir = p.mean_dir();
    let all = [1u32; N];
    let t_root = p.slab(root.aabb(), &all);
    stack.push(Entry {
        node: 0,
        t_near: t_root,
    });
    while let Some(entry) = stack.pop() {
        let live = alive(&entry.t_near, &p.t_hi);
        let live_bits = bits(&live);
        if live_bits == 0 {
            continue;
        }
        let node = &nodes[entry.node as usize];
        if node.is_leaf() {
            let first = node.first_index as usize;
            let count = node.prim_count as usize;
            for (tri, &id) in tris[first..first + count]
                .iter()
                .zip(&ids[first..first + count])
            {
                let (inside, zero, e) = p.triangle(tri, &live);
                let mut todo = inside | zero;
                while todo != 0 {
                    let l = todo.trailing_zeros() as usize;
                    todo &= todo - 1;
                    if ANY_HIT && p.pending & (1 << l) == 0 {
                        continue;
                    }
                    let h = if zero & (1 << l) != 0 {
                        triangle::intersect(&p.tri_ray(l), tri)
                    } else {
                        Packet::<N>::finish(&e, l)
                    };
                    if let Some(h) = h {
                        p.accept::<ANY_HIT>(l, h, id);
                    }
                }
            }
            if ANY_HIT && p.pending == 0 {
                return;
            }
        } else {
            let left = node.first_index;
            let tl = p.slab(nodes[left as usize].aabb(), &live);
            let tr = p.slab(nodes[left as usize + 1].aabb(), &live);
            let hit_l = bits(&alive(&tl, &p.t_hi)) != 0;
            let hit_r = bits(&alive(&tr, &p.t_hi)) != 0;
            match (hit_l, hit_r) {
                (true, true) => {
                    // Nearer child first along the packet's mean direction.
                    let (bl, br) = (nodes[left as usize].aabb(), nodes[left as usize + 1].aabb());
                    let gap = (bl.min + bl.max - br.min - br.max).dot(dir.into());
                    let (near, far) = if gap <= 0.0 {
                        ((left, tl), (left + 1, tr))
                    } else {
                        ((left + 1, tr), (left, tl))
                    };
                    stack.push(Entry {
                        node: far.0,
                        t_near: far.1,
                    });
                    stack.push(Entry {
                        node: near.0,
                        t_near: near.1,
                    });
                }
                (true, false) => stack.push(Entry {
                    node: left,
                    t_near: tl,
                }),
                (false, true) => stack.push(Entry {
                    node: left + 1,
                    t_near: tr,
                }),
                (false, false) => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{BuildQuality, QueryRay, Traversal};
    use crate::scene::Scene;
    use glam::DVec3;

    use crate::sampler::uniform_stream as rng;

    /// Every traversal this CPU runs, the scalar oracle first.
    fn traversals() -> Vec<Traversal> {
        let mut all = vec![Traversal::Scalar];
        for t in Traversal::ALL {
            if t != Traversal::Scalar && t.resolve() != Traversal::Scalar {
                all.push(t);
            }
        }
        all
    }

    /// A hit as bits, so -0 vs +0 or a changed rounding shows.
    fn bits_of(h: &Hit) -> (u64, u32, u32, u32) {
        (h.t.to_bits(), h.prim, h.u.to_bits(), h.v.to_bits())
    }

    fn sphere_triangles(n: u32) -> Vec<[Vec3; 3]> {
        let mesh = crate::shapes::tess_sphere(n).unwrap();
        crate::object::triangles(&mesh).collect()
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

    /// Steps every ray through all its hits with the scalar traversal and checks that each
    /// other traversal gives the same hit bits for the same keys, and the same occlusion.
    fn check_paths(tris: &[[Vec3; 3]], rays: &[Ray]) -> usize {
        let mut bvh = Bvh::build(tris, BuildQuality::Medium).unwrap();
        let mut keys = vec![HitKey::START; rays.len()];
        let mut compared = 0;
        for _layer in 0..4 {
            let mut reference = vec![Hit::MISS; rays.len()];
            let mut blocked_ref = vec![false; rays.len()];
            bvh.set_traversal(Traversal::Scalar);
            bvh.intersect_batch(rays, &keys, &mut reference);
            bvh.occluded_batch(rays, &keys, &mut blocked_ref);
            for t in traversals().into_iter().skip(1) {
                bvh.set_traversal(t);
                let mut hits = vec![Hit::MISS; rays.len()];
                bvh.intersect_batch(rays, &keys, &mut hits);
                for (i, (a, b)) in hits.iter().zip(&reference).enumerate() {
                    assert_eq!(bits_of(a), bits_of(b), "{t:?} ray {i} {:?}", rays[i]);
                }
                let mut blocked = vec![false; rays.len()];
                bvh.occluded_batch(rays, &keys, &mut blocked);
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
        let mut checked = 0;
        for _ in 0..2000 {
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
            let p = Packet::<16>::new(&rays, &keys);
            let got = p.slab(&b, &[1; 16]);
            for l in 0..16 {
                // Equal as numbers: the sign of a zero entry distance may differ (glam's
                // max of -0 and +0), which no comparison sees.
                let want = QueryRay::new(&rays[l])
                    .and_then(|q| q.slab(&b, p.t_lo[l], p.t_hi[l]))
                    .unwrap_or(MISSED);
                assert_eq!(got[l], want, "lane {l}: {:?} {b:?}", rays[l]);
                checked += (want != MISSED) as usize;
            }
        }
        assert!(checked > 1000, "{checked}");
    }

    #[test]
    fn every_kernel_gives_the_scalar_hits_on_hard_rays() {
        let tris = sphere_triangles(24);
        let rays = hard_rays(&tris);
        let compared = check_all_paths(&tris, &rays);
        assert!(compared > 50_000, "{compared}");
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
            include_str!("../scenes/default.toml")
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
            let mut scene = Scene::from_str(&text, std::path::Path::new("inline.toml")).unwrap();
            let mut reference = None;
            for t in traversals() {
                scene.geometry.set_traversal(t);
                let opts = crate::render::RenderOptions {
                    threads: Some(2),
                    ..Default::default()
                };
                let (img, _) = crate::render::render(&scene, &opts).unwrap();
                let bits: Vec<u32> = img.pixels.iter().flatten().map(|v| v.to_bits()).collect();
                match &reference {
                    None => reference = Some(bits),
                    Some(r) => assert!(r == &bits, "{t:?} changes the image"),
                }
            }
        }
    }
}
