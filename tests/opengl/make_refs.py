#!/usr/bin/env python3
"""Regenerate (or check) the committed OpenGL reference images in tests/opengl/refs/.

    bash tests/opengl/make_refs.sh            # builds refshade, runs setup.sh, then this
    bash tests/opengl/make_refs.sh --check    # re-render into a temp dir, compare, exit 1 on drift

For every scene tests/opengl/scenes/NAME.toml and every variant of it (VARIANTS below: the
shading modes, and for clamp.toml the clamp modes), this script
  1. writes the variant: the scene text with `key = "value"` lines inserted right after its
     `[render]` line (the scene itself must not set those keys; tests/opengl_crosscheck.rs
     builds the same text from the manifest's `render_overrides`),
  2. exports it with `refshade export` (the resolved-scene JSON of tests/bridge/README.md),
  3. draws it with render.py's Renderer (Mesa llvmpipe, the course's shaders) into
     refs/ENTRY.png (the RGBA8 framebuffer's bytes) and refs/ENTRY.ids.png (render.py's ids
     PNG: RGB = triangle index, A = object id + 1),
and writes refs/manifest.json: per entry the scene and its sha256, the overrides, the Mesa
strings, the shader files with their sha256, the settings, and the sha256 of each PNG file and
of its decoded pixels.

--check renders everything into a temporary directory and compares pixel by pixel with the
committed images; it fails (exit 1) naming every image that drifted and how many pixels did,
and also when the manifest is stale (a scene, shader or render.py changed since the refs were
made, or the list of entries changed). llvmpipe compiles its shaders for the CPU it runs on
(the manifest records which CPU made the references: tests/bridge/host_cpu.py), so:

- portable (default, any x86-64 CPU): the shaders' float32 arithmetic may round differently
  (FMA contraction, vector width, rsqrt refinement), a few ulps, which moves an 8-bit value by
  one level only where the exact value lies within that of a rounding boundary: every pixel
  whose ids agree must be within COLOUR_LEVELS_PORTABLE level. A vertex transformed a rounding
  apart can land on the other side of a pixel centre (llvmpipe rasterises the snapped window
  coordinates exactly, in fixed point): at most COVERAGE_FLIPS_ALLOWED of the pixels may have
  other ids (and then any colour).
- strict (--strict, on the kind of CPU that made the references): every pixel identical.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "bridge"))
import host_cpu  # noqa: E402
import render  # noqa: E402

SCENES = os.path.join(HERE, "scenes")
REFS = os.path.join(HERE, "refs")
MANIFEST = "manifest.json"
MODES = ("gouraud", "phong", "flat")
# Variants per scene: the render keys inserted after [render], in this order. Default: the
# three shading modes.
VARIANTS = {
    "clamp": [{"shading": "gouraud", "clamp": "lit"},
              {"shading": "gouraud", "clamp": "output"},
              {"shading": "phong"},
              {"shading": "flat"}],
}
OVERRIDABLE = ("shading", "clamp")
# Portable --check (module doc): the largest colour difference, in 8-bit levels, of a pixel
# whose ids agree: a few float32 ulps cross at most one rounding boundary of the 8-bit value.
COLOUR_LEVELS_PORTABLE = 1
# Portable --check: the fraction of pixels whose ids may differ (coverage within a rounding of
# a pixel centre); 1e-3 is 16 pixels of a 128 x 128 image. On the CPUs tried none did.
COVERAGE_FLIPS_ALLOWED = 1e-3
SHADERS = {"gouraud": ("gouraud.vert", "gouraud.frag"), "phong": ("phong.vert", "phong.frag"),
           "flat": ("flat.vert", "flat.frag")}
IDS_SHADERS = ("ids.vert", "ids.frag")


def sha256_file(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def rel(path):
    return os.path.relpath(path, ROOT).replace(os.sep, "/")


def entry_name(stem, overrides):
    return "-".join([stem] + [overrides[k] for k in OVERRIDABLE if k in overrides])


def variant_text(text, overrides, path):
    """The scene text with the override lines inserted after its `[render]` line (the rule
    tests/opengl_crosscheck.rs applies too)."""
    lines = text.split("\n")
    at = [i for i, line in enumerate(lines) if line == "[render]"]
    if len(at) != 1:
        raise SystemExit(f"make_refs: {rel(path)}: needs exactly one line `[render]` "
                         f"(found {len(at)})")
    doc = tomllib.loads(text)
    for key in OVERRIDABLE + ("layers",):
        if key in doc.get("render", {}):
            raise SystemExit(f"make_refs: {rel(path)}: must not set render.{key} "
                             f"(make_refs.py and the Rust test set it per variant)")
    for i, obj in enumerate(doc.get("objects", [])):
        if "shading" in obj:
            raise SystemExit(f"make_refs: {rel(path)}: objects[{i}] must not set shading")
        if obj.get("shape") in render.ANALYTIC_SHAPES:
            raise SystemExit(f"make_refs: {rel(path)}: objects[{i}] is an analytic "
                             f"{obj['shape']}: use meshes in OpenGL cross-check scenes")
    r = doc.get("render", {})
    if r.get("spp", 1) != 1 or r.get("sampler") != "center" or \
            r.get("background") != [0.0, 0.0, 0.0, 0.0]:
        raise SystemExit(f"make_refs: {rel(path)}: set spp = 1, sampler = \"center\" and "
                         f"background = [0.0, 0.0, 0.0, 0.0]")
    ins = [f'{k} = "{v}"' for k, v in overrides.items()]  # in the dict's (insertion) order
    return "\n".join(lines[:at[0] + 1] + ins + lines[at[0] + 1:])


def plan():
    """[(name, scene path, overrides)] for every scene and variant, sorted by name."""
    out = []
    for fn in sorted(os.listdir(SCENES)):
        if not fn.endswith(".toml"):
            continue
        stem = fn[:-5]
        for ov in VARIANTS.get(stem, [{"shading": m} for m in MODES]):
            out.append((entry_name(stem, ov), os.path.join(SCENES, fn), dict(ov)))
    return out


def refshade_binary():
    exe = os.environ.get("REFSHADE", os.path.join(ROOT, "target", "release", "refshade"))
    if not os.path.exists(exe):
        raise SystemExit(f"make_refs: {exe} not found: run `cargo build --release` "
                         f"(make_refs.sh does) or set REFSHADE")
    return exe


def render_all(outdir, entries, renderer, exe, quiet=False):
    """Render every entry into outdir; returns the manifest entries."""
    made = []
    with tempfile.TemporaryDirectory(prefix="refshade-variants-") as tmp:
        for name, scene_path, ov in entries:
            with open(scene_path) as f:
                text = f.read()
            toml_path = os.path.join(tmp, name + ".toml")
            json_path = os.path.join(tmp, name + ".json")
            with open(toml_path, "w") as f:
                f.write(variant_text(text, ov, scene_path))
            subprocess.run([exe, "export", toml_path, "-o", json_path], check=True)
            scene = render.load_scene(json_path)
            scene["source"] = rel(scene_path)
            res = renderer.render(scene, color=True, ids=True)
            meta = res["meta"]
            png, ids_png = name + ".png", name + ".ids.png"
            text_chunks = {"Software": "refshade tests/opengl/make_refs.py via render.py "
                                       "(OpenGL, Mesa llvmpipe)",
                           "GL_RENDERER": meta["GL_RENDERER"], "GL_VERSION": meta["GL_VERSION"],
                           "refshade:entry": name, "refshade:scene": rel(scene_path),
                           "refshade:overrides": json.dumps(ov)}
            render.write_png(os.path.join(outdir, png), res["rgba8"], text_chunks)
            render.write_png(os.path.join(outdir, ids_png), render.ids_to_png(res["ids"]),
                             text_chunks)
            r = scene["render"]
            shading = {o["shading"] for o in scene["objects"]}
            files = sorted({f for s in shading for f in SHADERS[s]}) + list(IDS_SHADERS)
            made.append({
                "name": name,
                "scene": rel(scene_path),
                "scene_sha256": sha256_file(scene_path),
                "mode": ov["shading"],
                # A list of [key, value] pairs: the insertion order is part of the variant text.
                "render_overrides": [[k, v] for k, v in ov.items()],
                "image": rel(os.path.join(REFS, png)),
                "image_sha256": sha256_file(os.path.join(outdir, png)),
                "image_pixels_sha256": hashlib.sha256(res["rgba8"].tobytes()).hexdigest(),
                "ids": rel(os.path.join(REFS, ids_png)),
                "ids_sha256": sha256_file(os.path.join(outdir, ids_png)),
                "ids_pixels_sha256":
                    hashlib.sha256(render.ids_to_png(res["ids"]).tobytes()).hexdigest(),
                "gl_renderer": meta["GL_RENDERER"],
                "gl_version": meta["GL_VERSION"],
                "shaders": {f: sha256_file(os.path.join(render.SHADER_DIR, f)) for f in files},
                "settings": {
                    "width": meta["width"], "height": meta["height"],
                    "projection": meta["projection"],
                    "spp": r["spp"], "sampler": r["sampler"], "clamp": r["clamp"],
                    "specular": r["specular"], "back_faces": r["back_faces"],
                    "global_ambient": r["global_ambient"], "background": r["background"],
                    "shading": sorted(shading), "lights": len(scene["lights"]),
                    "objects": len(scene["objects"]),
                    "triangles": sum(len(o["mesh"]["indices"]) for o in scene["objects"]),
                    "near": meta["near"], "far": meta["far"],
                    "depth_bits": meta["depth_bits"],
                    "depth_step_at_far": meta["depth_step_at_far"]},
                "warnings": meta["warnings"],
            })
            if not quiet:
                print(f"make_refs: {name}: {meta['width']}x{meta['height']}", file=sys.stderr)
    return made


def manifest_for(entries, gl, exe):
    version = subprocess.run([exe, "--version"], check=True, capture_output=True, text=True)
    files = sorted(os.listdir(render.SHADER_DIR))
    return {
        "format": "refshade-opengl-refs",
        "version": 1,
        "generator": "bash tests/opengl/make_refs.sh",
        "gl": gl.info,
        "refshade": version.stdout.strip(),
        "render_py_sha256": sha256_file(os.path.join(HERE, "render.py")),
        "shader_files": {f: sha256_file(os.path.join(render.SHADER_DIR, f)) for f in files},
        "cpu": host_cpu.identity(),
        "variant_rule": "the scene text with one line `key = \"value\"` per render_overrides "
                        "pair (in order) inserted right after its `[render]` line",
        "entries": entries,
    }


def read_rgba(path):
    img, _ = render.read_png(path)
    return img


def compare(a, b, ids_a, ids_b, strict):
    """(failure or None, note) of a fresh image b against the committed a (both H x W x 4
    uint8), with their ids images, under the strict or the portable rule (module doc)."""
    d = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2)
    changed = d != 0
    n = int(changed.sum())
    if n == 0:
        return None, "identical"
    ys, xs = np.nonzero(changed)
    where = (f"largest difference {int(d.max())} levels, first at pixel ({xs[0]}, {ys[0]}): "
             f"committed {a[ys[0], xs[0]].tolist()}, fresh {b[ys[0], xs[0]].tolist()}")
    if strict:
        return f"{n} of {changed.size} pixels drifted, {where}", None
    flipped = np.any(ids_a != ids_b, axis=2)
    over = (d > COLOUR_LEVELS_PORTABLE) & ~flipped
    if over.any() or flipped.sum() > COVERAGE_FLIPS_ALLOWED * flipped.size:
        return (f"{int(over.sum())} pixels with the same ids differ by more than "
                f"{COLOUR_LEVELS_PORTABLE} level and {int(flipped.sum())} pixels have other ids "
                f"(allowed: {int(COVERAGE_FLIPS_ALLOWED * flipped.size)}); {where}"), None
    return None, f"{n} pixels within {COLOUR_LEVELS_PORTABLE} level, {int(flipped.sum())} other ids"


def check(entries, renderer, exe, strict=False):
    problems, notes = [], []
    mode = "strict" if strict else "portable"
    mpath = os.path.join(REFS, MANIFEST)
    if not os.path.exists(mpath):
        print(f"make_refs --check: {rel(mpath)} is missing: run bash tests/opengl/make_refs.sh",
              file=sys.stderr)
        return 1
    with open(mpath) as f:
        old = json.load(f)
    here, maker = host_cpu.identity(), old.get("cpu", {})
    same_cpu = host_cpu.same_kind(maker, here)
    print(f"make_refs --check: references made on {host_cpu.describe(maker)}; this machine: "
          f"{host_cpu.describe(here)} ({'the same kind' if same_cpu else 'another kind'}; "
          f"{mode} comparison)", file=sys.stderr)
    if strict and not same_cpu:
        print("make_refs --check: FAIL: --strict compares pixel for pixel only on the kind of "
              "CPU that made the references; use the portable check (no --strict) or remake "
              "them here (bash tests/opengl/make_refs.sh)", file=sys.stderr)
        return 1
    old_by_name = {e["name"]: e for e in old["entries"]}
    want = [n for n, _, _ in entries]
    if sorted(old_by_name) != sorted(want):
        problems.append(f"the manifest lists {sorted(old_by_name)} but the scenes give {want}")
    if old["render_py_sha256"] != sha256_file(os.path.join(HERE, "render.py")):
        problems.append("render.py changed since the references were made (stale manifest)")
    for f, h in old["shader_files"].items():
        p = os.path.join(render.SHADER_DIR, f)
        if not os.path.exists(p) or sha256_file(p) != h:
            problems.append(f"shaders/{f} changed since the references were made (stale)")
    for k in ("GL_RENDERER", "GL_VERSION"):
        if old["gl"].get(k) != renderer.gl.info.get(k):
            notes.append(f"{k}: references made with {old['gl'].get(k)!r}, this machine has "
                         f"{renderer.gl.info.get(k)!r}")
    drifted = 0
    with tempfile.TemporaryDirectory(prefix="refshade-refs-check-") as out:
        fresh = render_all(out, entries, renderer, exe, quiet=True)
        for e in fresh:
            o = old_by_name.get(e["name"])
            if o is None:
                continue
            if o["scene_sha256"] != e["scene_sha256"]:
                problems.append(f"{e['scene']} changed since {e['name']} was made (stale)")
            if o["render_overrides"] != e["render_overrides"]:
                problems.append(f"{e['name']}: overrides {o['render_overrides']} in the manifest, "
                                f"{e['render_overrides']} now")
            images = {}
            for key in ("image", "ids"):
                committed = os.path.join(ROOT, o[key])
                if not os.path.exists(committed):
                    problems.append(f"{o[key]} is missing")
                    continue
                a = read_rgba(committed)
                if hashlib.sha256(a.tobytes()).hexdigest() != o[key + "_pixels_sha256"]:
                    problems.append(f"{o[key]}: pixels do not match the manifest's checksum")
                images[key] = (a, read_rgba(os.path.join(out, os.path.basename(o[key]))))
            if len(images) < 2:
                continue
            (a, b), (ia, ib) = images["image"], images["ids"]
            if a.shape != b.shape or ia.shape != ib.shape:
                problems.append(f"{o['image']}: size {a.shape} committed, {b.shape} fresh")
                continue
            for kind, key, pair in (("image", "image", (a, b)), ("ids image", "ids", (ia, ib))):
                if kind == "ids image" and not strict:
                    continue  # the portable rule judges the ids with the colour image
                failure, note = compare(*pair, ia, ib, strict)
                if failure:
                    drifted += 1
                    problems.append(f"{o[key]} ({kind}): {failure}")
                elif note != "identical":
                    notes.append(f"{o[key]}: {note}")
    for n in notes:
        print(f"make_refs --check: note: {n}", file=sys.stderr)
    if problems:
        for p in problems:
            print(f"make_refs --check: FAIL: {p}", file=sys.stderr)
        print(f"make_refs --check: {len(problems)} problem(s).", file=sys.stderr)
        if drifted:
            print("make_refs --check: images beyond the " + mode + " rule most likely mean that "
                  "render.py, the shaders or Mesa render these scenes differently from when the "
                  "references were made (git log -- tests/opengl; the GL notes above); if the "
                  "change is intended, regenerate with `bash tests/opengl/make_refs.sh` and "
                  "commit tests/opengl/refs/" + ("" if strict or same_cpu else
                  "; otherwise this CPU's llvmpipe code rounds differently from the references' "
                  "CPU by more than the portable rule allows"), file=sys.stderr)
        return 1
    print(f"make_refs --check: OK: {len(fresh)} images and their ids images match the "
          f"committed references ({mode} comparison)", file=sys.stderr)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="re-render into a temp dir and fail if any image differs beyond the "
                         "portable rule")
    ap.add_argument("--strict", action="store_true",
                    help="with --check: every pixel identical (on the references' kind of CPU)")
    args = ap.parse_args(argv)
    if args.strict and not args.check:
        ap.error("--strict needs --check")
    exe = refshade_binary()
    entries = plan()
    renderer = render.Renderer()
    if args.check:
        return check(entries, renderer, exe, strict=args.strict)
    os.makedirs(REFS, exist_ok=True)
    for fn in os.listdir(REFS):
        if fn.endswith(".png") or fn == MANIFEST:
            os.remove(os.path.join(REFS, fn))
    made = render_all(REFS, entries, renderer, exe)
    with open(os.path.join(REFS, MANIFEST), "w") as f:
        json.dump(manifest_for(made, renderer.gl, exe), f, indent=1)
        f.write("\n")
    print(f"make_refs: wrote {len(made)} references and {rel(os.path.join(REFS, MANIFEST))}",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
