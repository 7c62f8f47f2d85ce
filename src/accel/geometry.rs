//! The scene's accelerated geometry: world-space triangles in a [`Bvh`] and a short list of
//! analytic shapes, queried together with one key order.
//!
//! Primitive ids: triangle `i` (in the order given to [`Geometry::new`]) has id `i`; analytic
//! shape `j` has id `triangle_count + j`. A query returns the smallest `(t, id)` over both
//! kinds, so on an exact tie a triangle wins over an analytic shape, and lower ids win within
//! each kind.
//!
//! Triangle `t` values come from the f32 form of the ray, analytic ones from the f64 ray.
//! Analytic shapes are tested one by one: scenes hold few of them, and planes are unbounded.

use glam::Vec3;

use crate::accel::analytic::AnalyticShape;
use crate::accel::batch::Rays;
use crate::accel::bvh::{BuildQuality, Bvh};
use crate::accel::ray::{Hit, HitKey, NO_PRIM, Ray};
use crate::accel::traversal::Traversal;

/// Everything a ray can hit, with one primitive id space.
#[derive(Clone, Debug, Default)]
pub struct Geometry {
    bvh: Bvh,
    /// Triangles in their original order (the BVH holds its own leaf-ordered copy).
    triangles: Vec<[Vec3; 3]>,
    analytic: Vec<AnalyticShape>,
}

impl Geometry {
    /// Builds the BVH over `triangles` and takes the analytic shapes.
    pub fn new(
        triangles: &[[Vec3; 3]],
        analytic: Vec<AnalyticShape>,
        quality: BuildQuality,
    ) -> Result<Geometry, String> {
        let total = triangles.len() as u64 + analytic.len() as u64;
        if total >= u64::from(NO_PRIM) {
            return Err(format!(
                "{total} primitives: at most {} are supported",
                NO_PRIM - 1
            ));
        }
        Ok(Geometry {
            bvh: Bvh::build(triangles, quality)?,
            triangles: triangles.to_vec(),
            analytic,
        })
    }

    /// The triangle accelerator (statistics, node arrays for other traversals).
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// Triangles given to [`Geometry::new`]; also the id of the first analytic shape.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Triangles plus analytic shapes.
    pub fn primitive_count(&self) -> usize {
        self.triangles.len() + self.analytic.len()
    }

    /// True for a triangle id, false for an analytic shape's (or [`NO_PRIM`]).
    pub fn is_triangle(&self, prim: u32) -> bool {
        (prim as usize) < self.triangles.len()
    }

    /// Every triangle's corners, as given to [`Geometry::new`], by primitive id.
    pub fn triangles(&self) -> &[[Vec3; 3]] {
        &self.triangles
    }

    /// The corners of triangle `prim`, as given to [`Geometry::new`].
    pub fn triangle(&self, prim: u32) -> [Vec3; 3] {
        self.triangles[prim as usize]
    }

    /// The analytic shape with primitive id `prim` (`prim >= triangle_count()`).
    pub fn analytic(&self, prim: u32) -> &AnalyticShape {
        &self.analytic[prim as usize - self.triangles.len()]
    }

    /// The closest hit after `after` with `t <= ray.t_max`, over triangles and analytic
    /// shapes. `u`, `v` are barycentrics for triangles and 0 for analytic shapes.
    pub fn intersect(&self, ray: &Ray, after: HitKey) -> Hit {
        let mut best = self.bvh.intersect(ray, after);
        let first = self.triangles.len() as u32;
        for (j, shape) in self.analytic.iter().enumerate() {
            let prim = first + j as u32;
            if let Some(t) = shape.intersect(ray, prim, after) {
                // Analytic ids are above every triangle id and rise with j: on a tie in t
                // the current best (lower id) stays.
                if t < best.t {
                    best = Hit {
                        t,
                        prim,
                        u: 0.0,
                        v: 0.0,
                    };
                }
            }
        }
        best
    }

    /// True when anything is hit after `after` with `t <= ray.t_max`.
    pub fn occluded(&self, ray: &Ray, after: HitKey) -> bool {
        let first = self.triangles.len() as u32;
        self.bvh.occluded(ray, after)
            || self
                .analytic
                .iter()
                .enumerate()
                .any(|(j, s)| s.intersect(ray, first + j as u32, after).is_some())
    }

    /// [`Geometry::intersect`] for each ray (same results).
    pub fn intersect_batch(
        &self,
        traversal: Traversal,
        rays: &[Ray],
        after: &[HitKey],
        hits: &mut [Hit],
    ) {
        self.intersect_rays(traversal, Rays::Structs(rays), after, hits);
    }

    /// [`Geometry::intersect_batch`] of rays in either form (camera rays are camera queries:
    /// `after` must be [`HitKey::START`] throughout); the same hits.
    pub fn intersect_rays(
        &self,
        traversal: Traversal,
        rays: Rays,
        after: &[HitKey],
        hits: &mut [Hit],
    ) {
        self.bvh.intersect_rays(traversal, rays, after, hits);
        if self.analytic.is_empty() {
            return;
        }
        let first = self.triangles.len() as u32;
        rays.with_structs(0..rays.len(), |start, rays| {
            let r = start..start + rays.len();
            self.analytic_batch(first, rays, &after[r.clone()], &mut hits[r]);
        });
    }

    /// The analytic part of [`Geometry::intersect_rays`].
    fn analytic_batch(&self, first: u32, rays: &[Ray], after: &[HitKey], hits: &mut [Hit]) {
        for ((ray, &a), best) in rays.iter().zip(after).zip(hits.iter_mut()) {
            for (j, shape) in self.analytic.iter().enumerate() {
                let prim = first + j as u32;
                match shape.intersect(ray, prim, a) {
                    Some(t) if t < best.t => {
                        *best = Hit {
                            t,
                            prim,
                            u: 0.0,
                            v: 0.0,
                        }
                    }
                    _ => {}
                }
            }
        }
    }

    /// [`Geometry::occluded`] for each ray (same results).
    pub fn occluded_batch(
        &self,
        traversal: Traversal,
        rays: &[Ray],
        after: &[HitKey],
        out: &mut [bool],
    ) {
        self.bvh.occluded_batch(traversal, rays, after, out);
        if self.analytic.is_empty() {
            return;
        }
        let first = self.triangles.len() as u32;
        for ((ray, &a), o) in rays.iter().zip(after).zip(out.iter_mut()) {
            if !*o {
                *o = self
                    .analytic
                    .iter()
                    .enumerate()
                    .any(|(j, s)| s.intersect(ray, first + j as u32, a).is_some());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::analytic::AnalyticKind;
    use crate::base::transform::Transform;
    use glam::DVec3;

    #[test]
    fn ids_and_merge_order_span_both_kinds() {
        // A triangle in the plane y = 0 under a plane y = 0 and a unit sphere.
        let tri = [
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        let shapes = vec![
            AnalyticShape::new(AnalyticKind::Plane, Transform::IDENTITY),
            AnalyticShape::new(AnalyticKind::Sphere, Transform::IDENTITY),
        ];
        let g = Geometry::new(&[tri], shapes, BuildQuality::Medium).unwrap();
        assert!(g.is_triangle(0) && !g.is_triangle(1));
        assert_eq!(g.analytic(2).kind, AnalyticKind::Sphere);
        let ray = Ray::new(DVec3::new(0.0, 3.0, 0.0), DVec3::new(0.0, -1.0, 0.0));
        // Sphere top at t = 2; then the triangle (id 0) and the plane (id 1) tie at t = 3.
        let mut seq = vec![];
        let mut key = HitKey::START;
        loop {
            let h = g.intersect(&ray, key);
            if !h.is_hit() {
                break;
            }
            seq.push((h.t, h.prim));
            key = h.key();
        }
        assert_eq!(seq, vec![(2.0, 2), (3.0, 0), (3.0, 1), (4.0, 2)]);
        let short = Ray { t_max: 1.5, ..ray };
        assert!(!g.occluded(&short, HitKey::START));
        assert!(g.occluded(&Ray { t_max: 2.0, ..ray }, HitKey::START));
    }
}
