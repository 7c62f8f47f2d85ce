#!/usr/bin/env python3
"""Where OpenGL's coverage differs from the exact pixel-centre test, and by how much.

    python3 tests/opengl/edge_distances.py      # after make_refs.sh (uses target/release/refshade)

For the flat entry of every cross-check scene (coverage does not depend on the shading mode),
compares render.py's committed ids image with a float64 ray cast through every pixel centre
(test_bridge.cast), and for each pixel where they differ prints the raster-space distance from
the pixel centre to the nearest edge of either triangle, and which triangle refshade's ray
caster hits there (`refshade render --debug-pixel`). llvmpipe snaps vertices to 1/256 pixel, so
its edges move by up to a few thousandths of a pixel; these are the pixels
tests/opengl_crosscheck.rs masks.
"""

import os
import re
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_refs  # noqa: E402
import render  # noqa: E402
import test_bridge  # noqa: E402


def gl_ids(path):
    ids, _ = render.read_png(path)
    a = ids[:, :, 3].astype(np.int64)
    tri = ids[:, :, 0].astype(np.int64) | ids[:, :, 1].astype(np.int64) << 8 \
        | ids[:, :, 2].astype(np.int64) << 16
    return np.where(a > 0, a - 1, -1), np.where(a > 0, tri, -1)


def refshade_hit(exe, toml, x, y):
    out = subprocess.run([exe, "render", toml, "--debug-pixel", f"{x},{y}", "-o", "unused.png"],
                         check=True, capture_output=True, text=True).stdout
    m = re.search(r"hit object (\d+) .*triangle (\d+)", out)
    return (int(m.group(1)), int(m.group(2))) if m else (-1, -1)


def main():
    exe = make_refs.refshade_binary()
    worst, total = 0.0, 0
    with tempfile.TemporaryDirectory(prefix="refshade-edges-") as tmp:
        for name, path, ov in make_refs.plan():
            if ov.get("shading") != "flat":
                continue
            toml, js = os.path.join(tmp, name + ".toml"), os.path.join(tmp, name + ".json")
            with open(path) as f:
                text = make_refs.variant_text(f.read(), ov, path)
            with open(toml, "w") as f:
                f.write(text)
            subprocess.run([exe, "export", toml, "-o", js], check=True)
            sc = render.load_scene(js)
            gobj, gtri = gl_ids(os.path.join(make_refs.REFS, name + ".ids.png"))
            c = test_bridge.cast(sc)
            bad = (gobj != c["obj"]) | (gtri != c["tri"])
            cam = render.camera_setup(sc)
            W, H, M = cam["W"], cam["H"], cam["proj"] @ cam["view"]

            def raster(P):
                q = np.c_[P, np.ones(len(P))] @ M.T
                q = q[:, :3] / q[:, 3:4]
                return np.c_[(q[:, 0] + 1) * W / 2, (1 - q[:, 1]) * H / 2]

            R = [raster(np.asarray(o["mesh"]["positions"], float)) for o in sc["objects"]]
            rows = []
            for y, x in zip(*np.nonzero(bad)):
                pc, best = np.array([x + 0.5, y + 0.5]), np.inf
                for ob, tr in ((gobj[y, x], gtri[y, x]), (c["obj"][y, x], c["tri"][y, x])):
                    if ob < 0:
                        continue
                    V = R[ob][sc["objects"][ob]["mesh"]["indices"][tr]]
                    for i in range(3):
                        a, e = V[i], V[(i + 1) % 3] - V[i]
                        t = np.clip((pc - a) @ e / (e @ e), 0, 1)
                        best = min(best, float(np.linalg.norm(a + t * e - pc)))
                rs = refshade_hit(exe, toml, x, y)
                exact = (int(c["obj"][y, x]), int(c["tri"][y, x]))
                rows.append((x, y, (int(gobj[y, x]), int(gtri[y, x])), exact, rs, best))
                worst = max(worst, best)
            total += len(rows)
            agree = sum(r[3] == r[4] for r in rows)
            print(f"{name}: {len(rows)} pixels where OpenGL's ids differ from the float64 cast; "
                  f"refshade equals the float64 cast on {agree} of them")
            for x, y, g, e, rs, d in rows:
                print(f"  ({x}, {y}): OpenGL {g}, float64 {e}, refshade {rs}, "
                      f"{d:.5f} px from an edge")
    print(f"total {total}; largest distance from an edge {worst:.5f} px")


if __name__ == "__main__":
    main()
