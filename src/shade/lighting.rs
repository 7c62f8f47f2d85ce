//! The lighting model of fixed-function OpenGL (OpenGL 2.1 specification, section 2.14.1),
//! evaluated in f64:
//!
//! ```text
//! colour = e + ga * ka
//!        + sum_i att_i * spot_i * (ka * Ia_i + kd * Id_i * max(n.l_i, 0) + f_i * ks * Is_i * S_i)
//! S_i = max(n.h, 0)^s,  h = normalize(l + v)      (Blinn 1977: the half vector)
//!     | max(r.v, 0)^s,  r = 2 (n.l) n - l         (Phong 1975: the reflection vector)
//! f_i = 1 if n.l > 0 else 0                        (no highlight from a light behind the surface)
//! alpha = kd.alpha
//! ```
//!
//! n is the unit normal, v the unit vector to the eye (a local viewer), l the unit vector to
//! the light. Products of colours are per channel. Why f64: a highlight x^s with s = 1000
//! multiplies the relative error of x by 1000, so f32's 6e-8 would become 6e-5, far outside the
//! 1e-6 this renderer promises (tests/lighting_by_hand.rs shows it).

use crate::base::power;
use crate::scene::light::{Light, LightColors};
use crate::scene::material::Material;
use crate::scene::modes::SpecularModel;
use glam::{DVec3, DVec4};

/// One light's three terms at a point, each already scaled by att * spot and the material.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightTerms {
    pub ambient: DVec3,
    pub diffuse: DVec3,
    pub specular: DVec3,
    /// att * spot, for reporting.
    pub scale: f64,
    /// n.l, for deciding whether a shadow ray is needed.
    pub n_dot_l: f64,
}

/// Direction to the light, distance (infinite for directional lights), and att * spot.
/// None when the light sits exactly at `p` (no direction is defined: hard-cases B4).
// Always inlined: in the per-sample light loop a call costs as much as the formula.
#[inline(always)]
pub fn light_geometry(light: &Light, p: DVec3) -> Option<(DVec3, f64, f64)> {
    match light {
        Light::Directional { to_light, .. } => Some((*to_light, f64::INFINITY, 1.0)),
        Light::Point {
            position,
            attenuation,
            ..
        } => {
            let (l, d) = toward(*position, p);
            (d > 0.0).then(|| (l, d, attenuation.factor(d)))
        }
        Light::Spot {
            position,
            attenuation,
            cone,
            ..
        } => {
            let (l, d) = toward(*position, p);
            (d > 0.0).then(|| (l, d, attenuation.factor(d) * cone.factor(l)))
        }
    }
}

/// The unit vector from `p` toward `position` and the distance d (l meaningful where d > 0).
/// l = (position - p) * (1 / d): one division, not three (glam's `normalize` has this form);
/// each component is within 2 ulps of the quotient `to / d`.
#[inline(always)]
pub fn toward(position: DVec3, p: DVec3) -> (DVec3, f64) {
    let to = position - p;
    let d = to.length();
    (to * (1.0 / d), d)
}

/// The terms of one light at point `p` with unit normal `n` and unit view vector `v`.
#[inline(always)]
pub fn light_terms(
    light: &Light,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    m: &Material,
    model: SpecularModel,
) -> LightTerms {
    let Some((l, _, scale)) = light_geometry(light, p) else {
        return LightTerms::default();
    };
    let LightColors {
        ambient,
        diffuse,
        specular,
    } = *light.colors();
    let n_dot_l = n.dot(l);
    let mut terms = LightTerms {
        ambient: scale * rgb(m.ambient) * rgb(ambient),
        scale,
        n_dot_l,
        ..Default::default()
    };
    if n_dot_l > 0.0 {
        terms.diffuse = scale * n_dot_l * rgb(m.diffuse) * rgb(diffuse);
        // The gate comes first, so a half vector of l = -v (zero length) is never formed
        // with n.l > 0 and n.v > 0; try_normalize covers the rest (hard-cases B2).
        let cos = match model {
            SpecularModel::Blinn => (l + v).try_normalize().map_or(0.0, |h| n.dot(h)),
            SpecularModel::Phong => (2.0 * n_dot_l * n - l).dot(v),
        };
        let s = power::pow(cos.max(0.0), m.shininess);
        terms.specular = scale * s * rgb(m.specular) * rgb(specular);
    }
    terms
}

/// The lit colour (RGB and the diffuse alpha). `visibility(i)` scales light i's diffuse and
/// specular terms (1 without shadows).
// The arguments are the equation's inputs, named as in the formula above.
#[allow(clippy::too_many_arguments)]
pub fn shade(
    lights: &[Light],
    global_ambient: DVec4,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    m: &Material,
    model: SpecularModel,
    visibility: impl Fn(usize) -> f64,
) -> DVec4 {
    let mut c = rgb(m.emission) + rgb(global_ambient) * rgb(m.ambient);
    for (i, light) in lights.iter().enumerate() {
        let t = light_terms(light, p, n, v, m, model);
        c += t.ambient;
        if t.diffuse != DVec3::ZERO || t.specular != DVec3::ZERO {
            c += visibility(i) * (t.diffuse + t.specular);
        }
    }
    c.extend(m.alpha())
}

fn rgb(c: DVec4) -> DVec3 {
    c.truncate()
}
