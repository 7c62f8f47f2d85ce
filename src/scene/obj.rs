//! Triangle meshes from Wavefront OBJ files (through tobj) with their MTL materials.
//!
//! The file is first scanned line by line so that a bad vertex, index or face is reported with
//! its line number (tobj reports neither, and skips faces of fewer than three vertices without a
//! word), and statements refshade ignores are warned about: those of the OBJ specification it
//! does not render once each, anything OBJ does not define line by line. tobj then does the
//! loading. Polygons are triangulated as
//! fans. MTL keys map onto refshade materials as: Ka -> ambient, Kd -> diffuse (its alpha is
//! `d`), Ks -> specular, Ke -> emission, Ns -> shininess; `map_Kd` and `bump` are recorded
//! (texture and bump mapping are not implemented yet, so they are reported and not applied).

use crate::base::error::{Error, Result};
use crate::scene::material::{MAX_SHININESS, Material};
use crate::scene::mesh::Mesh;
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

/// An OBJ file's text that passed [`prescan`], ready to load.
pub struct Scanned {
    path: PathBuf,
    text: String,
    pub scan: Scan,
}

/// Checks the text of the OBJ file `path` line by line; errors name the file and the line.
pub fn scan(path: &Path, text: String) -> Result<Scanned> {
    let scan = prescan(&text).map_err(|m| Error::input(path, m))?;
    Ok(Scanned {
        path: path.to_path_buf(),
        text,
        scan,
    })
}

impl Scanned {
    /// Loads the meshes and MTL materials (through tobj); every error names the file and,
    /// where it can, the line.
    pub fn load(self) -> Result<Vec<ObjPart>> {
        let path = self.path.as_path();
        if self.scan.triangles == 0 {
            return Err(Error::input(path, "the file has no faces (f statements)"));
        }
        let options = tobj::LoadOptions {
            triangulate: true,
            single_index: false,
            ignore_points: true,
            ignore_lines: true,
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        // MTL files are named relative to the OBJ file, as tobj::load_obj resolves them.
        let (models, materials) = tobj::load_obj_buf(&mut self.text.as_bytes(), &options, |m| {
            tobj::load_mtl(dir.join(m))
        })
        .map_err(|e| Error::input(path, format!("cannot load the OBJ file: {e}")))?;
        // A missing or broken MTL file is an error: silently grey materials would be a wrong
        // image.
        let materials = materials
            .map_err(|e| Error::input(path, format!("cannot load its MTL material file: {e}")))?;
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
        Ok(parts)
    }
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

/// Statements of the OBJ specification (Wavefront, Appendix B1) that refshade reads.
const READ_STATEMENTS: [&str; 8] = ["v", "vt", "vn", "f", "g", "o", "usemtl", "mtllib"];

/// The other statements of the OBJ specification: valid, but nothing refshade renders (points,
/// lines, smoothing groups, free-form geometry, merging, display and rendering attributes), so
/// each gets one warning that it is ignored.
const IGNORED_STATEMENTS: [(&str, &str); 29] = [
    ("vp", "free-form geometry is not rendered"),
    ("p", "points are not rendered"),
    ("l", "lines are not rendered"),
    (
        "s",
        "smoothing groups are not used: vertex normals come from vn or from \
         normal_weighting and crease_deg",
    ),
    ("cstype", "free-form geometry is not rendered"),
    ("deg", "free-form geometry is not rendered"),
    ("bmat", "free-form geometry is not rendered"),
    ("step", "free-form geometry is not rendered"),
    ("curv", "free-form geometry is not rendered"),
    ("curv2", "free-form geometry is not rendered"),
    ("surf", "free-form geometry is not rendered"),
    ("parm", "free-form geometry is not rendered"),
    ("trim", "free-form geometry is not rendered"),
    ("hole", "free-form geometry is not rendered"),
    ("scrv", "free-form geometry is not rendered"),
    ("sp", "free-form geometry is not rendered"),
    ("end", "free-form geometry is not rendered"),
    ("con", "free-form geometry is not rendered"),
    ("mg", "merging groups are not used"),
    ("bevel", "display attributes are not used"),
    ("c_interp", "display attributes are not used"),
    ("d_interp", "display attributes are not used"),
    ("lod", "display attributes are not used"),
    ("shadow_obj", "rendering attributes are not used"),
    ("trace_obj", "rendering attributes are not used"),
    ("ctech", "rendering attributes are not used"),
    ("stech", "rendering attributes are not used"),
    ("call", "other files are not read"),
    ("csh", "commands are not run"),
];

/// Statements OBJ does not define get a warning each up to this many lines, then one line
/// counting the rest: a file of another format should not bury the terminal.
const MAX_UNKNOWN_WARNINGS: usize = 10;

/// What the pre-scan found in a valid file.
#[derive(Debug, Default, PartialEq)]
pub struct Scan {
    /// Messages for statements that are ignored, each naming a line.
    pub warnings: Vec<String>,
    /// Triangles once polygons are split into fans: sum of (vertices - 2) over the faces.
    pub triangles: u64,
}

/// Checks every statement with its line number (tobj reports neither lines nor most mistakes):
/// `v`, `vt` and `vn` take finite numbers, `f` three or more vertices whose indices exist
/// (OBJ indices count from 1, or back from -1, among the elements defined before the line),
/// `l` indices that exist; other statements of OBJ are noted as ignored, anything else is
/// warned about.
pub fn prescan(text: &str) -> std::result::Result<Scan, String> {
    let (mut nv, mut nvt, mut nvn) = (0i64, 0i64, 0i64);
    let mut scan = Scan::default();
    let mut ignored: Vec<(&str, usize, u64)> = Vec::new();
    let mut unknown = 0usize;
    // tobj joins no continuation lines (a trailing backslash), so neither does this scan.
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut words = line.split_whitespace();
        let Some(tag) = words.next() else { continue };
        if tag.starts_with('#') {
            continue;
        }
        let words: Vec<&str> = words.collect();
        match tag {
            "v" | "vt" | "vn" => {
                let allowed: &[usize] = match tag {
                    // x y z, then w or (as many exporters write) r g b.
                    "v" => &[3, 4, 6],
                    // tobj needs v beside u; w is allowed.
                    "vt" => &[2, 3],
                    _ => &[3],
                };
                let form = match tag {
                    "v" => "x y z [w | r g b]",
                    "vt" => "u v [w]",
                    _ => "x y z",
                };
                if !allowed.contains(&words.len()) {
                    return Err(format!(
                        "line {line_no}: {tag} has {} numbers: it takes {form}",
                        words.len()
                    ));
                }
                for (k, w) in words.iter().enumerate() {
                    match w.parse::<f64>() {
                        Ok(x) if x.is_finite() && !(tag == "v" && k == 3 && x == 0.0) => {}
                        Ok(_) if tag == "v" && k == 3 => {
                            return Err(format!(
                                "line {line_no}: v weight w = \"{w}\" must be a finite non-zero \
                                 number"
                            ));
                        }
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
            "f" | "l" => {
                let least = if tag == "f" { 3 } else { 2 };
                let form = if tag == "f" {
                    "f takes 3 or more vertices, each v, v/vt, v//vn or v/vt/vn"
                } else {
                    "l takes 2 or more vertices, each v or v/vt"
                };
                if words.len() < least {
                    return Err(format!(
                        "line {line_no}: {tag} has {} vertices: {form}",
                        words.len()
                    ));
                }
                let mut first_form = None;
                for w in &words {
                    let parts: Vec<&str> = w.split('/').collect();
                    let shape: Vec<bool> = parts.iter().map(|p| !p.is_empty()).collect();
                    // Which of v, vt and vn a vertex names: f takes v, v/vt, v//vn or
                    // v/vt/vn; l takes v or v/vt.
                    let well_formed = matches!(
                        (tag, shape.as_slice()),
                        (
                            "f",
                            [true] | [true, true] | [true, false, true] | [true, true, true]
                        ) | ("l", [true] | [true, true])
                    );
                    if !well_formed {
                        return Err(format!("line {line_no}: vertex \"{w}\": {form}"));
                    }
                    if *first_form.get_or_insert(shape.clone()) != shape {
                        return Err(format!(
                            "line {line_no}: vertex \"{w}\" is written unlike the first vertex \
                             \"{}\": all vertices of a statement take the same form",
                            words[0]
                        ));
                    }
                    for (k, idx) in parts.iter().enumerate() {
                        if idx.is_empty() {
                            continue;
                        }
                        let (count, what) = match k {
                            0 => (nv, "vertex"),
                            1 => (nvt, "texture coordinate"),
                            _ => (nvn, "normal"),
                        };
                        let allowed = if count == 0 {
                            format!("no {what} is defined before this line")
                        } else {
                            format!(
                                "{what} indices are 1..={count} or -{count}..=-1 ({count} \
                                 defined before this line)"
                            )
                        };
                        match idx.parse::<i64>() {
                            Ok(j) if (j > 0 && j <= count) || (j < 0 && -j <= count) => {}
                            Ok(0) => {
                                return Err(format!(
                                    "line {line_no}: {what} index 0 in \"{w}\": OBJ indices start \
                                     at 1; {allowed}"
                                ));
                            }
                            Ok(_) => {
                                return Err(format!(
                                    "line {line_no}: {what} index \"{idx}\" in \"{w}\" is out of \
                                     range: {allowed}"
                                ));
                            }
                            Err(_) => {
                                return Err(format!(
                                    "line {line_no}: {what} index \"{idx}\" in \"{w}\" is not an \
                                     integer: {allowed}"
                                ));
                            }
                        }
                    }
                }
                if tag == "f" {
                    scan.triangles += words.len() as u64 - 2;
                } else {
                    note_ignored(&mut ignored, tag, line_no);
                }
            }
            t if READ_STATEMENTS.contains(&t) => {}
            t if IGNORED_STATEMENTS.iter().any(|(s, _)| *s == t) => {
                note_ignored(&mut ignored, t, line_no);
            }
            t => {
                unknown += 1;
                if unknown <= MAX_UNKNOWN_WARNINGS {
                    scan.warnings.push(format!(
                        "line {line_no}: \"{t}\" is not an OBJ statement; the line is ignored"
                    ));
                }
            }
        }
    }
    if unknown > MAX_UNKNOWN_WARNINGS {
        scan.warnings.push(format!(
            "{} more lines with statements OBJ does not define were ignored",
            unknown - MAX_UNKNOWN_WARNINGS
        ));
    }
    for (tag, first, count) in ignored {
        let why = IGNORED_STATEMENTS
            .iter()
            .find(|(s, _)| *s == tag)
            .map_or("", |(_, why)| *why);
        let lines = if count == 1 {
            String::new()
        } else {
            format!(" (and {} more lines)", count - 1)
        };
        scan.warnings.push(format!(
            "line {first}: {tag} statements are ignored{lines}: {why}"
        ));
    }
    Ok(scan)
}

/// Counts an ignored statement; the first line of each kind is the one reported.
fn note_ignored<'a>(ignored: &mut Vec<(&'a str, usize, u64)>, tag: &'a str, line_no: usize) {
    match ignored.iter_mut().find(|(t, _, _)| *t == tag) {
        Some((_, _, count)) => *count += 1,
        None => ignored.push((tag, line_no, 1)),
    }
}

#[cfg(test)]
mod tests {
    use super::{IGNORED_STATEMENTS, MAX_UNKNOWN_WARNINGS, READ_STATEMENTS, prescan};

    const TRIANGLE: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

    #[test]
    fn prescan_names_the_line() {
        let e = prescan("v 0 0 0\nv 1 0 0\nv 0 nan 0\n").unwrap_err();
        assert!(e.starts_with("line 3:"), "{e}");
        let e = prescan("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n").unwrap_err();
        assert!(e.starts_with("line 4:") && e.contains("\"4\""), "{e}");
        assert!(prescan("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n").is_ok());
    }

    #[test]
    fn malformed_faces_are_errors_that_say_what_is_allowed() {
        for (face, says) in [
            ("f a b c", "is not an integer"),
            ("f 1 2", "3 or more vertices"),
            ("f 0 1 2", "index 0"),
            ("f 1 2 9", "out of range"),
            ("f 1 2/1 3", "same form"),
            ("f 1/2/3/4 2 3", "v/vt/vn"),
            ("f 1//1 2//1 3//1", "normal index"),
            ("l 1", "2 or more vertices"),
            ("v 1 2", "x y z"),
            ("v 1 2 3 0", "non-zero"),
        ] {
            let e = prescan(&format!("{TRIANGLE}{face}\n")).unwrap_err();
            assert!(e.starts_with("line 4:") && e.contains(says), "{face}: {e}");
        }
    }

    #[test]
    fn every_statement_of_the_obj_specification_is_accepted_without_a_line_warning() {
        // Each statement of the specification, then one OBJ does not define.
        let mut text = String::from(TRIANGLE);
        for s in READ_STATEMENTS
            .iter()
            .filter(|s| !s.starts_with('v') && **s != "f")
        {
            text += &format!("{s} name\n");
        }
        for (s, _) in IGNORED_STATEMENTS.iter().filter(|(s, _)| *s != "l") {
            text += &format!("{s} 1\n");
        }
        text += "f 1 2 3\n# a comment\n#no space either\n\nxyzzy 1 2\n";
        let scan = prescan(&text).unwrap();
        assert_eq!(scan.triangles, 1);
        let unknown: Vec<_> = scan
            .warnings
            .iter()
            .filter(|w| w.contains("not an OBJ statement"))
            .collect();
        let last = text.lines().count();
        assert_eq!(unknown.len(), 1, "{:?}", scan.warnings);
        assert!(
            unknown[0].starts_with(&format!("line {last}:")) && unknown[0].contains("xyzzy"),
            "{unknown:?}"
        );
        // One warning per ignored statement, none for those refshade reads.
        assert_eq!(
            scan.warnings.len(),
            1 + IGNORED_STATEMENTS.len() - 1,
            "{:?}",
            scan.warnings
        );
    }

    #[test]
    fn unknown_statements_are_warned_about_line_by_line_up_to_a_limit() {
        let garbage = "this is garbage\n".repeat(MAX_UNKNOWN_WARNINGS + 5);
        let scan = prescan(&format!("{TRIANGLE}f 1 2 3\n{garbage}")).unwrap();
        assert_eq!(scan.warnings.len(), MAX_UNKNOWN_WARNINGS + 1);
        assert!(
            scan.warnings[0].starts_with("line 5:"),
            "{:?}",
            scan.warnings
        );
        assert!(scan.warnings[MAX_UNKNOWN_WARNINGS].starts_with("5 more lines"));
    }

    #[test]
    fn polygons_count_as_fans_of_triangles() {
        let scan = prescan("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 2 3\n").unwrap();
        assert_eq!(scan.triangles, 3);
    }
}
