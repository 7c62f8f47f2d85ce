#!/usr/bin/env python3
"""Error against time on the headline sphere, refshade beside Mitsuba 3.

    python3 benches/error_vs_time.py [REFSHADE] > results/perf/error_vs_time.csv

Both render benches/scenes/sphere100k.toml (no shadows, clamp = "none": Mitsuba renders
HDR) with independent samples at
1, 4, 16 and 64 spp; RMSE (RGB, linear) is taken against one refshade reference at 1024 spp
(jittered, another seed), whose own noise is 1/16 of the 64-spp variance. Times are render
alone after a warm-up, medians of 5 renders each, timed in pairs (one refshade render, one
Mitsuba render, alternating) by `refshade bench --scene ... --no-process --vs-mitsuba`.
Mitsuba's images are read with its own Bitmap (EXR).
"""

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


def paired_times(exe, spp):
    """(refshade, Mitsuba) render-alone medians, timed in pairs in one run."""
    out = subprocess.run([exe, 'bench', '--scene', SCENE, '--spp', str(spp), '--runs', '5',
                          '--no-process', '--vs-mitsuba'], capture_output=True, text=True,
                         check=True).stdout
    row = [line for line in out.splitlines() if line.startswith('| sphere')][0].split('|')
    return float(row[6].split()[0]), float(row[11].split()[0])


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
    rows = {'refshade': [], 'mitsuba': []}
    for spp in SPPS:
        img = os.path.join(tmp, f'r{spp}.exr')
        subprocess.run([exe, 'render', SCENE, '-o', img, '--spp', str(spp), '--sampler',
                        'random', '--seed', '1', '--quiet'], check=True)
        ours = float(np.sqrt(np.mean((read_exr(img) - reference) ** 2)))
        img = os.path.join(tmp, f'm{spp}.exr')
        subprocess.run([sys.executable, os.path.join(ROOT, 'tests', 'mitsuba', 'render.py'), js,
                        '-o', img, '--spp', str(spp), '--sampler', 'independent', '--seed', '1'],
                       check=True, capture_output=True)
        theirs = float(np.sqrt(np.mean((read_exr(img) - reference) ** 2)))
        t_ours, t_theirs = paired_times(exe, spp)
        rows['refshade'].append(f'refshade,{spp},{t_ours:.4f},{ours:.6g}')
        rows['mitsuba'].append(f'mitsuba,{spp},{t_theirs:.4f},{theirs:.6g}')
    print('renderer,spp,seconds,rmse')
    print('\n'.join(rows['refshade'] + rows['mitsuba']))

if __name__ == '__main__':
    main()
