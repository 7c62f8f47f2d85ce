#!/usr/bin/env python3
"""Render-only timing of a refshade resolved scene with Mitsuba 3 (tests/mitsuba/render.py's
bridge), for `refshade bench --vs-mitsuba`.

    python3 benches/mitsuba_time.py SCENE.json --spp N [--runs 5] [--seed 0]

One warm-up render (it also compiles the kernels), then --runs timed renders with the
`independent` sampler in this process. Prints one JSON line:
{"seconds": [...], "median": s, "width": w, "height": h, "spp": n}.
"""

import argparse
import json
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'tests', 'mitsuba'))
import render as bridge  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('scene')
    p.add_argument('--spp', type=int, required=True)
    p.add_argument('--runs', type=int, default=5)
    p.add_argument('--seed', type=int, default=0)
    a = p.parse_args()
    doc = bridge.load_scene(a.scene)
    bridge.render(doc, a.spp, 'independent', a.seed)
    seconds = []
    for i in range(a.runs):
        start = time.perf_counter()
        rgba, _ = bridge.render(doc, a.spp, 'independent', a.seed + 1 + i)
        seconds.append(time.perf_counter() - start)
    print(json.dumps({'seconds': seconds, 'median': statistics.median(seconds),
                      'width': int(rgba.shape[1]), 'height': int(rgba.shape[0]),
                      'spp': a.spp}))


if __name__ == '__main__':
    main()
