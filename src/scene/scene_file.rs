//! The scene file as written: TOML parsed into plain structs, before any validation.
//!
//! Every key is optional (defaults are filled in by the modules that own each concept, see
//! `scene.rs`); unknown keys and wrong types are rejected here by serde with the line and column
//! of the offending key. The complete reference is scenes/README.md.

use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default)]
    pub camera: CameraFile,
    #[serde(default)]
    pub render: RenderFile,
    #[serde(default)]
    pub materials: BTreeMap<String, MaterialFile>,
    #[serde(default)]
    pub lights: Vec<LightFile>,
    #[serde(default)]
    pub objects: Vec<ObjectFile>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    pub projection: Option<String>,
    pub eye: Option<[f64; 3]>,
    pub target: Option<[f64; 3]>,
    pub up: Option<[f64; 3]>,
    pub fov_y_deg: Option<f64>,
    pub view_height: Option<f64>,
    pub width: Option<u32>,
    pub height: Option<u32>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderFile {
    pub spp: Option<u32>,
    pub sampler: Option<String>,
    pub filter: Option<String>,
    pub shading: Option<String>,
    pub specular: Option<String>,
    pub shadows: Option<bool>,
    pub clamp: Option<String>,
    pub back_faces: Option<String>,
    pub global_ambient: Option<Vec<f64>>,
    pub background: Option<Vec<f64>>,
    pub seed: Option<u64>,
    pub max_depth: Option<u32>,
    pub normal_weighting: Option<String>,
    pub crease_deg: Option<f64>,
    pub layers: Option<Vec<String>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    pub ambient: Option<Vec<f64>>,
    pub diffuse: Option<Vec<f64>>,
    pub specular: Option<Vec<f64>>,
    pub emission: Option<Vec<f64>>,
    pub shininess: Option<f64>,
    pub back: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightFile {
    pub position: Option<[f64; 4]>,
    pub space: Option<String>,
    pub ambient: Option<Vec<f64>>,
    pub diffuse: Option<Vec<f64>>,
    pub specular: Option<Vec<f64>>,
    pub attenuation: Option<[f64; 3]>,
    pub spot_direction: Option<[f64; 3]>,
    pub spot_cutoff_deg: Option<f64>,
    pub spot_exponent: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectFile {
    pub name: Option<String>,
    pub shape: Option<String>,
    pub mesh: Option<String>,
    pub tessellation: Option<u32>,
    pub capped: Option<bool>,
    pub material: Option<String>,
    pub shading: Option<String>,
    pub translate: Option<[f64; 3]>,
    pub rotate: Option<[f64; 4]>,
    pub scale: Option<[f64; 3]>,
    pub recompute_normals: Option<bool>,
    pub normal_weighting: Option<String>,
    pub crease_deg: Option<f64>,
}

/// Parses TOML text; the error carries toml's line, column and snippet.
pub fn parse(text: &str) -> Result<SceneFile, String> {
    toml::from_str(text).map_err(|e| e.to_string().trim_end().to_string())
}
