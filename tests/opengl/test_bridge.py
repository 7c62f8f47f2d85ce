#!/usr/bin/env python3
"""Tests of the OpenGL cross-check (render.py) against the lighting model evaluated in numpy.

    bash tests/opengl/setup.sh && python3 -m pytest -q -p no:cacheprovider tests/opengl/test_bridge.py
    python3 tests/opengl/test_bridge.py          # the same without pytest

The scenes are written here, in the resolved-scene format of tests/bridge/README.md. The numpy
side casts one ray through each pixel centre (pixel (i, j) covers [i, i+1) x [j, j+1), row 0 at
the top, camera +x to the right, +y up) and evaluates the README's equation in float64.
"""

import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import render  # noqa: E402

_RENDERER = None


def renderer():
    global _RENDERER
    if _RENDERER is None:
        _RENDERER = render.Renderer()
    return _RENDERER


def gl_render(scene, **kw):
    return renderer().render(scene, **kw)


def gl_context():
    return renderer().gl.ctx


# --------------------------------------------------------------------------------------------
# Scene building


def normalize(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def flat16(m):
    return [float(x) for x in np.asarray(m, dtype=np.float64).reshape(16)]


def camera(projection="perspective", eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0),
           fov_y_deg=40.0, view_height=2.0, width=64, height=48):
    view = render.look_at(eye, target, up)
    return {"projection": projection, "eye": list(map(float, eye)),
            "target": list(map(float, target)), "up": list(map(float, up)),
            "fov_y_deg": fov_y_deg, "view_height": view_height, "width": width, "height": height,
            "world_from_camera": flat16(np.linalg.inv(view))}


def material(ka=(0, 0, 0, 1), kd=(0, 0, 0, 1), ks=(0, 0, 0, 1), ke=(0, 0, 0, 1), shininess=1.0):
    return {"ambient": list(ka), "diffuse": list(kd), "specular": list(ks),
            "emission": list(ke), "shininess": float(shininess)}


def light(position, Ia=(0, 0, 0, 1), Id=(1, 1, 1, 1), Is=(0, 0, 0, 1), attenuation=(1, 0, 0),
          spot_direction=(0, 0, -1), spot_cutoff_deg=180.0, spot_exponent=0.0):
    kind = "directional" if position[3] == 0 else ("point" if spot_cutoff_deg == 180 else "spot")
    return {"kind": kind, "position": list(map(float, position)), "ambient": list(Ia),
            "diffuse": list(Id), "specular": list(Is), "attenuation": list(attenuation),
            "spot_direction": list(map(float, normalize(spot_direction))),
            "spot_cutoff_deg": float(spot_cutoff_deg), "spot_exponent": float(spot_exponent)}


def mesh(name, oid, positions, indices, mat, shading="phong", normals=None, back_material=None):
    """normals: None (each face's own normal, computed from the winding), or one per position."""
    P = np.asarray(positions, dtype=np.float32)   # what the JSON holds: f32 data, exactly
    F = np.asarray(indices, dtype=np.int64)
    if normals is None:
        p = P.astype(np.float64)
        fn = normalize(np.cross(p[F[:, 1]] - p[F[:, 0]], p[F[:, 2]] - p[F[:, 0]]))
        N, NI = fn, np.repeat(np.arange(len(F))[:, None], 3, axis=1)
    else:
        N, NI = normalize(normals), F
    return {"name": name, "id": oid, "shape": "mesh", "shading": shading, "material": mat,
            "back_material": back_material, "world_from_object": flat16(np.eye(4)),
            "mesh": {"positions": P.astype(np.float64).tolist(), "indices": F.tolist(),
                     "normals": np.asarray(N, np.float32).astype(np.float64).tolist(),
                     "normal_indices": NI.tolist(), "uvs": [], "uv_indices": []}}


def quad(name, oid, center, u, v, mat, shading="phong", normals=None, **kw):
    """Parallelogram center +- u +- v as two triangles (0, 1, 2), (0, 2, 3), CCW seen from
    the side u x v points to."""
    c, u, v = (np.asarray(a, dtype=np.float64) for a in (center, u, v))
    pos = [c - u - v, c + u - v, c + u + v, c - u + v]
    return mesh(name, oid, pos, [[0, 1, 2], [0, 2, 3]], mat, shading, normals, **kw)


def scene(objects, lights, cam, **render_opts):
    r = {"spp": 1, "sampler": "center", "specular": "blinn", "shadows": False,
         "clamp": "output", "back_faces": "one_sided", "global_ambient": [0, 0, 0, 1],
         "background": [0, 0, 0, 0], "seed": 0}
    r.update(render_opts)
    return {"format": "refshade-resolved-scene", "version": 1, "source": "test_bridge.py",
            "camera": cam, "render": r, "lights": lights, "objects": objects}


# --------------------------------------------------------------------------------------------
# The numpy side: rays through pixel centres, the README's lighting equation in float64


def pixel_rays(cam):
    W, H = cam["width"], cam["height"]
    i, j = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)   # [row j, column i]
    x_ndc = 2.0 * i / W - 1.0
    y_ndc = 1.0 - 2.0 * j / H            # row 0 at the top
    wfc = render.mat4(cam["world_from_camera"])
    if cam["projection"] == "perspective":
        t = math.tan(math.radians(cam["fov_y_deg"]) / 2)
        d = np.stack([x_ndc * t * W / H, y_ndc * t, -np.ones_like(x_ndc)], -1)
        o = np.zeros_like(d)
    else:
        h = cam["view_height"]
        w = h * W / H
        o = np.stack([x_ndc * w / 2, y_ndc * h / 2, np.zeros_like(x_ndc)], -1)
        d = np.broadcast_to([0.0, 0.0, -1.0], o.shape)
    return o @ wfc[:3, :3].T + wfc[:3, 3], d @ wfc[:3, :3].T


def cast(sc):
    """Nearest hit per pixel centre: dict of obj, tri (-1 = none), t, bary (H, W, 3), p,
    margin (smallest barycentric of the hit: how far the centre is from an edge), back."""
    cam = sc["camera"]
    o, d = pixel_rays(cam)
    H, W = o.shape[:2]
    best_t = np.full((H, W), np.inf)
    hit_obj = np.full((H, W), -1)
    hit_tri = np.full((H, W), -1)
    bary = np.zeros((H, W, 3))
    back = np.zeros((H, W), bool)
    cull = sc["render"]["back_faces"] == "cull"
    for k, obj in enumerate(sc["objects"]):
        P = np.asarray(obj["mesh"]["positions"], dtype=np.float64)
        for f, (a, b, c) in enumerate(obj["mesh"]["indices"]):
            p0, p1, p2 = P[a], P[b], P[c]
            e1, e2 = p1 - p0, p2 - p0
            pv = np.cross(d, e2)
            det = pv @ e1
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                s = o - p0
                u = np.sum(s * pv, -1) * inv
                q = np.cross(s, e1)
                v = np.sum(d * q, -1) * inv
                t = (q @ e2) * inv
            n = np.cross(e1, e2)
            is_back = (d @ n) > 0
            ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < best_t)
            if cull:
                ok &= ~is_back
            best_t = np.where(ok, t, best_t)
            hit_obj = np.where(ok, k, hit_obj)
            hit_tri = np.where(ok, f, hit_tri)
            bary = np.where(ok[..., None], np.stack([1 - u - v, u, v], -1), bary)
            back = np.where(ok, is_back, back)
    p = o + np.where(np.isfinite(best_t), best_t, 0)[..., None] * d
    return {"obj": hit_obj, "tri": hit_tri, "t": best_t, "bary": bary, "p": p,
            "margin": np.where(hit_tri >= 0, bary.min(-1), 0.0), "back": back}


def shade_np(sc, mat, p, n):
    """The README's equation at points p with unit normals n (float64); returns RGBA."""
    r = sc["render"]
    eye = np.asarray(sc["camera"]["eye"], dtype=np.float64)
    ka, kd, ks, ke = (np.asarray(mat[k], dtype=np.float64)[:3]
                      for k in ("ambient", "diffuse", "specular", "emission"))
    shin = mat["shininess"]
    p = np.asarray(p, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    v = normalize(eye - p)
    col = np.broadcast_to(ke + np.asarray(r["global_ambient"][:3]) * ka, p.shape).copy()
    for L in sc["lights"]:
        pos = np.asarray(L["position"], dtype=np.float64)
        if pos[3] == 0:
            lvec = np.broadcast_to(normalize(pos[:3]), p.shape)
            att = np.ones(p.shape[:-1])
        else:
            lv = pos[:3] - p
            dist = np.linalg.norm(lv, axis=-1)
            lvec = lv / dist[..., None]
            a, b, c = L["attenuation"]
            att = 1.0 / (a + b * dist + c * dist * dist)
        if L["spot_cutoff_deg"] == 180:
            spot = np.ones(p.shape[:-1])
        else:
            cphi = np.sum(-lvec * np.asarray(L["spot_direction"]), -1)
            e = L["spot_exponent"]
            spot = np.where(cphi >= math.cos(math.radians(L["spot_cutoff_deg"])),
                            1.0 if e == 0 else np.maximum(cphi, 0) ** e, 0.0)
        ndl = np.sum(n * lvec, -1)
        if r["specular"] == "blinn":
            base = np.maximum(np.sum(n * normalize(lvec + v), -1), 0)
        else:
            rv = 2 * ndl[..., None] * n - lvec
            base = np.maximum(np.sum(rv * v, -1), 0)
        S = np.ones_like(base) if shin == 0 else base ** shin
        f = (ndl > 0).astype(np.float64)
        term = (ka * np.asarray(L["ambient"][:3]) + kd * np.asarray(L["diffuse"][:3])
                * np.maximum(ndl, 0)[..., None]
                + (f * S)[..., None] * ks * np.asarray(L["specular"][:3]))
        col += (att * spot)[..., None] * term
    alpha = np.full(p.shape[:-1] + (1,), float(mat["diffuse"][3]))
    return np.concatenate([col, alpha], -1)


def reference(sc, hits=None):
    """Float RGBA per pixel as the README defines it, with render.clamp applied, plus the hits."""
    hits = hits or cast(sc)
    H, W = hits["tri"].shape
    out = np.broadcast_to(np.asarray(sc["render"]["background"], dtype=np.float64),
                          (H, W, 4)).copy()
    clamp = sc["render"]["clamp"]
    two = sc["render"]["back_faces"] == "two_sided"
    for k, obj in enumerate(sc["objects"]):
        m = obj["mesh"]
        P = np.asarray(m["positions"], dtype=np.float64)
        N = np.asarray(m["normals"], dtype=np.float64)
        F = np.asarray(m["indices"])
        NI = np.asarray(m["normal_indices"])
        for f in range(len(F)):
            sel = (hits["obj"] == k) & (hits["tri"] == f)
            if not sel.any():
                continue
            for side in (False, True):
                s2 = sel & (hits["back"] == side)
                if not s2.any():
                    continue
                flip = -1.0 if (two and side) else 1.0
                mat = (obj["back_material"] or obj["material"]) if (two and side) else obj["material"]
                pc = P[F[f]]
                fn = normalize(np.cross(pc[1] - pc[0], pc[2] - pc[0])) * flip
                b = hits["bary"][s2]
                p = hits["p"][s2]
                sh = obj["shading"]
                if sh == "flat":
                    c = shade_np(sc, mat, pc.mean(0), fn)[None].repeat(len(p), 0)
                    if clamp == "lit":
                        c = np.clip(c, 0, 1)
                elif sh == "faceted":
                    c = shade_np(sc, mat, p, np.broadcast_to(fn, p.shape))
                elif sh == "phong":
                    n = normalize(b @ N[NI[f]]) * flip
                    c = shade_np(sc, mat, p, n)
                else:  # gouraud: the three corner colours, interpolated
                    cc = shade_np(sc, mat, pc, N[NI[f]] * flip)
                    if clamp == "lit":
                        cc = np.clip(cc, 0, 1)
                    c = b @ cc
                if clamp != "none":
                    c = np.clip(c, 0, 1)
                out[s2] = c
    return out, hits


def unorm8(x):
    """llvmpipe's float -> 8-bit UNORM rule, as measured by test_unorm_conversion_rule:
    round to nearest (ties to even) of the float32 product clamp(x, 0, 1) * 255."""
    x32 = np.clip(np.asarray(x, dtype=np.float32), np.float32(0), np.float32(1))
    return np.rint((x32 * np.float32(255)).astype(np.float64)).astype(np.int64)


# --------------------------------------------------------------------------------------------
# Tests


def test_unorm_conversion_rule():
    """Mesa llvmpipe stores rint(float32(x * 255)) in an RGBA8 target: round to nearest."""
    ctx = gl_context()
    k = np.arange(255)
    mid = ((k + 0.5) / 255).astype(np.float32).view(np.int32)
    near_half = (mid[:, None] + np.arange(-40, 41)[None]).astype(np.int32).view(np.float32)
    rng = np.random.default_rng(5)
    vals = np.concatenate([near_half.ravel(), rng.random(60000).astype(np.float32),
                           (k / 255).astype(np.float32),
                           np.array([-1, -0.0, 0, 1, 1.5, 1e-30, 1 - 2 ** -24, 7], np.float32)])
    W = 256
    H = -(-len(vals) // W)
    data = np.zeros(W * H, np.float32)
    data[:len(vals)] = vals
    src = ctx.texture((W, H), 1, data.tobytes(), dtype="f4")
    dst = ctx.texture((W, H), 4, dtype="f1")
    fbo = ctx.framebuffer([dst])
    fbo.use()
    ctx.viewport = (0, 0, W, H)
    ctx.disable(render_moderngl().DEPTH_TEST | render_moderngl().CULL_FACE)
    prog = ctx.program(vertex_shader="#version 330\nin vec2 p;\n"
                       "void main() { gl_Position = vec4(p, 0.0, 1.0); }",
                       fragment_shader="#version 330\nuniform sampler2D t;\nout vec4 c;\n"
                       "void main() { c = vec4(texelFetch(t, ivec2(gl_FragCoord.xy), 0).r); }")
    vbo = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], np.float32).tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "2f", "p")])
    src.use(0)
    prog["t"] = 0
    vao.render()
    got = np.frombuffer(fbo.read(components=4, dtype="f1", alignment=1), np.uint8)
    got = got.reshape(-1, 4)[:len(vals)].astype(np.int64)
    for ch in range(4):
        assert np.array_equal(got[:, ch], unorm8(vals)), "UNORM rule changed"
    # And it is round-to-nearest: within 3e-5 of a level of the exact half-way points.
    x = np.clip(vals.astype(np.float64), 0, 1) * 255
    wrong = np.abs(x - np.floor(x + 0.5)) < 0.5 - 3e-5
    assert np.array_equal(got[wrong, 0], np.floor(x[wrong] + 0.5).astype(np.int64))
    for o in (vao, vbo, prog, fbo, dst, src):
        o.release()


def render_moderngl():
    import moderngl
    return moderngl


def head_on_quad_scene(shading, projection):
    kd = (0.6, 0.5, 0.3, 0.8)
    Id = (0.9, 0.7, 0.5, 1.0)
    cam = camera(projection, eye=(0, 0, 5), width=40, height=30, view_height=2.0)
    q = quad("q", 0, (0, 0, 0), (3, 0, 0), (0, 3, 0), material(kd=kd), shading)
    return scene([q], [light((0, 0, 1, 0), Id=Id)], cam), kd, Id


def test_diffuse_head_on_exact():
    """Directional light along the normal, diffuse only: every pixel = round(255 kd Id)."""
    for projection in ("perspective", "orthographic"):
        for shading in ("flat", "faceted", "gouraud", "phong"):
            sc, kd, Id = head_on_quad_scene(shading, projection)
            img = gl_render(sc)["rgba8"].astype(np.int64)
            want = [round(255 * kd[c] * Id[c]) for c in range(3)] + [round(255 * kd[3])]
            assert want == [138, 89, 38, 204]
            assert np.all(img == np.array(want)), (projection, shading, np.unique(
                img.reshape(-1, 4), axis=0))


def test_point_light_inverse_square():
    """Point light at distance 2 above the quad centre, attenuation (0, 0, 1)."""
    d = 2.0
    kd, Id = (0.8, 0.6, 0.4, 1.0), (3.0, 3.0, 3.0, 1.0)
    cam = camera(eye=(0, 0, 6), width=64, height=64, fov_y_deg=30)
    for shading in ("phong", "gouraud"):
        q = quad("q", 0, (0, 0, 0), (2, 0, 0), (0, 2, 0), material(kd=kd), shading)
        sc = scene([q], [light((0, 0, d, 1), Id=Id, attenuation=(0, 0, 1))], cam)
        img = gl_render(sc)["rgba8"].astype(np.int64)
        ref, hits = reference(sc)
        covered = hits["tri"] >= 0
        diff = np.abs(img[..., :3] - unorm8(ref[..., :3]))[covered]
        assert diff.max() <= 1, (shading, diff.max())
        if shading == "phong":
            # the four pixels around the foot of the light: n.l ~ 1, distance ~ d
            foot = img[31:33, 31:33, :3]
            want = np.array([kd[c] * Id[c] / d ** 2 for c in range(3)]) * 255
            assert np.all(np.abs(foot - want) <= 1.0), (foot, want)


def specular_scene(spec_model="blinn", shading="phong", width=64, height=48):
    cam = camera(eye=(0.3, 0.5, 4), target=(0, 0, 0), width=width, height=height)
    q = quad("q", 0, (0, 0, 0), (1.6, 0, 0), (0, 1.4, -0.3),
             material(ks=(1.0, 0.9, 0.8, 1), kd=(0.1, 0.1, 0.1, 1), shininess=37.0), shading)
    lt = light((0.7, 0.6, 2.2, 1), Id=(1, 1, 1, 1), Is=(1, 1, 1, 1))
    return scene([q], [lt], cam, specular=spec_model)


def unproject(sc, i, j):
    """World point where pixel (i, j)'s centre ray meets the scene (numpy ray cast)."""
    hits = cast(sc)
    return hits["p"][j, i], hits


def test_blinn_specular_at_pixel():
    """Blinn specular at the brightest pixel (and all others) = the formula at its centre."""
    sc = specular_scene("blinn")
    img = gl_render(sc)["rgba8"].astype(np.int64)
    j, i = np.unravel_index(np.argmax(img[..., 1]), img.shape[:2])
    p, hits = unproject(sc, i, j)
    n = normalize(np.cross(np.array([1.6, 0, 0]), np.array([0, 1.4, -0.3])))
    eye = np.array(sc["camera"]["eye"])
    lpos = np.array(sc["lights"][0]["position"][:3])
    l, v = normalize(lpos - p), normalize(eye - p)
    h = normalize(l + v)
    spec = max(n @ h, 0) ** 37.0
    want = np.clip(np.array([1.0, 0.9, 0.8]) * spec + 0.1 * max(n @ l, 0), 0, 1) * 255
    assert np.all(np.abs(img[j, i, :3] - want) <= 1), (i, j, img[j, i], want)
    assert spec > 0.5   # the pixel is in the highlight
    ref, _ = reference(sc, hits)
    covered = hits["tri"] >= 0
    assert np.abs(img[..., :3] - unorm8(ref[..., :3]))[covered].max() <= 1


def test_phong_specular_model_and_gouraud_specular():
    for model, shading in (("phong", "phong"), ("blinn", "gouraud"), ("phong", "gouraud"),
                           ("blinn", "faceted")):
        sc = specular_scene(model, shading)
        img = gl_render(sc)["rgba8"].astype(np.int64)
        ref, hits = reference(sc)
        covered = hits["tri"] >= 0
        diff = np.abs(img[..., :3] - unorm8(ref[..., :3]))[covered]
        assert diff.max() <= 1, (model, shading, diff.max())


def pyramid_scene(shading="flat", clamp="output", **kw):
    """Four triangles of a low pyramid, a near point light with specular: each face differs."""
    apex = (0.1, 0.05, 0.6)
    corners = [(-1.2, -1.0, 0), (1.1, -1.1, 0), (1.0, 1.05, 0), (-1.1, 1.0, 0)]
    pos = corners + [apex]
    idx = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
    mat = material(ka=(0.2, 0.2, 0.2, 1), kd=(0.7, 0.5, 0.3, 1), ks=(0.6, 0.6, 0.6, 1),
                   ke=(0.02, 0.01, 0, 1), shininess=12.0)
    obj = mesh("pyr", 3, pos, idx, mat, shading)
    lt = light((1.5, 1.0, 2.0, 1), Ia=(0.3, 0.3, 0.3, 1), Id=(1, 1, 1, 1), Is=(1, 1, 1, 1),
               attenuation=(0.5, 0.1, 0.05))
    cam = camera(eye=(0.4, -2.5, 3.5), target=(0, 0, 0.2), up=(0, 0, 1), width=80, height=60)
    return scene([obj], [lt], cam, clamp=clamp, global_ambient=[0.1, 0.1, 0.1, 1], **kw)


def test_flat_one_value_per_triangle():
    sc = pyramid_scene("flat")
    res = gl_render(sc, ids=True)
    img, ids = res["rgba8"].astype(np.int64), res["ids"]
    obj = sc["objects"][0]
    P = np.asarray(obj["mesh"]["positions"], dtype=np.float64)
    seen = 0
    for f, tri in enumerate(obj["mesh"]["indices"]):
        sel = (ids[..., 0] == 3) & (ids[..., 1] == f)
        if sel.sum() < 20:
            continue
        seen += 1
        vals = np.unique(img[sel], axis=0)
        assert len(vals) == 1, (f, vals)          # one colour per triangle
        pc = P[tri]
        n = normalize(np.cross(pc[1] - pc[0], pc[2] - pc[0]))
        want = unorm8(np.clip(shade_np(sc, obj["material"], pc.mean(0), n), 0, 1))
        assert np.all(np.abs(vals[0] - want) <= 1), (f, vals[0], want)
    assert seen == 4
    # and the four faces really differ
    assert len(np.unique(img[ids[..., 0] == 3], axis=0)) == 4


def test_pyramid_all_modes_and_multi_light():
    """Every shading mode against the numpy reference, with two lights (one a spot), ambient,
    emission and attenuation: all pixels within 1 level."""
    for shading in ("flat", "faceted", "gouraud", "phong"):
        sc = pyramid_scene(shading)
        sc["lights"].append(light((0.0, 0.2, 3.0, 1), Id=(0.5, 0.8, 0.4, 1), Is=(0.4, 0.4, 0.4, 1),
                                  spot_direction=(0.1, 0, -1), spot_cutoff_deg=25.0,
                                  spot_exponent=4.0))
        # smooth vertex normals for gouraud/phong: the normalised sum of the face normals
        obj = sc["objects"][0]
        P = np.asarray(obj["mesh"]["positions"])
        F = np.asarray(obj["mesh"]["indices"])
        fn = normalize(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]))
        vn = np.zeros_like(P)
        for f, t in enumerate(F):
            vn[t] += fn[f]
        obj["mesh"]["normals"] = np.asarray(normalize(vn), np.float32).astype(float).tolist()
        obj["mesh"]["normal_indices"] = F.tolist()
        img = gl_render(sc)["rgba8"].astype(np.int64)
        ref, hits = reference(sc)
        # the spot's cone edge: leave out centres whose cos(phi) is within 1e-5 of the cutoff
        lp = np.array(sc["lights"][1]["position"][:3])
        cphi = np.sum(normalize(hits["p"] - lp) * np.array(sc["lights"][1]["spot_direction"]), -1)
        edge = np.abs(cphi - math.cos(math.radians(25.0))) < 1e-5
        covered = (hits["tri"] >= 0) & ~edge & (hits["margin"] > 1e-5)
        diff = np.abs(img - unorm8(ref))[covered]
        assert diff.max() <= 1, (shading, diff.max())
        assert covered.sum() > 1000


def clamp_scene(clamp):
    """One large triangle, Gouraud. Vertex A's normal points at the light and gets a colour far
    above 1; B and C are tilted away and get little."""
    A, B, C = (-1.5, -1.2, 0.0), (1.6, -1.0, 0.0), (-0.2, 1.5, 0.0)
    nA, nB, nC = (0, 0, 1), (0.9, 0.1, 0.3), (0.2, 0.95, 0.25)
    mat = material(ka=(0.5, 0.5, 0.5, 1), kd=(0.9, 0.6, 0.3, 1), ks=(1, 1, 1, 1), shininess=8.0)
    obj = mesh("tri", 0, [A, B, C], [[0, 1, 2]], mat, "gouraud", normals=[nA, nB, nC])
    lt = light((-1.5, -1.2, 2.0, 1), Id=(2.5, 2.5, 2.5, 1), Is=(1.5, 1.5, 1.5, 1))
    # off-axis, so that perspective-correct and screen-space interpolation differ
    cam = camera(eye=(0.6, -2.0, 4.0), target=(0, 0, 0), width=64, height=64, fov_y_deg=50)
    return scene([obj], [lt], cam, clamp=clamp, global_ambient=[0.2, 0.2, 0.2, 1])


def test_clamping_lit_vs_output():
    sc_lit, sc_out, sc_none = clamp_scene("lit"), clamp_scene("output"), clamp_scene("none")
    obj = sc_lit["objects"][0]
    P = np.asarray(obj["mesh"]["positions"])
    N = np.asarray(obj["mesh"]["normals"])
    corner = shade_np(sc_lit, obj["material"], P, N)
    assert corner[0, :3].min() > 1.5 and corner[1:, :3].max() < 1.0   # the set-up
    img_lit = gl_render(sc_lit)["rgba8"].astype(np.int64)
    r_out = gl_render(sc_out, float_color=True)
    img_out = r_out["rgba8"].astype(np.int64)
    f_none = gl_render(sc_none, float_color=True)["rgba32f"]
    hits = cast(sc_lit)
    inside = (hits["tri"] == 0) & (hits["margin"] > 1e-4)
    b = hits["bary"]
    want_lit = np.clip(b @ np.clip(corner, 0, 1), 0, 1)   # clamp at the vertices, then blend
    want_none = b @ corner                               # blend the unclamped colours
    want_out = np.clip(want_none, 0, 1)                  # clamp only on output
    # a few pixel centres spelled out (the brightest, two on the red channel's clamping
    # frontier, the dimmest), then all of them
    r = np.where(inside, want_none[..., 0], np.nan)
    picks = [np.nanargmax(r), np.nanargmin(np.abs(r - 1.2)), np.nanargmin(np.abs(r - 0.9)),
             np.nanargmin(r)]
    for (j, i) in (np.unravel_index(k, r.shape) for k in picks):
        assert inside[j, i]
        assert np.all(np.abs(img_lit[j, i] - unorm8(want_lit[j, i])) <= 1), (i, j)
        assert np.all(np.abs(img_out[j, i] - unorm8(want_out[j, i])) <= 1), (i, j)
    assert np.abs(img_lit - unorm8(want_lit))[inside].max() <= 1
    assert np.abs(img_out - unorm8(want_out))[inside].max() <= 1
    # they differ as predicted: where the unclamped blend is above 1, "output" saturates
    # while "lit" stays below
    sat = inside & (want_none[..., 0] > 1.05)
    assert sat.sum() > 50
    assert np.all(img_out[sat, 0] == 255) and np.all(img_lit[sat, 0] < 255)
    assert np.all(img_out[inside, :3] >= img_lit[inside, :3] - 1)
    # float targets: "none" keeps the HDR values, "output" holds the clamped ones
    rel = np.abs(f_none - want_none) / np.maximum(1, np.abs(want_none))
    assert rel[inside].max() < 1e-4, rel[inside].max()
    assert f_none[inside, 0].max() > 1.5
    assert np.abs(r_out["rgba32f"] - want_out)[inside].max() < 1e-4


def test_orientation_orthographic():
    """view_height = H world units: one pixel per unit. A square at camera x in [5.25, 9.75],
    y in [3.25, 6.75] covers the pixels whose centres lie inside: columns 25..29 of 40 (right of
    centre) and rows 8..11 of 30 (above centre: row 0 is the top)."""
    W, H = 40, 30
    cam = camera("orthographic", eye=(0, 0, 10), width=W, height=H, view_height=float(H))
    q = quad("q", 7, (7.5, 5.0, 0), (2.25, 0, 0), (0, 1.75, 0), material(kd=(1, 1, 1, 1)))
    sc = scene([q], [light((0, 0, 1, 0))], cam)
    res = gl_render(sc, ids=True)
    cover = res["ids"][..., 0] == 7
    want = np.zeros((H, W), bool)
    want[8:12, 25:30] = True
    assert np.array_equal(cover, want), np.argwhere(cover)
    assert np.array_equal(res["rgba8"][..., 3] > 0, want)
    assert np.array_equal(cast(sc)["tri"] >= 0, want)


def test_orientation_perspective_and_general_camera():
    """Off-centre triangles under a rolled, off-axis perspective camera and a non-square image:
    OpenGL's coverage equals the numpy pixel-centre ray cast exactly (triangle ids included)."""
    for projection in ("perspective", "orthographic"):
        cam = camera(projection, eye=(3.0, 2.0, 5.0), target=(0.2, -0.1, 0.0),
                     up=(0.3, 1.0, 0.1), fov_y_deg=35.0, view_height=3.1, width=72, height=40)
        rng = np.random.default_rng(11)
        objs = []
        for k in range(6):
            c = rng.uniform(-0.8, 0.8, 3)
            pts = c + rng.uniform(-1.6, 1.6, (3, 3))
            objs.append(mesh(f"t{k}", 10 + k, pts, [[0, 1, 2]], material(kd=(1, 1, 1, 1)), "flat"))
        objs.append(quad("q", 20, (0.5, 0.8, -0.5), (0.7, 0.1, 0.2), (-0.1, 0.5, 0.3),
                         material(kd=(1, 1, 1, 1)), "phong"))
        sc = scene(objs, [light((0, 0, 1, 0))], cam, back_faces="one_sided")
        res = gl_render(sc, ids=True)
        ids = res["ids"]
        hits = cast(sc)
        want_obj = np.where(hits["obj"] >= 0,
                            np.array([o["id"] for o in objs] + [0])[hits["obj"]], -1)
        got_obj = ids[..., 0].astype(np.int64)
        got_obj[ids[..., 0] == 0xFFFFFFFF] = -1
        got_tri = ids[..., 1].astype(np.int64)
        got_tri[ids[..., 1] == 0xFFFFFFFF] = -1
        sure = (hits["tri"] < 0) | (hits["margin"] > 1e-6)
        assert (hits["tri"] >= 0).sum() > 300 and len(np.unique(hits["obj"])) == 8  # 7 + none
        assert np.array_equal(got_obj[sure], want_obj[sure]), projection
        assert np.array_equal(got_tri[sure], hits["tri"][sure]), projection
        # the colour pass covers the same pixels as the id pass
        assert np.array_equal(res["rgba8"][..., 3] > 0, got_obj >= 0)


def test_image_row_zero_is_top_and_x_right():
    """A red quad top-left and a green one bottom-right in camera space, perspective."""
    cam = camera(eye=(0, 0, 4), width=32, height=24)
    red = quad("r", 0, (-0.6, 0.4, 0), (0.25, 0, 0), (0, 0.2, 0), material(ke=(1, 0, 0, 1)))
    green = quad("g", 1, (0.6, -0.4, 0), (0.25, 0, 0), (0, 0.2, 0), material(ke=(0, 1, 0, 1)))
    img = gl_render(scene([red, green], [], cam))["rgba8"]
    ys, xs = np.nonzero(img[..., 0] == 255)
    assert ys.max() < 12 and xs.max() < 16      # top-left quadrant
    ys, xs = np.nonzero(img[..., 1] == 255)
    assert ys.min() >= 12 and xs.min() >= 16    # bottom-right quadrant


def test_back_faces():
    """A triangle seen from behind: one_sided lights it with the front normal and material,
    two_sided with the back material and the negated normal, cull drops it."""
    front = material(ka=(0.3, 0.0, 0.0, 1), kd=(0.8, 0.1, 0.1, 1))
    backm = material(ka=(0.0, 0.3, 0.0, 1), kd=(0.1, 0.7, 0.2, 1))
    # normal +z (CCW seen from +z); the camera is at -z, the light on the camera's side
    q = quad("q", 0, (0, 0, 0), (1, 0, 0), (0, 1, 0), front, "phong", back_material=backm)
    cam = camera(eye=(0.2, 0.1, -4), width=48, height=48)
    lt = light((0.5, 0.5, -3, 1), Ia=(0.5, 0.5, 0.5, 1))
    for mode in ("one_sided", "two_sided", "cull"):
        for shading in ("phong", "gouraud", "flat"):
            q["shading"] = shading
            sc = scene([q], [lt], cam, back_faces=mode, global_ambient=[0.2, 0.2, 0.2, 1])
            img = gl_render(sc)["rgba8"].astype(np.int64)
            ref, hits = reference(sc)
            if mode == "cull":
                assert np.all(img == 0) and np.all(hits["tri"] < 0)
                continue
            assert hits["back"][hits["tri"] >= 0].all()
            ok = (hits["tri"] >= 0) & (hits["margin"] > 1e-5)
            assert np.abs(img - unorm8(ref))[ok].max() <= 1, (mode, shading)
            g = img[24, 24]
            if mode == "one_sided":
                assert g[1] == 0 and g[0] > 0   # front material, unlit by the light behind it
            else:
                assert g[1] > g[0]              # back material, lit


def test_no_z_fighting_near_coplanar():
    """Two parallel quads 1e-3 apart at distance 10: the nearer one wins at every pixel."""
    cam = camera(eye=(0, 0, 10), width=64, height=64, fov_y_deg=20)
    far_q = quad("far", 0, (0, 0, 0), (3, 0, 0), (0, 3, 0), material(ke=(1, 0, 0, 1)))
    near_q = quad("near", 1, (0, 0, 1e-3), (3, 0, 0), (0, 3, 0), material(ke=(0, 1, 0, 1)))
    res = gl_render(scene([far_q, near_q], [], cam), ids=True)
    assert np.all(res["ids"][..., 0] == 1)
    assert np.all(res["rgba8"][..., 1] == 255)
    m = res["meta"]
    assert 9.8 < m["near"] < 10 - 1e-3 and 10 < m["far"] < 10.2   # 0.99 / 1.01 x the depths
    assert m["depth_step_at_far"] < 1e-5


def test_near_far_planes():
    """near / far from the eye-space depths of the vertices (render.near_far's docstring)."""
    m = material(kd=(1, 1, 1, 1))
    objs = [quad("a", 0, (0, 0, 0), (1, 0, 0), (0, 1, 0), m),
            quad("b", 1, (0, 0, -4), (1, 0, 0), (0, 1, 0), m)]
    for proj in ("perspective", "orthographic"):
        sc = scene(objs, [], camera(proj, eye=(0, 0, 5)))
        cs = render.camera_setup(sc)
        assert math.isclose(cs["near"], 0.99 * 5) and math.isclose(cs["far"], 1.01 * 9)
        assert not cs["warnings"]
    # geometry reaching behind the eye: perspective falls back to far / 4096 and warns,
    # orthographic clips at the plane of the eye (near = 0)
    objs.append(quad("c", 2, (0, -1, 5), (1, 0, 0), (0, 0, 2), m))
    cs = render.camera_setup(scene(objs, [], camera("perspective", eye=(0, 0, 5))))
    assert math.isclose(cs["near"], cs["far"] / 4096) and cs["warnings"]
    cs = render.camera_setup(scene(objs, [], camera("orthographic", eye=(0, 0, 5))))
    assert cs["near"] == 0.0 and math.isclose(cs["far"], 1.01 * 9)


def test_shininess_and_spot_exponent_zero():
    """x^0 = 1 (GLSL's pow(0, 0) is undefined): specular = ks Is wherever n.l > 0."""
    cam = camera(eye=(0, 0, 4), width=32, height=32)
    q = quad("q", 0, (0, 0, 0), (2, 0, 0), (0, 2, 0),
             material(ks=(0.6, 0.2, 0.12, 1), shininess=0.0), "phong")
    lt = light((0, 0, 3, 1), Id=(0, 0, 0, 1), Is=(1, 1, 1, 1), spot_direction=(0, 0, -1),
               spot_cutoff_deg=89.0, spot_exponent=0.0)
    for shading in ("phong", "gouraud", "flat"):
        q["shading"] = shading
        img = gl_render(scene([q], [lt], cam))["rgba8"].astype(np.int64)
        assert np.all(img[..., :3] == [153, 51, 31]), (shading, np.unique(img[..., :3]))


def test_shade_function_shared():
    """flat.vert's shade() is gouraud.vert's, character for character."""
    def shade_src(name):
        s = open(os.path.join(render.SHADER_DIR, name)).read()
        a = s.index("vec4 shade(")
        return s[a:s.index("void main()", a)]
    assert shade_src("gouraud.vert") == shade_src("flat.vert")


def run_cli(*args):
    return subprocess.run([sys.executable, os.path.join(HERE, "render.py"), *args],
                          capture_output=True, text=True)


def read_exr_uncompressed(path):
    """Minimal reader for the EXR files render.write_exr makes (checks the layout)."""
    import struct
    data = open(path, "rb").read()
    magic, ver = struct.unpack("<ii", data[:8])
    assert magic == 20000630 and ver == 2
    pos, attrs = 8, {}
    while data[pos] != 0:
        e = data.index(b"\0", pos)
        name = data[pos:e].decode()
        e2 = data.index(b"\0", e + 1)
        typ = data[e + 1:e2].decode()
        size, = struct.unpack("<i", data[e2 + 1:e2 + 5])
        attrs[name] = (typ, data[e2 + 5:e2 + 5 + size])
        pos = e2 + 5 + size
    pos += 1
    x0, y0, x1, y1 = struct.unpack("<iiii", attrs["dataWindow"][1])
    w, h = x1 - x0 + 1, y1 - y0 + 1
    offs = struct.unpack(f"<{h}Q", data[pos:pos + 8 * h])
    img = np.zeros((h, w, 4), np.float32)
    for y, o in enumerate(offs):
        yy, n = struct.unpack("<ii", data[o:o + 8])
        planes = np.frombuffer(data[o + 8:o + 8 + n], "<f4").reshape(4, w)  # A, B, G, R
        img[yy] = planes[::-1].T
    return img, attrs


def test_cli_outputs_and_metadata():
    sc = clamp_scene("none")
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "s.json")
        json.dump(sc, open(path, "w"))
        out = os.path.join(d, "o.png")
        r = run_cli(path, "-o", out, "--ids", os.path.join(d, "i.npy"),
                    "--float", os.path.join(d, "f.exr"))
        assert r.returncode == 0, r.stderr
        img, text = render.read_png(out)
        inproc = gl_render(sc, float_color=True, ids=True)
        assert np.array_equal(img, inproc["rgba8"])
        assert "llvmpipe" in text["GL_RENDERER"] and "Mesa" in text["GL_VERSION"]
        meta = json.load(open(out + ".json"))
        assert meta["GL_VERSION"] == text["GL_VERSION"] and meta["clamp"] == "none"
        ids = np.load(os.path.join(d, "i.npy"))
        assert ids.dtype == np.uint32 and np.array_equal(ids, inproc["ids"])
        exr, attrs = read_exr_uncompressed(os.path.join(d, "f.exr"))
        assert np.array_equal(exr, inproc["rgba32f"]) and exr.max() > 1.5
        assert attrs["GL_VERSION"][1].decode() == text["GL_VERSION"]
        r = run_cli(path, "-o", out, "--ids", os.path.join(d, "i.png"),
                    "--float", os.path.join(d, "f.npy"))
        assert r.returncode == 0, r.stderr
        idpng, _ = render.read_png(os.path.join(d, "i.png"))
        tri = idpng[..., 0] | (idpng[..., 1].astype(np.int64) << 8)
        assert np.array_equal(idpng[..., 3] == 0, ids[..., 0] == 0xFFFFFFFF)
        assert np.array_equal((idpng[..., 3].astype(np.int64) - 1)[idpng[..., 3] > 0],
                              ids[..., 0][idpng[..., 3] > 0])
        assert np.array_equal(tri[idpng[..., 3] > 0], ids[..., 1][idpng[..., 3] > 0])
        assert np.array_equal(np.load(os.path.join(d, "f.npy")), inproc["rgba32f"])


def test_refuses_analytic_shapes():
    sc, _, _ = head_on_quad_scene("phong", "perspective")
    sphere = dict(sc["objects"][0], name="ball", id=4, shape="sphere")
    del sphere["mesh"]
    sc["objects"].append(sphere)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "s.json")
        json.dump(sc, open(path, "w"))
        r = run_cli(path, "-o", os.path.join(d, "o.png"))
        assert r.returncode == 2
        assert "analytic sphere" in r.stderr and "'ball'" in r.stderr
        assert not os.path.exists(os.path.join(d, "o.png"))


# --------------------------------------------------------------------------------------------

if __name__ == "__main__":
    tests = [(k, v) for k, v in sorted(globals().items()) if k.startswith("test_") and callable(v)]
    passed = failed = 0
    for name, fn in tests:
        try:
            fn()
            passed += 1
            print(f"PASS {name}")
        except Exception as e:  # noqa: BLE001
            failed += 1
            import traceback
            traceback.print_exc()
            print(f"FAIL {name}: {e!r}"[:2000])
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)
