//! A batch of camera rays in lanes, one array per field: what `raygen.rs` writes and the
//! packet kernels (`packet.rs`) and the surface records (`shade_lanes.rs`) read.
//!
//! Camera rays share either their origin (perspective: the eye) or their direction
//! (orthographic: -w), and all have `t_max` = +inf, so only three fields vary from ray to
//! ray. They are kept in f64 (the `Ray`'s own values, for the surface records and the
//! single-ray fallbacks, which write a [`Ray`] out when they need one) and rounded to f32
//! (`as f32`, to nearest, as the packet kernels round a `Ray`), with the shared three once.
//!
//! Why: as 56-byte `Ray` structs a 1024-ray batch would be 57 KB, larger than L1, written by
//! the ray generator's transposes and read back by the packets' (results/performance.md). In
//! lanes the generator's loops end in the arrays themselves, a packet loads its sixteen rays
//! with three vector loads and three broadcasts, and a record gathers three f64 per hit
//! instead of six. A batch of camera rays also promises camera
//! queries: every key is [`HitKey::START`](crate::accel::ray::HitKey::START).

use crate::accel::ray::Ray;
use glam::DVec3;
use std::ops::Range;

#[derive(Clone, Debug, Default)]
pub struct CameraRays {
    len: usize,
    /// Fields `first..first + 3` vary from ray to ray (origin 0, 1, 2, direction 3, 4, 5):
    /// field `k` of ray `i` is `wide[k - first][i]`.
    first: usize,
    wide: [Vec<f64>; 3],
    /// `wide` as f32, [`CameraRays::PAD`] lanes longer.
    narrow: [Vec<f32>; 3],
    /// The other fields, the same for every ray (the varying ones' entries unused).
    shared: [f64; 6],
    shared_f32: [f32; 6],
}

/// Which of the varying fields field `k` (origin 0, 1, 2, direction 3, 4, 5) is, when fields
/// `first..first + 3` vary; None for a shared field.
#[inline(always)]
pub fn varying_field(first: usize, k: usize) -> Option<usize> {
    k.checked_sub(first).filter(|&j| j < 3)
}

/// The f32 lanes of [`CameraRays::PAD`] consecutive rays (see [`CameraRays::lanes`]).
pub struct PacketLanes<'a> {
    pub first: usize,
    pub varying: [&'a [f32; CameraRays::PAD]; 3],
    pub shared: [f32; 6],
}

/// The f64 fields of a batch for gathers (see [`CameraRays::wide`]).
pub struct WideFields<'a> {
    pub first: usize,
    pub varying: [&'a [f64]; 3],
    pub shared: [f64; 6],
}

impl CameraRays {
    /// f32 lanes readable past the last ray, so [`CameraRays::lanes`] gives a whole packet
    /// from any ray.
    pub const PAD: usize = 16;

    /// `n` rays; the fields' values are left as they were (overwrite them). Capacity only
    /// grows, so a batch buffer is allocated once.
    pub fn set_len(&mut self, n: usize) {
        self.len = n;
        for f in &mut self.wide {
            if f.len() < n {
                f.resize(n, 0.0);
            }
        }
        for f in &mut self.narrow {
            if f.len() < n + Self::PAD {
                f.resize(n + Self::PAD, 0.0);
            }
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Sets the shared fields (all but `first..first + 3`; `first` is 0 or 3) to `shared`'s
    /// and returns the varying fields of rays `range` in f64 and in f32, to write.
    pub fn fields_mut(
        &mut self,
        first: usize,
        shared: [f64; 6],
        range: Range<usize>,
    ) -> ([&mut [f64]; 3], [&mut [f32]; 3]) {
        assert!(range.end <= self.len && (first == 0 || first == 3));
        self.first = first;
        self.shared = shared;
        self.shared_f32 = shared.map(|x| x as f32);
        (
            self.wide.each_mut().map(|v| &mut v[range.clone()]),
            self.narrow.each_mut().map(|v| &mut v[range.clone()]),
        )
    }

    /// Ray `i` as a struct. Built in registers: assembled in an array at the varying fields'
    /// (dynamic) offsets, it would be stored field by field and reloaded as vectors at once,
    /// which store forwarding cannot serve: a stall per ray for scenes that write out every
    /// camera ray (such as the shadows cross-check scene).
    #[inline(always)]
    pub fn ray(&self, i: usize) -> Ray {
        assert!(i < self.len);
        let w = &self.wide;
        let varying = DVec3::new(w[0][i], w[1][i], w[2][i]);
        let s = &self.shared;
        if self.first == 3 {
            Ray::new(DVec3::new(s[0], s[1], s[2]), varying)
        } else {
            Ray::new(varying, DVec3::new(s[3], s[4], s[5]))
        }
    }

    /// Every ray as a struct, into `out` (cleared first).
    pub fn write_structs(&self, out: &mut Vec<Ray>) {
        out.clear();
        out.extend((0..self.len).map(|i| self.ray(i)));
    }

    /// Ray `i`'s direction in f32 (its lanes).
    #[inline(always)]
    pub fn dir_f32(&self, i: usize) -> [f32; 3] {
        let mut d = [self.shared_f32[3], self.shared_f32[4], self.shared_f32[5]];
        if self.first == 3 {
            d = [self.narrow[0][i], self.narrow[1][i], self.narrow[2][i]];
        }
        d
    }

    /// The f32 lanes of the [`CameraRays::PAD`] rays from ray `i` (the last ones may lie past
    /// the batch).
    #[inline(always)]
    pub fn lanes(&self, i: usize) -> PacketLanes<'_> {
        assert!(i < self.len);
        fn lanes(f: &[f32], i: usize) -> &[f32; CameraRays::PAD] {
            f[i..i + CameraRays::PAD].try_into().unwrap()
        }
        let v = &self.narrow;
        PacketLanes {
            first: self.first,
            varying: [lanes(&v[0], i), lanes(&v[1], i), lanes(&v[2], i)],
            shared: self.shared_f32,
        }
    }

    /// The f64 fields of every ray.
    pub fn wide(&self) -> WideFields<'_> {
        let w = &self.wide;
        WideFields {
            first: self.first,
            varying: [&w[0][..self.len], &w[1][..self.len], &w[2][..self.len]],
            shared: self.shared,
        }
    }

    /// Whether the f32 lanes are the f64 fields rounded (for tests: the writer's promise).
    pub fn consistent(&self) -> bool {
        let fields = (0..3).all(|j| {
            let pairs = self.wide[j][..self.len].iter().zip(&self.narrow[j]);
            pairs
                .into_iter()
                .all(|(&w, &n)| (w as f32).to_bits() == n.to_bits())
        });
        let shared =
            (0..6).all(|k| (self.shared[k] as f32).to_bits() == self.shared_f32[k].to_bits());
        fields && shared
    }

    /// `rays` as camera rays, if they are: all unbounded, with one origin or one direction
    /// (for tests and benchmarks; the renderer's come from `raygen.rs`).
    pub fn from_rays(rays: &[Ray]) -> Option<CameraRays> {
        let r0 = rays.first()?;
        let fields = |r: &Ray| -> [f64; 6] {
            let (o, d) = (r.origin, r.dir);
            [o.x, o.y, o.z, d.x, d.y, d.z]
        };
        let bits = |r: &Ray| fields(r).map(f64::to_bits);
        let all = |k: Range<usize>| {
            rays.iter()
                .all(|r| bits(r)[k.clone()] == bits(r0)[k.clone()])
        };
        if !rays.iter().all(|r| r.t_max == f64::INFINITY) {
            return None;
        }
        let first = if all(0..3) {
            3
        } else if all(3..6) {
            0
        } else {
            return None;
        };
        let shared = fields(r0);
        let mut c = CameraRays::default();
        c.set_len(rays.len());
        let (wide, narrow) = c.fields_mut(first, shared, 0..rays.len());
        for (i, r) in rays.iter().enumerate() {
            let f = fields(r);
            for j in 0..3 {
                wide[j][i] = f[first + j];
                narrow[j][i] = f[first + j] as f32;
            }
        }
        Some(c)
    }
}
