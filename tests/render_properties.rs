//! End-to-end properties of the core: hand-computed pixels, the analytic sphere's silhouette,
//! and bit-identical output at any thread count and tile size.

mod common;
use common::{rel, render_scene, render_with, scene};
use glam::DVec3;

/// f32 storage of a value near 1 rounds it by at most 2^-24 relative: 6e-8, well inside the
/// issue's 1e-6 bound.
const PIXEL_REL_TOL: f64 = 1e-6;

const QUAD: &str = r#"
[camera]
eye = [0.0, 0.0, 3.0]
width = 9
height = 7
[render]
global_ambient = [0.0, 0.0, 0.0]
[materials.m]
ambient = [0.0, 0.0, 0.0]
diffuse = [0.6, 0.4, 0.2]
[[lights]]
position = [0.0, 0.0, 1.0, 0.0]
diffuse = [0.9, 0.8, 0.7]
[[objects]]
shape = "mesh"
mesh = "data/quad.obj"
material = "m"
"#;

#[test]
fn quad_lit_head_on_by_a_directional_light_is_kd_times_id() {
    let img = render_scene(&scene(QUAD));
    // The centre pixel sees the quad head-on: n.l = 1, so colour = kd * Id, alpha 1.
    let p = img.get(4, 3);
    for (c, want) in [0.6 * 0.9, 0.4 * 0.8, 0.2 * 0.7].into_iter().enumerate() {
        assert!(
            rel(p[c] as f64, want) < PIXEL_REL_TOL,
            "channel {c}: {} vs {want}",
            p[c]
        );
    }
    assert_eq!(p[3], 1.0);
}

#[test]
fn default_ambient_terms_add_ga_ka() {
    // OpenGL defaults: global ambient 0.2, material ambient 0.2 -> + 0.04.
    let text = QUAD
        .replace("global_ambient = [0.0, 0.0, 0.0]", "")
        .replace("ambient = [0.0, 0.0, 0.0]\n", "");
    let p = render_scene(&scene(&text)).get(4, 3);
    for (c, kd_id) in [0.6 * 0.9, 0.4 * 0.8, 0.2 * 0.7].into_iter().enumerate() {
        let want = 0.04 + kd_id;
        assert!(
            rel(p[c] as f64, want) < PIXEL_REL_TOL,
            "channel {c}: {} vs {want}",
            p[c]
        );
    }
}

#[test]
fn analytic_sphere_silhouette_matches_the_exact_disk_test_at_every_pixel() {
    let s = scene(
        r#"
[camera]
eye = [0.3, -0.2, 4.0]
target = [0.0, 0.1, 0.0]
fov_y_deg = 35.0
width = 97
height = 83
[[objects]]
shape = "sphere"
scale = [0.9, 0.9, 0.9]
translate = [0.05, 0.1, -0.2]
"#,
    );
    let img = render_scene(&s);
    let (c, r) = (DVec3::new(0.05, 0.1, -0.2), 0.9);
    let (mut mismatches, mut undecidable, mut inside) = (0, 0, 0);
    for y in 0..s.camera.height {
        for x in 0..s.camera.width {
            let ray = s.camera.ray(x as f64 + 0.5, y as f64 + 0.5);
            // Squared distance from the centre to the ray's line, in f64.
            let d2 = (c - ray.origin).cross(ray.dir).length_squared() / ray.dir.length_squared();
            // Within this relative band f64 rounding of either test could decide either way.
            if (d2 - r * r).abs() < 1e-12 {
                undecidable += 1;
                continue;
            }
            let exact = d2 < r * r;
            inside += exact as u32;
            if exact != (img.get(x, y)[3] == 1.0) {
                mismatches += 1;
            }
        }
    }
    assert_eq!(mismatches, 0, "{undecidable} undecidable pixels");
    assert!(
        inside > 1000,
        "the sphere must cover a good part of the image: {inside}"
    );
}

const BUSY: &str = r#"
[camera]
eye = [0.0, 1.5, 4.0]
width = 45
height = 37
[render]
spp = 4
sampler = "jittered"
seed = 7
shadows = true
[materials.glass]
diffuse = [0.3, 0.5, 0.9, 0.4]
specular = [1.0, 1.0, 1.0]
shininess = 60.0
[materials.gold]
diffuse = [0.8, 0.6, 0.1]
specular = [0.5, 0.5, 0.5]
shininess = 20.0
[[lights]]
position = [1.0, 3.0, 2.0, 1.0]
attenuation = [0.5, 0.1, 0.02]
[[lights]]
position = [-1.0, 2.0, 1.0, 1.0]
spot_direction = [0.5, -1.0, -0.5]
spot_cutoff_deg = 40.0
spot_exponent = 3.0
[[objects]]
shape = "teapot"
tessellation = 6
material = "gold"
shading = "gouraud"
[[objects]]
shape = "sphere"
material = "glass"
scale = [0.6, 0.6, 0.6]
translate = [0.8, 0.4, 0.8]
[[objects]]
shape = "plane"
translate = [0.0, -1.0, 0.0]
"#;

#[test]
fn output_is_bit_identical_at_any_thread_count_and_tile_size() {
    let s = scene(BUSY);
    let a = render_with(&s, 1, 16);
    let b = render_with(&s, 2, 16);
    let c = render_with(&s, 2, 7);
    let d = render_with(&s, 1, 1);
    // More workers than cores, each taking tiles from the shared counter as it frees up.
    let e = render_with(&s, 3, 5);
    let bits = |img: &refshade::film::image::Image| -> Vec<u32> {
        img.pixels.iter().flatten().map(|v| v.to_bits()).collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
    assert_eq!(bits(&a), bits(&d));
    assert_eq!(bits(&a), bits(&e));
    // The scene is not trivial: shadows, translucency and several objects show up.
    let distinct: std::collections::BTreeSet<u32> = bits(&a).into_iter().collect();
    assert!(distinct.len() > 500, "{}", distinct.len());
}

#[test]
fn seeds_change_jittered_images_and_nothing_else() {
    let s1 = scene(BUSY);
    let s2 = scene(&BUSY.replace("seed = 7", "seed = 8"));
    assert_ne!(render_scene(&s1).pixels, render_scene(&s2).pixels);
    assert_eq!(render_scene(&s1).pixels, render_scene(&scene(BUSY)).pixels);
}
