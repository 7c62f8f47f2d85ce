//! Objects: a shape (an analytic primitive, a tessellated built-in or an OBJ mesh), a transform,
//! a material and a shading mode.
//!
//! The transform is scale, then rotate (about an axis, degrees, counter-clockwise looking down
//! the axis), then translate: p_world = T R S p_object. Meshes are transformed to world space
//! once at load, positions in f64 rounded to f32, normals by the inverse transpose and
//! renormalised; a mirroring transform reverses the winding so the front stays the front.

use crate::accel::analytic::AnalyticKind;
use crate::base::error::{Error, Result};
use crate::base::memory;
use crate::base::transform::Transform;
use crate::scene::mesh::Mesh;
use crate::scene::modes::ShadingMode;
use crate::scene::normals::{NormalWeighting, compute_vertex_normals};
use crate::scene::scene_file::ObjectFile;
use crate::scene::validate::Ctx;
use crate::scene::{obj, shapes, teapot};
use glam::{DVec3, Vec3};
use std::path::Path;

/// The built-in shapes and OBJ meshes, as named in scene files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeKind {
    Sphere,
    Plane,
    Disk,
    Mesh,
    TessSphere,
    Cylinder,
    Box,
    Torus,
    Teapot,
}

impl ShapeKind {
    pub const NAMES: [(&'static str, ShapeKind); 9] = [
        ("sphere", ShapeKind::Sphere),
        ("plane", ShapeKind::Plane),
        ("disk", ShapeKind::Disk),
        ("mesh", ShapeKind::Mesh),
        ("tess_sphere", ShapeKind::TessSphere),
        ("cylinder", ShapeKind::Cylinder),
        ("box", ShapeKind::Box),
        ("torus", ShapeKind::Torus),
        ("teapot", ShapeKind::Teapot),
    ];

    pub fn analytic(self) -> Option<AnalyticKind> {
        match self {
            ShapeKind::Sphere => Some(AnalyticKind::Sphere),
            ShapeKind::Plane => Some(AnalyticKind::Plane),
            ShapeKind::Disk => Some(AnalyticKind::Disk),
            _ => None,
        }
    }
}

/// Names of the vertex-normal weightings in scene files.
pub const WEIGHTING_NAMES: [(&str, NormalWeighting); 3] = [
    ("uniform", NormalWeighting::Uniform),
    ("area", NormalWeighting::Area),
    ("angle", NormalWeighting::Angle),
];

/// Default tessellation level of the built-in meshes.
pub const DEFAULT_TESSELLATION: u32 = 16;
/// Largest tessellation level: a teapot at 1024 is 64 M triangles; a level whose mesh does not
/// fit in the memory left is refused below it (see [`triangle_count`]).
pub const MAX_TESSELLATION: u32 = 1024;

/// The parsed geometry of one scene object, in object space, before it joins the scene.
pub struct ObjectSource {
    pub shape: ShapeKind,
    pub transform: Transform,
    /// Meshes in object space with their MTL materials (one part for built-in shapes).
    pub parts: Vec<obj::ObjPart>,
    pub shading: Option<ShadingMode>,
    /// What the user should know about ignored input (OBJ statements), each naming its file.
    pub warnings: Vec<String>,
}

/// Reads an `[[objects]]` entry: validates its keys and builds its mesh in object space.
pub fn load_object(
    f: &ObjectFile,
    i: usize,
    scene_dir: &Path,
    ctx: Ctx,
    default_weighting: NormalWeighting,
    default_crease: Option<f64>,
) -> Result<ObjectSource> {
    let key = |k: &str| format!("objects[{i}].{k}");
    let Some(shape_name) = f.shape.as_deref() else {
        return Err(ctx.err(&key("shape"), "is required"));
    };
    let shape = ctx.choice(
        &key("shape"),
        Some(shape_name),
        &ShapeKind::NAMES,
        ShapeKind::Mesh,
    )?;
    let shading = match f.shading.as_deref() {
        None => None,
        s => Some(ctx.choice(&key("shading"), s, &ShadingMode::NAMES, ShadingMode::Phong)?),
    };
    if shape.analytic().is_some()
        && matches!(shading, Some(ShadingMode::Flat | ShadingMode::Gouraud))
    {
        return Err(ctx.err(
            &key("shading"),
            "an analytic shape has no triangles to shade flat or per vertex: \
             use \"phong\" or \"faceted\", or a tessellated shape",
        ));
    }
    let transform = transform_of(f, i, ctx)?;
    let weighting = ctx.choice(
        &key("normal_weighting"),
        f.normal_weighting.as_deref(),
        &WEIGHTING_NAMES,
        default_weighting,
    )?;
    let crease = match f.crease_deg {
        Some(c) => Some(ctx.in_range(&key("crease_deg"), c, 0.0, 180.0)?),
        None => default_crease,
    };
    let n = f.tessellation.unwrap_or(DEFAULT_TESSELLATION);
    if f.tessellation.is_some() && !tessellated(shape) {
        return Err(ctx.err(&key("tessellation"), "only tessellated shapes take a level"));
    }
    if n > MAX_TESSELLATION {
        return Err(ctx.err(
            &key("tessellation"),
            format!("{n}: at most {MAX_TESSELLATION}"),
        ));
    }
    if f.capped.is_some() && shape != ShapeKind::Cylinder {
        return Err(ctx.err(&key("capped"), "only a cylinder can be capped"));
    }
    if f.mesh.is_some() != (shape == ShapeKind::Mesh) {
        return Err(ctx.err(
            &key("mesh"),
            "an OBJ file is given exactly when shape = \"mesh\"",
        ));
    }
    if let Some(triangles) = triangle_count(shape, n, f.capped.unwrap_or(true)) {
        memory::check(triangles * memory::BYTES_PER_TRIANGLE).map_err(|e| {
            ctx.err(
                &key("tessellation"),
                format!("{n}: the {shape_name} at this level has {triangles} triangles, which {e}"),
            )
        })?;
    }
    let built = |m: std::result::Result<Mesh, String>| {
        m.map(|mesh| {
            vec![obj::ObjPart {
                name: shape_name.to_string(),
                mesh,
                material: None,
                unused_maps: Vec::new(),
            }]
        })
        .map_err(|e| ctx.err(&key("tessellation"), e))
    };
    let mut warnings = Vec::new();
    let mut parts = match shape {
        ShapeKind::Sphere | ShapeKind::Plane | ShapeKind::Disk => Vec::new(),
        ShapeKind::Mesh => {
            let name = f.mesh.as_deref().unwrap_or_default();
            let file = scene_dir.join(name);
            let text = std::fs::read_to_string(&file).map_err(|e| {
                ctx.err(
                    &key("mesh"),
                    format!(
                        "\"{name}\": cannot read the OBJ file {}: {e}",
                        file.display()
                    ),
                )
            })?;
            let scanned = obj::scan(&file, text)?;
            let triangles = scanned.scan.triangles;
            memory::check(triangles * memory::BYTES_PER_TRIANGLE).map_err(|e| {
                ctx.err(
                    &key("mesh"),
                    format!("\"{name}\" has {triangles} triangles, which {e}"),
                )
            })?;
            warnings.extend(
                scanned
                    .scan
                    .warnings
                    .iter()
                    .map(|w| format!("{}: {w}", file.display())),
            );
            scanned.load()?
        }
        ShapeKind::TessSphere => built(shapes::tess_sphere(n))?,
        ShapeKind::Cylinder => built(shapes::cylinder(n, f.capped.unwrap_or(true)))?,
        ShapeKind::Box => built(shapes::box_shape(n))?,
        ShapeKind::Torus => built(shapes::torus(n))?,
        ShapeKind::Teapot => built(teapot::teapot(n))?,
    };
    for part in &mut parts {
        if f.recompute_normals.unwrap_or(false) || !part.mesh.has_normals() {
            part.mesh = compute_vertex_normals(&part.mesh, weighting, crease);
        }
    }
    Ok(ObjectSource {
        shape,
        transform,
        parts,
        shading,
        warnings,
    })
}

/// Triangles of a tessellated shape at level `n` (see src/scene/shapes.rs and src/scene/teapot.rs), known
/// before it is built so that a level whose mesh cannot fit is refused; None for other shapes.
/// The teapot's is an upper bound: the triangles of its collapsed patch rows (the poles of lid
/// and bottom) are dropped after welding.
pub fn triangle_count(shape: ShapeKind, n: u32, capped: bool) -> Option<u64> {
    let n = n as u64;
    Some(match shape {
        // Two polar fans of 2n triangles and n - 2 bands of 2n quads.
        ShapeKind::TessSphere => 4 * n * n - 4 * n,
        // n stacks of 2n quads; each cap a fan of 2n and n - 1 rings of 2n quads.
        ShapeKind::Cylinder if capped => 4 * n * n + 2 * (4 * n * n - 2 * n),
        ShapeKind::Cylinder => 4 * n * n,
        // Six faces of n x n quads.
        ShapeKind::Box => 12 * n * n,
        // 2n x n quads.
        ShapeKind::Torus => 4 * n * n,
        // 32 patches of n x n quads.
        ShapeKind::Teapot => 64 * n * n,
        ShapeKind::Sphere | ShapeKind::Plane | ShapeKind::Disk | ShapeKind::Mesh => return None,
    })
}

fn tessellated(shape: ShapeKind) -> bool {
    matches!(
        shape,
        ShapeKind::TessSphere
            | ShapeKind::Cylinder
            | ShapeKind::Box
            | ShapeKind::Torus
            | ShapeKind::Teapot
    )
}

fn transform_of(f: &ObjectFile, i: usize, ctx: Ctx) -> Result<Transform> {
    let key = |k: &str| format!("objects[{i}].{k}");
    let scale = ctx.finite3(&key("scale"), f.scale.unwrap_or([1.0; 3]))?;
    for (c, s) in scale.to_array().into_iter().enumerate() {
        if s == 0.0 {
            return Err(ctx.err(
                &format!("{}[{c}]", key("scale")),
                "0 is not allowed: a scale factor must be non-zero (negative mirrors)",
            ));
        }
    }
    let [ax, ay, az, angle] = f.rotate.unwrap_or([0.0, 1.0, 0.0, 0.0]);
    let axis = ctx.finite3(&key("rotate"), [ax, ay, az])?;
    let angle = ctx.finite(&format!("{}[3]", key("rotate")), angle)?;
    if axis.length() == 0.0 {
        return Err(ctx.err(
            &key("rotate"),
            "the axis [x, y, z] must not be the zero vector",
        ));
    }
    let translate = ctx.finite3(&key("translate"), f.translate.unwrap_or([0.0; 3]))?;
    Ok(Transform::from_srt(scale, axis, angle, translate))
}

/// The mesh in world space: positions through `t` (f64, then rounded to f32), normals through
/// the inverse transpose, winding reversed by a mirroring transform.
pub fn to_world(mesh: &Mesh, t: &Transform, file: &Path, what: &str) -> Result<Mesh> {
    let mut out = mesh.clone();
    for p in &mut out.positions {
        *p = t.point(p.as_dvec3()).as_vec3();
        if !p.is_finite() || p.abs().max_element() > MAX_COORD {
            return Err(Error::input(
                file,
                format!(
                    "{what}: a vertex is at {p} after its transform: world coordinates must be \
                     within +-{MAX_COORD:e} (f32 geometry has no precision left beyond)"
                ),
            ));
        }
    }
    for n in &mut out.normals {
        let w = t.normal(n.as_dvec3());
        *n = w.try_normalize().unwrap_or(DVec3::Z).as_vec3();
    }
    if t.swaps_handedness() {
        for tri in out
            .indices
            .iter_mut()
            .chain(out.normal_indices.iter_mut())
            .chain(out.uv_indices.iter_mut())
        {
            tri.swap(1, 2);
        }
    }
    Ok(out)
}

/// Largest world coordinate of a mesh vertex: f32's spacing there is 2^-24 * 1e10 = 600
/// units, and obvhs' f32 surface-area heuristic degrades (a near-linear tree) far beyond it.
pub const MAX_COORD: f32 = 1e10;

/// The world-space corner positions of every triangle, for the accelerator.
pub fn triangles(mesh: &Mesh) -> impl Iterator<Item = [Vec3; 3]> + '_ {
    (0..mesh.triangle_count()).map(|f| mesh.corners(f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_counts_known_before_building_match_the_built_meshes() {
        for n in [4, 5, 8, 13] {
            let built = [
                (ShapeKind::TessSphere, true, shapes::tess_sphere(n)),
                (ShapeKind::Cylinder, true, shapes::cylinder(n, true)),
                (ShapeKind::Cylinder, false, shapes::cylinder(n, false)),
                (ShapeKind::Box, true, shapes::box_shape(n)),
                (ShapeKind::Torus, true, shapes::torus(n)),
            ];
            for (shape, capped, mesh) in built {
                let count = mesh.unwrap().triangle_count() as u64;
                assert_eq!(
                    triangle_count(shape, n, capped),
                    Some(count),
                    "{shape:?} capped {capped} n {n}"
                );
            }
            // The teapot drops the triangles of its collapsed rows: never more than counted.
            let teapot = teapot::teapot(n).unwrap().triangle_count() as u64;
            let counted = triangle_count(ShapeKind::Teapot, n, true).unwrap();
            assert!(
                teapot <= counted && counted - teapot <= counted / 16,
                "{teapot} {counted}"
            );
        }
    }
}
