//! Triangle meshes from Wavefront OBJ files (through tobj) with their MTL materials.
//!
//! The file is first scanned line by line so that a bad vertex or index is reported with its
//! line number (tobj reports neither); tobj then does the loading. Polygons are triangulated as
//! fans. MTL keys map onto refshade materials as: Ka -> ambient, Kd -> diffuse (its alpha is
//! `d`), Ks -> specular, Ke -> emission, Ns -> shininess; `map_Kd` and `bump` are recorded
//! (texture and bump mapping are not implemented yet, so they are reported and not applied).

use crate::error::{Error, Result};
use crate::material::{MAX_SHININESS, Material};
use crate::mesh::Mesh;
use glam::{DVec4, Vec2, Vec3};
use std::path::{Path, PathBuf};

/// One group of an OBJ file: its mesh and, when the MTL file gives one, its material.
pub struct ObjPart {
    pub name: String,
    pub mesh: Mesh,
    pub material: Option<Material>,
    /// Texture files named by the MTL (map_Kd, bump), not yet applied.
    pub unused_maps: Vec<PathBuf>,
}

/// Loads `path`; every error names the file and, where it can, the line.
pub fn load(path: &Path) -> Result<Vec<ObjPart>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(path, format!("cannot read the mesh file: {e}")))?;
    prescan(&text).map_err(|m| Error::input(path, m))?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) = tobj::load_obj(path, &options)
        .map_err(|e| Error::input(path, format!("cannot load the OBJ file: {e}")))?;
    // A missing or broken MTL file is an error: silently grey materials would be a wrong image.
    let materials = materials
        .map_err(|e| Error::input(path, format!("cannot load its MTL material file: {e}")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut parts = Vec::new();
    for model in models {
        let m = &model.mesh;
        let mesh = Mesh {
            positions: vec3s(&m.positions),
            indices: triples(&m.indices),
            normals: vec3s(&m.normals),
            normal_indices: triples(&m.normal_indices),
            uvs: m
                .texcoords
                .chunks_exact(2)
                .map(|c| Vec2::new(c[0], c[1]))
                .collect(),
            uv_indices: triples(&m.texcoord_indices),
        };
        mesh.check()
            .map_err(|e| Error::input(path, format!("group \"{}\": {e}", model.name)))?;
        let (material, unused_maps) = match m.material_id {
            Some(id) => {
                let mtl = materials.get(id).ok_or_else(|| {
                    Error::input(
                        path,
                        format!("group \"{}\": material {id} missing", model.name),
                    )
                })?;
                convert_material(mtl, dir, path)?
            }
            None => (None, Vec::new()),
        };
        parts.push(ObjPart {
            name: model.name,
            mesh,
            material,
            unused_maps,
        });
    }
    if parts.iter().all(|p| p.mesh.indices.is_empty()) {
        return Err(Error::input(path, "the file has no faces"));
    }
    Ok(parts)
}

fn vec3s(v: &[f32]) -> Vec<Vec3> {
    v.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

fn triples(v: &[u32]) -> Vec<[u32; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn convert_material(
    m: &tobj::Material,
    dir: &Path,
    obj: &Path,
) -> Result<(Option<Material>, Vec<PathBuf>)> {
    let d = Material::default();
    let bad = |key: &str, v: String| {
        Error::input(
            obj,
            format!(
                "material \"{}\": {key} {v}: must be finite and >= 0",
                m.name
            ),
        )
    };
    let rgb = |key: &str, c: Option<[f32; 3]>, default: DVec4, alpha: f64| {
        let Some(c) = c else {
            return Ok(default.truncate().extend(alpha));
        };
        if c.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err(bad(key, format!("{c:?}")));
        }
        Ok(DVec4::new(c[0] as f64, c[1] as f64, c[2] as f64, alpha))
    };
    let alpha = m.dissolve.map_or(1.0, |a| a as f64);
    if !(0.0..=1.0).contains(&alpha) {
        return Err(bad("d", format!("{alpha} (in [0, 1])")));
    }
    let shininess = m.shininess.map_or(d.shininess, |s| s as f64);
    if !(0.0..=MAX_SHININESS).contains(&shininess) {
        return Err(bad("Ns", format!("{shininess} (at most {MAX_SHININESS})")));
    }
    let material = Material {
        name: m.name.clone(),
        ambient: rgb("Ka", m.ambient, d.ambient, 1.0)?,
        diffuse: rgb("Kd", m.diffuse, d.diffuse, alpha)?,
        specular: rgb("Ks", m.specular, d.specular, 1.0)?,
        emission: rgb("Ke", m.emissive, d.emission, 1.0)?,
        shininess,
        back: None,
    };
    let mut maps = Vec::new();
    for (key, file) in [("map_Kd", &m.diffuse_texture), ("bump", &m.normal_texture)] {
        if let Some(file) = file {
            let p = dir.join(file);
            if !p.is_file() {
                return Err(Error::input(
                    obj,
                    format!(
                        "material \"{}\": {key} {}: no such file",
                        m.name,
                        p.display()
                    ),
                ));
            }
            maps.push(p);
        }
    }
    Ok((Some(material), maps))
}

/// Checks `v` coordinates and `f` indices with line numbers: NaN or infinite coordinates,
/// indices of 0 or beyond the vertices defined so far (OBJ indices refer backwards).
fn prescan(text: &str) -> std::result::Result<(), String> {
    let (mut nv, mut nvt, mut nvn) = (0i64, 0i64, 0i64);
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut words = line.split_whitespace();
        let Some(tag) = words.next() else { continue };
        match tag {
            "v" | "vt" | "vn" => {
                for w in words.take(if tag == "vt" { 2 } else { 3 }) {
                    match w.parse::<f64>() {
                        Ok(x) if x.is_finite() => {}
                        _ => {
                            return Err(format!(
                                "line {line_no}: {tag} coordinate \"{w}\" must be a finite number"
                            ));
                        }
                    }
                }
                match tag {
                    "v" => nv += 1,
                    "vt" => nvt += 1,
                    _ => nvn += 1,
                }
            }
            "f" => {
                for w in words {
                    for (k, idx) in w.split('/').enumerate() {
                        if idx.is_empty() {
                            continue;
                        }
                        let (count, what) = match k {
                            0 => (nv, "vertex"),
                            1 => (nvt, "texture coordinate"),
                            _ => (nvn, "normal"),
                        };
                        let ok = match idx.parse::<i64>() {
                            Ok(j) if j > 0 => j <= count,
                            Ok(j) if j < 0 => -j <= count,
                            _ => false,
                        };
                        if !ok {
                            return Err(format!(
                                "line {line_no}: face {what} index \"{idx}\" is out of range \
                                 ({count} defined before this line; indices start at 1)"
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::prescan;

    #[test]
    fn prescan_names_the_line() {
        let e = prescan("v 0 0 0\nv 1 0 0\nv 0 nan 0\n").unwrap_err();
        assert!(e.starts_with("line 3:"), "{e}");
        let e = prescan("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n").unwrap_err();
        assert!(e.starts_with("line 4:") && e.contains("\"4\""), "{e}");
        assert!(prescan("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n").is_ok());
    }
}
