//! The Utah teapot (Martin Newell, 1975), tessellated from its 32 bicubic Bezier patches.
//!
//! The data is the standard public-domain set of 306 control points and 32 patches (rim 4,
//! body 8, handle 4, spout 4, lid 8, bottom 4; the bottom is a later addition that most
//! versions include), typed in with its published 1-based numbering.
//!
//! Frame (the module conventions of [`crate::scene::shapes`]): the data is z-up; it is turned to
//! y-up by `(x, y, z) -> (x, z, -y)` (a rotation of -90 degrees about x, so the lid points +y,
//! the spout +x and the handle -x), then translated and uniformly scaled so that the bounding
//! box of the exact surface is centred at the origin and its largest half-extent (along x,
//! from the handle to the spout tip) is 1. The box is that of the Bezier surface itself,
//! found by subdivision, so it does not depend on `n`; tessellated vertices lie inside it.
//!
//! Tessellation ([`teapot`]): each patch is evaluated in f64 on an (n+1) x (n+1) grid of its
//! parameters `(s, t)`, where `s` runs along a row of the patch's 4 x 4 control points (the
//! fast index of the data) and `t` across rows. The normal is `dP/ds x dP/dt`, outward for
//! every patch of this data set; where a patch collapses to a point (the lid's knob and the
//! bottom's centre, where a whole row of control points is one point) `dP/ds` vanishes and the
//! limit `d2P/dsdt x dP/dt` is used instead. uv = `(s, t)` per patch, so textures are
//! unmirrored seen from outside. Grid points of adjacent patches that agree within
//! [`WELD_REL`] of the size are welded to one vertex, and triangles of zero area (at the
//! collapsed rows) are dropped.
//!
//! How closed it is: every patch boundary that the data shares is welded, so the only open
//! boundaries are those of the data set itself: the rim's inner edge and the lid's outer
//! edge (the lid sits in the opening with a gap), the two ends of the handle and of the
//! spout (tubes that end inside the body, and the spout's mouth). The handle and the spout
//! pass through the body without being trimmed, and the handle touches the body in one
//! shared vertex. The mesh is consistently oriented.

use std::collections::HashMap;

use glam::{DVec3, Vec2, Vec3};

use crate::scene::mesh::Mesh;
use crate::scene::normals::normalize_robust;

/// Number of patches in the data set.
pub const PATCH_COUNT: usize = 32;

/// Smallest `n` for [`teapot`]. At n = 1 the handle and the spout, each two patches around,
/// collapse to flat sheets covered twice (back-to-back triangles on the same positions).
pub const TEAPOT_MIN_N: u32 = 2;

/// Grid points closer than this fraction of the teapot's size (its largest extent, 2) are
/// one vertex. f64 evaluation of the same boundary curve from two patches, possibly in
/// opposite directions, differs by a few ulps (~1e-16); real features are 1e-3 apart.
pub const WELD_REL: f64 = 1e-9;

/// The teapot tessellated with n x n quads per patch (`n >= 2`); see the module
/// documentation for the frame, the normals, the uvs and what is welded.
pub fn teapot(n: u32) -> Result<Mesh, String> {
    if n < TEAPOT_MIN_N {
        return Err(format!("teapot: n = {n}: must be at least {TEAPOT_MIN_N}"));
    }
    let patches = normalized_patches();
    let size = 2.0;
    let mut welder = Welder::new(WELD_REL * size);

    let mut normals: Vec<Vec3> = Vec::new();
    let mut normal_of: HashMap<[u32; 3], u32> = HashMap::new();
    // The same (s, t) grid serves every patch.
    let grid = |k: u32| k as f64 / n as f64;
    let uvs: Vec<Vec2> = (0..=n)
        .flat_map(|i| (0..=n).map(move |j| Vec2::new(grid(j) as f32, grid(i) as f32)))
        .collect();
    let at = |i: u32, j: u32| i * (n + 1) + j;

    let mut indices = Vec::new();
    let mut normal_indices = Vec::new();
    let mut uv_indices = Vec::new();
    for patch in &patches {
        let mut vertex = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
        let mut normal = Vec::with_capacity(vertex.capacity());
        for i in 0..=n {
            for j in 0..=n {
                let (s, t) = (grid(j), grid(i));
                vertex.push(welder.index(patch.point(s, t)));
                let nrm = (patch.normal(s, t) + DVec3::ZERO).as_vec3();
                let next = normals.len() as u32;
                normal.push(
                    *normal_of
                        .entry(nrm.to_array().map(f32::to_bits))
                        .or_insert_with(|| {
                            normals.push(nrm);
                            next
                        }),
                );
            }
        }
        for i in 0..n {
            for j in 0..n {
                // Counter-clockwise in (s, t), i.e. around dP/ds x dP/dt.
                let quad = [at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)];
                for tri in [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]] {
                    let v = tri.map(|g| vertex[g as usize]);
                    let p = v.map(|k| welder.points_f32[k as usize].as_dvec3());
                    if (p[1] - p[0]).cross(p[2] - p[0]) == DVec3::ZERO {
                        continue;
                    }
                    indices.push(v);
                    normal_indices.push(tri.map(|g| normal[g as usize]));
                    uv_indices.push(tri);
                }
            }
        }
    }

    Ok(Mesh {
        positions: welder.points_f32,
        indices,
        normals,
        normal_indices,
        uvs,
        uv_indices,
    })
}

/// A bicubic Bezier patch; `p[i][j]` is control point `4 i + j` of the data's list, `j`
/// along `s` and `i` along `t`.
#[derive(Clone, Copy, Debug)]
struct Patch {
    p: [[DVec3; 4]; 4],
}

impl Patch {
    fn from_data(k: usize) -> Patch {
        let index = PATCHES[k];
        Patch {
            p: std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    let [x, y, z] = VERTICES[usize::from(index[4 * i + j]) - 1];
                    DVec3::new(x, z, -y)
                })
            }),
        }
    }

    fn map(&self, f: impl Fn(DVec3) -> DVec3) -> Patch {
        Patch {
            p: self.p.map(|row| row.map(&f)),
        }
    }

    /// `sum_ij a_i(t) b_j(s) p_ij`.
    fn combine(&self, a: [f64; 4], b: [f64; 4]) -> DVec3 {
        let mut sum = DVec3::ZERO;
        for (i, row) in self.p.iter().enumerate() {
            let mut r = DVec3::ZERO;
            for (j, &q) in row.iter().enumerate() {
                r += b[j] * q;
            }
            sum += a[i] * r;
        }
        sum
    }

    fn point(&self, s: f64, t: f64) -> DVec3 {
        self.combine(bernstein(t), bernstein(s))
    }

    /// Unit outward normal at (s, t), never zero or NaN.
    fn normal(&self, s: f64, t: f64) -> DVec3 {
        if let Some(n) = self.regular_normal(s, t) {
            return n;
        }
        // A singular point of the parametrisation (e.g. a very flat spot of the data): the
        // normal a small step towards the patch centre.
        for step in [1e-6, 1e-4, 1e-2] {
            let (s1, t1) = (s + (0.5 - s) * step, t + (0.5 - t) * step);
            if let Some(n) = self.regular_normal(s1, t1) {
                return n;
            }
        }
        DVec3::Y
    }

    fn regular_normal(&self, s: f64, t: f64) -> Option<DVec3> {
        // Relative to the patch's own size, so the test is scale invariant.
        const SMALL: f64 = 1e-9;
        let (bs, bt) = (bernstein(s), bernstein(t));
        let (ds, dt) = (bernstein_derivative(s), bernstein_derivative(t));
        let p_s = self.combine(bt, ds);
        let p_t = self.combine(dt, bs);
        let size = self.extent();
        if p_s.length() <= SMALL * size {
            // A collapsed row t = t0: p_s ~ (t - t0) p_st, so the normal tends to
            // +-(p_st x p_t), with the sign of t - t0.
            let sign = if t <= 0.5 { 1.0 } else { -1.0 };
            return normalize_robust(sign * self.combine(dt, ds).cross(p_t));
        }
        if p_t.length() <= SMALL * size {
            let sign = if s <= 0.5 { 1.0 } else { -1.0 };
            return normalize_robust(sign * p_s.cross(self.combine(dt, ds)));
        }
        let n = p_s.cross(p_t);
        if n.length() <= SMALL * p_s.length() * p_t.length() {
            return None;
        }
        normalize_robust(n)
    }

    /// Largest coordinate extent of the control net.
    fn extent(&self) -> f64 {
        let all = self.p.iter().flatten();
        let lo = all.clone().fold(DVec3::INFINITY, |a, &b| a.min(b));
        let hi = all.fold(DVec3::NEG_INFINITY, |a, &b| a.max(b));
        (hi - lo).max_element()
    }
}

fn bernstein(t: f64) -> [f64; 4] {
    let u = 1.0 - t;
    [u * u * u, 3.0 * t * u * u, 3.0 * t * t * u, t * t * t]
}

fn bernstein_derivative(t: f64) -> [f64; 4] {
    let u = 1.0 - t;
    [
        -3.0 * u * u,
        3.0 * u * u - 6.0 * t * u,
        6.0 * t * u - 3.0 * t * t,
        3.0 * t * t,
    ]
}

/// The patches in the y-up, unit frame of the module documentation.
fn normalized_patches() -> Vec<Patch> {
    let raw: Vec<Patch> = (0..PATCH_COUNT).map(Patch::from_data).collect();
    let (lo, hi) = surface_bounds(&raw);
    let centre = (lo + hi) / 2.0;
    let scale = 2.0 / (hi - lo).max_element();
    raw.iter()
        .map(|p| p.map(|q| (q - centre) * scale))
        .collect()
}

/// Bounding box of the union of the patch surfaces (not of their control points), to
/// [`BOUNDS_TOL`]: per axis and direction, branch and bound over de Casteljau subdivisions,
/// using that a Bezier patch lies in the convex hull of its control points and interpolates
/// its corners.
fn surface_bounds(patches: &[Patch]) -> (DVec3, DVec3) {
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let nets: Vec<[[f64; 4]; 4]> = patches
                .iter()
                .map(|p| p.p.map(|row| row.map(|q| sign * q[axis])))
                .collect();
            // Corners are points of the surface: a first lower bound of the maximum.
            let mut best = f64::NEG_INFINITY;
            for net in &nets {
                best = best.max(net_corners_max(net));
            }
            for net in &nets {
                max_over_patch(*net, &mut best);
            }
            if sign > 0.0 {
                hi[axis] = best;
            } else {
                lo[axis] = -best;
            }
        }
    }
    (DVec3::from_array(lo), DVec3::from_array(hi))
}

/// The surface bounding box is found to within this, in data units (the teapot is ~6 wide).
const BOUNDS_TOL: f64 = 1e-12;

/// Raises `best` to the maximum of the scalar Bezier patch `net` if that is larger by more
/// than [`BOUNDS_TOL`].
fn max_over_patch(net: [[f64; 4]; 4], best: &mut f64) {
    let mut stack = vec![net];
    while let Some(net) = stack.pop() {
        let upper = net
            .iter()
            .flatten()
            .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        if upper <= *best + BOUNDS_TOL {
            continue;
        }
        for child in split_net(&net) {
            *best = best.max(net_corners_max(&child));
            stack.push(child);
        }
    }
}

fn net_corners_max(net: &[[f64; 4]; 4]) -> f64 {
    net[0][0].max(net[0][3]).max(net[3][0]).max(net[3][3])
}

/// The four quarters of a scalar Bezier patch, split at s = t = 1/2.
fn split_net(net: &[[f64; 4]; 4]) -> [[[f64; 4]; 4]; 4] {
    let rows = net.map(split_curve);
    let halves = [rows.map(|r| r.0), rows.map(|r| r.1)];
    let mut out = [[[0.0; 4]; 4]; 4];
    for (h, half) in halves.iter().enumerate() {
        for j in 0..4 {
            let (a, b) = split_curve([half[0][j], half[1][j], half[2][j], half[3][j]]);
            for i in 0..4 {
                out[h][i][j] = a[i];
                out[2 + h][i][j] = b[i];
            }
        }
    }
    out
}

/// de Casteljau at 1/2.
fn split_curve(p: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let m01 = (p[0] + p[1]) / 2.0;
    let m12 = (p[1] + p[2]) / 2.0;
    let m23 = (p[2] + p[3]) / 2.0;
    let a = (m01 + m12) / 2.0;
    let b = (m12 + m23) / 2.0;
    let c = (a + b) / 2.0;
    ([p[0], m01, a, c], [c, b, m23, p[3]])
}

/// Finds points within `tol` (max norm) of an earlier one; a grid of `tol`-sized cells means
/// only the 27 cells around a point need a look.
struct Welder {
    tol: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
    points: Vec<DVec3>,
    points_f32: Vec<Vec3>,
}

impl Welder {
    fn new(tol: f64) -> Welder {
        Welder {
            tol,
            cells: HashMap::new(),
            points: Vec::new(),
            points_f32: Vec::new(),
        }
    }

    fn index(&mut self, p: DVec3) -> u32 {
        let cell = (p / self.tol).floor().as_i64vec3().to_array();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let key = [cell[0] + dx, cell[1] + dy, cell[2] + dz];
                    for &i in self.cells.get(&key).into_iter().flatten() {
                        if (self.points[i as usize] - p).abs().max_element() <= self.tol {
                            return i;
                        }
                    }
                }
            }
        }
        let i = self.points.len() as u32;
        self.cells.entry(cell).or_default().push(i);
        self.points.push(p);
        self.points_f32.push((p + DVec3::ZERO).as_vec3());
        i
    }
}

/// The 32 patches: 16 control point numbers each (1-based, into [`VERTICES`]), row by row.
#[rustfmt::skip]
const PATCHES: [[u16; 16]; PATCH_COUNT] = [
    // rim
    [  1,   2,   3,   4,   5,   6,   7,   8,   9,  10,  11,  12,  13,  14,  15,  16],
    [  4,  17,  18,  19,   8,  20,  21,  22,  12,  23,  24,  25,  16,  26,  27,  28],
    [ 19,  29,  30,  31,  22,  32,  33,  34,  25,  35,  36,  37,  28,  38,  39,  40],
    [ 31,  41,  42,   1,  34,  43,  44,   5,  37,  45,  46,   9,  40,  47,  48,  13],
    // body
    [ 13,  14,  15,  16,  49,  50,  51,  52,  53,  54,  55,  56,  57,  58,  59,  60],
    [ 16,  26,  27,  28,  52,  61,  62,  63,  56,  64,  65,  66,  60,  67,  68,  69],
    [ 28,  38,  39,  40,  63,  70,  71,  72,  66,  73,  74,  75,  69,  76,  77,  78],
    [ 40,  47,  48,  13,  72,  79,  80,  49,  75,  81,  82,  53,  78,  83,  84,  57],
    [ 57,  58,  59,  60,  85,  86,  87,  88,  89,  90,  91,  92,  93,  94,  95,  96],
    [ 60,  67,  68,  69,  88,  97,  98,  99,  92, 100, 101, 102,  96, 103, 104, 105],
    [ 69,  76,  77,  78,  99, 106, 107, 108, 102, 109, 110, 111, 105, 112, 113, 114],
    [ 78,  83,  84,  57, 108, 115, 116,  85, 111, 117, 118,  89, 114, 119, 120,  93],
    // handle
    [121, 122, 123, 124, 125, 126, 127, 128, 129, 130, 131, 132, 133, 134, 135, 136],
    [124, 137, 138, 121, 128, 139, 140, 125, 132, 141, 142, 129, 136, 143, 144, 133],
    [133, 134, 135, 136, 145, 146, 147, 148, 149, 150, 151, 152,  69, 153, 154, 155],
    [136, 143, 144, 133, 148, 156, 157, 145, 152, 158, 159, 149, 155, 160, 161,  69],
    // spout
    [162, 163, 164, 165, 166, 167, 168, 169, 170, 171, 172, 173, 174, 175, 176, 177],
    [165, 178, 179, 162, 169, 180, 181, 166, 173, 182, 183, 170, 177, 184, 185, 174],
    [174, 175, 176, 177, 186, 187, 188, 189, 190, 191, 192, 193, 194, 195, 196, 197],
    [177, 184, 185, 174, 189, 198, 199, 186, 193, 200, 201, 190, 197, 202, 203, 194],
    // lid
    [204, 204, 204, 204, 207, 208, 209, 210, 211, 211, 211, 211, 212, 213, 214, 215],
    [204, 204, 204, 204, 210, 217, 218, 219, 211, 211, 211, 211, 215, 220, 221, 222],
    [204, 204, 204, 204, 219, 224, 225, 226, 211, 211, 211, 211, 222, 227, 228, 229],
    [204, 204, 204, 204, 226, 230, 231, 207, 211, 211, 211, 211, 229, 232, 233, 212],
    [212, 213, 214, 215, 234, 235, 236, 237, 238, 239, 240, 241, 242, 243, 244, 245],
    [215, 220, 221, 222, 237, 246, 247, 248, 241, 249, 250, 251, 245, 252, 253, 254],
    [222, 227, 228, 229, 248, 255, 256, 257, 251, 258, 259, 260, 254, 261, 262, 263],
    [229, 232, 233, 212, 257, 264, 265, 234, 260, 266, 267, 238, 263, 268, 269, 242],
    // bottom
    [270, 270, 270, 270, 279, 280, 281, 282, 275, 276, 277, 278, 271, 272, 273, 274],
    [270, 270, 270, 270, 282, 289, 290, 291, 278, 286, 287, 288, 274, 283, 284, 285],
    [270, 270, 270, 270, 291, 298, 299, 300, 288, 295, 296, 297, 285, 292, 293, 294],
    [270, 270, 270, 270, 300, 305, 306, 279, 297, 303, 304, 275, 294, 301, 302, 271],
];

/// The 306 control points, z-up, as published. Numbers 205, 206, 216 and 223 (points 0.002
/// from the lid's knob) are not used by any patch.
#[rustfmt::skip]
const VERTICES: [[f64; 3]; 306] = [
    // 1-48: rim
    [1.4, 0.0, 2.4], [1.4, -0.784, 2.4], [0.784, -1.4, 2.4], [0.0, -1.4, 2.4],
    [1.3375, 0.0, 2.53125], [1.3375, -0.749, 2.53125], [0.749, -1.3375, 2.53125], [0.0, -1.3375, 2.53125],
    [1.4375, 0.0, 2.53125], [1.4375, -0.805, 2.53125], [0.805, -1.4375, 2.53125], [0.0, -1.4375, 2.53125],
    [1.5, 0.0, 2.4], [1.5, -0.84, 2.4], [0.84, -1.5, 2.4], [0.0, -1.5, 2.4],
    // 17
    [-0.784, -1.4, 2.4], [-1.4, -0.784, 2.4], [-1.4, 0.0, 2.4],
    [-0.749, -1.3375, 2.53125], [-1.3375, -0.749, 2.53125], [-1.3375, 0.0, 2.53125],
    [-0.805, -1.4375, 2.53125], [-1.4375, -0.805, 2.53125], [-1.4375, 0.0, 2.53125],
    [-0.84, -1.5, 2.4], [-1.5, -0.84, 2.4], [-1.5, 0.0, 2.4],
    // 29
    [-1.4, 0.784, 2.4], [-0.784, 1.4, 2.4], [0.0, 1.4, 2.4],
    [-1.3375, 0.749, 2.53125], [-0.749, 1.3375, 2.53125], [0.0, 1.3375, 2.53125],
    [-1.4375, 0.805, 2.53125], [-0.805, 1.4375, 2.53125], [0.0, 1.4375, 2.53125],
    [-1.5, 0.84, 2.4], [-0.84, 1.5, 2.4], [0.0, 1.5, 2.4],
    // 41
    [0.784, 1.4, 2.4], [1.4, 0.784, 2.4],
    [0.749, 1.3375, 2.53125], [1.3375, 0.749, 2.53125],
    [0.805, 1.4375, 2.53125], [1.4375, 0.805, 2.53125],
    [0.84, 1.5, 2.4], [1.5, 0.84, 2.4],
    // 49-120: body
    [1.75, 0.0, 1.875], [1.75, -0.98, 1.875], [0.98, -1.75, 1.875], [0.0, -1.75, 1.875],
    [2.0, 0.0, 1.35], [2.0, -1.12, 1.35], [1.12, -2.0, 1.35], [0.0, -2.0, 1.35],
    [2.0, 0.0, 0.9], [2.0, -1.12, 0.9], [1.12, -2.0, 0.9], [0.0, -2.0, 0.9],
    // 61
    [-0.98, -1.75, 1.875], [-1.75, -0.98, 1.875], [-1.75, 0.0, 1.875],
    [-1.12, -2.0, 1.35], [-2.0, -1.12, 1.35], [-2.0, 0.0, 1.35],
    [-1.12, -2.0, 0.9], [-2.0, -1.12, 0.9], [-2.0, 0.0, 0.9],
    // 70
    [-1.75, 0.98, 1.875], [-0.98, 1.75, 1.875], [0.0, 1.75, 1.875],
    [-2.0, 1.12, 1.35], [-1.12, 2.0, 1.35], [0.0, 2.0, 1.35],
    [-2.0, 1.12, 0.9], [-1.12, 2.0, 0.9], [0.0, 2.0, 0.9],
    // 79
    [0.98, 1.75, 1.875], [1.75, 0.98, 1.875],
    [1.12, 2.0, 1.35], [2.0, 1.12, 1.35],
    [1.12, 2.0, 0.9], [2.0, 1.12, 0.9],
    // 85
    [2.0, 0.0, 0.45], [2.0, -1.12, 0.45], [1.12, -2.0, 0.45], [0.0, -2.0, 0.45],
    [1.5, 0.0, 0.225], [1.5, -0.84, 0.225], [0.84, -1.5, 0.225], [0.0, -1.5, 0.225],
    [1.5, 0.0, 0.15], [1.5, -0.84, 0.15], [0.84, -1.5, 0.15], [0.0, -1.5, 0.15],
    // 97
    [-1.12, -2.0, 0.45], [-2.0, -1.12, 0.45], [-2.0, 0.0, 0.45],
    [-0.84, -1.5, 0.225], [-1.5, -0.84, 0.225], [-1.5, 0.0, 0.225],
    [-0.84, -1.5, 0.15], [-1.5, -0.84, 0.15], [-1.5, 0.0, 0.15],
    // 106
    [-2.0, 1.12, 0.45], [-1.12, 2.0, 0.45], [0.0, 2.0, 0.45],
    [-1.5, 0.84, 0.225], [-0.84, 1.5, 0.225], [0.0, 1.5, 0.225],
    [-1.5, 0.84, 0.15], [-0.84, 1.5, 0.15], [0.0, 1.5, 0.15],
    // 115
    [1.12, 2.0, 0.45], [2.0, 1.12, 0.45],
    [0.84, 1.5, 0.225], [1.5, 0.84, 0.225],
    [0.84, 1.5, 0.15], [1.5, 0.84, 0.15],
    // 121-161: handle
    [-1.6, 0.0, 2.025], [-1.6, -0.3, 2.025], [-1.5, -0.3, 2.25], [-1.5, 0.0, 2.25],
    [-2.3, 0.0, 2.025], [-2.3, -0.3, 2.025], [-2.5, -0.3, 2.25], [-2.5, 0.0, 2.25],
    [-2.7, 0.0, 2.025], [-2.7, -0.3, 2.025], [-3.0, -0.3, 2.25], [-3.0, 0.0, 2.25],
    [-2.7, 0.0, 1.8], [-2.7, -0.3, 1.8], [-3.0, -0.3, 1.8], [-3.0, 0.0, 1.8],
    // 137
    [-1.5, 0.3, 2.25], [-1.6, 0.3, 2.025],
    [-2.5, 0.3, 2.25], [-2.3, 0.3, 2.025],
    [-3.0, 0.3, 2.25], [-2.7, 0.3, 2.025],
    [-3.0, 0.3, 1.8], [-2.7, 0.3, 1.8],
    // 145
    [-2.7, 0.0, 1.575], [-2.7, -0.3, 1.575], [-3.0, -0.3, 1.35], [-3.0, 0.0, 1.35],
    [-2.5, 0.0, 1.125], [-2.5, -0.3, 1.125], [-2.65, -0.3, 0.9375], [-2.65, 0.0, 0.9375],
    [-2.0, -0.3, 0.9], [-1.9, -0.3, 0.6], [-1.9, 0.0, 0.6],
    // 156
    [-3.0, 0.3, 1.35], [-2.7, 0.3, 1.575],
    [-2.65, 0.3, 0.9375], [-2.5, 0.3, 1.125],
    [-1.9, 0.3, 0.6], [-2.0, 0.3, 0.9],
    // 162-203: spout
    [1.7, 0.0, 1.425], [1.7, -0.66, 1.425], [1.7, -0.66, 0.6], [1.7, 0.0, 0.6],
    [2.6, 0.0, 1.425], [2.6, -0.66, 1.425], [3.1, -0.66, 0.825], [3.1, 0.0, 0.825],
    [2.3, 0.0, 2.1], [2.3, -0.25, 2.1], [2.4, -0.25, 2.025], [2.4, 0.0, 2.025],
    [2.7, 0.0, 2.4], [2.7, -0.25, 2.4], [3.3, -0.25, 2.4], [3.3, 0.0, 2.4],
    // 178
    [1.7, 0.66, 0.6], [1.7, 0.66, 1.425],
    [3.1, 0.66, 0.825], [2.6, 0.66, 1.425],
    [2.4, 0.25, 2.025], [2.3, 0.25, 2.1],
    [3.3, 0.25, 2.4], [2.7, 0.25, 2.4],
    // 186
    [2.8, 0.0, 2.475], [2.8, -0.25, 2.475], [3.525, -0.25, 2.49375], [3.525, 0.0, 2.49375],
    [2.9, 0.0, 2.475], [2.9, -0.15, 2.475], [3.45, -0.15, 2.5125], [3.45, 0.0, 2.5125],
    [2.8, 0.0, 2.4], [2.8, -0.15, 2.4], [3.2, -0.15, 2.4], [3.2, 0.0, 2.4],
    // 198
    [3.525, 0.25, 2.49375], [2.8, 0.25, 2.475],
    [3.45, 0.15, 2.5125], [2.9, 0.15, 2.475],
    [3.2, 0.15, 2.4], [2.8, 0.15, 2.4],
    // 204-269: lid
    [0.0, 0.0, 3.15], [0.0, -0.002, 3.15], [0.002, 0.0, 3.15],
    [0.8, 0.0, 3.15], [0.8, -0.45, 3.15], [0.45, -0.8, 3.15], [0.0, -0.8, 3.15],
    [0.0, 0.0, 2.85],
    [0.2, 0.0, 2.7], [0.2, -0.112, 2.7], [0.112, -0.2, 2.7], [0.0, -0.2, 2.7],
    // 216
    [-0.002, 0.0, 3.15], [-0.45, -0.8, 3.15], [-0.8, -0.45, 3.15], [-0.8, 0.0, 3.15],
    [-0.112, -0.2, 2.7], [-0.2, -0.112, 2.7], [-0.2, 0.0, 2.7],
    // 223
    [0.0, 0.002, 3.15], [-0.8, 0.45, 3.15], [-0.45, 0.8, 3.15], [0.0, 0.8, 3.15],
    [-0.2, 0.112, 2.7], [-0.112, 0.2, 2.7], [0.0, 0.2, 2.7],
    // 230
    [0.45, 0.8, 3.15], [0.8, 0.45, 3.15],
    [0.112, 0.2, 2.7], [0.2, 0.112, 2.7],
    // 234
    [0.4, 0.0, 2.55], [0.4, -0.224, 2.55], [0.224, -0.4, 2.55], [0.0, -0.4, 2.55],
    [1.3, 0.0, 2.55], [1.3, -0.728, 2.55], [0.728, -1.3, 2.55], [0.0, -1.3, 2.55],
    [1.3, 0.0, 2.4], [1.3, -0.728, 2.4], [0.728, -1.3, 2.4], [0.0, -1.3, 2.4],
    // 246
    [-0.224, -0.4, 2.55], [-0.4, -0.224, 2.55], [-0.4, 0.0, 2.55],
    [-0.728, -1.3, 2.55], [-1.3, -0.728, 2.55], [-1.3, 0.0, 2.55],
    [-0.728, -1.3, 2.4], [-1.3, -0.728, 2.4], [-1.3, 0.0, 2.4],
    // 255
    [-0.4, 0.224, 2.55], [-0.224, 0.4, 2.55], [0.0, 0.4, 2.55],
    [-1.3, 0.728, 2.55], [-0.728, 1.3, 2.55], [0.0, 1.3, 2.55],
    [-1.3, 0.728, 2.4], [-0.728, 1.3, 2.4], [0.0, 1.3, 2.4],
    // 264
    [0.224, 0.4, 2.55], [0.4, 0.224, 2.55],
    [0.728, 1.3, 2.55], [1.3, 0.728, 2.55],
    [0.728, 1.3, 2.4], [1.3, 0.728, 2.4],
    // 270-306: bottom
    [0.0, 0.0, 0.0],
    [1.5, 0.0, 0.15], [1.5, 0.84, 0.15], [0.84, 1.5, 0.15], [0.0, 1.5, 0.15],
    [1.5, 0.0, 0.075], [1.5, 0.84, 0.075], [0.84, 1.5, 0.075], [0.0, 1.5, 0.075],
    [1.425, 0.0, 0.0], [1.425, 0.798, 0.0], [0.798, 1.425, 0.0], [0.0, 1.425, 0.0],
    // 283
    [-0.84, 1.5, 0.15], [-1.5, 0.84, 0.15], [-1.5, 0.0, 0.15],
    [-0.84, 1.5, 0.075], [-1.5, 0.84, 0.075], [-1.5, 0.0, 0.075],
    [-0.798, 1.425, 0.0], [-1.425, 0.798, 0.0], [-1.425, 0.0, 0.0],
    // 292
    [-1.5, -0.84, 0.15], [-0.84, -1.5, 0.15], [0.0, -1.5, 0.15],
    [-1.5, -0.84, 0.075], [-0.84, -1.5, 0.075], [0.0, -1.5, 0.075],
    [-1.425, -0.798, 0.0], [-0.798, -1.425, 0.0], [0.0, -1.425, 0.0],
    // 301
    [0.84, -1.5, 0.15], [1.5, -0.84, 0.15],
    [0.84, -1.5, 0.075], [1.5, -0.84, 0.075],
    [0.798, -1.425, 0.0], [1.425, -0.798, 0.0],
];

#[cfg(test)]
mod tests {
    use super::*;

    /// f32 rounding of unit-sized coordinates and normals (2^-24 relative per component),
    /// with a margin.
    const F32_TOL: f64 = 1e-6;

    fn all_directed_edges(m: &Mesh) -> HashMap<(u32, u32), usize> {
        let mut edges = HashMap::new();
        for tri in &m.indices {
            for c in 0..3 {
                *edges.entry((tri[c], tri[(c + 1) % 3])).or_insert(0) += 1;
            }
        }
        edges
    }

    /// The position index of the mesh vertex at `p`, if any.
    fn vertex_at(m: &Mesh, p: DVec3) -> Option<usize> {
        m.positions
            .iter()
            .position(|q| (q.as_dvec3() - p).abs().max_element() < F32_TOL)
    }

    /// Normals at every corner that sits at position `i`.
    fn normals_at(m: &Mesh, i: usize) -> Vec<DVec3> {
        let mut out = Vec::new();
        for (f, tri) in m.indices.iter().enumerate() {
            for (c, &k) in tri.iter().enumerate() {
                if k as usize == i {
                    out.push(m.normals[m.normal_indices[f][c] as usize].as_dvec3());
                }
            }
        }
        out
    }

    #[test]
    fn data_set_has_32_patches_over_306_points_all_used_but_four() {
        assert_eq!(PATCHES.len(), 32);
        let mut used = [false; 306];
        for patch in &PATCHES {
            for &k in patch {
                assert!((1..=306).contains(&k));
                used[usize::from(k) - 1] = true;
            }
        }
        let unused: Vec<usize> = (1..=306).filter(|&k| !used[k - 1]).collect();
        assert_eq!(unused, [205, 206, 216, 223]);
    }

    #[test]
    fn corner_control_points_lie_on_the_surface() {
        let m = teapot(3).unwrap();
        for patch in normalized_patches() {
            for (s, t, i, j) in [
                (0.0, 0.0, 0, 0),
                (1.0, 0.0, 0, 3),
                (0.0, 1.0, 3, 0),
                (1.0, 1.0, 3, 3),
            ] {
                // Bezier endpoint interpolation holds exactly in f64: the other weights are 0.
                assert_eq!(patch.point(s, t), patch.p[i][j]);
                assert!(vertex_at(&m, patch.p[i][j]).is_some(), "{}", patch.p[i][j]);
            }
        }
    }

    #[test]
    fn surface_is_mirror_symmetric_about_z_0() {
        // The data is symmetric about its y = 0 plane (z = 0 here); a typo in a control
        // point breaks this unless repeated in its mirror image.
        let m = teapot(4).unwrap();
        for p in &m.positions {
            let mirror = p.as_dvec3() * DVec3::new(1.0, 1.0, -1.0);
            assert!(vertex_at(&m, mirror).is_some(), "no mirror image of {p}");
        }
    }

    #[test]
    fn normals_are_unit_and_point_outward() {
        let m = teapot(8).unwrap();
        m.check().unwrap();
        for n in &m.normals {
            assert!((n.as_dvec3().length() - 1.0).abs() < F32_TOL, "{n}");
        }
        let patches = normalized_patches();
        // Body patch 5, corner (s, t) = (1, 1): data point 60 = (0, -2, 0.9), on the widest
        // circle, where the body is vertical: the normal is horizontal, away from the axis.
        let widest = patches[4].p[3][3];
        let i = vertex_at(&m, widest).unwrap();
        for n in normals_at(&m, i) {
            assert!((n - DVec3::Z).length() < F32_TOL, "{n}");
        }
        // The knob's top and the bottom's centre, where the patches collapse to a point.
        for (k, expected) in [(20, DVec3::Y), (28, DVec3::NEG_Y)] {
            let i = vertex_at(&m, patches[k].p[0][0]).unwrap();
            let ns = normals_at(&m, i);
            assert_eq!(ns.len(), 4 * 8, "every triangle at the pole");
            for n in ns {
                assert!((n - expected).length() < F32_TOL, "patch {k}: {n}");
            }
        }
        // Every surface normal on a grid agrees with the triangle it belongs to (orientation).
        for (f, tri) in m.indices.iter().enumerate() {
            let [a, b, c] = m.corners(f).map(|p| p.as_dvec3());
            let face = (b - a).cross(c - a);
            for k in 0..3 {
                let n = m.normals[m.normal_indices[f][k] as usize].as_dvec3();
                assert!(
                    n.dot(face) > 0.0,
                    "face {f} corner {k}: {n} vs {face} {tri:?}"
                );
            }
        }
    }

    #[test]
    fn bounding_box_is_centred_with_largest_half_extent_1() {
        let patches = normalized_patches();
        let (lo, hi) = surface_bounds(&patches);
        // The bounds of the normalised surface, recomputed: exact to BOUNDS_TOL scaled.
        const BOX_TOL: f64 = 1e-11;
        assert!(
            (lo.x + 1.0).abs() < BOX_TOL && (hi.x - 1.0).abs() < BOX_TOL,
            "{lo} {hi}"
        );
        assert!((lo + hi).abs().max_element() < BOX_TOL, "{lo} {hi}");
        assert!((hi - lo).max_element() <= 2.0 + BOX_TOL);
        // A dense sampling never leaves the box and comes close to every side.
        let (mut s_lo, mut s_hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        let k = 100;
        for patch in &patches {
            for i in 0..=k {
                for j in 0..=k {
                    let p = patch.point(j as f64 / k as f64, i as f64 / k as f64);
                    s_lo = s_lo.min(p);
                    s_hi = s_hi.max(p);
                }
            }
        }
        assert!(s_lo.cmpge(lo - BOX_TOL).all() && s_hi.cmple(hi + BOX_TOL).all());
        // Sampling at spacing 1/100 misses an interior extremum by O(curvature h^2).
        const SAMPLING_TOL: f64 = 1e-4;
        assert!((s_lo - lo).max_element() < SAMPLING_TOL, "{s_lo} {lo}");
        assert!((hi - s_hi).max_element() < SAMPLING_TOL, "{s_hi} {hi}");
        // And the mesh's vertices lie in the box (up to their f32 rounding).
        let m = teapot(5).unwrap();
        for p in &m.positions {
            assert!(p.as_dvec3().abs().max_element() <= 1.0 + F32_TOL, "{p}");
        }
        // Lid up: the knob's top is the highest point.
        assert!((patches[20].p[0][0].y - hi.y).abs() < BOX_TOL);
    }

    #[test]
    fn welded_mesh_is_consistently_oriented_and_open_only_at_the_data_boundaries() {
        for n in [2, 3, 5] {
            let m = teapot(n).unwrap();
            m.check().unwrap();
            let edges = all_directed_edges(&m);
            assert!(
                edges.values().all(|&c| c == 1),
                "n = {n}: a directed edge twice"
            );
            // Edges used by one triangle: the rim's inner edge, the lid's outer edge (4
            // patches each), the two ends of the handle and of the spout (2 patches each):
            // 16 patch sides of n edges.
            let boundary = edges
                .keys()
                .filter(|&&(a, b)| !edges.contains_key(&(b, a)))
                .count();
            assert_eq!(boundary, 16 * n as usize, "n = {n}");
            // 64 n^2 triangles less the n at each of the 8 collapsed rows.
            assert_eq!(m.triangle_count(), (64 * n * n - 8 * n) as usize);
        }
    }

    #[test]
    fn uv_is_the_patch_parameter() {
        let m = teapot(4).unwrap();
        assert!(
            m.uvs
                .iter()
                .all(|t| t.cmpge(Vec2::ZERO).all() && t.cmple(Vec2::ONE).all())
        );
        let patches = normalized_patches();
        // Triangle 0 is patch 0's first quad: corners (s, t) = (0, 0), (1/4, 0), (1/4, 1/4).
        let uv0 = m.uv_indices[0].map(|k| m.uvs[k as usize]);
        assert_eq!(
            uv0,
            [Vec2::ZERO, Vec2::new(0.25, 0.0), Vec2::new(0.25, 0.25)]
        );
        let p = m.corners(0)[2].as_dvec3();
        assert!((p - patches[0].point(0.25, 0.25)).length() < F32_TOL);
    }

    #[test]
    fn n_below_2_is_an_error() {
        assert!(teapot(0).unwrap_err().contains("at least 2"));
        assert!(teapot(1).unwrap_err().contains("at least 2"));
    }
}
