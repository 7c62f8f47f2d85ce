//! The lighting model against values worked out by hand: a quad in z = 0 facing +z, seen
//! head-on from (0, 0, 3), so the centre pixel's ray hits p = (0, 0, 0) exactly with
//! n = v = (0, 0, 1). Each expected value below is the OpenGL 2.1 section 2.14.1 formula
//! written out with this geometry's numbers, independently of src/shade/lighting.rs.

mod common;
use common::{rel, render_scene, scene};

/// The pixel is stored as f32 (relative rounding 6e-8) after an f64 evaluation: the issue's
/// bound of 1e-6 leaves a margin of 16.
const HAND_TOL: f64 = 1e-6;

const KD: [f64; 3] = [0.5, 0.3, 0.2];
const KS: [f64; 3] = [0.4, 0.6, 0.8];
const KA: [f64; 3] = [0.1, 0.2, 0.3];
const ID: [f64; 3] = [0.9, 0.7, 0.5];
const IS: [f64; 3] = [0.8, 0.9, 1.0];
const IA: [f64; 3] = [0.05, 0.1, 0.15];
const GA: [f64; 3] = [0.2, 0.25, 0.3];

/// The centre pixel of the quad scene lit by `light` (a TOML `[[lights]]` body).
fn centre(light: &str, specular: &str, shininess: f64) -> [f64; 3] {
    let text = format!(
        r#"
[camera]
eye = [0.0, 0.0, 3.0]
width = 9
height = 7
[render]
clamp = "none"
specular = "{specular}"
global_ambient = {GA:?}
[materials.m]
ambient = {KA:?}
diffuse = {KD:?}
specular = {KS:?}
shininess = {shininess}
[[lights]]
ambient = {IA:?}
diffuse = {ID:?}
specular = {IS:?}
{light}
[[objects]]
shape = "mesh"
mesh = "data/quad.obj"
material = "m"
"#
    );
    let p = render_scene(&scene(&text)).get(4, 3);
    [p[0] as f64, p[1] as f64, p[2] as f64]
}

/// colour = ga ka + scale (ka Ia + kd Id n.l + ks Is S), n.l > 0 throughout these tests.
fn expected(scale: f64, n_dot_l: f64, s: f64) -> [f64; 3] {
    let mut c = [0.0; 3];
    for i in 0..3 {
        c[i] =
            GA[i] * KA[i] + scale * (KA[i] * IA[i] + KD[i] * ID[i] * n_dot_l + KS[i] * IS[i] * s);
    }
    c
}

fn check(got: [f64; 3], want: [f64; 3], what: &str) {
    for c in 0..3 {
        assert!(
            rel(got[c], want[c]) < HAND_TOL,
            "{what}, channel {c}: got {} want {} (rel {:e})",
            got[c],
            want[c],
            rel(got[c], want[c])
        );
    }
}

#[test]
fn point_light_with_attenuation_blinn_and_phong() {
    // Light at (1, 2, 3): d = sqrt 14, l = (1, 2, 3)/sqrt 14, n.l = 3/sqrt 14.
    let d = 14f64.sqrt();
    let att = 1.0 / (1.0 + 0.5 * d + 0.25 * 14.0);
    let nl = 3.0 / d;
    // Blinn: l + v = (1, 2, 3 + sqrt 14)/sqrt 14, |l + v|^2 = 2 + 6/sqrt 14, n.h = (3/d + 1)/|l+v|.
    let nh = (nl + 1.0) / (2.0 + 6.0 / d).sqrt();
    // Phong: r = 2 (n.l) n - l = (-1, -2, 3)/sqrt 14, r.v = 3/sqrt 14.
    let rv = 3.0 / d;
    let light = "position = [1.0, 2.0, 3.0, 1.0]\nattenuation = [1.0, 0.5, 0.25]";
    for s in [1.0, 2.0, 5.0, 10.0, 50.0, 100.0, 500.0, 1000.0] {
        check(
            centre(light, "blinn", s),
            expected(att, nl, nh.powf(s)),
            &format!("blinn s={s}"),
        );
        check(
            centre(light, "phong", s),
            expected(att, nl, rv.powf(s)),
            &format!("phong s={s}"),
        );
    }
}

#[test]
fn highlights_up_to_shininess_1000_near_the_mirror_direction() {
    // The light almost behind the eye: n.h close to 1, so even s = 1000 leaves a highlight.
    // l = (0.02, 0.01, 3)/|.|, d^2 = 9.0005.
    let d = 9.0005f64.sqrt();
    let (lx, ly, lz) = (0.02 / d, 0.01 / d, 3.0 / d);
    let nh = (lz + 1.0) / (lx * lx + ly * ly + (lz + 1.0) * (lz + 1.0)).sqrt();
    let rv = lz; // r.v = 2 (n.l)(n.v) - l.v = 2 lz - lz
    let light = "position = [0.02, 0.01, 3.0, 1.0]";
    for s in [1.0, 10.0, 100.0, 300.0, 1000.0] {
        let b = centre(light, "blinn", s);
        check(b, expected(1.0, lz, nh.powf(s)), &format!("blinn s={s}"));
        assert!(nh.powf(s) > 0.9, "the highlight is significant at s={s}");
        check(
            centre(light, "phong", s),
            expected(1.0, lz, rv.powf(s)),
            &format!("phong s={s}"),
        );
    }
}

#[test]
fn directional_light_is_not_attenuated() {
    // w = 0: l = (0, 1, 1)/sqrt 2 everywhere; the attenuation coefficients are ignored.
    let light = "position = [0.0, 1.0, 1.0, 0.0]\nattenuation = [0.0, 0.0, 7.0]";
    let nl = 1.0 / 2f64.sqrt();
    // h = normalize((0, 1/sqrt2, 1/sqrt2 + 1)): |.|^2 = 2 + sqrt 2.
    let nh = (nl + 1.0) / (2.0 + 2f64.sqrt()).sqrt();
    check(
        centre(light, "blinn", 20.0),
        expected(1.0, nl, nh.powf(20.0)),
        "directional",
    );
}

#[test]
fn homogeneous_point_is_divided_by_w() {
    // (2, 4, 6, 2) is the point (1, 2, 3).
    let a = centre("position = [2.0, 4.0, 6.0, 2.0]", "blinn", 8.0);
    let b = centre("position = [1.0, 2.0, 3.0, 1.0]", "blinn", 8.0);
    assert_eq!(a, b);
}

#[test]
fn spot_inside_at_and_outside_the_cutoff() {
    // Light at (0, 0, 2): l = (0, 0, 1), d = 2, n.l = 1, h = n, r = n: S = 1.
    let att = 1.0 / (1.0 + 0.1 * 2.0);
    let base = "position = [0.0, 0.0, 2.0, 1.0]\nattenuation = [1.0, 0.1, 0.0]\n";
    // Inside: axis tilted 20 degrees from -z, cutoff 30: spot = cos(20 deg)^e.
    let t = 20f64.to_radians();
    let inside = format!(
        "{base}spot_direction = [0.0, {}, {}]\nspot_cutoff_deg = 30.0\nspot_exponent = 4.0",
        t.sin(),
        -t.cos()
    );
    let spot = t.cos().powi(4);
    check(
        centre(&inside, "blinn", 5.0),
        expected(att * spot, 1.0, 1.0),
        "inside",
    );
    // Exactly at the cutoff: the axis is perpendicular to -l and the cutoff is 90 degrees, so
    // cos(phi) = 0 = cos(cutoff) exactly: inclusive, spot = 0^0 = 1 with exponent 0 ...
    let at = format!("{base}spot_direction = [1.0, 0.0, 0.0]\nspot_cutoff_deg = 90.0");
    check(
        centre(&at, "blinn", 5.0),
        expected(att, 1.0, 1.0),
        "at the cutoff, e = 0",
    );
    // ... and 0^2 = 0 with exponent 2: only the global ambient term is left.
    let at2 = format!("{at}\nspot_exponent = 2.0");
    check(
        centre(&at2, "blinn", 5.0),
        expected(0.0, 1.0, 1.0),
        "at the cutoff, e = 2",
    );
    // Just outside: cutoff 89.9 degrees.
    let out = format!("{base}spot_direction = [1.0, 0.0, 0.0]\nspot_cutoff_deg = 89.9");
    check(
        centre(&out, "blinn", 5.0),
        expected(0.0, 1.0, 1.0),
        "outside",
    );
    // cutoff 180 is a point light whatever the direction.
    let point = format!("{base}spot_direction = [1.0, 0.0, 0.0]\nspot_cutoff_deg = 180.0");
    check(
        centre(&point, "blinn", 5.0),
        expected(att, 1.0, 1.0),
        "cutoff 180",
    );
}

#[test]
fn light_behind_the_surface_gives_ambient_only() {
    // l.n < 0: no diffuse, no specular (f = 0), the light's ambient term stays.
    let c = centre("position = [0.0, 1.0, -2.0, 1.0]", "blinn", 1.0);
    let mut want = [0.0; 3];
    for i in 0..3 {
        want[i] = GA[i] * KA[i] + KA[i] * IA[i];
    }
    check(c, want, "behind");
}

#[test]
fn f32_would_not_be_accurate_enough_for_high_shininess() {
    // Why lighting is f64: (n.h)^s in f32 loses log2(s) bits. Over a sweep of half vectors
    // near the mirror direction, f32 exceeds the 1e-6 promise at s = 1000 while f64 stays at
    // rounding level.
    let mut worst32 = 0.0f64;
    for k in 1..2000 {
        let theta = k as f64 * 1e-5;
        let nh64 = theta.cos();
        let exact = nh64.powf(1000.0);
        let nh32 = (theta as f32).cos();
        worst32 = worst32.max(rel(nh32.powf(1000.0) as f64, exact));
    }
    assert!(
        worst32 > HAND_TOL,
        "f32 error {worst32:e} unexpectedly small"
    );
}
