//! The scene: the TOML file, its validation and resolution into world space (camera, materials, lights, objects, shapes, meshes, normals), and its export for the cross-checks.

pub mod camera;
pub mod export;
pub mod light;
pub mod material;
pub mod mesh;
pub mod modes;
pub mod normals;
pub mod obj;
pub mod object;
pub mod resolved;
pub mod scene_file;
pub mod shapes;
pub mod teapot;
pub mod validate;
