//! The shadow ray of a shaded point: where it starts and where it ends, the one rule the scalar
//! path, the shadow lanes (`shadow_lanes.rs`) and the one-pixel report all follow.

use crate::accel::ray::Ray;
use crate::scene::light::Light;
use crate::shade::lighting;
use glam::DVec3;

/// Shadow-ray origins move off the surface by this fraction of (1 + max |p|): 64 ulps of f32
/// (2^-18 vs 2^-24), so the f32 traversal of the ray cannot find the surface it leaves
/// (hard-cases A5; Mitsuba scales its offset the same way, with a larger 1500 ulps).
pub const SHADOW_OFFSET: f64 = 1.0 / (1u64 << 18) as f64;

/// The ray from the surface at `p` with geometric normal `ng` toward `light`, starting just off
/// the surface on the light's side; t in (0, 1] reaches a point light, t > 0 unbounded a
/// directional one. None when the light has no direction from `p`, or when the lit normal
/// `n_lit` (`shading::lit_normal`) faces away from it: n.l <= 0 leaves only the ambient term,
/// which shadows do not scale, so the ray's answer would never be read.
pub fn shadow_ray(p: DVec3, ng: DVec3, light: &Light, n_lit: Option<DVec3>) -> Option<Ray> {
    let (l, dist, _) = lighting::light_geometry(light, p)?;
    // `> 0` is false for NaN too, as the lighting model's gate.
    let faces_light = |n: DVec3| n.dot(l) > 0.0;
    if n_lit.is_some_and(|n| !faces_light(n)) {
        return None;
    }
    let side = if ng.dot(l) < 0.0 { -1.0 } else { 1.0 };
    let origin = p + side * SHADOW_OFFSET * (1.0 + p.abs().max_element()) * ng;
    Some(if dist.is_finite() {
        let target = p + l * dist;
        Ray {
            origin,
            dir: target - origin,
            t_max: 1.0,
        }
    } else {
        Ray::new(origin, l)
    })
}
