//! Exact shapes intersected in f64: a unit sphere, an unbounded plane and a unit disk, each
//! placed by an affine `to_world` transform.
//!
//! The world ray is taken to object space by the inverse transform. Because the map is affine
//! and `t` is measured in units of the direction's length, the object-space `t` *is* the world
//! `t`: no rescaling, and non-uniform scale is handled exactly.
//!
//! Object space:
//! * `Sphere`: radius 1 at the origin; hit from outside and from inside.
//! * `Plane`: `y = 0`, normal `+y`, unbounded; both faces are hit.
//! * `Disk`: `x^2 + z^2 <= 1` in `y = 0` (the rim is inside), normal `+y`; both faces are hit.
//!
//! The reported normal is the outward (`+y` for plane and disk) geometric normal; turning it
//! toward the viewer is shading's job.

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};

use crate::accel::ray::{HitKey, Ray};
use crate::base::transform::Transform;

/// The closed set of analytic shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnalyticKind {
    /// Radius 1 at the origin.
    Sphere,
    /// `y = 0`, normal `+y`, unbounded.
    Plane,
    /// Radius 1 in `y = 0`, normal `+y`.
    Disk,
}

/// One analytic shape in the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalyticShape {
    /// Which shape, in object space.
    pub kind: AnalyticKind,
    /// world_from_object
    pub to_world: Transform,
}

/// Where a ray meets an analytic shape, in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalyticSurface {
    /// The hit point (on the sphere: reprojected onto the surface in object space).
    pub p: DVec3,
    /// Unit geometric normal, outward / `+y`, through the inverse transpose.
    pub n: DVec3,
    /// Sphere: `u = phi / 2pi` with `phi = atan2(-z, x)` in `[0, 2pi)`, `v = 1 - acos(y) / pi`
    /// (0 at the south pole). Plane: `(x, -z)`. Disk: `((x + 1) / 2, (1 - z) / 2)`. All in
    /// object space.
    pub uv: DVec2,
}

/// The real roots of `a t^2 + 2 b t + c = 0` in increasing order, `None` when there are none.
/// `b` is half the linear coefficient. The larger-magnitude root comes from
/// `q = -(b + sign(b) sqrt(disc))`, the other from `c / q`, so neither suffers cancellation
/// (Numerical Recipes 5.6; pbrt-v4 `Sphere::BasicIntersect`). `disc` is passed in so the
/// caller can compute it in a better-conditioned form.
fn solve_quadratic(a: f64, b: f64, c: f64, disc: f64) -> Option<(f64, f64)> {
    if !(disc >= 0.0 && a != 0.0) {
        return None;
    }
    let root = disc.sqrt();
    let q = -(b + root.copysign(b));
    if q == 0.0 {
        // b = 0 and disc = 0: a double root at 0.
        return Some((0.0, 0.0));
    }
    let (t0, t1) = (q / a, c / q);
    if !(t0.is_finite() && t1.is_finite()) {
        return None;
    }
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

impl AnalyticShape {
    /// A shape of `kind` placed by `to_world`.
    pub fn new(kind: AnalyticKind, to_world: Transform) -> AnalyticShape {
        AnalyticShape { kind, to_world }
    }

    /// The smallest `t` of this shape (whose primitive id is `prim`) with `t >= 0`,
    /// `t <= ray.t_max` and `after.precedes(t, prim)`; `None` when there is none.
    pub fn intersect(&self, ray: &Ray, prim: u32, after: HitKey) -> Option<f64> {
        let o = self.to_world.inv_point(ray.origin);
        let d = self.to_world.inv_vector(ray.dir);
        let accept = |t: f64| t >= 0.0 && t <= ray.t_max && after.precedes(t, prim);
        match self.kind {
            AnalyticKind::Sphere => {
                let a = d.length_squared();
                let b = o.dot(d);
                let c = o.length_squared() - 1.0;
                // disc = b^2 - a c = a (1 - |o_perp|^2), with o_perp the part of o
                // perpendicular to d: no cancellation between b^2 and a c for distant origins
                // (Haines et al., "Precision Improvements for Ray/Sphere Intersection", Ray
                // Tracing Gems ch. 7, 2019).
                let o_perp = o - (b / a) * d;
                let disc = a * (1.0 - o_perp.length_squared());
                let (t0, t1) = solve_quadratic(a, b, c, disc)?;
                [t0, t1].into_iter().find(|&t| accept(t))
            }
            AnalyticKind::Plane | AnalyticKind::Disk => {
                if d.y == 0.0 {
                    // Parallel, or lying in the plane: seen edge-on, a miss.
                    return None;
                }
                let t = -o.y / d.y;
                if !accept(t) {
                    return None;
                }
                let x = o.x + t * d.x;
                let z = o.z + t * d.z;
                let on_shape = self.kind == AnalyticKind::Plane || x * x + z * z <= 1.0;
                on_shape.then_some(t)
            }
        }
    }

    /// The surface record of a hit at `t` along `ray` (from [`AnalyticShape::intersect`]).
    pub fn surface(&self, ray: &Ray, t: f64) -> AnalyticSurface {
        let o = self.to_world.inv_point(ray.origin);
        let d = self.to_world.inv_vector(ray.dir);
        let mut p = o + t * d;
        let (n, uv) = match self.kind {
            AnalyticKind::Sphere => {
                // Reproject: o + t d is off the surface by the error of t (pbrt-v4 sphere).
                p = p.normalize_or(DVec3::Y);
                let mut phi = (-p.z).atan2(p.x);
                if phi < 0.0 {
                    phi += TAU;
                }
                if phi >= TAU {
                    // -tiny + 2pi rounds to 2pi; the interval is half-open.
                    phi = 0.0;
                }
                let v = 1.0 - p.y.clamp(-1.0, 1.0).acos() / PI;
                (p, DVec2::new(phi / TAU, v))
            }
            AnalyticKind::Plane => {
                p.y = 0.0;
                (DVec3::Y, DVec2::new(p.x, -p.z))
            }
            AnalyticKind::Disk => {
                p.y = 0.0;
                (DVec3::Y, DVec2::new((p.x + 1.0) / 2.0, (1.0 - p.z) / 2.0))
            }
        };
        AnalyticSurface {
            p: self.to_world.point(p),
            n: self.to_world.normal(n).normalize_or(DVec3::Y),
            uv,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::ray::NO_PRIM;

    /// A few f64 roundings on unit-sized values.
    const TOL: f64 = 1e-12;

    fn shape(kind: AnalyticKind) -> AnalyticShape {
        AnalyticShape::new(kind, Transform::IDENTITY)
    }

    #[test]
    fn quadratic_roots_are_ordered_and_stable() {
        // (t - 1)(t - 1e9) = t^2 - (1e9 + 1) t + 1e9: the small root survives cancellation.
        let b = -(1e9 + 1.0) / 2.0;
        let (t0, t1) = solve_quadratic(1.0, b, 1e9, b * b - 1e9).unwrap();
        // The large root is exact to a few ulps of 1e9 (~1e-7).
        assert!((t0 - 1.0).abs() < TOL && (t1 / 1e9 - 1.0).abs() < TOL);
        assert_eq!(solve_quadratic(1.0, 0.0, 1.0, -1.0), None);
        assert_eq!(solve_quadratic(1.0, 0.0, 0.0, 0.0), Some((0.0, 0.0)));
        assert_eq!(solve_quadratic(1.0, 0.0, 1.0, f64::NAN), None);
    }

    #[test]
    fn sphere_after_key_steps_from_near_to_far_root() {
        let s = shape(AnalyticKind::Sphere);
        let ray = Ray::new(DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.0, 0.0, -1.0));
        let t0 = s.intersect(&ray, 7, HitKey::START).unwrap();
        assert!((t0 - 4.0).abs() < TOL);
        let t1 = s.intersect(&ray, 7, HitKey { t: t0, prim: 7 }).unwrap();
        assert!((t1 - 6.0).abs() < TOL);
        assert_eq!(s.intersect(&ray, 7, HitKey { t: t1, prim: 7 }), None);
        // An earlier key with a lower id at the same t still lets this shape's root through.
        assert_eq!(s.intersect(&ray, 7, HitKey { t: t0, prim: 3 }), Some(t0));
        assert_eq!(
            s.intersect(
                &ray,
                7,
                HitKey {
                    t: t0,
                    prim: NO_PRIM
                }
            ),
            Some(t1)
        );
    }

    #[test]
    fn plane_is_two_sided_and_misses_parallel_rays() {
        let s = shape(AnalyticKind::Plane);
        for (oy, dy) in [(2.0, -1.0), (-2.0, 1.0)] {
            let ray = Ray::new(DVec3::new(0.3, oy, 0.7), DVec3::new(0.1, dy, 0.0));
            assert_eq!(s.intersect(&ray, 0, HitKey::START), Some(2.0));
        }
        let ray = Ray::new(DVec3::ZERO, DVec3::X);
        assert_eq!(s.intersect(&ray, 0, HitKey::START), None);
    }

    #[test]
    fn uv_conventions() {
        let s = shape(AnalyticKind::Sphere);
        // From +x toward the centre: phi = 0, equator -> (0, 0.5).
        let ray = Ray::new(DVec3::new(3.0, 0.0, 0.0), DVec3::new(-1.0, 0.0, 0.0));
        let uv = s.surface(&ray, 2.0).uv;
        assert!((uv - DVec2::new(0.0, 0.5)).length() < TOL);
        // At -z: phi = atan2(1, 0) = pi/2 -> u = 1/4. South pole: v = 0.
        let ray = Ray::new(DVec3::new(0.0, 0.0, -3.0), DVec3::Z);
        assert!((s.surface(&ray, 2.0).uv.x - 0.25).abs() < TOL);
        let ray = Ray::new(DVec3::new(0.0, -3.0, 0.0), DVec3::Y);
        assert!(s.surface(&ray, 2.0).uv.y.abs() < TOL);
        let disk = shape(AnalyticKind::Disk);
        let ray = Ray::new(DVec3::new(-1.0, 1.0, 1.0), DVec3::new(0.0, -1.0, 0.0));
        assert_eq!(disk.surface(&ray, 1.0).uv, DVec2::new(0.0, 0.0));
        let plane = shape(AnalyticKind::Plane);
        let ray = Ray::new(DVec3::new(2.0, 1.0, 3.0), DVec3::new(0.0, -1.0, 0.0));
        assert_eq!(plane.surface(&ray, 1.0).uv, DVec2::new(2.0, -3.0));
    }
}
