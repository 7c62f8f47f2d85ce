//! The scene: the TOML file, its validation and resolution into world space (camera, materials, lights, objects, shapes, meshes, normals), and its export for the cross-checks.

pub mod scene_file;
pub mod validate;
pub mod material;
pub mod modes;
pub mod light;
pub mod camera;
pub mod mesh;
pub mod obj;
pub mod shapes;
pub mod teapot;
pub mod normals;
pub mod object;
pub mod resolved;
pub mod export;
