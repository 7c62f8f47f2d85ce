#!/usr/bin/env python3
"""Compare two float32 RGBA EXRs (refshade's and the bridge's) pixel by pixel.

    python3 tests/mitsuba/compare.py refshade.exr mitsuba.exr [--diff diff.png] [--tol 1e-4]

Prints per channel the largest and mean absolute difference and how many pixels differ by
more than --tol and by more than 1e-2, then quantiles of the relative colour difference
|a - b| / max(|a|, 1e-3). --diff writes a PNG: a, b and |a - b| x 20 side by side (sRGB-ish
gamma 1/2.2, for looking at, not for measuring). Exits 1 if the sizes differ.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render as bridge  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('a')
    parser.add_argument('b')
    parser.add_argument('--diff', help='write a side-by-side PNG')
    parser.add_argument('--tol', type=float, default=1e-4)
    args = parser.parse_args()
    mi = bridge.init_mitsuba()
    a, b = (np.array(mi.Bitmap(p), dtype=np.float64) for p in (args.a, args.b))
    if a.shape != b.shape:
        print(f'sizes differ: {a.shape} vs {b.shape}')
        return 1
    d = np.abs(a - b)
    for c, name in enumerate('RGBA'[:a.shape[-1]]):
        print(f'{name}: max {d[..., c].max():.3g}  mean {d[..., c].mean():.3g}  '
              f'pixels > {args.tol:g}: {(d[..., c] > args.tol).sum()}  '
              f'> 1e-2: {(d[..., c] > 1e-2).sum()}')
    rel = d[..., :3] / np.maximum(np.abs(a[..., :3]), 1e-3)
    q = np.quantile(rel, [0.5, 0.99, 0.999, 1.0])
    print(f'relative colour difference: median {q[0]:.3g}  99% {q[1]:.3g}  99.9% {q[2]:.3g}  '
          f'max {q[3]:.3g}  ({a.shape[1]}x{a.shape[0]} pixels)')
    if args.diff:
        side = np.concatenate([a[..., :3], b[..., :3], d[..., :3] * 20], axis=1)
        png = (np.clip(side, 0, 1) ** (1 / 2.2) * 255 + 0.5).astype(np.uint8)
        mi.Bitmap(png, mi.Bitmap.PixelFormat.RGB).write(args.diff)
    return 0


if __name__ == '__main__':
    sys.exit(main())
