//! The resolved scene as JSON, for the cross-check programs (tests/bridge/README.md documents
//! the format): every default filled in, lights and meshes in world space.

use crate::scene::camera::Projection;
use crate::scene::light::Light;
use crate::scene::material::Material;
use crate::scene::modes::{BackFaces, ClampMode, ShadingMode};
use crate::scene::resolved::{Body, Scene};
use glam::{DMat4, DVec4};
use serde_json::{Value, json};

pub const FORMAT_VERSION: u32 = 1;

fn c4(c: DVec4) -> Value {
    json!([c.x, c.y, c.z, c.w])
}

fn mat4(m: &DMat4) -> Value {
    // Row-major: m[row * 4 + col].
    let t = m.transpose().to_cols_array();
    json!(t.to_vec())
}

fn material(m: &Material) -> Value {
    json!({
        "name": m.name,
        "ambient": c4(m.ambient), "diffuse": c4(m.diffuse), "specular": c4(m.specular),
        "emission": c4(m.emission), "shininess": m.shininess,
    })
}

fn name_of<T: PartialEq + Copy>(names: &[(&'static str, T)], v: T) -> &'static str {
    names.iter().find(|(_, t)| *t == v).map_or("?", |(n, _)| n)
}

pub fn resolved_json(scene: &Scene) -> Value {
    let cam = &scene.camera;
    let s = &scene.settings;
    let lights: Vec<Value> = scene
        .lights
        .iter()
        .map(|l| {
            let c = l.colors();
            let (att, dir, cutoff, exponent) = match l {
                Light::Point { attenuation, .. } => (*attenuation, [0.0, 0.0, -1.0], 180.0, 0.0),
                Light::Spot {
                    attenuation, cone, ..
                } => (
                    *attenuation,
                    cone.direction.to_array(),
                    cone.cutoff_deg,
                    cone.exponent,
                ),
                Light::Directional { .. } => (
                    crate::scene::light::Attenuation::NONE,
                    [0.0, 0.0, -1.0],
                    180.0,
                    0.0,
                ),
            };
            json!({
                "kind": l.kind_name(),
                "position": c4(l.homogeneous_position()),
                "ambient": c4(c.ambient), "diffuse": c4(c.diffuse), "specular": c4(c.specular),
                "attenuation": [att.a, att.b, att.c],
                "spot_direction": dir, "spot_cutoff_deg": cutoff, "spot_exponent": exponent,
            })
        })
        .collect();
    let objects: Vec<Value> = scene
        .objects
        .iter()
        .enumerate()
        .map(|(id, o)| {
            let m = &scene.materials[o.material];
            let back = m.back.map(|b| material(&scene.materials[b]));
            let mut v = json!({
                "name": o.name,
                "id": id,
                "shape": match o.body { Body::Mesh { .. } => "mesh", Body::Analytic { .. } =>
                    name_of(&crate::scene::object::ShapeKind::NAMES, o.shape) },
                "shading": name_of(&ShadingMode::NAMES, o.shading),
                "material": material(m),
                "back_material": back,
                "world_from_object": mat4(&o.to_world.m),
            });
            if let Body::Mesh { mesh, .. } = &o.body {
                v["mesh"] = json!({
                    "positions": mesh.positions.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                    "indices": mesh.indices,
                    "normals": mesh.normals.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                    "normal_indices": mesh.normal_indices,
                    "uvs": mesh.uvs.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                    "uv_indices": mesh.uv_indices,
                });
            }
            v
        })
        .collect();
    json!({
        "format": "refshade-resolved-scene",
        "version": FORMAT_VERSION,
        "source": scene.source.display().to_string(),
        "camera": {
            "projection": match cam.projection { Projection::Perspective => "perspective",
                                                Projection::Orthographic => "orthographic" },
            "eye": cam.eye.to_array(), "target": cam.target.to_array(), "up": cam.up.to_array(),
            "fov_y_deg": cam.fov_y_deg, "view_height": cam.view_height,
            "width": cam.width, "height": cam.height,
            "world_from_camera": mat4(&cam.world_from_camera()),
        },
        "render": {
            "spp": s.spp,
            "sampler": s.sampler.name(),
            "specular": match s.specular { crate::scene::modes::SpecularModel::Blinn => "blinn",
                                           crate::scene::modes::SpecularModel::Phong => "phong" },
            "shadows": s.shadows,
            "clamp": name_of(&ClampMode::NAMES, s.clamp),
            "back_faces": name_of(&BackFaces::NAMES, s.back_faces),
            "global_ambient": c4(s.global_ambient),
            "background": c4(s.background),
            "seed": s.seed,
            "max_depth": s.max_depth,
        },
        "lights": lights,
        "objects": objects,
    })
}
