//! Shading modes against an independent oracle and against their defining properties.
//!
//! The oracle transcribes the course's two GLSL shader pairs (lecture notes, "Gouraud Shading
//! Code" and "Phong Shading Code") into Rust, line by line, in eye space with the view matrix
//! as ModelView: Gouraud lights the vertices and interpolates colours, Phong interpolates fN,
//! fV, fL unnormalised and lights each fragment. It finds the triangle under each pixel centre
//! by brute force in f64 and interpolates with perspective-correct weights (the 3D barycentric
//! weights of the hit point, which `perspective_correct_weights_are_3d_barycentrics` checks).

mod common;
use common::scene;
use glam::{DMat4, DVec2, DVec3, DVec4, Vec4Swizzles};
use refshade::film::image::{Channel, Image};
use refshade::render::tiles::{RenderOptions, render};
use refshade::scene::resolved::{Body, Scene};

/// The issue's bound. The oracle and refshade evaluate the same f64 formulas on the same f32
/// vertices; what separates them is the f32 storage of the pixel (6e-8 relative) and rounding in
/// different but equivalent operation orders (~1e-15).
const ORACLE_TOL: f64 = 1e-5;

fn render_layers(s: &Scene) -> Image {
    render(s, &RenderOptions::default()).unwrap().0
}

fn layer_u32(img: &Image, name: &str) -> Vec<u32> {
    let l = img.layers.iter().find(|l| l.name == name).unwrap();
    match &l.channels[0].1 {
        Channel::U32(v) => v.clone(),
        Channel::F32(_) => panic!("{name} is not an id layer"),
    }
}

/// The course's uniforms.
struct Uniforms {
    model_view: DMat4,
    light_position: DVec4, // eye space
    ambient_product: DVec4,
    diffuse_product: DVec4,
    specular_product: DVec4,
    shininess: f64,
}

fn normalize(v: DVec3) -> DVec3 {
    v.normalize()
}

/// Gouraud vertex shader: returns `color`.
fn gouraud_vertex(u: &Uniforms, v_position: DVec4, v_normal: DVec3) -> DVec4 {
    let pos = (u.model_view * v_position).xyz();
    let l = normalize(u.light_position.xyz() - pos);
    let v = normalize(-pos);
    let h = normalize(l + v);
    let n = normalize((u.model_view * v_normal.extend(0.0)).xyz());
    let ambient = u.ambient_product;
    let kd = l.dot(n).max(0.0);
    let diffuse = kd * u.diffuse_product;
    let ks = n.dot(h).max(0.0).powf(u.shininess);
    let mut specular = ks * u.specular_product;
    if l.dot(n) < 0.0 {
        specular = DVec4::new(0.0, 0.0, 0.0, 1.0);
    }
    let mut color = ambient + diffuse + specular;
    color.w = 1.0;
    color
}

/// Phong vertex shader: returns (fN, fV, fL).
fn phong_vertex(u: &Uniforms, v_position: DVec4, v_normal: DVec3) -> [DVec3; 3] {
    // The course writes ModelView * vNormal; a vec3 normal needs w = 0 (see tests/opengl).
    let f_n = (u.model_view * v_normal.extend(0.0)).xyz();
    let f_v = -(u.model_view * v_position).xyz();
    let f_l = u.light_position.xyz() - (u.model_view * v_position).xyz();
    [f_n, f_v, f_l]
}

/// Phong fragment shader.
fn phong_fragment(u: &Uniforms, f_n: DVec3, f_v: DVec3, f_l: DVec3) -> DVec4 {
    let n = normalize(f_n);
    let v = normalize(f_v);
    let l = normalize(f_l);
    let h = normalize(l + v);
    let ambient = u.ambient_product;
    let kd = l.dot(n).max(0.0);
    let diffuse = kd * u.diffuse_product;
    let ks = n.dot(h).max(0.0).powf(u.shininess);
    let mut specular = ks * u.specular_product;
    if l.dot(n) < 0.0 {
        specular = DVec4::new(0.0, 0.0, 0.0, 1.0);
    }
    let mut frag = ambient + diffuse + specular;
    frag.w = 1.0;
    frag
}

/// f64 ray/triangle test for the oracle: t and barycentrics (w0, w1, w2).
fn hit(o: DVec3, d: DVec3, p: [DVec3; 3]) -> Option<(f64, DVec3)> {
    let e1 = p[1] - p[0];
    let e2 = p[2] - p[0];
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det == 0.0 {
        return None;
    }
    let tv = o - p[0];
    let b1 = tv.dot(pv) / det;
    let qv = tv.cross(e1);
    let b2 = d.dot(qv) / det;
    let t = e2.dot(qv) / det;
    (b1 >= 0.0 && b2 >= 0.0 && b1 + b2 <= 1.0 && t > 0.0)
        .then(|| (t, DVec3::new(1.0 - b1 - b2, b1, b2)))
}

const ORACLE_SCENE: &str = r#"
[camera]
eye = [0.4, 0.9, 3.2]
target = [0.0, -0.1, 0.0]
fov_y_deg = 45.0
width = 80
height = 64
[render]
clamp = "none"
global_ambient = [0.0, 0.0, 0.0]
shading = "SHADING"
layers = ["triangle_id", "object_id"]
[materials.m]
ambient = [0.3, 0.2, 0.1]
diffuse = [0.7, 0.5, 0.2]
specular = [0.9, 0.8, 0.7]
shininess = 37.0
[[lights]]
position = [1.5, 2.0, 2.5, 1.0]
ambient = [0.2, 0.3, 0.4]
diffuse = [1.0, 0.9, 0.8]
specular = [0.7, 0.8, 0.9]
[[objects]]
shape = "tess_sphere"
tessellation = 5
material = "m"
scale = [0.7, 0.9, 0.7]
translate = [-0.6, 0.0, 0.0]
[[objects]]
shape = "teapot"
tessellation = 6
material = "m"
rotate = [0.0, 1.0, 0.0, 40.0]
scale = [0.6, 0.6, 0.6]
translate = [0.6, -0.2, 0.2]
"#;

fn oracle_check(mode: &str) {
    let s = scene(&ORACLE_SCENE.replace("SHADING", mode));
    let img = render_layers(&s);
    let tri = layer_u32(&img, "triangle_id");
    let obj = layer_u32(&img, "object_id");
    let cam = &s.camera;
    let view = cam.world_from_camera().inverse();
    let m = &s.materials[s.objects[0].material];
    let light = &s.lights[0];
    let c = light.colors();
    let u = Uniforms {
        model_view: view,
        light_position: view * light.homogeneous_position(),
        ambient_product: (m.ambient * c.ambient).truncate().extend(1.0),
        diffuse_product: (m.diffuse * c.diffuse).truncate().extend(1.0),
        specular_product: (m.specular * c.specular).truncate().extend(1.0),
        shininess: m.shininess,
    };
    let (mut compared, mut skipped, mut worst) = (0, 0, 0.0f64);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let ray = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
            // Brute-force closest triangle over every object.
            let mut best: Option<(f64, usize, usize, DVec3)> = None;
            for (oi, o) in s.objects.iter().enumerate() {
                let Body::Mesh { mesh, .. } = &o.body else {
                    continue;
                };
                for f in 0..mesh.triangle_count() {
                    let p = mesh.corners(f).map(|c| c.as_dvec3());
                    if let Some((t, b)) = hit(ray.origin, ray.dir, p)
                        && best.is_none_or(|bb| t < bb.0)
                    {
                        best = Some((t, oi, f, b));
                    }
                }
            }
            let k = (y * cam.width + x) as usize;
            let Some((_, oi, f, b)) = best else {
                assert_eq!(
                    tri[k],
                    u32::MAX,
                    "pixel ({x},{y}): refshade hit, oracle missed"
                );
                continue;
            };
            // Edge pixels: the two may pick different neighbours; compare only agreed ones.
            if tri[k] != f as u32 || obj[k] != oi as u32 || b.min_element() < 1e-9 {
                skipped += 1;
                continue;
            }
            let Body::Mesh { mesh, .. } = &s.objects[oi].body else {
                unreachable!()
            };
            let p = mesh.corners(f).map(|c| c.as_dvec3().extend(1.0));
            let [na, nb, nc] = mesh.normal_indices[f];
            let n = [na, nb, nc].map(|i| mesh.normals[i as usize].as_dvec3());
            let want = if mode == "gouraud" {
                let col = [0, 1, 2].map(|i| gouraud_vertex(&u, p[i], n[i]));
                b.x * col[0] + b.y * col[1] + b.z * col[2]
            } else {
                let vs = [0, 1, 2].map(|i| phong_vertex(&u, p[i], n[i]));
                let lerp = |j: usize| b.x * vs[0][j] + b.y * vs[1][j] + b.z * vs[2][j];
                phong_fragment(&u, lerp(0), lerp(1), lerp(2))
            };
            let got = img.get(x, y);
            for ch in 0..3 {
                let e = (got[ch] as f64 - want[ch]).abs() / want[ch].abs().max(1e-3);
                worst = worst.max(e);
                assert!(
                    e < ORACLE_TOL,
                    "{mode} pixel ({x},{y}) channel {ch}: refshade {} oracle {}",
                    got[ch],
                    want[ch]
                );
            }
            compared += 1;
        }
    }
    assert!(
        compared > 1000,
        "{mode}: only {compared} pixels compared ({skipped} skipped)"
    );
    assert!(
        skipped * 20 < compared,
        "{mode}: too many edge pixels skipped: {skipped}"
    );
    eprintln!("{mode}: {compared} pixels compared, {skipped} edge pixels skipped, worst {worst:e}");
}

#[test]
fn gouraud_matches_the_course_gouraud_shaders() {
    oracle_check("gouraud");
}

#[test]
fn phong_matches_the_course_phong_shaders() {
    oracle_check("phong");
}

/// Pixel values of a one-triangle scene in each mode (HDR, centre sampler).
fn modes(text: &str) -> Vec<Image> {
    ["flat", "faceted", "gouraud", "phong"]
        .iter()
        .map(|m| render_layers(&scene(&text.replace("SHADING", m))))
        .collect()
}

#[test]
fn planar_triangle_directional_light_distant_viewer_all_modes_agree() {
    // A planar mesh (face normals = vertex normals), a directional light and a viewer so far
    // away that v is constant to 1e-12: every mode evaluates the same equation.
    let text = r#"
[camera]
projection = "orthographic"
eye = [0.0, 0.3, 1.0e6]
target = [0.0, 0.0, 0.0]
view_height = 2.5
width = 40
height = 40
[render]
clamp = "none"
shading = "SHADING"
[materials.m]
diffuse = [0.6, 0.5, 0.4]
specular = [1.0, 1.0, 1.0]
shininess = 5.0
[[lights]]
position = [0.3, 0.4, 1.0, 0.0]
[[objects]]
shape = "mesh"
mesh = "data/quad.obj"
material = "m"
rotate = [1.0, 0.0, 0.0, -20.0]
"#;
    let imgs = modes(text);
    // The viewer at 1e6 makes v differ across the quad by ~1e-6 rad; the specular term's
    // derivative is bounded by s = 5, so the modes agree to 1e-5.
    const DISTANT_TOL: f32 = 1e-5;
    let mut covered = 0;
    for k in 0..imgs[0].pixels.len() {
        if imgs[0].pixels[k][3] == 0.0 {
            continue;
        }
        covered += 1;
        for img in &imgs[1..] {
            for c in 0..3 {
                let (a, b) = (imgs[0].pixels[k][c], img.pixels[k][c]);
                assert!((a - b).abs() < DISTANT_TOL, "pixel {k}: {a} vs {b}");
            }
        }
    }
    assert!(covered > 400);
}

const BIG_TRIANGLE: &str = r#"
[camera]
eye = [0.0, 0.0, 3.0]
fov_y_deg = 60.0
width = 101
height = 101
[render]
clamp = "none"
shading = "SHADING"
global_ambient = [0.0, 0.0, 0.0]
[materials.m]
ambient = [0.0, 0.0, 0.0]
diffuse = [0.0, 0.0, 0.0]
specular = [1.0, 1.0, 1.0]
shininess = 200.0
[[lights]]
position = [0.0, 0.0, 3.0, 1.0]
[[objects]]
shape = "mesh"
mesh = "data/bent_triangle.obj"
material = "m"
"#;

fn peak(img: &Image) -> f32 {
    img.pixels.iter().map(|p| p[0]).fold(0.0, f32::max)
}

#[test]
fn highlight_inside_a_large_triangle_shows_in_phong_not_gouraud() {
    // One large triangle whose vertex normals lean outward (a patch of a sphere), the light at
    // the eye: the mirror direction is the triangle's middle. Phong finds the highlight there
    // (peak near 1); Gouraud only interpolates the dim vertex colours (the course's point).
    let imgs = modes(BIG_TRIANGLE);
    let (gouraud, phong) = (peak(&imgs[2]), peak(&imgs[3]));
    assert!(phong > 0.9, "Phong peak {phong}");
    assert!(gouraud < 0.05, "Gouraud peak {gouraud}");
    eprintln!("highlight peak: Phong {phong}, Gouraud {gouraud}");
}

#[test]
fn gouraud_equals_phong_at_the_vertices() {
    // At a corner both modes evaluate the equation with that corner's normal and position.
    let s_g = scene(&BIG_TRIANGLE.replace("SHADING", "gouraud"));
    let s_p = scene(&BIG_TRIANGLE.replace("SHADING", "phong"));
    let Body::Mesh { mesh, .. } = &s_g.objects[0].body else {
        unreachable!()
    };
    for corner in mesh.corners(0) {
        let target = corner.as_dvec3();
        let centroid = (0..3).map(|i| mesh.corners(0)[i].as_dvec3()).sum::<DVec3>() / 3.0;
        // Aim just inside the corner so the ray surely hits this triangle.
        let aim = target + 1e-9 * (centroid - target);
        let ray = refshade::accel::ray::Ray::new(s_g.camera.eye, aim - s_g.camera.eye);
        let sg = refshade::render::tiles::first_surface(&s_g, &ray).unwrap();
        let sp = refshade::render::tiles::first_surface(&s_p, &ray).unwrap();
        let g = refshade::shade::shading::fragment(&s_g, &sg, &|_| 1.0);
        let p = refshade::shade::shading::fragment(&s_p, &sp, &|_| 1.0);
        // 1e-9 of the way into the triangle: the colours differ by about 1e-9 times their
        // gradient (shininess 200 across a unit triangle), far below 1e-6.
        assert!(
            (g - p).abs().max_element() < 1e-6,
            "corner {target}: {g} vs {p}"
        );
    }
}

#[test]
fn perspective_correct_weights_are_3d_barycentrics() {
    // A GPU interpolates attribute a as (sum b_i a_i / w_i) / (sum b_i / w_i) with b the
    // screen-space barycentrics and w the clip w (eye depth). For a point on a triangle this
    // gives the 3D barycentric weights; refshade's Gouraud interpolates with the latter.
    let s = scene(&BIG_TRIANGLE.replace("SHADING", "gouraud"));
    let Body::Mesh { mesh, .. } = &s.objects[0].body else {
        unreachable!()
    };
    let p = mesh.corners(0).map(|c| c.as_dvec3());
    let view = s.camera.world_from_camera().inverse();
    let tan = (0.5 * s.camera.fov_y_deg.to_radians()).tan();
    let project = |q: DVec3| {
        let e = view.transform_point3(q);
        (DVec2::new(e.x / (-e.z * tan), e.y / (-e.z * tan)), -e.z)
    };
    let scr = p.map(project);
    let area = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    for (x, y) in [(50.5, 50.5), (40.5, 60.5), (57.25, 45.75)] {
        let ray = s.camera.ray(x, y);
        let surf = refshade::render::tiles::first_surface(&s, &ray).unwrap();
        let (q, _) = project(surf.p);
        let total = area(scr[0].0, scr[1].0, scr[2].0);
        let b = [
            area(q, scr[1].0, scr[2].0) / total,
            area(scr[0].0, q, scr[2].0) / total,
            area(scr[0].0, scr[1].0, q) / total,
        ];
        let denom: f64 = (0..3).map(|i| b[i] / scr[i].1).sum();
        let pc = DVec3::new(b[0] / scr[0].1, b[1] / scr[1].1, b[2] / scr[2].1) / denom;
        // Both are f64 computations of the same weights from the same point.
        assert!(
            (pc - surf.bary).abs().max_element() < 1e-9,
            "{pc} vs {}",
            surf.bary
        );
    }
}
