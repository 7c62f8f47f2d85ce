#!/usr/bin/env python3
"""Plots for results/performance.md from the tables in results/perf/.

    pip install matplotlib   # once
    python3 benches/plot.py

results/perf/scaling.md (benches/scaling.sh) -> results/perf/time_vs_triangles.png
results/perf/error_vs_time.csv (benches/error_vs_time.py), when present,
    -> results/perf/error_vs_time.png

benches/test_plot.py (pytest) checks what makes them readable.

matplotlib rather than a Rust plotting crate: the plots are made once from committed tables,
so no build dependency is needed for them.
"""

import csv
import os
import statistics
from collections import defaultdict

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullLocator  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
PERF = os.path.join(HERE, '..', 'results', 'perf')

# The headline's figures span less than a decade on each axis, so decade ticks alone leave one
# label per axis; 1, 2, 3 and 5 of each decade give three to five labels without colliding.
SUBS = (1.0, 2.0, 3.0, 5.0)

# The scaling target of results/performance.md: render alone from 10k to 1M triangles grows
# at most this much.
TRIANGLES_TARGET = 2.5


def plain(x, _pos=None):
    """A tick label as a plain number (0.03, 0.2, 2e-3 -> '0.002'), not as 10^k."""
    return f'{x:g}'


def log_axis(axis):
    """Log axis labelled at 1, 2, 3 and 5 of each decade, no unlabelled minor ticks."""
    axis.set_major_locator(LogLocator(base=10, subs=SUBS))
    axis.set_major_formatter(FuncFormatter(plain))
    axis.set_minor_locator(NullLocator())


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
    rounds = len(by[tris[0]][0])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (label, marker) in enumerate((('render alone', 'o'),
                                         ('whole process (load + build + render + write)', 's'))):
        medians = [statistics.median(by[t][i]) for t in tris]
        line, = ax.plot(tris, medians, marker + '-', label=label)
        # Each round's own figure, so the spread between rounds is visible beside the median.
        for t in tris:
            ax.plot([t] * len(by[t][i]), by[t][i], marker, color=line.get_color(), alpha=0.35,
                    markersize=4, linestyle='none')
        for t, m in zip(tris, medians):
            ax.annotate(f'{m:.3f} s', (t, m), textcoords='offset points', xytext=(6, -12),
                        fontsize=8, color=line.get_color())
    base = statistics.median(by[tris[0]][0])
    # The target bounds the largest mesh only, so it is drawn there alone, not as a line.
    ax.plot([tris[-1]], [TRIANGLES_TARGET * base], '_', color='grey', markersize=24, mew=2,
            label=f'target: render alone at {tris[-1]:,} at most {TRIANGLES_TARGET:g}x '
                  f'that at {tris[0]:,}')
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.xaxis.set_major_locator(FixedLocator(tris))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _pos: f'{int(round(x)):,}'))
    ax.xaxis.set_minor_locator(NullLocator())
    log_axis(ax.yaxis)
    ax.set_xlim(tris[0] / 1.6, tris[-1] * 1.6)
    ax.set_xlabel('triangles (UV sphere)')
    ax.set_ylabel(f'seconds (line: median of {rounds} rounds; dots: each round)')
    ax.set_title('results/perf/scaling.md: 512 x 512, 16 spp, 2 threads')
    ax.grid(True, which='major', alpha=0.3)
    ax.legend(fontsize=8, loc='upper left')
    fig.tight_layout()
    fig.savefig(os.path.join(PERF, 'time_vs_triangles.png'), dpi=120)


def error_vs_time():
    path = os.path.join(PERF, 'error_vs_time.csv')
    if not os.path.exists(path):
        return
    series = defaultdict(list)
    with open(path) as f:
        for r in csv.DictReader(f):
            series[r['renderer']].append((int(r['spp']), float(r['seconds']), float(r['rmse'])))
    fig, ax = plt.subplots(figsize=(7, 5))
    # Joined in order of spp, not of time: at 1 and 4 spp a render is mostly fixed cost and the
    # two medians are within a millisecond, so time alone does not order them (Mitsuba's 4-spp
    # median is the lower one in the committed run); sorted by time, its line turned back.
    offsets = {'refshade': (-8, -14), 'mitsuba': (6, 4)}
    for name, pts in sorted(series.items()):
        pts.sort()
        line, = ax.plot([p[1] for p in pts], [p[2] for p in pts], 'o-', label=name)
        for spp, t, rmse in pts:
            ax.annotate(f'{spp} spp', (t, rmse), textcoords='offset points',
                        xytext=offsets.get(name, (6, 4)), fontsize=8, color=line.get_color(),
                        ha='right' if offsets.get(name, (6, 4))[0] < 0 else 'left')
    ax.set_xscale('log')
    ax.set_yscale('log')
    log_axis(ax.xaxis)
    log_axis(ax.yaxis)
    ax.margins(0.12)
    ax.set_xlabel('render seconds, median of 5 after a warm-up, timed in pairs')
    ax.set_ylabel('RMSE against a 1024-spp refshade reference')
    ax.set_title('headline sphere, 512 x 512, independent samples\n'
                 'points joined in order of spp (1 and 4 spp take the same time within noise)',
                 fontsize=10)
    ax.grid(True, which='major', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(PERF, 'error_vs_time.png'), dpi=120)


if __name__ == '__main__':
    time_vs_triangles()
    error_vs_time()
