//! Lights as glLight sets them: RGBA ambient, diffuse and specular colours, a homogeneous
//! position (w = 1 a point or spot light, w = 0 a directional light whose vector points from
//! the scene toward the light), distance attenuation 1 / (a + b d + c d^2) and a spot cone.
//!
//! Defaults are OpenGL's for GL_LIGHT0 (OpenGL 2.1 table 6.9): ambient (0, 0, 0, 1), diffuse
//! and specular (1, 1, 1, 1), position (0, 0, 1, 0), attenuation (1, 0, 0), spot direction
//! (0, 0, -1), cutoff 180 (no cone), exponent 0.
//!
//! A light is given in world space, in camera space (it moves with the viewer, as a light set
//! while the model-view matrix is the identity) or in an object's space (it moves with that
//! object, as a light set after the object's modelling transform). All are resolved to world
//! space when the scene loads.

use crate::base::power;
use glam::{DVec3, DVec4};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    Point {
        position: DVec3,
        attenuation: Attenuation,
        colors: LightColors,
    },
    Spot {
        position: DVec3,
        attenuation: Attenuation,
        cone: SpotCone,
        colors: LightColors,
    },
    Directional {
        /// Unit vector from the scene toward the light.
        to_light: DVec3,
        colors: LightColors,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightColors {
    pub ambient: DVec4,
    pub diffuse: DVec4,
    pub specular: DVec4,
}

/// 1 / (a + b d + c d^2) (OpenGL 2.1 spec, section 2.14.1). Coefficients are non-negative and
/// not all zero (checked at load).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attenuation {
    pub a: f64,
    pub b: f64,
    pub c: f64,
}

impl Attenuation {
    pub const NONE: Attenuation = Attenuation {
        a: 1.0,
        b: 0.0,
        c: 0.0,
    };

    #[inline]
    pub fn factor(&self, d: f64) -> f64 {
        // Without attenuation the formula is exactly 1 for every finite d: skip its division.
        if *self == Attenuation::NONE {
            return 1.0;
        }
        1.0 / (self.a + self.b * d + self.c * d * d)
    }
}

/// A spot cone: the light reaches a point only inside the cone (inclusive at the cutoff, as
/// OpenGL: outside when (-l).s < cos(cutoff)), with falloff ((-l).s)^exponent inside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotCone {
    /// Unit axis in world space.
    pub direction: DVec3,
    pub cutoff_deg: f64,
    /// cos(cutoff) computed once in f64 (hard-cases B3).
    pub cos_cutoff: f64,
    pub exponent: f64,
}

impl SpotCone {
    /// The spot factor for unit `l` pointing from the surface to the light.
    #[inline]
    pub fn factor(&self, l: DVec3) -> f64 {
        let cos_phi = (-l).dot(self.direction);
        if cos_phi < self.cos_cutoff {
            0.0
        } else {
            power::pow(cos_phi.max(0.0), self.exponent)
        }
    }
}

impl Light {
    pub fn colors(&self) -> &LightColors {
        match self {
            Light::Point { colors, .. }
            | Light::Spot { colors, .. }
            | Light::Directional { colors, .. } => colors,
        }
    }

    pub fn kind_name(&self) -> &'static str {
        match self {
            Light::Point { .. } => "point",
            Light::Spot { .. } => "spot",
            Light::Directional { .. } => "directional",
        }
    }

    /// The world position in homogeneous coordinates (w = 0 for a directional light).
    pub fn homogeneous_position(&self) -> DVec4 {
        match self {
            Light::Point { position, .. } | Light::Spot { position, .. } => position.extend(1.0),
            Light::Directional { to_light, .. } => to_light.extend(0.0),
        }
    }
}
