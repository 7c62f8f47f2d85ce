//! The command line: help, version, the output formats and layers, export, --debug-pixel, and
//! command-line values overriding the file's.

use refshade::accel::traversal::Traversal;
use refshade::base::isa::CpuKernel;
use refshade::shade::shade_lanes::ShadingKernel;
use std::io::Write;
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
    let img = refshade::film::output::read_exr_rgba(&out).unwrap();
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

/// The one-pixel report shows each light's terms where the shading mode evaluates the lighting
/// model (shading::lit_at, the rule the fragment colour follows): Gouraud at the three corners,
/// flat at the centroid, faceted and Phong at the sample.
#[test]
fn debug_pixel_shows_the_terms_where_the_mode_lights() {
    let base = std::fs::read_to_string("tests/opengl/scenes/sphere_coarse.toml").unwrap();
    for (mode, note, corners) in [
        ("gouraud", "at each corner", 3),
        ("flat", "at the centroid", 0),
        ("faceted", "at the sample", 0),
        ("phong", "at the sample", 0),
    ] {
        let path = tmp(&format!("debug_{mode}.toml"));
        let text = base.replacen(
            "\n[render]\n",
            &format!("\n[render]\nshading = \"{mode}\"\n"),
            1,
        );
        assert_ne!(text, base, "the scene has a [render] table");
        std::fs::write(&path, text).unwrap();
        let o = refshade(&["render", path.to_str().unwrap(), "--debug-pixel", "80,80"]);
        let s = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{mode}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(s.contains(&format!("light terms {note}")), "{mode}: {s}");
        assert_eq!(s.matches("  corner ").count(), corners, "{mode}: {s}");
        assert_eq!(
            s.matches("light 0 (point)").count(),
            corners.max(1),
            "{mode}: {s}"
        );
    }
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
    // The answer of every query is defined by the triangle test alone (src/accel/bvh.rs), so the
    // preset, which only reshapes the tree, must not move a bit of the image.
    changes_no_pixel("--bvh", &["medium", "very_fast", "fast", "slow"], "quick");
}

#[test]
fn shading_kernel_changes_no_pixel_and_a_bad_one_is_named() {
    // The lanes compute the scalar path's operations (src/shade/shade_lanes.rs); a kernel the CPU
    // lacks is refused (a_kernel_this_cpu_lacks_is_refused_naming_what_it_runs).
    let mut values = vec!["scalar", "auto"];
    let lanes = refshade::base::isa::exercised("cli --shading", &ShadingKernel::ALL[1..]);
    values.extend(lanes.iter().map(|k| k.name()));
    changes_no_pixel("--shading", &values, "sse9");
}

/// A kernel named on the command line that this CPU lacks is bad input: exit 2 before any
/// work, with a message naming the features missing and the kernels that run, for `render
/// --shading`, `bench --shading` and `bench --traversal`. On a CPU that runs every kernel
/// there is nothing to refuse, and the test checks instead that each is accepted; it says
/// on stderr which case ran.
#[test]
fn a_kernel_this_cpu_lacks_is_refused_naming_what_it_runs() {
    let scene = tmp("kernels.toml");
    std::fs::write(
        &scene,
        "[camera]\nwidth = 8\nheight = 8\n[[objects]]\nshape = \"teapot\"\n",
    )
    .unwrap();
    let scene = scene.to_str().unwrap();
    let (mut refused, mut accepted) = (Vec::new(), Vec::new());
    let mut check =
        |flag: &str, name: &str, lacking: Option<&str>, runs: Vec<&str>, args: &[&str]| {
            let out = tmp(&format!("kernel-{name}.png"));
            let mut all = args.to_vec();
            all.extend([flag, name]);
            if args[0] == "render" {
                all.extend(["-o", out.to_str().unwrap(), "--quiet"]);
            }
            let o = refshade(&all);
            let err = String::from_utf8_lossy(&o.stderr);
            match lacking {
                Some(features) => {
                    assert_eq!(o.status.code(), Some(2), "{all:?}: {err}");
                    let want = format!(
                        "{flag} {name}: this CPU has no {features}; it runs: {}",
                        runs.join(", ")
                    );
                    assert!(err.contains(&want), "{all:?}: {err}\nwanted: {want}");
                    assert!(o.stdout.is_empty(), "{all:?} did work before refusing");
                    assert!(!out.exists(), "{all:?} wrote {}", out.display());
                    refused.push(format!("{args0} {flag} {name}", args0 = args[0]));
                }
                None => {
                    assert!(o.status.success(), "{all:?}: {err}");
                    accepted.push(format!("{args0} {flag} {name}", args0 = args[0]));
                }
            }
        };
    let bench = ["bench", "--scene", scene, "--runs", "1", "--no-process"];
    for k in ShadingKernel::ALL {
        let runs = refshade::base::isa::runs(&ShadingKernel::ALL);
        check(
            "--shading",
            k.name(),
            k.lacking(),
            runs.clone(),
            &["render", scene],
        );
        check("--shading", k.name(), k.lacking(), runs, &bench);
    }
    for t in Traversal::ALL {
        let runs = refshade::base::isa::runs(&Traversal::ALL[1..]);
        check("--traversal", t.name(), t.lacking(), runs, &bench);
    }
    let said = if refused.is_empty() {
        format!(
            "this CPU runs every kernel: each accepted ({})",
            accepted.join(", ")
        )
    } else {
        format!("refused as this CPU lacks them: {}", refused.join(", "))
    };
    let _ = writeln!(std::io::stderr(), "kernels: cli requested kernels: {said}");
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

/// An output that cannot be created is bad input found before any work (exit 2, naming the
/// path and why): a missing directory, a file where the directory should be, a directory as
/// the name, an unknown extension. A render of the default scene at 256 spp takes minutes on
/// two cores, so a check made only after rendering would not end within the test's patience
/// and would exit 1 ("cannot write the image"). Nothing is left behind.
#[test]
fn an_output_that_cannot_be_created_is_refused_before_rendering() {
    let dir = tmp("outputs");
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("nodir").join("x.png");
    let under_a_file = PathBuf::from("Cargo.toml").join("x.png");
    let a_directory = dir.join("a.png");
    std::fs::create_dir_all(&a_directory).unwrap();
    let unknown = dir.join("x.tiff");
    for (out, why) in [
        (&missing, "does not exist"),
        (&under_a_file, "is not a directory"),
        (&a_directory, "is a directory"),
        (&unknown, "must end in .exr or .png"),
    ] {
        let start = std::time::Instant::now();
        let o = refshade(&[
            "render",
            "scenes/default.toml",
            "-o",
            out.to_str().unwrap(),
            "--spp",
            "256",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", out.display());
        assert!(
            err.contains(&out.display().to_string()) && err.contains(why),
            "{}: {err}",
            out.display()
        );
        // The default scene's load and BVH build take well under a second; its render at
        // 256 spp takes minutes.
        const BEFORE_RENDERING: std::time::Duration = std::time::Duration::from_secs(10);
        assert!(start.elapsed() < BEFORE_RENDERING, "{}", out.display());
    }
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(left, [a_directory], "files left behind");
    let o = refshade(&[
        "bench",
        "--scene",
        "scenes/default.toml",
        "-o",
        missing.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "bench -o");
    assert!(o.stdout.is_empty(), "bench ran before refusing its output");
}

/// `bench --only` with a name no benchmark scene has is bad input listing the names (it
/// used to print an empty table, exit 0); the bench finds its scenes from any working
/// directory (the default `--root` is the source tree), and a `--root` without them is bad
/// input saying what to give.
/// The names of the bench's fixed scenes (`refshade bench --only NAME`; README).
const BENCH_SCENES: [&str; 6] = [
    "sphere100k",
    "sphere100k_shadows",
    "teapot",
    "translucent",
    "shadows_ref",
    "multi_light_ref",
];

#[test]
fn bench_names_its_scenes_and_finds_them_from_anywhere() {
    let o = refshade(&["bench", "--only", "nosuchscene", "--no-process"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for name in BENCH_SCENES {
        assert!(err.contains(name), "{name} not listed: {err}");
    }
    assert!(o.stdout.is_empty());

    let elsewhere = tmp("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let run_in = |dir: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "bench",
            "--only",
            "multi_light_ref",
            "--runs",
            "1",
            "--no-process",
        ];
        args.extend(extra);
        Command::new(env!("CARGO_BIN_EXE_refshade"))
            .args(&args)
            .current_dir(dir)
            .output()
            .unwrap()
    };
    let o = run_in(&elsewhere, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("| multi_light_ref |"));

    let o = run_in(&elsewhere, &["--root", "."]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("give --root the directory of the refshade repository"),
        "{err}"
    );
}

/// Every numeric option states its real range in one message, for a negative number (as
/// `--spp -3` and `--spp=-3`, neither getting clap's "use '-- -3'" tip), zero where it is not
/// allowed and one past the top; exit 2.
#[test]
fn numeric_options_state_their_range() {
    let side = refshade::scene::camera::MAX_IMAGE_SIDE.to_string();
    let u32_max = u32::MAX.to_string();
    let render = ["render", "scenes/default.toml"];
    let bench = ["bench", "--scene", "scenes/default.toml", "--no-process"];
    let cases: [(&[&str], &str, &str, &str); 11] = [
        (&render, "--spp", "1", &u32_max),
        (&render, "--width", "1", &side),
        (&render, "--height", "1", &side),
        (&render, "--threads", "1", "1024"),
        (&render, "--tile-size", "1", &side),
        (&render, "--seed", "0", "18446744073709551615"),
        (&bench, "--runs", "1", "10000"),
        (&bench, "--threads", "1", "1024"),
        (&bench, "--spp", "1", &u32_max),
        (&bench, "--width", "1", &side),
        (&bench, "--height", "1", &side),
    ];
    for (cmd, flag, lo, hi) in cases {
        let want = format!("must be an integer in [{lo}, {hi}]");
        let below = (lo.parse::<u128>().unwrap() as i128 - 1).to_string();
        let above = (hi.parse::<u128>().unwrap() + 1).to_string();
        let mut tries = vec![vec![flag.to_string(), "-3".into()]];
        tries.push(vec![format!("{flag}=-3")]);
        tries.push(vec![flag.to_string(), below]);
        tries.push(vec![flag.to_string(), above]);
        tries.push(vec![flag.to_string(), "2.5".into()]);
        for t in tries {
            let mut args: Vec<&str> = cmd.to_vec();
            args.extend(t.iter().map(String::as_str));
            let o = refshade(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
            assert!(err.contains(&want), "{args:?}: {err}\nwanted: {want}");
            assert!(!err.contains("tip:"), "{args:?}: {err}");
        }
    }
}

/// The options of a subcommand's `--help`: each option's names (`-o`, `--output`), without
/// `--help` itself.
fn help_options(sub: &str) -> Vec<Vec<String>> {
    let o = refshade(&[sub, "--help"]);
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(str::trim_start)
        .filter(|l| l.starts_with('-'))
        .map(|l| {
            let names = l.split("  ").next().unwrap();
            names
                .split([',', ' '])
                .filter(|w| w.starts_with('-'))
                .map(String::from)
                .collect::<Vec<_>>()
        })
        .filter(|names| !names.iter().any(|n| n == "--help"))
        .collect()
}

/// The README's command-line synopsis names exactly the options of each subcommand's
/// `--help`: every option is in it (by its long or short name), and it names none that
/// does not exist.
#[test]
fn readme_synopsis_matches_the_help() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let section = readme
        .split("## Command line")
        .nth(1)
        .and_then(|s| s.split("```").nth(1))
        .expect("README.md has a ## Command line section with a synopsis block");
    for sub in ["render", "export", "bench"] {
        // The subcommand's lines and their indented continuations, comments left out.
        let mut flags = Vec::new();
        let mut inside = false;
        for line in section.lines() {
            if line.starts_with("refshade ") {
                inside = line.split_whitespace().nth(1) == Some(sub);
            }
            if inside {
                let text = line.split('#').next().unwrap();
                flags.extend(
                    text.split(|c: char| c.is_whitespace() || "[]|".contains(c))
                        .filter(|w| w.starts_with('-') && w.len() > 1)
                        .map(String::from),
                );
            }
        }
        let options = help_options(sub);
        for names in &options {
            assert!(
                names.iter().any(|n| flags.contains(n)),
                "README's synopsis of {sub} lacks {names:?}"
            );
        }
        for f in &flags {
            assert!(
                options.iter().any(|names| names.contains(f)),
                "README's synopsis of {sub} names {f}, which {sub} --help does not have"
            );
        }
    }
}
