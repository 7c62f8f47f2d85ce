//! refshade against real OpenGL: the committed Mesa llvmpipe renders of tests/opengl/refs/
//! (made by `bash tests/opengl/make_refs.sh` with the course's shaders, tests/opengl/README.md).
//! No Python here: the references are PNG files and a JSON manifest.
//!
//! For every manifest entry the scene file is loaded with the entry's render overrides (the
//! rule of make_refs.py: `key = "value"` lines inserted after the `[render]` line) and the
//! object and triangle id layers, rendered at one sample per pixel centre, converted to 8 bits
//! as an UNORM framebuffer stores them (`output::rgba8`, `Encoding8::Linear`: round(255 x) of
//! the clamped straight colour) and compared with the OpenGL image on every pixel whose centre
//! both renderers see on the same triangle of the same object:
//! - every channel of every compared pixel within `TOL` = 1 level, and a 1-level difference
//!   only where refshade's value is within `TIE_MARGIN` of the rounding threshold;
//! - pixels where the ids differ (coverage decided differently at an edge) are masked; every
//!   masked pixel must touch an id boundary, and at most `MASKED_BOUND` of the covered pixels
//!   may be masked;
//! - pixels that both see as background must both be (0, 0, 0, 0).
//!
//! `REFSHADE_WRITE_REPORT=1 cargo test --release --test opengl_crosscheck` also writes
//! results/opengl/: one PNG per entry (OpenGL | refshade | difference) and README.md with the
//! table and the clamp and highlight findings.

use refshade::film::image::{Channel, Image};
use refshade::film::output::{Encoding8, rgba8};
use refshade::render::tiles::{RenderOptions, render};
use refshade::scene::modes::SamplerKind;
use refshade::scene::resolved::Scene;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Largest difference allowed on a compared pixel, in 8-bit levels, per channel. OpenGL
/// (float32 shaders, llvmpipe's pow, normalize and interpolation) and refshade (f64) differ by
/// about 1e-6 relative (tests/opengl/README.md: below 2e-5 against float64): far below half a
/// level, except that a value near a rounding threshold (k + 0.5) / 255 can round either way.
const TOL: i32 = 1;

/// At most this fraction of the covered pixels may be masked. Why: the masked pixels are
/// OpenGL's (tests/opengl/edge_distances.py: at each pixel where render.py's ids differ from a
/// float64 pixel-centre ray cast, refshade's equal the cast, and there are as many such pixels
/// as masked ones). llvmpipe rasterizes in fixed point with 8 sub-pixel bits (vertices on a
/// 1/256-pixel grid), so an edge moves by at most ~0.003 pixel and only pixel centres that
/// close to an edge can change sides (measured: all within 0.0014 pixel). The masked fraction is then about 2 x 0.003 x the edge length per covered pixel,
/// which is 3.4 / s for right triangles with legs of s pixels: about 1% at s = 2 (triangles
/// of 2 square pixels or more; the finest scene, sphere_fine, has ~3). Measured worst: 0.12%
/// (results/opengl/README.md).
const MASKED_BOUND: f64 = 0.01;

/// A 1-level difference must come from rounding: refshade's 255 x within this many levels of
/// the threshold between the two codes. OpenGL's float32 shading is within 2e-5 relative of
/// float64 (tests/opengl/README.md), i.e. 0.005 levels at full scale; 0.05 leaves a factor 10.
const TIE_MARGIN: f64 = 0.05;

/// The clamp finding: pixels where clamp = "lit" and "output" differ by more than this...
const CLAMP_VISIBLE: i32 = 10;
/// ... must be at least this fraction of the covered pixels.
const CLAMP_MIN_FRACTION: f64 = 0.10;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// SHA-256 (FIPS 180-4), to tell a stale reference from a wrong render: the implementation the
// Mitsuba cross-check uses too.
#[path = "common/sha256.rs"]
mod sha256_impl;

fn sha256(data: &[u8]) -> String {
    sha256_impl::sha256_hex(data)
}

#[test]
fn sha256_known_answers() {
    assert_eq!(
        sha256(b""),
        "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
    );
    assert_eq!(
        sha256(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
    // Two blocks, and a longer message (answers from Python's hashlib).
    assert_eq!(
        sha256(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
    );
    let long: Vec<u8> = (0..1000u32).map(|i| (i % 251) as u8).collect();
    assert_eq!(
        sha256(&long),
        "4e4c294b331f7a2099a379bec34b9f9fc03dc46ab465d998f4d683da53487e6d"
    );
}

// ----------------------------------------------------------------------------------------------
// The manifest

struct Entry {
    name: String,
    scene: String,
    scene_sha256: String,
    mode: String,
    overrides: Vec<(String, String)>,
    image: String,
    image_pixels_sha256: String,
    ids: String,
    ids_pixels_sha256: String,
    gl_renderer: String,
    gl_version: String,
    clamp: String,
}

fn str_of(v: &Value, key: &str) -> String {
    v[key]
        .as_str()
        .unwrap_or_else(|| panic!("manifest: entry without a string {key:?}: {v}"))
        .to_string()
}

fn manifest() -> (Value, Vec<Entry>) {
    let path = root().join("tests/opengl/refs/manifest.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run `bash tests/opengl/make_refs.sh` to make the references",
            path.display()
        )
    });
    let m: Value = serde_json::from_str(&text).expect("manifest.json is JSON");
    assert_eq!(m["format"], "refshade-opengl-refs");
    assert_eq!(m["version"], 1);
    let entries = m["entries"]
        .as_array()
        .expect("manifest: entries")
        .iter()
        .map(|e| Entry {
            name: str_of(e, "name"),
            scene: str_of(e, "scene"),
            scene_sha256: str_of(e, "scene_sha256"),
            mode: str_of(e, "mode"),
            overrides: e["render_overrides"]
                .as_array()
                .expect("manifest: render_overrides is a list of [key, value]")
                .iter()
                .map(|kv| {
                    let s = |i: usize| kv[i].as_str().expect("override").to_string();
                    (s(0), s(1))
                })
                .collect(),
            image: str_of(e, "image"),
            image_pixels_sha256: str_of(e, "image_pixels_sha256"),
            ids: str_of(e, "ids"),
            ids_pixels_sha256: str_of(e, "ids_pixels_sha256"),
            gl_renderer: str_of(e, "gl_renderer"),
            gl_version: str_of(e, "gl_version"),
            clamp: str_of(&e["settings"], "clamp"),
        })
        .collect();
    (m, entries)
}

/// The scene text of a variant: make_refs.py's rule, `key = "value"` lines inserted right after
/// the `[render]` line, plus (here only) the id layers, which do not change the colours.
fn variant_text(text: &str, overrides: &[(String, String)], path: &str) -> String {
    let mut lines: Vec<String> = text.split('\n').map(str::to_string).collect();
    let at: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i] == "[render]")
        .collect();
    assert_eq!(at.len(), 1, "{path}: needs exactly one line `[render]`");
    let mut ins: Vec<String> = overrides
        .iter()
        .map(|(k, v)| format!("{k} = \"{v}\""))
        .collect();
    ins.push("layers = [\"object_id\", \"triangle_id\"]".to_string());
    lines.splice(at[0] + 1..at[0] + 1, ins);
    lines.join("\n")
}

// ----------------------------------------------------------------------------------------------
// Frames: 8-bit RGBA plus (object, triangle) per pixel

type Ids = Option<(u32, u32)>;

struct Frame {
    w: u32,
    h: u32,
    rgba: Vec<u8>,
    ids: Vec<Ids>,
}

impl Frame {
    fn px(&self, i: usize) -> [u8; 4] {
        self.rgba[4 * i..4 * i + 4].try_into().unwrap()
    }
}

fn read_png(rel: &str) -> (u32, u32, Vec<u8>) {
    let path = root().join(rel);
    let img = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_rgba8();
    (img.width(), img.height(), img.into_raw())
}

/// The OpenGL frame: the RGBA8 framebuffer's bytes and render.py's ids PNG (RGB = triangle
/// index, A = object id + 1, A = 0 background).
fn gl_frame(e: &Entry) -> Frame {
    let (w, h, rgba) = read_png(&e.image);
    let (wi, hi, idp) = read_png(&e.ids);
    assert_eq!((w, h), (wi, hi), "{}: image and ids sizes differ", e.name);
    for (what, bytes, want) in [
        (&e.image, &rgba, &e.image_pixels_sha256),
        (&e.ids, &idp, &e.ids_pixels_sha256),
    ] {
        assert_eq!(
            &sha256(bytes),
            want,
            "{what}: its pixels do not match the manifest's checksum (a partial update of \
             tests/opengl/refs/? run `bash tests/opengl/make_refs.sh`)"
        );
    }
    let ids = idp
        .chunks(4)
        .map(|p| {
            (p[3] != 0).then(|| {
                (
                    p[3] as u32 - 1,
                    p[0] as u32 | (p[1] as u32) << 8 | (p[2] as u32) << 16,
                )
            })
        })
        .collect();
    Frame { w, h, rgba, ids }
}

fn layer(img: &Image, name: &str) -> Vec<u32> {
    let l = img
        .layers
        .iter()
        .find(|l| l.name == name)
        .unwrap_or_else(|| panic!("no {name} layer"));
    match &l.channels[0].1 {
        Channel::U32(v) => v.clone(),
        Channel::F32(_) => panic!("{name} is not an id layer"),
    }
}

/// llvmpipe's measured UNORM8 rule (tests/opengl/README.md): rint(float32(clamp(x) * 255)),
/// ties to even, applied to the straight colour refshade's `rgba8` divides out.
fn llvmpipe_unorm8(x: f32) -> u8 {
    if x.is_nan() {
        return 0;
    }
    (x.clamp(0.0, 1.0) * 255.0f32).round_ties_even() as u8
}

struct RsFrame {
    frame: Frame,
    /// Channels where `rgba8(Linear)` (round half away from zero of the f64 product) and
    /// llvmpipe's rule give different codes.
    rule_mismatch: usize,
    /// 255 x per channel of the straight colour before rounding (clamped to [0, 255]).
    scaled: Vec<[f64; 4]>,
}

fn refshade_frame(e: &Entry) -> RsFrame {
    let text = std::fs::read_to_string(root().join(&e.scene))
        .unwrap_or_else(|err| panic!("{}: {err}", e.scene));
    assert_eq!(
        sha256(text.as_bytes()),
        e.scene_sha256,
        "{} changed since the OpenGL references were made: run `bash tests/opengl/make_refs.sh` \
         and commit tests/opengl/refs/",
        e.scene
    );
    let scene = Scene::from_str(
        &variant_text(&text, &e.overrides, &e.scene),
        &root().join(&e.scene),
    )
    .unwrap_or_else(|err| panic!("{}: {err}", e.name));
    // What OpenGL draws: one sample at each pixel centre, on a transparent black background.
    assert_eq!(scene.settings.spp, 1, "{}", e.name);
    assert_eq!(scene.settings.sampler, SamplerKind::Center, "{}", e.name);
    assert_eq!(scene.settings.background, glam::DVec4::ZERO, "{}", e.name);
    let (img, _) = render(
        &scene,
        &RenderOptions {
            threads: None,
            tile_size: 16,
            progress: false,
            ..RenderOptions::default()
        },
    )
    .expect("render");
    let rgba = rgba8(&img, Encoding8::Linear);
    let mut rule_mismatch = 0;
    let mut scaled = Vec::with_capacity(img.pixels.len());
    for (p, b) in img.pixels.iter().zip(rgba.chunks(4)) {
        let a = p[3];
        scaled.push([0, 1, 2, 3].map(|c| {
            let x = if c == 3 || a <= 0.0 { p[c] } else { p[c] / a };
            255.0 * (x as f64).clamp(0.0, 1.0)
        }));
        for c in 0..3 {
            let straight = if a > 0.0 { p[c] / a } else { 0.0 };
            rule_mismatch += (llvmpipe_unorm8(straight) != b[c]) as usize;
        }
        rule_mismatch += (llvmpipe_unorm8(a) != b[3]) as usize;
    }
    let (obj, tri) = (layer(&img, "object_id"), layer(&img, "triangle_id"));
    let ids = obj
        .iter()
        .zip(&tri)
        .map(|(&o, &t)| (o != u32::MAX).then_some((o, t)))
        .collect();
    RsFrame {
        frame: Frame {
            w: img.width,
            h: img.height,
            rgba,
            ids,
        },
        rule_mismatch,
        scaled,
    }
}

// ----------------------------------------------------------------------------------------------
// Comparison

#[derive(Clone, Copy, PartialEq)]
enum Class {
    Background,
    Compared(i32),
    Masked,
}

struct Outcome {
    e: Entry,
    gl: Frame,
    rs: Frame,
    class: Vec<Class>,
    covered: usize,
    compared: usize,
    masked: usize,
    background: usize,
    /// Background in both but not (0, 0, 0, 0) in one of them.
    background_bad: usize,
    /// Masked pixels with no id boundary among their 8 neighbours in either image.
    masked_off_edge: Vec<(u32, u32)>,
    /// Masked pixels covered by both (different triangles): largest colour difference.
    masked_both_max: i32,
    masked_both: usize,
    /// compared pixels by their largest channel difference (index 0, 1, 2 = "2 or more").
    hist: [usize; 3],
    max_diff: i32,
    /// The compared pixels beyond TOL, described (at most 20).
    over: Vec<String>,
    n_over: usize,
    rule_mismatch: usize,
    /// Over the channels that differ by 1 level: the largest distance, in levels, of refshade's
    /// 255 x from the rounding threshold between the two codes (k + 0.5).
    one_level_margin: f64,
}

fn max_channel_diff(a: [u8; 4], b: [u8; 4]) -> i32 {
    (0..4)
        .map(|c| (a[c] as i32 - b[c] as i32).abs())
        .max()
        .unwrap()
}

fn compare(e: Entry, gl: Frame, rs: RsFrame) -> Outcome {
    let RsFrame {
        frame: rs,
        rule_mismatch,
        scaled,
    } = rs;
    assert_eq!(
        (gl.w, gl.h),
        (rs.w, rs.h),
        "{}: OpenGL image {}x{}, refshade {}x{}",
        e.name,
        gl.w,
        gl.h,
        rs.w,
        rs.h
    );
    let (w, h) = (gl.w as usize, gl.h as usize);
    let mut o = Outcome {
        class: Vec::with_capacity(w * h),
        covered: 0,
        compared: 0,
        masked: 0,
        background: 0,
        background_bad: 0,
        masked_off_edge: Vec::new(),
        masked_both_max: 0,
        masked_both: 0,
        hist: [0; 3],
        max_diff: 0,
        over: Vec::new(),
        n_over: 0,
        rule_mismatch,
        one_level_margin: 0.0,
        e,
        gl,
        rs,
    };
    for i in 0..w * h {
        let (x, y) = ((i % w) as u32, (i / w) as u32);
        let (gi, ri) = (o.gl.ids[i], o.rs.ids[i]);
        let (gp, rp) = (o.gl.px(i), o.rs.px(i));
        let class = match (gi, ri) {
            (None, None) => {
                o.background += 1;
                if gp != [0; 4] || rp != [0; 4] {
                    o.background_bad += 1;
                }
                Class::Background
            }
            (Some(a), Some(b)) if a == b => {
                let d = max_channel_diff(gp, rp);
                o.compared += 1;
                o.hist[d.min(2) as usize] += 1;
                for c in 0..4 {
                    if (gp[c] as i32 - rp[c] as i32).abs() == 1 {
                        let k = gp[c].min(rp[c]) as f64;
                        let m = (scaled[i][c] - (k + 0.5)).abs();
                        o.one_level_margin = o.one_level_margin.max(m);
                    }
                }
                o.max_diff = o.max_diff.max(d);
                if d > TOL {
                    o.n_over += 1;
                    if o.over.len() < 20 {
                        o.over.push(format!(
                            "pixel ({x}, {y}) object {} triangle {}: OpenGL {gp:?}, refshade \
                             {rp:?} (difference {d})",
                            a.0, a.1
                        ));
                    }
                }
                Class::Compared(d)
            }
            _ => {
                o.masked += 1;
                if gi.is_some() && ri.is_some() {
                    o.masked_both += 1;
                    o.masked_both_max = o.masked_both_max.max(max_channel_diff(gp, rp));
                }
                let at_edge = [&o.gl.ids, &o.rs.ids].iter().any(|ids| {
                    (-1i64..=1).any(|dy| {
                        (-1i64..=1).any(|dx| {
                            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                            (0..w as i64).contains(&nx)
                                && (0..h as i64).contains(&ny)
                                && ids[ny as usize * w + nx as usize] != ids[i]
                        })
                    })
                });
                if !at_edge {
                    o.masked_off_edge.push((x, y));
                }
                Class::Masked
            }
        };
        o.class.push(class);
    }
    o.covered = o.compared + o.masked;
    o
}

fn outcomes() -> &'static Vec<Outcome> {
    static ALL: OnceLock<Vec<Outcome>> = OnceLock::new();
    ALL.get_or_init(|| {
        let (_, entries) = manifest();
        assert!(!entries.is_empty(), "the manifest lists no references");
        entries
            .into_iter()
            .map(|e| {
                let gl = gl_frame(&e);
                let rs = refshade_frame(&e);
                compare(e, gl, rs)
            })
            .collect()
    })
}

fn outcome(name: &str) -> &'static Outcome {
    outcomes()
        .iter()
        .find(|o| o.e.name == name)
        .unwrap_or_else(|| panic!("the manifest has no entry {name}"))
}

fn verdict(o: &Outcome) -> &'static str {
    if o.n_over == 0
        && o.background_bad == 0
        && o.masked_off_edge.is_empty()
        && (o.masked as f64) <= MASKED_BOUND * o.covered as f64
    {
        "pass"
    } else {
        "FAIL"
    }
}

#[test]
fn every_opengl_reference_matches_within_one_level() {
    let mut failures = Vec::new();
    for o in outcomes() {
        println!(
            "{:24} compared {:6} masked {:4} ({:.3}%) max diff {} (0: {}, 1: {}) background {}",
            o.e.name,
            o.compared,
            o.masked,
            100.0 * o.masked as f64 / o.covered.max(1) as f64,
            o.max_diff,
            o.hist[0],
            o.hist[1],
            o.background
        );
        assert!(
            o.compared > 1000,
            "{}: only {} compared pixels",
            o.e.name,
            o.compared
        );
        if o.n_over > 0 {
            failures.push(format!(
                "{} ({}): {} compared pixels differ by more than {TOL} level(s):\n    {}",
                o.e.name,
                o.e.scene,
                o.n_over,
                o.over.join("\n    ")
            ));
        }
        if o.background_bad > 0 {
            failures.push(format!(
                "{}: {} background pixels are not (0, 0, 0, 0) in both images",
                o.e.name, o.background_bad
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn one_level_differences_are_rounding_near_ties() {
    for o in outcomes() {
        assert!(
            o.one_level_margin <= TIE_MARGIN,
            "{}: a channel differs by 1 level with refshade's 255 x {:.4} levels from the \
             rounding threshold: a real shading difference, not rounding",
            o.e.name,
            o.one_level_margin
        );
    }
}

#[test]
fn masked_pixels_are_few_and_on_edges() {
    let mut failures = Vec::new();
    for o in outcomes() {
        let frac = o.masked as f64 / o.covered.max(1) as f64;
        if frac > MASKED_BOUND {
            failures.push(format!(
                "{}: {} of {} covered pixels masked ({:.3}% > {:.1}%)",
                o.e.name,
                o.masked,
                o.covered,
                100.0 * frac,
                100.0 * MASKED_BOUND
            ));
        }
        if !o.masked_off_edge.is_empty() {
            failures.push(format!(
                "{}: masked pixels away from every id boundary (a coverage disagreement inside a \
                 triangle): {:?}",
                o.e.name, o.masked_off_edge
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_reference_was_made_by_mesa_llvmpipe() {
    let (m, entries) = manifest();
    for e in &entries {
        assert!(
            e.gl_renderer.starts_with("llvmpipe"),
            "{}: {}",
            e.name,
            e.gl_renderer
        );
        assert!(
            e.gl_version.contains("Mesa"),
            "{}: {}",
            e.name,
            e.gl_version
        );
        assert_eq!(e.gl_version, m["gl"]["GL_VERSION"], "{}", e.name);
        assert_eq!(e.mode, e.overrides[0].1, "{}", e.name);
    }
    for mode in ["gouraud", "phong", "flat"] {
        let scenes: std::collections::BTreeSet<&str> = entries
            .iter()
            .filter(|e| e.mode == mode)
            .map(|e| e.scene.as_str())
            .collect();
        assert!(scenes.len() >= 6, "{mode}: only {} scenes", scenes.len());
    }
}

// ----------------------------------------------------------------------------------------------
// Clamping: refshade's "output" is the course's shaders on a GPU, "lit" is fixed-function GL

struct ClampFinding {
    covered: usize,
    /// Pixels covered in all four images with the same ids.
    common: usize,
    /// Pixels where "lit" and "output" differ by more than CLAMP_VISIBLE: refshade, OpenGL.
    visible: [usize; 2],
    /// Largest lit-output difference: refshade, OpenGL.
    largest: [i32; 2],
    /// Largest difference refshade vs OpenGL: output vs GL-course, lit vs GL-lit, and the
    /// mismatched pairs output vs GL-lit, lit vs GL-course.
    matched: [i32; 2],
    crossed: [i32; 2],
    /// Pixels with red = 255: refshade lit, refshade output, GL lit, GL output.
    saturated: [usize; 4],
}

fn clamp_finding() -> ClampFinding {
    let lit = outcome("clamp-gouraud-lit");
    let out = outcome("clamp-gouraud-output");
    let frames = [&lit.rs, &out.rs, &lit.gl, &out.gl];
    let n = lit.gl.rgba.len() / 4;
    let mut f = ClampFinding {
        covered: lit.covered,
        common: 0,
        visible: [0; 2],
        largest: [0; 2],
        matched: [0; 2],
        crossed: [0; 2],
        saturated: [0; 4],
    };
    for i in 0..n {
        let ids = frames[0].ids[i];
        if ids.is_none() || frames.iter().any(|fr| fr.ids[i] != ids) {
            continue;
        }
        f.common += 1;
        let p = frames.map(|fr| fr.px(i));
        for (k, (a, b)) in [(p[0], p[1]), (p[2], p[3])].into_iter().enumerate() {
            let d = max_channel_diff(a, b);
            f.largest[k] = f.largest[k].max(d);
            f.visible[k] += (d > CLAMP_VISIBLE) as usize;
        }
        f.matched[0] = f.matched[0].max(max_channel_diff(p[1], p[3]));
        f.matched[1] = f.matched[1].max(max_channel_diff(p[0], p[2]));
        f.crossed[0] = f.crossed[0].max(max_channel_diff(p[1], p[2]));
        f.crossed[1] = f.crossed[1].max(max_channel_diff(p[0], p[3]));
        for (k, q) in p.iter().enumerate() {
            f.saturated[k] += (q[0] == 255) as usize;
        }
    }
    f
}

#[test]
fn clamp_output_is_the_course_shaders_and_lit_is_fixed_function() {
    let lit = outcome("clamp-gouraud-lit");
    let out = outcome("clamp-gouraud-output");
    assert_eq!(
        lit.e.overrides,
        [
            ("shading".into(), "gouraud".into()),
            ("clamp".into(), "lit".into())
        ]
    );
    assert_eq!(
        out.e.overrides,
        [
            ("shading".into(), "gouraud".into()),
            ("clamp".into(), "output".into())
        ]
    );
    let f = clamp_finding();
    assert!(
        f.common as f64 >= 0.99 * f.covered as f64,
        "{} of {}",
        f.common,
        f.covered
    );
    // Each refshade mode matches its OpenGL counterpart...
    assert!(
        f.matched[0] <= TOL,
        "output vs GL (course shaders): {}",
        f.matched[0]
    );
    assert!(
        f.matched[1] <= TOL,
        "lit vs GL (ClampLit, fixed-function): {}",
        f.matched[1]
    );
    // ... and the two modes differ visibly, in both renderers alike.
    for (k, who) in ["refshade", "OpenGL"].iter().enumerate() {
        assert!(
            f.visible[k] as f64 >= CLAMP_MIN_FRACTION * f.common as f64,
            "{who}: lit and output differ by more than {CLAMP_VISIBLE} levels on only {} of {} \
             pixels",
            f.visible[k],
            f.common
        );
    }
    assert!(f.crossed[0] > CLAMP_VISIBLE && f.crossed[1] > CLAMP_VISIBLE);
    // output saturates a larger region than lit: the interpolated colour exceeds 1 there.
    assert!(
        f.saturated[1] > 2 * f.saturated[0].max(1),
        "{:?}",
        f.saturated
    );
    assert!(
        f.saturated[3] > 2 * f.saturated[2].max(1),
        "{:?}",
        f.saturated
    );
}

// ----------------------------------------------------------------------------------------------
// The course's highlight point: Gouraud shading loses a highlight inside a large triangle

struct HighlightFinding {
    /// (object, triangle) under refshade Phong's brightest pixel (red channel).
    triangle: (u32, u32),
    /// That pixel, and OpenGL Phong's brightest pixel.
    peak_pixel: (u32, u32),
    gl_peak_pixel: (u32, u32),
    region: usize,
    /// Largest red value over the triangle's pixels: GL Gouraud, refshade Gouraud, GL Phong,
    /// refshade Phong, GL flat, refshade flat.
    peaks: [u8; 6],
    /// The red value of each image at peak_pixel.
    at_peak: [u8; 6],
}

fn highlight_finding() -> HighlightFinding {
    let g = outcome("sphere_coarse-gouraud");
    let p = outcome("sphere_coarse-phong");
    let fl = outcome("sphere_coarse-flat");
    let w = p.rs.w;
    let brightest = |fr: &Frame| {
        let i = (0..fr.ids.len())
            .max_by_key(|&i| (fr.rgba[4 * i], std::cmp::Reverse(i)))
            .unwrap();
        (i, ((i as u32) % w, (i as u32) / w))
    };
    let (pi, peak_pixel) = brightest(&p.rs);
    let (_, gl_peak_pixel) = brightest(&p.gl);
    let triangle = p.rs.ids[pi].expect("the brightest pixel is on the sphere");
    let frames = [&g.gl, &g.rs, &p.gl, &p.rs, &fl.gl, &fl.rs];
    let region: Vec<usize> = (0..p.rs.ids.len())
        .filter(|&i| frames.iter().all(|fr| fr.ids[i] == Some(triangle)))
        .collect();
    let peaks = frames.map(|fr| region.iter().map(|&i| fr.rgba[4 * i]).max().unwrap_or(0));
    let at_peak = frames.map(|fr| fr.rgba[4 * pi]);
    HighlightFinding {
        triangle,
        peak_pixel,
        gl_peak_pixel,
        region: region.len(),
        peaks,
        at_peak,
    }
}

#[test]
fn coarse_sphere_gouraud_loses_the_highlight_phong_shows() {
    let h = highlight_finding();
    // The scene puts the highlight on the centroid of triangle 20 (tests/opengl/scenes/
    // sphere_coarse.toml); both renderers' Phong images peak there.
    assert_eq!(h.triangle, (0, 20));
    let gl = &outcome("sphere_coarse-phong").gl;
    let gl_tri = gl.ids[(h.gl_peak_pixel.1 * gl.w + h.gl_peak_pixel.0) as usize];
    assert_eq!(gl_tri, Some(h.triangle));
    assert!(
        h.region > 300,
        "the highlight triangle covers {} pixels",
        h.region
    );
    let [gl_g, rs_g, gl_p, rs_p, gl_f, rs_f] = h.peaks;
    // Phong shows the highlight (specular + diffuse + ambient > 1 at n = h: saturated red) ...
    assert!(gl_p >= 250 && rs_p >= 250, "Phong peaks {gl_p} {rs_p}");
    // ... Gouraud loses it: the corners' n.h^40 < 0.005, so the triangle's red stays near the
    // diffuse + ambient level (0.1 n.l + 0.04 -> at most 36 levels).
    assert!(gl_g <= 40 && rs_g <= 40, "Gouraud peaks {gl_g} {rs_g}");
    // OpenGL and refshade agree on every peak within TOL.
    for (a, b, what) in [
        (gl_g, rs_g, "Gouraud"),
        (gl_p, rs_p, "Phong"),
        (gl_f, rs_f, "flat"),
    ] {
        assert!(
            (a as i32 - b as i32).abs() <= TOL,
            "{what}: OpenGL {a}, refshade {b}"
        );
    }
    let [.., gl_fc, rs_fc] = h.at_peak;
    assert_eq!(gl_fc, gl_f);
    assert_eq!(rs_fc, rs_f);
}

// ----------------------------------------------------------------------------------------------
// The report: results/opengl/

const SCALE: u32 = 2;
const GAP: u32 = 4;

fn panels(o: &Outcome) -> (u32, u32, Vec<u8>) {
    let (w, h) = (o.gl.w, o.gl.h);
    let pw = w * SCALE;
    let (tw, th) = (3 * pw + 2 * GAP, h * SCALE);
    let mut out = vec![0u8; (tw * th * 4) as usize];
    for px in out.chunks_mut(4) {
        px.copy_from_slice(&[96, 96, 96, 255]);
    }
    let over = |p: [u8; 4]| {
        let a = p[3] as u32;
        let bg = 24u32;
        [0, 1, 2].map(|c| ((p[c] as u32 * a + bg * (255 - a) + 127) / 255) as u8)
    };
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let diff = match o.class[i] {
                Class::Background => [0, 0, 40],
                Class::Compared(0) => [0, 0, 0],
                Class::Compared(d) if d <= TOL => [160, 160, 160],
                Class::Compared(_) => [255, 0, 0],
                Class::Masked => [255, 0, 255],
            };
            let cols = [over(o.gl.px(i)), over(o.rs.px(i)), diff];
            for (k, c) in cols.iter().enumerate() {
                for sy in 0..SCALE {
                    for sx in 0..SCALE {
                        let (ox, oy) = (k as u32 * (pw + GAP) + x * SCALE + sx, y * SCALE + sy);
                        let j = ((oy * tw + ox) * 4) as usize;
                        out[j..j + 3].copy_from_slice(c);
                    }
                }
            }
        }
    }
    (tw, th, out)
}

fn stem(scene: &str) -> &str {
    Path::new(scene).file_stem().unwrap().to_str().unwrap()
}

fn report_text(m: &Value) -> String {
    let all = outcomes();
    let gl = &m["gl"];
    let mut t = String::new();
    let w = &mut t;
    writeln!(w, "# OpenGL cross-check: refshade against Mesa llvmpipe\n").unwrap();
    writeln!(
        w,
        "Generated by `REFSHADE_WRITE_REPORT=1 cargo test --release --test opengl_crosscheck` \
         (tests/opengl_crosscheck.rs) from refshade as built and the committed OpenGL references \
         in tests/opengl/refs/, which `bash tests/opengl/make_refs.sh` makes with the course's \
         shaders on `{}`, `{}` (GLSL {}, moderngl {}). Do not edit by hand: rerun the command.\n",
        gl["GL_RENDERER"].as_str().unwrap_or("?"),
        gl["GL_VERSION"].as_str().unwrap_or("?"),
        gl["GL_SHADING_LANGUAGE_VERSION"].as_str().unwrap_or("?"),
        gl["moderngl"].as_str().unwrap_or("?"),
    )
    .unwrap();
    writeln!(
        w,
        "Both sides draw one sample at each pixel centre. refshade's image is converted to 8 bits \
         as an UNORM framebuffer stores it (`output::rgba8` with `Encoding8::Linear`: \
         round(255 x) of the clamped colour). A pixel is compared when both renderers see the \
         same triangle of the same object at its centre (refshade's `object_id` and \
         `triangle_id` layers, render.py's id pass); the others are masked. Every compared \
         pixel must agree within {TOL} level in each channel (R, G, B, A); at most \
         {:.0}% of the covered pixels may be masked, and every masked pixel must touch an id \
         boundary (coverage decided differently at an edge, never inside a triangle).\n",
        100.0 * MASKED_BOUND
    )
    .unwrap();
    writeln!(
        w,
        "`NAME.png`: OpenGL (left) | refshade (middle) | difference (right), enlarged {SCALE}x. \
         The colour panels are the stored 8-bit values (linear, no sRGB curve) over dark grey \
         where alpha = 0. Difference panel: black = identical, grey = {TOL} level in some \
         channel, red = more than {TOL} (none may exist), magenta = masked, dark blue = \
         background in both.\n"
    )
    .unwrap();
    writeln!(w, "## Per scene and mode\n").unwrap();
    writeln!(
        w,
        "| scene | mode | clamp | size | pixels compared | exact | 1 level | masked | largest \
         difference | verdict | image |"
    )
    .unwrap();
    writeln!(w, "|---|---|---|---|---:|---:|---:|---:|---:|---|---|").unwrap();
    let (mut compared, mut masked, mut covered, mut worst, mut one) = (0, 0, 0, 0, 0);
    let mut worst_frac: f64 = 0.0;
    for o in all {
        writeln!(
            w,
            "| {} | {} | {} | {}x{} | {} | {} | {} | {} ({:.3}%) | {} | {} | [png]({}.png) |",
            stem(&o.e.scene),
            o.e.mode,
            o.e.clamp,
            o.gl.w,
            o.gl.h,
            o.compared,
            o.hist[0],
            o.hist[1],
            o.masked,
            100.0 * o.masked as f64 / o.covered.max(1) as f64,
            o.max_diff,
            verdict(o),
            o.e.name
        )
        .unwrap();
        compared += o.compared;
        masked += o.masked;
        covered += o.covered;
        one += o.hist[1];
        worst = worst.max(o.max_diff);
        worst_frac = worst_frac.max(o.masked as f64 / o.covered.max(1) as f64);
    }
    let masked_both: usize = all.iter().map(|o| o.masked_both).sum();
    let masked_both_max = all.iter().map(|o| o.masked_both_max).max().unwrap_or(0);
    let rule: usize = all.iter().map(|o| o.rule_mismatch).sum();
    let margin = all.iter().map(|o| o.one_level_margin).fold(0.0, f64::max);
    let off_edge: usize = all.iter().map(|o| o.masked_off_edge.len()).sum();
    let flat_masked: usize = all
        .iter()
        .filter(|o| o.e.mode == "flat")
        .map(|o| o.masked)
        .sum();
    writeln!(
        w,
        "\nAll {} images: {compared} pixels compared, {} identical, {one} differ by 1 level, the \
         largest difference is {worst}; {masked} of {covered} covered pixels masked \
         ({:.3}%; the worst image {:.3}%, bound {:.0}%), {off_edge} masked pixels away from an \
         id boundary.\n",
        all.len(),
        compared - one,
        100.0 * masked as f64 / covered.max(1) as f64,
        100.0 * worst_frac,
        100.0 * MASKED_BOUND
    )
    .unwrap();
    writeln!(
        w,
        "Why the masked bound is {:.0}%: the masked pixels are OpenGL's. \
         `python3 tests/opengl/edge_distances.py` compares render.py's ids with a float64 \
         pixel-centre ray cast of the flat renders. When this text was written it found 31 \
         such pixels (this report masks {flat_masked} in its flat rows), at every one of them \
         refshade's hit equals the float64 cast, and every one lies within 0.0014 pixel of a \
         triangle edge. That fits llvmpipe's fixed-point \
         rasterizer (8 sub-pixel bits: vertices on a 1/256-pixel grid, edges moved by at most \
         ~0.003 pixel). The masked fraction is then about \
         2 x 0.003 x the edge length per covered pixel, 3.4 / s for right triangles with legs of \
         s pixels: about 1% for triangles of 2 square pixels, less for larger ones. The same pixels are \
         masked in every mode of a scene (coverage does not depend on shading). Of the masked \
         pixels, {masked_both} are covered by both renderers (a different triangle, or the \
         other object at a silhouette); their colours differ by up to {masked_both_max} levels, \
         which is not compared: they are different surfaces.\n",
        100.0 * MASKED_BOUND
    )
    .unwrap();
    writeln!(
        w,
        "The 1-level differences are rounding near-ties, not shading differences: on every \
         channel that differs by 1, refshade's value 255 x lies within {margin:.4} levels of the \
         threshold k + 0.5 between the two codes (asserted: at most {TIE_MARGIN}), so a \
         relative difference of ~1e-5 between float32 and f64 evaluation decides the \
         rounding.\n"
    )
    .unwrap();
    writeln!(
        w,
        "8-bit conversion: over all images, refshade's `rgba8` (round half away from zero of \
         the f64 product) and llvmpipe's measured rule (rint(float32(255 x)), ties to even) give \
         different codes on {rule} channels.\n"
    )
    .unwrap();

    let c = clamp_finding();
    let lit = outcome("clamp-gouraud-lit");
    writeln!(w, "## Clamping (`{}`)\n", lit.e.scene).unwrap();
    writeln!(
        w,
        "Two large triangles (the front face of a cube) with a strong point light near one \
         shared corner, Gouraud shading: that corner's lit colour is about 2, the far corners' \
         about 0.2. OpenGL runs the course's shaders twice: as they are (unclamped varyings, \
         the RGBA8 framebuffer clamps: refshade's `clamp = \"output\"`) and with the vertex \
         colour clamped before interpolation (`ClampLit`, what fixed-function GL does: \
         refshade's `clamp = \"lit\"`). On the {} pixels the four images all cover:\n",
        c.common
    )
    .unwrap();
    writeln!(
        w,
        "| comparison | largest difference | pixels > {CLAMP_VISIBLE} levels |"
    )
    .unwrap();
    writeln!(w, "|---|---:|---:|").unwrap();
    writeln!(
        w,
        "| refshade output vs OpenGL course shaders | {} | 0 |",
        c.matched[0]
    )
    .unwrap();
    writeln!(
        w,
        "| refshade lit vs OpenGL ClampLit | {} | 0 |",
        c.matched[1]
    )
    .unwrap();
    writeln!(
        w,
        "| refshade lit vs refshade output | {} | {} ({:.1}%) |",
        c.largest[0],
        c.visible[0],
        100.0 * c.visible[0] as f64 / c.common.max(1) as f64
    )
    .unwrap();
    writeln!(
        w,
        "| OpenGL ClampLit vs OpenGL course shaders | {} | {} ({:.1}%) |",
        c.largest[1],
        c.visible[1],
        100.0 * c.visible[1] as f64 / c.common.max(1) as f64
    )
    .unwrap();
    writeln!(
        w,
        "| refshade output vs OpenGL ClampLit (mismatched) | {} | |",
        c.crossed[0]
    )
    .unwrap();
    writeln!(
        w,
        "| refshade lit vs OpenGL course shaders (mismatched) | {} | |",
        c.crossed[1]
    )
    .unwrap();
    writeln!(
        w,
        "\nSaturated pixels (red = 255): refshade lit {}, refshade output {}, OpenGL ClampLit \
         {}, OpenGL course shaders {}. With `output` the interpolated colour exceeds 1 over a \
         large part of the triangles and the framebuffer clamps it there; with `lit` only the \
         pixels next to the bright corner reach 1. The test asserts each refshade mode within \
         {TOL} level of its OpenGL counterpart and at least {:.0}% of the pixels differing by \
         more than {CLAMP_VISIBLE} levels between the modes, in both renderers. See \
         [clamp-gouraud-lit.png](clamp-gouraud-lit.png) and \
         [clamp-gouraud-output.png](clamp-gouraud-output.png).\n",
        c.saturated[0],
        c.saturated[1],
        c.saturated[2],
        c.saturated[3],
        100.0 * CLAMP_MIN_FRACTION
    )
    .unwrap();

    let h = highlight_finding();
    let g = outcome("sphere_coarse-gouraud");
    writeln!(
        w,
        "## The highlight inside a large triangle (`{}`)\n",
        g.e.scene
    )
    .unwrap();
    writeln!(
        w,
        "A 48-triangle sphere; the point light puts the Blinn highlight (n = h) on the centroid \
         of triangle {} (about 30 degrees of normal from each of its corners; shininess 40, so \
         the corners' specular n.h^40 is below 0.005). Region: the {} pixels that all six images \
         see on that triangle. Red channel (the material's diffuse red is 0.1, so red is mostly \
         specular), in 8-bit levels:\n",
        h.triangle.1, h.region
    )
    .unwrap();
    writeln!(
        w,
        "| image | peak red in the region | red at refshade Phong's peak pixel ({}, {}) |",
        h.peak_pixel.0, h.peak_pixel.1
    )
    .unwrap();
    writeln!(w, "|---|---:|---:|").unwrap();
    for (k, name) in [
        "OpenGL Gouraud",
        "refshade Gouraud",
        "OpenGL Phong",
        "refshade Phong",
        "OpenGL flat",
        "refshade flat",
    ]
    .iter()
    .enumerate()
    {
        writeln!(w, "| {name} | {} | {} |", h.peaks[k], h.at_peak[k]).unwrap();
    }
    writeln!(
        w,
        "\nBoth Gouraud renders lose the highlight (peak {} and {}: diffuse and ambient only, \
         the largest value at a corner of the triangle), both Phong renders show it (peak {} and \
         {}; OpenGL's brightest pixel is ({}, {})). Flat shading evaluates once at the centroid, \
         exactly where the highlight is, and paints the whole triangle with it. The test asserts \
         Phong >= 250, Gouraud <= 40, and OpenGL within {TOL} level of refshade for each mode. \
         See [sphere_coarse-gouraud.png](sphere_coarse-gouraud.png), \
         [sphere_coarse-phong.png](sphere_coarse-phong.png).\n",
        h.peaks[0], h.peaks[1], h.peaks[2], h.peaks[3], h.gl_peak_pixel.0, h.gl_peak_pixel.1
    )
    .unwrap();
    writeln!(w, "## Scenes\n").unwrap();
    writeln!(w, "| scene | file | triangles | lights | projection |").unwrap();
    writeln!(w, "|---|---|---:|---:|---|").unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for e in m["entries"].as_array().unwrap() {
        let scene = e["scene"].as_str().unwrap();
        if seen.insert(scene.to_string()) {
            let s = &e["settings"];
            writeln!(
                w,
                "| {} | `{scene}` | {} | {} | {} |",
                stem(scene),
                s["triangles"],
                s["lights"],
                s["projection"].as_str().unwrap_or("?")
            )
            .unwrap();
        }
    }
    t
}

/// Writes results/opengl/ when REFSHADE_WRITE_REPORT is set (the table is also printed by
/// `every_opengl_reference_matches_within_one_level` with --nocapture).
#[test]
fn report() {
    if std::env::var_os("REFSHADE_WRITE_REPORT").is_none() {
        return;
    }
    let dir = root().join("results/opengl");
    std::fs::create_dir_all(&dir).unwrap();
    for o in outcomes() {
        let (w, h, px) = panels(o);
        let path = dir.join(format!("{}.png", o.e.name));
        image::save_buffer_with_format(
            &path,
            &px,
            w,
            h,
            image::ColorType::Rgba8,
            image::ImageFormat::Png,
        )
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
    let (m, _) = manifest();
    std::fs::write(dir.join("README.md"), report_text(&m)).unwrap();
    println!("wrote {}", dir.display());
}
