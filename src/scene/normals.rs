//! Vertex normals averaged from face normals, for meshes that come without normals (the
//! course: a vertex normal is the normalised sum of the normals of the faces around it).
//!
//! Everything is computed in f64 from the f32 positions and cast to f32 once.
//!
//! - **Weighting** ([`NormalWeighting`]): uniform (the course), area, or corner angle
//!   (Thürmer & Wüthrich 1998, the only one of the three that does not depend on how a surface
//!   was triangulated: hard-cases C2).
//! - **Crease angle**: with `Some(crease_deg)`, a face's corner averages only the faces around
//!   that position whose normals are within `crease_deg` of its own (itself included), so hard
//!   edges stay sharp. `0` gives faceted normals, and so do a negative or NaN angle (no face
//!   qualifies, and the fallback below is the face's own normal); `180` gives the same
//!   result as `None`.
//! - **Degenerate faces** (cross product exactly 0 in f64) have no normal and add nothing to
//!   any sum (hard-cases C3). A sum that vanishes or cancels (its length at most
//!   [`CANCEL_REL`] times the sum of the lengths of its terms, e.g. a +z and a -z face sharing
//!   vertices) has no meaningful direction; such a corner falls back, in this order, to: its
//!   own face's normal; the normal of the lowest-numbered non-degenerate face at that position;
//!   the same at the face's other corners (first corner first); [`FALLBACK_NORMAL`] `(0, 0, 1)`.
//!   The result is never NaN or zero.
//! - Corners of degenerate faces, which have no normal to compare against a crease angle, get
//!   the position's normal averaged over all its faces (as without a crease angle).

use std::collections::HashMap;

use glam::DVec3;

use crate::scene::mesh::Mesh;

/// How each face's normal is weighted in the sum at a vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalWeighting {
    /// Unit face normals (the course's formula).
    Uniform,
    /// Unnormalised cross products, i.e. twice the face area times the unit normal.
    Area,
    /// Unit face normal times the face's angle at that corner (Thürmer & Wüthrich, "Computing
    /// Vertex Normals from Polygonal Facets", JGT 3(1), 1998). Tessellation invariant.
    Angle,
}

/// A sum of face normals whose length is at most this fraction of the summed lengths of its
/// terms is treated as cancelled. f64 rounding of a sum of k unit terms is about k * 1e-16 of
/// the total, so 1e-9 is far above the noise; a genuine sum that short means the faces are
/// within 1e-9 rad of being back to back, where no average direction is meaningful either.
pub const CANCEL_REL: f64 = 1e-9;

/// The last-resort normal, for a position with no non-degenerate face.
pub const FALLBACK_NORMAL: DVec3 = DVec3::Z;

/// Unit normal of the triangle (p0, p1, p2), counter-clockwise front; `None` when its area is
/// exactly zero (or a coordinate is not finite).
pub fn face_normal(p0: DVec3, p1: DVec3, p2: DVec3) -> Option<DVec3> {
    normalize_robust((p1 - p0).cross(p2 - p0))
}

/// `v / |v|`, exact to rounding for any non-zero finite `v`: `v` is first divided by its
/// largest |component|, so `v . v` can neither underflow nor overflow (hard-cases C1).
/// `None` for a zero or non-finite `v`.
pub fn normalize_robust(v: DVec3) -> Option<DVec3> {
    // `max_element` skips NaN (f64::max returns the other operand), hence `is_finite` first.
    let m = v.abs().max_element();
    if !(v.is_finite() && m > 0.0) {
        return None;
    }
    let s = v / m;
    Some(s / s.length())
}

/// A copy of `mesh` whose `normals` / `normal_indices` (any existing ones are replaced) hold
/// vertex normals averaged from the face normals; see the module documentation for the
/// weighting, the crease angle and the fallbacks. Identical normals are stored once.
///
/// `mesh` must pass [`Mesh::check`].
pub fn compute_vertex_normals(
    mesh: &Mesh,
    weighting: NormalWeighting,
    crease_deg: Option<f64>,
) -> Mesh {
    let faces = &mesh.indices;
    let corners = |f: usize| faces[f].map(|i| mesh.positions[i as usize].as_dvec3());

    // Per face: unit normal (None if degenerate) and the weighted normal at each corner.
    let mut unit = Vec::with_capacity(faces.len());
    let mut weighted = Vec::with_capacity(faces.len());
    for f in 0..faces.len() {
        let p = corners(f);
        let cross = (p[1] - p[0]).cross(p[2] - p[0]);
        let n = normalize_robust(cross);
        unit.push(n);
        weighted.push(match n {
            None => [DVec3::ZERO; 3],
            Some(n) => std::array::from_fn(|c| match weighting {
                NormalWeighting::Uniform => n,
                NormalWeighting::Area => cross,
                NormalWeighting::Angle => {
                    let a = p[(c + 1) % 3] - p[c];
                    let b = p[(c + 2) % 3] - p[c];
                    corner_angle(a, b) * n
                }
            }),
        });
    }

    // The (face, corner) pairs at each position, faces in increasing order.
    let mut around: Vec<Vec<(u32, u8)>> = vec![Vec::new(); mesh.positions.len()];
    for (f, tri) in faces.iter().enumerate() {
        for (c, &i) in tri.iter().enumerate() {
            around[i as usize].push((f as u32, c as u8));
        }
    }

    // Weighted sum over the faces at a position accepted by `keep`; None if it cancels.
    let average = |i: usize, keep: &dyn Fn(DVec3) -> bool| -> Option<DVec3> {
        let (mut sum, mut total) = (DVec3::ZERO, 0.0);
        for &(g, c) in &around[i] {
            if let Some(n) = unit[g as usize]
                && keep(n)
            {
                let w = weighted[g as usize][c as usize];
                sum += w;
                total += w.length();
            }
        }
        if sum.length() > CANCEL_REL * total {
            normalize_robust(sum)
        } else {
            None
        }
    };
    let first_at = |i: u32| {
        around[i as usize]
            .iter()
            .find_map(|&(g, _)| unit[g as usize])
    };
    let fallback = |f: usize, i: u32| -> DVec3 {
        unit[f]
            .or_else(|| first_at(i))
            .or_else(|| faces[f].iter().find_map(|&j| first_at(j)))
            .unwrap_or(FALLBACK_NORMAL)
    };

    let smooth: Vec<Option<DVec3>> = (0..mesh.positions.len())
        .map(|i| average(i, &|_| true))
        .collect();
    let crease_rad = crease_deg.map(f64::to_radians);

    let mut normals = Vec::new();
    let mut index_of: HashMap<[u32; 3], u32> = HashMap::new();
    let mut normal_indices = Vec::with_capacity(faces.len());
    for (f, tri) in faces.iter().enumerate() {
        let corner_normals = tri.map(|i| {
            let n = match (crease_rad, unit[f]) {
                (Some(crease), Some(nf)) => {
                    average(i as usize, &|ng| corner_angle(nf, ng) <= crease)
                }
                _ => smooth[i as usize],
            };
            let n = n.unwrap_or_else(|| fallback(f, i));
            let n = (n + DVec3::ZERO).as_vec3();
            let next = normals.len() as u32;
            *index_of
                .entry(n.to_array().map(f32::to_bits))
                .or_insert_with(|| {
                    normals.push(n);
                    next
                })
        });
        normal_indices.push(corner_normals);
    }

    Mesh {
        positions: mesh.positions.clone(),
        indices: mesh.indices.clone(),
        normals,
        normal_indices,
        uvs: mesh.uvs.clone(),
        uv_indices: mesh.uv_indices.clone(),
    }
}

/// Angle between `a` and `b` in [0, pi], accurate also for tiny angles, where
/// `acos(a . b)` loses all digits (hard-cases C2; pbrt-v4 `AngleBetween` solves the same
/// problem differently).
fn corner_angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::shapes::{box_shape, tess_sphere};
    use glam::Vec3;

    /// A unit f64 vector rounded to f32 has each component within 2^-24 relative, so its
    /// length is within about 1e-7 of 1.
    const UNIT_TOL: f64 = 1e-6;

    fn mesh(positions: &[[f32; 3]], indices: &[[u32; 3]]) -> Mesh {
        Mesh {
            positions: positions.iter().map(|&p| Vec3::from_array(p)).collect(),
            indices: indices.to_vec(),
            ..Mesh::default()
        }
    }

    fn unit_f64(v: Vec3) -> DVec3 {
        normalize_robust(v.as_dvec3()).expect("non-zero")
    }

    fn corner_normal(m: &Mesh, f: usize, c: usize) -> DVec3 {
        m.normals[m.normal_indices[f][c] as usize].as_dvec3()
    }

    fn assert_all_unit(m: &Mesh) {
        m.check().unwrap();
        assert_eq!(m.normal_indices.len(), m.indices.len());
        for n in &m.normals {
            assert!(
                n.is_finite() && (n.as_dvec3().length() - 1.0).abs() < UNIT_TOL,
                "{n}"
            );
        }
    }

    fn degrees_between(a: DVec3, b: DVec3) -> f64 {
        corner_angle(a, b).to_degrees()
    }

    /// The five triangles of a unit cube that meet at the corner c = (1,1,1), split as in
    /// hard-cases C2: c is in two triangles of the x = 1 and y = 1 faces and in one of z = 1.
    fn cube_corner() -> Mesh {
        mesh(
            &[
                [1.0, 1.0, 1.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [1.0, 0.0, 1.0],
                [0.0, 1.0, 0.0],
                [0.0, 1.0, 1.0],
            ],
            &[
                // x = 1, split along (1,0,0)-(1,1,1)
                [0, 1, 2],
                [0, 3, 1],
                // y = 1, split along (0,1,0)-(1,1,1)
                [0, 2, 4],
                [0, 4, 5],
                // z = 1, split along (1,0,1)-(0,1,1): c is in one triangle
                [0, 5, 3],
            ],
        )
    }

    #[test]
    fn cube_corner_uniform_and_area_are_off_the_diagonal_angle_is_exact() {
        // Uniform and area sums are (2,2,1) up to scale: acos(5 / (3 sqrt 3)) = 15.793 deg
        // (hard-cases C2 measured 15.79 deg).
        let expected_off_deg = (5.0 / (3.0 * 3f64.sqrt())).acos().to_degrees();
        // f32 output: about 1e-7 rad of rounding, i.e. 1e-5 deg.
        const DEG_TOL: f64 = 1e-4;
        let diagonal = DVec3::ONE.normalize();
        for (weighting, off_deg) in [
            (NormalWeighting::Uniform, expected_off_deg),
            (NormalWeighting::Area, expected_off_deg),
            (NormalWeighting::Angle, 0.0),
        ] {
            let m = compute_vertex_normals(&cube_corner(), weighting, None);
            assert_all_unit(&m);
            let n = corner_normal(&m, 0, 0);
            let off = degrees_between(n, diagonal);
            assert!((off - off_deg).abs() < DEG_TOL, "{weighting:?}: {off} deg");
        }
        // The note gives two decimals.
        assert!((expected_off_deg - 15.79).abs() < 0.005);
    }

    #[test]
    fn sphere_normals_approach_the_analytic_normal_as_n_grows() {
        for weighting in [
            NormalWeighting::Uniform,
            NormalWeighting::Area,
            NormalWeighting::Angle,
        ] {
            let mut previous = f64::INFINITY;
            for n in [4, 8, 16, 32] {
                let sphere = Mesh {
                    normals: Vec::new(),
                    normal_indices: Vec::new(),
                    ..tess_sphere(n).unwrap()
                };
                let m = compute_vertex_normals(&sphere, weighting, None);
                assert_all_unit(&m);
                let mut worst: f64 = 0.0;
                for (f, tri) in m.indices.iter().enumerate() {
                    for (c, &i) in tri.iter().enumerate() {
                        let exact = unit_f64(m.positions[i as usize]);
                        worst = worst.max(corner_angle(corner_normal(&m, f, c), exact));
                    }
                }
                // Each face normal of a triangle inscribed in the sphere points at its
                // circumcentre, at most about the grid spacing pi / n from each of its
                // vertices; a positive combination of such normals stays in that cone.
                let bound = std::f64::consts::PI / n as f64;
                assert!(worst < bound, "{weighting:?} n = {n}: {worst} rad");
                // And it shrinks with n: uniform and area weighting are first order here
                // (each quad is split along one diagonal, so no vertex neighbourhood is
                // symmetric; measured ratios 0.42-0.48 per doubling), angle weighting about
                // second order (0.25-0.37). 0.6 accepts first order with a margin.
                assert!(worst < 0.6 * previous, "{weighting:?} n = {n}: {worst} rad");
                previous = worst;
            }
        }
    }

    #[test]
    fn crease_30_deg_keeps_box_faces_flat() {
        let stripped = Mesh {
            normals: Vec::new(),
            normal_indices: Vec::new(),
            ..box_shape(3).unwrap()
        };
        for weighting in [
            NormalWeighting::Uniform,
            NormalWeighting::Area,
            NormalWeighting::Angle,
        ] {
            let m = compute_vertex_normals(&stripped, weighting, Some(30.0));
            assert_all_unit(&m);
            for f in 0..m.indices.len() {
                let [a, b, c] = m.corners(f).map(|p| p.as_dvec3());
                let face = face_normal(a, b, c).unwrap();
                for corner in 0..3 {
                    // Axis-aligned faces: the cross product is exactly on the axis.
                    assert_eq!(corner_normal(&m, f, corner), face, "{weighting:?} face {f}");
                }
            }
            assert_eq!(m.normals.len(), 6);
        }
        // Without the crease the box corners are smoothed, so the test above can fail.
        let smooth = compute_vertex_normals(&stripped, NormalWeighting::Angle, None);
        let corner_at = (0..smooth.indices.len())
            .flat_map(|f| (0..3).map(move |c| (f, c)))
            .find(|&(f, c)| smooth.positions[smooth.indices[f][c] as usize] == Vec3::ONE)
            .unwrap();
        let n = corner_normal(&smooth, corner_at.0, corner_at.1);
        assert!(degrees_between(n, DVec3::ONE) < 1e-4);
    }

    #[test]
    fn collinear_triangle_gets_a_finite_unit_normal() {
        // hard-cases C3: cross product 0, a naive normalize gives NaN.
        let line = mesh(&[[0.0; 3], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]], &[[0, 1, 2]]);
        // A repeated index: a zero edge, whose naive corner angle is NaN.
        let repeated = mesh(&[[0.0; 3], [1.0, 0.0, 0.0]], &[[0, 1, 1]]);
        for m in [line, repeated] {
            for weighting in [
                NormalWeighting::Uniform,
                NormalWeighting::Area,
                NormalWeighting::Angle,
            ] {
                for crease in [None, Some(30.0)] {
                    let out = compute_vertex_normals(&m, weighting, crease);
                    assert_all_unit(&out);
                    assert_eq!(corner_normal(&out, 0, 0), FALLBACK_NORMAL);
                }
            }
        }
    }

    #[test]
    fn degenerate_face_takes_its_neighbours_normal() {
        // A proper triangle in the plane y = 0 (normal +y) and a sliver on its edge, whose
        // apex (0.5, 0, 0) is in no other face.
        let m = mesh(
            &[[0.0; 3], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0]],
            &[[0, 2, 1], [0, 3, 2]],
        );
        let out = compute_vertex_normals(&m, NormalWeighting::Angle, Some(30.0));
        assert_all_unit(&out);
        for f in 0..2 {
            for c in 0..3 {
                assert_eq!(corner_normal(&out, f, c), DVec3::Y, "face {f} corner {c}");
            }
        }
    }

    #[test]
    fn cancelling_normals_fall_back_to_each_face_normal() {
        // hard-cases C3: the same triangle twice, facing +z and -z; the sums are exactly 0.
        let m = mesh(
            &[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2], [0, 2, 1]],
        );
        for weighting in [
            NormalWeighting::Uniform,
            NormalWeighting::Area,
            NormalWeighting::Angle,
        ] {
            let out = compute_vertex_normals(&m, weighting, None);
            assert_all_unit(&out);
            for c in 0..3 {
                assert_eq!(corner_normal(&out, 0, c), DVec3::Z);
                assert_eq!(corner_normal(&out, 1, c), DVec3::NEG_Z);
            }
        }
    }

    #[test]
    fn tiny_and_huge_vectors_normalise_exactly() {
        // hard-cases C1: glam's normalize gives a 5.6 % error at 1e-23 and 0 at 1e20 in f32;
        // the same scale problem appears in f64 near 1e-160 and 1e155.
        let expected = DVec3::new(0.6, 0.8, 0.0);
        // A few ulps of 1 for a division and a square root.
        const TOL: f64 = 4.0 * f64::EPSILON;
        for scale in [1e-300, 1e-160, 1e-23, 1.0, 1e20, 1e155, 1e300] {
            let v = DVec3::new(3.0, 4.0, 0.0) * scale;
            let n = normalize_robust(v).unwrap();
            assert!((n - expected).abs().max_element() < TOL, "{scale}: {n}");
        }
        assert_eq!(normalize_robust(DVec3::ZERO), None);
        assert_eq!(normalize_robust(DVec3::new(f64::NAN, 0.0, 1.0)), None);
        assert_eq!(normalize_robust(DVec3::new(f64::INFINITY, 0.0, 1.0)), None);
    }

    #[test]
    fn face_normal_of_a_micro_triangle_is_exact() {
        let s = 1e-20;
        let n = face_normal(
            DVec3::ZERO,
            DVec3::new(s, 0.0, 0.0),
            DVec3::new(0.0, s, 0.0),
        );
        assert_eq!(n, Some(DVec3::Z));
        let line = face_normal(DVec3::ZERO, DVec3::X, 2.0 * DVec3::X);
        assert_eq!(line, None);
    }

    #[test]
    fn existing_normals_are_replaced_and_other_attributes_kept() {
        let sphere = tess_sphere(3).unwrap();
        let out = compute_vertex_normals(&sphere, NormalWeighting::Uniform, None);
        assert_eq!(out.positions, sphere.positions);
        assert_eq!(out.indices, sphere.indices);
        assert_eq!(out.uvs, sphere.uvs);
        assert_eq!(out.uv_indices, sphere.uv_indices);
        assert_ne!(out.normals, sphere.normals);
        assert_all_unit(&out);
    }
}
