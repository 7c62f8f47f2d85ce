"""benches/plot.py draws readable plots: run with `python3 -m pytest benches/test_plot.py`
(needs matplotlib and pytest)."""

import os
import shutil
import sys

import pytest

matplotlib = pytest.importorskip('matplotlib')
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import plot  # noqa: E402

# A reader should find at least this many labelled values on each axis; one label per axis
# (decades only, over less than a decade of data) was the defect of issue 18.
MIN_TICK_LABELS = 3

# The committed run's shape: at 1 and 4 spp a render is mostly fixed cost, and Mitsuba's
# 4-spp median is below its 1-spp one, so time does not order the points.
CSV = """renderer,spp,seconds,rmse
refshade,1,0.0320,0.00909114
refshade,4,0.0340,0.00477045
refshade,16,0.0890,0.00220668
refshade,64,0.2440,0.00115373
mitsuba,1,0.0360,0.00967161
mitsuba,4,0.0350,0.00468383
mitsuba,16,0.0870,0.00233075
mitsuba,64,0.2610,0.00115325
"""
SPPS = [1, 4, 16, 64]


def visible_labels(axis):
    lo, hi = sorted(axis.get_view_interval())
    return [t.label1.get_text() for t in axis.get_major_ticks()
            if t.label1.get_visible() and t.label1.get_text() and lo <= t.get_loc() <= hi]


@pytest.fixture
def perf(tmp_path, monkeypatch):
    (tmp_path / 'error_vs_time.csv').write_text(CSV)
    shutil.copy(os.path.join(plot.PERF, 'scaling.md'), tmp_path / 'scaling.md')
    monkeypatch.setattr(plot, 'PERF', str(tmp_path))
    yield tmp_path
    plt.close('all')


def error_figure():
    plot.error_vs_time()
    fig = plt.gcf()
    fig.canvas.draw()
    return fig.axes[0]


def test_error_lines_join_points_in_order_of_spp(perf):
    ax = error_figure()
    rows = [r.split(',') for r in CSV.splitlines()[1:]]
    for line in ax.get_lines():
        name = line.get_label()
        want = [(float(s), float(e)) for n, _, s, e in rows if n == name]
        assert list(zip(line.get_xdata(), line.get_ydata())) == want, name
        errors = list(line.get_ydata())
        assert errors == sorted(errors, reverse=True), f'{name}: error must fall with spp'


def test_every_error_point_is_labelled_with_its_spp(perf):
    ax = error_figure()
    labels = sorted(a.get_text() for a in ax.texts)
    assert labels == sorted(f'{s} spp' for s in SPPS for _ in ('refshade', 'mitsuba'))


def test_error_axes_are_log_with_several_labels(perf):
    ax = error_figure()
    assert ax.get_xscale() == 'log' and ax.get_yscale() == 'log'
    assert len(visible_labels(ax.xaxis)) >= MIN_TICK_LABELS, visible_labels(ax.xaxis)
    assert len(visible_labels(ax.yaxis)) >= MIN_TICK_LABELS, visible_labels(ax.yaxis)


def test_triangle_axis_names_the_measured_meshes(perf):
    plot.time_vs_triangles()
    fig = plt.gcf()
    fig.canvas.draw()
    ax = fig.axes[0]
    assert visible_labels(ax.xaxis) == ['9,800', '99,224', '998,000']
    assert len(visible_labels(ax.yaxis)) >= MIN_TICK_LABELS, visible_labels(ax.yaxis)
