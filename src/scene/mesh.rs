//! Indexed triangle meshes: positions shared between triangles (so a closed mesh stays closed,
//! which the watertight triangle test needs), with per-corner normal and uv indices (so creases
//! and uv seams need no duplicated positions).

use glam::{Vec2, Vec3};

/// A triangle mesh. `indices[f]` are the position indices of face `f`, counter-clockwise seen
/// from the front. `normal_indices` / `uv_indices` are either empty (no such attribute) or have
/// one entry per face, indexing `normals` / `uvs`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub indices: Vec<[u32; 3]>,
    pub normals: Vec<Vec3>,
    pub normal_indices: Vec<[u32; 3]>,
    pub uvs: Vec<Vec2>,
    pub uv_indices: Vec<[u32; 3]>,
}

impl Mesh {
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    pub fn has_normals(&self) -> bool {
        !self.normal_indices.is_empty()
    }

    pub fn has_uvs(&self) -> bool {
        !self.uv_indices.is_empty()
    }

    /// The three corner positions of face `f`.
    pub fn corners(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[f];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Checks the index arrays; the message says what is wrong (the caller adds the file name).
    pub fn check(&self) -> Result<(), String> {
        let check_indices = |what: &str, idx: &[[u32; 3]], len: usize| -> Result<(), String> {
            for (f, tri) in idx.iter().enumerate() {
                for &i in tri {
                    if i as usize >= len {
                        return Err(format!(
                            "face {f}: {what} index {i} out of range (the mesh has {len})"
                        ));
                    }
                }
            }
            Ok(())
        };
        for (i, p) in self.positions.iter().enumerate() {
            if !p.is_finite() {
                return Err(format!(
                    "vertex {i} = {p}: coordinates must be finite numbers"
                ));
            }
        }
        check_indices("position", &self.indices, self.positions.len())?;
        for (name, idx, len) in [
            ("normal", &self.normal_indices, self.normals.len()),
            ("uv", &self.uv_indices, self.uvs.len()),
        ] {
            if !idx.is_empty() && idx.len() != self.indices.len() {
                return Err(format!(
                    "{} {name} index triples for {} faces",
                    idx.len(),
                    self.indices.len()
                ));
            }
            check_indices(name, idx, len)?;
        }
        for (i, n) in self.normals.iter().enumerate() {
            if !n.is_finite() {
                return Err(format!("normal {i} = {n}: must be finite"));
            }
        }
        for (i, t) in self.uvs.iter().enumerate() {
            if !t.is_finite() {
                return Err(format!("uv {i} = {t}: must be finite"));
            }
        }
        Ok(())
    }
}
