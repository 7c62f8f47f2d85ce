#!/usr/bin/env python3
"""Draw a refshade resolved scene (tests/bridge/README.md) with real OpenGL: Mesa llvmpipe
through a headless EGL context (moderngl), using the course's Gouraud and Phong shader pairs
ported to GLSL 3.30 (shaders/*.vert, shaders/*.frag) and a flat-shading variant.

    python3 tests/opengl/render.py SCENE.json -o OUT.png [--ids IDS.png|IDS.npy]
                                   [--float OUT.npy|OUT.exr] [--meta OUT.json]

Conventions (see README.md in this folder for the details and how each one is tested):
- OUT.png: 8-bit RGBA, exactly the bytes OpenGL stored in an RGBA8 (UNORM, linear, non-sRGB)
  colour buffer, row 0 = the top of the image (GL's row 0 is the bottom: rows are flipped).
- --float: the same scene drawn into an RGBA32F colour buffer (clamp = "none" keeps HDR values),
  float32, row 0 at the top; .npy (H, W, 4) or an uncompressed scanline EXR (channels A, B, G, R).
- --ids: a second pass writes (object id + 1, gl_PrimitiveID + 1) into an RG32UI target.
  .npy: uint32 (H, W, 2) = [object id, triangle index], 0xFFFFFFFF for background.
  .png: RGBA8 with R, G, B = triangle index (bits 0-7, 8-15, 16-23) and A = object id + 1
  (A = 0: background).
- A sidecar JSON (OUT.png + ".json", or --meta) records GL_RENDERER / GL_VERSION, the near and
  far planes and the depth resolution; the PNG's tEXt chunks carry the renderer strings too.
"""

import argparse
import ctypes
import json
import math
import os
import struct
import sys
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SHADER_DIR = os.path.join(HERE, "shaders")

# --------------------------------------------------------------------------------------------
# Scene reading and checks


class SceneError(Exception):
    """The scene cannot be drawn by this program (message says why)."""


ANALYTIC_SHAPES = ("sphere", "plane", "disk")


def load_scene(path):
    with open(path) as f:
        scene = json.load(f)
    check_scene(scene)
    return scene


def check_scene(scene):
    if scene.get("format") != "refshade-resolved-scene":
        raise SceneError(f"not a refshade resolved scene (format = {scene.get('format')!r})")
    if scene.get("version") != 1:
        raise SceneError(f"unsupported resolved-scene version {scene.get('version')!r} (want 1)")
    cam = scene["camera"]
    if cam["projection"] not in ("perspective", "orthographic"):
        raise SceneError(f"unknown camera projection {cam['projection']!r}")
    r = scene["render"]
    if r.get("clamp", "output") not in ("lit", "output", "none"):
        raise SceneError(f"unknown render.clamp {r.get('clamp')!r}")
    if r.get("back_faces", "one_sided") not in ("one_sided", "two_sided", "cull"):
        raise SceneError(f"unknown render.back_faces {r.get('back_faces')!r}")
    if r.get("specular", "blinn") not in ("blinn", "phong"):
        raise SceneError(f"unknown render.specular {r.get('specular')!r}")
    for obj in scene["objects"]:
        shape = obj.get("shape")
        if shape in ANALYTIC_SHAPES:
            raise SceneError(
                f"object {obj.get('name')!r} (id {obj.get('id')}) is an analytic {shape}: a "
                f"rasterizer cannot draw it exactly, so the OpenGL cross-check refuses it; "
                f"use a mesh (a tessellated shape) in scenes meant for tests/opengl")
        if shape != "mesh":
            raise SceneError(f"object {obj.get('name')!r}: unknown shape {shape!r}")
        if obj.get("shading") not in ("flat", "faceted", "gouraud", "phong"):
            raise SceneError(f"object {obj.get('name')!r}: unknown shading {obj.get('shading')!r}")
    for i, light in enumerate(scene["lights"]):
        w = light["position"][3]
        if w not in (0, 1):
            raise SceneError(f"light {i}: position w = {w}, expected 0 or 1")
        c = light.get("spot_cutoff_deg", 180.0)
        if not (c == 180.0 or 0.0 <= c <= 90.0):
            raise SceneError(f"light {i}: spot_cutoff_deg = {c}, expected [0, 90] or 180")


def warnings_for(scene):
    out = []
    r = scene["render"]
    if r.get("spp", 1) != 1 or r.get("sampler", "center") != "center":
        out.append(f"render.spp = {r.get('spp')} / sampler = {r.get('sampler')!r}: OpenGL draws one "
                   "sample at each pixel centre (compare with refshade's spp 1, sampler 'center')")
    if r.get("shadows"):
        out.append("render.shadows = true: the OpenGL cross-check draws no shadows")
    return out


def mat4(m16):
    return np.array(m16, dtype=np.float64).reshape(4, 4)


# --------------------------------------------------------------------------------------------
# Camera: gluLookAt, gluPerspective, glOrtho equivalents (float64, row-major, column vectors)


def look_at(eye, target, up):
    """gluLookAt's matrix."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg, aspect, near, far):
    """gluPerspective's matrix."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def ortho(left, right, bottom, top, near, far):
    """glOrtho's matrix."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[0, 3] = -(right + left) / (right - left)
    m[1, 3] = -(top + bottom) / (top - bottom)
    m[2, 3] = -(far + near) / (far - near)
    return m


DEPTH_BITS = 24  # measured: the depth buffer moderngl creates on llvmpipe is DEPTH_COMPONENT24
MIN_NEAR_FRACTION = 1.0 / 4096.0


def near_far(scene, view):
    """Near and far planes from the eye-space depths (-z) of all mesh vertices.

    perspective: far = 1.01 * the largest depth; near = 0.99 * the smallest depth when every
    vertex is in front of the eye, else (geometry reaches behind the eye) far / 4096, with a
    warning: what is nearer than that is clipped. orthographic: depth is linear, so far = 1.01 *
    the largest depth and near = 0.99 * the smallest, or 0 when geometry reaches the plane of
    the eye (what is behind that plane is not in front of the camera, and is clipped).
    """
    pts = [np.asarray(o["mesh"]["positions"], dtype=np.float64).reshape(-1, 3)
           for o in scene["objects"] if o["shape"] == "mesh"]
    pts = np.concatenate(pts) if pts else np.zeros((0, 3))
    warn = []
    if len(pts) == 0:
        return 1.0, 2.0, warn
    depth = -(pts @ view[2, :3] + view[2, 3])
    dmin, dmax = float(depth.min()), float(depth.max())
    perspective_cam = scene["camera"]["projection"] == "perspective"
    if dmax <= 0.0:
        warn.append("all geometry is behind the camera")
        return 1.0, 2.0, warn
    far = 1.01 * dmax
    if perspective_cam:
        if dmin > far * MIN_NEAR_FRACTION / 0.99:
            near = 0.99 * dmin
        else:
            near = far * MIN_NEAR_FRACTION
            warn.append(f"geometry reaches {dmin:.6g} from the eye plane: near plane set to "
                        f"far/4096 = {near:.6g}; anything nearer is clipped")
    else:
        near = 0.99 * dmin if dmin > 0.0 else 0.0
    return near, far, warn


def depth_resolution(near, far, perspective_cam):
    """Smallest eye-space depth step the 24-bit depth buffer resolves at the far plane."""
    q = 2.0 ** -DEPTH_BITS
    if perspective_cam:
        # window z = (1/near - 1/d) / (1/near - 1/far): dz/dd = 1 / (d^2 (1/near - 1/far))
        return q * far * far * (1.0 / near - 1.0 / far)
    return q * (far - near)


def camera_setup(scene):
    cam = scene["camera"]
    W, H = int(cam["width"]), int(cam["height"])
    world_from_camera = mat4(cam["world_from_camera"])
    view = np.linalg.inv(world_from_camera)  # ModelView: the JSON's geometry is in world space
    warn = []
    if all(k in cam for k in ("eye", "target", "up")):
        la = look_at(cam["eye"], cam["target"], cam["up"])
        if np.max(np.abs(la - view)) > 1e-6 * max(1.0, np.max(np.abs(view))):
            warn.append("camera.world_from_camera is not the inverse of gluLookAt(eye, target, "
                        "up); using world_from_camera")
    near, far, w2 = near_far(scene, view)
    warn += w2
    aspect = W / H
    if cam["projection"] == "perspective":
        proj = perspective(cam["fov_y_deg"], aspect, near, far)
    else:
        h = float(cam["view_height"])
        w = h * aspect
        proj = ortho(-w / 2, w / 2, -h / 2, h / 2, near, far)
    return dict(W=W, H=H, view=view, proj=proj, near=near, far=far, warnings=warn,
                depth_step_at_far=depth_resolution(near, far, cam["projection"] == "perspective"))


# --------------------------------------------------------------------------------------------
# Lights and materials (the "application" side of the course: products computed here)


def eye_lights(scene, view):
    out = []
    for light in scene["lights"]:
        p = np.asarray(light["position"], dtype=np.float64)
        if p[3] == 0.0:
            d = view[:3, :3] @ p[:3]
            pos = np.append(d / np.linalg.norm(d), 0.0)
        else:
            pos = view @ (p / p[3])
        s = view[:3, :3] @ np.asarray(light.get("spot_direction", [0, 0, -1]), dtype=np.float64)
        n = np.linalg.norm(s)
        cutoff = float(light.get("spot_cutoff_deg", 180.0))
        out.append(dict(
            position=pos,
            spot_direction=s / n if n > 0 else s,
            spot_cutoff=cutoff,
            spot_cos_cutoff=math.cos(math.radians(cutoff)) if cutoff != 180.0 else -1.0,
            spot_exponent=float(light.get("spot_exponent", 0.0)),
            attenuation=np.asarray(light.get("attenuation", [1, 0, 0]), dtype=np.float64),
            ambient=np.asarray(light["ambient"], dtype=np.float64),
            diffuse=np.asarray(light["diffuse"], dtype=np.float64),
            specular=np.asarray(light["specular"], dtype=np.float64)))
    return out


def material_uniforms(mat, lights, global_ambient, prefix=""):
    ka, kd, ks, ke = (np.asarray(mat[k], dtype=np.float64)
                      for k in ("ambient", "diffuse", "specular", "emission"))
    n = max(1, len(lights))
    amb = np.zeros((n, 4)); dif = np.zeros((n, 4)); spe = np.zeros((n, 4))
    for i, L in enumerate(lights):
        amb[i], dif[i], spe[i] = ka * L["ambient"], kd * L["diffuse"], ks * L["specular"]
    scene_color = ke + np.asarray(global_ambient, dtype=np.float64) * ka
    scene_color[3] = kd[3]
    return {prefix + "AmbientProduct": amb, prefix + "DiffuseProduct": dif,
            prefix + "SpecularProduct": spe, prefix + "SceneColor": scene_color,
            prefix + "Shininess": float(mat["shininess"])}


# --------------------------------------------------------------------------------------------
# Geometry: every mesh de-indexed to three corners per triangle, in the order of mesh.indices


def object_corners(obj):
    m = obj["mesh"]
    P = np.asarray(m["positions"], dtype=np.float32).reshape(-1, 3)
    F = np.asarray(m["indices"], dtype=np.int64).reshape(-1, 3)
    N = np.asarray(m["normals"], dtype=np.float32).reshape(-1, 3)
    NI = np.asarray(m["normal_indices"], dtype=np.int64).reshape(-1, 3)
    if len(NI) != len(F):
        raise SceneError(f"object {obj.get('name')!r}: {len(NI)} normal_indices for {len(F)} faces")
    pos = P[F]                                   # (nf, 3, 3) float32, exactly the JSON's
    p64 = pos.astype(np.float64)
    fn = np.cross(p64[:, 1] - p64[:, 0], p64[:, 2] - p64[:, 0])
    ln = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = np.where(ln > 0, fn / np.where(ln > 0, ln, 1), np.array([0.0, 0.0, 1.0]))
    centroid = p64.mean(axis=1)
    rep = lambda a: np.repeat(a[:, None, :], 3, axis=1)
    return dict(
        position=pos.reshape(-1, 3),
        normal=N[NI].reshape(-1, 3) if len(N) else np.zeros((len(F) * 3, 3), np.float32),
        face_normal=rep(fn).reshape(-1, 3).astype(np.float32),
        centroid=rep(centroid).reshape(-1, 3).astype(np.float32),
        n_faces=len(F))


# --------------------------------------------------------------------------------------------
# OpenGL


def _egl_proc(name, restype, *argtypes):
    egl = ctypes.CDLL("libEGL.so.1")
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    addr = egl.eglGetProcAddress(name.encode())
    if not addr:
        raise RuntimeError(f"eglGetProcAddress({name}) failed")
    return ctypes.CFUNCTYPE(restype, *argtypes)(addr)


GL_DITHER = 0x0BD0
GL_COLOR, GL_DEPTH = 0x1800, 0x1801
GL_SHADING_LANGUAGE_VERSION = 0x8B8C
# Phong varyings: fN, fV and one vec3 per light, within llvmpipe's 128 varying components.
MAX_PHONG_LIGHTS = 40


class GL:
    """One headless llvmpipe context and the compiled programs (per light count)."""

    def __init__(self):
        import moderngl
        self.mgl = moderngl
        self.ctx = moderngl.create_standalone_context(backend="egl")
        info = self.ctx.info
        self.info = {k: info.get(k) for k in ("GL_VENDOR", "GL_RENDERER", "GL_VERSION")}
        glsl = _egl_proc("glGetString", ctypes.c_char_p, ctypes.c_uint)(GL_SHADING_LANGUAGE_VERSION)
        self.info["GL_SHADING_LANGUAGE_VERSION"] = glsl.decode() if glsl else None
        self.info["moderngl"] = moderngl.__version__
        # Dithering is on by default in GL and may perturb UNORM writes; llvmpipe ignores it,
        # but turn it off so that the stored bytes are the plain conversion of the colour.
        _egl_proc("glDisable", None, ctypes.c_uint)(GL_DITHER)
        self._clear_f = _egl_proc("glClearBufferfv", None, ctypes.c_uint, ctypes.c_int,
                                  ctypes.POINTER(ctypes.c_float))
        self._clear_u = _egl_proc("glClearBufferuiv", None, ctypes.c_uint, ctypes.c_int,
                                  ctypes.POINTER(ctypes.c_uint))
        self._programs = {}

    def program(self, name, max_lights):
        key = (name, max_lights)
        if key not in self._programs:
            vs_name, fs_name = {"gouraud": ("gouraud", "gouraud"), "phong": ("phong", "phong"),
                                "faceted": ("phong", "phong"), "flat": ("flat", "flat"),
                                "ids": ("ids", "ids")}[name]
            src = []
            for fn in (vs_name + ".vert", fs_name + ".frag"):
                with open(os.path.join(SHADER_DIR, fn)) as f:
                    s = f.read()
                src.append(s.replace("#define MAX_LIGHTS 8", f"#define MAX_LIGHTS {max_lights}", 1))
            self._programs[key] = self.ctx.program(vertex_shader=src[0], fragment_shader=src[1])
        return self._programs[key]

    def clear_float(self, rgba, depth=1.0):
        c = (ctypes.c_float * 4)(*rgba)
        self._clear_f(GL_COLOR, 0, c)
        self._clear_f(GL_DEPTH, 0, (ctypes.c_float * 1)(depth))

    def clear_uint(self, depth=1.0):
        self._clear_u(GL_COLOR, 0, (ctypes.c_uint * 4)(0, 0, 0, 0))
        self._clear_f(GL_DEPTH, 0, (ctypes.c_float * 1)(depth))


def _set(prog, name, value):
    """Set a uniform if the program uses it (the GLSL compiler drops unused ones)."""
    if name not in prog:
        return
    u = prog[name]
    if isinstance(value, (bool, np.bool_)):
        u.value = bool(value)
    elif isinstance(value, (int, np.integer)) and u.gl_type in (0x1404, 0x1405):  # int, uint
        u.value = int(value)
    else:
        arr = np.asarray(value, dtype=np.float32)
        if arr.ndim == 2 and arr.shape[0] == arr.shape[1] and u.array_length == 1 and u.dimension in (9, 16):
            arr = arr.T  # matrices: GL wants column-major
        u.write(np.ascontiguousarray(arr).tobytes())


def _light_uniforms(lights):
    n = max(1, len(lights))
    pos = np.zeros((n, 4)); att = np.zeros((n, 3)); att[:, 0] = 1
    sd = np.zeros((n, 3)); sd[:, 2] = -1
    cut = np.full(n, 180.0); cosc = np.full(n, -1.0); ex = np.zeros(n)
    for i, L in enumerate(lights):
        pos[i], att[i], sd[i] = L["position"], L["attenuation"], L["spot_direction"]
        cut[i], cosc[i], ex[i] = L["spot_cutoff"], L["spot_cos_cutoff"], L["spot_exponent"]
    return {"NumLights": len(lights), "LightPosition": pos, "Attenuation": att,
            "SpotDirection": sd, "SpotCutoff": cut, "SpotCosCutoff": cosc, "SpotExponent": ex}


class Renderer:
    def __init__(self, gl=None):
        self.gl = gl or GL()

    def render(self, scene, color=True, float_color=False, ids=False):
        """Returns dict with 'rgba8' (H, W, 4) uint8, 'rgba32f' (H, W, 4) float32 and 'ids'
        (H, W, 2) uint32 [object id, triangle index] (0xFFFFFFFF = background), row 0 at the
        top, plus 'meta'."""
        check_scene(scene)
        gl, ctx, mgl = self.gl, self.gl.ctx, self.gl.mgl
        cam = camera_setup(scene)
        W, H, view, proj = cam["W"], cam["H"], cam["view"], cam["proj"]
        r = scene["render"]
        clamp = r.get("clamp", "output")
        back_faces = r.get("back_faces", "one_sided")
        lights = eye_lights(scene, view)
        max_lights = max(1, len(lights))
        if max_lights > MAX_PHONG_LIGHTS and any(
                o["shading"] in ("phong", "faceted") for o in scene["objects"]):
            raise SceneError(f"{len(lights)} lights: the Phong shaders pass one varying per "
                             f"light and take at most {MAX_PHONG_LIGHTS}")
        normal_matrix = np.linalg.inv(view[:3, :3]).T
        common = {"ModelView": view, "Projection": proj, "NormalMatrix": normal_matrix,
                  "PhongSpecular": r.get("specular", "blinn") == "phong",
                  "TwoSided": back_faces == "two_sided",
                  "ClampLit": clamp == "lit", "ClampOutput": clamp != "none"}
        common.update(_light_uniforms(lights))
        ga = r.get("global_ambient", [0.2, 0.2, 0.2, 1.0])
        bg = [float(x) for x in r.get("background", [0, 0, 0, 0])]

        objects = []
        for obj in scene["objects"]:
            c = object_corners(obj)
            mat = obj["material"]
            back = obj.get("back_material") or mat
            u = dict(common)
            u.update(material_uniforms(mat, lights, ga))
            u.update(material_uniforms(back, lights, ga, prefix="Back"))
            u["ObjectId"] = int(obj["id"])
            objects.append((obj, c, u))

        buffers = []

        def vao_for(prog, obj, c):
            shading = "ids" if prog is None else obj["shading"]
            attrs = {"vPosition": c["position"]}
            if shading in ("gouraud", "phong"):
                attrs["vNormal"] = c["normal"]
            elif shading == "faceted":
                attrs["vNormal"] = c["face_normal"]
            elif shading == "flat":
                attrs["vNormal"] = c["face_normal"]
                attrs["vCentroid"] = c["centroid"]
            p = prog or gl.program("ids", 1)
            content = []
            for name, data in attrs.items():
                if name in p:
                    b = ctx.buffer(np.ascontiguousarray(data, dtype=np.float32).tobytes())
                    buffers.append(b)
                    content.append((b, "3f", name))
            return p, ctx.vertex_array(p, content)

        def draw(target_kind):
            size = (W, H)
            depth = ctx.depth_renderbuffer(size)
            if target_kind == "ids":
                tex = ctx.texture(size, 2, dtype="u4")
            else:
                tex = ctx.texture(size, 4, dtype=target_kind)
            fbo = ctx.framebuffer(color_attachments=[tex], depth_attachment=depth)
            fbo.use()
            ctx.viewport = (0, 0, W, H)
            if target_kind == "ids":
                gl.clear_uint()
            else:
                gl.clear_float(bg)
            ctx.enable(mgl.DEPTH_TEST)
            ctx.depth_func = "<"
            ctx.disable(mgl.BLEND)
            ctx.front_face = "ccw"
            if back_faces == "cull":
                ctx.enable(mgl.CULL_FACE)
                ctx.cull_face = "back"
            else:
                ctx.disable(mgl.CULL_FACE)
            ctx.provoking_vertex = mgl.LAST_VERTEX_CONVENTION
            for obj, c, u in objects:
                if c["n_faces"] == 0:
                    continue
                if target_kind == "ids":
                    prog, vao = vao_for(None, obj, c)
                else:
                    prog = gl.program(obj["shading"], max_lights)
                    prog, vao = vao_for(prog, obj, c)
                for k, v in u.items():
                    _set(prog, k, v)
                vao.render(mgl.TRIANGLES)
                vao.release()
            ctx.finish()
            if target_kind == "ids":
                raw = fbo.read(components=2, dtype="u4", alignment=1)
                out = np.frombuffer(raw, dtype=np.uint32).reshape(H, W, 2)[::-1]
                out = (out - np.uint32(1)).astype(np.uint32)  # 0 (background) wraps to 0xFFFFFFFF
            else:
                raw = fbo.read(components=4, dtype=target_kind, alignment=1)
                dt = np.uint8 if target_kind == "f1" else np.float32
                out = np.frombuffer(raw, dtype=dt).reshape(H, W, 4)[::-1]
            fbo.release(); tex.release(); depth.release()
            return np.ascontiguousarray(out)

        result = {}
        try:
            if color:
                result["rgba8"] = draw("f1")
            if float_color:
                result["rgba32f"] = draw("f4")
            if ids:
                result["ids"] = draw("ids")
        finally:
            for b in buffers:
                b.release()
        meta = dict(gl.info)
        meta.update({
            "source": scene.get("source"),
            "width": W, "height": H, "projection": scene["camera"]["projection"],
            "near": cam["near"], "far": cam["far"], "depth_bits": DEPTH_BITS,
            "depth_step_at_far": cam["depth_step_at_far"],
            "clamp": clamp, "back_faces": back_faces, "specular": r.get("specular", "blinn"),
            "color_target": "RGBA8 UNORM (linear)", "float_target": "RGBA32F",
            "ids_target": "RG32UI (object id + 1, gl_PrimitiveID + 1)",
            "samples_per_pixel": 1,
            "warnings": cam["warnings"] + warnings_for(scene)})
        result["meta"] = meta
        return result


# --------------------------------------------------------------------------------------------
# Image files (no image library: PNG with zlib, EXR uncompressed, .npy with numpy)


def write_png(path, img, text=None):
    """8-bit PNG of an (H, W, 4) RGBA or (H, W) grey uint8 array, the bytes as they are (no
    gamma or sRGB chunk); row 0 is the top. text: dict of tEXt chunks (latin-1)."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    if img.ndim == 2:
        img = img[:, :, None]
    h, w, c = img.shape
    ctype = {1: 0, 2: 4, 3: 2, 4: 6}[c]

    def chunk(tag, data):
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * c)], axis=1)
    out = [b"\x89PNG\r\n\x1a\n",
           chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, ctype, 0, 0, 0))]
    for k, v in (text or {}).items():
        out.append(chunk(b"tEXt", k.encode("latin-1")[:79] + b"\0"
                         + str(v).encode("latin-1", "replace")))
    out += [chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)), chunk(b"IEND", b"")]
    with open(path, "wb") as f:
        f.write(b"".join(out))


def read_png(path):
    """Reads the PNGs write_png makes (8-bit, non-interlaced, filter 0 on every row).
    Returns (img, text)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, text = 8, [], {}
    while pos < len(data):
        n, = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if tag == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or interlace != 0:
                raise ValueError(f"{path}: only 8-bit non-interlaced PNGs are read")
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"tEXt":
            k, v = body.split(b"\0", 1)
            text[k.decode("latin-1")] = v.decode("latin-1")
    c = {0: 1, 4: 2, 2: 3, 6: 4}[ctype]
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, 1 + w * c)
    if np.any(raw[:, 0] != 0):
        raise ValueError(f"{path}: only filter type 0 is read (as write_png writes)")
    img = raw[:, 1:].reshape(h, w, c).copy()
    return (img[:, :, 0] if c == 1 else img), text


def write_exr(path, img, attrs=None):
    """Scanline OpenEXR, no compression, FLOAT channels; (H, W, 4) RGBA float32, row 0 at the
    top (EXR's y grows downward). attrs: extra string attributes."""
    img = np.ascontiguousarray(img, dtype=np.float32)
    h, w = img.shape[:2]
    names = ["A", "B", "G", "R"]        # EXR stores channels in alphabetical order
    index = {"R": 0, "G": 1, "B": 2, "A": 3}

    def attr(name, typ, data):
        return name.encode() + b"\0" + typ.encode() + b"\0" + struct.pack("<i", len(data)) + data

    chl = b"".join(n.encode() + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for n in names) + b"\0"
    box = struct.pack("<iiii", 0, 0, w - 1, h - 1)
    header = (attr("channels", "chlist", chl) + attr("compression", "compression", b"\0")
              + attr("dataWindow", "box2i", box) + attr("displayWindow", "box2i", box)
              + attr("lineOrder", "lineOrder", b"\0")
              + attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
              + attr("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
              + attr("screenWindowWidth", "float", struct.pack("<f", 1.0)))
    for k, v in (attrs or {}).items():
        header += attr(k, "string", str(v).encode())
    header += b"\0"
    start = 8 + len(header) + 8 * h
    line_bytes = 4 * w * len(names)
    offsets = struct.pack(f"<{h}Q", *[start + y * (8 + line_bytes) for y in range(h)])
    planes = np.stack([img[:, :, index[n]] for n in names], axis=1)  # (h, 4, w)
    lines = b"".join(struct.pack("<ii", y, line_bytes) + planes[y].astype("<f4").tobytes()
                     for y in range(h))
    with open(path, "wb") as f:
        f.write(struct.pack("<ii", 20000630, 2) + header + offsets + lines)


def ids_to_png(ids):
    """(H, W, 2) uint32 [object, triangle] -> RGBA8: RGB = triangle (24 bits), A = object + 1."""
    obj, tri = ids[:, :, 0], ids[:, :, 1]
    bgm = obj == 0xFFFFFFFF
    if np.any(~bgm & ((obj >= 255) | (tri >= 1 << 24))):
        raise SceneError("object id >= 255 or triangle index >= 2^24: use --ids OUT.npy")
    out = np.zeros(ids.shape[:2] + (4,), np.uint8)
    t = np.where(bgm, 0, tri)
    out[:, :, 0], out[:, :, 1], out[:, :, 2] = t & 255, (t >> 8) & 255, (t >> 16) & 255
    out[:, :, 3] = np.where(bgm, 0, obj + 1)
    return out


# --------------------------------------------------------------------------------------------


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", help="resolved scene JSON (refshade export)")
    ap.add_argument("-o", "--output", required=True, help="8-bit RGBA PNG of the RGBA8 target")
    ap.add_argument("--ids", help="coverage image: .npy (uint32 object, triangle) or .png")
    ap.add_argument("--float", dest="float_out", help="RGBA32F target: .npy or .exr")
    ap.add_argument("--meta", help="metadata JSON (default: OUTPUT + '.json')")
    args = ap.parse_args(argv)
    try:
        scene = load_scene(args.scene)
        if args.float_out and not args.float_out.endswith((".npy", ".exr")):
            raise SceneError("--float wants a .npy or .exr file name")
        if args.ids and not args.ids.endswith((".npy", ".png")):
            raise SceneError("--ids wants a .npy or .png file name")
        res = Renderer().render(scene, color=True, float_color=bool(args.float_out),
                                ids=bool(args.ids))
    except SceneError as e:
        print(f"render.py: {args.scene}: {e}", file=sys.stderr)
        return 2
    meta = res["meta"]
    meta["scene_file"] = os.path.abspath(args.scene)
    if scene["render"].get("clamp") == "none" and not args.float_out:
        meta["warnings"].append("clamp = 'none' but no --float output: the PNG is clamped")
    for w in meta["warnings"]:
        print(f"render.py: warning: {w}", file=sys.stderr)
    text = {"Software": "refshade tests/opengl/render.py (OpenGL via Mesa llvmpipe)",
            "GL_RENDERER": meta["GL_RENDERER"], "GL_VERSION": meta["GL_VERSION"],
            "refshade:meta": json.dumps(meta, sort_keys=True)}
    write_png(args.output, res["rgba8"], text)
    if args.float_out:
        if args.float_out.endswith(".npy"):
            np.save(args.float_out, res["rgba32f"])
        else:
            write_exr(args.float_out, res["rgba32f"],
                      {"GL_RENDERER": meta["GL_RENDERER"], "GL_VERSION": meta["GL_VERSION"]})
    if args.ids:
        if args.ids.endswith(".npy"):
            np.save(args.ids, res["ids"])
        else:
            write_png(args.ids, ids_to_png(res["ids"]),
                      {"Software": text["Software"], "GL_RENDERER": meta["GL_RENDERER"]})
    with open(args.meta or args.output + ".json", "w") as f:
        json.dump(meta, f, indent=2, sort_keys=True)
        f.write("\n")
    print(f"render.py: wrote {args.output} ({meta['width']}x{meta['height']}) with "
          f"{meta['GL_RENDERER']}, {meta['GL_VERSION']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
