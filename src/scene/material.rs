//! Materials as glMaterial sets them: RGBA ambient, diffuse, specular and emission colours and a
//! shininess exponent. The diffuse alpha is the opacity (OpenGL's lit alpha).
//!
//! Defaults are OpenGL's (glMaterial, OpenGL 2.1 table 6.8): ambient (0.2, 0.2, 0.2, 1),
//! diffuse (0.8, 0.8, 0.8, 1), specular (0, 0, 0, 1), emission (0, 0, 0, 1), shininess 0.

use crate::base::error::Result;
use crate::scene::scene_file::MaterialFile;
use crate::scene::validate::Ctx;
use glam::DVec4;

#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub ambient: DVec4,
    pub diffuse: DVec4,
    pub specular: DVec4,
    pub emission: DVec4,
    pub shininess: f64,
    /// Index of the material used for back faces with two-sided lighting.
    pub back: Option<usize>,
}

/// Largest shininess accepted. OpenGL's fixed function allows [0, 128]; a reference renderer
/// is asked for more (the lighting tests go to 1000), and beyond 1e4 a highlight is narrower
/// than f64 can resolve usefully at unit scale.
pub const MAX_SHININESS: f64 = 1e4;
const _: () = assert!(MAX_SHININESS <= crate::base::power::MAX_SQUARING_EXPONENT);

impl Default for Material {
    fn default() -> Self {
        Material {
            name: "default".into(),
            ambient: DVec4::new(0.2, 0.2, 0.2, 1.0),
            diffuse: DVec4::new(0.8, 0.8, 0.8, 1.0),
            specular: DVec4::new(0.0, 0.0, 0.0, 1.0),
            emission: DVec4::new(0.0, 0.0, 0.0, 1.0),
            shininess: 0.0,
            back: None,
        }
    }
}

impl Material {
    /// From `[materials.NAME]`; `back` is resolved by the caller, who knows every name.
    pub fn from_file(name: &str, f: &MaterialFile, ctx: Ctx) -> Result<Material> {
        let d = Material::default();
        let key = |k: &str| format!("materials.{name}.{k}");
        Ok(Material {
            name: name.to_string(),
            ambient: ctx.color(&key("ambient"), f.ambient.as_ref(), d.ambient)?,
            diffuse: ctx.color(&key("diffuse"), f.diffuse.as_ref(), d.diffuse)?,
            specular: ctx.color(&key("specular"), f.specular.as_ref(), d.specular)?,
            emission: ctx.color(&key("emission"), f.emission.as_ref(), d.emission)?,
            shininess: ctx.in_range(
                &key("shininess"),
                f.shininess.unwrap_or(d.shininess),
                0.0,
                MAX_SHININESS,
            )?,
            back: None,
        })
    }

    /// The opacity: OpenGL's lit alpha is the diffuse material alpha.
    pub fn alpha(&self) -> f64 {
        self.diffuse.w
    }
}
