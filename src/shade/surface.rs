//! The surface record of a hit: everything shading needs, built only for the hits that are
//! shaded (the accelerator returns a cheap (t, primitive, barycentrics) record, as Mitsuba's
//! does).
//!
//! Triangle hits are refined in f64: the ray is intersected again with the plane of the f32
//! triangle and the barycentric weights are recomputed from that point, so the hit point and
//! the interpolated normals carry f64 rounding instead of the f32 test's. The geometric normal
//! `ng` is the front side's (from the counter-clockwise winding, or outward for analytic
//! shapes); `ns` is the interpolated shading normal, kept apart from it as pbrt does.

use crate::accel::ray::{Hit, Ray};
use crate::scene::resolved::{Body, Scene};
use glam::{DVec2, DVec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    pub prim: u32,
    pub object: u32,
    /// Index of the triangle within its object's mesh (0 for analytic shapes).
    pub face: u32,
    pub t: f64,
    pub p: DVec3,
    pub ng: DVec3,
    pub ns: DVec3,
    pub uv: DVec2,
    /// Barycentric weights (w0, w1, w2) of the triangle's corners; (1, 0, 0) for analytic shapes.
    pub bary: DVec3,
    /// The ray arrives at the front side (dir . ng < 0).
    pub front: bool,
    pub corners: Option<Corners>,
}

/// A triangle's corners in world space: positions and vertex normals (the face normal for a
/// mesh without normals). Gouraud and flat shading read them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corners {
    pub p: [DVec3; 3],
    pub n: [DVec3; 3],
}

/// Builds the surface record of `hit` (which must be a hit) along `ray`.
pub fn surface(scene: &Scene, ray: &Ray, hit: &Hit) -> Surface {
    let object = scene.object_of(hit.prim);
    match &scene.objects[object as usize].body {
        Body::Mesh { mesh, first_prim } => {
            let face = hit.prim - first_prim;
            triangle_surface(mesh, face, object, ray, hit)
        }
        Body::Analytic { .. } => {
            let a = scene.geometry.analytic(hit.prim).surface(ray, hit.t);
            let (p, ng, uv) = (a.p, a.n, a.uv);
            Surface {
                prim: hit.prim,
                object,
                face: 0,
                t: hit.t,
                p,
                ng,
                ns: ng,
                uv,
                bary: DVec3::X,
                front: ray.dir.dot(ng) < 0.0,
                corners: None,
            }
        }
    }
}

fn triangle_surface(
    mesh: &crate::scene::mesh::Mesh,
    face: u32,
    object: u32,
    ray: &Ray,
    hit: &Hit,
) -> Surface {
    let f = face as usize;
    let p = mesh.corners(f).map(|c| c.as_dvec3());
    let TrianglePlane {
        e1,
        e2,
        nc,
        inv_nc2,
        ng,
    } = TrianglePlane::of(p);
    let denom = ray.dir.dot(nc);
    let (t, bary) = if denom != 0.0 && ng.is_some() {
        let t = (p[0] - ray.origin).dot(nc) / denom;
        let q = ray.at(t) - p[0];
        let w1 = q.cross(e2).dot(nc) * inv_nc2;
        let w2 = e1.cross(q).dot(nc) * inv_nc2;
        (t, clamp_bary(DVec3::new(1.0 - w1 - w2, w1, w2)))
    } else {
        // Parallel in f64 although the f32 test hit it: keep the f32 result.
        let (u, v) = (hit.u as f64, hit.v as f64);
        (hit.t, clamp_bary(DVec3::new(1.0 - u - v, u, v)))
    };
    let pos = bary.x * p[0] + bary.y * p[1] + bary.z * p[2];
    let ng = ng.unwrap_or(DVec3::Z);
    let n = if mesh.has_normals() {
        let [a, b, c] = mesh.normal_indices[f];
        [a, b, c].map(|i| mesh.normals[i as usize].as_dvec3())
    } else {
        [ng; 3]
    };
    let ns = (bary.x * n[0] + bary.y * n[1] + bary.z * n[2])
        .try_normalize()
        .unwrap_or(ng);
    let uv = if mesh.has_uvs() {
        let [a, b, c] = mesh.uv_indices[f];
        let t = [a, b, c].map(|i| mesh.uvs[i as usize].as_dvec2());
        bary.x * t[0] + bary.y * t[1] + bary.z * t[2]
    } else {
        // pbrt's default parametrisation: corners at (0,0), (1,0), (0,1).
        DVec2::new(bary.y, bary.z)
    };
    Surface {
        prim: hit.prim,
        object,
        face,
        t,
        p: pos,
        ng,
        ns,
        uv,
        bary,
        front: ray.dir.dot(ng) < 0.0,
        corners: Some(Corners { p, n }),
    }
}

/// What refinement derives from a triangle's corners alone: the edges from corner 0, the
/// unnormalised normal nc = e1 x e2, 1 / |nc|^2 and the unit normal.
///
/// One division serves three uses: 1 / |nc|^2 scales both barycentric weights, and its square
/// root is 1 / |nc|. An f64 division holds the divider for several cycles per lane (the
/// shading lanes run 16 at a time, `shade_lanes.rs`), so three divisions become one and a
/// multiply-by-reciprocal each; the results differ from the correctly rounded quotients by
/// at most 2 ulps.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TrianglePlane {
    pub e1: DVec3,
    pub e2: DVec3,
    pub nc: DVec3,
    pub inv_nc2: f64,
    /// None for a degenerate triangle (|nc|^2 zero, or its inverse not finite).
    pub ng: Option<DVec3>,
}

impl TrianglePlane {
    #[inline(always)]
    pub(crate) fn of(p: [DVec3; 3]) -> TrianglePlane {
        let e1 = p[1] - p[0];
        let e2 = p[2] - p[0];
        let nc = e1.cross(e2);
        let inv_nc2 = 1.0 / nc.length_squared();
        TrianglePlane {
            e1,
            e2,
            nc,
            inv_nc2,
            ng: usable_reciprocal(inv_nc2).then(|| nc * inv_nc2.sqrt()),
        }
    }
}

/// A reciprocal that can scale a vector: finite and positive (false for NaN), glam's test in
/// `try_normalize`.
#[inline(always)]
pub(crate) fn usable_reciprocal(r: f64) -> bool {
    r > 0.0 && r <= f64::MAX
}

/// Barycentric weights of a point the f32 test accepted may fall a rounding error outside the
/// triangle in f64: clamp to the triangle and renormalise.
fn clamp_bary(b: DVec3) -> DVec3 {
    if b.min_element() >= 0.0 {
        return b;
    }
    let c = b.max(DVec3::ZERO);
    let s = c.element_sum();
    if s > 0.0 { c / s } else { DVec3::X }
}
