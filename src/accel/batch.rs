//! A batch of rays in either of its two forms: `Ray` structs (shadow and continuation rays) or
//! camera rays in lanes (`camera_rays.rs`). The integrator hands batches to the accelerator in
//! this form, and the accelerator reads each form the way it is stored.

use crate::accel::camera_rays::CameraRays;
use crate::accel::ray::Ray;
use std::ops::Range;

/// Camera rays [`Rays::with_structs`] writes out at a time: one packet's, on the stack.
const STRUCT_RUN: usize = 16;

/// A batch of rays, as the integrator and the accelerator take it: `Ray` structs, or camera
/// rays in lanes as `raygen.rs` makes them (their fields are the structs' fields, bit for bit).
#[derive(Clone, Copy, Debug)]
pub enum Rays<'a> {
    Structs(&'a [Ray]),
    Camera(&'a CameraRays),
}

impl Rays<'_> {
    pub fn len(&self) -> usize {
        match self {
            Rays::Structs(r) => r.len(),
            Rays::Camera(c) => c.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Ray `i`.
    #[inline(always)]
    pub fn get(&self, i: usize) -> Ray {
        match self {
            Rays::Structs(r) => r[i],
            Rays::Camera(c) => c.ray(i),
        }
    }

    /// `f` of ray `i`, read in place where it is a struct (no copy).
    #[inline(always)]
    pub fn with_ray<R>(&self, i: usize, f: impl FnOnce(&Ray) -> R) -> R {
        match self {
            Rays::Structs(r) => f(&r[i]),
            Rays::Camera(c) => f(&c.ray(i)),
        }
    }

    /// `f` of rays `range` as structs (camera rays written out on the stack, in runs of 16).
    pub fn with_structs(&self, range: Range<usize>, mut f: impl FnMut(usize, &[Ray])) {
        match self {
            Rays::Structs(r) => f(range.start, &r[range]),
            Rays::Camera(c) => {
                for start in range.clone().step_by(STRUCT_RUN) {
                    let end = (start + STRUCT_RUN).min(range.end);
                    let rays: smallvec::SmallVec<[Ray; STRUCT_RUN]> =
                        (start..end).map(|i| c.ray(i)).collect();
                    f(start, &rays);
                }
            }
        }
    }
}
