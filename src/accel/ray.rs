//! Rays and hit records exchanged between the camera, the accelerator and shading.
//!
//! Rays are f64: the camera builds them in f64 and analytic shapes are intersected in f64.
//! Triangle traversal converts them to f32 once per query (the BVH and the triangle test are
//! f32 with an f64 fallback, see `triangle.rs`).

use glam::DVec3;

/// Primitive id of "no primitive".
pub const NO_PRIM: u32 = u32::MAX;

/// A ray `origin + t * dir`, `t` in units of `|dir|`. Queries accept hits with
/// `t <= t_max` that come strictly after a [`HitKey`] (see there).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
    pub t_max: f64,
}

impl Ray {
    pub fn new(origin: DVec3, dir: DVec3) -> Self {
        Ray {
            origin,
            dir,
            t_max: f64::INFINITY,
        }
    }

    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + t * self.dir
    }
}

/// The order in which surfaces along a ray are visited: by `t`, ties broken by the lower
/// primitive id. A query "after key k" returns the first hit `(t, prim) > (k.t, k.prim)` in
/// this lexicographic order, so a ray can step through every surface it crosses without any
/// epsilon, and the result never depends on the BVH layout (hard-cases A2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HitKey {
    pub t: f64,
    pub prim: u32,
}

impl HitKey {
    /// The key before every hit with `t > 0`: a hit at exactly `t = 0` is not accepted.
    pub const START: HitKey = HitKey {
        t: 0.0,
        prim: NO_PRIM,
    };

    /// True when `(t, prim)` comes strictly after `self`.
    #[inline]
    pub fn precedes(&self, t: f64, prim: u32) -> bool {
        t > self.t || (t == self.t && prim > self.prim)
    }
}

/// The closest hit of a query: the primitive and where along the ray. For triangles `u`, `v`
/// are the barycentric weights of vertices 1 and 2 (`p = (1-u-v) p0 + u p1 + v p2`), as the
/// f32 test found them; shading recomputes them in f64 (`surface.rs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
}

impl Hit {
    pub const MISS: Hit = Hit {
        t: f64::INFINITY,
        prim: NO_PRIM,
        u: 0.0,
        v: 0.0,
    };

    pub fn is_hit(&self) -> bool {
        self.prim != NO_PRIM
    }

    pub fn key(&self) -> HitKey {
        HitKey {
            t: self.t,
            prim: self.prim,
        }
    }
}
