//! Translucency, shadows, back faces, clamping, flat shading, light spaces, OBJ materials and
//! degenerate input, each against a value worked out by hand.

mod common;
use common::{rel, render_scene, scene};
use refshade::render::tiles::{RenderOptions, render};

/// Pixels are f32 after f64 arithmetic: 6e-8 relative rounding, with margin.
const TOL: f64 = 1e-6;

fn close(got: f32, want: f64, what: &str) {
    assert!(
        rel(got as f64, want) < TOL || (got as f64 - want).abs() < 1e-7,
        "{what}: got {got}, want {want}"
    );
}

/// Two quads seen head-on under a headlight (directional along +z), diffuse only: the near one
/// translucent. Colour = kd * n.l with n.l = 1.
fn two_quads(near_alpha: f64, order_swapped: bool, shadows: bool) -> String {
    let near = "[[objects]]\nname = \"near\"\nshape = \"mesh\"\nmesh = \"data/two_quads.obj\"\nmaterial = \"glass\"\ntranslate = [0.0, 0.0, 0.5]\nscale = [0.5, 0.5, 1.0]\n";
    let far = "[[objects]]\nname = \"far\"\nshape = \"mesh\"\nmesh = \"data/two_quads.obj\"\nmaterial = \"wall\"\n";
    let objects = if order_swapped {
        format!("{far}{near}")
    } else {
        format!("{near}{far}")
    };
    format!(
        r#"
[camera]
eye = [0.0, 0.0, 3.0]
width = 9
height = 7
[render]
global_ambient = [0.0, 0.0, 0.0]
background = [0.0, 0.0, 1.0, 1.0]
shadows = {shadows}
[materials.glass]
ambient = [0.0, 0.0, 0.0]
diffuse = [0.2, 0.9, 0.4, {near_alpha}]
[materials.wall]
ambient = [0.0, 0.0, 0.0]
diffuse = [0.8, 0.3, 0.1]
[[lights]]
position = [0.0, 0.0, 1.0, 0.0]
{objects}"#
    )
}

#[test]
fn translucent_surfaces_composite_front_to_back_in_any_file_order() {
    let a = 0.3;
    for swapped in [false, true] {
        let img = render_scene(&scene(&two_quads(a, swapped, false)));
        let p = img.get(4, 3);
        // a * near + (1 - a) * far, alpha 1.
        let want = [
            a * 0.2 + (1.0 - a) * 0.8,
            a * 0.9 + (1.0 - a) * 0.3,
            a * 0.4 + (1.0 - a) * 0.1,
        ];
        for c in 0..3 {
            close(p[c], want[c], &format!("channel {c}, swapped {swapped}"));
        }
        assert_eq!(p[3], 1.0);
    }
}

#[test]
fn translucent_surface_over_the_background_keeps_coverage_as_alpha() {
    // Only the near quad (scaled to half size) covers pixel (4, 3) when the far one is moved
    // out of view: premultiplied colour a c + (1 - a) bg, alpha = a + (1 - a) bg.a.
    let text = two_quads(0.3, false, false).replace(
        "mesh = \"data/two_quads.obj\"\nmaterial = \"wall\"",
        "mesh = \"data/two_quads.obj\"\nmaterial = \"wall\"\ntranslate = [50.0, 0.0, 0.0]",
    );
    let p = render_scene(&scene(&text)).get(4, 3);
    close(p[0], 0.3 * 0.2, "red");
    close(p[2], 0.3 * 0.4 + 0.7 * 1.0, "blue = glass + background");
    close(p[3], 1.0, "alpha");
    let clear = text.replace(
        "background = [0.0, 0.0, 1.0, 1.0]",
        "background = [0.0, 0.0, 0.0, 0.0]",
    );
    let p = render_scene(&scene(&clear)).get(4, 3);
    close(p[3], 0.3, "coverage alpha over a clear background");
}

#[test]
fn shadows_block_opaque_and_attenuate_translucent_occluders() {
    // The far quad's centre is behind the near one along the light: with an opaque occluder it
    // gets no diffuse light; with alpha 0.3 it gets (1 - 0.3) of it. Seen through the near quad.
    let img = render_scene(&scene(&two_quads(1.0, false, true)));
    close(img.get(4, 3)[0], 0.2, "the opaque near quad itself is lit");
    // A pixel of the far quad outside the near one's shadow (the near quad is half size).
    let lit = render_scene(&scene(&two_quads(1.0, false, true))).get(0, 0);
    let unlit_far = render_scene(&scene(&two_quads(1.0, false, false))).get(0, 0);
    assert_eq!(lit, unlit_far, "outside the shadow nothing changes");
    let a = 0.3;
    let p = render_scene(&scene(&two_quads(a, false, true))).get(4, 3);
    // near: a * 0.2; far behind it: lit by (1 - a) of the light: (1 - a) * (1 - a) * 0.8.
    close(
        p[0],
        a * 0.2 + (1.0 - a) * (1.0 - a) * 0.8,
        "translucent shadow",
    );
}

#[test]
fn shadowed_point_keeps_only_ambient_terms() {
    let text = two_quads(1.0, false, true)
        .replace(
            "[materials.wall]\nambient = [0.0, 0.0, 0.0]",
            "[materials.wall]\nambient = [0.5, 0.5, 0.5]",
        )
        .replace(
            "position = [0.0, 0.0, 1.0, 0.0]",
            "position = [0.0, 0.0, 1.0, 0.0]\nambient = [0.2, 0.2, 0.2]",
        );
    // Make the near quad invisible to the camera but still an occluder: cull its back face by
    // flipping it (scale z = -1 mirrors it) and culling.
    let text = text
        .replace("scale = [0.5, 0.5, 1.0]", "scale = [0.5, 0.5, -1.0]")
        .replace("shadows = true", "shadows = true\nback_faces = \"cull\"");
    let p = render_scene(&scene(&text)).get(4, 3);
    close(p[0], 0.5 * 0.2, "ka * Ia only");
}

const HALF_SPACE: &str = r#"
[camera]
eye = [0.0, 0.0, 3.0]
width = 9
height = 7
[render]
global_ambient = [0.0, 0.0, 0.0]
back_faces = "MODE"
[materials.front]
ambient = [0.0, 0.0, 0.0]
diffuse = [0.5, 0.5, 0.5]
back = "back"
[materials.back]
ambient = [0.0, 0.0, 0.0]
diffuse = [0.1, 0.8, 0.1]
[[lights]]
position = [0.0, 0.0, 1.0, 0.0]
[[objects]]
shape = "mesh"
mesh = "data/two_quads.obj"
material = "front"
rotate = [0.0, 1.0, 0.0, 180.0]
"#;

#[test]
fn back_faces_one_sided_two_sided_and_culled() {
    // The quad turned around shows its back to the eye and to the headlight.
    let get = |mode: &str| render_scene(&scene(&HALF_SPACE.replace("MODE", mode))).get(4, 3);
    // one_sided: front material, normal (0, 0, -1) unflipped: n.l = -1, no diffuse.
    let p = get("one_sided");
    close(p[0], 0.0, "one-sided back face is unlit");
    close(p[3], 1.0, "but covers the pixel");
    // two_sided: normal flipped toward the viewer, back material: kd_back * 1.
    let p = get("two_sided");
    close(p[1], 0.8, "two-sided uses the back material");
    // cull: the ray passes through: background.
    assert_eq!(get("cull"), [0.0; 4]);
}

#[test]
fn lit_clamping_happens_before_gouraud_interpolation() {
    // hard-cases F2: vertex colours 3, 3, 0 (Id = 3, n.l = 1, 1, -1). At barycentrics b the
    // unclamped interpolation is 3 (b0 + b1); "output" clamps that to at most 1; "lit" clamps
    // each vertex colour to 1 first and interpolates b0 + b1.
    let text = |clamp: &str| {
        format!(
            r#"
[camera]
eye = [0.0, 0.0, 3.0]
width = 41
height = 41
[render]
clamp = "{clamp}"
shading = "gouraud"
global_ambient = [0.0, 0.0, 0.0]
[materials.m]
ambient = [0.0, 0.0, 0.0]
diffuse = [1.0, 1.0, 1.0]
[[lights]]
position = [0.0, 0.0, 1.0, 0.0]
diffuse = [3.0, 3.0, 3.0]
[[objects]]
shape = "mesh"
mesh = "data/dark_corner.obj"
material = "m"
"#
        )
    };
    let scenes = ["lit", "output", "none"].map(|c| scene(&text(c)));
    let imgs = scenes.each_ref().map(render_scene);
    let mut differing = 0;
    for (x, y) in [(20, 20), (20, 10), (12, 30), (28, 30), (20, 33)] {
        let ray = scenes[0].camera.ray(x as f64 + 0.5, y as f64 + 0.5);
        let b = refshade::render::tiles::first_surface(&scenes[0], &ray)
            .unwrap()
            .bary;
        let bright = b.x + b.y;
        close(imgs[0].get(x, y)[0], bright, "lit");
        close(imgs[1].get(x, y)[0], (3.0 * bright).min(1.0), "output");
        close(imgs[2].get(x, y)[0], 3.0 * bright, "none");
        differing += (imgs[0].get(x, y)[0] < imgs[1].get(x, y)[0]) as u32;
    }
    assert!(
        differing >= 4,
        "lit and output must differ inside the triangle"
    );
}

#[test]
fn flat_shading_gives_one_colour_per_triangle() {
    let text = r#"
[camera]
eye = [0.0, 0.5, 3.0]
width = 64
height = 64
[render]
shading = "flat"
layers = ["triangle_id"]
[materials.m]
specular = [1.0, 1.0, 1.0]
shininess = 10.0
[[lights]]
position = [1.0, 1.0, 2.0, 1.0]
[[objects]]
shape = "tess_sphere"
tessellation = 4
material = "m"
"#;
    let s = scene(text);
    let img = render(&s, &RenderOptions::default()).unwrap().0;
    let refshade::film::image::Channel::U32(ids) = &img.layers[0].channels[0].1 else {
        panic!()
    };
    let mut colour = std::collections::HashMap::new();
    for (k, id) in ids.iter().enumerate() {
        if *id == u32::MAX {
            continue;
        }
        let c = img.pixels[k];
        let first = *colour.entry(*id).or_insert(c);
        assert_eq!(first, c, "triangle {id} has two colours");
    }
    assert!(colour.len() > 10, "{} triangles seen", colour.len());
}

#[test]
fn lights_in_camera_and_object_space_resolve_to_world() {
    let text = r#"
[camera]
eye = [1.0, 2.0, 5.0]
[[lights]]
position = [0.0, 0.0, 0.0, 1.0]
space = "camera"
[[lights]]
position = [0.0, 1.0, 0.0, 1.0]
space = "object:pot"
spot_direction = [0.0, -1.0, 0.0]
spot_cutoff_deg = 30.0
[[objects]]
name = "pot"
shape = "sphere"
rotate = [0.0, 0.0, 1.0, 90.0]
translate = [3.0, 0.0, 0.0]
"#;
    let s = scene(text);
    let p0 = s.lights[0].homogeneous_position();
    assert!(
        (p0.truncate() - glam::DVec3::new(1.0, 2.0, 5.0)).length() < 1e-12,
        "{p0}"
    );
    // (0, 1, 0) rotated 90 degrees about z is (-1, 0, 0), then translated: (2, 0, 0); the
    // spot axis (0, -1, 0) becomes (1, 0, 0).
    let p1 = s.lights[1].homogeneous_position();
    assert!(
        (p1.truncate() - glam::DVec3::new(2.0, 0.0, 0.0)).length() < 1e-12,
        "{p1}"
    );
    let refshade::scene::light::Light::Spot { cone, .. } = s.lights[1] else {
        panic!()
    };
    assert!((cone.direction - glam::DVec3::X).length() < 1e-12);
}

#[test]
fn obj_mtl_materials_map_onto_refshade_materials() {
    let s = scene("[[objects]]\nshape = \"mesh\"\nmesh = \"data/mtl_quad.obj\"\n");
    let m = &s.materials[s.objects[0].material];
    assert_eq!(m.name, "red_glass");
    let f = |v: f32| v as f64; // tobj reads f32
    assert_eq!(m.ambient, glam::DVec4::new(f(0.1), 0.0, 0.0, 1.0));
    assert_eq!(m.diffuse, glam::DVec4::new(f(0.7), f(0.1), f(0.2), f(0.75)));
    assert_eq!(m.specular, glam::DVec4::new(f(0.5), f(0.4), f(0.3), 1.0));
    assert_eq!(m.emission, glam::DVec4::new(f(0.01), f(0.02), f(0.03), 1.0));
    assert_eq!(m.shininess, 42.0);
    assert!(s.features.translucency);
}

#[test]
fn degenerate_triangles_and_huge_coordinates_give_no_nan() {
    for translate in ["[0.0, 0.0, 0.0]", "[1.0e6, -1.0e6, 1.0e6]"] {
        let text = format!(
            r#"
[camera]
eye = [{x}, {y}, {z}]
target = {translate}
width = 48
height = 48
[render]
spp = 4
shadows = true
[materials.m]
specular = [1.0, 1.0, 1.0]
shininess = 30.0
[[lights]]
position = [1.0, 1.0, 3.0, 0.0]
[[objects]]
shape = "mesh"
mesh = "data/degenerate.obj"
material = "m"
translate = {translate}
"#,
            x = if translate.starts_with("[1") {
                "1.0e6"
            } else {
                "0.0"
            },
            y = if translate.starts_with("[1") {
                "-1.0e6"
            } else {
                "0.0"
            },
            z = if translate.starts_with("[1") {
                "1000003.0"
            } else {
                "3.0"
            },
        );
        let s = scene(&text);
        let (img, stats) = render(&s, &RenderOptions::default()).unwrap();
        assert_eq!(stats.discarded, 0, "{translate}");
        assert!(img.pixels.iter().flatten().all(|v| v.is_finite()));
        let covered = img.pixels.iter().filter(|p| p[3] > 0.0).count();
        assert!(
            covered > 500,
            "{translate}: the quad must be visible ({covered})"
        );
    }
}

#[test]
fn scene_keys_choose_vertex_normal_weighting_and_crease() {
    use refshade::scene::resolved::Body;
    let normals_of = |extra: &str| {
        let s = scene(&format!(
            "[[objects]]\nshape = \"box\"\ntessellation = 1\nrecompute_normals = true\n{extra}\n"
        ));
        let Body::Mesh { mesh, .. } = &s.objects[0].body else {
            unreachable!()
        };
        mesh.normals.clone()
    };
    // Without a crease every cube corner gets one averaged normal: none is axis-aligned.
    // Angle weighting gives the exact diagonal (hard-cases C2); the cube's 8 corners.
    let smooth = normals_of("normal_weighting = \"angle\"");
    let k = 1.0 / 3f32.sqrt();
    assert!(
        smooth
            .iter()
            .all(|n| (n.abs() - glam::Vec3::splat(k)).abs().max_element() < 1e-6)
    );
    // With a 30 degree crease the faces keep their own normals: all axis-aligned.
    let creased = normals_of("crease_deg = 30.0");
    assert!(
        creased
            .iter()
            .all(|n| (n.abs().max_element() - 1.0).abs() < 1e-6),
        "{creased:?}"
    );
}
