//! The validated scene: parse (scene_file.rs), check and resolve every value, build the
//! geometry. After `Scene::load` nothing about the input can fail.
//!
//! Resolution fills in OpenGL's defaults, turns names into indices, puts every light and mesh
//! into world space, and records which features the scene uses so the renderer pays only for
//! those.

use crate::accel::analytic::AnalyticShape;
use crate::accel::bvh::BuildQuality;
use crate::accel::geometry::Geometry;
use crate::base::error::{Error, Result};
use crate::base::transform::Transform;
use crate::scene::camera::Camera;
use crate::scene::light::{Attenuation, Light, LightColors, SpotCone};
use crate::scene::material::Material;
use crate::scene::mesh::Mesh;
use crate::scene::modes::SamplerKind;
use crate::scene::modes::SpecularModel;
use crate::scene::modes::{BackFaces, ClampMode, ShadingMode};
use crate::scene::normals::NormalWeighting;
use crate::scene::object::{self, ShapeKind, WEIGHTING_NAMES};
use crate::scene::scene_file::{self, LightFile, RenderFile, SceneFile};
use crate::scene::validate::Ctx;
use glam::{DVec3, DVec4, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Largest spot exponent accepted (OpenGL allows [0, 128]); as for the shininess, beyond 1e4
/// the cone's falloff is narrower than f64 resolves usefully.
pub const MAX_SPOT_EXPONENT: f64 = 1e4;
const _: () = assert!(MAX_SPOT_EXPONENT <= crate::base::power::MAX_SQUARING_EXPONENT);

/// Extra EXR layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layer {
    Depth,
    GeometricNormal,
    ShadingNormal,
    Uv,
    ObjectId,
    TriangleId,
}

impl Layer {
    pub const NAMES: [(&'static str, Layer); 6] = [
        ("depth", Layer::Depth),
        ("normal", Layer::GeometricNormal),
        ("shading_normal", Layer::ShadingNormal),
        ("uv", Layer::Uv),
        ("object_id", Layer::ObjectId),
        ("triangle_id", Layer::TriangleId),
    ];
}

/// Render settings: the `[render]` table with defaults filled in.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub spp: u32,
    pub sampler: SamplerKind,
    pub shading: ShadingMode,
    pub specular: SpecularModel,
    pub shadows: bool,
    pub clamp: ClampMode,
    pub back_faces: BackFaces,
    pub global_ambient: DVec4,
    pub background: DVec4,
    pub seed: u64,
    /// Most surfaces a camera ray composites (translucency); the ray stops after this many and
    /// the background shows through what transmittance is left.
    pub max_depth: u32,
    pub layers: Vec<Layer>,
}

/// Default for `render.max_depth`.
pub const DEFAULT_MAX_DEPTH: u32 = 64;

#[derive(Clone, Debug)]
pub enum Body {
    /// A triangle mesh in world space; its triangles are primitives first_prim.. of the scene.
    Mesh { mesh: Mesh, first_prim: u32 },
    /// Analytic shape `index` of the geometry.
    Analytic { index: u32 },
}

#[derive(Clone, Debug)]
pub struct Object {
    pub name: String,
    pub shape: ShapeKind,
    pub shading: ShadingMode,
    pub material: usize,
    pub to_world: Transform,
    pub body: Body,
}

/// Which optional features the scene uses: the renderer skips the rest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Features {
    /// Some material has alpha < 1.
    pub translucency: bool,
    pub shadows: bool,
}

pub struct Scene {
    pub source: PathBuf,
    pub camera: Camera,
    pub settings: Settings,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub objects: Vec<Object>,
    pub geometry: Geometry,
    /// The object of every triangle primitive.
    pub triangle_object: Vec<u32>,
    /// The object of every analytic primitive.
    pub analytic_object: Vec<u32>,
    pub features: Features,
    /// Things the user should know that do not stop the render.
    pub warnings: Vec<String>,
}

impl Scene {
    /// Loads, validates and resolves a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        Scene::load_with(path, BuildQuality::default())
    }

    /// As `load`, with the BVH built at `quality` (which changes speed, never the image).
    pub fn load_with(path: &Path, quality: BuildQuality) -> Result<Scene> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(path, format!("cannot read the scene file: {e}")))?;
        let file = scene_file::parse(&text).map_err(|e| Error::input(path, e))?;
        resolve(file, path, quality)
    }

    /// As `load`, with the text given; `path` names the file in messages and is the base of
    /// relative paths.
    pub fn from_str(text: &str, path: &Path) -> Result<Scene> {
        let file = scene_file::parse(text).map_err(|e| Error::input(path, e))?;
        resolve(file, path, BuildQuality::default())
    }

    /// The object of primitive `prim`.
    pub fn object_of(&self, prim: u32) -> u32 {
        let n = self.triangle_object.len() as u32;
        if prim < n {
            self.triangle_object[prim as usize]
        } else {
            self.analytic_object[(prim - n) as usize]
        }
    }

    /// The material index lighting this side of `obj`.
    pub fn material_for(&self, obj: &Object, front: bool) -> usize {
        let m = obj.material;
        if !front && self.settings.back_faces == BackFaces::TwoSided {
            self.materials[m].back.unwrap_or(m)
        } else {
            m
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.triangle_object.len()
    }
}

fn resolve(file: SceneFile, path: &Path, quality: BuildQuality) -> Result<Scene> {
    let ctx = Ctx { file: path };
    let dir = path.parent().unwrap_or(Path::new("."));
    let camera = Camera::from_file(&file.camera, ctx)?;
    let (settings, weighting, crease) = settings_from(&file.render, ctx)?;

    // Materials: index 0 is OpenGL's default material, used by objects that name none.
    let mut materials = vec![Material::default()];
    let mut by_name: HashMap<String, usize> = HashMap::new();
    for (name, m) in &file.materials {
        by_name.insert(name.clone(), materials.len());
        materials.push(Material::from_file(name, m, ctx)?);
    }
    for (name, m) in &file.materials {
        if let Some(back) = &m.back {
            let idx = *by_name.get(back).ok_or_else(|| {
                ctx.err(
                    &format!("materials.{name}.back"),
                    format!("\"{back}\" is not a material of this scene"),
                )
            })?;
            materials[by_name[name]].back = Some(idx);
        }
    }

    let mut objects = Vec::new();
    let mut names: HashMap<String, Transform> = HashMap::new();
    let mut triangles: Vec<[Vec3; 3]> = Vec::new();
    let mut triangle_object = Vec::new();
    let mut analytic = Vec::new();
    let mut analytic_object = Vec::new();
    let mut warnings = Vec::new();
    for (i, f) in file.objects.iter().enumerate() {
        let mut src = object::load_object(f, i, dir, ctx, weighting, crease)?;
        warnings.append(&mut src.warnings);
        let name = f.name.clone().unwrap_or_else(|| format!("object{i}"));
        if names.insert(name.clone(), src.transform).is_some() {
            return Err(ctx.err(
                &format!("objects[{i}].name"),
                format!("\"{name}\" is used by another object: names are unique"),
            ));
        }
        let material = match &f.material {
            Some(m) => Some(*by_name.get(m).ok_or_else(|| {
                ctx.err(
                    &format!("objects[{i}].material"),
                    format!("\"{m}\" is not a material of this scene"),
                )
            })?),
            None => None,
        };
        let shading = src.shading.unwrap_or(settings.shading);
        if let Some(kind) = src.shape.analytic() {
            analytic_object.push(objects.len() as u32);
            objects.push(Object {
                name,
                shape: src.shape,
                shading,
                material: material.unwrap_or(0),
                to_world: src.transform,
                body: Body::Analytic {
                    index: analytic.len() as u32,
                },
            });
            analytic.push(AnalyticShape::new(kind, src.transform));
            continue;
        }
        let several = src.parts.len() > 1;
        for part in src.parts {
            for map in &part.unused_maps {
                warnings.push(format!(
                    "{}: {} names {}: texture and bump maps are not applied yet",
                    path.display(),
                    name,
                    map.display()
                ));
            }
            let part_material = match (material, part.material) {
                (Some(m), _) => m,
                (None, Some(m)) => {
                    materials.push(m);
                    materials.len() - 1
                }
                (None, None) => 0,
            };
            let what = format!("objects[{i}] ({name})");
            let mesh = object::to_world(&part.mesh, &src.transform, path, &what)?;
            let first_prim = triangles.len() as u32;
            triangles.try_reserve(mesh.triangle_count()).map_err(|_| {
                Error::input(
                    path,
                    format!(
                        "{what}: cannot allocate the accelerator's table of {} triangles: \
                             not enough memory",
                        triangles.len() + mesh.triangle_count()
                    ),
                )
            })?;
            triangles.extend(object::triangles(&mesh));
            triangle_object.extend(std::iter::repeat_n(
                objects.len() as u32,
                mesh.triangle_count(),
            ));
            objects.push(Object {
                name: if several {
                    format!("{name}/{}", part.name)
                } else {
                    name.clone()
                },
                shape: src.shape,
                shading,
                material: part_material,
                to_world: src.transform,
                body: Body::Mesh { mesh, first_prim },
            });
        }
    }
    if triangles.len() + analytic.len() >= u32::MAX as usize {
        return Err(Error::input(path, "too many primitives: at most 2^32 - 2"));
    }

    let lights = file
        .lights
        .iter()
        .enumerate()
        .map(|(i, l)| light_from(l, i, ctx, &camera, &names))
        .collect::<Result<Vec<_>>>()?;

    let geometry = Geometry::new(&triangles, analytic, quality)
        .map_err(|e| Error::runtime(Some(path), format!("building the BVH failed: {e}")))?;
    let features = Features {
        translucency: materials.iter().any(|m| m.alpha() < 1.0),
        shadows: settings.shadows && !lights.is_empty(),
    };
    Ok(Scene {
        source: path.to_path_buf(),
        camera,
        settings,
        materials,
        lights,
        objects,
        geometry,
        triangle_object,
        analytic_object,
        features,
        warnings,
    })
}

fn settings_from(r: &RenderFile, ctx: Ctx) -> Result<(Settings, NormalWeighting, Option<f64>)> {
    let sampler_default = if r.spp.unwrap_or(1) == 1 {
        SamplerKind::Center
    } else {
        SamplerKind::Jittered
    };
    let sampler = ctx.choice(
        "render.sampler",
        r.sampler.as_deref(),
        &SamplerKind::NAMES,
        sampler_default,
    )?;
    let spp = r.spp.unwrap_or(1);
    sampler
        .check_spp(spp)
        .map_err(|e| ctx.err("render.spp", e))?;
    ctx.choice("render.filter", r.filter.as_deref(), &[("box", ())], ())?;
    let layers = r
        .layers
        .iter()
        .flatten()
        .enumerate()
        .map(|(i, name)| {
            ctx.choice(
                &format!("render.layers[{i}]"),
                Some(name),
                &Layer::NAMES,
                Layer::Depth,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let settings = Settings {
        spp,
        sampler,
        shading: ctx.choice(
            "render.shading",
            r.shading.as_deref(),
            &ShadingMode::NAMES,
            ShadingMode::Phong,
        )?,
        specular: ctx.choice(
            "render.specular",
            r.specular.as_deref(),
            &[
                ("blinn", SpecularModel::Blinn),
                ("phong", SpecularModel::Phong),
            ],
            SpecularModel::Blinn,
        )?,
        shadows: r.shadows.unwrap_or(false),
        clamp: ctx.choice(
            "render.clamp",
            r.clamp.as_deref(),
            &ClampMode::NAMES,
            ClampMode::Output,
        )?,
        back_faces: ctx.choice(
            "render.back_faces",
            r.back_faces.as_deref(),
            &BackFaces::NAMES,
            BackFaces::OneSided,
        )?,
        global_ambient: ctx.color(
            "render.global_ambient",
            r.global_ambient.as_ref(),
            DVec4::new(0.2, 0.2, 0.2, 1.0),
        )?,
        background: ctx.color("render.background", r.background.as_ref(), DVec4::ZERO)?,
        seed: r.seed.unwrap_or(0),
        max_depth: match r.max_depth {
            Some(0) => return Err(ctx.err("render.max_depth", "0: must be at least 1")),
            Some(d) => d,
            None => DEFAULT_MAX_DEPTH,
        },
        layers,
    };
    let weighting = ctx.choice(
        "render.normal_weighting",
        r.normal_weighting.as_deref(),
        &WEIGHTING_NAMES,
        NormalWeighting::Uniform,
    )?;
    let crease = r
        .crease_deg
        .map(|c| ctx.in_range("render.crease_deg", c, 0.0, 180.0))
        .transpose()?;
    Ok((settings, weighting, crease))
}

/// A light in world space. `space` says which frame `position` and `spot_direction` are in.
fn light_from(
    l: &LightFile,
    i: usize,
    ctx: Ctx,
    camera: &Camera,
    objects: &HashMap<String, Transform>,
) -> Result<Light> {
    let key = |k: &str| format!("lights[{i}].{k}");
    let space = l.space.as_deref().unwrap_or("world");
    let frame = match space {
        "world" => Transform::IDENTITY,
        "camera" => Transform::from_matrix(camera.world_from_camera()),
        s => match s.strip_prefix("object:") {
            Some(name) => *objects.get(name).ok_or_else(|| {
                ctx.err(
                    &key("space"),
                    format!("\"{s}\": no object is named \"{name}\""),
                )
            })?,
            None => {
                return Err(ctx.err(
                    &key("space"),
                    format!("\"{s}\" is not one of \"world\", \"camera\", \"object:NAME\""),
                ));
            }
        },
    };
    let pos = l.position.unwrap_or([0.0, 0.0, 1.0, 0.0]);
    for (c, x) in pos.iter().enumerate() {
        ctx.finite(&format!("{}[{c}]", key("position")), *x)?;
    }
    let colors = LightColors {
        ambient: ctx.color(
            &key("ambient"),
            l.ambient.as_ref(),
            DVec4::new(0.0, 0.0, 0.0, 1.0),
        )?,
        diffuse: ctx.color(&key("diffuse"), l.diffuse.as_ref(), DVec4::ONE)?,
        specular: ctx.color(&key("specular"), l.specular.as_ref(), DVec4::ONE)?,
    };
    let [a, b, c] = l.attenuation.unwrap_or([1.0, 0.0, 0.0]);
    for (k, x) in [a, b, c].into_iter().enumerate() {
        ctx.finite(&format!("{}[{k}]", key("attenuation")), x)?;
        if x < 0.0 {
            return Err(ctx.err(
                &format!("{}[{k}]", key("attenuation")),
                format!("{x}: must be >= 0"),
            ));
        }
    }
    if a == 0.0 && b == 0.0 && c == 0.0 {
        return Err(ctx.err(
            &key("attenuation"),
            "[0, 0, 0]: the coefficients must not all be 0",
        ));
    }
    let attenuation = Attenuation { a, b, c };
    let cutoff = ctx.finite(&key("spot_cutoff_deg"), l.spot_cutoff_deg.unwrap_or(180.0))?;
    if !((0.0..=90.0).contains(&cutoff) || cutoff == 180.0) {
        return Err(ctx.err(
            &key("spot_cutoff_deg"),
            format!("{cutoff}: must be in [0, 90] or exactly 180"),
        ));
    }
    let exponent = ctx.in_range(
        &key("spot_exponent"),
        l.spot_exponent.unwrap_or(0.0),
        0.0,
        MAX_SPOT_EXPONENT,
    )?;
    let w = pos[3];
    if w == 0.0 {
        if cutoff != 180.0 {
            return Err(ctx.err(
                &key("spot_cutoff_deg"),
                "a directional light (w = 0) has no cone: use w = 1 for a spot light",
            ));
        }
        let to_light = frame.vector(DVec3::new(pos[0], pos[1], pos[2]));
        let to_light = to_light.try_normalize().ok_or_else(|| {
            ctx.err(
                &key("position"),
                "a directional light needs a non-zero direction",
            )
        })?;
        return Ok(Light::Directional { to_light, colors });
    }
    // glLight divides a position by w (a homogeneous point).
    let position = frame.point(DVec3::new(pos[0], pos[1], pos[2]) / w);
    if cutoff == 180.0 {
        return Ok(Light::Point {
            position,
            attenuation,
            colors,
        });
    }
    let dir = ctx.finite3(
        &key("spot_direction"),
        l.spot_direction.unwrap_or([0.0, 0.0, -1.0]),
    )?;
    let direction = frame
        .vector(dir)
        .try_normalize()
        .ok_or_else(|| ctx.err(&key("spot_direction"), "must not be the zero vector"))?;
    Ok(Light::Spot {
        position,
        attenuation,
        cone: SpotCone {
            direction,
            cutoff_deg: cutoff,
            cos_cutoff: cos_deg(cutoff),
            exponent,
        },
        colors,
    })
}

/// cos of an angle in degrees in [0, 90], accurate to an ulp of the result: beyond 45 degrees
/// it is computed as sin(90 - x), so cos(90) is exactly 0 and the inclusive cutoff test holds
/// for a direction exactly perpendicular to the axis (hard-cases B3; cos(90 deg in radians)
/// is 6e-17 in f64).
pub fn cos_deg(x: f64) -> f64 {
    if x <= 45.0 {
        x.to_radians().cos()
    } else {
        (90.0 - x).to_radians().sin()
    }
}
