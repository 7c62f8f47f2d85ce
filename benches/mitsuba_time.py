#!/usr/bin/env python3
"""Render-only timing of a refshade resolved scene with Mitsuba 3 (tests/mitsuba/render.py's
bridge), for `refshade bench --vs-mitsuba`.

    python3 benches/mitsuba_time.py SCENE.json --spp N [--runs 5] [--seed 0]
    python3 benches/mitsuba_time.py SCENE.json --hdr OUT.json [--width W --height H]
    python3 benches/mitsuba_time.py SCENE.json --spp N --serve

The scene is built once (tests/mitsuba/render.py build_scene); then one warm-up mi.render
(it also compiles the kernels) and --runs timed mi.render calls with the `independent`
sampler and one seed (a new seed would recompile), as measured.md does. Prints one JSON
line: {"seconds": [...], "median": s}. --hdr writes the scene with render.clamp = "none"
(Mitsuba renders HDR only) and optionally another image size, and exits.

--serve is for timing in pairs: after the build and the warm-up it prints {"ready": true},
then renders once for each line read from standard input and prints {"seconds": s}, until
end of input. `refshade bench --vs-mitsuba` alternates its own renders with these, so both
renderers are timed under the same machine load (this machine's load drifts within seconds).
"""

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'tests', 'mitsuba'))
import render as bridge  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('scene')
    p.add_argument('--spp', type=int)
    p.add_argument('--runs', type=int, default=5)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--hdr')
    p.add_argument('--serve', action='store_true')
    p.add_argument('--width', type=int)
    p.add_argument('--height', type=int)
    a = p.parse_args()
    if a.hdr:
        with open(a.scene) as f:
            doc = json.load(f)
        doc['render']['clamp'] = 'none'
        if a.width:
            doc['camera']['width'] = a.width
        if a.height:
            doc['camera']['height'] = a.height
        with open(a.hdr, 'w') as f:
            json.dump(doc, f)
        return
    mi = bridge.init_mitsuba()
    doc = bridge.load_scene(a.scene)
    scene = bridge.build_scene(doc, a.spp, 'independent', a.seed)
    np.array(mi.render(scene, spp=a.spp, seed=a.seed))
    if a.serve:
        serve(mi, scene, a.spp, a.seed)
        return
    seconds = []
    for _ in range(a.runs):
        seconds.append(timed_render(mi, scene, a.spp, a.seed))
    print(json.dumps({'seconds': seconds, 'median': statistics.median(seconds)}))


def timed_render(mi, scene, spp, seed):
    """Seconds of one mi.render, the image read back (the render is lazy until then)."""
    start = time.perf_counter()
    np.array(mi.render(scene, spp=spp, seed=seed))
    return time.perf_counter() - start


def serve(mi, scene, spp, seed):
    print(json.dumps({'ready': True}), flush=True)
    for _ in sys.stdin:
        print(json.dumps({'seconds': timed_render(mi, scene, spp, seed)}), flush=True)


if __name__ == '__main__':
    main()
