//! Rays and hit records exchanged between the camera, the accelerator and shading.
//!
//! Rays are f64: the camera builds them in f64 and analytic shapes are intersected in f64.
//! Triangle traversal converts them to f32 once per query (the BVH and the triangle test are
//! f32 with an f64 fallback, see `triangle.rs`).

use glam::DVec3;
use std::ops::Range;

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

/// A batch's camera rays once more as f32 lanes, for the packet kernels (`packet.rs`): field
/// `k` of ray `i` (origin `k` = 0, 1, 2, direction 3, 4, 5) rounded to f32 (`as f32`, to
/// nearest, as the kernels round a [`Ray`]). Camera rays share either their origin
/// (perspective) or their direction (orthographic): the three fields that vary are stored
/// per lane, the shared three once.
///
/// Why: `raygen.rs` computes the rays lane by lane and writes them beside the `Ray` structs,
/// so a packet's sixteen rays arrive as three vector loads and three broadcasts; read from
/// the structs they were sixteen 56-byte loads and a transpose (3.4 % of the headline
/// render's profile), plus a scan of every `t_max` and key. Lanes given with a batch
/// therefore also promise camera queries: every ray's `t_max` is +inf and every key is
/// [`HitKey::START`].
#[derive(Clone, Debug, Default)]
pub struct RayLanes {
    len: usize,
    /// Fields `first..first + 3` vary from ray to ray: `varying[k - first]`.
    first: usize,
    varying: [Vec<f32>; 3],
    /// The other fields, the same for every ray (the varying ones' entries unused).
    shared: [f32; 6],
}

/// A packet's view of [`RayLanes`] (see [`RayLanes::at`]).
pub struct PacketLanes<'a> {
    pub first: usize,
    pub varying: [&'a [f32; RayLanes::PAD]; 3],
    pub shared: [f32; 6],
}

impl RayLanes {
    /// Lanes readable past the last ray, so [`RayLanes::at`] gives a whole packet anywhere.
    pub const PAD: usize = 16;

    /// Room for `n` rays; the lanes' values are left as they were (overwrite them).
    pub fn resize(&mut self, n: usize) {
        self.len = n;
        for f in &mut self.varying {
            f.resize(n + Self::PAD, 0.0);
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Sets the shared fields (all but `first..first + 3`, which must be 0 or 3) to `shared`'s
    /// and returns the varying fields of rays `range`, to write.
    pub fn fields_mut(
        &mut self,
        first: usize,
        shared: [f32; 6],
        range: Range<usize>,
    ) -> [&mut [f32]; 3] {
        assert!(range.end <= self.len && (first == 0 || first == 3));
        (self.first, self.shared) = (first, shared);
        self.varying.each_mut().map(|v| &mut v[range.clone()])
    }

    /// The lanes of the [`RayLanes::PAD`] rays from ray `i` (the last ones may lie past the
    /// batch's rays).
    #[inline(always)]
    pub fn at(&self, i: usize) -> PacketLanes<'_> {
        assert!(i < self.len);
        fn lanes(f: &[f32], i: usize) -> &[f32; RayLanes::PAD] {
            f[i..i + RayLanes::PAD].try_into().unwrap()
        }
        let v = &self.varying;
        PacketLanes {
            first: self.first,
            varying: [lanes(&v[0], i), lanes(&v[1], i), lanes(&v[2], i)],
            shared: self.shared,
        }
    }

    /// Whether these are the lanes of `rays` (the first `rays.len()`), bit for bit, and every
    /// ray is a camera query's (`t_max` = +inf): the promise of the type.
    pub fn describe(&self, rays: &[Ray]) -> bool {
        rays.len() <= self.len
            && rays.iter().enumerate().all(|(i, r)| {
                let [a, b] = [r.origin, r.dir].map(|v| v.as_vec3().to_array());
                let want = [a, b].concat();
                (0..6usize).all(|k| {
                    let got = match k.checked_sub(self.first) {
                        Some(j) if j < 3 => self.varying[j][i],
                        _ => self.shared[k],
                    };
                    got.to_bits() == want[k].to_bits()
                }) && r.t_max == f64::INFINITY
            })
    }
}
