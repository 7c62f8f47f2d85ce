//! Properties every built-in shape must have, for several resolutions: valid, unit normals,
//! uvs in [0,1], closed and consistently oriented where the shape is closed, volume
//! converging to the analytic one, outward normals.

use std::collections::{HashMap, HashSet};
use std::f64::consts::PI;

use refshade::scene::mesh::Mesh;
use refshade::scene::shapes::{
    TORUS_MAJOR_RADIUS, TORUS_MINOR_RADIUS, box_shape, cylinder, tess_sphere, torus,
};
use refshade::scene::teapot::teapot;

/// A unit f64 normal rounded to f32 has each component within 2^-24 relative, so its length
/// is within about 1e-7 of 1; 1e-6 leaves a margin.
const UNIT_TOL: f32 = 1e-6;

/// Vertices are f64 points rounded once to f32: 2^-24 relative for coordinates up to 1.
const POSITION_TOL: f32 = 1e-7;

type Shape = fn(u32) -> Result<Mesh, String>;

fn capped_cylinder(n: u32) -> Result<Mesh, String> {
    cylinder(n, true)
}

fn open_cylinder(n: u32) -> Result<Mesh, String> {
    cylinder(n, false)
}

/// (name, constructor, resolutions, analytic volume if closed, Euler characteristic)
fn closed_shapes() -> Vec<(&'static str, Shape, Vec<u32>, f64, i64)> {
    let (big_r, r) = (TORUS_MAJOR_RADIUS, TORUS_MINOR_RADIUS);
    vec![
        (
            "sphere",
            tess_sphere as Shape,
            vec![2, 3, 4, 8, 16, 32],
            4.0 / 3.0 * PI,
            2,
        ),
        (
            "capped cylinder",
            capped_cylinder,
            vec![2, 3, 4, 8, 16, 32],
            2.0 * PI,
            2,
        ),
        ("box", box_shape, vec![1, 2, 3, 8, 16], 8.0, 2),
        (
            "torus",
            torus,
            vec![3, 4, 6, 12, 24, 48],
            2.0 * PI * PI * big_r * r * r,
            0,
        ),
    ]
}

fn all_shapes() -> Vec<(&'static str, Shape, Vec<u32>)> {
    let mut shapes: Vec<(&'static str, Shape, Vec<u32>)> = closed_shapes()
        .into_iter()
        .map(|(name, f, ns, _, _)| (name, f, ns))
        .collect();
    shapes.push(("open cylinder", open_cylinder, vec![2, 3, 8]));
    shapes.push(("teapot", teapot, vec![2, 3, 6]));
    shapes
}

fn directed_edges(m: &Mesh) -> HashMap<(u32, u32), usize> {
    let mut edges = HashMap::new();
    for tri in &m.indices {
        for c in 0..3 {
            *edges.entry((tri[c], tri[(c + 1) % 3])).or_insert(0) += 1;
        }
    }
    edges
}

fn undirected_edges(m: &Mesh) -> HashMap<(u32, u32), usize> {
    let mut edges = HashMap::new();
    for (&(a, b), &count) in &directed_edges(m) {
        *edges.entry((a.min(b), a.max(b))).or_insert(0) += count;
    }
    edges
}

/// Divergence theorem: the sum of the signed volumes of the tetrahedra (origin, triangle).
fn signed_volume(m: &Mesh) -> f64 {
    (0..m.triangle_count())
        .map(|f| {
            let [a, b, c] = m.corners(f).map(|p| p.as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn centroid(m: &Mesh) -> glam::DVec3 {
    m.positions
        .iter()
        .map(|p| p.as_dvec3())
        .sum::<glam::DVec3>()
        / m.positions.len() as f64
}

#[test]
fn every_shape_is_a_valid_mesh_with_unit_normals_and_uvs_in_the_unit_square() {
    for (name, shape, ns) in all_shapes() {
        for n in ns {
            let m = shape(n).unwrap();
            m.check().unwrap_or_else(|e| panic!("{name} n = {n}: {e}"));
            assert!(m.has_normals() && m.has_uvs(), "{name} n = {n}");
            for normal in &m.normals {
                assert!(normal.is_finite(), "{name} n = {n}: {normal}");
                assert!(
                    (normal.length() - 1.0).abs() < UNIT_TOL,
                    "{name} n = {n}: {normal}"
                );
            }
            for uv in &m.uvs {
                assert!(
                    (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y),
                    "{name}"
                );
            }
            for p in &m.positions {
                assert!(
                    p.abs().max_element() <= 1.0 + POSITION_TOL,
                    "{name} n = {n}: {p}"
                );
            }
            // Seams and poles share positions by index: no position is stored twice.
            let distinct: HashSet<[u32; 3]> = m
                .positions
                .iter()
                .map(|p| p.to_array().map(f32::to_bits))
                .collect();
            assert_eq!(distinct.len(), m.positions.len(), "{name} n = {n}");
            for f in 0..m.triangle_count() {
                let [a, b, c] = m.corners(f).map(|p| p.as_dvec3());
                assert!(
                    (b - a).cross(c - a) != glam::DVec3::ZERO,
                    "{name} n = {n}: face {f}"
                );
            }
        }
    }
}

#[test]
fn every_shape_is_consistently_oriented() {
    for (name, shape, ns) in all_shapes() {
        for n in ns {
            let m = shape(n).unwrap();
            for (edge, count) in directed_edges(&m) {
                assert_eq!(count, 1, "{name} n = {n}: directed edge {edge:?}");
            }
        }
    }
}

#[test]
fn closed_shapes_are_closed_with_the_right_topology() {
    for (name, shape, ns, _, euler) in closed_shapes() {
        for n in ns {
            let m = shape(n).unwrap();
            let edges = undirected_edges(&m);
            for (edge, &count) in &edges {
                assert_eq!(count, 2, "{name} n = {n}: edge {edge:?}");
            }
            // Every position is used, and V - E + F is 2 for a sphere, 0 for a torus.
            let used: HashSet<u32> = m.indices.iter().flatten().copied().collect();
            assert_eq!(used.len(), m.positions.len(), "{name} n = {n}");
            let chi = m.positions.len() as i64 - edges.len() as i64 + m.triangle_count() as i64;
            assert_eq!(chi, euler, "{name} n = {n}");
        }
    }
}

#[test]
fn open_cylinder_is_open_only_at_its_two_rims() {
    for n in [2, 5, 9] {
        let m = cylinder(n, false).unwrap();
        let edges = undirected_edges(&m);
        let boundary: Vec<_> = edges.iter().filter(|&(_, &c)| c == 1).collect();
        assert_eq!(boundary.len(), 2 * 2 * n as usize);
        for (&(a, b), _) in boundary {
            let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
            assert!(pa.y.abs() == 1.0 && pb.y == pa.y, "{pa} {pb}");
        }
        assert!(edges.values().all(|&c| c <= 2));
    }
}

#[test]
fn volume_converges_to_the_analytic_volume() {
    for (name, shape, ns, exact, _) in closed_shapes() {
        let mut previous: Option<(u32, f64)> = None;
        for n in ns {
            let m = shape(n).unwrap();
            let error = (signed_volume(&m) - exact).abs() / exact;
            if name == "box" {
                // Flat faces: exact for every n, up to f64 rounding of a sum of 12 n^2 terms
                // (measured 5e-14 at n = 16).
                const BOX_VOLUME_REL_TOL: f64 = 1e-12;
                assert!(error < BOX_VOLUME_REL_TOL, "box n = {n}: {error}");
                continue;
            }
            if let Some((n0, e0)) = previous {
                assert!(
                    error < e0,
                    "{name} n = {n}: error {error} >= {e0} at n = {n0}"
                );
                // Inscribed polyhedra converge at second order: doubling n divides the error
                // by 4 (measured ratios 0.250-0.270 for n >= 4); 0.3 allows the higher-order
                // terms and fails at first order.
                const SECOND_ORDER_RATIO: f64 = 0.3;
                if n == 2 * n0 && n0 >= 4 {
                    assert!(
                        error < SECOND_ORDER_RATIO * e0,
                        "{name} n = {n}: {error} vs {e0}"
                    );
                }
            }
            previous = Some((n, error));
        }
    }
}

#[test]
fn sphere_and_box_normals_point_away_from_the_centroid() {
    let shapes: [(&str, Shape, &[u32]); 2] = [
        ("sphere", tess_sphere, &[2, 3, 8]),
        ("box", box_shape, &[1, 2, 5]),
    ];
    for (name, shape, ns) in shapes {
        for &n in ns {
            let m = shape(n).unwrap();
            let c = centroid(&m);
            for (f, tri) in m.indices.iter().enumerate() {
                for (k, &i) in tri.iter().enumerate() {
                    let p = m.positions[i as usize].as_dvec3();
                    let normal = m.normals[m.normal_indices[f][k] as usize].as_dvec3();
                    assert!(normal.dot(p - c) > 0.0, "{name} n = {n}: {normal} at {p}");
                }
            }
        }
    }
}

#[test]
fn shading_normals_agree_with_the_winding() {
    // Each corner's normal is on the front side of its triangle (CCW seen from outside).
    // The teapot's spout lip curls over within a few hundredths of its size, so coarse
    // triangles there span the fold: measured, corners disagree for n <= 5, never from n = 6.
    let mut shapes = all_shapes();
    shapes.retain(|s| s.0 != "teapot");
    shapes.push(("teapot", teapot, vec![6, 7, 12]));
    for (name, shape, ns) in shapes {
        for n in ns {
            let m = shape(n).unwrap();
            for (f, normal_index) in m.normal_indices.iter().enumerate() {
                let [a, b, c] = m.corners(f).map(|p| p.as_dvec3());
                let face = (b - a).cross(c - a);
                for &k in normal_index {
                    let normal = m.normals[k as usize].as_dvec3();
                    assert!(normal.dot(face) > 0.0, "{name} n = {n}: face {f}");
                }
            }
        }
    }
}

#[test]
fn shapes_below_their_minimum_resolution_are_errors() {
    for (name, shape, ns) in all_shapes() {
        let min = ns[0];
        let err = shape(min - 1).unwrap_err();
        assert!(err.contains(&format!("at least {min}")), "{name}: {err}");
    }
}
