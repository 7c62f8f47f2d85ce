//! The command line: help, version, the output formats and layers, export, --debug-pixel, and
//! command-line values overriding the file's.

use std::path::PathBuf;
use std::process::Command;

fn refshade(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_refshade"))
        .args(args)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("refshade-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn version_and_help() {
    let o = refshade(&["--version"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains(env!("CARGO_PKG_VERSION")));
    let o = refshade(&["render", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--spp",
        "--width",
        "--height",
        "--threads",
        "--seed",
        "--quiet",
        "--debug-pixel",
        "-o",
    ] {
        assert!(help.contains(flag), "help lacks {flag}");
    }
}

#[test]
fn exr_carries_rgba_and_the_requested_layers() {
    let scene = tmp("layers.toml");
    std::fs::write(
        &scene,
        "[camera]\nwidth = 16\nheight = 12\n[render]\nlayers = [\"depth\", \"normal\", \"shading_normal\", \"uv\", \"object_id\", \"triangle_id\"]\n[[objects]]\nshape = \"sphere\"\n",
    )
    .unwrap();
    let out = tmp("layers.exr");
    let o = refshade(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
        "--width",
        "20",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = refshade::output::read_exr_rgba(&out).unwrap();
    assert_eq!(
        (img.width, img.height),
        (20, 12),
        "--width overrides the file"
    );
    // The names, types and miss values written are those scenes/README.md documents: its
    // layer table's rows give each layer's channels in backquotes and the value at a miss.
    let doc = std::fs::read_to_string("scenes/README.md").unwrap();
    let rows: Vec<Vec<&str>> = doc
        .lines()
        .skip_while(|l| !l.starts_with("| layer | channels |"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.split('|').map(str::trim).collect())
        .collect();
    assert_eq!(rows.len(), 6, "one row per layer");
    let quoted = |cell: &str| -> Vec<String> {
        cell.split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect()
    };
    let read = exr::prelude::read_all_flat_layers_from_file(&out).unwrap();
    let written = &read.layer_data[0].channel_data.list;
    let mut documented: Vec<String> = ["A", "B", "G", "R"].map(String::from).to_vec();
    // The corner pixel (0, 0) sees nothing: the unit sphere from z = 5 fills the middle.
    let corner = 0;
    for row in &rows {
        let (kind, miss) = (row[3], row[5]);
        for name in quoted(row[2]) {
            let ch = written
                .iter()
                .find(|c| c.name.to_string() == name)
                .unwrap_or_else(|| panic!("documented channel {name} not written"));
            match (&ch.sample_data, kind) {
                (exr::prelude::FlatSamples::F32(v), "float32") => {
                    let want = if miss.starts_with("+inf") {
                        f32::INFINITY
                    } else {
                        0.0
                    };
                    assert_eq!(v[corner], want, "{name} at a miss");
                }
                (exr::prelude::FlatSamples::U32(v), "uint32") => {
                    assert!(miss.starts_with(&u32::MAX.to_string()), "{miss}");
                    assert_eq!(v[corner], u32::MAX, "{name} at a miss");
                }
                _ => panic!("{name} is not the documented {kind}"),
            }
            documented.push(name);
        }
    }
    let mut names: Vec<String> = written.iter().map(|c| c.name.to_string()).collect();
    names.sort();
    documented.sort();
    assert_eq!(
        names, documented,
        "the channels written are the documented ones"
    );
    let centre = img.get(10, 6);
    assert_eq!(centre[3], 1.0);
}

#[test]
fn export_writes_the_resolved_scene() {
    let out = tmp("default.json");
    let o = refshade(&["export", "scenes/default.toml", "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["format"], "refshade-resolved-scene");
    assert_eq!(
        v["lights"][0]["position"],
        serde_json::json!([1.0, 2.0, 3.0, 1.0])
    );
    assert_eq!(v["objects"][0]["material"]["shininess"], 100.0);
    let n = v["objects"][0]["mesh"]["indices"].as_array().unwrap().len();
    assert!(n > 1000, "the teapot's triangles: {n}");
}

#[test]
fn debug_pixel_explains_the_hit_and_each_light() {
    let o = refshade(&["render", "scenes/default.toml", "--debug-pixel", "256,256"]);
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    for word in [
        "hit object 0",
        "barycentrics",
        "Ng",
        "Ns",
        "uv",
        "light 0 (point)",
        "diffuse",
        "specular",
    ] {
        assert!(s.contains(word), "missing {word}: {s}");
    }
    let o = refshade(&["render", "scenes/default.toml", "--debug-pixel", "999,1"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn png_output_and_summary() {
    let out = tmp("small.png");
    let o = refshade(&[
        "render",
        "scenes/default.toml",
        "-o",
        out.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "48",
        "--spp",
        "4",
    ]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("64x48, 4 spp") && err.contains("rays/s") && err.contains("non-finite"),
        "{err}"
    );
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (64, 48));
    let o = refshade(&["render", "scenes/default.toml", "-o", "x.tiff"]);
    assert_eq!(o.status.code(), Some(2));
}

/// The chunks of a PNG file before its image data, as (type, data), read by walking the
/// length-type-data-CRC records after the signature (PNG 3rd edition 5.3).
fn png_chunks_before_idat(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG signature");
    let mut chunks = Vec::new();
    let mut at = 8;
    while at + 8 <= bytes.len() {
        let len = u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        let kind = String::from_utf8_lossy(&bytes[at + 4..at + 8]).into_owned();
        if kind == "IDAT" {
            return chunks;
        }
        chunks.push((kind, bytes[at + 8..at + 8 + len].to_vec()));
        at += 12 + len;
    }
    panic!("no IDAT chunk");
}

#[test]
fn png_says_whether_its_values_are_srgb_or_linear() {
    let chunks = |linear: bool| {
        let out = tmp(&format!("colour-space-{linear}.png"));
        let mut args = vec![
            "render",
            "scenes/default.toml",
            "-o",
            out.to_str().unwrap(),
            "--width",
            "8",
            "--height",
            "8",
            "--quiet",
        ];
        if linear {
            args.push("--linear-png");
        }
        let o = refshade(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        png_chunks_before_idat(&std::fs::read(&out).unwrap())
    };
    let find = |c: &[(String, Vec<u8>)], kind: &str| {
        c.iter().find(|(k, _)| k == kind).map(|(_, d)| d.clone())
    };
    let be = |d: &[u8]| -> Vec<u32> {
        d.chunks_exact(4)
            .map(|w| u32::from_be_bytes(w.try_into().unwrap()))
            .collect()
    };
    // PNG 3rd edition 11.3.2.5: beside sRGB, gAMA 1/2.2 and cHRM of BT.709 primaries, D65.
    let srgb_chrm = [31270, 32900, 64000, 33000, 30000, 60000, 15000, 6000];
    let srgb = chunks(false);
    let intent = find(&srgb, "sRGB").expect("an sRGB chunk");
    assert!(
        intent == [0] || intent == [1],
        "perceptual or relative colorimetric intent: {intent:?}"
    );
    assert_eq!(be(&find(&srgb, "gAMA").expect("a gAMA chunk")), [45455]);
    assert_eq!(be(&find(&srgb, "cHRM").expect("a cHRM chunk")), srgb_chrm);

    let linear = chunks(true);
    assert_eq!(find(&linear, "sRGB"), None, "linear values are not sRGB");
    assert_eq!(be(&find(&linear, "gAMA").expect("a gAMA chunk")), [100_000]);
    assert_eq!(be(&find(&linear, "cHRM").expect("a cHRM chunk")), srgb_chrm);
}

#[test]
fn bvh_preset_changes_no_pixel_and_a_bad_one_is_named() {
    // The answer of every query is defined by the triangle test alone (src/bvh.rs), so the
    // preset, which only reshapes the tree, must not move a bit of the image.
    changes_no_pixel("--bvh", &["medium", "very_fast", "fast", "slow"], "quick");
}

#[test]
fn shading_kernel_changes_no_pixel_and_a_bad_one_is_named() {
    // The lanes compute the scalar path's operations (src/shade_lanes.rs); a kernel the CPU
    // lacks falls back to the portable lanes.
    changes_no_pixel(
        "--shading",
        &["scalar", "auto", "portable", "avx2", "avx512"],
        "sse9",
    );
}

/// Renders the default scene with `flag` set to each of `values` (the first is the reference)
/// and checks the EXR bytes are the same; `bad` must exit 2 naming the flag and value.
fn changes_no_pixel(flag: &str, values: &[&str], bad: &str) {
    let exr = |v: &str| {
        let out = tmp(&format!("{}-{v}.exr", flag.trim_start_matches('-')));
        let o = refshade(&[
            "render",
            "scenes/default.toml",
            "-o",
            out.to_str().unwrap(),
            "--width",
            "48",
            "--height",
            "40",
            "--spp",
            "4",
            flag,
            v,
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(&out).unwrap()
    };
    let reference = exr(values[0]);
    for v in &values[1..] {
        assert!(exr(v) == reference, "{flag} {v} changed the image");
    }
    let o = refshade(&["render", "scenes/default.toml", flag, bad]);
    assert_eq!(o.status.code(), Some(2));
    let msg = format!("{flag} {bad}: not one of");
    assert!(String::from_utf8_lossy(&o.stderr).contains(&msg));
}

/// `bench --scene` prints one row for the file; with `--no-process` the whole-process cells
/// say "-" (they were not measured), not a zero time, a zero peak or an infinite ratio.
#[test]
fn bench_rows_mark_what_was_not_measured() {
    let scene = tmp("bench.toml");
    std::fs::write(
        &scene,
        "[camera]\nwidth = 8\nheight = 8\n[render]\nspp = 4\n[[objects]]\nshape = \"sphere\"\n",
    )
    .unwrap();
    let o = refshade(&[
        "bench",
        "--scene",
        scene.to_str().unwrap(),
        "--runs",
        "1",
        "--no-process",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let row = out
        .lines()
        .find(|l| l.starts_with("| bench |"))
        .unwrap_or_else(|| panic!("no row for the scene in:\n{out}"));
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    // | scene | resolution | spp | triangles | load | render | M/s | process | peak | error |
    assert_eq!(cells[2], "8x8", "{row}");
    assert_eq!(cells[3], "4", "{row}");
    assert!(
        cells[6].parse::<f64>().is_err() && cells[6].contains('('),
        "{row}"
    );
    assert_eq!(&cells[8..11], ["-", "-", "-"], "{row}");
}
