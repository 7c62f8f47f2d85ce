//! The triangle accelerator: a binary BVH built by obvhs (PLOC + reinsertion + SAH leaf
//! collapse) and traversed by the code here, which fixes the four precision pitfalls that
//! notes/obvhs.md measured in obvhs' own traversal:
//!
//! 1. **Exact leaf boxes lose hits** at shared edges: every triangle's box is padded by
//!    `1e-6 * max|coord| + 1e-7` before the build (notes/obvhs.md §3: 1,674 misses -> 0).
//! 2. **Non-conservative slab test**: the far distance is scaled by `1 + 2 gamma(3)` (Ize,
//!    "Robust BVH Ray Traversal", JCGT 2013; pbrt-v4 `Bounds3::IntersectP`), and a zero direction
//!    component with the origin on a slab plane does not turn into a NaN cull (hard-cases A4).
//! 3. **`safe_inverse`**: the inverse direction is a plain `1 / d` (`±inf` for a zero component),
//!    never obvhs' clamp to `±1/EPSILON`, which exits slabs early for near-axis rays.
//! 4. **Fixed traversal stack**: ours is a growable `Vec`, so no depth can overflow it; the depth
//!    is still checked and reported by [`Bvh::validate`] at build time.
//!
//! Queries return the closest hit *after a key* ([`HitKey`]): the smallest `(t, original id)`
//! strictly after it, with `t <= t_max`. Boxes are culled only with a slack that keeps ties, so
//! the answer does not depend on the tree, the preset or the visiting order
//! (notes/coherent-traversal.md §6). The node array is obvhs' plain `Bvh2Node` list and the
//! triangles are stored in leaf order, so a packet traversal can walk the same arrays.

use std::cell::RefCell;
use std::time::{Duration, Instant};

use glam::{BVec3A, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::builder::build_bvh2;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::{Boundable, BvhBuildParams};

use crate::accel::ray::{Hit, HitKey, NO_PRIM, Ray};
use crate::accel::triangle::{self, TriRay};

/// Most triangles in one leaf (obvhs' presets use 8; notes/coherent-traversal.md found 2-8
/// equally fast).
pub const MAX_LEAF_SIZE: u32 = 8;

/// pbrt's `gamma(n) = n eps / (1 - n eps)` with `eps = 2^-24`, the relative error bound of `n`
/// f32 roundings (pbrt-v4 `src/pbrt/util/float.h`).
const fn gamma(n: f64) -> f64 {
    let eps = 1.0 / (1u64 << 24) as f64;
    n * eps / (1.0 - n * eps)
}

/// Ize 2013: a slab exit distance `(b - o) * (1/d)` carries three roundings (the subtraction,
/// the reciprocal, the product) of at most `gamma(3)` each way; scaling the far distance by
/// `1 + 2 gamma(3)` makes the interval conservative.
pub(crate) const FAR_SCALE: f32 = (1.0 + 2.0 * gamma(3.0)) as f32;

/// Slack on the culling bounds (the current best `t` and the after-key `t`). A box is culled
/// only when it lies wholly beyond `best_t * (1 + CULL_SLACK)` or before
/// `after_t * (1 - CULL_SLACK)`, so a triangle whose f32 `t` ties the bound, or whose rounded
/// `t` strays a few ulps from the box, is still tested. 32 f32 ulps comfortably exceed the ~7
/// roundings of the triangle's `t` (notes/coherent-traversal.md §6 uses the same bound).
const CULL_SLACK: f32 = 32.0 * f32::EPSILON;

/// How much effort the build spends on tree quality; each maps to an obvhs preset.
///
/// The default is `VeryFast`: on a large mesh it builds markedly faster than medium, and its
/// tree costs only slightly more instructions to render (results/performance.md, "BVH build");
/// `--bvh medium` buys that back for long renders.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BuildQuality {
    /// `very_fast_build`: PLOC search distance 1, little reinsertion.
    #[default]
    VeryFast,
    /// `fast_build`.
    Fast,
    /// `medium_build`: about Embree's build time with faster traversal (obvhs docs).
    Medium,
    /// `slow_build` without its spatial pre-splits (which `build_bvh2` ignores).
    Slow,
}

impl BuildQuality {
    /// Every preset, fastest build first.
    pub const ALL: [BuildQuality; 4] = [
        BuildQuality::VeryFast,
        BuildQuality::Fast,
        BuildQuality::Medium,
        BuildQuality::Slow,
    ];

    /// The obvhs preset, with leaves of at most [`MAX_LEAF_SIZE`] triangles.
    pub fn params(self) -> BvhBuildParams {
        let mut p = match self {
            BuildQuality::VeryFast => BvhBuildParams::very_fast_build(),
            BuildQuality::Fast => BvhBuildParams::fast_build(),
            BuildQuality::Medium => BvhBuildParams::medium_build(),
            BuildQuality::Slow => BvhBuildParams::slow_build(),
        };
        p.pre_split = false;
        p.max_prims_per_leaf = p.max_prims_per_leaf.min(MAX_LEAF_SIZE);
        p
    }

    /// The preset called `name` (see [`BuildQuality::name`]).
    pub fn from_name(name: &str) -> Option<BuildQuality> {
        BuildQuality::ALL.into_iter().find(|q| q.name() == name)
    }

    /// The name used on the command line and in statistics.
    pub fn name(self) -> &'static str {
        match self {
            BuildQuality::VeryFast => "very_fast",
            BuildQuality::Fast => "fast",
            BuildQuality::Medium => "medium",
            BuildQuality::Slow => "slow",
        }
    }
}

/// The triangle's box, padded by `1e-6 * max|coord| + 1e-7` on every side (notes/obvhs.md §3:
/// with exact f32 boxes BVH culling lost 1,674 of a million edge- and vertex-aimed rays, with
/// this padding none). The relative term is about 8 ulps of the largest coordinate, so the
/// rounding of `min - pad` never cancels it.
pub fn padded_aabb(tri: &[Vec3; 3]) -> Aabb {
    let lo = tri[0].min(tri[1]).min(tri[2]);
    let hi = tri[0].max(tri[1]).max(tri[2]);
    let pad = 1e-6 * lo.abs().max(hi.abs()).max_element() + 1e-7;
    Aabb::new(Vec3A::from(lo - pad), Vec3A::from(hi + pad))
}

struct PaddedTri([Vec3; 3]);

impl Boundable for PaddedTri {
    fn aabb(&self) -> Aabb {
        padded_aabb(&self.0)
    }
}

/// Facts about one build, for render statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BvhStats {
    /// Triangles given to the build.
    pub triangles: usize,
    /// Of those, zero-area triangles left out of the tree (never hit).
    pub degenerate: usize,
    /// Nodes reachable from the root.
    pub nodes: usize,
    /// Leaves among `nodes`.
    pub leaves: usize,
    /// Levels from the root to the deepest leaf (1 for a single leaf, 0 when empty).
    pub depth: usize,
    /// The preset used.
    pub quality: BuildQuality,
    /// Wall time of the whole build: boxes, obvhs, reordering and validation.
    pub build_time: Duration,
}

/// A BVH over world-space f32 triangles. Hits report the triangle's index in the slice given
/// to [`Bvh::build`].
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    /// obvhs' node array; node 0 is the root. An inner node's children are
    /// `nodes[first_index]` and `nodes[first_index + 1]`; a leaf holds the triangles
    /// `tris[first_index .. first_index + prim_count]`.
    nodes: Vec<Bvh2Node>,
    /// Triangles in leaf order.
    tris: Vec<[Vec3; 3]>,
    /// `ids[slot]` is the original index of `tris[slot]`.
    ids: Vec<u32>,
    stats: BvhStats,
}

/// The f32 form of a query ray, computed once per query.
pub(crate) struct QueryRay {
    pub(crate) tri: TriRay,
    org: Vec3A,
    /// `1 / d`: `±inf` where a component is `±0`.
    pub(crate) inv: Vec3A,
    /// Lanes where `inv < 0` (the sign of `d`, `-0` included): the near slab plane is `max`.
    neg: BVec3A,
}

impl QueryRay {
    pub(crate) fn new(ray: &Ray) -> Option<QueryRay> {
        let tri = TriRay::from_ray(ray)?;
        let inv = Vec3A::ONE / Vec3A::from(tri.dir);
        Some(QueryRay {
            org: Vec3A::from(tri.org),
            inv,
            neg: inv.cmplt(Vec3A::ZERO),
            tri,
        })
    }

    /// The conservative slab test against `[t_lo, t_hi]`: the entry distance when the ray's
    /// interval meets the box, else `None`.
    ///
    /// With `d_i = ±0` the slab terms are `±inf` (origin outside the slab: the interval comes
    /// out empty) or `0 * inf = NaN` (origin exactly on a slab plane). The max/min folds below
    /// ignore a NaN term, so an origin on the plane of a slab it runs parallel to leaves that
    /// axis unconstrained, as the closed slab requires (hard-cases A4).
    #[inline(always)]
    pub(crate) fn slab(&self, b: &Aabb, t_lo: f32, t_hi: f32) -> Option<f32> {
        let t_min = (b.min - self.org) * self.inv;
        let t_max = (b.max - self.org) * self.inv;
        let near = Vec3A::select(self.neg, t_max, t_min);
        let far = Vec3A::select(self.neg, t_min, t_max) * FAR_SCALE;
        // Replace NaN lanes (x != x) by the ray's own bounds before any min/max: glam leaves
        // NaN propagation in min/max unspecified, and it differs between SIMD back ends.
        let (lo, hi) = (Vec3A::splat(t_lo), Vec3A::splat(t_hi));
        let near = Vec3A::select(near.cmpeq(near), near, lo);
        let far = Vec3A::select(far.cmpeq(far), far, hi);
        let t_near = near.max(lo).max_element();
        let t_far = far.min(hi).min_element();
        (t_near <= t_far).then_some(t_near)
    }
}

/// Lower culling bound for hits after `after`: hits need `t >= after.t` (and triangles give
/// `t >= 0`).
pub(crate) fn lower_bound(after: HitKey) -> f32 {
    let t = if after.t > 0.0 { after.t as f32 } else { 0.0 };
    t * (1.0 - CULL_SLACK)
}

/// Upper culling bound for hits at or before `t` (ties survive). Capped at `f32::MAX`, which is
/// above every finite triangle `t`, so a parallel ray outside a slab (entry `+inf`) is culled.
pub(crate) fn upper_bound(t: f64) -> f32 {
    let t = (t as f32) * UPPER_SCALE;
    if t < f32::MAX { t } else { f32::MAX }
}

/// [`upper_bound`]'s factor, for the packet kernels' lane-wise form of it.
pub(crate) const UPPER_SCALE: f32 = 1.0 + CULL_SLACK;

thread_local! {
    /// Traversal stack for single-ray queries, reused across calls on a thread.
    static STACK: RefCell<Vec<(u32, f32)>> = const { RefCell::new(Vec::new()) };
}

impl Bvh {
    /// Builds the BVH and validates it. Errors name the first non-finite vertex or, should
    /// obvhs ever produce one, the broken node.
    pub fn build(triangles: &[[Vec3; 3]], quality: BuildQuality) -> Result<Bvh, String> {
        let start = Instant::now();
        if triangles.len() >= NO_PRIM as usize {
            return Err(format!(
                "{} triangles: at most {} are supported",
                triangles.len(),
                NO_PRIM - 1
            ));
        }
        for (i, tri) in triangles.iter().enumerate() {
            if let Some(k) = tri.iter().position(|p| !p.is_finite()) {
                return Err(format!(
                    "triangle {i} vertex {k} = {}: coordinates must be finite",
                    tri[k]
                ));
            }
        }
        let kept: Vec<u32> = (0..triangles.len() as u32)
            .filter(|&i| !triangle::is_degenerate(&triangles[i as usize]))
            .collect();
        let prims: Vec<PaddedTri> = kept
            .iter()
            .map(|&i| PaddedTri(triangles[i as usize]))
            .collect();

        let mut bvh = Bvh { ..Bvh::default() };
        if !prims.is_empty() {
            let mut core_time = Duration::ZERO;
            let bvh2 = build_bvh2(&prims, quality.params(), &mut core_time);
            bvh.tris = bvh2
                .primitive_indices
                .iter()
                .map(|&p| prims[p as usize].0)
                .collect();
            bvh.ids = bvh2
                .primitive_indices
                .iter()
                .map(|&p| kept[p as usize])
                .collect();
            bvh.nodes = bvh2.nodes;
        }
        let (nodes, leaves, depth) = bvh.validate(kept.len())?;
        bvh.stats = BvhStats {
            triangles: triangles.len(),
            degenerate: triangles.len() - kept.len(),
            nodes,
            leaves,
            depth,
            quality,
            build_time: start.elapsed(),
        };
        Ok(bvh)
    }

    /// Checks the tree once per build: every stored triangle is in exactly one leaf, every
    /// child box lies inside its parent's box, every padded triangle box inside its leaf's,
    /// no leaf holds more than [`MAX_LEAF_SIZE`] triangles, and no node is reached twice.
    /// Returns (reachable nodes, leaves, depth).
    fn validate(&self, expected_tris: usize) -> Result<(usize, usize, usize), String> {
        let err = |what: String| Err(format!("invalid BVH: {what}"));
        if self.tris.len() != expected_tris || self.ids.len() != expected_tris {
            return err(format!(
                "{} triangles stored, {expected_tris} expected",
                self.tris.len()
            ));
        }
        if self.nodes.is_empty() {
            return if expected_tris == 0 {
                Ok((0, 0, 0))
            } else {
                err("no nodes".into())
            };
        }
        let inside = |inner: &Aabb, outer: &Aabb| {
            inner.min.cmpge(outer.min).all() && inner.max.cmple(outer.max).all()
        };
        let mut node_seen = vec![false; self.nodes.len()];
        let mut slot_seen = vec![false; self.tris.len()];
        let (mut nodes, mut leaves, mut depth) = (0, 0, 0);
        // (node, parent, level), iteratively: a degenerate tree can be deeper than the
        // thread's call stack allows.
        let mut todo = vec![(0usize, 0usize, 1usize)];
        while let Some((i, parent, level)) = todo.pop() {
            if std::mem::replace(&mut node_seen[i], true) {
                return err(format!("node {i} is reached twice"));
            }
            nodes += 1;
            depth = depth.max(level);
            let node = &self.nodes[i];
            if !inside(node.aabb(), self.nodes[parent].aabb()) {
                return err(format!("node {i} is not inside its parent {parent}"));
            }
            if node.is_leaf() {
                leaves += 1;
                let (first, count) = (node.first_index as usize, node.prim_count as usize);
                if count > MAX_LEAF_SIZE as usize || first + count > self.tris.len() {
                    return err(format!("leaf {i} holds triangles {first}+{count}"));
                }
                for (slot, tri) in self.tris.iter().enumerate().skip(first).take(count) {
                    if std::mem::replace(&mut slot_seen[slot], true) {
                        return err(format!("triangle slot {slot} is in two leaves"));
                    }
                    if !inside(&padded_aabb(tri), node.aabb()) {
                        return err(format!("triangle slot {slot} is not inside leaf {i}"));
                    }
                }
            } else {
                let left = node.first_index as usize;
                if left + 1 >= self.nodes.len() {
                    return err(format!("node {i} has children {left}, {}", left + 1));
                }
                todo.push((left, i, level + 1));
                todo.push((left + 1, i, level + 1));
            }
        }
        if let Some(slot) = slot_seen.iter().position(|s| !s) {
            return err(format!("triangle slot {slot} is in no leaf"));
        }
        // A bitmap rather than sorting a copy of the ids: one linear pass, where a sort is a
        // large share of the whole build's work on a big mesh.
        let mut id_seen = vec![false; self.ids.iter().max().map_or(0, |&m| m as usize + 1)];
        for &id in &self.ids {
            if std::mem::replace(&mut id_seen[id as usize], true) {
                return err(format!("triangle {id} is stored twice"));
            }
        }
        Ok((nodes, leaves, depth))
    }

    /// What the build produced and how long it took.
    pub fn stats(&self) -> &BvhStats {
        &self.stats
    }

    /// obvhs' node array (node 0 is the root; empty for an empty BVH).
    pub fn nodes(&self) -> &[Bvh2Node] {
        &self.nodes
    }

    /// The triangles in leaf order: a leaf's `first_index..first_index + prim_count`.
    pub fn leaf_triangles(&self) -> &[[Vec3; 3]] {
        &self.tris
    }

    /// The original index of each triangle in [`Bvh::leaf_triangles`].
    pub fn original_ids(&self) -> &[u32] {
        &self.ids
    }

    /// The closest triangle hit after `after` with `t <= ray.t_max`: the smallest
    /// `(t, original id)` with `after.precedes(t, id)`. [`Hit::MISS`] when there is none.
    pub fn intersect(&self, ray: &Ray, after: HitKey) -> Hit {
        STACK.with(|s| self.traverse::<false>(ray, after, &mut s.borrow_mut()))
    }

    /// True when any triangle hit comes after `after` with `t <= ray.t_max`.
    pub fn occluded(&self, ray: &Ray, after: HitKey) -> bool {
        STACK.with(|s| {
            self.traverse::<true>(ray, after, &mut s.borrow_mut())
                .is_hit()
        })
    }

    /// The single-ray loop of [`Bvh::intersect_batch`] (also the packets' fallback).
    pub(crate) fn intersect_scalar(&self, rays: &[Ray], after: &[HitKey], hits: &mut [Hit]) {
        let mut stack = Vec::with_capacity(self.stats.depth + 1);
        for ((ray, &a), hit) in rays.iter().zip(after).zip(hits) {
            *hit = self.traverse::<false>(ray, a, &mut stack);
        }
    }

    /// The single-ray loop of [`Bvh::occluded_batch`] (also the packets' fallback).
    pub(crate) fn occluded_scalar(&self, rays: &[Ray], after: &[HitKey], out: &mut [bool]) {
        let mut stack = Vec::with_capacity(self.stats.depth + 1);
        for ((ray, &a), o) in rays.iter().zip(after).zip(out) {
            *o = self.traverse::<true>(ray, a, &mut stack).is_hit();
        }
    }

    /// Stack traversal, nearer child first. With `ANY_HIT` it returns the first accepted hit
    /// it finds (not necessarily the closest).
    fn traverse<const ANY_HIT: bool>(
        &self,
        ray: &Ray,
        after: HitKey,
        stack: &mut Vec<(u32, f32)>,
    ) -> Hit {
        let mut best = Hit {
            t: ray.t_max,
            ..Hit::MISS
        };
        let Some(q) = QueryRay::new(ray) else {
            return Hit::MISS;
        };
        let Some(root) = self.nodes.first() else {
            return Hit::MISS;
        };
        let t_lo = lower_bound(after);
        let mut t_hi = upper_bound(best.t);
        stack.clear();
        if q.slab(root.aabb(), t_lo, t_hi).is_none() {
            return Hit::MISS;
        }
        let mut index = 0;
        'nodes: loop {
            let node = &self.nodes[index as usize];
            if node.is_leaf() {
                let first = node.first_index as usize;
                let slots = first..first + node.prim_count as usize;
                for (tri, &id) in self.tris[slots.clone()].iter().zip(&self.ids[slots]) {
                    let Some(h) = triangle::intersect(&q.tri, tri) else {
                        continue;
                    };
                    // f32 -> f64 is exact, so these comparisons see the triangle's own t.
                    let t = f64::from(h.t);
                    let better = t < best.t || (t == best.t && id < best.prim);
                    if better && after.precedes(t, id) {
                        best = Hit {
                            t,
                            prim: id,
                            u: h.u,
                            v: h.v,
                        };
                        if ANY_HIT {
                            return best;
                        }
                        t_hi = upper_bound(t);
                    }
                }
            } else {
                // Descend into the nearer child that the ray meets; keep the other for later.
                let left = node.first_index;
                let t_left = q.slab(self.nodes[left as usize].aabb(), t_lo, t_hi);
                let t_right = q.slab(self.nodes[left as usize + 1].aabb(), t_lo, t_hi);
                match (t_left, t_right) {
                    (Some(l), Some(r)) => {
                        let (near, far, t_far) = if l <= r {
                            (left, left + 1, r)
                        } else {
                            (left + 1, left, l)
                        };
                        stack.push((far, t_far));
                        index = near;
                        continue 'nodes;
                    }
                    (Some(_), None) => {
                        index = left;
                        continue 'nodes;
                    }
                    (None, Some(_)) => {
                        index = left + 1;
                        continue 'nodes;
                    }
                    (None, None) => {}
                }
            }
            // Next pending node that can still hold an accepted hit (the bound may have
            // shrunk since it was pushed).
            loop {
                match stack.pop() {
                    None => break 'nodes,
                    Some((i, t_near)) if t_near <= t_hi => {
                        index = i;
                        continue 'nodes;
                    }
                    Some(_) => {}
                }
            }
        }
        if best.prim == NO_PRIM {
            Hit::MISS
        } else {
            best
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn query(o: Vec3, d: Vec3) -> QueryRay {
        QueryRay::new(&Ray::new(o.as_dvec3(), d.as_dvec3())).unwrap()
    }

    fn unit_box() -> Aabb {
        Aabb::new(Vec3A::ZERO, Vec3A::ONE)
    }

    #[test]
    fn far_scale_is_three_ulps_above_one() {
        // 1 + 2 gamma(3) = 1 + 6 * 2^-24 (1 + O(2^-24)) rounds to 1 + 3 * 2^-23.
        assert_eq!(FAR_SCALE, 1.0 + 3.0 * f32::EPSILON);
    }

    #[test]
    fn slab_hits_rays_in_a_face_plane_with_zero_direction_components() {
        // hard-cases A4: box [0,1]^3, d = (0,0,1); expected entry t in [1, 2].
        let cases = [
            (Vec3::new(0.0, 0.5, -1.0), Vec3::new(0.0, 0.0, 1.0)),
            (Vec3::new(1.0, 0.5, -1.0), Vec3::new(0.0, 0.0, 1.0)),
            (Vec3::new(0.0, 0.0, -1.0), Vec3::new(0.0, 0.0, 1.0)),
            (Vec3::new(-0.0, 0.5, -1.0), Vec3::new(-0.0, 0.0, 1.0)),
            (Vec3::new(1.0, 1.0, -1.0), Vec3::new(-0.0, -0.0, 1.0)),
            (Vec3::new(0.5, 0.5, -1.0), Vec3::new(0.0, 0.0, 1.0)),
        ];
        for (o, d) in cases {
            let t = query(o, d).slab(&unit_box(), 0.0, f32::MAX);
            assert!(
                matches!(t, Some(t) if (1.0..=2.0).contains(&t)),
                "{o} {d}: {t:?}"
            );
        }
        // Parallel but outside the slab, on either side: a miss, even with no upper bound.
        for o in [
            Vec3::new(-1e-7, 0.5, -1.0),
            Vec3::new(1.0 + 1e-7, 0.5, -1.0),
        ] {
            let t = query(o, Vec3::new(0.0, 0.0, 1.0)).slab(&unit_box(), 0.0, f32::MAX);
            assert_eq!(t, None, "{o}");
        }
    }

    #[test]
    fn slab_does_not_clamp_the_inverse_direction() {
        // notes/obvhs.md safe_inverse probe: a ray 1e-6 inside the x slab with d = (0,0,-1)
        // and a flat box at z = -10. With 1/d clamped to 1/EPSILON the x slab would end at
        // t = 1e-6 * 8.4e6 = 8.4, before the box is entered.
        let b = Aabb::new(Vec3A::new(0.0, 0.0, -10.5), Vec3A::new(1.0, 1.0, -9.5));
        let o = Vec3::new(1.0 - 1e-6, 0.5, 0.0);
        let d = Vec3::new(0.0, 0.0, -1.0);
        let t = query(o, d).slab(&b, 0.0, f32::MAX);
        assert_eq!(t, Some(9.5));
        // The probe is sensitive: obvhs' own ray (safe_inverse) misses this box.
        let clamped = obvhs::ray::Ray::new_inf(Vec3A::from(o), Vec3A::from(d));
        assert_eq!(b.intersect_ray(&clamped), f32::INFINITY);
    }

    use crate::sample::sampler::uniform_stream as rng;

    #[test]
    fn slab_is_conservative_for_rays_at_the_corners_of_a_flat_box() {
        // hard-cases A3: the exact (unpadded) box of a triangle flat in z; rays at its corners
        // and along edge p0-p2 from random origins. Each ray the triangle test hits must pass
        // the box test; the naive test culled 18.8 % of them.
        let tri = [
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::new(1.7, 0.25, 0.3),
            Vec3::new(0.15, 1.9, 0.3),
        ];
        let b = Aabb::new(
            Vec3A::from(tri[0].min(tri[1]).min(tri[2])),
            Vec3A::from(tri[0].max(tri[1]).max(tri[2])),
        );
        let mut r = rng(3);
        let (mut hit, mut culled) = (0, 0);
        for i in 0..200_000 {
            let o = DVec3::new(-1.0 + 4.0 * r(), -1.0 + 4.0 * r(), 1.3 + r());
            let target = match i % 4 {
                k @ 0..=2 => tri[k].as_dvec3(),
                _ => tri[0].as_dvec3().lerp(tri[2].as_dvec3(), r()),
            };
            let q = QueryRay::new(&Ray::new(o, target - o)).unwrap();
            if let Some(h) = triangle::intersect(&q.tri, &tri) {
                hit += 1;
                if q.slab(&b, 0.0, upper_bound(f64::from(h.t))).is_none() {
                    culled += 1;
                }
            }
        }
        assert!(hit > 50_000, "{hit}");
        assert_eq!(culled, 0, "{culled} of {hit} culled");
    }

    #[test]
    fn padding_grows_every_side() {
        let tri = [
            Vec3::new(1e4, 0.0, 0.0),
            Vec3::new(1e4, 1.0, 0.0),
            Vec3::ZERO,
        ];
        let b = padded_aabb(&tri);
        assert!(b.min.cmplt(Vec3A::new(0.0, 0.0, 0.0)).all());
        assert!(b.max.cmpgt(Vec3A::new(1e4, 1.0, 0.0)).all());
    }

    #[test]
    fn validation_rejects_a_broken_tree() {
        let tris: Vec<[Vec3; 3]> = (0..40)
            .map(|i| {
                let p = Vec3::new(i as f32, 0.0, 0.0);
                [p, p + Vec3::X, p + Vec3::Y]
            })
            .collect();
        let bvh = Bvh::build(&tris, BuildQuality::Medium).unwrap();
        assert!(bvh.validate(tris.len()).is_ok());
        let mut shrunk = bvh.clone();
        let leaf = shrunk.nodes.iter().position(|n| n.is_leaf()).unwrap();
        shrunk.nodes[leaf].aabb.max.x = shrunk.nodes[leaf].aabb.min.x;
        assert!(shrunk.validate(tris.len()).is_err());
        let mut lost = bvh.clone();
        lost.nodes[leaf].prim_count -= 1;
        if lost.nodes[leaf].prim_count == 0 {
            lost.nodes[leaf].prim_count = 1;
            lost.nodes[leaf].first_index += 1;
        }
        assert!(lost.validate(tris.len()).is_err());
        let mut twice = bvh.clone();
        twice.ids[1] = twice.ids[0];
        let e = twice.validate(tris.len()).unwrap_err();
        assert!(e.contains("stored twice"), "{e}");
    }

    #[test]
    fn empty_and_degenerate_inputs_build_and_miss() {
        let ray = Ray::new(DVec3::new(0.2, 0.2, 1.0), DVec3::new(0.0, 0.0, -1.0));
        let empty = Bvh::build(&[], BuildQuality::Medium).unwrap();
        assert_eq!(empty.intersect(&ray, HitKey::START), Hit::MISS);
        assert!(!empty.occluded(&ray, HitKey::START));
        let flat = [[Vec3::ZERO, Vec3::X, Vec3::X * 2.0], [Vec3::ZERO; 3]];
        let bvh = Bvh::build(&flat, BuildQuality::Medium).unwrap();
        assert_eq!(bvh.stats().degenerate, 2);
        assert_eq!(bvh.intersect(&ray, HitKey::START), Hit::MISS);
        let nan = [[Vec3::ZERO, Vec3::X, Vec3::new(0.0, f32::NAN, 0.0)]];
        assert!(Bvh::build(&nan, BuildQuality::Medium).is_err());
    }
}
