//! Bad input: each class of mistake gets exit code 2, a message naming the file and the key
//! path or line, and no output file is created or overwritten.

use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A fresh directory holding `scene.toml` and any extra files.
fn setup(scene: &str, files: &[(&str, &str)]) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let dir = std::env::temp_dir().join(format!("refshade-bad-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    dir
}

/// Runs `refshade render` on the scene; returns stderr after checking the exit code and that
/// neither a new output nor a change to an existing one happened.
fn fails(scene: &str, files: &[(&str, &str)]) -> String {
    let dir = setup(scene, files);
    let existing = dir.join("old.png");
    std::fs::write(&existing, b"previous result").unwrap();
    for out in [dir.join("new.exr"), existing.clone()] {
        let o = Command::new(env!("CARGO_BIN_EXE_refshade"))
            .args(["render", "--quiet"])
            .arg(dir.join("scene.toml"))
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "stderr: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(
            err.contains("scene.toml") || err.contains(".obj"),
            "names no file: {err}"
        );
        assert!(!dir.join("new.exr").exists(), "an output file was created");
        assert_eq!(std::fs::read(&existing).unwrap(), b"previous result");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains("partial"))
            .collect();
        assert!(leftovers.is_empty(), "temporary files left behind");
        if out == existing {
            return err;
        }
    }
    unreachable!()
}

const OK_OBJECT: &str = "[[objects]]\nshape = \"sphere\"\n";

fn with(extra: &str) -> String {
    format!("{extra}\n{OK_OBJECT}")
}

#[test]
fn unknown_key_names_line_and_column() {
    let e = fails(&with("[camera]\nwidht = 64"), &[]);
    assert!(e.contains("line 2") && e.contains("widht"), "{e}");
}

#[test]
fn wrong_type_names_the_line() {
    let e = fails(&with("[camera]\nwidth = 64\nheight = \"tall\""), &[]);
    assert!(e.contains("line 3"), "{e}");
}

#[test]
fn nan_and_infinite_numbers_name_the_key() {
    let e = fails(&with("[camera]\nfov_y_deg = nan"), &[]);
    assert!(e.contains("camera.fov_y_deg"), "{e}");
    let e = fails(&with("[camera]\neye = [inf, 0.0, 1.0]"), &[]);
    assert!(e.contains("camera.eye[0]") && e.contains("finite"), "{e}");
    let e = fails(&with("[[lights]]\nposition = [1.0, nan, 0.0, 1.0]"), &[]);
    assert!(e.contains("lights[0].position[1]"), "{e}");
}

#[test]
fn non_positive_sizes_are_rejected() {
    let e = fails(&with("[camera]\nwidth = 0"), &[]);
    assert!(e.contains("camera.width"), "{e}");
    let e = fails(
        &with("[camera]\nprojection = \"orthographic\"\nview_height = -2.0"),
        &[],
    );
    assert!(e.contains("camera.view_height"), "{e}");
    let e = fails(
        "[[objects]]\nshape = \"sphere\"\nscale = [1.0, 0.0, 1.0]\n",
        &[],
    );
    assert!(e.contains("objects[0].scale[1]"), "{e}");
}

#[test]
fn field_of_view_outside_0_180_is_rejected() {
    for fov in ["180.0", "0.0", "-5.0", "200.0"] {
        let e = fails(&with(&format!("[camera]\nfov_y_deg = {fov}")), &[]);
        assert!(
            e.contains("camera.fov_y_deg") && e.contains("(0, 180)"),
            "{e}"
        );
    }
}

#[test]
fn degenerate_view_and_up_vectors_are_rejected() {
    let e = fails(
        &with("[camera]\neye = [1.0, 2.0, 3.0]\ntarget = [1.0, 2.0, 3.0]"),
        &[],
    );
    assert!(e.contains("camera.target"), "{e}");
    let e = fails(
        &with("[camera]\neye = [0.0, 5.0, 0.0]\nup = [0.0, 2.0, 0.0]"),
        &[],
    );
    assert!(e.contains("camera.up") && e.contains("parallel"), "{e}");
    let e = fails(&with("[camera]\nup = [0.0, 0.0, 0.0]"), &[]);
    assert!(e.contains("camera.up"), "{e}");
}

/// Huge or tiny camera vectors are reported for what they are (the eye at 1e300 used to be
/// "camera.up: must not be parallel to the view direction"): eye and target beyond the
/// coordinates the renderer supports, an up whose length under- or overflows, and an eye and
/// target too close to give a direction, each with what is allowed.
#[test]
fn huge_camera_coordinates_are_named_with_the_range_allowed() {
    for (camera, key, allowed) in [
        ("eye = [1e300, 0.0, 0.0]", "camera.eye", "within +-1e10"),
        ("eye = [0.0, 0.0, -2e10]", "camera.eye", "within +-1e10"),
        (
            "target = [0.0, 1e12, 0.0]",
            "camera.target",
            "within +-1e10",
        ),
        (
            "up = [0.0, 1e300, 0.0]",
            "camera.up",
            "within [1e-150, 1e150]",
        ),
        (
            "up = [0.0, 1e-320, 0.0]",
            "camera.up",
            "within [1e-150, 1e150]",
        ),
        (
            "eye = [0.0, 0.0, 1e-200]\ntarget = [0.0, 0.0, 0.0]",
            "camera.target",
            "at least 1e-150 apart",
        ),
    ] {
        let e = fails(&with(&format!("[camera]\n{camera}")), &[]);
        assert!(
            e.contains(key) && e.contains(allowed) && !e.contains("parallel"),
            "{camera}: {e}"
        );
    }
}

#[test]
fn missing_files_are_named() {
    let e = fails(
        "[[objects]]\nshape = \"sphere\"\n[[objects]]\nshape = \"mesh\"\nmesh = \"nope.obj\"\n",
        &[],
    );
    assert!(
        e.contains("scene.toml: objects[1].mesh")
            && e.contains("nope.obj")
            && e.contains("cannot read"),
        "names the scene file, the key and the OBJ file: {e}"
    );
    // A scene file that does not exist.
    let o = Command::new(env!("CARGO_BIN_EXE_refshade"))
        .args([
            "render",
            "/nonexistent/scene.toml",
            "-o",
            "/tmp/refshade-never.png",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scene.toml"));
}

const MESH_SCENE: &str = "[[objects]]\nshape = \"mesh\"\nmesh = \"m.obj\"\n";

#[test]
fn mesh_with_nan_vertex_names_the_line() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 NaN 0\nf 1 2 3\n";
    let e = fails(MESH_SCENE, &[("m.obj", obj)]);
    assert!(e.contains("m.obj") && e.contains("line 3"), "{e}");
}

#[test]
fn mesh_with_out_of_range_index_names_the_line() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 3\nf 1 2 7\n";
    let e = fails(MESH_SCENE, &[("m.obj", obj)]);
    assert!(e.contains("line 6") && e.contains("\"7\""), "{e}");
}

#[test]
fn malformed_faces_name_the_line_and_what_is_allowed() {
    let v = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    for (face, says) in [
        ("f a b c", "not an integer"),
        ("f 1 2", "f takes 3 or more vertices"),
        ("f 0 1 2", "OBJ indices start at 1"),
        ("f 1 2 4", "out of range"),
    ] {
        let e = fails(MESH_SCENE, &[("m.obj", &format!("{v}f 1 2 3\n{face}\n"))]);
        assert!(
            e.contains("m.obj: line 5:") && e.contains(says),
            "{face}: {e}"
        );
    }
}

#[test]
fn statements_obj_does_not_define_are_warned_about_and_the_render_proceeds() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nthis is garbage\ns off\nf 1 2 3\nxyzzy 1 2\n";
    let dir = setup(MESH_SCENE, &[("m.obj", obj)]);
    let out = dir.join("out.png");
    // --quiet silences the progress bar and the summary, not warnings (README).
    let o = Command::new(env!("CARGO_BIN_EXE_refshade"))
        .args(["render", "--quiet", "--width", "8", "--height", "8"])
        .arg(dir.join("scene.toml"))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.exists(), "the render proceeds");
    for line in ["m.obj: line 4: \"this\"", "m.obj: line 7: \"xyzzy\""] {
        assert!(err.contains(line), "no warning {line}: {err}");
    }
    assert!(
        err.contains("m.obj: line 5: s statements are ignored"),
        "an OBJ statement refshade does not use: {err}"
    );
}

#[test]
fn impossible_light_values_say_what_is_allowed() {
    let e = fails(
        &with("[[lights]]\nposition = [0.0, 1.0, 0.0, 1.0]\nspot_cutoff_deg = 120.0"),
        &[],
    );
    assert!(
        e.contains("lights[0].spot_cutoff_deg") && e.contains("[0, 90] or exactly 180"),
        "{e}"
    );
    let e = fails(&with("[[lights]]\nattenuation = [0.0, 0.0, 0.0]"), &[]);
    assert!(e.contains("lights[0].attenuation"), "{e}");
    let e = fails(&with("[[lights]]\nattenuation = [1.0, -0.5, 0.0]"), &[]);
    assert!(e.contains("lights[0].attenuation[1]"), "{e}");
    let e = fails(&with("[[lights]]\nspace = \"object:nobody\""), &[]);
    assert!(e.contains("lights[0].space"), "{e}");
}

#[test]
fn bad_names_and_enumerations_list_the_choices() {
    let e = fails(&with("[render]\nshading = \"smooth\""), &[]);
    assert!(
        e.contains("render.shading") && e.contains("\"gouraud\""),
        "{e}"
    );
    let e = fails(
        "[[objects]]\nshape = \"sphere\"\nmaterial = \"nope\"\n",
        &[],
    );
    assert!(e.contains("objects[0].material"), "{e}");
    let e = fails(&with("[render]\nspp = 8\nsampler = \"grid\""), &[]);
    assert!(e.contains("render.spp") && e.contains("square"), "{e}");
    let e = fails(&with("[materials.m]\ndiffuse = [0.5, 0.5]"), &[]);
    assert!(e.contains("materials.m.diffuse"), "{e}");
}

#[test]
fn coordinates_beyond_f32_precision_are_rejected() {
    let e = fails(
        "[[objects]]\nshape = \"box\"\nscale = [1.0e11, 1.0, 1.0]\n",
        &[],
    );
    assert!(e.contains("objects[0]") && e.contains("within"), "{e}");
}

/// Runs `refshade ARGS` under an address-space limit of `kb` kilobytes (`ulimit -v`), in `dir`.
fn under_address_space_limit(kb: u64, dir: &std::path::Path, args: &[&str]) -> (i32, String) {
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {kb} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_refshade"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    // A signal (an abort is SIGABRT, exit 134 in a shell) leaves no code.
    let code = o.status.code().unwrap_or(-1);
    (code, String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Far above what refshade needs to start and render a small scene (its worker threads and
/// the allocator's arenas reserve address space it does not touch), far below the cases'
/// needs: the reproducers ran under these limits.
const LIMIT_1_2_GB: u64 = 1_200_000;
const LIMIT_2_GB: u64 = 2_000_000;

#[test]
fn a_mesh_too_big_for_memory_is_refused_not_aborted() {
    // 67,108,864 triangles: about 24 GB.
    let dir = setup(
        "[camera]\nwidth = 64\nheight = 64\n[[objects]]\nshape = \"teapot\"\ntessellation = 1024\n",
        &[],
    );
    let (code, err) = under_address_space_limit(
        LIMIT_1_2_GB,
        &dir,
        &["render", "scene.toml", "-o", "out.png", "--quiet"],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("scene.toml: objects[0].tessellation: 1024")
            && err.contains("67108864 triangles")
            && err.contains("ulimit -v"),
        "{err}"
    );
    assert!(!dir.join("out.png").exists());
}

#[test]
fn an_image_too_big_for_memory_is_refused_not_aborted() {
    let dir = setup(OK_OBJECT, &[]);
    let (code, err) = under_address_space_limit(
        LIMIT_2_GB,
        &dir,
        &[
            "render",
            "scene.toml",
            "-o",
            "out.png",
            "--width",
            "32768",
            "--height",
            "32768",
            "--quiet",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("32768 x 32768 pixels") && err.contains("--width") && err.contains("memory"),
        "{err}"
    );
    assert!(!dir.join("out.png").exists());
    // The same limit leaves room for an ordinary render.
    let (code, err) = under_address_space_limit(
        LIMIT_2_GB,
        &dir,
        &["render", "scene.toml", "-o", "out.png", "--quiet"],
    );
    assert_eq!(code, 0, "{err}");
}
