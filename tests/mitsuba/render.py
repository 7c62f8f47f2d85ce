#!/usr/bin/env python3
"""Render a refshade resolved scene (tests/bridge/README.md) with Mitsuba 3.9.1, llvm_ad_rgb.

    python3 tests/mitsuba/render.py SCENE.json -o OUT.exr [--spp N]
            [--sampler {stratified_grid,independent}] [--seed S]

Writes a float32 RGBA OpenEXR. --spp, --sampler and --seed default to the scene's render.spp,
its render.sampler ("center" -> stratified_grid with 1 sample, "grid" -> stratified_grid,
anything else -> independent) and render.seed. Exits with status 2 and a message naming the key
when the scene uses something Mitsuba cannot express (see BridgeError), 1 on other errors.

Environment: run tests/mitsuba/setup.sh once. Dr.Jit's LLVM backend needs LLVM 19
(DRJIT_LIBLLVM_PATH); when that variable is unset it is looked up with `dpkg -L libllvm19`.

Conventions, each matched to refshade's (tests/bridge/README.md):
- Camera frame. refshade's world_from_camera is OpenGL's eye space (looks down -z, +y up, +x
  right). Mitsuba's sensors look down local +z with +y up, and image x grows toward local -x
  (its look_at puts "left" in the first column). So to_world = world_from_camera * diag(-1, 1,
  -1): a rotation by 180 degrees about y, which keeps the handedness. Checked with off-centre
  objects in a non-square image (test_bridge.py, camera tests).
- Perspective: fov = fov_y_deg with fov_axis = 'y' (Mitsuba's default axis is x).
- Orthographic: Mitsuba's unscaled orthographic sensor spans x in [-1, 1] and y in
  [-H/W, H/W]; scaling its local x and y by view_height * W / (2 H) makes the image height span
  view_height world units, with square pixels.
- Pixels: pixel (i, j) covers film coordinates [i, i+1) x [j, j+1), row 0 at the top; a sample
  at (i + a, j + b) with (a, b) from the sampler. The `box` reconstruction filter (radius 1/2)
  gives each pixel the plain mean of its own samples, as refshade's box filter does.
- Samplers: stratified_grid = Mitsuba's `stratified` with jitter off, i.e. the cell centres
  ((k + 1/2)/n, (l + 1/2)/n) of an n x n grid (spp = n^2 must be a square), the same points as
  refshade's grid sampler and independent of the seed; independent = `independent` (i.i.d.).
- Near/far clipping: refshade has none; near_clip is 1e-9 of the far clip, far_clip 4x the
  distance from the eye to the farthest geometry.
- Film: hdrfilm, pixel_format rgba, component_format float32 (the default would be float16);
  HDR values, no clamping. The EXR holds refshade's premultiplied RGBA: surfaces composited
  front to back by their diffuse alpha over the background (plugins/gl_direct.py), alpha =
  1 - T + T b_a, averaged over the samples. With opaque materials and background alpha 0 that
  alpha is the coverage, equal to Mitsuba's own A channel (returned by render() as well).
- render.max_depth (refshade's default 64 when an older export lacks it): the most surfaces a
  camera ray composites through translucent materials.
- Radiometry and sidedness: see plugins/gl_material.py (no 1/pi, no pi, GL's two-sidedness).
- Shapes: "mesh" -> an in-memory Mitsuba mesh in world space; "phong" shading uses the JSON's
  vertex normals (set explicitly, so Mitsuba does not recompute them), "faceted" sets
  face_normals (the winding's normal at every sample). "sphere" -> Mitsuba `sphere` when
  world_from_object's linear part is a similarity, else Mitsuba `ellipsoids` (one exact
  ray-ellipsoid primitive: Mitsuba's sphere ignores non-uniform scale). "disk" (unit radius in
  y = 0, normal +y) -> `disk`; "plane" (y = 0, normal +y, unbounded) -> a large `rectangle`
  (see unbounded_plane_rectangle for its size and why it is equivalent).
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

VARIANT = 'llvm_ad_rgb'
FORMAT, FORMAT_VERSION = 'refshade-resolved-scene', 1
SAMPLERS = ('stratified_grid', 'independent')
# Half-size of the rectangle standing in for an unbounded plane, in units of the eye's
# distance to the plane (see unbounded_plane_rectangle).
PLANE_HALF_SIZE_PER_EYE_HEIGHT = 1e6
# refshade's render.max_depth default (src/scene/resolved.rs DEFAULT_MAX_DEPTH), for exports without the key.
REFSHADE_DEFAULT_MAX_DEPTH = 64


class BridgeError(Exception):
    """The scene uses something Mitsuba (with these plugins) cannot express, or is malformed."""


# ----------------------------------------------------------------------------------------------
# Mitsuba set-up

def _ensure_libllvm():
    if os.environ.get('DRJIT_LIBLLVM_PATH'):
        return
    try:
        files = subprocess.run(['dpkg', '-L', 'libllvm19'], capture_output=True, text=True,
                               check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        files = []
    libs = [f for f in files if os.path.basename(f) == 'libLLVM-19.so'] or \
           [f for f in files if os.path.basename(f).startswith('libLLVM.so.19')]
    if not libs:
        sys.exit('render.py: LLVM 19 not found; run tests/mitsuba/setup.sh '
                 '(Dr.Jit fails with the default LLVM 15)')
    os.environ['DRJIT_LIBLLVM_PATH'] = libs[0]


def init_mitsuba():
    """Import Mitsuba in the llvm_ad_rgb variant and register the plugins; returns the module."""
    _ensure_libllvm()
    import mitsuba as mi
    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)
    here = os.path.dirname(os.path.abspath(__file__))
    if here not in sys.path:
        sys.path.insert(0, here)
    import plugins
    plugins.register()
    return mi


# ----------------------------------------------------------------------------------------------
# Reading and checking the resolved scene

KEYS = {
    '': {'format', 'version', 'source', 'camera', 'render', 'lights', 'objects'},
    'camera': {'projection', 'eye', 'target', 'up', 'fov_y_deg', 'view_height', 'width',
               'height', 'world_from_camera'},
    'render': {'spp', 'sampler', 'specular', 'shadows', 'clamp', 'back_faces', 'global_ambient',
               'background', 'seed', 'max_depth'},
    'light': {'kind', 'position', 'ambient', 'diffuse', 'specular', 'attenuation',
              'spot_direction', 'spot_cutoff_deg', 'spot_exponent'},
    'object': {'name', 'id', 'shape', 'shading', 'material', 'back_material',
               'world_from_object', 'mesh'},
    'material': {'name', 'ambient', 'diffuse', 'specular', 'emission', 'shininess'},
    'mesh': {'positions', 'indices', 'normals', 'normal_indices', 'uvs', 'uv_indices'},
}


def _check_keys(obj, kind, path):
    if not isinstance(obj, dict):
        raise BridgeError(f'{path or "scene"}: expected an object')
    unknown = sorted(set(obj) - KEYS[kind])
    if unknown:
        raise BridgeError(f'{path or "scene"}: unknown key(s) {unknown}: this bridge reads '
                          f'format version {FORMAT_VERSION} (tests/bridge/README.md)')


def _get(obj, key, path):
    if key not in obj:
        raise BridgeError(f'{path}.{key}: missing')
    return obj[key]


def _numbers(obj, key, path, n):
    value = _get(obj, key, path)
    if not (isinstance(value, list) and len(value) == n
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        raise BridgeError(f'{path}.{key}: expected {n} numbers, got {value!r}')
    return [float(x) for x in value]


def _matrix(obj, key, path):
    return np.array(_numbers(obj, key, path, 16), dtype=np.float64).reshape(4, 4)


def _choice(obj, key, path, allowed, unsupported=()):
    value = _get(obj, key, path)
    if value in unsupported:
        raise BridgeError(f'{path}.{key} = {value!r}: {unsupported[value]}')
    if value not in allowed:
        raise BridgeError(f'{path}.{key} = {value!r}: must be one of {sorted(allowed)}')
    return value


def load_scene(path):
    with open(path) as f:
        doc = json.load(f)
    if not isinstance(doc, dict) or doc.get('format') != FORMAT:
        raise BridgeError(f'{path}: not a {FORMAT} file')
    if doc.get('version') != FORMAT_VERSION:
        raise BridgeError(f'{path}: version {doc.get("version")!r}; this bridge reads version '
                          f'{FORMAT_VERSION}')
    return doc


# ----------------------------------------------------------------------------------------------
# Scene construction

def _camera(cam, width, height, far_clip):
    path = 'camera'
    m = _matrix(cam, 'world_from_camera', path)
    rot = m[:3, :3]
    if not (np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) and np.allclose(m[3], [0, 0, 0, 1])
            and np.linalg.det(rot) > 0):
        raise BridgeError('camera.world_from_camera: not a rigid transform (rotation + translation)')
    eye = np.array(_numbers(cam, 'eye', path, 3))
    if not np.allclose(m[:3, 3], eye, rtol=1e-9, atol=1e-9 * (1 + np.abs(eye).max())):
        raise BridgeError(f'camera.eye = {eye.tolist()} differs from world_from_camera\'s '
                          f'translation {m[:3, 3].tolist()}')
    # GL eye space -> Mitsuba sensor space: flip x and z (see the module doc).
    to_world = m @ np.diag([-1.0, 1.0, -1.0, 1.0])
    projection = _choice(cam, 'projection', path, {'perspective', 'orthographic'})
    sensor = {'near_clip': far_clip * 1e-9, 'far_clip': far_clip}
    if projection == 'perspective':
        fov = float(_get(cam, 'fov_y_deg', path))
        if not 0.0 < fov < 180.0:
            raise BridgeError(f'camera.fov_y_deg = {fov}: must be in (0, 180)')
        sensor.update(type='perspective', fov=fov, fov_axis='y')
    else:
        view_height = float(_get(cam, 'view_height', path))
        if not view_height > 0.0:
            raise BridgeError(f'camera.view_height = {view_height}: must be > 0')
        s = view_height * width / (2.0 * height)
        to_world = to_world @ np.diag([s, s, 1.0, 1.0])
        sensor.update(type='orthographic')
    return sensor, to_world, eye


def _material_props(mat, path, prefix=''):
    _check_keys(mat, 'material', path)
    props = {}
    for key in ('ambient', 'diffuse', 'specular', 'emission'):
        rgba = _numbers(mat, key, path, 4)
        props[prefix + key] = rgba[:3]
        if key == 'diffuse':
            props[prefix + 'alpha'] = rgba[3]
    shininess = float(_get(mat, 'shininess', path))
    if shininess < 0:
        raise BridgeError(f'{path}.shininess = {shininess}: must be >= 0')
    props[prefix + 'shininess'] = shininess
    return props


def _split_vertices(mesh, path, face_normals):
    """One Mitsuba vertex per distinct (position, normal, uv) index triple of a face corner."""
    positions = np.asarray(_get(mesh, 'positions', path), dtype=np.float64).reshape(-1, 3)
    indices = np.asarray(_get(mesh, 'indices', path), dtype=np.int64).reshape(-1, 3)
    normals = np.asarray(_get(mesh, 'normals', path), dtype=np.float64).reshape(-1, 3)
    normal_indices = np.asarray(_get(mesh, 'normal_indices', path), dtype=np.int64).reshape(-1, 3)
    uvs = np.asarray(_get(mesh, 'uvs', path), dtype=np.float64).reshape(-1, 2)
    uv_indices = np.asarray(_get(mesh, 'uv_indices', path), dtype=np.int64).reshape(-1, 3)
    streams = [(indices, positions, 'indices')]
    if not face_normals:
        if normal_indices.shape != indices.shape:
            raise BridgeError(f'{path}.normal_indices: must have one triple per face')
        streams.append((normal_indices, normals, 'normal_indices'))
    has_uvs = uv_indices.size > 0
    if has_uvs:
        if uv_indices.shape != indices.shape:
            raise BridgeError(f'{path}.uv_indices: must be [] or one triple per face')
        streams.append((uv_indices, uvs, 'uv_indices'))
    for idx, data, name in streams:
        if idx.size and (idx.min() < 0 or idx.max() >= len(data)):
            raise BridgeError(f'{path}.{name}: index out of range')
    corners = np.stack([idx.reshape(-1) for idx, _, _ in streams], axis=1)
    unique, inverse = np.unique(corners, axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 3).astype(np.uint32)
    out = {'positions': positions[unique[:, 0]], 'faces': faces}
    if not face_normals:
        out['normals'] = normals[unique[:, 1]]
    if has_uvs:
        out['uvs'] = uvs[unique[:, -1]]
    return out


def _mesh(mi, name, mesh, path, face_normals, bsdf):
    data = _split_vertices(mesh, path, face_normals)
    props = mi.Properties()
    props['face_normals'] = face_normals
    props['bsdf'] = bsdf
    m = mi.Mesh(name, len(data['positions']), len(data['faces']), props,
                has_vertex_normals=not face_normals, has_vertex_texcoords='uvs' in data)
    params = mi.traverse(m)
    params['vertex_positions'] = mi.Float(data['positions'].astype(np.float32).ravel())
    params['faces'] = mi.UInt32(data['faces'].ravel())
    if not face_normals:
        # Given explicitly, so Mitsuba does not recompute smooth normals from the positions.
        params['vertex_normals'] = mi.Float(data['normals'].astype(np.float32).ravel())
    if 'uvs' in data:
        params['vertex_texcoords'] = mi.Float(data['uvs'].astype(np.float32).ravel())
    params.update()
    return m, data['positions']


def _similarity_scale(linear):
    """r if linear = r * (orthogonal matrix) to float32 precision, else None."""
    gram = linear.T @ linear
    r2 = np.trace(gram) / 3.0
    return math.sqrt(r2) if np.allclose(gram, r2 * np.eye(3), rtol=0, atol=1e-6 * r2) else None


def _sphere(m):
    """Mitsuba shape dict for the unit sphere transformed by m (world_from_object)."""
    linear, centre = m[:3, :3], m[:3, 3]
    radius = _similarity_scale(linear)
    if radius is not None:
        return {'type': 'sphere', 'center': centre.tolist(), 'radius': radius}
    # The image of the unit sphere under x -> L x + c is the ellipsoid c + U diag(sigma) (unit
    # sphere) for L = U diag(sigma) V^T (V^T maps the unit sphere onto itself).
    u, sigma, _ = np.linalg.svd(linear)
    if np.linalg.det(u) < 0:
        u[:, 2] = -u[:, 2]                 # a reflection of a sphere is the same sphere
    import mitsuba as mi
    quat = _quaternion_xyzw(u)
    return {'type': 'ellipsoids', 'extent': 1.0,
            'centers': mi.TensorXf(np.array([centre], dtype=np.float32)),
            'scales': mi.TensorXf(np.array([sigma], dtype=np.float32)),
            'quaternions': mi.TensorXf(np.array([quat], dtype=np.float32))}


def _quaternion_xyzw(r):
    """Unit quaternion (x, y, z, w) of the rotation matrix r (Shepperd's method)."""
    t = np.trace(r)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        return [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
    q = [0.0] * 4
    q[i] = s / 4
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    q[3] = (r[k, j] - r[j, k]) / s
    return q


# The unit plane and disk lie in y = 0 with normal +y; Mitsuba's rectangle and disk lie in
# z = 0 with normal +z. This rotation (x, y, z) -> (x, z, -y) maps the latter onto the former
# (+z -> +y) and has determinant +1, so the normal keeps its side.
Z_UP_TO_Y_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)


def unbounded_plane_rectangle(m, eye, window_half_diagonal):
    """to_world of a Mitsuba rectangle standing in for the unbounded plane m * {y = 0}.

    The plane (point p0, unit normal n, by the inverse transpose like refshade's normals) is
    replaced by a square centred at the foot F of the perpendicular from the eye, of half-size
    R = 1e6 * (h + w), h = the eye's distance to the plane, w = the half-diagonal of an
    orthographic view window (0 for perspective). A camera ray leaving from within w of the eye
    that meets the plane at an angle delta below the plane's horizon hits it within
    w + (h + w) / tan(delta) of F, so the square catches every ray with delta > ~1e-6 rad.
    Rays closer to the horizon than that (1/1400 of a pixel of a 512-pixel, 40-degree image)
    miss it and see what lies behind the plane instead: the images differ at most in those
    samples on the horizon row. float32 still resolves the far hit points to 6e-8 relative, and
    the lighting there varies slowly (the normal is constant, point lights are far).
    """
    linear, p0 = m[:3, :3], m[:3, 3]
    n = np.linalg.inv(linear).T @ np.array([0.0, 1.0, 0.0])
    n /= np.linalg.norm(n)
    height = float(np.dot(eye - p0, n))
    foot = eye - height * n
    half = PLANE_HALF_SIZE_PER_EYE_HEIGHT * (abs(height) + window_half_diagonal)
    if half == 0.0:
        half = PLANE_HALF_SIZE_PER_EYE_HEIGHT  # eye in the plane: it is seen edge-on anyway
    # In-plane axes a, b with a x b = n, so the rectangle's +z normal maps onto n.
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    to_world = np.eye(4)
    to_world[:3, 0], to_world[:3, 1], to_world[:3, 2], to_world[:3, 3] = half * a, half * b, n, foot
    corners = [foot + half * (sa * a + sb * b) for sa in (-1, 1) for sb in (-1, 1)]
    return to_world, np.array(corners)


def _disk(m):
    to_world = m @ Z_UP_TO_Y_UP
    # Bounding box corners of the ellipse (for the clip distances).
    corners = [m @ np.array([x, 0.0, z, 1.0]) for x in (-1, 1) for z in (-1, 1)]
    return to_world, np.array([c[:3] for c in corners])


def build_scene(doc, spp, sampler, seed, moments=False):
    """mi.Scene for the resolved scene doc; raises BridgeError for what Mitsuba cannot express.

    moments: gl_direct also returns each sample's squared colour and alpha as AOVs, so the film
    holds the per-pixel mean of the squares (the second moments; see render_moments)."""
    mi = init_mitsuba()
    _check_keys(doc, '', '')
    cam = _get(doc, 'camera', 'scene')
    _check_keys(cam, 'camera', 'camera')
    rend = _get(doc, 'render', 'scene')
    _check_keys(rend, 'render', 'render')

    width, height = int(_get(cam, 'width', 'camera')), int(_get(cam, 'height', 'camera'))
    if width < 1 or height < 1:
        raise BridgeError(f'camera: width and height must be >= 1, got {width} x {height}')
    specular_model = _choice(rend, 'specular', 'render', {'blinn', 'phong'})
    _choice(rend, 'clamp', 'render', {'none'}, unsupported={
        'output': 'Mitsuba renders HDR; render with clamp = "none" and compare unclamped images',
        'lit': 'Mitsuba renders HDR; render with clamp = "none" and compare unclamped images'})
    back_faces = _choice(rend, 'back_faces', 'render', {'one_sided', 'two_sided', 'cull'})
    shadows = _get(rend, 'shadows', 'render')
    if not isinstance(shadows, bool):
        raise BridgeError(f'render.shadows = {shadows!r}: must be true or false')
    global_ambient = _numbers(rend, 'global_ambient', 'render', 4)[:3]
    background = _numbers(rend, 'background', 'render', 4)
    max_depth = rend.get('max_depth', REFSHADE_DEFAULT_MAX_DEPTH)
    if not (isinstance(max_depth, int) and max_depth >= 1):
        raise BridgeError(f'render.max_depth = {max_depth!r}: must be an integer >= 1')
    translucent = False

    eye = np.array(_numbers(cam, 'eye', 'camera', 3))
    shapes, extent_points = {}, [eye]
    projection = cam.get('projection')
    window_half_diagonal = 0.0
    if projection == 'orthographic':
        vh = float(cam.get('view_height', 0.0))
        window_half_diagonal = 0.5 * math.hypot(vh, vh * width / height)

    objects = _get(doc, 'objects', 'scene')
    for k, obj in enumerate(objects):
        path = f'objects[{k}]'
        _check_keys(obj, 'object', path)
        shape = _choice(obj, 'shape', path, {'mesh', 'sphere', 'plane', 'disk'})
        if shape == 'mesh':
            shading = _choice(obj, 'shading', path, {'faceted', 'phong'}, unsupported={
                'flat': 'one colour per triangle, lit at its centroid, is not a Mitsuba shading '
                        'mode',
                'gouraud': 'per-vertex lighting interpolated over the triangle is not a Mitsuba '
                           'shading mode (Mitsuba interpolates normals, i.e. "phong")'})
        else:
            # refshade shades analytic shapes per sample with their exact normal in every mode
            # (src/shade/shading.rs), which is what Mitsuba does; only meshes distinguish the modes.
            shading = _choice(obj, 'shading', path, {'flat', 'faceted', 'gouraud', 'phong'})
        bsdf_props = {'type': 'gl_material', 'specular_model': specular_model,
                      'two_sided': back_faces == 'two_sided', 'eye': eye.tolist()}
        bsdf_props.update(_material_props(_get(obj, 'material', path), f'{path}.material'))
        back = obj.get('back_material')
        if back is not None and back_faces == 'two_sided':
            bsdf_props.update(_material_props(back, f'{path}.back_material', prefix='back_'))
        translucent |= bsdf_props['alpha'] < 1 or bsdf_props.get('back_alpha', 1.0) < 1
        bsdf = mi.load_dict({k2: (mi.ScalarVector3d(v) if isinstance(v, list) else v)
                             for k2, v in bsdf_props.items()})
        m = _matrix(obj, 'world_from_object', path)
        if not np.allclose(m[3], [0, 0, 0, 1]) or abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise BridgeError(f'{path}.world_from_object: must be an invertible affine transform')
        key = f'object_{k}'
        if shape == 'mesh':
            mesh = _get(obj, 'mesh', path)
            _check_keys(mesh, 'mesh', f'{path}.mesh')
            shapes[key], pts = _mesh(mi, str(obj.get('name', key)), mesh, f'{path}.mesh',
                                     shading == 'faceted', bsdf)
            if len(pts):
                extent_points += [pts.min(axis=0), pts.max(axis=0)]
            continue
        if obj.get('mesh') is not None:
            raise BridgeError(f'{path}.mesh: only "mesh" objects carry a mesh')
        if shape == 'sphere':
            d = _sphere(m)
            if d['type'] == 'ellipsoids':
                # Mitsuba's ellipsoid intersection culls hits from inside (it is made for
                # volumetric primitives), so nothing may look at its inner side.
                if np.linalg.norm((np.linalg.inv(m) @ [*eye, 1.0])[:3]) <= 1.0:
                    raise BridgeError(f'{path}: the eye is inside a non-uniformly scaled sphere; '
                                      'Mitsuba\'s ellipsoids shape cannot be seen from inside')
                if bsdf_props['alpha'] < 1 or bsdf_props.get('back_alpha', 1.0) < 1:
                    raise BridgeError(f'{path}: a translucent non-uniformly scaled sphere; '
                                      'Mitsuba\'s ellipsoids shape has no exit hit to composite')
            r = np.sqrt((m[:3, :3] ** 2).sum(axis=1))      # half-extents of the ellipsoid's box
            extent_points += [m[:3, 3] - r, m[:3, 3] + r]
        elif shape == 'disk':
            to_world, pts = _disk(m)
            d = {'type': 'disk', 'to_world': mi.ScalarTransform4f(to_world.tolist())}
            extent_points += list(pts)
        else:
            to_world, pts = unbounded_plane_rectangle(m, eye, window_half_diagonal)
            d = {'type': 'rectangle', 'to_world': mi.ScalarTransform4f(to_world.tolist())}
            extent_points += list(pts)
        d['bsdf'] = bsdf
        shapes[key] = d

    far_clip = 4.0 * max(1.0, max(float(np.linalg.norm(p - eye)) for p in extent_points))
    sensor, to_world, eye = _camera(cam, width, height, far_clip)

    emitters = {}
    for k, light in enumerate(_get(doc, 'lights', 'scene')):
        path = f'lights[{k}]'
        _check_keys(light, 'light', path)
        kind = _choice(light, 'kind', path, {'point', 'spot', 'directional'})
        position = _numbers(light, 'position', path, 4)
        cutoff = float(_get(light, 'spot_cutoff_deg', path))
        if not (0.0 <= cutoff <= 90.0 or cutoff == 180.0):
            raise BridgeError(f'{path}.spot_cutoff_deg = {cutoff}: must be in [0, 90] or 180')
        expected = 'directional' if position[3] == 0 else ('point' if cutoff == 180 else 'spot')
        if kind != expected:
            raise BridgeError(f'{path}.kind = {kind!r} but position w = {position[3]} and '
                              f'spot_cutoff_deg = {cutoff} make it {expected!r}')
        spot_direction = _numbers(light, 'spot_direction', path, 3)
        if cutoff != 180 and np.linalg.norm(spot_direction) == 0:
            raise BridgeError(f'{path}.spot_direction: must not be zero for a spot')
        attenuation = _numbers(light, 'attenuation', path, 3)
        if position[3] != 0 and (min(attenuation) < 0 or max(attenuation) <= 0):
            raise BridgeError(f'{path}.attenuation = {attenuation}: must be >= 0, not all 0')
        emitters[f'light_{k}'] = {
            'type': 'gl_light',
            'position': mi.ScalarVector3d(position[:3]), 'w': position[3],
            'ambient': mi.ScalarVector3d(_numbers(light, 'ambient', path, 4)[:3]),
            'diffuse': mi.ScalarVector3d(_numbers(light, 'diffuse', path, 4)[:3]),
            'specular': mi.ScalarVector3d(_numbers(light, 'specular', path, 4)[:3]),
            'attenuation': mi.ScalarVector3d(attenuation),
            'spot_direction': mi.ScalarVector3d(spot_direction if cutoff != 180 else [0, 0, -1]),
            'spot_cutoff_deg': cutoff,
            'spot_exponent': float(_get(light, 'spot_exponent', path)),
            'far': far_clip,
        }

    if sampler not in SAMPLERS:
        raise BridgeError(f'--sampler {sampler!r}: must be one of {SAMPLERS}')
    if spp < 1:
        raise BridgeError(f'--spp {spp}: must be >= 1')
    if sampler == 'stratified_grid':
        n = math.isqrt(spp)
        if n * n != spp:
            raise BridgeError(f'--spp {spp}: the grid sampler needs a square number of samples')
        sampler_dict = {'type': 'stratified', 'sample_count': spp, 'jitter': False, 'seed': seed}
    else:
        sampler_dict = {'type': 'independent', 'sample_count': spp, 'seed': seed}

    sensor.update({
        'to_world': mi.ScalarTransform4f(to_world.tolist()),
        'film': {'type': 'hdrfilm', 'width': width, 'height': height, 'pixel_format': 'rgba',
                 'component_format': 'float32', 'rfilter': {'type': 'box'}},
        'sampler': sampler_dict,
    })
    integrator = {'type': 'gl_direct',
                  'global_ambient': mi.ScalarVector3d(global_ambient),
                  'background': mi.ScalarVector3d(background[:3]),
                  'background_alpha': background[3], 'shadows': shadows,
                  'back_faces': back_faces, 'translucent': translucent,
                  'max_depth': max_depth, 'moments': moments}
    scene = {'type': 'scene', 'integrator': integrator, 'sensor': sensor}
    scene.update(shapes)
    scene.update(emitters)
    return mi.load_dict(scene)


def default_sampling(doc):
    """(spp, sampler, seed) from the scene's render block."""
    rend = doc.get('render', {})
    spp = int(rend.get('spp', 1))
    name = rend.get('sampler', 'center')
    if name == 'center':
        return 1, 'stratified_grid', int(rend.get('seed', 0))
    return spp, 'stratified_grid' if name == 'grid' else 'independent', int(rend.get('seed', 0))


def render(doc, spp, sampler, seed):
    """Render doc; returns (premultiplied RGBA float32 (H, W, 4), Mitsuba's coverage (H, W))."""
    mi = init_mitsuba()
    scene = build_scene(doc, spp, sampler, seed)
    image = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)
    # Film channels: R, G, B, A (coverage), glA (refshade's alpha, the integrator's AOV).
    rgba = np.concatenate([image[..., :3], image[..., 4:5]], axis=-1)
    return np.ascontiguousarray(rgba), image[..., 3].copy()


def render_moments(doc, spp, sampler, seed):
    """Render doc with the squares as AOVs; returns (mean, mean of squares), each premultiplied
    RGBA float32 (H, W, 4) averaged over the pixel's samples by the box filter."""
    mi = init_mitsuba()
    scene = build_scene(doc, spp, sampler, seed, moments=True)
    image = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)
    # Film channels: R, G, B, A (coverage), glA, sq.R, sq.G, sq.B, sq.A (gl_direct's AOVs).
    mean = np.concatenate([image[..., :3], image[..., 4:5]], axis=-1)
    return np.ascontiguousarray(mean), np.ascontiguousarray(image[..., 5:9])


def write_exr(path, rgba, metadata):
    mi = init_mitsuba()
    bitmap = mi.Bitmap(rgba, mi.Bitmap.PixelFormat.RGBA)
    for key, value in metadata.items():
        bitmap.metadata()[key] = str(value)
    bitmap.write(path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('scene', help='resolved scene JSON (refshade export)')
    parser.add_argument('-o', '--output', required=True, help='output OpenEXR (float32 RGBA)')
    parser.add_argument('--spp', type=int, help='samples per pixel (default: render.spp)')
    parser.add_argument('--sampler', choices=SAMPLERS, help='default: from render.sampler')
    parser.add_argument('--seed', type=int, help='default: render.seed')
    args = parser.parse_args(argv)
    try:
        doc = load_scene(args.scene)
        spp, sampler, seed = default_sampling(doc)
        spp = args.spp if args.spp is not None else spp
        sampler = args.sampler or sampler
        seed = args.seed if args.seed is not None else seed
        start = time.perf_counter()
        rgba, _ = render(doc, spp, sampler, seed)
        seconds = time.perf_counter() - start
        write_exr(args.output, rgba, {
            'refshade_source': doc.get('source', args.scene), 'mitsuba_variant': VARIANT,
            'mitsuba_integrator': 'gl_direct', 'mitsuba_sampler': sampler, 'spp': spp,
            'seed': seed, 'rfilter': 'box'})
    except BridgeError as e:
        print(f'render.py: {args.scene}: {e}', file=sys.stderr)
        return 2
    print(f'{args.output}: {rgba.shape[1]}x{rgba.shape[0]}, {spp} spp {sampler}, seed {seed}, '
          f'{seconds:.3f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
