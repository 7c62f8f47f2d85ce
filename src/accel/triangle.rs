//! Watertight ray/triangle intersection: Woop, Benthin & Wald, "Watertight Ray/Triangle
//! Intersection", JCGT 2(1), 2013.
//!
//! The test is f32 and two-sided (both windings hit; culling is the caller's business). The ray
//! is translated to the origin, its largest direction axis becomes z (`kz`), and a shear maps the
//! direction to +z. Each edge then has a 2-D edge function of the sheared vertices, and a
//! shared edge gives bit-identical values, up to sign, to both triangles that share it, so a ray
//! cannot slip between them (hard-cases A2). An edge function that is exactly 0 is
//! recomputed in f64, where the product of two f32 values is exact, so its sign is right.
//!
//! Hits are accepted when all three edge functions are >= 0 or all are <= 0 (NaN fails both);
//! `det == 0` (a triangle seen edge-on, or a degenerate one) is a miss. `t`, `u` and `v` are true
//! quotients (no reciprocal approximations), so the result is a pure IEEE function of its inputs
//! and a SIMD copy of the same operation sequence gives the same bits.

use glam::{DVec3, Vec3};

use crate::accel::ray::Ray;

/// The per-ray constants of the watertight test, computed once per ray and shared by every
/// triangle it is tested against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriRay {
    /// The f32 ray origin.
    pub org: Vec3,
    /// The f32 ray direction (not normalised; `t` is in units of its length).
    pub dir: Vec3,
    /// Axis permutation: `kz` = argmax |dir|, `kx`, `ky` the next two axes, swapped when
    /// `dir[kz] < 0` so the winding (and the sign of `det`) is preserved.
    pub kx: usize,
    /// See `kx`.
    pub ky: usize,
    /// See `kx`.
    pub kz: usize,
    /// Shear `Sx = dir[kx] / dir[kz]`.
    pub sx: f32,
    /// Shear `Sy = dir[ky] / dir[kz]`.
    pub sy: f32,
    /// Scale `Sz = 1 / dir[kz]`.
    pub sz: f32,
}

/// A triangle hit: `t` in units of `|dir|`, `u` and `v` the barycentric weights of vertices 1
/// and 2 (`p = (1-u-v) p0 + u p1 + v p2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriHit {
    /// Distance along the ray in units of `|dir|`, `>= 0`.
    pub t: f32,
    /// Weight of vertex 1.
    pub u: f32,
    /// Weight of vertex 2.
    pub v: f32,
}

impl TriRay {
    /// The constants for an f32 ray. The direction must be finite and not zero
    /// ([`TriRay::from_ray`] checks this).
    pub fn new(org: Vec3, dir: Vec3) -> TriRay {
        let a = dir.abs();
        // Ties go to the later axis; any fixed rule works, this one is shared by every path.
        let kz = if a.x > a.y {
            if a.x > a.z { 0 } else { 2 }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        let d = dir.to_array();
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        TriRay {
            org,
            dir,
            kx,
            ky,
            kz,
            sx: d[kx] / d[kz],
            sy: d[ky] / d[kz],
            sz: 1.0 / d[kz],
        }
    }

    /// Converts an f64 [`Ray`] to f32 once per query. `None` when the converted origin or
    /// direction is not finite, or the direction is zero: such a ray hits nothing.
    pub fn from_ray(ray: &Ray) -> Option<TriRay> {
        let org = ray.origin.as_vec3();
        let dir = ray.dir.as_vec3();
        if !org.is_finite() || !dir.is_finite() || dir == Vec3::ZERO {
            return None;
        }
        Some(TriRay::new(org, dir))
    }
}

/// The watertight test of one triangle. `None` on a miss, for `t < 0`, and for a non-finite
/// `t`; a hit at `t = 0` is reported as `+0`.
#[inline]
pub fn intersect(ray: &TriRay, tri: &[Vec3; 3]) -> Option<TriHit> {
    let a = (tri[0] - ray.org).to_array();
    let b = (tri[1] - ray.org).to_array();
    let c = (tri[2] - ray.org).to_array();
    let (kx, ky, kz) = (ray.kx, ray.ky, ray.kz);

    // Shear and scale the vertices into the ray's frame (the ray becomes the +z axis).
    let ax = a[kx] - ray.sx * a[kz];
    let ay = a[ky] - ray.sy * a[kz];
    let bx = b[kx] - ray.sx * b[kz];
    let by = b[ky] - ray.sy * b[kz];
    let cx = c[kx] - ray.sx * c[kz];
    let cy = c[ky] - ray.sy * c[kz];

    // Edge functions: 2-D cross products of the edges opposite p0, p1, p2 with the origin.
    let mut e0 = cx * by - cy * bx;
    let mut e1 = ax * cy - ay * cx;
    let mut e2 = bx * ay - by * ax;
    if e0 == 0.0 || e1 == 0.0 || e2 == 0.0 {
        // On (or within rounding of) an edge: decide the sign exactly (Woop et al. sec. 3).
        let edge = |px: f32, py: f32, qx: f32, qy: f32| -> f32 {
            (f64::from(px) * f64::from(qy) - f64::from(py) * f64::from(qx)) as f32
        };
        e0 = edge(cx, cy, bx, by);
        e1 = edge(ax, ay, cx, cy);
        e2 = edge(bx, by, ax, ay);
    }

    let inside = (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
    if !inside {
        return None;
    }
    let det = e0 + e1 + e2;
    if det == 0.0 {
        return None;
    }

    // Scaled hit distance: the edge-function-weighted sheared z of the vertices.
    let az = ray.sz * a[kz];
    let bz = ray.sz * b[kz];
    let cz = ray.sz * c[kz];
    let t_scaled = e0 * az + e1 * bz + e2 * cz;
    let t = t_scaled / det;
    // Rejects t < 0 (opposite signs), NaN and overflow; abs() turns a -0 into +0.
    if !(0.0..=f32::MAX).contains(&t) {
        return None;
    }
    Some(TriHit {
        t: t.abs(),
        u: e1 / det,
        v: e2 / det,
    })
}

/// True when a triangle has zero area as far as f64 can tell: the cross product of its edges,
/// computed in f64 from the f32 corners, is exactly zero (repeated or collinear corners). The
/// accelerator keeps such triangles (ids stay valid) but never reports a hit on them, so no
/// shading code has to build a frame from a zero normal.
pub fn is_degenerate(tri: &[Vec3; 3]) -> bool {
    let p0 = tri[0].as_dvec3();
    let n = (tri[1].as_dvec3() - p0).cross(tri[2].as_dvec3() - p0);
    n == DVec3::ZERO
}

/// The same test carried out entirely in f64, for tests: `Some((t, u, v))` on a hit. With no
/// f32 rounding it is close to exact, so it measures how far the f32 test strays.
pub fn intersect_f64(org: DVec3, dir: DVec3, tri: &[DVec3; 3]) -> Option<(f64, f64, f64)> {
    let d = dir.to_array();
    let abs = dir.abs();
    let kz = if abs.x > abs.y {
        if abs.x > abs.z { 0 } else { 2 }
    } else if abs.y > abs.z {
        1
    } else {
        2
    };
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    let (sx, sy, sz) = (d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
    let rel = |p: DVec3| {
        let q = (p - org).to_array();
        (q[kx] - sx * q[kz], q[ky] - sy * q[kz], sz * q[kz])
    };
    let (ax, ay, az) = rel(tri[0]);
    let (bx, by, bz) = rel(tri[1]);
    let (cx, cy, cz) = rel(tri[2]);
    let e0 = cx * by - cy * bx;
    let e1 = ax * cy - ay * cx;
    let e2 = bx * ay - by * ax;
    let inside = (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
    let det = e0 + e1 + e2;
    if !inside || det == 0.0 {
        return None;
    }
    let t = (e0 * az + e1 * bz + e2 * cz) / det;
    if !(t >= 0.0 && t.is_finite()) {
        return None;
    }
    Some((t, e1 / det, e2 / det))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 test rounds each sheared coordinate and edge product (~10 roundings of 6e-8 on
    /// unit-sized values); the comparison below only uses well-shaped triangles seen at a
    /// steep angle, which amplify that by at most ~10.
    const F32_VS_F64_TOL: f64 = 1e-5;

    fn ray(o: Vec3, d: Vec3) -> TriRay {
        TriRay::new(o, d)
    }

    const TRI: [Vec3; 3] = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];

    #[test]
    fn hits_both_windings_with_the_same_t_and_weights() {
        let r = ray(Vec3::new(0.25, 0.5, 2.0), Vec3::new(0.0, 0.0, -1.0));
        let front = intersect(&r, &TRI).unwrap();
        let back = intersect(&r, &[TRI[0], TRI[2], TRI[1]]).unwrap();
        assert_eq!(front.t, 2.0);
        assert_eq!((front.u, front.v), (0.25, 0.5));
        assert_eq!(back.t, 2.0);
        assert_eq!(
            (back.u, back.v),
            (0.5, 0.25),
            "u, v follow the vertex order"
        );
    }

    #[test]
    fn t_is_in_units_of_the_direction_length() {
        let r = ray(Vec3::new(0.25, 0.25, 4.0), Vec3::new(0.0, 0.0, -2.0));
        assert_eq!(intersect(&r, &TRI).unwrap().t, 2.0);
    }

    #[test]
    fn hits_at_the_corners_give_unit_weights() {
        for (k, want) in [(1, (1.0, 0.0)), (2, (0.0, 1.0)), (0, (0.0, 0.0))] {
            let p = TRI[k];
            let r = ray(p + Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.0, -1.0));
            let h = intersect(&r, &TRI).unwrap();
            assert_eq!((h.u, h.v), want, "corner {k}");
        }
    }

    #[test]
    fn misses_behind_the_origin_and_outside() {
        let r = ray(Vec3::new(0.25, 0.25, -1.0), Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(intersect(&r, &TRI), None);
        let r = ray(Vec3::new(0.75, 0.75, 1.0), Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(intersect(&r, &TRI), None);
    }

    #[test]
    fn edge_on_and_degenerate_triangles_miss_without_nan() {
        // The ray lies in the triangle's plane: det == 0.
        let r = ray(Vec3::new(-1.0, 0.25, 0.0), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(intersect(&r, &TRI), None);
        // A repeated corner: the edge functions cancel exactly.
        let r = ray(Vec3::new(0.5, 0.0, 1.0), Vec3::new(0.0, 0.0, -1.0));
        for tri in [[TRI[0], TRI[1], TRI[1]], [TRI[0], TRI[0], TRI[0]]] {
            assert_eq!(intersect(&r, &tri), None);
            assert!(is_degenerate(&tri));
        }
        assert!(is_degenerate(&[TRI[0], TRI[1], Vec3::new(2.0, 0.0, 0.0)]));
        assert!(!is_degenerate(&TRI));
    }

    #[test]
    fn nan_inputs_miss() {
        let nan = Vec3::new(f32::NAN, 0.0, 0.0);
        let r = ray(Vec3::new(0.25, 0.25, 1.0), Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(intersect(&r, &[nan, TRI[1], TRI[2]]), None);
        let r = ray(nan, Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(intersect(&r, &TRI), None);
        let bad = Ray::new(DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO);
        assert_eq!(TriRay::from_ray(&bad), None);
    }

    #[test]
    fn f32_test_agrees_with_the_f64_oracle_away_from_edges() {
        let mut stream = crate::sample::sampler::uniform_stream(0x9e37_79b9_7f4a_7c15);
        let mut next = move || stream() * 2.0 - 1.0;
        let mut compared = 0;
        for _ in 0..20_000 {
            let tri = [(); 3].map(|_| Vec3::new(next() as f32, next() as f32, next() as f32));
            let o = Vec3::new(next() as f32, next() as f32, next() as f32) * 3.0;
            // Aim at barycentric weights in [-0.25, 1.25]: about half the rays hit.
            let (wu, wv) = (next() * 0.75 + 0.5, next() * 0.75 + 0.5);
            let target = tri[0] + (tri[1] - tri[0]) * wu as f32 + (tri[2] - tri[0]) * wv as f32;
            let d = target - o;
            let f64_tri = tri.map(|p| p.as_dvec3());
            let exact = intersect_f64(o.as_dvec3(), d.as_dvec3(), &f64_tri);
            let got = intersect(&ray(o, d), &tri);
            let well_conditioned = {
                let [p0, p1, p2] = f64_tri;
                let n = (p1 - p0).cross(p2 - p0);
                let edges = (p1 - p0).length_squared()
                    + (p2 - p1).length_squared()
                    + (p0 - p2).length_squared();
                // 1 for an equilateral triangle; cosine of the ray to the normal.
                let shape = 2.0 * 3f64.sqrt() * n.length() / edges;
                let cos = n.normalize().dot(d.as_dvec3().normalize()).abs();
                shape > 0.3 && cos > 0.3
            };
            match (exact, got) {
                _ if !well_conditioned => {}
                (Some((t, u, v)), Some(h)) => {
                    compared += 1;
                    assert!((h.t as f64 - t).abs() <= F32_VS_F64_TOL * t.max(1.0));
                    assert!((h.u as f64 - u).abs() <= F32_VS_F64_TOL);
                    assert!((h.v as f64 - v).abs() <= F32_VS_F64_TOL);
                }
                (None, None) => {}
                // Within rounding of an edge the two may disagree, nowhere else.
                (Some((_, u, v)), None) => assert!(near_edge(u, v), "f32 missed {u} {v}"),
                (None, Some(h)) => assert!(near_edge(h.u as f64, h.v as f64), "f32 hit {h:?}"),
            }
        }
        assert!(compared > 2000, "only {compared} hits compared");
    }

    /// Within rounding of an edge: barycentric weight below a few f32 ulps.
    fn near_edge(u: f64, v: f64) -> bool {
        const RIM: f64 = 1e-5;
        u < RIM || v < RIM || 1.0 - u - v < RIM
    }
}
