//! refshade against Mitsuba 3: the committed reference renders of tests/mitsuba/refs/ (made by
//! tests/mitsuba/make_refs.sh with Mitsuba 3.9.1, llvm_ad_rgb, and the gl_direct plugins; see
//! tests/mitsuba/README.md). Needs no Python: it reads refs/manifest.json, checks the sha256 of
//! every scene file and EXR it reads against it, renders each scene with refshade and applies
//! two comparisons.
//!
//! Deterministic. Mitsuba's `stratified` sampler with jitter off puts its 4 x 4 samples at the
//! cell centres, the points of refshade's `grid` sampler at spp 16, so the images differ only
//! by rounding. The bound per pixel and channel (|c|max the pixel's largest colour channel in
//! Mitsuba's image):
//!
//! ```text
//!   |refshade - Mitsuba| <= (n^2 + 16) u |c|max + delta [e La ka + (1 + e) Ld kd + (1 + e + s) Ls ks]
//!   delta = (16 + 4 kappa) u,   u = 2^-24
//! ```
//!
//! where kappa, s, ka, kd and ks are the largest over the surfaces the pixel's n x n grid
//! samples hit (refshade::render::tiles::first_surface), La, Ld, Ls the sums over the lights of
//! att_max times the largest channel of the light's Ia, Id, Is, and e the largest spot exponent.
//!
//! - (n^2 + 16) u |c|max: Mitsuba sums the n^2 samples of a pixel in float32 (at most
//!   (n^2 - 1) u relative for positive terms) and both renderers store float32 (u/2); the
//!   products of colours, 1 / (a + b d + c d^2) and the sum over lights in float32 add a few u
//!   (refshade computes in f64: its own error is below u).
//! - delta bounds Mitsuba's float32 error in a dot product of unit vectors (n.l, n.h, r.v,
//!   (-l).s): 16 u for the ray, the hit point o + t d, the normalisations and the dot products
//!   (a few u each), plus the shading normal's error on Phong-shaded meshes. Embree returns
//!   float32 barycentrics whose absolute error is about u D / h (D the distance of the triangle
//!   from the ray origin, h its smallest altitude) and the interpolated normal moves by dn per
//!   unit of barycentric (dn the largest difference of the triangle's vertex normals): kappa =
//!   D dn / h of the triangle hit, counted 4 times (measured: the worst pixel of smooth_coarse,
//!   at 1 spp on its kappa = 990 sliver triangle, is off by 1.1 kappa u in n.l). Analytic
//!   shapes and faceted meshes have kappa = 0.
//! - The diffuse term kd Id max(n.l, 0) att spot moves by delta Ld kd; the spot's x^e amplifies
//!   delta by e (also on the ambient term ka Ia att spot); the specular x^s by s (|d x^s| <=
//!   s delta for x in [0, 1]). att_max = 1 / a (every cross-check light has a > 0).
//!
//! Samples within that rounding of an edge (an Embree ray slipping through a shared edge, an
//! f32 sphere silhouette), of a shadow boundary (Mitsuba offsets shadow rays by 8.9e-5 (1 +
//! max|p|), refshade by 2^-18 (1 + max|p|)) or of the spot cone's edge (compared in f32 vs
//! f64) can land on the other side: a pixel then differs by one sample's contrast / n^2. Such
//! pixels are counted and the count must stay within POLICY's small per-scene allowance.
//!
//! Statistical, as Mitsuba's own render tests (a per-pixel z-test against a reference mean and
//! variance, Bonferroni-corrected): Mitsuba's `independent` sampler at two seeds, 256 spp each,
//! with each pixel's mean and mean of squares, against STAT_SAMPLES independent samples per
//! pixel from refshade's `random` sampler (spp-1 renders at different seeds, summed in f64).
//! z = |mean_r - mean_m| / se, se^2 = var (1/n_r + 1/n_m) + tau^2, var the pooled sample
//! variance of all n_r + n_m samples plus a float32 floor of 3 x 256 u x (mean of squares),
//! tau = the deterministic bound + 256 u |mean_m| (Mitsuba's float32 film sums 256 samples).
//! The test fails if any of the W x H x 4 pixel-channels has |z| above the critical value of
//! a two-sided normal test at ALPHA / (W H 4): a 1 % chance of a false failure per scene. The
//! same test between Mitsuba's two seeds must pass as well (the noise model's calibration).
//! With the pooled variance |z| cannot exceed sqrt(n_r + n_m) = 24 however large the
//! difference (the difference inflates the pooled variance): a conservative test, still far
//! above the critical value of about 5.2 for a wrong image.
//!
//! `REFSHADE_WRITE_REPORT=1 cargo test --release --test mitsuba_crosscheck` also writes
//! results/mitsuba/NAME.png (refshade | Mitsuba | deterministic error | statistical z) and the
//! metrics table of results/mitsuba/README.md (between its GENERATED markers).

#[path = "common/sha256.rs"]
mod sha256;

use refshade::film::image::Image;
use refshade::film::output::{Encoding8, to_u8};
use refshade::render::tiles::{RenderOptions, render};
use refshade::scene::light::Light;
use refshade::scene::modes::SamplerKind;
use refshade::scene::modes::ShadingMode;
use refshade::scene::resolved::Scene;
use serde_json::Value;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

const REFS: &str = "tests/mitsuba/refs";
const REPORT_DIR: &str = "results/mitsuba";
/// float32 unit roundoff.
const U: f64 = 1.0 / (1u64 << 24) as f64;
/// refshade's samples per pixel in the statistical test.
const STAT_SAMPLES: u32 = 64;
/// First seed of refshade's spp-1 renders (seed, seed + 1, ...), apart from Mitsuba's 1 and 2.
const STAT_SEED0: u64 = 1_000;
/// Family-wise significance of the statistical test, per scene.
const ALPHA: f64 = 0.01;

/// Per scene: the most pixels allowed beyond the deterministic bound, and where they come from.
/// A bound of a few pixels (of 10^4) leaves room for samples within rounding of an edge; every
/// deliberate break of refshade tried (README) moved hundreds.
const POLICY: &[(&str, usize, &str)] = &[
    ("diffuse_point", 4, "none seen; room for silhouette samples"),
    (
        "diffuse_directional",
        4,
        "none seen; room for silhouette samples",
    ),
    (
        "blinn_shininess",
        4,
        "none seen; room for silhouette samples",
    ),
    (
        "phong_shininess",
        4,
        "none seen; room for silhouette samples",
    ),
    ("faceted", 4, "none seen; room for samples on shared edges"),
    (
        "smooth_coarse",
        4,
        "none seen; room for samples on shared edges",
    ),
    ("camera_ortho", 4, "none seen; room for silhouette samples"),
    (
        "camera_perspective",
        4,
        "none seen; room for silhouette samples",
    ),
    ("spot", 4, "none seen; room for samples on the cone's edge"),
    (
        "shadows",
        8,
        "3 seen: one sample each whose shadow ray grazes the ball or the crate within 3e-5",
    ),
    (
        "analytic_vs_tess",
        4,
        "none seen; room for silhouette samples",
    ),
    (
        "multi_light",
        4,
        "none seen; room for samples on the cone's edge",
    ),
];

fn opts() -> RenderOptions {
    RenderOptions {
        threads: Some(2),
        tile_size: 16,
        progress: false,
        ..RenderOptions::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Reading the references

struct Exr {
    width: usize,
    height: usize,
    channels: HashMap<String, Vec<f32>>,
}

impl Exr {
    fn read(path: &Path) -> Exr {
        let image = exr::prelude::read_first_flat_layer_from_file(path)
            .unwrap_or_else(|e| panic!("{}: cannot read the EXR: {e}", path.display()));
        let size = image.layer_data.size;
        let mut channels = HashMap::new();
        for ch in &image.layer_data.channel_data.list {
            let data = match &ch.sample_data {
                exr::prelude::FlatSamples::F32(v) => v.clone(),
                other => panic!(
                    "{}: channel {} is not float32 ({other:?})",
                    path.display(),
                    ch.name
                ),
            };
            channels.insert(ch.name.to_string(), data);
        }
        Exr {
            width: size.0,
            height: size.1,
            channels,
        }
    }

    /// Pixels of the four named channels, row 0 at the top.
    fn rgba(&self, names: [&str; 4]) -> Vec<[f64; 4]> {
        let ch: Vec<&Vec<f32>> = names
            .iter()
            .map(|n| {
                self.channels
                    .get(*n)
                    .unwrap_or_else(|| panic!("the reference has no channel {n}"))
            })
            .collect();
        (0..self.width * self.height)
            .map(|i| [0, 1, 2, 3].map(|c| ch[c][i] as f64))
            .collect()
    }
}

struct RefFile {
    path: PathBuf,
    spp: u32,
    seed: u64,
}

struct SceneRefs {
    name: String,
    scene: PathBuf,
    width: usize,
    height: usize,
    grid_n: u32,
    deterministic: RefFile,
    statistical: Vec<RefFile>,
}

fn str_of<'a>(v: &'a Value, key: &str, what: &str) -> &'a str {
    v[key]
        .as_str()
        .unwrap_or_else(|| panic!("manifest: {what}.{key} missing"))
}

fn u64_of(v: &Value, key: &str, what: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("manifest: {what}.{key} missing"))
}

/// Checks a file against its manifest checksum; the message says how to repair.
fn verify(path: &Path, want: &str, errors: &mut Vec<String>) -> bool {
    match sha256::sha256_file(path) {
        Err(e) => {
            errors.push(format!("{}: cannot read ({e})", path.display()));
            false
        }
        Ok(got) if got != want => {
            errors.push(format!(
                "{}: sha256 {got} differs from the manifest's {want}: the file changed after \
                 make_refs.sh made the references (rerun `bash tests/mitsuba/make_refs.sh`)",
                path.display()
            ));
            false
        }
        Ok(_) => true,
    }
}

fn load_manifest(errors: &mut Vec<String>) -> Vec<SceneRefs> {
    let path = Path::new(REFS).join("manifest.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; run tests/mitsuba/make_refs.sh", path.display()));
    let m: Value = serde_json::from_str(&text).expect("manifest.json is not JSON");
    assert_eq!(
        m["format"], "refshade-mitsuba-references",
        "manifest format"
    );
    let mut out = Vec::new();
    for s in m["scenes"].as_array().expect("manifest: scenes") {
        let name = str_of(s, "name", "scene").to_string();
        let scene = PathBuf::from(str_of(s, "scene", &name));
        verify(&scene, str_of(s, "scene_sha256", &name), errors);
        let mut file = |r: &Value| {
            let p = Path::new(REFS).join(str_of(r, "file", &name));
            verify(&p, str_of(r, "sha256", &name), errors);
            RefFile {
                path: p,
                spp: u64_of(r, "spp", &name) as u32,
                seed: u64_of(r, "seed", &name),
            }
        };
        let det = &s["deterministic"];
        assert_eq!(
            det["sampler"], "stratified",
            "{name}: deterministic sampler"
        );
        assert_eq!(det["jitter"], false, "{name}: deterministic jitter");
        let deterministic = file(det);
        let stat: Vec<RefFile> = s["statistical"]
            .as_array()
            .expect("manifest: statistical")
            .iter()
            .inspect(|r| assert_eq!(r["sampler"], "independent", "{name}: sampler"))
            .map(&mut file)
            .collect();
        assert!(stat.len() >= 2, "{name}: two statistical references");
        out.push(SceneRefs {
            width: u64_of(s, "width", &name) as usize,
            height: u64_of(s, "height", &name) as usize,
            grid_n: u64_of(det, "grid_n", &name) as u32,
            deterministic,
            statistical: stat,
            scene,
            name,
        });
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The rounding bound

/// The scene-wide part of the bound: the lights.
#[derive(Debug)]
struct Bound {
    /// (n^2 + 16) u.
    rel: f64,
    /// Sums over the lights of att_max times the largest channel of Ia, Id, Is.
    la: f64,
    ld: f64,
    ls: f64,
    /// The largest spot exponent.
    e: f64,
}

/// What a pixel's samples hit, for its part of the bound: the largest kappa, shininess (of
/// materials with a specular colour) and ka, kd, ks channels over its n x n grid samples.
#[derive(Clone, Copy, Debug, Default)]
struct PixelHits {
    /// Some sample hit a surface.
    hit: bool,
    kappa: f64,
    s: f64,
    ka: f64,
    kd: f64,
    ks: f64,
}

fn max3(c: glam::DVec4) -> f64 {
    c.x.max(c.y).max(c.z)
}

impl Bound {
    fn of(scene: &Scene, grid_n: u32) -> Bound {
        let (mut la, mut ld, mut ls, mut e) = (0.0, 0.0, 0.0, 0.0f64);
        for light in &scene.lights {
            let att_max = match light {
                Light::Point { attenuation, .. } | Light::Spot { attenuation, .. } => {
                    assert!(attenuation.a > 0.0, "the bound needs a > 0");
                    1.0 / attenuation.a
                }
                Light::Directional { .. } => 1.0,
            };
            if let Light::Spot { cone, .. } = light {
                e = e.max(cone.exponent);
            }
            la += att_max * max3(light.colors().ambient);
            ld += att_max * max3(light.colors().diffuse);
            ls += att_max * max3(light.colors().specular);
        }
        Bound {
            rel: (grid_n * grid_n + 16) as f64 * U,
            la,
            ld,
            ls,
            e,
        }
    }

    /// delta [e La ka + (1 + e) Ld kd + (1 + e + s) Ls ks], delta = (16 + 4 kappa) u.
    fn abs(&self, h: &PixelHits) -> f64 {
        let delta = (16.0 + 4.0 * h.kappa) * U;
        let e = self.e;
        delta * (e * self.la * h.ka + (1.0 + e) * self.ld * h.kd + (1.0 + e + h.s) * self.ls * h.ks)
    }

    fn at(&self, c: &[f64; 4], h: &PixelHits) -> f64 {
        self.rel * c[0].abs().max(c[1].abs()).max(c[2].abs()) + self.abs(h)
    }
}

/// D dn / h of a Phong-shaded triangle seen from `origin` (see the module doc).
fn triangle_kappa(c: &refshade::shade::surface::Corners, origin: glam::DVec3) -> f64 {
    let (p, n) = (c.p, c.n);
    let area2 = (p[1] - p[0]).cross(p[2] - p[0]).length();
    let longest = (0..3)
        .map(|i| (p[(i + 1) % 3] - p[i]).length())
        .fold(0.0, f64::max);
    let dn = (0..3)
        .map(|i| (n[(i + 1) % 3] - n[i]).length())
        .fold(0.0, f64::max);
    if area2 == 0.0 || dn == 0.0 {
        return 0.0;
    }
    let d = p.iter().map(|q| (*q - origin).length()).fold(0.0, f64::max);
    d * dn / (area2 / longest)
}

/// The hits of every pixel's grid samples (the first surface each camera ray shows).
fn pixel_hits(scene: &Scene, grid_n: u32) -> Vec<PixelHits> {
    let cam = &scene.camera;
    let spp = grid_n * grid_n;
    let mut out = Vec::with_capacity((cam.width * cam.height) as usize);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let mut h = PixelHits::default();
            for k in 0..spp {
                let (dx, dy) = SamplerKind::Grid.offset(x, y, k, spp, 0);
                let ray = cam.ray(x as f64 + dx, y as f64 + dy);
                let Some(s) = refshade::render::tiles::first_surface(scene, &ray) else {
                    continue;
                };
                let obj = &scene.objects[s.object as usize];
                let m = &scene.materials[scene.material_for(obj, s.front)];
                h.hit = true;
                if obj.shading == ShadingMode::Phong
                    && let Some(c) = &s.corners
                {
                    h.kappa = h.kappa.max(triangle_kappa(c, ray.origin));
                }
                if max3(m.specular) > 0.0 {
                    h.s = h.s.max(m.shininess);
                }
                h.ka = h.ka.max(max3(m.ambient));
                h.kd = h.kd.max(max3(m.diffuse));
                h.ks = h.ks.max(max3(m.specular));
            }
            out.push(h);
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The statistical test

/// Q(z) = P(Z > z) for a standard normal Z, by Simpson's rule on [z, z + 12] (the rest of the
/// tail is below 1e-32 for z >= 0).
fn normal_tail(z: f64) -> f64 {
    let n = 4000;
    let h = 12.0 / n as f64;
    let phi = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let mut s = phi(z) + phi(z + 12.0);
    for i in 1..n {
        s += phi(z + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// |z| above which a two-sided test at ALPHA / tests rejects (Bonferroni).
fn z_critical(tests: usize) -> f64 {
    let target = ALPHA / tests as f64;
    let (mut lo, mut hi) = (0.0, 40.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if 2.0 * normal_tail(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// A pixel estimate from n samples: per channel the mean and the mean of the squares.
struct Moments {
    n: f64,
    mean: Vec<[f64; 4]>,
    sq: Vec<[f64; 4]>,
}

impl Moments {
    /// The two renders as one (n_a + n_b samples).
    fn pooled(a: &Moments, b: &Moments) -> Moments {
        let n = a.n + b.n;
        let mix = |x: &[[f64; 4]], y: &[[f64; 4]]| -> Vec<[f64; 4]> {
            x.iter()
                .zip(y)
                .map(|(p, q)| [0, 1, 2, 3].map(|c| (a.n * p[c] + b.n * q[c]) / n))
                .collect()
        };
        Moments {
            n,
            mean: mix(&a.mean, &b.mean),
            sq: mix(&a.sq, &b.sq),
        }
    }
}

/// |z| per pixel-channel (see the module doc). `f32_sums`: float32 terms summed per pixel by
/// the float32 renders (Mitsuba's film); `tau0(pixel)`: the rounding between the renderers.
fn zscores(a: &Moments, b: &Moments, f32_sums: f64, tau0: &dyn Fn(usize) -> f64) -> Vec<[f64; 4]> {
    let n = a.n + b.n;
    (0..a.mean.len())
        .map(|i| {
            let t0 = tau0(i);
            [0, 1, 2, 3].map(|c| {
                let (ma, mb) = (a.mean[i][c], b.mean[i][c]);
                let grand = (a.n * ma + b.n * mb) / n;
                let second = (a.n * a.sq[i][c] + b.n * b.sq[i][c]) / n;
                let var = (second - grand * grand).max(0.0) * n / (n - 1.0)
                    + 3.0 * f32_sums * U * a.sq[i][c].max(b.sq[i][c]);
                let tau = t0 + f32_sums * U * ma.abs().max(mb.abs());
                let se = (var * (1.0 / a.n + 1.0 / b.n) + tau * tau).sqrt();
                let d = (ma - mb).abs();
                if se > 0.0 {
                    d / se
                } else if d > 0.0 {
                    f64::INFINITY
                } else {
                    0.0
                }
            })
        })
        .collect()
}

fn mitsuba_moments(r: &RefFile) -> Moments {
    let exr = Exr::read(&r.path);
    Moments {
        n: r.spp as f64,
        mean: exr.rgba(["R", "G", "B", "A"]),
        sq: exr.rgba(["sq.R", "sq.G", "sq.B", "sq.A"]),
    }
}

/// refshade's `random` sampler, one sample per pixel per render, STAT_SAMPLES renders.
fn refshade_moments(scene: &mut Scene) -> Moments {
    let n = (scene.camera.width * scene.camera.height) as usize;
    let mut sum = vec![[0.0f64; 4]; n];
    let mut sq = vec![[0.0f64; 4]; n];
    scene.settings.sampler = SamplerKind::Random;
    scene.settings.spp = 1;
    for k in 0..STAT_SAMPLES {
        scene.settings.seed = STAT_SEED0 + k as u64;
        let (img, _) = render(scene, &opts()).expect("render");
        for (i, p) in img.pixels.iter().enumerate() {
            for c in 0..4 {
                let v = p[c] as f64;
                sum[i][c] += v;
                sq[i][c] += v * v;
            }
        }
    }
    let m = STAT_SAMPLES as f64;
    Moments {
        n: m,
        mean: sum.iter().map(|p| p.map(|x| x / m)).collect(),
        sq: sq.iter().map(|p| p.map(|x| x / m)).collect(),
    }
}

// ---------------------------------------------------------------------------------------------
// One scene

struct Outcome {
    name: String,
    size: (usize, usize),
    /// Largest kappa, shininess and spot exponent the scene's pixels see.
    kappa: f64,
    shininess: f64,
    spot_exponent: f64,
    /// Median and largest per-pixel bound over the pixels that show a surface.
    tol_median: f64,
    tol_max: f64,
    det_max_abs: f64,
    det_max_rel: f64,
    det_rel_q999: f64,
    /// Largest |diff| / bound among the pixels within the bound.
    det_inlier_ratio: f64,
    beyond: Vec<(usize, usize, [f64; 4], [f64; 4])>,
    allowed: usize,
    z_max: f64,
    z_crit: f64,
    z_fail: usize,
    z_worst: (usize, usize, usize),
    self_z_max: f64,
    self_fail: usize,
    seconds: f64,
    failures: Vec<String>,
    images: Option<ReportImages>,
}

struct ReportImages {
    refshade: Vec<[f64; 4]>,
    mitsuba: Vec<[f64; 4]>,
    det_ratio: Vec<f64>,
    z_ratio: Vec<f64>,
}

fn to_f64(img: &Image) -> Vec<[f64; 4]> {
    img.pixels.iter().map(|p| p.map(|x| x as f64)).collect()
}

fn check_scene(r: &SceneRefs, allowed: usize, keep_images: bool) -> Outcome {
    let start = Instant::now();
    let mut scene = Scene::load(&r.scene).unwrap_or_else(|e| panic!("{}: {e}", r.name));
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let mut failures = Vec::new();
    if (w, h) != (r.width, r.height) {
        failures.push(format!(
            "{}: refshade renders {w} x {h}, the references are {} x {}",
            r.name, r.width, r.height
        ));
    }
    let bound = Bound::of(&scene, r.grid_n);
    let hits = pixel_hits(&scene, r.grid_n);

    // Deterministic: the grid sampler at the references' n x n.
    let mitsuba = Exr::read(&r.deterministic.path);
    assert_eq!((mitsuba.width, mitsuba.height), (r.width, r.height));
    let mitsuba = mitsuba.rgba(["R", "G", "B", "A"]);
    assert_eq!(r.deterministic.spp, r.grid_n * r.grid_n);
    scene.settings.sampler = if r.grid_n == 1 {
        SamplerKind::Center
    } else {
        SamplerKind::Grid
    };
    scene.settings.spp = r.grid_n * r.grid_n;
    let ours = to_f64(&render(&scene, &opts()).expect("render").0);
    let (mut max_abs, mut max_rel, mut inlier) = (0.0f64, 0.0f64, 0.0f64);
    let mut rels = Vec::with_capacity(w * h);
    let mut det_ratio = Vec::with_capacity(w * h);
    let mut beyond = Vec::new();
    let mut tols = Vec::with_capacity(w * h);
    for (i, (a, b)) in ours.iter().zip(&mitsuba).enumerate() {
        let tol = bound.at(b, &hits[i]);
        tols.push(tol);
        let scale = b[0].abs().max(b[1].abs()).max(b[2].abs()).max(1e-3);
        let mut worst = 0.0f64;
        for c in 0..4 {
            let d = (a[c] - b[c]).abs();
            // Coverage: a mean of n^2 zeros and ones, exact in both but for edge samples.
            let t = if c == 3 { bound.rel * b[3].abs() } else { tol };
            max_abs = max_abs.max(d);
            if c < 3 {
                max_rel = max_rel.max(d / scale);
                rels.push(d / scale);
            }
            worst = worst.max(if d == 0.0 {
                0.0
            } else if t > 0.0 {
                d / t
            } else {
                f64::INFINITY
            });
        }
        det_ratio.push(worst);
        if worst > 1.0 {
            beyond.push((i % w, i / w, *a, *b));
        } else {
            inlier = inlier.max(worst);
        }
    }
    rels.sort_by(f64::total_cmp);
    let q999 = rels[((rels.len() as f64 * 0.999) as usize).min(rels.len() - 1)];
    // The bound's spread over the pixels that show a surface (the background's is rounding only).
    let mut sorted_tols: Vec<f64> = (0..w * h)
        .filter(|&i| hits[i].hit)
        .map(|i| tols[i])
        .collect();
    sorted_tols.sort_by(f64::total_cmp);
    if sorted_tols.is_empty() {
        sorted_tols.push(0.0);
    }
    if beyond.len() > allowed {
        let mut msg = format!(
            "{}: deterministic: {} pixels differ from Mitsuba beyond the float rounding bound \
             (allowed {allowed}); max |diff| {max_abs:.3e}. First (x, y):",
            r.name,
            beyond.len(),
        );
        for (x, y, a, b) in beyond.iter().take(4) {
            let _ = write!(
                msg,
                " ({x}, {y}) refshade {:?} Mitsuba {:?} bound {:.2e};",
                a.map(|v| v as f32),
                b.map(|v| v as f32),
                tols[y * w + x]
            );
        }
        failures.push(msg);
    }

    // Statistical.
    let m: Vec<Moments> = r.statistical.iter().map(mitsuba_moments).collect();
    assert!(r.statistical.iter().all(|s| s.spp == r.statistical[0].spp));
    assert_ne!(r.statistical[0].seed, r.statistical[1].seed);
    let f32_sums = r.statistical[0].spp as f64;
    let tests = w * h * 4;
    let z_crit = z_critical(tests);
    let pooled = Moments::pooled(&m[0], &m[1]);
    let ours_stat = refshade_moments(&mut scene);
    let tau_det = |i: usize| bound.at(&pooled.mean[i], &hits[i]);
    let z = zscores(&ours_stat, &pooled, f32_sums, &tau_det);
    let self_z = zscores(&m[0], &m[1], f32_sums, &|_| 0.0);
    let (mut z_max, mut z_fail, mut z_worst) = (0.0f64, 0, (0, 0, 0));
    let mut z_ratio = Vec::with_capacity(w * h);
    for (i, p) in z.iter().enumerate() {
        let mut worst = 0.0f64;
        for (c, &v) in p.iter().enumerate() {
            if v > z_max {
                z_max = v;
                z_worst = (i % w, i / w, c);
            }
            if v > z_crit {
                z_fail += 1;
            }
            worst = worst.max(v);
        }
        z_ratio.push(worst / z_crit);
    }
    let self_flat = self_z.iter().flatten();
    let self_z_max = self_flat.clone().fold(0.0f64, |a, &b| a.max(b));
    let self_fail = self_flat.filter(|&&v| v > z_crit).count();
    if z_fail > 0 {
        let (x, y, c) = z_worst;
        let i = y * w + x;
        failures.push(format!(
            "{}: statistical: {z_fail} pixel-channels differ from Mitsuba's independent-sampler \
             mean beyond the Bonferroni bound |z| > {z_crit:.2} (alpha {ALPHA}); worst |z| = \
             {z_max:.3} at ({x}, {y}) channel {c}: refshade {:.6} ({STAT_SAMPLES} samples), \
             Mitsuba {:.6} ({} samples)",
            r.name, ours_stat.mean[i][c], pooled.mean[i][c], pooled.n
        ));
    }
    if self_fail > 0 {
        failures.push(format!(
            "{}: calibration: Mitsuba's seeds {} and {} differ beyond the bound in {self_fail} \
             pixel-channels (max |z| {self_z_max:.3}): the noise model is wrong",
            r.name, r.statistical[0].seed, r.statistical[1].seed
        ));
    }
    let images = keep_images.then_some(ReportImages {
        refshade: ours,
        mitsuba,
        det_ratio,
        z_ratio,
    });
    Outcome {
        name: r.name.clone(),
        size: (w, h),
        kappa: hits.iter().map(|h| h.kappa).fold(0.0, f64::max),
        shininess: hits.iter().map(|h| h.s).fold(0.0, f64::max),
        spot_exponent: bound.e,
        tol_median: sorted_tols[sorted_tols.len() / 2],
        tol_max: sorted_tols[sorted_tols.len() - 1],
        det_max_abs: max_abs,
        det_max_rel: max_rel,
        det_rel_q999: q999,
        det_inlier_ratio: inlier,
        beyond,
        allowed,
        z_max,
        z_crit,
        z_fail,
        z_worst,
        self_z_max,
        self_fail,
        seconds: start.elapsed().as_secs_f64(),
        failures,
        images,
    }
}

// ---------------------------------------------------------------------------------------------
// The report

/// Display: colours scaled by 1 / max(1, the 99.9th percentile of Mitsuba's largest channel)
/// (both panels alike), clamped to [0, 1], sRGB-encoded.
fn tonemap(px: &[[f64; 4]], scale: f64) -> Vec<[u8; 3]> {
    px.iter()
        .map(|p| [0, 1, 2].map(|c| to_u8((p[c] * scale) as f32, Encoding8::Srgb)))
        .collect()
}

/// |diff| / bound (or |z| / z_crit) as a colour: 0 black; within the bound (r <= 1) a blue ramp
/// over log10 r in [-4, 0]; beyond it red (r just above 1) to yellow (r >= 100), and the pixel
/// ringed by a square of that colour.
fn heat(r: f64) -> [u8; 3] {
    if r <= 0.0 {
        return [0, 0, 0];
    }
    if r <= 1.0 {
        let t = ((r.log10() + 4.0) / 4.0).clamp(0.0, 1.0);
        return [0, (90.0 * t) as u8, (60.0 + 195.0 * t) as u8];
    }
    let t = (r.log10() / 2.0).clamp(0.0, 1.0);
    [255, (255.0 * t) as u8, 0]
}

fn write_png(o: &Outcome, dir: &Path) {
    let img = o.images.as_ref().unwrap();
    let (w, h) = o.size;
    let mut lum: Vec<f64> = img
        .mitsuba
        .iter()
        .map(|p| p[0].max(p[1]).max(p[2]))
        .collect();
    lum.sort_by(f64::total_cmp);
    let scale = 1.0 / lum[(lum.len() as f64 * 0.999) as usize].max(1.0);
    let panels = [
        tonemap(&img.refshade, scale),
        tonemap(&img.mitsuba, scale),
        img.det_ratio.iter().map(|&r| heat(r)).collect(),
        img.z_ratio.iter().map(|&r| heat(r)).collect(),
    ];
    let (zoom, gap) = (2, 4);
    let pw = w * zoom;
    let width = 4 * pw + 3 * gap;
    let height = h * zoom;
    let mut buf = vec![255u8; width * height * 3];
    for (k, panel) in panels.iter().enumerate() {
        for y in 0..height {
            for x in 0..pw {
                let p = panel[(y / zoom) * w + x / zoom];
                let o = (y * width + k * (pw + gap) + x) * 3;
                buf[o..o + 3].copy_from_slice(&p);
            }
        }
    }
    // Ring every pixel beyond its bound, so single pixels show at this size.
    for (k, ratios) in [(2, &img.det_ratio), (3, &img.z_ratio)] {
        for (i, &r) in ratios.iter().enumerate() {
            if r <= 1.0 {
                continue;
            }
            let (cx, cy) = (
                (i % w * zoom + zoom / 2) as i64,
                (i / w * zoom + zoom / 2) as i64,
            );
            for dy in -5i64..=5 {
                for dx in -5i64..=5 {
                    let (x, y) = (cx + dx, cy + dy);
                    let ring = dx.abs().max(dy.abs()) >= 4;
                    if ring && x >= 0 && y >= 0 && (x as usize) < pw && (y as usize) < height {
                        let o = (y as usize * width + k * (pw + gap) + x as usize) * 3;
                        buf[o..o + 3].copy_from_slice(&heat(r));
                    }
                }
            }
        }
    }
    let path = dir.join(format!("{}.png", o.name));
    image::save_buffer_with_format(
        &path,
        &buf,
        width as u32,
        height as u32,
        image::ColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

fn metrics_table(outcomes: &[Outcome]) -> String {
    let mut t = String::new();
    t.push_str(
        "| scene | size | s, e, kappa (max) | bound on surfaces: median, max | max abs diff | max rel diff | \
         99.9 % rel | worst inlier diff / bound | pixels beyond (allowed) | max z (critical) | \
         z fails | Mitsuba seed 1 vs 2: max z | verdict |\n",
    );
    t.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for o in outcomes {
        let verdict = if o.failures.is_empty() {
            "agree"
        } else {
            "**DIFFER**"
        };
        let _ = writeln!(
            t,
            "| {} | {} x {} | {}, {}, {:.0} | {:.1e}, {:.1e} | {:.2e} | {:.2e} | {:.2e} | {:.3} | \
             {} ({}) | {:.2} ({:.2}) | {} | {:.2} | {verdict} |",
            o.name,
            o.size.0,
            o.size.1,
            o.shininess,
            o.spot_exponent,
            o.kappa,
            o.tol_median,
            o.tol_max,
            o.det_max_abs,
            o.det_max_rel,
            o.det_rel_q999,
            o.det_inlier_ratio,
            o.beyond.len(),
            o.allowed,
            o.z_max,
            o.z_crit,
            o.z_fail,
            o.self_z_max,
        );
    }
    t
}

const BEGIN: &str = "<!-- BEGIN GENERATED by REFSHADE_WRITE_REPORT=1 cargo test --release --test mitsuba_crosscheck -->";
const END: &str = "<!-- END GENERATED -->";

fn write_report(outcomes: &[Outcome]) {
    let dir = Path::new(REPORT_DIR);
    std::fs::create_dir_all(dir).expect("results/mitsuba");
    for o in outcomes {
        write_png(o, dir);
    }
    let mut section = String::new();
    section.push_str(BEGIN);
    section.push('\n');
    section.push_str(&metrics_table(outcomes));
    section.push_str(
        "\nPixels beyond the deterministic bound (x, y: refshade RGBA | Mitsuba RGBA):\n\n",
    );
    for o in outcomes {
        if o.beyond.is_empty() {
            continue;
        }
        let _ = write!(section, "- {}:", o.name);
        for (x, y, a, b) in &o.beyond {
            let _ = write!(
                section,
                " ({x}, {y}): {:.5?} | {:.5?};",
                a.map(|v| v as f32),
                b.map(|v| v as f32)
            );
        }
        section.push('\n');
    }
    section.push_str(END);
    let path = dir.join("README.md");
    let old = std::fs::read_to_string(&path).unwrap_or_default();
    let text = match (old.find(BEGIN), old.find(END)) {
        (Some(a), Some(b)) if a < b => format!("{}{}{}", &old[..a], section, &old[b + END.len()..]),
        _ => format!("# refshade against Mitsuba 3\n\n{section}\n{old}"),
    };
    std::fs::write(&path, text).expect("results/mitsuba/README.md");
}

// ---------------------------------------------------------------------------------------------

#[test]
fn z_critical_matches_the_normal_quantiles() {
    // 2 Q(1.959964) = 0.05, 2 Q(3.290527) = 0.001 (standard normal table).
    assert!((z_critical(1) - 2.575829).abs() < 1e-5, "{}", z_critical(1));
    assert!((2.0 * normal_tail(1.959964) - 0.05).abs() < 1e-8);
    assert!((2.0 * normal_tail(3.290527) - 0.001).abs() < 1e-9);
}

#[test]
fn refshade_matches_mitsuba_references() {
    let total = Instant::now();
    let mut errors = Vec::new();
    let refs = load_manifest(&mut errors);
    let names: Vec<&str> = refs.iter().map(|r| r.name.as_str()).collect();
    let policy: Vec<&str> = POLICY.iter().map(|p| p.0).collect();
    assert_eq!(
        names, policy,
        "the manifest's scenes and this test's POLICY must list the same scenes"
    );
    assert!(
        errors.is_empty(),
        "checksums:\n{}\n(the references are only evidence if they are the files make_refs.sh wrote)",
        errors.join("\n")
    );
    let report = std::env::var_os("REFSHADE_WRITE_REPORT").is_some_and(|v| v != "0");
    let outcomes: Vec<Outcome> = refs
        .iter()
        .zip(POLICY)
        .map(|(r, p)| check_scene(r, p.1, report))
        .collect();
    for o in &outcomes {
        eprintln!(
            "{:20} {:.2} s  det: max abs {:.2e}, beyond {} ({} allowed), inlier/bound {:.3}  \
             stat: max z {:.2} at {:?} (critical {:.2}, {} fail)  Mitsuba self: {:.2} ({} fail)",
            o.name,
            o.seconds,
            o.det_max_abs,
            o.beyond.len(),
            o.allowed,
            o.det_inlier_ratio,
            o.z_max,
            o.z_worst,
            o.z_crit,
            o.z_fail,
            o.self_z_max,
            o.self_fail
        );
    }
    eprintln!("total {:.1} s", total.elapsed().as_secs_f64());
    if report {
        write_report(&outcomes);
    }
    let failures: Vec<&String> = outcomes.iter().flat_map(|o| &o.failures).collect();
    assert!(
        failures.is_empty(),
        "refshade differs from Mitsuba:\n{}",
        failures
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    );
}
