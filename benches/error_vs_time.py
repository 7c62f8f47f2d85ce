#!/usr/bin/env python3
"""Error against time on the headline sphere, refshade beside Mitsuba 3.

    python3 benches/error_vs_time.py [REFSHADE] > results/perf/error_vs_time.csv

Both render benches/scenes/sphere100k.toml (no shadows, clamp = "none": Mitsuba renders
HDR) with independent samples at
1, 4, 16 and 64 spp; RMSE (RGB, linear) is taken against one refshade reference at 1024 spp
(jittered, another seed), whose own noise is 1/16 of the 64-spp variance. Times are render
alone after a warm-up, the median of 3: `refshade bench --scene ... --no-process` and
benches/mitsuba_time.py. Mitsuba's images are read with its own Bitmap (EXR).
"""

import json
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, '..')
SCENE = os.path.join(ROOT, 'benches', 'scenes', 'sphere100k.toml')
SPPS = [1, 4, 16, 64]
REF_SPP = 1024

sys.path.insert(0, os.path.join(ROOT, 'tests', 'mitsuba'))
import render as bridge  # noqa: E402


def read_exr(path):
    mi = bridge.init_mitsuba()
    return np.array(mi.Bitmap(path), dtype=np.float64)[..., :3]


def refshade_time(exe, spp):
    out = subprocess.run([exe, 'bench', '--scene', SCENE, '--spp', str(spp), '--runs', '3',
                          '--no-process'], capture_output=True, text=True, check=True).stdout
    row = [line for line in out.splitlines() if line.startswith('| sphere')][0]
    return float(row.split('|')[6].split()[0])


def main():
    exe = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, 'target', 'release',
                                                             'refshade')
    tmp = tempfile.mkdtemp()
    ref = os.path.join(tmp, 'ref.exr')
    subprocess.run([exe, 'render', SCENE, '-o', ref, '--spp', str(REF_SPP), '--sampler',
                    'jittered', '--seed', '99', '--quiet'], check=True)
    reference = read_exr(ref)
    js = os.path.join(tmp, 'scene.json')
    subprocess.run([exe, 'export', SCENE, '-o', js], check=True)
    subprocess.run([sys.executable, os.path.join(HERE, 'mitsuba_time.py'), js, '--hdr', js],
                   check=True)
    print('renderer,spp,seconds,rmse')
    for spp in SPPS:
        img = os.path.join(tmp, f'r{spp}.exr')
        subprocess.run([exe, 'render', SCENE, '-o', img, '--spp', str(spp), '--sampler',
                        'random', '--seed', '1', '--quiet'], check=True)
        rmse = float(np.sqrt(np.mean((read_exr(img) - reference) ** 2)))
        print(f'refshade,{spp},{refshade_time(exe, spp):.4f},{rmse:.6g}', flush=True)
    for spp in SPPS:
        img = os.path.join(tmp, f'm{spp}.exr')
        subprocess.run([sys.executable, os.path.join(ROOT, 'tests', 'mitsuba', 'render.py'), js,
                        '-o', img, '--spp', str(spp), '--sampler', 'independent', '--seed', '1'],
                       check=True, capture_output=True)
        rmse = float(np.sqrt(np.mean((read_exr(img) - reference) ** 2)))
        t = json.loads(subprocess.run(
            [sys.executable, os.path.join(HERE, 'mitsuba_time.py'), js, '--spp', str(spp),
             '--runs', '3'], capture_output=True, text=True, check=True).stdout)['median']
        print(f'mitsuba,{spp},{t:.4f},{rmse:.6g}', flush=True)


if __name__ == '__main__':
    main()
