//! Tessellated built-in shapes: pure functions of a resolution `n` that return a [`Mesh`] with
//! normals and uvs.
//!
//! Conventions shared by every shape:
//! - **y is the axis**; every shape fits the cube [-1,1]^3 centred at the origin.
//! - **Longitude** is `phi = atan2(-z, x)` wrapped to [0, 2 pi): counter-clockwise seen from +y,
//!   starting at +x. Where a uv coordinate runs around the axis it is `u = phi / (2 pi)`.
//! - Vertices are computed in f64 and cast to f32 once. A vertex on a seam or a pole exists
//!   once and is shared by index, so closed shapes are closed, watertight meshes (every edge
//!   is used by exactly two triangles, once in each direction). Only the uv (and, at creases,
//!   the normal) entries are duplicated, through the per-corner index arrays of [`Mesh`].
//! - Triangles are counter-clockwise seen from outside; normals are analytic for smooth
//!   surfaces and per face for flat ones, unit length, pointing outward.
//! - Angles that are multiples of 45 degrees give exact coordinates (0, +-1, +-sqrt(1/2)) and the
//!   four quadrants are exact mirror images, so tessellations keep the shape's symmetries.
//!
//! Each function returns `Err` with a message naming the minimum when `n` is too small.
//!
//! | shape | minimum `n` | triangles |
//! |---|---|---|
//! | [`tess_sphere`] | 2 | 4 n (n - 1) |
//! | [`cylinder`] | 2 | 4 n^2, plus 2 (2n (2n - 1)) for the caps |
//! | [`box_shape`] | 1 | 12 n^2 |
//! | [`torus`] | 3 | 4 n^2 |

use std::collections::HashMap;
use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2};

use glam::{DVec3, Vec2, Vec3};

use crate::scene::mesh::Mesh;

/// Smallest `n` for [`tess_sphere`]: n = 2 is the octahedron.
pub const SPHERE_MIN_N: u32 = 2;
/// Smallest `n` for [`cylinder`]: n = 2 has a square cross-section.
pub const CYLINDER_MIN_N: u32 = 2;
/// Smallest `n` for [`box_shape`].
pub const BOX_MIN_N: u32 = 1;
/// Smallest `n` for [`torus`]: fewer than 3 points around the tube enclose no volume.
pub const TORUS_MIN_N: u32 = 3;

/// Major (centre of the tube) radius of [`torus`].
pub const TORUS_MAJOR_RADIUS: f64 = 0.75;
/// Minor (tube) radius of [`torus`].
pub const TORUS_MINOR_RADIUS: f64 = 0.25;

/// UV sphere of radius 1: 2n slices in longitude, n stacks in latitude.
///
/// The poles (0, +-1, 0) are single vertices with a fan of triangles, so no triangle has zero
/// area. uv: `u = phi / (2 pi)` (see the module conventions), `v = 1 - theta / pi` with
/// `theta = acos(y)`: v = 0 at the south pole. The uv seam at u = 0/1 has separate uv entries
/// but the same positions. At a pole, each triangle's pole corner has its own uv with u at the
/// middle of its slice. The normal is the position.
pub fn tess_sphere(n: u32) -> Result<Mesh, String> {
    check_min("sphere", n, SPHERE_MIN_N)?;
    let slices = 2 * n;
    let ring_vertex = |j: u32, k: u32| 1 + (j - 1) * slices + k % slices;
    let south = 1 + (n - 1) * slices;

    let mut positions = vec![DVec3::Y];
    for j in 1..n {
        let (cos_theta, sin_theta) = unit_circle(j, 2 * n);
        for k in 0..slices {
            let (cos_phi, sin_phi) = unit_circle(k, slices);
            positions.push(DVec3::new(
                sin_theta * cos_phi,
                cos_theta,
                -sin_theta * sin_phi,
            ));
        }
    }
    positions.push(DVec3::NEG_Y);

    // uvs: 2n north-pole entries, then rings j = 1..n-1 with k = 0..=2n, then 2n south-pole
    // entries.
    let mut uvs = Vec::new();
    let pole_u = |k: u32| (2 * k + 1) as f64 / (2 * slices) as f64;
    uvs.extend((0..slices).map(|k| uv(pole_u(k), 1.0)));
    for j in 1..n {
        let v = 1.0 - j as f64 / n as f64;
        uvs.extend((0..=slices).map(|k| uv(k as f64 / slices as f64, v)));
    }
    let ring_uv = |j: u32, k: u32| slices + (j - 1) * (slices + 1) + k;
    let south_uv = slices + (n - 1) * (slices + 1);
    uvs.extend((0..slices).map(|k| uv(pole_u(k), 0.0)));

    let mut indices = Vec::new();
    let mut uv_indices = Vec::new();
    for k in 0..slices {
        indices.push([0, ring_vertex(1, k), ring_vertex(1, k + 1)]);
        uv_indices.push([k, ring_uv(1, k), ring_uv(1, k + 1)]);
    }
    for j in 1..n - 1 {
        for k in 0..slices {
            // a b (row j, the northern one)
            // c d (row j + 1); phi grows to the right seen from outside
            let [a, b, c, d] = [(j, k), (j, k + 1), (j + 1, k), (j + 1, k + 1)];
            for tri in [[a, c, d], [a, d, b]] {
                indices.push(tri.map(|(j, k)| ring_vertex(j, k)));
                uv_indices.push(tri.map(|(j, k)| ring_uv(j, k)));
            }
        }
    }
    for k in 0..slices {
        indices.push([ring_vertex(n - 1, k), south, ring_vertex(n - 1, k + 1)]);
        uv_indices.push([ring_uv(n - 1, k), south_uv + k, ring_uv(n - 1, k + 1)]);
    }

    let positions: Vec<Vec3> = positions.into_iter().map(to_f32).collect();
    Ok(Mesh {
        normals: positions.clone(),
        normal_indices: indices.clone(),
        positions,
        indices,
        uvs,
        uv_indices,
    })
}

/// Cylinder of radius 1 around the y axis, y in [-1, 1]: 2n slices and n stacks (n stacks, not
/// one, so that per-vertex (Gouraud) lighting of the side is sampled along y too).
///
/// Side: normal `(cos phi, 0, -sin phi)`, uv `u = phi / (2 pi)`, `v = (y + 1) / 2`, with the
/// seam at u = 0/1 duplicated in the uvs only. When `capped`, the disks y = +-1 are added, each
/// with a centre vertex and n - 1 concentric rings between it and the rim (radius l / n), so
/// the caps are as finely sampled as the side. Cap normals are +-y; cap uvs are a projection
/// seen from outside, unmirrored: top `((x + 1) / 2, (1 - z) / 2)`, bottom
/// `((x + 1) / 2, (1 + z) / 2)`. The rims share positions with the side (only the normal and
/// uv indices differ), so the capped cylinder is closed; uncapped it is an open tube.
pub fn cylinder(n: u32, capped: bool) -> Result<Mesh, String> {
    check_min("cylinder", n, CYLINDER_MIN_N)?;
    let slices = 2 * n;
    let side_vertex = |i: u32, k: u32| i * slices + k % slices;

    let mut positions = Vec::new();
    for i in 0..=n {
        let y = stack_y(i, n);
        for k in 0..slices {
            let (c, s) = unit_circle(k, slices);
            positions.push(DVec3::new(c, y, -s));
        }
    }
    let mut normals: Vec<Vec3> = (0..slices)
        .map(|k| {
            let (c, s) = unit_circle(k, slices);
            to_f32(DVec3::new(c, 0.0, -s))
        })
        .collect();
    let mut uvs = Vec::new();
    for i in 0..=n {
        let v = i as f64 / n as f64;
        uvs.extend((0..=slices).map(|k| uv(k as f64 / slices as f64, v)));
    }
    let side_uv = |i: u32, k: u32| i * (slices + 1) + k;

    let mut indices = Vec::new();
    let mut normal_indices = Vec::new();
    let mut uv_indices = Vec::new();
    for i in 0..n {
        for k in 0..slices {
            // c d (row i + 1, the upper one)
            // a b (row i); phi grows to the right seen from outside
            let [a, b, c, d] = [(i, k), (i, k + 1), (i + 1, k), (i + 1, k + 1)];
            for tri in [[a, b, d], [a, d, c]] {
                indices.push(tri.map(|(i, k)| side_vertex(i, k)));
                normal_indices.push(tri.map(|(_, k)| k % slices));
                uv_indices.push(tri.map(|(i, k)| side_uv(i, k)));
            }
        }
    }

    if capped {
        for top in [true, false] {
            let y = if top { 1.0 } else { -1.0 };
            let normal = normals.len() as u32;
            normals.push(if top { Vec3::Y } else { Vec3::NEG_Y });
            // Cap vertex (l, k): ring l = 0 is the centre, l = n the side's rim.
            let centre = positions.len() as u32;
            positions.push(DVec3::new(0.0, y, 0.0));
            for l in 1..n {
                let r = l as f64 / n as f64;
                for k in 0..slices {
                    let (c, s) = unit_circle(k, slices);
                    positions.push(DVec3::new(r * c, y, -r * s));
                }
            }
            let rim_row = if top { n } else { 0 };
            let vertex = |l: u32, k: u32| match l {
                0 => centre,
                l if l == n => side_vertex(rim_row, k),
                l => centre + 1 + (l - 1) * slices + k % slices,
            };
            // One uv per cap vertex: the projection has no seam.
            let uv_base = uvs.len() as u32;
            let cap_uv = |l: u32, k: u32| match l {
                0 => uv_base,
                l => uv_base + 1 + (l - 1) * slices + k % slices,
            };
            let project = |p: DVec3| {
                let v = if top { 1.0 - p.z } else { 1.0 + p.z };
                uv((p.x + 1.0) / 2.0, v / 2.0)
            };
            uvs.push(project(positions[centre as usize]));
            for l in 1..=n {
                for k in 0..slices {
                    uvs.push(project(positions[vertex(l, k) as usize]));
                }
            }

            let mut push = |tri: [(u32, u32); 3]| {
                let tri = if top { tri } else { [tri[0], tri[2], tri[1]] };
                indices.push(tri.map(|(l, k)| vertex(l, k)));
                normal_indices.push([normal; 3]);
                uv_indices.push(tri.map(|(l, k)| cap_uv(l, k)));
            };
            // Counter-clockwise seen from +y; mirrored for the bottom.
            for k in 0..slices {
                push([(0, 0), (1, k), (1, k + 1)]);
            }
            for l in 1..n {
                for k in 0..slices {
                    let [inner0, inner1, outer0, outer1] =
                        [(l, k), (l, k + 1), (l + 1, k), (l + 1, k + 1)];
                    push([outer0, outer1, inner1]);
                    push([outer0, inner1, inner0]);
                }
            }
        }
    }

    Ok(Mesh {
        positions: positions.into_iter().map(to_f32).collect(),
        indices,
        normals,
        normal_indices,
        uvs,
        uv_indices,
    })
}

/// The cube [-1,1]^3, each face an n x n grid of quads (two triangles each, all split along
/// the same diagonal), with per-face normals. Positions on edges and corners are shared
/// between faces, so the box is closed.
///
/// Each face's uvs cover [0, 1]^2 and read unmirrored seen from outside (u to the right, v up):
///
/// | face | u | v |
/// |---|---|---|
/// | +x | (1 - z) / 2 | (y + 1) / 2 |
/// | -x | (z + 1) / 2 | (y + 1) / 2 |
/// | +y | (x + 1) / 2 | (1 - z) / 2 |
/// | -y | (x + 1) / 2 | (z + 1) / 2 |
/// | +z | (x + 1) / 2 | (y + 1) / 2 |
/// | -z | (1 - x) / 2 | (y + 1) / 2 |
///
/// The side faces have v up the y axis; +y and -y match the cylinder's caps.
pub fn box_shape(n: u32) -> Result<Mesh, String> {
    check_min("box", n, BOX_MIN_N)?;
    // (outward normal, u direction, v direction) with u x v = normal.
    const FACES: [([i64; 3], [i64; 3], [i64; 3]); 6] = [
        ([1, 0, 0], [0, 0, -1], [0, 1, 0]),
        ([-1, 0, 0], [0, 0, 1], [0, 1, 0]),
        ([0, 1, 0], [1, 0, 0], [0, 0, -1]),
        ([0, -1, 0], [1, 0, 0], [0, 0, 1]),
        ([0, 0, 1], [1, 0, 0], [0, 1, 0]),
        ([0, 0, -1], [-1, 0, 0], [0, 1, 0]),
    ];
    let n_i = i64::from(n);
    let mut positions = Vec::new();
    // Lattice points in units of 1/n, so shared edge points are found exactly.
    let mut index_of: HashMap<[i64; 3], u32> = HashMap::new();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let mut indices = Vec::new();
    let mut normal_indices = Vec::new();
    let mut uv_indices = Vec::new();

    for (face, (nrm, du, dv)) in FACES.iter().enumerate() {
        normals.push(Vec3::new(nrm[0] as f32, nrm[1] as f32, nrm[2] as f32));
        let uv_base = uvs.len() as u32;
        let mut grid = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
        for b in 0..=n_i {
            for a in 0..=n_i {
                let lattice: [i64; 3] = std::array::from_fn(|c| {
                    n_i * nrm[c] + (2 * a - n_i) * du[c] + (2 * b - n_i) * dv[c]
                });
                let next = positions.len() as u32;
                let index = *index_of.entry(lattice).or_insert(next);
                if index == next {
                    let p = lattice.map(|c| c as f64 / n_i as f64);
                    positions.push(DVec3::from_array(p));
                }
                grid.push(index);
                uvs.push(uv(a as f64 / n_i as f64, b as f64 / n_i as f64));
            }
        }
        let at = |a: u32, b: u32| (b * (n + 1) + a) as usize;
        for b in 0..n {
            for a in 0..n {
                let corners = [at(a, b), at(a + 1, b), at(a + 1, b + 1), at(a, b + 1)];
                for tri in [[0, 1, 2], [0, 2, 3]] {
                    let tri = tri.map(|c| corners[c]);
                    indices.push(tri.map(|g| grid[g]));
                    normal_indices.push([face as u32; 3]);
                    uv_indices.push(tri.map(|g| uv_base + g as u32));
                }
            }
        }
    }

    Ok(Mesh {
        positions: positions.into_iter().map(to_f32).collect(),
        indices,
        normals,
        normal_indices,
        uvs,
        uv_indices,
    })
}

/// Torus around the y axis: major radius [`TORUS_MAJOR_RADIUS`] (0.75), minor radius
/// [`TORUS_MINOR_RADIUS`] (0.25), so it spans [-1,1] in x and z and [-0.25, 0.25] in y.
/// 2n segments around the major circle, n around the tube.
///
/// With phi the longitude (module conventions) and theta the angle around the tube, measured
/// from the outer equator towards +y, the point is
/// `(R + r cos theta) (cos phi, 0, -sin phi) + r sin theta (0, 1, 0)`, the normal
/// `cos theta (cos phi, 0, -sin phi) + sin theta (0, 1, 0)`, and the uv
/// `(phi / (2 pi), theta / (2 pi))`. Both seams are shared by index.
pub fn torus(n: u32) -> Result<Mesh, String> {
    check_min("torus", n, TORUS_MIN_N)?;
    let (major, minor) = (2 * n, n);
    let vertex = |k: u32, l: u32| (k % major) * minor + l % minor;
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for k in 0..major {
        let (cos_phi, sin_phi) = unit_circle(k, major);
        let radial = DVec3::new(cos_phi, 0.0, -sin_phi);
        for l in 0..minor {
            let (cos_theta, sin_theta) = unit_circle(l, minor);
            let normal = cos_theta * radial + sin_theta * DVec3::Y;
            positions.push(TORUS_MAJOR_RADIUS * radial + TORUS_MINOR_RADIUS * normal);
            normals.push(to_f32(normal));
        }
    }
    let mut uvs = Vec::new();
    for k in 0..=major {
        for l in 0..=minor {
            uvs.push(uv(k as f64 / major as f64, l as f64 / minor as f64));
        }
    }
    let uv_at = |k: u32, l: u32| k * (minor + 1) + l;

    let mut indices = Vec::new();
    let mut uv_indices = Vec::new();
    for k in 0..major {
        for l in 0..minor {
            // d c (l + 1)
            // a b (l); phi (k) grows to the right and theta (l) upwards seen from outside
            let [a, b, c, d] = [(k, l), (k + 1, l), (k + 1, l + 1), (k, l + 1)];
            for tri in [[a, b, c], [a, c, d]] {
                indices.push(tri.map(|(k, l)| vertex(k, l)));
                uv_indices.push(tri.map(|(k, l)| uv_at(k, l)));
            }
        }
    }

    Ok(Mesh {
        positions: positions.into_iter().map(to_f32).collect(),
        normal_indices: indices.clone(),
        indices,
        normals,
        uvs,
        uv_indices,
    })
}

fn check_min(shape: &str, n: u32, min: u32) -> Result<(), String> {
    if n < min {
        Err(format!("{shape}: n = {n}: must be at least {min}"))
    } else {
        Ok(())
    }
}

/// `(cos, sin)` of the angle `2 pi k / m`, computed from the first half-quadrant and mirrored:
/// multiples of 45 degrees are exact and the quadrants are exact mirror images.
fn unit_circle(k: u32, m: u32) -> (f64, f64) {
    let (k, m) = (u64::from(k % m), u64::from(m));
    // angle = (quadrant + rem / m) * pi / 2
    let (quadrant, rem) = ((4 * k) / m, (4 * k) % m);
    let (c, s) = match (2 * rem).cmp(&m) {
        std::cmp::Ordering::Equal => (FRAC_1_SQRT_2, FRAC_1_SQRT_2),
        std::cmp::Ordering::Less => {
            let t = FRAC_PI_2 * rem as f64 / m as f64;
            (t.cos(), t.sin())
        }
        std::cmp::Ordering::Greater => {
            let t = FRAC_PI_2 * (m - rem) as f64 / m as f64;
            (t.sin(), t.cos())
        }
    };
    match quadrant {
        0 => (c, s),
        1 => (-s, c),
        2 => (-c, -s),
        _ => (s, -c),
    }
}

/// y of stack boundary i of n on [-1, 1], exact and symmetric about 0.
fn stack_y(i: u32, n: u32) -> f64 {
    (2.0 * i as f64 - n as f64) / n as f64
}

/// The one f64 -> f32 cast of a vertex; `+ 0.0` turns -0 into +0 so equal points have equal
/// bits.
fn to_f32(p: DVec3) -> Vec3 {
    (p + DVec3::ZERO).as_vec3()
}

fn uv(u: f64, v: f64) -> Vec2 {
    Vec2::new(u as f32, v as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// uv and coordinate values in [-1, 1] rounded to f32 are within 6e-8 of the f64 value.
    const F32_TOL: f64 = 1e-6;

    #[test]
    fn unit_circle_is_exact_at_multiples_of_45_degrees() {
        assert_eq!(unit_circle(0, 8), (1.0, 0.0));
        assert_eq!(unit_circle(2, 8), (-0.0, 1.0));
        assert_eq!(unit_circle(4, 8), (-1.0, -0.0));
        assert_eq!(unit_circle(6, 8), (0.0, -1.0));
        assert_eq!(unit_circle(1, 8), (FRAC_1_SQRT_2, FRAC_1_SQRT_2));
        assert_eq!(unit_circle(8, 8), (1.0, 0.0));
    }

    #[test]
    fn unit_circle_quadrants_are_mirror_images() {
        let m = 24;
        for k in 0..m {
            let (c, s) = unit_circle(k, m);
            if k <= m / 2 {
                // phi and pi - phi
                let (c2, s2) = unit_circle(m / 2 - k, m);
                assert_eq!((c, s), (-c2, s2), "k = {k}");
            }
            // phi and -phi
            let (c3, s3) = unit_circle(m - k, m);
            assert_eq!((c, s), (c3, -s3), "k = {k}");
        }
    }

    #[test]
    fn below_minimum_is_an_error_naming_the_minimum() {
        assert!(tess_sphere(1).unwrap_err().contains("at least 2"));
        assert!(cylinder(1, true).unwrap_err().contains("at least 2"));
        assert!(box_shape(0).unwrap_err().contains("at least 1"));
        assert!(torus(2).unwrap_err().contains("at least 3"));
        assert!(tess_sphere(2).is_ok() && cylinder(2, false).is_ok());
        assert!(box_shape(1).is_ok() && torus(3).is_ok());
    }

    #[test]
    fn sphere_uv_follows_the_documented_formula() {
        let m = tess_sphere(6).unwrap();
        for (f, tri) in m.indices.iter().enumerate() {
            for (c, &i) in tri.iter().enumerate() {
                let p = m.positions[i as usize].as_dvec3();
                let t = m.uvs[m.uv_indices[f][c] as usize].as_dvec2();
                let v = 1.0 - p.y.clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
                assert!((t.y - v).abs() < F32_TOL, "v {t} at {p}");
                if p.y.abs() < 1.0 {
                    let mut phi = (-p.z).atan2(p.x);
                    if phi < 0.0 {
                        phi += std::f64::consts::TAU;
                    }
                    let u = phi / std::f64::consts::TAU;
                    // The seam vertex u = 0 appears as u = 1 on the triangles east of it.
                    assert!(
                        (t.x - u).abs() < F32_TOL || (t.x - 1.0).abs() < F32_TOL && u < F32_TOL
                    );
                }
            }
        }
    }

    #[test]
    fn sphere_poles_are_single_vertices() {
        let m = tess_sphere(5).unwrap();
        let poles = m.positions.iter().filter(|p| p.y.abs() == 1.0).count();
        assert_eq!(poles, 2);
        assert_eq!(m.triangle_count(), 4 * 5 * 4);
    }

    #[test]
    fn cylinder_cap_uvs_follow_the_documented_projection() {
        let m = cylinder(4, true).unwrap();
        for (f, tri) in m.indices.iter().enumerate() {
            let normal = m.normals[m.normal_indices[f][0] as usize];
            if normal.y == 0.0 {
                continue;
            }
            for (c, &i) in tri.iter().enumerate() {
                let p = m.positions[i as usize];
                let t = m.uvs[m.uv_indices[f][c] as usize];
                let v = if normal.y > 0.0 { 1.0 - p.z } else { 1.0 + p.z };
                assert!(
                    (t - Vec2::new((p.x + 1.0) / 2.0, v / 2.0))
                        .abs()
                        .max_element()
                        < F32_TOL as f32
                );
            }
        }
    }

    #[test]
    fn box_uvs_follow_the_documented_table() {
        let m = box_shape(3).unwrap();
        for (f, tri) in m.indices.iter().enumerate() {
            let nrm = m.normals[m.normal_indices[f][0] as usize];
            for (c, &i) in tri.iter().enumerate() {
                let p = m.positions[i as usize];
                let t = m.uvs[m.uv_indices[f][c] as usize];
                let h = |x: f32| (x + 1.0) / 2.0;
                let expected = match nrm.to_array() {
                    [1.0, _, _] => Vec2::new(h(-p.z), h(p.y)),
                    [-1.0, _, _] => Vec2::new(h(p.z), h(p.y)),
                    [_, 1.0, _] => Vec2::new(h(p.x), h(-p.z)),
                    [_, -1.0, _] => Vec2::new(h(p.x), h(p.z)),
                    [_, _, 1.0] => Vec2::new(h(p.x), h(p.y)),
                    _ => Vec2::new(h(-p.x), h(p.y)),
                };
                assert!(
                    (t - expected).abs().max_element() < F32_TOL as f32,
                    "{nrm} {p} {t}"
                );
            }
        }
    }

    #[test]
    fn torus_points_lie_on_the_torus() {
        let m = torus(5).unwrap();
        for p in &m.positions {
            let p = p.as_dvec3();
            let ring = (p.x.hypot(p.z) - TORUS_MAJOR_RADIUS).hypot(p.y);
            assert!((ring - TORUS_MINOR_RADIUS).abs() < F32_TOL);
        }
    }
}
