//! The camera: gluLookAt's eye / target / up with gluPerspective's vertical field of view, or an
//! orthographic view of a given height.
//!
//! Raster convention (Heckbert, "What are the coordinates of a pixel?", 1990): pixel (i, j)
//! covers the continuous raster square [i, i+1) x [j, j+1); its centre is (i + 0.5, j + 0.5);
//! column 0 is the left edge, row 0 the top. Camera space is OpenGL's eye space: the camera
//! looks down -w, u points right and v up (u, v, w right-handed).
//!
//! Ray directions are not normalised: their -w component is 1, so the ray parameter t of a hit
//! is its eye-space depth (the depth layer) for both projections.

use crate::accel::ray::Ray;
use crate::base::error::Result;
use crate::scene::object::MAX_COORD;
use crate::scene::scene_file::CameraFile;
use crate::scene::validate::Ctx;
use glam::{DMat4, DVec3, DVec4};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Projection {
    Perspective,
    Orthographic,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub projection: Projection,
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub fov_y_deg: f64,
    pub view_height: f64,
    pub width: u32,
    pub height: u32,
    /// Right, up and backward unit vectors of camera space, in world space.
    pub u: DVec3,
    pub v: DVec3,
    pub w: DVec3,
    /// Half the image plane's height at distance 1 (perspective: tan(fov_y / 2)) or in world
    /// units (orthographic: view_height / 2).
    half_height: f64,
}

/// Largest image side accepted: keeps pixel indices and counts far inside u32.
pub const MAX_IMAGE_SIDE: u32 = 1 << 15;

/// Smallest and largest magnitude of `up`'s largest component, and the smallest of `target -
/// eye`'s: within these their squared lengths neither underflow nor overflow f64, so their
/// directions are defined (sqrt(f64::MIN_POSITIVE) = 1.5e-154, sqrt(f64::MAX) = 1.3e154).
const VECTOR_MIN: f64 = 1e-150;
const VECTOR_MAX: f64 = 1e150;

/// Eye, target and up closer to parallel than this (sine of the angle between unit vectors)
/// are rejected: the basis would be dominated by rounding.
const PARALLEL_SINE: f64 = 1e-9;

impl Camera {
    // The arguments are gluLookAt's and gluPerspective's, in their order.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        projection: Projection,
        eye: DVec3,
        target: DVec3,
        up: DVec3,
        fov_y_deg: f64,
        view_height: f64,
        width: u32,
        height: u32,
    ) -> std::result::Result<Camera, (&'static str, String)> {
        // Camera rays start at the eye and meet the f32 geometry, whose coordinates are
        // bounded the same way.
        let max_coord = f64::from(MAX_COORD);
        for (key, p) in [("eye", eye), ("target", target)] {
            if p.abs().max_element() > max_coord {
                return Err((
                    key,
                    format!(
                        "{}: coordinates beyond the range the renderer supports: each must be \
                         within +-{max_coord:e}, as world coordinates of geometry",
                        vec3(p)
                    ),
                ));
            }
        }
        let view = target - eye;
        if view == DVec3::ZERO {
            return Err(("target", "must differ from eye".into()));
        }
        if view.abs().max_element() < VECTOR_MIN {
            return Err((
                "target",
                format!(
                    "is {:e} from eye: too close to give a view direction; they must be at \
                     least {VECTOR_MIN:e} apart",
                    view.abs().max_element()
                ),
            ));
        }
        if up == DVec3::ZERO {
            return Err(("up", "must not be the zero vector".into()));
        }
        let up_max = up.abs().max_element();
        if !(VECTOR_MIN..=VECTOR_MAX).contains(&up_max) {
            return Err((
                "up",
                format!(
                    "{}: its largest component must be within [{VECTOR_MIN:e}, \
                     {VECTOR_MAX:e}] in magnitude (only its direction counts; beyond, its \
                     length under- or overflows)",
                    vec3(up)
                ),
            ));
        }
        let w = (-view).normalize();
        let side = up.normalize().cross(w);
        if side.length() < PARALLEL_SINE {
            return Err((
                "up",
                "must not be parallel to the view direction target - eye".into(),
            ));
        }
        let u = side.normalize();
        let v = w.cross(u);
        if !(fov_y_deg > 0.0 && fov_y_deg < 180.0) {
            return Err(("fov_y_deg", format!("{fov_y_deg}: must be in (0, 180)")));
        }
        if view_height.is_nan() || view_height <= 0.0 {
            return Err(("view_height", format!("{view_height}: must be > 0")));
        }
        for (key, n) in [("width", width), ("height", height)] {
            if n == 0 || n > MAX_IMAGE_SIDE {
                return Err((key, format!("{n}: must be in [1, {MAX_IMAGE_SIDE}]")));
            }
        }
        let half_height = match projection {
            Projection::Perspective => (0.5 * fov_y_deg.to_radians()).tan(),
            Projection::Orthographic => 0.5 * view_height,
        };
        Ok(Camera {
            projection,
            eye,
            target,
            up,
            fov_y_deg,
            view_height,
            width,
            height,
            u,
            v,
            w,
            half_height,
        })
    }

    /// From the `[camera]` table; defaults are documented in scenes/README.md.
    pub fn from_file(f: &CameraFile, ctx: Ctx) -> Result<Camera> {
        let projection = ctx.choice(
            "camera.projection",
            f.projection.as_deref(),
            &[
                ("perspective", Projection::Perspective),
                ("orthographic", Projection::Orthographic),
            ],
            Projection::Perspective,
        )?;
        let eye = ctx.finite3("camera.eye", f.eye.unwrap_or([0.0, 0.0, 5.0]))?;
        let target = ctx.finite3("camera.target", f.target.unwrap_or([0.0; 3]))?;
        let up = ctx.finite3("camera.up", f.up.unwrap_or([0.0, 1.0, 0.0]))?;
        let fov = ctx.finite("camera.fov_y_deg", f.fov_y_deg.unwrap_or(40.0))?;
        let vh = ctx.finite("camera.view_height", f.view_height.unwrap_or(2.0))?;
        Camera::new(
            projection,
            eye,
            target,
            up,
            fov,
            vh,
            f.width.unwrap_or(512),
            f.height.unwrap_or(512),
        )
        .map_err(|(key, msg)| ctx.err(&format!("camera.{key}"), msg))
    }

    /// The same camera at another resolution (the command line's --width / --height).
    pub fn with_size(&self, width: u32, height: u32) -> std::result::Result<Camera, String> {
        Camera::new(
            self.projection,
            self.eye,
            self.target,
            self.up,
            self.fov_y_deg,
            self.view_height,
            width,
            height,
        )
        .map_err(|(key, msg)| format!("{key} {msg}"))
    }

    pub fn aspect(&self) -> f64 {
        self.width as f64 / self.height as f64
    }

    /// Half the image plane's height (see the field), for `raygen.rs`, which repeats
    /// [`Camera::ray`]'s arithmetic in SIMD lanes.
    pub fn half_height(&self) -> f64 {
        self.half_height
    }

    /// The camera ray through continuous raster position (x, y) (see the module doc).
    pub fn ray(&self, x: f64, y: f64) -> Ray {
        // Normalised device coordinates in [-1, 1], +y up.
        let ndc_x = 2.0 * x / self.width as f64 - 1.0;
        let ndc_y = 1.0 - 2.0 * y / self.height as f64;
        let sx = ndc_x * self.half_height * self.aspect();
        let sy = ndc_y * self.half_height;
        match self.projection {
            Projection::Perspective => Ray::new(self.eye, sx * self.u + sy * self.v - self.w),
            Projection::Orthographic => Ray::new(self.eye + sx * self.u + sy * self.v, -self.w),
        }
    }

    /// world_from_camera: columns u, v, w and the eye (the inverse of gluLookAt's matrix).
    pub fn world_from_camera(&self) -> DMat4 {
        DMat4::from_cols(
            self.u.extend(0.0),
            self.v.extend(0.0),
            self.w.extend(0.0),
            DVec4::new(self.eye.x, self.eye.y, self.eye.z, 1.0),
        )
    }
}

/// A vector as the scene file writes it; very large or small components in exponent form.
fn vec3(v: DVec3) -> String {
    let c = |x: f64| match x.abs() {
        a if a != 0.0 && !(1e-4..1e6).contains(&a) => format!("{x:e}"),
        _ => format!("{x}"),
    };
    format!("[{}, {}, {}]", c(v.x), c(v.y), c(v.z))
}
