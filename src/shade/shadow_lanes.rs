//! The shadow rays of sixteen shaded lanes at once: [`shadow::shadow_ray`] over the
//! f64 lanes of [`crate::base::wide`], with the same operations in the same order, so every ray has
//! the scalar function's bits. The scalar function stays the definition and the oracle:
//! tests/lanes_equal_scalar.rs compares the rays of every lane with it.
//!
//! Why: one shadow ray costs a square root and three divisions (the unit vector to a point
//! light) and a dozen dependent products; one lane at a time that is a visible share of a
//! render with shadows, in the same lanes it is a few instructions per ray.
//!
//! [`shadow::shadow_ray`]: crate::shade::shadow::shadow_ray

use crate::base::wide::{Arrays, F, Lanes, M, N, V3};
use crate::scene::light::Light;
use crate::scene::modes::{BackFaces, ShadingMode};
use crate::scene::resolved::Scene;
use crate::shade::shade_lanes::{ShadingKernel, SurfaceLanes};
use crate::shade::shadow::SHADOW_OFFSET;

/// The shadow rays toward one light of the lanes of a [`SurfaceLanes`]: lane `k` casts a ray
/// when bit `k` of `cast` is set, from `origin` along `dir` up to `t_max`.
pub struct ShadowLanes {
    pub cast: u32,
    pub origin: V3,
    pub dir: V3,
    pub t_max: F,
}

/// The rays `shadow::shadow_ray(p, ng, light, Some(lit normal))` gives the first
/// `s.len` lanes of `s`; lanes that are culled back faces (`cull`) cast none.
pub fn shadow_rays(
    kernel: ShadingKernel,
    scene: &Scene,
    s: &SurfaceLanes,
    light: &Light,
    cull: bool,
) -> ShadowLanes {
    match kernel {
        // SAFETY: the CPU has the entry point's features (`ShadingKernel::available`, checked
        // when the kernel was chosen: `Scene::set_shading_kernel`).
        #[cfg(target_arch = "x86_64")]
        ShadingKernel::Avx512 => unsafe { x86::rays_avx512(scene, s, light, cull) },
        #[cfg(target_arch = "x86_64")]
        ShadingKernel::Avx2 => unsafe { x86::rays_avx2(scene, s, light, cull) },
        _ => rays::<Arrays>(scene, s, light, cull),
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx2")]
    pub(super) fn rays_avx2(
        scene: &Scene,
        s: &SurfaceLanes,
        light: &Light,
        cull: bool,
    ) -> ShadowLanes {
        rays::<Arrays>(scene, s, light, cull)
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub(super) fn rays_avx512(
        scene: &Scene,
        s: &SurfaceLanes,
        light: &Light,
        cull: bool,
    ) -> ShadowLanes {
        rays::<crate::base::wide::Avx512>(scene, s, light, cull)
    }
}

/// [`shadow_rays`]' body, compiled into each entry point.
#[inline(always)]
fn rays<L: Lanes>(scene: &Scene, s: &SurfaceLanes, light: &Light, cull: bool) -> ShadowLanes {
    let zero = F::<L>::splat(0.0);
    let (p, ng, ns, front): (V3<L>, V3<L>, V3<L>, M<L>) =
        (s.p.to(), s.ng.to(), s.ns.to(), M::from_bits(s.front));
    // The lit normal (`shading::lit_normal`): the face normal for faceted objects, the
    // interpolated one otherwise, flipped on back faces of two-sided lighting.
    let faceted_of = |k: usize| scene.objects[s.object[k] as usize].shading == ShadingMode::Faceted;
    // Usually every lane is on one object: one lookup.
    let faceted = if s.object.iter().all(|&o| o == s.object[0]) {
        M::splat(faceted_of(0))
    } else {
        let mut m = M::splat(false);
        for k in 0..N {
            m.set(k, faceted_of(k));
        }
        m
    };
    let lanes = s.valid();
    let present = if cull { front.bits() & lanes } else { lanes };
    let n = V3::select(faceted, ng, ns);
    let flip = front
        .inv()
        .and(M::splat(scene.settings.back_faces == BackFaces::TwoSided));
    let n = V3::select(flip, -n, n);

    // `lighting::light_geometry`: the unit vector to the light and its distance, in the
    // lanes where the light is not at the point.
    let (l, dist, ok) = match light {
        Light::Directional { to_light, .. } => (
            V3::splat(*to_light),
            F::splat(f64::INFINITY),
            M::splat(true),
        ),
        Light::Point { position, .. } | Light::Spot { position, .. } => {
            crate::shade::shade_lanes::toward(*position, p)
        }
    };
    // `shadow_ray`: only where the lit normal faces the light (`> 0`, false for NaN).
    let cast = ok.and(n.dot(l).gt(zero));
    let side = F::select(ng.dot(l).lt(zero), F::splat(-1.0), F::splat(1.0));
    let (ax, ay, az) = (p.x.abs(), p.y.abs(), p.z.abs());
    // DVec3::max_element: max(max(x, y), z) with `if a > b { a } else { b }`.
    let m = ax.gt_or(ay).gt_or(az);
    let scale = (side * F::splat(SHADOW_OFFSET)) * (F::splat(1.0) + m);
    let origin = p + V3::new(scale * ng.x, scale * ng.y, scale * ng.z);
    // `dist.is_finite()`: a distance is at least 0, infinite or NaN, so `< inf` is the same
    // test, and a vector compare (LLVM's `is_finite` ran lane by lane in integer registers).
    let finite = dist.lt(F::splat(f64::INFINITY));
    let target = p + V3::new(l.x * dist, l.y * dist, l.z * dist);
    let dir = V3::select(finite, target - origin, l);
    let t_max = F::select(finite, F::splat(1.0), F::splat(f64::INFINITY));
    ShadowLanes {
        cast: cast.bits() & present,
        origin: origin.to(),
        dir: dir.to(),
        t_max: t_max.to(),
    }
}

impl ShadowLanes {
    /// Lane `k`'s ray (whether or not it casts one).
    pub fn ray(&self, k: usize) -> crate::accel::ray::Ray {
        crate::accel::ray::Ray {
            origin: self.origin.lane(k),
            dir: self.dir.lane(k),
            t_max: self.t_max.0[k],
        }
    }
}
