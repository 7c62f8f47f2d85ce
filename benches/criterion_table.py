#!/usr/bin/env python3
"""The criterion results (target/criterion/*/new/estimates.json) as a Markdown table.

    cargo bench && python3 benches/criterion_table.py > results/perf/criterion.md

Per benchmark: the median time per iteration with criterion's 95 % interval, and the
throughput of the median (elements: triangles, rays or camera samples per iteration).
"""

import json
import os
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'target', 'criterion')


def fmt_time(s):
    return f'{s * 1e3:.3f} ms' if s >= 1e-3 else f'{s * 1e6:.1f} us'


def main():
    rows = []
    for dirpath, _, files in os.walk(ROOT):
        if os.path.basename(dirpath) != 'new' or 'estimates.json' not in files:
            continue
        with open(os.path.join(dirpath, 'estimates.json')) as f:
            est = json.load(f)
        with open(os.path.join(dirpath, 'benchmark.json')) as f:
            bench = json.load(f)
        med = est['median']
        lo, hi = med['confidence_interval']['lower_bound'], med['confidence_interval']['upper_bound']
        elements = (bench.get('throughput') or {}).get('Elements')
        rows.append((bench['full_id'], med['point_estimate'] / 1e9, lo / 1e9, hi / 1e9, elements))
    rows.sort()
    print('| benchmark | median time per iteration (95 % CI) | elements | M elements/s (median) |')
    print('|---|---|---|---|')
    for name, m, lo, hi, n in rows:
        rate = f'{n / m / 1e6:.2f}' if n else ''
        print(f'| {name} | {fmt_time(m)} ({fmt_time(lo)} - {fmt_time(hi)}) | {n or ""} | {rate} |')


if __name__ == '__main__':
    sys.exit(main())
