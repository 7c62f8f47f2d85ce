"""Checks of the Mitsuba bridge (render.py + plugins/) against hand-computed values.

    python3 -m pytest tests/mitsuba          # or: python3 tests/mitsuba/test_bridge.py

Each test writes a small resolved scene (tests/bridge/README.md) in Python, renders it with
render.render() and compares pixels with the README's lighting equation evaluated in numpy
(float64) at the pixel's hit point, found by an independent ray cast: camera rays from
gluLookAt / gluPerspective conventions, analytic ray-plane / sphere / ellipsoid intersection.
Unless said otherwise the grid sampler with one sample puts each pixel's ray through its centre.
"""

import math
import os
import subprocess
import sys
import tempfile
import json

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render as bridge  # noqa: E402

# Tolerances. Mitsuba computes in float32: a value that is a single float32 product (k_d I_d on
# a head-on quad) comes out within 1 ulp (the interpolated normal renormalised in float32 can be
# 1 - 2^-24 long), so 4 ulps.
F32_RTOL = 4 * 2.0 ** -24
# Values lit at a float32 hit point: the point, normal and view vector carry ~1e-7..1e-6
# relative error, which a specular exponent of a few tens amplifies; the worst seen on these
# scenes is 5e-6 (Phong highlight), so 2e-5.
SHADING_RTOL, SHADING_ATOL = 2e-5, 1e-6
# Mitsuba's `ellipsoids` intersects in float32 in the ellipsoid's scaled frame: worst seen 3.4e-5.
ELLIPSOID_RTOL = 1e-4
# Summing n float32 values in another order changes the result by up to ~n/2 ulps.
SUMMATION_RTOL = 16 * 2.0 ** -24
# Pixel rays within this of grazing a silhouette may go either way in float32.
GRAZING = 1e-3

IDENTITY = np.eye(4).ravel().tolist()


# ----------------------------------------------------------------------------------------------
# Scene construction

def look_at(eye, target, up):
    """world_from_camera (row-major, 16 numbers): the inverse of gluLookAt's matrix."""
    eye, target, up = (np.asarray(x, dtype=np.float64) for x in (eye, target, up))
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = s, u, -f, eye
    return m.ravel().tolist()


def camera(eye=(0, 0, 4), target=(0, 0, 0), up=(0, 1, 0), width=16, height=16, fov=40.0,
           ortho_height=None):
    return {'projection': 'orthographic' if ortho_height else 'perspective',
            'eye': list(map(float, eye)), 'target': list(map(float, target)),
            'up': list(map(float, up)), 'fov_y_deg': fov, 'view_height': ortho_height or 2.0,
            'width': width, 'height': height, 'world_from_camera': look_at(eye, target, up)}


def material(ambient=(0, 0, 0), diffuse=(0.8, 0.8, 0.8), specular=(0, 0, 0), emission=(0, 0, 0),
             shininess=0.0, alpha=1.0):
    return {'ambient': [*ambient, 1.0], 'diffuse': [*diffuse, alpha],
            'specular': [*specular, 1.0], 'emission': [*emission, 1.0],
            'shininess': float(shininess)}


def light(position, ambient=(0, 0, 0), diffuse=(1, 1, 1), specular=(1, 1, 1),
          attenuation=(1, 0, 0), spot_direction=(0, 0, -1), cutoff=180.0, exponent=0.0):
    kind = 'directional' if position[3] == 0 else ('point' if cutoff == 180 else 'spot')
    return {'kind': kind, 'position': list(map(float, position)),
            'ambient': [*ambient, 1.0], 'diffuse': [*diffuse, 1.0],
            'specular': [*specular, 1.0], 'attenuation': list(map(float, attenuation)),
            'spot_direction': list(map(float, spot_direction)), 'spot_cutoff_deg': float(cutoff),
            'spot_exponent': float(exponent)}


def mesh_object(positions, indices, normals=None, normal_indices=None, mat=None,
                shading='phong', name='mesh', back=None):
    positions = [list(map(float, p)) for p in positions]
    if normals is None:                                   # the face normal at every corner
        p = np.array(positions)
        normals, normal_indices = [], []
        for a, b, c in indices:
            n = np.cross(p[b] - p[a], p[c] - p[a])
            normals.append((n / np.linalg.norm(n)).tolist())
            k = len(normals) - 1
            normal_indices.append([k, k, k])
    return {'name': name, 'id': 0, 'shape': 'mesh', 'shading': shading,
            'material': mat or material(), 'back_material': back,
            'world_from_object': IDENTITY,
            'mesh': {'positions': positions, 'indices': [list(t) for t in indices],
                     'normals': [list(map(float, n)) for n in normals],
                     'normal_indices': [list(t) for t in normal_indices],
                     'uvs': [], 'uv_indices': []}}


def quad(z=0.0, half=3.0, mat=None, flip=False, **kw):
    """Square |x|, |y| <= half in the plane z, facing +z (or -z when flip)."""
    p = [(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)]
    faces = [(0, 1, 2), (0, 2, 3)] if not flip else [(0, 2, 1), (0, 3, 2)]
    return mesh_object(p, faces, mat=mat, **kw)


def analytic(shape, world_from_object, mat=None, name=None, shading='phong'):
    m = np.asarray(world_from_object, dtype=np.float64).reshape(4, 4)
    return {'name': name or shape, 'id': 0, 'shape': shape, 'shading': shading,
            'material': mat or material(), 'back_material': None,
            'world_from_object': m.ravel().tolist()}


def scene(cam, lights, objects, specular='blinn', shadows=False, back_faces='one_sided',
          global_ambient=(0, 0, 0), background=(0, 0, 0, 0), clamp='none'):
    return {'format': 'refshade-resolved-scene', 'version': 1, 'source': 'test_bridge.py',
            'camera': cam,
            'render': {'spp': 1, 'sampler': 'center', 'specular': specular, 'shadows': shadows,
                       'clamp': clamp, 'back_faces': back_faces,
                       'global_ambient': [*global_ambient, 1.0],
                       'background': list(map(float, background)), 'seed': 0},
            'lights': lights, 'objects': objects}


def render(doc, spp=1, sampler='stratified_grid', seed=0):
    return bridge.render(doc, spp, sampler, seed)[0]


# ----------------------------------------------------------------------------------------------
# The independent reference: camera rays, intersections, the README's equation

def pixel_rays(cam, offsets=((0.5, 0.5),)):
    """(origins, directions), each (H, W, S, 3), for film positions (i + a, j + b), row 0 on top."""
    w, h = cam['width'], cam['height']
    m = np.array(cam['world_from_camera']).reshape(4, 4)
    off = np.asarray(offsets, dtype=np.float64)
    i = np.arange(w)[None, :, None] + off[None, None, :, 0]
    j = np.arange(h)[:, None, None] + off[None, None, :, 1]
    x_ndc = 2.0 * i / w - 1.0 + 0.0 * j
    y_ndc = 1.0 - 2.0 * j / h + 0.0 * i
    if cam['projection'] == 'perspective':
        t = math.tan(math.radians(cam['fov_y_deg']) / 2)
        d_cam = np.stack([x_ndc * t * w / h, y_ndc * t, -np.ones_like(x_ndc)], axis=-1)
        o_cam = np.zeros_like(d_cam)
    else:
        half_h = cam['view_height'] / 2
        o_cam = np.stack([x_ndc * half_h * w / h, y_ndc * half_h, np.zeros_like(x_ndc)], axis=-1)
        d_cam = np.zeros_like(o_cam)
        d_cam[..., 2] = -1.0
    d = d_cam @ m[:3, :3].T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return o_cam @ m[:3, :3].T + m[:3, 3], d


def unit(x):
    """x / |x| along the last axis; 0 where x = 0 (pixels that miss, where p = o)."""
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    return np.divide(x, norm, out=np.zeros_like(x), where=norm > 0)


def hit_plane(o, d, point, normal):
    n = np.asarray(normal, dtype=np.float64)
    t = np.einsum('...k,k->...', np.asarray(point) - o, n) / np.einsum('...k,k->...', d, n)
    return np.where(t > 0, t, np.inf)


def hit_unit_sphere(o, d, m):
    """t and world normal for the unit sphere transformed by m (4x4); inf where missed."""
    inv = np.linalg.inv(m)
    o_obj = o @ inv[:3, :3].T + inv[:3, 3]
    d_obj = d @ inv[:3, :3].T
    a = np.einsum('...k,...k', d_obj, d_obj)
    b = np.einsum('...k,...k', o_obj, d_obj)
    c = np.einsum('...k,...k', o_obj, o_obj) - 1.0
    disc = b * b - a * c
    t = (-b - np.sqrt(np.maximum(disc, 0))) / a
    t = np.where((disc > 0) & (t > 0), t, np.inf)
    p_obj = o_obj + np.where(np.isfinite(t), t, 0)[..., None] * d_obj
    n = p_obj @ inv[:3, :3]                        # inverse transpose applied to the normal
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    margin = np.abs(disc) / a                      # how far from grazing, in object units^2
    return t, n, margin


def gl_colour(doc, p, n, v, mat):
    """The README's equation (float64) at points p with unit normals n and unit view vectors v."""
    rend = doc['render']
    ka, kd, ks, e = (np.array(mat[k][:3]) for k in ('ambient', 'diffuse', 'specular', 'emission'))
    colour = e + np.array(rend['global_ambient'][:3]) * ka + 0.0 * p
    for li in doc['lights']:
        pos = np.array(li['position'])
        if pos[3] == 0:
            l = np.broadcast_to(pos[:3] / np.linalg.norm(pos[:3]), p.shape)
            att = np.ones(p.shape[:-1])
        else:
            to_light = pos[:3] / pos[3] - p
            dist = np.linalg.norm(to_light, axis=-1)
            l = to_light / dist[..., None]
            a, b, c = li['attenuation']
            att = 1.0 / (a + b * dist + c * dist ** 2)
        spot = np.ones(p.shape[:-1])
        if li['spot_cutoff_deg'] != 180:
            s = np.array(li['spot_direction']) / np.linalg.norm(li['spot_direction'])
            cos_phi = np.einsum('...k,k', -l, s)
            spot = np.where(cos_phi >= math.cos(math.radians(li['spot_cutoff_deg'])),
                            np.maximum(cos_phi, 0) ** li['spot_exponent'], 0.0)
        n_dot_l = np.einsum('...k,...k', n, l)
        if rend['specular'] == 'blinn':
            h = l + v
            h /= np.linalg.norm(h, axis=-1, keepdims=True)
            base = np.maximum(np.einsum('...k,...k', n, h), 0)
        else:
            r = 2 * n_dot_l[..., None] * n - l
            base = np.maximum(np.einsum('...k,...k', r, v), 0)
        s_term = np.ones_like(base) if mat['shininess'] == 0 else base ** mat['shininess']
        f = (n_dot_l > 0).astype(np.float64)
        ia, id_, is_ = (np.array(li[k][:3]) for k in ('ambient', 'diffuse', 'specular'))
        colour = colour + (att * spot)[..., None] * (
            ka * ia + kd * id_ * np.maximum(n_dot_l, 0)[..., None]
            + (f * s_term)[..., None] * ks * is_)
    return colour


def assert_close(actual, expected, rtol=SHADING_RTOL, atol=SHADING_ATOL, what=''):
    actual, expected = np.asarray(actual, dtype=np.float64), np.asarray(expected)
    err = np.abs(actual - expected) - (atol + rtol * np.abs(expected))
    if err.max() > 0:
        k = np.unravel_index(np.argmax(err), err.shape)
        raise AssertionError(f'{what}: worst at {k}: got {actual[k]!r}, expected {expected[k]!r}'
                             f' ({(err > 0).sum()} values out of tolerance)')


# ----------------------------------------------------------------------------------------------
# Radiometry

KD, ID = (0.8, 0.6, 0.4), (0.7, 0.5, 0.3)


def test_directional_head_on_diffuse_is_kd_times_id():
    doc = scene(camera(), [light((0, 0, 1, 0), diffuse=ID, specular=(0, 0, 0))],
                [quad(mat=material(ambient=(0.3, 0.3, 0.3), diffuse=KD, specular=(1, 1, 1),
                                   shininess=10))])
    img = render(doc)
    expected = np.float32(KD) * np.float32(ID)                  # n.l = 1 exactly
    assert_close(img[..., :3], np.broadcast_to(expected, img[..., :3].shape), rtol=F32_RTOL,
                 atol=0, what='k_d I_d')
    assert np.all(img[..., 3] == 1.0)


def test_point_light_inverse_square_at_distance_two():
    cam = camera(width=15, height=15)                           # odd: the centre ray is the axis
    doc = scene(cam, [light((0, 0, 2, 1), diffuse=ID, attenuation=(0, 0, 1))],
                [quad(mat=material(diffuse=KD))])
    img = render(doc)
    assert_close(img[7, 7, :3], np.array(KD) * np.array(ID) / 4, rtol=F32_RTOL * 4, atol=0,
                 what='centre pixel k_d I_d / 4')
    o, d = pixel_rays(cam)
    p = o[:, :, 0] + hit_plane(o, d, (0, 0, 0), (0, 0, 1))[:, :, 0, None] * d[:, :, 0]
    to_light = np.array([0, 0, 2.0]) - p
    dist = np.linalg.norm(to_light, axis=-1)
    cos = to_light[..., 2] / dist
    expected = np.array(KD) * np.array(ID) * (cos / dist ** 2)[..., None]
    assert_close(img[..., :3], expected, rtol=1e-5, what='k_d I_d cos / d^2')


def test_mitsuba_builtin_diffuse_under_pi_times_intensity_matches():
    """Mitsuba's own diffuse BSDF and point light of intensity pi I give GL's k_d I cos / d^2:
    the radiometric convention gl_material/gl_light replace, checked with the same camera."""
    mi = bridge.init_mitsuba()
    cam = camera(width=15, height=15)
    doc = scene(cam, [light((0, 0, 2, 1), diffuse=ID, attenuation=(0, 0, 1))],
                [quad(mat=material(diffuse=KD))])
    ours = render(doc)
    builtin = mi.load_dict({
        'type': 'scene', 'integrator': {'type': 'direct'},
        'sensor': {'type': 'perspective', 'fov': 40.0, 'fov_axis': 'y',
                   'to_world': mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 15, 'height': 15, 'pixel_format': 'rgb',
                            'component_format': 'float32', 'rfilter': {'type': 'box'}},
                   'sampler': {'type': 'stratified', 'sample_count': 1, 'jitter': False}},
        'quad': {'type': 'rectangle', 'to_world': mi.ScalarTransform4f().scale([3, 3, 1]),
                 'bsdf': {'type': 'diffuse', 'reflectance': {'type': 'rgb', 'value': list(KD)}}},
        'light': {'type': 'point', 'position': [0, 0, 2],
                  'intensity': {'type': 'rgb', 'value': [math.pi * x for x in ID]}},
    })
    theirs = np.array(mi.render(builtin, spp=1))
    assert_close(ours[..., :3], theirs, rtol=1e-5, atol=0, what='gl_* vs built-in diffuse/point')


# ----------------------------------------------------------------------------------------------
# Specular terms, on an analytic sphere

def _sphere_scene(specular):
    cam = camera(eye=(0, 0, 4), width=24, height=20)
    mat = material(ambient=(0.1, 0.2, 0.3), diffuse=(0.5, 0.4, 0.3), specular=(0.9, 0.8, 0.7),
                   emission=(0.01, 0.02, 0.03), shininess=37.0)
    lights = [light((2, 3, 4, 1), ambient=(0.1, 0.1, 0.1), diffuse=(0.9, 0.9, 0.8),
                    specular=(1.0, 0.6, 0.3), attenuation=(1, 0.1, 0.02)),
              light((-1, 0.5, 1, 0), diffuse=(0.2, 0.3, 0.4), specular=(0.2, 0.3, 0.4))]
    sphere = analytic('sphere', np.eye(4), mat=mat)
    return scene(cam, lights, [sphere], specular=specular, global_ambient=(0.2, 0.2, 0.2)), mat


def _check_sphere_against_formula(specular):
    doc, mat = _sphere_scene(specular)
    img = render(doc)
    o, d = pixel_rays(doc['camera'])
    o, d = o[:, :, 0], d[:, :, 0]
    t, n, margin = hit_unit_sphere(o, d, np.eye(4))
    hit = np.isfinite(t) & (margin > GRAZING)
    p = o + np.where(np.isfinite(t), t, 0)[..., None] * d
    v = unit(o - p)
    expected = gl_colour(doc, p, n, v, mat)
    assert hit.sum() > 100
    assert_close(img[hit][:, :3], expected[hit], what=f'{specular} on the sphere')
    # The chosen pixel: the one with the brightest specular highlight of the first light.
    r = 2 * np.einsum('...k,...k', n, v)[..., None] * n - v
    l = np.array([2, 3, 4.0]) - p
    l /= np.linalg.norm(l, axis=-1, keepdims=True)
    closeness = np.where(hit, np.einsum('...k,...k', r, l), -2)
    j, i = np.unravel_index(np.argmax(closeness), closeness.shape)
    assert_close(img[j, i, :3], expected[j, i], what=f'{specular} highlight pixel ({i}, {j})')
    assert np.all(img[~np.isfinite(t) & (margin > GRAZING)] == 0)


def test_blinn_specular_matches_formula():
    _check_sphere_against_formula('blinn')


def test_phong_specular_matches_formula():
    _check_sphere_against_formula('phong')


def test_no_specular_from_a_light_behind_the_surface():
    # Blinn with the light just behind the quad and the eye grazing: n.h > 0, but f = 0.
    cam = camera(eye=(0, -3, 0.5), target=(0, 0, 0), width=8, height=8)
    lights = [light((0, 3, -0.05, 1), diffuse=(0, 0, 0))]
    doc = scene(cam, lights, [quad(mat=material(specular=(1, 1, 1), shininess=1))])
    img = render(doc)
    assert np.all(img[..., :3] == 0) and img[..., 3].sum() > 0


# ----------------------------------------------------------------------------------------------
# Spot lights, attenuation, ambient terms

def _top_down(width=33):
    return camera(eye=(0, 0, 5), width=width, height=width, ortho_height=4.0)


def test_spot_inside_and_outside_its_cutoff():
    mat = material(ambient=(0.5, 0.5, 0.5), diffuse=(0.6, 0.7, 0.8), specular=(0.3, 0.3, 0.3),
                   emission=(0.05, 0, 0), shininess=5)
    spot = light((0, 0, 2, 1), ambient=(0.2, 0.2, 0.2), diffuse=(1, 0.9, 0.8),
                 attenuation=(0.5, 0.25, 0.125), spot_direction=(0, 0, -1), cutoff=30.0,
                 exponent=8.0)
    doc = scene(_top_down(), [spot], [quad(mat=mat)], global_ambient=(0.1, 0.1, 0.1))
    img = render(doc)
    o, d = pixel_rays(doc['camera'])
    p = o[:, :, 0] + hit_plane(o, d, (0, 0, 0), (0, 0, 1))[:, :, 0, None] * d[:, :, 0]
    radius = np.hypot(p[..., 0], p[..., 1])
    edge = 2 * math.tan(math.radians(30))                      # the cone meets z = 0 here
    inside, outside = radius < edge - 1e-3, radius > edge + 1e-3
    n = np.broadcast_to([0, 0, 1.0], p.shape)
    v = np.array([0, 0, 5.0]) - p                              # toward the eye (README)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    expected = gl_colour(doc, p, n, v, mat)
    assert inside.sum() > 50 and outside.sum() > 50
    assert_close(img[..., :3], expected, what='spot')
    # Outside the cone the light contributes nothing, not even its ambient term.
    unlit = np.array([0.05, 0, 0]) + 0.1 * np.array([0.5, 0.5, 0.5])
    assert_close(img[outside][:, :3], np.broadcast_to(unlit, (outside.sum(), 3)),
                 rtol=F32_RTOL, atol=0, what='outside the cutoff')


def test_spot_cutoff_is_inclusive():
    # cutoff 0: cos(cutoff) = 1, so only the point on the axis, where cos_phi = 1 exactly, is
    # lit (cos_phi >= cos(cutoff)); the centre pixel of the odd top-down image sees that point.
    spot = light((0, 0, 2, 1), ambient=(1, 1, 1), diffuse=(0, 0, 0), specular=(0, 0, 0),
                 spot_direction=(0, 0, -1), cutoff=0.0, exponent=3.0)
    doc = scene(_top_down(9), [spot], [quad(mat=material(ambient=(0.25, 0.5, 1.0)))])
    img = render(doc)
    assert_close(img[4, 4, :3], [0.25, 0.5, 1.0], rtol=F32_RTOL, atol=0, what='on the axis')
    img[4, 4] = 0
    assert np.all(img[..., :3] == 0), 'off the axis'


def test_ambient_terms_and_emission():
    mat = material(ambient=(0.3, 0.5, 0.7), diffuse=(0, 0, 0), emission=(0.05, 0.1, 0.15))
    lights = [light((1, 1, 2, 1), ambient=(0.2, 0.3, 0.4), diffuse=(0, 0, 0), specular=(0, 0, 0),
                    attenuation=(1, 0.5, 0.25)),
              light((0, 1, 1, 0), ambient=(0.1, 0.1, 0.1), diffuse=(0, 0, 0), specular=(0, 0, 0))]
    doc = scene(_top_down(17), lights, [quad(mat=mat)], global_ambient=(0.2, 0.2, 0.2))
    img = render(doc)
    o, d = pixel_rays(doc['camera'])
    p = o[:, :, 0] + hit_plane(o, d, (0, 0, 0), (0, 0, 1))[:, :, 0, None] * d[:, :, 0]
    dist = np.linalg.norm(np.array([1, 1, 2.0]) - p, axis=-1)
    att = 1 / (1 + 0.5 * dist + 0.25 * dist ** 2)
    ka = np.array([0.3, 0.5, 0.7])
    expected = (np.array([0.05, 0.1, 0.15]) + 0.2 * ka + att[..., None] * ka * [0.2, 0.3, 0.4]
                + ka * 0.1)
    assert_close(img[..., :3], expected, rtol=1e-5, what='e + a_g k_a + sum att k_a I_a')


# ----------------------------------------------------------------------------------------------
# Camera, pixels, sampler

def _mask_matches_intersection(doc, m, what):
    img = render(doc)
    o, d = pixel_rays(doc['camera'])
    t, _, margin = hit_unit_sphere(o[:, :, 0], d[:, :, 0], m)
    sure = margin > GRAZING
    assert np.isfinite(t).sum() > 4, what
    expected = np.isfinite(t).astype(np.float32)
    assert np.array_equal(img[..., 3][sure], expected[sure]), what
    return img


def test_camera_off_centre_object_lands_where_glu_projects_it():
    # A small sphere right of and above the target, in a wide image: its pixels must be those
    # whose centre rays hit it, i.e. in the upper right, with the vertical fov spanning the
    # height (fov_axis 'y').
    m = np.eye(4)
    m[:3, :3] *= 0.35
    m[:3, 3] = [1.2, 0.6, 0.0]
    for up, cam_kw in (((0, 1, 0), {}), ((1, 1, 0), {}), ((0, 1, 0), {'ortho_height': 3.0})):
        cam = camera(eye=(0.3, 0.2, 5), target=(0, 0, 0), up=up, width=40, height=24, **cam_kw)
        doc = scene(cam, [], [analytic('sphere', m)])
        img = _mask_matches_intersection(doc, m, f'up {up} {cam_kw}')
        if up == (0, 1, 0):
            rows, cols = np.nonzero(img[..., 3] > 0)
            assert cols.mean() > 20 and rows.mean() < 12, 'right of centre and above it'
            # gluProject of the centre, for the perspective camera
            if not cam_kw:
                view = np.linalg.inv(np.array(cam['world_from_camera']).reshape(4, 4))
                c = view @ [1.2, 0.6, 0.0, 1.0]
                t = math.tan(math.radians(cam['fov_y_deg']) / 2)
                x_win = (c[0] / (-c[2] * t * 40 / 24) + 1) / 2 * 40
                y_win = (c[1] / (-c[2] * t) + 1) / 2 * 24
                weights = img[..., 3]
                jj, ii = np.mgrid[0:24, 0:40]
                cx = (weights * (ii + 0.5)).sum() / weights.sum()
                cy = (weights * (24 - (jj + 0.5))).sum() / weights.sum()   # row 0 is the top
                assert abs(cx - x_win) < 0.6 and abs(cy - y_win) < 0.6, (cx, x_win, cy, y_win)


def test_orthographic_scaling_and_pixel_footprints():
    # 8 x 4 pixels, view height 4: one world unit per pixel, x in [-4, 4], y in [-2, 2].
    # A quad over x >= -1.2, y >= 0.3, sampled on a 4 x 4 grid per pixel at (k + 1/2) / 4:
    # column 2 (x in [-2, -1)) has 1 of 4 sample columns inside (x = -1.125), row 1 (y in
    # [0, 1)) has 3 of 4 sample rows inside (y = 0.875, 0.625, 0.375).
    cam = camera(eye=(0, 0, 5), width=8, height=4, ortho_height=4.0)
    p = [(-1.2, 0.3, 0), (10, 0.3, 0), (10, 10, 0), (-1.2, 10, 0)]
    doc = scene(cam, [], [mesh_object(p, [(0, 1, 2), (0, 2, 3)])])
    rgba, coverage = bridge.render(doc, 16, 'stratified_grid', 0)
    col = np.array([0, 0, 0.25, 1, 1, 1, 1, 1])
    row = np.array([1, 0.75, 0, 0])
    expected = row[:, None] * col[None, :]
    assert np.array_equal(rgba[..., 3], expected), rgba[..., 3]
    assert np.array_equal(coverage, expected), 'opaque material: alpha = coverage'


def _right_half(z, mat, name):
    p = [(0, -10, z), (10, -10, z), (10, 10, z), (0, 10, z)]      # x >= 0: columns 4..7
    return mesh_object(p, [(0, 1, 2), (0, 2, 3)], mat=mat, name=name)


def test_premultiplied_compositing_over_the_background():
    # refshade (src/render/integrator.rs): a surface of colour c, alpha a adds T a c and leaves
    # T (1 - a); the background adds T b_a b_rgb; alpha = 1 - T + T b_a.
    cam = camera(eye=(0, 0, 5), width=8, height=4, ortho_height=4.0)
    bg = np.array([0.1, 0.2, 0.3])
    e = np.array([0.4, 0.2, 0.8])
    obj = _right_half(0, material(diffuse=(0, 0, 0), emission=e, alpha=0.25), 'glass')
    doc = scene(cam, [], [obj], background=(*bg, 0.5))
    rgba, coverage = bridge.render(doc, 4, 'stratified_grid', 0)
    assert_close(rgba[:, :4], np.broadcast_to([*(0.5 * bg), 0.5], (4, 4, 4)), rtol=F32_RTOL,
                 atol=0, what='miss: b_a b_rgb, alpha b_a')
    assert_close(rgba[:, 4:], np.broadcast_to([*(0.25 * e + 0.75 * 0.5 * bg), 0.625], (4, 4, 4)),
                 rtol=F32_RTOL, atol=0, what='one translucent surface over the background')
    assert np.all(coverage[:, :4] == 0) and np.all(coverage[:, 4:] == 1)


def test_compositing_through_layers_stops_at_max_depth():
    cam = camera(eye=(0, 0, 5), width=8, height=4, ortho_height=4.0)
    layers = [_right_half(1, material(diffuse=(0, 0, 0), emission=(1, 0, 0), alpha=0.5), 'a'),
              _right_half(0, material(diffuse=(0, 0, 0), emission=(0, 1, 0), alpha=0.5), 'b'),
              _right_half(-1, material(diffuse=(0, 0, 0), emission=(0, 0, 1)), 'wall')]
    doc = scene(cam, [], layers, background=(1, 1, 1, 1))
    img = render(doc)
    assert_close(img[0, 6], [0.5, 0.25, 0.25, 1.0], rtol=F32_RTOL, atol=0, what='three layers')
    doc['render']['max_depth'] = 2                  # the wall is not reached: T = 1/4 remains
    img = render(doc)
    assert_close(img[0, 6], [0.75, 0.5, 0.25, 1.0], rtol=F32_RTOL, atol=0, what='max_depth 2')


def test_grid_sampler_is_the_same_for_every_seed():
    # The seed only permutes the order in which a pixel's 16 grid points are drawn, so two
    # seeds sum the same values in another order: equal to float32 summation rounding. The
    # same seed twice is bit-identical.
    doc, _ = _sphere_scene('blinn')
    a = render(doc, spp=16, seed=0)
    b = render(doc, spp=16, seed=12345)
    assert np.array_equal(a, render(doc, spp=16, seed=0))
    assert_close(b, a, rtol=SUMMATION_RTOL, atol=0, what='grid sampler, seeds 0 and 12345')
    c = render(doc, spp=16, sampler='independent', seed=0)
    e = render(doc, spp=16, sampler='independent', seed=1)
    assert not np.array_equal(c, e), 'independent sampler: seeds must matter'
    assert np.abs(c - a).mean() < 0.01, 'both estimate the same pixel means'


def test_grid_sampler_average_matches_reference_at_sub_pixel_positions():
    doc, mat = _sphere_scene('phong')
    offsets = [((k + 0.5) / 3, (l + 0.5) / 3) for k in range(3) for l in range(3)]
    img = render(doc, spp=9)
    o, d = pixel_rays(doc['camera'], offsets)
    t, n, margin = hit_unit_sphere(o, d, np.eye(4))
    p = o + np.where(np.isfinite(t), t, 0)[..., None] * d
    v = unit(o - p)
    colour = np.where(np.isfinite(t)[..., None], gl_colour(doc, p, n, v, mat), 0.0)
    sure = (margin > GRAZING).all(axis=-1)
    assert_close(img[sure][:, :3], colour.mean(axis=2)[sure], what='3 x 3 grid mean')


# ----------------------------------------------------------------------------------------------
# Normals and shapes

def test_phong_uses_the_json_vertex_normals_and_faceted_the_face_normal():
    # One triangle in z = 0 whose vertex normals lean outward; lit by a directional light.
    p = [(-3, -3, 0), (3, -3, 0), (0, 3, 0)]
    normals = [(-0.6, -0.3, 1), (0.6, -0.3, 1), (0, 0.6, 1)]
    normals = [tuple(np.array(x) / np.linalg.norm(x)) for x in normals]
    mat = material(diffuse=(1, 1, 1), specular=(0.5, 0.5, 0.5), shininess=12)
    lights = [light((0.3, 0.2, 1, 0))]
    cam = _top_down(21)
    for shading in ('phong', 'faceted'):
        obj = mesh_object(p, [(0, 1, 2)], normals, [(0, 1, 2)], mat=mat, shading=shading)
        doc = scene(cam, lights, [obj])
        img = render(doc)
        o, d = pixel_rays(cam)
        q = o[:, :, 0] + hit_plane(o, d, (0, 0, 0), (0, 0, 1))[:, :, 0, None] * d[:, :, 0]
        # barycentric weights of q
        a, b, c = (np.array(x, dtype=np.float64) for x in p)
        area = np.cross(b - a, c - a)[2]
        w1 = np.cross(q - a, c - a)[..., 2] / area
        w2 = np.cross(b - a, q - a)[..., 2] / area
        w0 = 1 - w1 - w2
        inside = (w0 > 1e-3) & (w1 > 1e-3) & (w2 > 1e-3)
        if shading == 'phong':
            n = w0[..., None] * normals[0] + w1[..., None] * normals[1] + w2[..., None] * normals[2]
            n /= np.linalg.norm(n, axis=-1, keepdims=True)
        else:
            n = np.broadcast_to([0, 0, 1.0], q.shape)
        v = np.array(cam['eye']) - q
        v /= np.linalg.norm(v, axis=-1, keepdims=True)
        expected = gl_colour(doc, q, n, v, mat)
        assert inside.sum() > 50
        assert_close(img[inside][:, :3], expected[inside], what=shading)


def test_non_uniformly_scaled_sphere_is_an_exact_ellipsoid():
    angle = math.radians(30)
    rot = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0],
                    [0, 0, 1]])
    m = np.eye(4)
    tilt = np.array([[1, 0, 0], [0, math.cos(0.7), -math.sin(0.7)], [0, math.sin(0.7), math.cos(0.7)]])
    m[:3, :3] = rot @ np.diag([1.5, 0.6, 0.9]) @ tilt          # rotate, scale, rotate
    m[:3, 3] = [0.2, -0.1, 0.3]
    mat = material(ambient=(0.1, 0.1, 0.1), diffuse=(0.6, 0.5, 0.4), specular=(0.5, 0.5, 0.5),
                   shininess=20)
    cam = camera(eye=(0.5, 1.0, 5), width=32, height=24)
    doc = scene(cam, [light((3, 2, 5, 1))], [analytic('sphere', m, mat=mat)],
                global_ambient=(0.1, 0.1, 0.1))
    img = render(doc)
    o, d = pixel_rays(cam)
    o, d = o[:, :, 0], d[:, :, 0]
    t, n, margin = hit_unit_sphere(o, d, m)
    sure = margin > GRAZING
    assert np.array_equal(img[..., 3][sure], np.isfinite(t)[sure].astype(np.float32))
    hit = np.isfinite(t) & sure
    p = o + np.where(np.isfinite(t), t, 0)[..., None] * d
    v = unit(o - p)
    assert_close(img[hit][:, :3], gl_colour(doc, p, n, v, mat)[hit], rtol=ELLIPSOID_RTOL,
                 what='ellipsoid')


def test_unbounded_plane_to_the_horizon():
    # Plane y = 0 seen from (0, 1, 0) looking slightly down: pixel rays more than 1e-3 below
    # the horizon hit it at distances up to 1000 and must match the formula; rays above it see
    # the background.
    cam = camera(eye=(0, 1, 0), target=(0, 0.55, -3), width=16, height=16, fov=50.0)
    mat = material(ambient=(0.2, 0.2, 0.2), diffuse=(0.5, 0.6, 0.7), specular=(0.4, 0.4, 0.4),
                   shininess=8)
    lights = [light((0, 1, 0.3, 0)), light((1, 2, -3, 1), attenuation=(0, 0, 1))]
    doc = scene(cam, lights, [analytic('plane', np.eye(4), mat=mat)],
                global_ambient=(0.1, 0.1, 0.1), background=(0.0, 0.0, 0.25, 1.0))
    img = render(doc)
    o, d = pixel_rays(cam)
    o, d = o[:, :, 0], d[:, :, 0]
    t = hit_plane(o[..., None, :], d[..., None, :], (0, 0, 0), (0, 1, 0))[..., 0]
    hit = np.isfinite(t) & (d[..., 1] < -1e-3)
    sky = d[..., 1] > 1e-3
    assert hit.sum() > 30 and sky.sum() > 30
    p = o + np.where(hit, t, 0)[..., None] * d
    v = unit(o - p)
    n = np.broadcast_to([0, 1.0, 0], p.shape)
    assert_close(img[hit][:, :3], gl_colour(doc, p, n, v, mat)[hit], what='plane')
    assert np.all(img[sky] == np.float32([0, 0, 0.25, 1]))


def test_disk_with_non_uniform_scale():
    # The unit disk (y = 0, normal +y) scaled to an ellipse with semi-axes 2 (x) and 0.5 (z),
    # lifted to y = 0.5, seen from above: pixel centres inside the ellipse are covered.
    m = np.diag([2.0, 1.0, 0.5, 1.0])
    m[1, 3] = 0.5
    cam = camera(eye=(0, 5, 0), target=(0, 0, 0), up=(0, 0, -1), width=24, height=12,
                 ortho_height=3.0)
    doc = scene(cam, [light((0, 1, 0, 0), diffuse=(0.5, 0.5, 0.5))],
                [analytic('disk', m, mat=material(diffuse=(1, 1, 1)))])
    img = render(doc)
    o, d = pixel_rays(cam)
    q = o[:, :, 0] + hit_plane(o, d, (0, 0.5, 0), (0, 1, 0))[:, :, 0, None] * d[:, :, 0]
    r = (q[..., 0] / 2) ** 2 + (q[..., 2] / 0.5) ** 2
    sure = np.abs(r - 1) > 1e-3
    assert np.array_equal(img[..., 3][sure], (r < 1)[sure].astype(np.float32))
    assert_close(img[r < 1][:, :3], np.full(((r < 1).sum(), 3), 0.5), rtol=F32_RTOL, atol=0,
                 what='disk, lit head-on')


# ----------------------------------------------------------------------------------------------
# Shadows and back faces

def test_shadow_rays_keep_only_the_ambient_term():
    mat = material(ambient=(0.4, 0.4, 0.4), diffuse=(0.5, 0.5, 0.5))
    m = np.eye(4)
    m[:3, :3] *= 0.5
    m[:3, 3] = [0, 0, 1.0]                                     # between the light and the quad
    occluder = analytic('sphere', m, mat=material(diffuse=(0, 0, 0)))
    lights = [light((0, 0, 3, 1), ambient=(0.5, 0.5, 0.5), attenuation=(0, 0, 1))]
    cam = camera(eye=(0, -0.5, 6), width=21, height=21)
    for shadows in (False, True):
        doc = scene(cam, lights, [quad(mat=mat), occluder], shadows=shadows)
        img = render(doc)
        # The quad's pixel at the image centre-bottom sees (0, y<0, 0) past the sphere; pick
        # quad pixels whose centre ray misses the sphere but whose light ray is blocked.
        o, d = pixel_rays(cam)
        o, d = o[:, :, 0], d[:, :, 0]
        t_s, _, margin_s = hit_unit_sphere(o, d, m)
        q = o + hit_plane(o[..., None, :], d[..., None, :], (0, 0, 0), (0, 0, 1))[..., 0, None] * d
        to_light = np.array([0, 0, 3.0]) - q
        dist = np.linalg.norm(to_light, axis=-1)
        lt, _, margin_l = hit_unit_sphere(q, to_light / dist[..., None], m)
        visible = ~np.isfinite(t_s) & (margin_s > GRAZING)
        blocked = visible & np.isfinite(lt) & (margin_l > GRAZING)
        lit = visible & ~np.isfinite(lt) & (margin_l > GRAZING)
        assert blocked.sum() > 10 and lit.sum() > 10
        ambient = 0.4 * 0.5 / dist ** 2
        full = ambient + 0.5 * (to_light[..., 2] / dist) / dist ** 2
        assert_close(img[lit][:, 0], full[lit], what='lit')
        assert_close(img[blocked][:, 0], (ambient if shadows else full)[blocked],
                     what=f'shadows = {shadows}')


def test_facing_follows_the_ray_not_the_view_vector():
    # Orthographic: the plane x + 0.1 z = 1.5 (normal (1, 0, 0.1)) is met on its front by the
    # rays (-d = +z, origins x > 1 in the image plane z = 5), though the eye (0, 0, 5) lies
    # behind it. refshade decides the side by
    # the ray, so two-sided lighting must use the front material with n, while v still points
    # to the eye.
    cam = camera(eye=(0, 0, 5), width=16, height=8, ortho_height=4.0)
    n = np.array([1, 0, 0.1]) / np.linalg.norm([1, 0, 0.1])
    corners = [(1.5 - 0.1 * z, y, z) for z, y in ((4.9, -3), (-30, -3), (-30, 3), (4.9, 3))]
    front = material(ambient=(0.1, 0.1, 0.1), diffuse=(0.7, 0.6, 0.5), specular=(0.5, 0.5, 0.5),
                     shininess=10)
    back = material(diffuse=(0, 0, 1))
    obj = mesh_object(corners, [(0, 1, 2), (0, 2, 3)], mat=front, back=back)
    assert np.allclose(obj['mesh']['normals'][0], n), 'the winding gives the normal n'
    doc = scene(cam, [light((6, 1, 4, 1))], [obj], back_faces='two_sided',
                global_ambient=(0.2, 0.2, 0.2))
    img = render(doc)
    o, d = pixel_rays(cam)
    o, d = o[:, :, 0], d[:, :, 0]
    t = hit_plane(o[..., None, :], d[..., None, :], (1.5, 0, 0), n)[..., 0]
    p = o + np.where(np.isfinite(t), t, 0)[..., None] * d
    hit = np.isfinite(t) & (p[..., 0] > 1.1) & (np.abs(p[..., 1]) < 2.9)
    assert hit.sum() > 20
    assert np.all(np.einsum('...k,k', np.array([0, 0, 5.0]) - p[hit], n) < 0), 'eye behind'
    v = unit(np.array([0, 0, 5.0]) - p)
    expected = gl_colour(doc, p, np.broadcast_to(n, p.shape), v, front)
    assert_close(img[hit][:, :3], expected[hit], what='front material, n, v to the eye')


def test_what_is_seen_through_a_translucent_surface_stays_on_the_ray():
    # An oblique translucent sheet over a floor lit by a close point light: each pixel is
    # 0.5 e + 0.5 c_floor(p) with p where the pixel's own ray meets the floor. (Mitsuba's
    # spawn_ray would continue from a point moved ~2e-4 along the sheet's normal.)
    cam = _top_down(17)
    e = np.array([0.1, 0.2, 0.3])
    sheet = mesh_object([(-3, -3, 0.5), (3, -3, 2.0), (3, 3, 2.0), (-3, 3, 0.5)],
                        [(0, 1, 2), (0, 2, 3)], name='sheet',
                        mat=material(diffuse=(0, 0, 0), emission=e, alpha=0.5))
    floor_mat = material(diffuse=(0.9, 0.8, 0.7), specular=(0.5, 0.5, 0.5), shininess=20)
    doc = scene(cam, [light((0.3, 0.2, 0.4, 1), attenuation=(0, 0, 1))],
                [sheet, quad(mat=floor_mat, name='floor')])
    img = render(doc)
    o, d = pixel_rays(cam)
    p = o[:, :, 0] + hit_plane(o, d, (0, 0, 0), (0, 0, 1))[:, :, 0, None] * d[:, :, 0]
    c_floor = gl_colour(doc, p, np.broadcast_to([0, 0, 1.0], p.shape),
                        unit(np.array(cam['eye']) - p), floor_mat)
    assert_close(img[..., :3], 0.5 * e + 0.5 * c_floor, what='floor through the sheet')


def test_translucent_occluder_lets_one_minus_alpha_through():
    # A quad with alpha 0.25 between a directional light and the floor: the floor's diffuse
    # term is scaled by 1 - 0.25 in its shadow; its ambient term is not.
    cam = _top_down(16)
    floor = quad(mat=material(ambient=(0.2, 0.2, 0.2), diffuse=(0.5, 0.5, 0.5)), name='floor')
    p = [(0, -10, 1), (10, -10, 1), (10, 10, 1), (0, 10, 1)]
    screen = mesh_object(p, [(0, 2, 1), (0, 3, 2)], name='screen',      # faces down
                         mat=material(diffuse=(0, 0, 0), alpha=0.25))
    doc = scene(cam, [light((0, 0, 1, 0), ambient=(1, 1, 1))], [floor, screen], shadows=True)
    img = render(doc)
    # Left half: floor in full light, 0.2 + 0.5. Right half: seen through the screen (which
    # faces away from the camera and, one-sided, is lit by nothing: its colour is 0), so
    # 0.75 (0.2 + 0.75 * 0.5).
    assert_close(img[:, :8, 0], np.full((16, 8), 0.7), rtol=F32_RTOL, atol=0, what='unshadowed')
    assert_close(img[:, 8:, 0], np.full((16, 8), 0.75 * (0.2 + 0.75 * 0.5)), rtol=F32_RTOL,
                 atol=0, what='under the translucent screen')


def test_back_faces_one_sided_two_sided_and_cull():
    # The camera looks at the back of a quad facing +z; the light shines on its front.
    front = material(ambient=(0, 0, 0), diffuse=(0.8, 0.8, 0.8), emission=(0.01, 0, 0))
    back = material(ambient=(0, 0, 0), diffuse=(0.2, 0.4, 0.6), emission=(0, 0.02, 0))
    cam = camera(eye=(0, 0, -4), target=(0, 0, 0), width=9, height=9)
    behind = quad(z=2.0, mat=material(diffuse=(0, 0, 0), emission=(0, 0, 0.5)), flip=True,
                  name='wall', half=20)                     # faces -z, toward the camera
    for light_z, mode, expected in (
            (1, 'one_sided', [0.81, 0.8, 0.8]),            # GL: front material, front normal
            (1, 'two_sided', [0, 0.02, 0]),                # back material, n = -z: unlit
            (-1, 'two_sided', [0.2, 0.42, 0.6]),           # back material lit from behind
            (-1, 'one_sided', [0.01, 0, 0]),               # front normal faces away: unlit
            (1, 'cull', [0, 0, 0.5])):                     # the quad is skipped: the wall
        obj = quad(mat=front, back=back)
        doc = scene(cam, [light((0, 0, light_z, 0))], [obj, behind], back_faces=mode)
        img = render(doc)
        assert_close(img[4, 4, :3], expected, rtol=F32_RTOL * 4, atol=1e-7,
                     what=f'light z {light_z}, {mode}')
    # Two-sided specular: the back face is lit as if it were a front face with normal -z, so
    # its Blinn highlight follows the formula with n = -z at every pixel.
    shiny_back = material(diffuse=(0.2, 0.4, 0.6), specular=(0.9, 0.9, 0.9), shininess=30)
    lights = [light((0.5, 0.3, -1.5, 1))]
    doc = scene(cam, lights, [quad(mat=front, back=shiny_back)], back_faces='two_sided')
    img = render(doc)
    o, d = pixel_rays(cam)
    p = o[:, :, 0] + hit_plane(o, d, (0, 0, 0), (0, 0, 1))[:, :, 0, None] * d[:, :, 0]
    n = np.broadcast_to([0, 0, -1.0], p.shape)
    expected = gl_colour(doc, p, n, unit(o[:, :, 0] - p), shiny_back)
    assert_close(img[..., :3], expected, what='two-sided back face, Blinn')


# ----------------------------------------------------------------------------------------------
# The command line: EXR output and what Mitsuba cannot express

def _run_cli(doc, *args):
    with tempfile.TemporaryDirectory() as tmp:
        src, out = os.path.join(tmp, 'scene.json'), os.path.join(tmp, 'out.exr')
        with open(src, 'w') as f:
            json.dump(doc, f)
        proc = subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), 'render.py'),
                               src, '-o', out, *args], capture_output=True, text=True)
        data = None
        if proc.returncode == 0:
            mi = bridge.init_mitsuba()
            bmp = mi.Bitmap(out)
            data = (np.array(bmp), bmp.pixel_format(), bmp.component_format(),
                    bmp.metadata())
        return proc, data


def test_cli_writes_float32_rgba_exr():
    doc, _ = _sphere_scene('blinn')
    proc, data = _run_cli(doc, '--spp', '4', '--sampler', 'stratified_grid', '--seed', '3')
    assert proc.returncode == 0, proc.stderr
    mi = bridge.init_mitsuba()
    pixels, pixel_format, component_format, metadata = data
    assert pixel_format == mi.Bitmap.PixelFormat.RGBA
    assert component_format == mi.Struct.Type.Float32
    assert np.array_equal(pixels, render(doc, spp=4, seed=3)), 'the EXR holds what render() returns'
    assert metadata['mitsuba_sampler'] == 'stratified_grid' and metadata['spp'] == '4'


def test_cli_rejects_what_mitsuba_cannot_express():
    base = scene(camera(width=4, height=4), [], [quad()])
    cases = []
    for shading in ('gouraud', 'flat'):
        doc = json.loads(json.dumps(base))
        doc['objects'][0]['shading'] = shading
        cases.append((doc, f"shading = '{shading}'"))
    for clamp in ('output', 'lit'):
        cases.append((scene(camera(width=4, height=4), [], [quad()], clamp=clamp),
                      f"clamp = '{clamp}'"))
    doc = json.loads(json.dumps(base))
    doc['objects'][0]['texture'] = 'checker.png'
    cases.append((doc, "unknown key(s) ['texture']"))
    ellipsoid = analytic('sphere', np.diag([5.0, 6.0, 5.0, 1.0]))        # contains the eye
    cases.append((scene(camera(width=4, height=4), [], [ellipsoid]), 'eye is inside'))
    glass = analytic('sphere', np.diag([0.5, 1.0, 0.5, 1.0]), mat=material(alpha=0.5))
    cases.append((scene(camera(width=4, height=4), [], [glass]), 'translucent non-uniformly'))
    doc = json.loads(json.dumps(base))
    doc['lights'] = [light((0, 0, 1, 1), cutoff=30.0)]
    doc['lights'][0]['kind'] = 'point'
    cases.append((doc, "kind = 'point'"))
    for doc, message in cases:
        proc, _ = _run_cli(doc)
        assert proc.returncode == 2 and message in proc.stderr, (message, proc.stderr)
    # Analytic shapes have no triangles: every shading mode is their exact normal (refshade).
    sphere = analytic('sphere', np.eye(4), shading='gouraud')
    proc, _ = _run_cli(scene(camera(width=4, height=4), [], [sphere]))
    assert proc.returncode == 0, proc.stderr
    proc, _ = _run_cli(base, '--spp', '8', '--sampler', 'stratified_grid')
    assert proc.returncode == 2 and 'square' in proc.stderr


def test_bench_server_renders_once_per_request_and_ends_with_its_input():
    # benches/mitsuba_time.py --serve, which `refshade bench --vs-mitsuba` alternates with its
    # own renders: one ready line, then one timing per request line, exit 0 at end of input.
    doc, _ = _sphere_scene('blinn')
    serve = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'benches',
                         'mitsuba_time.py')
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, 'scene.json')
        with open(path, 'w') as f:
            json.dump(doc, f)
        proc = subprocess.run([sys.executable, serve, path, '--spp', '4', '--serve'],
                              input='render\nrender\nrender\n', capture_output=True, text=True,
                              timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(l) for l in proc.stdout.splitlines()]
    assert lines[0] == {'ready': True}, lines
    assert len(lines) == 4, lines
    assert all(set(l) == {'seconds'} and 0 < l['seconds'] < 600 for l in lines[1:]), lines


def _main():
    tests = [(name, f) for name, f in sorted(globals().items())
             if name.startswith('test_') and callable(f)]
    failed = 0
    for name, f in tests:
        try:
            f()
            print(f'PASS {name}')
        except Exception as e:                           # report and go on
            failed += 1
            print(f'FAIL {name}: {type(e).__name__}: {e}')
    print(f'{len(tests) - failed} passed, {failed} failed')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(_main())
