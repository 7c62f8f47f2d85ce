//! Sixteen hits shaded at once in f64 SIMD lanes: the surface record (`surface.rs`) and the
//! lighting model (`lighting.rs`, `shading.rs`) of mesh hits with Phong or faceted shading,
//! written once more over [`crate::base::wide`] lanes with the same operations in the same order, so
//! every lane's colour has the scalar path's bits. The scalar path stays the definition and the
//! oracle: `ShadingKernel::Scalar` renders with it, and tests/lanes_equal_scalar.rs compares the two
//! bit for bit on every scene and kernel.
//!
//! Why: per sample the refinement and the lighting model take about five divisions and four
//! square roots in f64 (ten and five without the shared reciprocals of
//! `surface::TrianglePlane` and `lighting::toward`). A scalar `divsd` issues once every 4
//! cycles; `vdivpd` on 8 lanes once every 16, so the lanes halve that floor and run the
//! multiplies and adds around it in SIMD; one hit at a time these two steps are a large part
//! of a render. In the lanes the divider no longer limits them: one division and one square
//! root fewer per hit make no measurable difference (results/performance.md).
//! Moving the data costs as much as the arithmetic: the inputs arrive by gathers
//! (`gather.rs`), a chunk on one mesh looks the mesh up once, and a chunk of one material
//! lights with it as constants (the `per_hit` bench measures both steps per hit).
//!
//! Flat and Gouraud shading (which light the corners) and analytic shapes stay scalar: the
//! integrator sends only [`eligible`] hits here.

use crate::accel::batch::Rays;
use crate::accel::ray::Hit;
use crate::base::isa::{self, CpuKernel, Isa};
use crate::base::power;
use crate::base::wide::{Arrays, F, Lanes, M, N, V3};
use crate::scene::light::{Attenuation, Light};
use crate::scene::modes::SpecularModel;
use crate::scene::modes::{BackFaces, ClampMode, ShadingMode};
use crate::scene::resolved::{Body, Object, Scene};
use crate::shade::gather::{Gather, Loops};
use crate::shade::surface::TrianglePlane;
use glam::{DVec3, DVec4};

pub use crate::base::wide::N as LANES;

/// Which code shades the eligible hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadingKernel {
    /// One hit at a time (`surface.rs`, `shading.rs`): the oracle.
    Scalar,
    /// Sixteen lanes as plain arrays, baseline x86-64 (SSE2) code.
    Portable,
    /// The same lanes compiled for AVX2 (four ymm registers per 16 lanes).
    Avx2,
    /// The same lanes compiled for AVX-512 (two zmm registers per 16 lanes).
    Avx512,
}

impl ShadingKernel {
    /// Every kernel, in the order the tests compare them.
    pub const ALL: [ShadingKernel; 4] = [
        ShadingKernel::Scalar,
        ShadingKernel::Portable,
        ShadingKernel::Avx2,
        ShadingKernel::Avx512,
    ];

    /// The instruction set of a lane kernel (None: the scalar path).
    pub fn isa(self) -> Option<Isa> {
        match self {
            ShadingKernel::Scalar => None,
            ShadingKernel::Portable => Some(Isa::Portable),
            ShadingKernel::Avx2 => Some(Isa::Avx2),
            ShadingKernel::Avx512 => Some(Isa::Avx512),
        }
    }

    pub fn available(self) -> bool {
        self.isa().is_none_or(Isa::available)
    }

    /// The widest kernel this CPU runs.
    pub fn best() -> ShadingKernel {
        match Isa::best() {
            Isa::Portable => ShadingKernel::Portable,
            Isa::Avx2 => ShadingKernel::Avx2,
            Isa::Avx512 => ShadingKernel::Avx512,
        }
    }

    /// A kernel by its command-line name; "auto" is [`ShadingKernel::best`].
    pub fn from_name(name: &str) -> Option<ShadingKernel> {
        if name == "auto" {
            return Some(ShadingKernel::best());
        }
        ShadingKernel::ALL.into_iter().find(|k| k.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            ShadingKernel::Scalar => "scalar",
            ShadingKernel::Portable => "portable",
            ShadingKernel::Avx2 => "avx2",
            ShadingKernel::Avx512 => "avx512",
        }
    }

    /// The kernel named on the command line ("auto": [`ShadingKernel::best`]); the message
    /// says which names exist, or what this CPU lacks for the one named.
    pub fn choose(name: &str) -> Result<ShadingKernel, String> {
        let kernel = ShadingKernel::from_name(name)
            .ok_or("not one of auto, scalar, portable, avx2, avx512".to_string())?;
        isa::require(kernel, &ShadingKernel::ALL)
    }
}

impl CpuKernel for ShadingKernel {
    fn name(self) -> &'static str {
        ShadingKernel::name(self)
    }

    fn lacking(self) -> Option<&'static str> {
        self.isa().and_then(Isa::lacking)
    }
}

/// Whether hits on `object` are shaded here: mesh objects with Phong or faceted shading.
#[inline]
pub fn eligible(scene: &Scene, object: u32) -> bool {
    object_eligible(&scene.objects[object as usize])
}

/// [`eligible`] of an object.
#[inline]
pub fn object_eligible(obj: &Object) -> bool {
    matches!(obj.body, Body::Mesh { .. })
        && matches!(obj.shading, ShadingMode::Phong | ShadingMode::Faceted)
}

/// The part of up to sixteen surface records that shading reads, one lane per hit (lanes past
/// `len` repeat the last item and are never read).
#[derive(Clone, Copy, Debug)]
pub struct SurfaceLanes {
    pub len: usize,
    /// Each lane's ray (an index into the batch).
    pub ray: [u32; N],
    pub object: [u32; N],
    pub p: V3,
    pub ng: V3,
    pub ns: V3,
    /// Bit `k` set where lane `k` sees the front face.
    pub front: u32,
}

impl SurfaceLanes {
    /// Bit `k` set for each lane `k < len` (at most [`LANES`]) that holds a hit.
    pub fn valid(&self) -> u32 {
        (1u32 << self.len) - 1
    }
}

/// The surface records of `items` (at most [`LANES`], each `(ray index into rays, index into
/// hits)`, the hit on an [`eligible`] object), as `surface::surface` builds them. Indices, not
/// copies: a copied `Hit` pushed and reloaded stalls store forwarding.
pub fn refine(
    kernel: ShadingKernel,
    scene: &Scene,
    rays: Rays,
    hits: &[Hit],
    items: &[(u32, u32)],
) -> SurfaceLanes {
    assert!(!items.is_empty() && items.len() <= N);
    match kernel {
        // SAFETY: the CPU has the entry point's features (`available`, checked when the kernel
        // was chosen: `Scene::set_shading_kernel`).
        #[cfg(target_arch = "x86_64")]
        ShadingKernel::Avx512 => unsafe { x86::refine_avx512(scene, rays, hits, items) },
        #[cfg(target_arch = "x86_64")]
        ShadingKernel::Avx2 => unsafe { x86::refine_avx2(scene, rays, hits, items) },
        _ => refine_lanes::<_, Arrays>(Loops, scene, rays, hits, items),
    }
}

/// The fragment colours (before output clamping) of the lanes of `s`, as `shading::fragment`
/// computes them. `visibility` holds each lane's shadow factors, row-major by lane with one
/// column per light (None: every factor 1).
pub fn shade(
    kernel: ShadingKernel,
    scene: &Scene,
    s: &SurfaceLanes,
    visibility: Option<&[f64]>,
) -> [DVec4; N] {
    match shade_with(kernel, scene, s, visibility, false) {
        Shaded::Colors(c) => c,
        Shaded::Resolved(_) => unreachable!("resolved only when asked"),
    }
}

/// What [`shade_first`] gives.
pub enum Shaded {
    /// The fragment colours, as [`shade`] gives them.
    Colors([DVec4; N]),
    /// Every lane's final result: its ray starts its path at this surface and ends there
    /// (`integrator`'s `composite` over `Path::START`, then `Path::resolve`, with the same
    /// operations), so it is the ray's result.
    Resolved([DVec4; N]),
}

/// [`shade`] for lanes in the first layer: when every lane's ray ends at its surface (the
/// fragment is opaque after compositing, or the depth limit is 1), the resolved results; else
/// the colours. Culled lanes must not be passed (their rays go on untouched).
///
/// Only the AVX-512 lanes resolve: with the lane loops (AVX2) resolving here is slower than
/// the scalar take, with AVX-512 faster (results/performance.md).
pub fn shade_first(
    kernel: ShadingKernel,
    scene: &Scene,
    s: &SurfaceLanes,
    visibility: Option<&[f64]>,
) -> Shaded {
    shade_with(
        kernel,
        scene,
        s,
        visibility,
        kernel == ShadingKernel::Avx512,
    )
}

fn shade_with(
    kernel: ShadingKernel,
    scene: &Scene,
    s: &SurfaceLanes,
    visibility: Option<&[f64]>,
    first: bool,
) -> Shaded {
    match kernel {
        // SAFETY: as in `refine`.
        #[cfg(target_arch = "x86_64")]
        ShadingKernel::Avx512 => unsafe { x86::shade_avx512(scene, s, visibility, first) },
        #[cfg(target_arch = "x86_64")]
        ShadingKernel::Avx2 => unsafe { x86::shade_avx2(scene, s, visibility, first) },
        _ => shade_lanes::<Arrays>(scene, s, visibility, first),
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use crate::base::wide;
    use crate::shade::gather::x86::Avx512;

    #[target_feature(enable = "avx2")]
    pub(super) fn refine_avx2(
        scene: &Scene,
        rays: Rays,
        hits: &[Hit],
        items: &[(u32, u32)],
    ) -> SurfaceLanes {
        refine_lanes::<_, Arrays>(Loops, scene, rays, hits, items)
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub(super) fn refine_avx512(
        scene: &Scene,
        rays: Rays,
        hits: &[Hit],
        items: &[(u32, u32)],
    ) -> SurfaceLanes {
        // SAFETY: this function has AVX-512 F and DQ, and its callers check the CPU does.
        let g = unsafe { Avx512::new() };
        refine_lanes::<_, wide::Avx512>(g, scene, rays, hits, items)
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn shade_avx2(
        scene: &Scene,
        s: &SurfaceLanes,
        vis: Option<&[f64]>,
        first: bool,
    ) -> Shaded {
        shade_lanes::<Arrays>(scene, s, vis, first)
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub(super) fn shade_avx512(
        scene: &Scene,
        s: &SurfaceLanes,
        vis: Option<&[f64]>,
        first: bool,
    ) -> Shaded {
        shade_lanes::<wide::Avx512>(scene, s, vis, first)
    }
}

/// What refinement reads of sixteen lanes: each lane's triangle corners (the f32 positions
/// widened to f64, exactly), vertex normals, ray and f32 barycentrics. Padding lanes repeat
/// the last item.
struct Gathered {
    p: [V3; 3],
    n: [V3; 3],
    /// Lanes whose mesh has vertex normals (the others light with the face normal), and
    /// whether that is every lane.
    has_normals: M,
    all_normals: bool,
    /// The corners when every lane is on one triangle.
    one_face: Option<[DVec3; 3]>,
    o: V3,
    d: V3,
    u: F,
    v: F,
    ray: [u32; N],
    object: [u32; N],
}

/// Gathers the lanes of `items` (see [`refine`]).
#[inline(always)]
fn gather<G: Gather>(
    g: G,
    scene: &Scene,
    rays: Rays,
    hits: &[Hit],
    items: &[(u32, u32)],
) -> Gathered {
    let mesh_of = |obj: u32| match &scene.objects[obj as usize].body {
        Body::Mesh { mesh, first_prim } => (mesh, *first_prim),
        Body::Analytic { .. } => unreachable!("shade_lanes::refine takes mesh hits only"),
    };
    let (ray, j) = g.items(items);
    let (prim, u, v) = g.hits(hits, &j);
    let (o, d) = match rays {
        Rays::Structs(r) => g.rays(r, &ray),
        Rays::Camera(c) => g.camera_rays(&c.wide(), &ray),
    };

    // Usually every lane hits one mesh: an object's triangles are the primitives
    // first_prim..first_prim + count (`scene::load`), so a range test finds that.
    let obj0 = scene.object_of(prim[0]);
    let (mesh, first_prim) = mesh_of(obj0);
    let mut face = [0; N];
    let mut one_mesh = true;
    for k in 0..N {
        face[k] = prim[k].wrapping_sub(first_prim);
        one_mesh &= (face[k] as usize) < mesh.triangle_count();
    }
    if one_mesh {
        debug_assert!(prim.iter().all(|&p| scene.object_of(p) == obj0));
        // The samples of one pixel usually hit one triangle: its corners and normals are
        // then loaded once and broadcast, not gathered 16 times over (24 gathers).
        let one_face = face.iter().all(|&f| f == face[0]);
        let corners = one_face.then(|| {
            let [a, b, c] = mesh.corners(face[0] as usize);
            [a.as_dvec3(), b.as_dvec3(), c.as_dvec3()]
        });
        // No `array::map`: a closure does not inherit the entry point's features.
        let p = if let Some([a, b, c]) = corners {
            [V3::splat(a), V3::splat(b), V3::splat(c)]
        } else {
            // The geometry's own copy of the corners, mesh.corners(face) for each primitive
            // (scene.rs builds it so): nine floats in a row per lane, not three indices and
            // then three vertices from elsewhere in memory.
            g.corners(scene.geometry.triangles(), &prim)
        };
        let (n, all_normals) = if !mesh.has_normals() {
            ([V3::splat(DVec3::ZERO); 3], false)
        } else if one_face {
            let [a, b, c] = mesh.normal_indices[face[0] as usize];
            let s = |i: u32| V3::splat(mesh.normals[i as usize].as_dvec3());
            ([s(a), s(b), s(c)], true)
        } else {
            let [a, b, c] = g.triangles(&mesh.normal_indices, &face);
            let t = &mesh.normals;
            ([g.vec3s(t, &a), g.vec3s(t, &b), g.vec3s(t, &c)], true)
        };
        return Gathered {
            p,
            n,
            has_normals: M::splat(all_normals),
            all_normals,
            one_face: corners,
            o,
            d,
            u,
            v,
            ray,
            object: [obj0; N],
        };
    }

    // Several objects: look each lane's mesh up, once per run of one object.
    let zero = V3::splat(DVec3::ZERO);
    let (mut p0, mut p1, mut p2) = (zero, zero, zero);
    let (mut n0, mut n1, mut n2) = (zero, zero, zero);
    let mut has_normals = M::splat(false);
    let mut object = [0; N];
    let mut last_obj = obj0;
    let (mut mesh, mut first_prim) = (mesh, first_prim);
    for k in 0..N {
        let obj = scene.object_of(prim[k]);
        if obj != last_obj {
            last_obj = obj;
            (mesh, first_prim) = mesh_of(obj);
        }
        let f = (prim[k] - first_prim) as usize;
        let c = mesh.corners(f);
        p0.set(k, c[0].as_dvec3());
        p1.set(k, c[1].as_dvec3());
        p2.set(k, c[2].as_dvec3());
        if mesh.has_normals() {
            let [a, b, c] = mesh.normal_indices[f];
            n0.set(k, mesh.normals[a as usize].as_dvec3());
            n1.set(k, mesh.normals[b as usize].as_dvec3());
            n2.set(k, mesh.normals[c as usize].as_dvec3());
            has_normals.set(k, true);
        }
        object[k] = obj;
    }
    Gathered {
        p: [p0, p1, p2],
        n: [n0, n1, n2],
        has_normals,
        all_normals: has_normals.0.iter().all(|&m| m != 0),
        one_face: None,
        o,
        d,
        u,
        v,
        ray,
        object,
    }
}

/// `surface::triangle_surface` over lanes.
#[inline(always)]
fn refine_lanes<G: Gather, L: Lanes>(
    gat: G,
    scene: &Scene,
    rays: Rays,
    hits: &[Hit],
    items: &[(u32, u32)],
) -> SurfaceLanes {
    let g = gather(gat, scene, rays, hits, items);
    let [p0, p1, p2]: [V3<L>; 3] = [g.p[0].to(), g.p[1].to(), g.p[2].to()];
    let (o, d): (V3<L>, V3<L>) = (g.o.to(), g.d.to());
    let one = F::splat(1.0);
    let zero_f = F::splat(0.0);

    // The plane of the f32 triangle, intersected again in f64. When every lane is on one
    // triangle its plane is worked out once and broadcast: the same operations on the same
    // corners, so the same bits, and a division and a square root fewer per lane.
    let PlaneLanes {
        e1,
        e2,
        nc,
        inv_nc2,
        ok: plane_ok,
        ng,
    } = match g.one_face {
        Some(c) => PlaneLanes::splat(TrianglePlane::of(c)),
        None => PlaneLanes::of([p0, p1, p2]),
    };
    let denom = d.dot(nc);
    let solved = denom.ne(zero_f).and(plane_ok);
    let t_plane = (p0 - o).dot(nc) / denom;
    let q = (o + t_plane * d) - p0;
    let w1 = q.cross(e2).dot(nc) * inv_nc2;
    let w2 = e1.cross(q).dot(nc) * inv_nc2;
    // Parallel in f64 although the f32 test hit it: the f32 weights.
    let w1 = F::select(solved, w1, g.u.to());
    let w2 = F::select(solved, w2, g.v.to());
    let bary = clamp_bary(V3::new((one - w1) - w2, w1, w2));

    let pos = (bary.x * p0 + bary.y * p1) + bary.z * p2;
    let gn: [V3<L>; 3] = [g.n[0].to(), g.n[1].to(), g.n[2].to()];
    let [n0, n1, n2] = if g.all_normals {
        gn
    } else {
        let [n0, n1, n2] = gn;
        let m = g.has_normals.to();
        [
            V3::select(m, n0, ng),
            V3::select(m, n1, ng),
            V3::select(m, n2, ng),
        ]
    };
    let (ns, ns_ok) = ((bary.x * n0 + bary.y * n1) + bary.z * n2).try_normalize();
    let ns = V3::select(ns_ok, ns, ng);
    SurfaceLanes {
        len: items.len(),
        ray: g.ray,
        object: g.object,
        p: pos.to(),
        ng: ng.to(),
        ns: ns.to(),
        front: d.dot(ng).lt(zero_f).bits(),
    }
}

/// `surface::TrianglePlane` over lanes, the unit normal already `unwrap_or(Z)`.
struct PlaneLanes<L: Lanes> {
    e1: V3<L>,
    e2: V3<L>,
    nc: V3<L>,
    inv_nc2: F<L>,
    /// Lanes whose triangle is not degenerate.
    ok: M<L>,
    ng: V3<L>,
}

impl<L: Lanes> PlaneLanes<L> {
    #[inline(always)]
    fn of([p0, p1, p2]: [V3<L>; 3]) -> PlaneLanes<L> {
        let e1 = p1 - p0;
        let e2 = p2 - p0;
        let nc = e1.cross(e2);
        let inv_nc2 = F::splat(1.0) / nc.dot(nc);
        let ok = inv_nc2.usable_reciprocal();
        PlaneLanes {
            e1,
            e2,
            nc,
            inv_nc2,
            ok,
            ng: V3::select(ok, inv_nc2.sqrt() * nc, V3::splat(DVec3::Z)),
        }
    }

    #[inline(always)]
    fn splat(t: TrianglePlane) -> PlaneLanes<L> {
        PlaneLanes {
            e1: V3::splat(t.e1),
            e2: V3::splat(t.e2),
            nc: V3::splat(t.nc),
            inv_nc2: F::splat(t.inv_nc2),
            ok: M::splat(t.ng.is_some()),
            ng: V3::splat(t.ng.unwrap_or(DVec3::Z)),
        }
    }
}

/// `surface::clamp_bary` over lanes: the rare lanes outside the triangle are clamped and
/// renormalised (computed only when some lane needs it).
#[inline(always)]
fn clamp_bary<L: Lanes>(b: V3<L>) -> V3<L> {
    let min = b.x.lt_or(b.y).lt_or(b.z);
    let inside = min.ge(F::splat(0.0));
    if !inside.inv().any() {
        return b;
    }
    let c = V3::new(
        b.x.gt_or(F::splat(0.0)),
        b.y.gt_or(F::splat(0.0)),
        b.z.gt_or(F::splat(0.0)),
    );
    let s = (c.x + c.y) + c.z;
    let renorm = V3::new(c.x / s, c.y / s, c.z / s);
    let ok = s.gt(F::splat(0.0));
    let clamped = V3::select(ok, renorm, V3::splat(DVec3::X));
    V3::select(inside, b, clamped)
}

/// Lanes of the x^s of `power::pow`: the same products by repeated squaring when every lane
/// has the same integer exponent, else lane by lane.
#[inline(always)]
fn pow<L: Lanes>(x: F<L>, s: &[f64; N]) -> F<L> {
    let s0 = s[0];
    match power::squaring_exponent(s0) {
        Some(n) if s.iter().all(|e| e.to_bits() == s0.to_bits()) => {
            power::powi(x, F::splat(1.0), n)
        }
        _ => {
            let mut r = x.to_array();
            for (r, &e) in r.iter_mut().zip(s) {
                *r = power::pow(*r, e);
            }
            F::from_array(r)
        }
    }
}

/// `Attenuation::factor` over lanes.
#[inline(always)]
fn attenuation<L: Lanes>(a: &Attenuation, d: F<L>) -> F<L> {
    if *a == Attenuation::NONE {
        return F::splat(1.0);
    }
    let (ka, kb, kc) = (F::splat(a.a), F::splat(a.b), F::splat(a.c));
    F::splat(1.0) / ((ka + kb * d) + (kc * d) * d)
}

/// `lighting::light_geometry` over lanes: direction to the light, att * spot, and the lanes
/// where the direction exists (the light is not at the point).
#[inline(always)]
fn light_geometry<L: Lanes>(light: &Light, p: V3<L>) -> (V3<L>, F<L>, M<L>) {
    match light {
        Light::Directional { to_light, .. } => {
            (V3::splat(*to_light), F::splat(1.0), M::splat(true))
        }
        Light::Point {
            position,
            attenuation: a,
            ..
        } => {
            let (l, d, ok) = toward(*position, p);
            (l, attenuation(a, d), ok)
        }
        Light::Spot {
            position,
            attenuation: a,
            cone,
            ..
        } => {
            let (l, d, ok) = toward(*position, p);
            let cos_phi = (-l).dot(V3::splat(cone.direction));
            let inside = cos_phi.lt(F::splat(cone.cos_cutoff)).inv();
            let falloff = pow(cos_phi.max0(), &[cone.exponent; N]);
            let spot = F::select(inside, falloff, F::splat(0.0));
            (l, attenuation(a, d) * spot, ok)
        }
    }
}

/// `lighting::toward`: the unit vector from `p` to `position`, the distance, and the lanes
/// where it exists.
#[inline(always)]
pub(crate) fn toward<L: Lanes>(position: DVec3, p: V3<L>) -> (V3<L>, F<L>, M<L>) {
    let to = V3::splat(position) - p;
    let d = to.length();
    ((F::splat(1.0) / d) * to, d, d.gt(F::splat(0.0)))
}

/// The material of each lane: the one lighting the side of the object it shows.
#[derive(Clone, Copy)]
struct MaterialLanes<L: Lanes> {
    em: V3<L>,
    ka: V3<L>,
    kd: V3<L>,
    ks: V3<L>,
    shininess: [f64; N],
    alpha: [f64; N],
    faceted: M<L>,
}

/// `shading::fragment` for Phong and faceted shading (with `lighting::shade` inlined) over
/// lanes.
#[inline(always)]
fn shade_lanes<L: Lanes>(
    scene: &Scene,
    s: &SurfaceLanes,
    visibility: Option<&[f64]>,
    first: bool,
) -> Shaded {
    let material = |k: usize| {
        let obj = &scene.objects[s.object[k] as usize];
        let m = &scene.materials[scene.material_for(obj, s.front >> k & 1 != 0)];
        (m, obj.shading == ShadingMode::Faceted)
    };
    // Usually every lane shows one side of one object: one material, broadcast. The lighting
    // is written out twice, so the usual case reads it as constants (and `pow` sees one
    // exponent) and the other gathers it lane by lane.
    let front = s.front;
    let uniform = s.object.iter().all(|&o| o == s.object[0]) && (front == 0 || front == 0xffff);
    if uniform {
        let (m, f) = material(0);
        let mat = MaterialLanes {
            em: V3::splat(m.emission.truncate()),
            ka: V3::splat(m.ambient.truncate()),
            kd: V3::splat(m.diffuse.truncate()),
            ks: V3::splat(m.specular.truncate()),
            shininess: [m.shininess; N],
            alpha: [m.alpha(); N],
            faceted: M::splat(f),
        };
        light_lanes::<L>(scene, s, &mat, visibility, first)
    } else {
        let zero = V3::<Arrays>::splat(DVec3::ZERO);
        let (mut em, mut ka, mut kd, mut ks) = (zero, zero, zero, zero);
        let (mut shininess, mut alpha, mut faceted) = ([0.0; N], [0.0; N], 0);
        for k in 0..N {
            let (m, f) = material(k);
            em.set(k, m.emission.truncate());
            ka.set(k, m.ambient.truncate());
            kd.set(k, m.diffuse.truncate());
            ks.set(k, m.specular.truncate());
            shininess[k] = m.shininess;
            alpha[k] = m.alpha();
            faceted |= (f as u32) << k;
        }
        let mat = MaterialLanes {
            em: em.to(),
            ka: ka.to(),
            kd: kd.to(),
            ks: ks.to(),
            shininess,
            alpha,
            faceted: M::from_bits(faceted),
        };
        light_lanes::<L>(scene, s, &mat, visibility, first)
    }
}

/// The lighting model of [`shade_lanes`] with each lane's material.
#[inline(always)]
fn light_lanes<L: Lanes>(
    scene: &Scene,
    s: &SurfaceLanes,
    mat: &MaterialLanes<L>,
    visibility: Option<&[f64]>,
    first: bool,
) -> Shaded {
    let settings = &scene.settings;
    let zero = V3::<L>::splat(DVec3::ZERO);
    let (p, ng, ns, front): (V3<L>, V3<L>, V3<L>, M<L>) =
        (s.p.to(), s.ng.to(), s.ns.to(), M::from_bits(s.front));
    let MaterialLanes {
        em,
        ka,
        kd,
        ks,
        shininess,
        alpha,
        faceted,
    } = *mat;
    let zero_f = F::splat(0.0);
    let n = V3::select(faceted, ng, ns);
    let (v, v_ok) = (V3::splat(scene.camera.eye) - p).try_normalize();
    let v = V3::select(v_ok, v, n);
    let flip = front
        .inv()
        .and(M::splat(settings.back_faces == BackFaces::TwoSided));
    let n = V3::select(flip, -n, n);

    let mut c = em + V3::splat(settings.global_ambient.truncate()) * ka;
    let n_lights = scene.lights.len();
    for (li, light) in scene.lights.iter().enumerate() {
        let (l, scale, ok) = light_geometry(light, p);
        let colors = light.colors();
        let (la, ld, ls) = (
            V3::splat(colors.ambient.truncate()),
            V3::splat(colors.diffuse.truncate()),
            V3::splat(colors.specular.truncate()),
        );
        let n_dot_l = n.dot(l);
        c = c + V3::select(ok, (scale * ka) * la, zero);
        let lit = ok.and(n_dot_l.gt(zero_f));
        if !lit.any() {
            continue;
        }
        let diffuse = ((scale * n_dot_l) * kd) * ld;
        let cos = match settings.specular {
            SpecularModel::Blinn => {
                let (h, h_ok) = (l + v).try_normalize();
                F::select(h_ok, n.dot(h), zero_f)
            }
            SpecularModel::Phong => ((F::splat(2.0) * n_dot_l) * n - l).dot(v),
        };
        let specular = ((scale * pow(cos.max0(), &shininess)) * ks) * ls;
        let adds = lit.and(diffuse.ne(zero).or(specular.ne(zero)));
        let add = match visibility {
            None => diffuse + specular,
            Some(vis) => {
                let mut f = [1.0; N];
                for (k, f) in f.iter_mut().enumerate().take(s.len) {
                    *f = vis[k * n_lights + li];
                }
                F::from_array(f) * (diffuse + specular)
            }
        };
        c = V3::select(adds, c + add, c);
    }
    if first {
        let mut rgba = [c.x, c.y, c.z, F::from_array(alpha)];
        if settings.clamp == ClampMode::Lit {
            rgba = clamp01(rgba);
        }
        if let Some(r) = resolve_first(settings, rgba, s.valid()) {
            return Shaded::Resolved(r);
        }
    }
    let c = c.to::<Arrays>();
    let mut out = [DVec4::ZERO; N];
    for (k, o) in out.iter_mut().enumerate() {
        let rgba = c.lane(k).extend(alpha[k]);
        *o = if settings.clamp == ClampMode::Lit {
            crate::shade::shading::clamp01(rgba)
        } else {
            rgba
        };
    }
    Shaded::Colors(out)
}

/// `shading::clamp01` (glam's `clamp(ZERO, ONE)`: `max` then `min`, each an `if`). Written
/// out, not `array::map`: a closure or function passed to it is not inlined into the entry
/// point, and the intrinsics in it would run out of line.
#[inline(always)]
fn clamp01<L: Lanes>([r, g, b, a]: [F<L>; 4]) -> [F<L>; 4] {
    let c = |x: F<L>| x.gt_or(F::splat(0.0)).lt_or(F::splat(1.0));
    [c(r), c(g), c(b), c(a)]
}

/// Sixteen colours as rows.
#[inline(always)]
fn rows<L: Lanes>([r, g, b, a]: [F<L>; 4]) -> [DVec4; N] {
    let [r, g, b, a] = [r.to_array(), g.to_array(), b.to_array(), a.to_array()];
    let mut out = [DVec4::ZERO; N];
    for (k, o) in out.iter_mut().enumerate() {
        *o = DVec4::new(r[k], g[k], b[k], a[k]);
    }
    out
}

/// The results of the `valid` lanes' rays if each ends at its fragment `rgba`: the
/// integrator's `composite` of it over `Path::START` (colour 0, transmittance 1, depth 0) and
/// `Path::resolve`, written out with the same operations in the same order. None when some
/// ray goes on (transmittance left and depth to spare).
#[inline(always)]
fn resolve_first<L: Lanes>(
    settings: &crate::scene::resolved::Settings,
    mut rgba: [F<L>; 4],
    valid: u32,
) -> Option<[DVec4; N]> {
    let (zero, one) = (F::<L>::splat(0.0), F::<L>::splat(1.0));
    if settings.clamp == ClampMode::Output {
        rgba = clamp01(rgba);
    }
    let [r, g, b, a] = rgba;
    // f64::clamp(alpha, 0.0, 1.0): NaN passes through.
    let alpha = F::select(a.lt(zero), zero, a);
    let alpha = F::select(alpha.gt(one), one, alpha);
    // path.color += path.transmittance * alpha * c.rgb; path.transmittance *= 1 - alpha.
    let w = one * alpha;
    let (r, g, b) = (zero + w * r, zero + w * g, zero + w * b);
    let t = one * (one - alpha);
    if 1 < settings.max_depth && t.gt(zero).bits() & valid != 0 {
        return None;
    }
    // Path::resolve: (color + t * bg.w * bg.rgb).extend(1 - t + t * bg.w).
    let bg = settings.background;
    let tw = t * F::splat(bg.w);
    Some(rows([
        r + tw * F::splat(bg.x),
        g + tw * F::splat(bg.y),
        b + tw * F::splat(bg.z),
        (one - t) + tw,
    ]))
}
