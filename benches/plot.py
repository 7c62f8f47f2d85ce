#!/usr/bin/env python3
"""Plots for results/performance.md from the tables in results/perf/.

    pip install matplotlib   # once
    python3 benches/plot.py

results/perf/scaling.md (benches/scaling.sh) -> results/perf/time_vs_triangles.png
results/perf/error_vs_time.csv (benches/error_vs_time.py), when present,
    -> results/perf/error_vs_time.png

matplotlib rather than a Rust plotting crate: the plots are made once from committed tables,
so no build dependency is needed for them.
"""

import csv
import os
import re
import statistics
from collections import defaultdict

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
PERF = os.path.join(HERE, '..', 'results', 'perf')


def scaling_rows():
    rows = []
    with open(os.path.join(PERF, 'scaling.md')) as f:
        for line in f:
            cells = [c.strip() for c in line.strip().strip('|').split('|')]
            if len(cells) < 10 or not cells[0].startswith(('triangles', 'pixels', 'samples')):
                continue
            render = float(cells[6].split()[0])
            process = float(cells[8].split()[0])
            rows.append((cells[0].split()[0], cells[2], int(cells[3]), int(cells[4]),
                         render, process))
    return rows


def time_vs_triangles():
    by = defaultdict(lambda: ([], []))
    for kind, _, _, tris, render, process in scaling_rows():
        if kind == 'triangles':
            by[tris][0].append(render)
            by[tris][1].append(process)
    tris = sorted(by)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(tris, [statistics.median(by[t][0]) for t in tris], 'o-', label='render alone')
    ax.plot(tris, [statistics.median(by[t][1]) for t in tris], 's-',
            label='whole process (load + build + render + write)')
    ax.set_xscale('log')
    ax.set_xlabel('triangles (UV sphere)')
    ax.set_ylabel('seconds (median of rounds)')
    ax.set_title('512 x 512, 16 spp, 2 threads')
    ax.set_ylim(bottom=0)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(PERF, 'time_vs_triangles.png'), dpi=120)


def error_vs_time():
    path = os.path.join(PERF, 'error_vs_time.csv')
    if not os.path.exists(path):
        return
    series = defaultdict(list)
    with open(path) as f:
        for r in csv.DictReader(f):
            series[r['renderer']].append((float(r['seconds']), float(r['rmse'])))
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, pts in sorted(series.items()):
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], 'o-', label=name)
    ax.set_xscale('log')
    ax.set_yscale('log')
    # Minor tick labels of a log axis over two decades collide: label the decades only.
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel('render seconds (after a warm-up)')
    ax.set_ylabel('RMSE against a 1024-spp refshade reference')
    ax.set_title('headline sphere, 512 x 512, independent samples')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(PERF, 'error_vs_time.png'), dpi=120)


if __name__ == '__main__':
    time_vs_triangles()
    error_vs_time()
