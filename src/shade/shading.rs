//! Shading modes: which normal, point and view vector enter the lighting model, and how often
//! it is evaluated (the course: flat, Gouraud and Phong shading).
//!
//! - `Flat`: once per triangle with its face normal, at the centroid, with v from the centroid
//!   to the eye: the whole triangle has one colour (glShadeModel(GL_FLAT)).
//! - `Faceted`: the face normal with p and v of each sample (Mitsuba's `face_normals`).
//! - `Gouraud`: the model at the three corners with their vertex normals; the colours are
//!   interpolated with the hit's barycentric weights. A ray caster's barycentric weights of the
//!   3D hit point are exactly a GPU's perspective-correct interpolation weights (both are the
//!   weights of the point on the triangle), which tests/shading_modes.rs checks.
//! - `Phong`: the vertex normals interpolated, renormalised, and the model evaluated at the
//!   sample.
//!
//! Analytic shapes have no triangles: they are shaded per sample with their exact normal in
//! every mode, which is what each mode converges to.
//!
//! Back faces (the ray meets the side opposite the geometric normal): `OneSided` lights them with
//! the front material and the unflipped normals (OpenGL's default: GL_LIGHT_MODEL_TWO_SIDE off,
//! no culling); `TwoSided` flips every normal toward the viewer and uses the back material when
//! there is one (GL_LIGHT_MODEL_TWO_SIDE on); `Cull` ignores back-facing hits (GL_CULL_FACE).
//!
//! Clamping: `Lit` clamps every evaluation of the lighting model to [0, 1] (fixed-function
//! OpenGL clamps lit vertex colours before interpolation); `Output` clamps the fragment colour
//! when it is written, before blending and sample averaging (the course's shaders: unclamped
//! colours are interpolated and the fixed-point framebuffer clamps); `None` keeps HDR values.

use crate::scene::modes::{BackFaces, ClampMode, ShadingMode, SpecularModel};
use crate::scene::resolved::Scene;
use crate::shade::lighting;
use crate::shade::surface::Surface;
use glam::{DVec3, DVec4};

pub fn clamp01(c: DVec4) -> DVec4 {
    c.clamp(DVec4::ZERO, DVec4::ONE)
}

/// The normal that lights this side of the surface: flipped toward the viewer for a back face
/// with two-sided lighting.
pub fn oriented(scene: &Scene, s: &Surface, n: DVec3) -> DVec3 {
    if !s.front && scene.settings.back_faces == BackFaces::TwoSided {
        -n
    } else {
        n
    }
}

/// Where the lighting model is evaluated for a surface, and with which normal (before
/// [`oriented`]): the shading modes' one rule, which the fragment colour, the shadow rays and
/// the one-pixel report follow. (The lanes, `shade_lanes.rs`, take only the modes lit at the
/// sample, and `shade_lanes::eligible` keeps the others away from them.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LitAt {
    /// Once, at `p` with normal `n`: flat shading at the centroid with the face normal
    /// (`at_sample` false); faceted at the sample with the face normal; Phong shading and
    /// analytic shapes at the sample with the shading normal.
    Point { p: DVec3, n: DVec3, at_sample: bool },
    /// At the three corners with their vertex normals, the colours then interpolated with the
    /// hit's barycentric weights (Gouraud).
    Corners { p: [DVec3; 3], n: [DVec3; 3] },
}

/// The rule of [`LitAt`] for surface `s`.
pub fn lit_at(scene: &Scene, s: &Surface) -> LitAt {
    let obj = &scene.objects[s.object as usize];
    match (s.corners, obj.shading) {
        (Some(c), ShadingMode::Flat) => LitAt::Point {
            p: (c.p[0] + c.p[1] + c.p[2]) / 3.0,
            n: s.ng,
            at_sample: false,
        },
        (Some(c), ShadingMode::Gouraud) => LitAt::Corners { p: c.p, n: c.n },
        (Some(_), ShadingMode::Faceted) => LitAt::Point {
            p: s.p,
            n: s.ng,
            at_sample: true,
        },
        _ => LitAt::Point {
            p: s.p,
            n: s.ns,
            at_sample: true,
        },
    }
}

/// The normal the lighting model receives at the sample itself (oriented), or None when the
/// model is evaluated elsewhere (flat: the centroid; Gouraud: the corners). Where it exists,
/// a light with n.l <= 0 adds no diffuse or specular term, so its shadow factor is never read.
pub fn lit_normal(scene: &Scene, s: &Surface) -> Option<DVec3> {
    match lit_at(scene, s) {
        LitAt::Point {
            n, at_sample: true, ..
        } => Some(oriented(scene, s, n)),
        _ => None,
    }
}

/// The view vector toward the eye from `p`; `n` where the eye is at `p` itself.
pub fn view(scene: &Scene, p: DVec3, n: DVec3) -> DVec3 {
    (scene.camera.eye - p).try_normalize().unwrap_or(n)
}

/// The fragment colour of surface `s`, before `Output` clamping. `visibility(i)` is light i's
/// shadow factor at the sample.
pub fn fragment(scene: &Scene, s: &Surface, visibility: &dyn Fn(usize) -> f64) -> DVec4 {
    let obj = &scene.objects[s.object as usize];
    let mat = &scene.materials[scene.material_for(obj, s.front)];
    let settings = &scene.settings;
    let model: SpecularModel = settings.specular;
    let lit = |p: DVec3, n: DVec3| {
        let c = lighting::shade(
            &scene.lights,
            settings.global_ambient,
            p,
            oriented(scene, s, n),
            view(scene, p, n),
            mat,
            model,
            visibility,
        );
        if settings.clamp == ClampMode::Lit {
            clamp01(c)
        } else {
            c
        }
    };
    match lit_at(scene, s) {
        LitAt::Point { p, n, .. } => lit(p, n),
        LitAt::Corners { p, n } => {
            let k = [0, 1, 2].map(|i| lit(p[i], n[i]));
            s.bary.x * k[0] + s.bary.y * k[1] + s.bary.z * k[2]
        }
    }
}
