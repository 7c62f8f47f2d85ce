#!/usr/bin/env python3
"""Time gl_direct against Mitsuba's built-in `direct` on the scene of shared/notes/measured.md.

    python3 tests/mitsuba/bench.py [--spp 16] [--runs 3]

Scene: a UV sphere of exactly 100,000 triangles (250 slices x 200 stacks, Phong shading with
its vertex normals), radius 1, camera at distance 4, vertical fov 40 degrees, 512 x 512, box
filter, independent sampler, one point light. Each renderer is timed in the same process
(measured.md: compare with an anchor only in the same run): the median of --runs renders after
one warm-up render that also compiles the kernels. Scene construction is not timed.

  gl_direct  this bridge: gl_material + gl_light + gl_direct (every light, GL's equation, and
             with --shadows a shadow ray per light)
  direct     Mitsuba's `diffuse` + `point` + `direct` (one light sample and shadow ray)
  aov        Mitsuba's `aov` integrator, primary rays only
"""

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render as bridge  # noqa: E402

SLICES, STACKS = 250, 200            # 2 * 250 * 200 = 100,000 triangles
WIDTH = HEIGHT = 512


def uv_sphere(slices=SLICES, stacks=STACKS):
    """(positions, triangles) of a unit UV sphere with one vertex at each pole."""
    theta = np.pi * np.arange(1, stacks) / stacks                # interior rings
    phi = 2 * np.pi * np.arange(slices) / slices
    ring = np.stack([np.sin(theta)[:, None] * np.cos(phi)[None, :],
                     np.cos(theta)[:, None] + 0 * phi[None, :],
                     -np.sin(theta)[:, None] * np.sin(phi)[None, :]], axis=-1).reshape(-1, 3)
    positions = np.concatenate([[[0, 1, 0]], ring, [[0, -1, 0]]])
    south = len(positions) - 1
    idx = lambda r, s: 1 + r * slices + s % slices                # noqa: E731
    tris = []
    for s in range(slices):
        tris.append((0, idx(0, s), idx(0, s + 1)))
        tris.append((south, idx(stacks - 2, s + 1), idx(stacks - 2, s)))
        for r in range(stacks - 2):
            a, b, c, d = idx(r, s), idx(r + 1, s), idx(r + 1, s + 1), idx(r, s + 1)
            tris += [(a, b, c), (a, c, d)]
    return positions, np.array(tris)


def sphere_doc(shadows):
    positions, tris = uv_sphere()
    eye = [0.0, 0.0, 4.0]
    wfc = np.eye(4)
    wfc[:3, 3] = eye
    grey = [0.8, 0.8, 0.8, 1.0]
    return {
        'format': 'refshade-resolved-scene', 'version': 1, 'source': 'bench.py',
        'camera': {'projection': 'perspective', 'eye': eye, 'target': [0, 0, 0], 'up': [0, 1, 0],
                   'fov_y_deg': 40.0, 'view_height': 2.0, 'width': WIDTH, 'height': HEIGHT,
                   'world_from_camera': wfc.ravel().tolist()},
        'render': {'spp': 16, 'sampler': 'random', 'specular': 'blinn', 'shadows': shadows,
                   'clamp': 'none', 'back_faces': 'one_sided',
                   'global_ambient': [0.2, 0.2, 0.2, 1], 'background': [0, 0, 0, 0], 'seed': 0},
        'lights': [{'kind': 'point', 'position': [2, 3, 4, 1], 'ambient': [0, 0, 0, 1],
                    'diffuse': [1, 1, 1, 1], 'specular': [1, 1, 1, 1], 'attenuation': [1, 0, 0],
                    'spot_direction': [0, 0, -1], 'spot_cutoff_deg': 180.0, 'spot_exponent': 0.0}],
        'objects': [{'name': 'sphere', 'id': 0, 'shape': 'mesh', 'shading': 'phong',
                     'material': {'ambient': [0.2, 0.2, 0.2, 1], 'diffuse': grey,
                                  'specular': [1, 1, 1, 1], 'emission': [0, 0, 0, 1],
                                  'shininess': 50.0},
                     'back_material': None, 'world_from_object': np.eye(4).ravel().tolist(),
                     'mesh': {'positions': positions.tolist(), 'indices': tris.tolist(),
                              'normals': positions.tolist(), 'normal_indices': tris.tolist(),
                              'uvs': [], 'uv_indices': []}}],
    }


def builtin_scene(mi, integrator):
    positions, tris = uv_sphere()
    props = mi.Properties()
    props['bsdf'] = mi.load_dict({'type': 'diffuse'})
    mesh = mi.Mesh('sphere', len(positions), len(tris), props, has_vertex_normals=True)
    params = mi.traverse(mesh)
    params['vertex_positions'] = mi.Float(positions.astype(np.float32).ravel())
    params['vertex_normals'] = mi.Float(positions.astype(np.float32).ravel())
    params['faces'] = mi.UInt32(tris.astype(np.uint32).ravel())
    params.update()
    return mi.load_dict({
        'type': 'scene', 'integrator': integrator, 'sphere': mesh,
        'light': {'type': 'point', 'position': [2, 3, 4], 'intensity': math.pi},
        'sensor': {'type': 'perspective', 'fov': 40.0, 'fov_axis': 'y',
                   'to_world': mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': WIDTH, 'height': HEIGHT,
                            'pixel_format': 'rgba', 'component_format': 'float32',
                            'rfilter': {'type': 'box'}},
                   'sampler': {'type': 'independent'}},
    })


def time_renders(mi, scene, spp, runs):
    seconds = []
    for k in range(runs + 1):                    # the first render compiles the kernels
        start = time.perf_counter()
        np.array(mi.render(scene, spp=spp, seed=k))
        seconds.append(time.perf_counter() - start)
    return seconds[0], statistics.median(seconds[1:])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--spp', type=int, default=16)
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    mi = bridge.init_mitsuba()
    import drjit as dr
    print(f'Mitsuba {mi.__version__}, Dr.Jit {dr.__version__}, {bridge.VARIANT}, '
          f'{dr.thread_count()} threads, {WIDTH}x{HEIGHT}, {args.spp} spp, 100,000 triangles')
    cases = [
        ('aov (primary rays only)', lambda: builtin_scene(mi, {'type': 'aov', 'aovs': 'dd.y:depth'})),
        ('direct (built-in, 1 point light)', lambda: builtin_scene(mi, {'type': 'direct'})),
        ('gl_direct, shadows off', lambda: bridge.build_scene(sphere_doc(False), args.spp, 'independent', 0)),
        ('gl_direct, shadows on', lambda: bridge.build_scene(sphere_doc(True), args.spp, 'independent', 0)),
    ]
    samples = WIDTH * HEIGHT * args.spp
    for name, make in cases:
        scene = make()
        first, median = time_renders(mi, scene, args.spp, args.runs)
        print(f'{name:34s} first {first:6.3f} s  median {median:6.3f} s  '
              f'{samples / median / 1e6:5.1f} M camera samples/s')


if __name__ == '__main__':
    main()
