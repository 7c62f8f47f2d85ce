"""Checks of make_refs.py's reference check itself: that it tells which CPU made what, that
its portable bound admits what differs between CPUs and rejects what a wrong bridge would
change, and that an export is compared by value where its bytes are not defined to match.

    python3 -m pytest tests/mitsuba/test_make_refs.py     # after tests/mitsuba/setup.sh --env
"""

import gzip
import json
import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), 'bridge'))
import host_cpu  # noqa: E402
import make_refs  # noqa: E402

INTEL = """processor\t: 0
vendor_id\t: GenuineIntel
model name\t: Intel(R) Xeon(R) Processor
flags\t\t: fpu sse2 sse4_2 avx fma avx2 avx512f avx512dq avx512bw avx512vl

processor\t: 1
"""
AMD = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC
flags\t\t: fpu sse2 sse4_2 avx fma avx2 sse4a
"""
# A change of 1e-4 in a light's colour is far below what a person sees and far above what
# differs between CPUs on a diffuse scene (the portable bound there is a few 1e-6 relative).
SMALL_LIGHT_CHANGE = 1e-4
# A 1 % change of the specular exponent (500 -> 505) moves a highlight by much more than the
# portable bound's (1 + s) amplification of a dot product's rounding.
SHININESS_CHANGE = 0.01


def cpu_of(text, tmp_path):
    path = tmp_path / 'cpuinfo'
    path.write_text(text)
    return host_cpu.identity(str(path))


def test_cpu_identity_names_vendor_model_and_vector_isa(tmp_path):
    intel, amd = cpu_of(INTEL, tmp_path), cpu_of(AMD, tmp_path)
    assert (intel['vendor'], intel['isa']) == ('GenuineIntel', 'avx512')
    assert intel['flags'] == list(host_cpu.ISA_FLAGS)
    assert (amd['vendor'], amd['model'], amd['isa']) == ('AuthenticAMD', 'AMD EPYC', 'avx2')
    assert amd['flags'] == ['sse4_2', 'avx', 'fma', 'avx2']
    assert not host_cpu.same_kind(intel, amd)
    assert host_cpu.same_kind(amd, cpu_of(AMD, tmp_path))


def test_manifest_records_the_cpu_of_every_reference():
    with open(make_refs.MANIFEST) as f:
        manifest = json.load(f)
    assert manifest['cpu']['isa'] in ('avx512', 'avx2', 'sse')
    for entry in manifest['scenes']:
        for ref in [entry['deterministic']] + entry['statistical']:
            assert ref['cpu']['vendor'] and ref['cpu']['flags'], ref['file']


def test_export_differences_compare_numbers_by_value_and_structure_exactly():
    a = {'mesh': [1.0, 0.5, -2.0], 'name': 'x'}
    assert make_refs.export_differences(a, json.loads(json.dumps(a)))[:2] == (0, 0.0)
    one_ulp = float(np.nextafter(np.float32(0.5), np.float32(1.0)))
    count, worst, first = make_refs.export_differences({'mesh': [1.0, one_ulp, -2.0], 'name': 'x'}, a)
    assert count == 1 and 0 < worst <= make_refs.EXPORT_RTOL and '$.mesh[1]' in first
    assert make_refs.export_differences({'mesh': [1.0, 0.5 + 1e-5, -2.0], 'name': 'x'}, a)[1] \
        > make_refs.EXPORT_RTOL
    with pytest.raises(ValueError, match=r'\$\.name'):
        make_refs.export_differences({'mesh': [1.0, 0.5, -2.0], 'name': 'y'}, a)
    with pytest.raises(ValueError, match=r'\$\.mesh'):
        make_refs.export_differences({'mesh': [1.0, 0.5], 'name': 'x'}, a)


def committed(name):
    """(resolved scene, committed grid reference RGBA) of a cross-check scene."""
    with open(make_refs.MANIFEST) as f:
        entry = next(e for e in json.load(f)['scenes'] if e['name'] == name)
    with gzip.open(os.path.join(make_refs.REFS, entry['export_file'])) as f:
        doc = json.load(f)
    old = make_refs.read_exr(os.path.join(make_refs.REFS, entry['deterministic']['file']))
    return doc, np.stack([old[c] for c in make_refs.MEAN_CHANNELS], axis=-1)


def beyond_portable(doc, old):
    fresh = make_refs.render_deterministic(doc)
    beyond, _, _ = make_refs.reproduction(fresh, old, make_refs.GRID_N ** 2, 'portable',
                                          make_refs.amplitudes(doc))
    return beyond, make_refs.REPRODUCE_ALLOWED * old.shape[0] * old.shape[1]


def test_portable_bound_admits_this_cpus_render_of_the_committed_export():
    doc, old = committed('diffuse_directional')  # the scene closest to its bound
    beyond, allowed = beyond_portable(doc, old)
    assert beyond <= allowed


def test_portable_bound_rejects_a_light_dimmed_by_1e_4():
    doc, old = committed('diffuse_point')
    for light in doc['lights']:
        light['diffuse'] = [c * (1 - SMALL_LIGHT_CHANGE) for c in light['diffuse'][:3]] + [1.0]
    beyond, allowed = beyond_portable(doc, old)
    assert beyond > 100 * allowed


def test_portable_bound_rejects_a_1_percent_change_of_shininess():
    doc, old = committed('phong_shininess')
    for obj in doc['objects']:
        obj['material']['shininess'] *= 1 + SHININESS_CHANGE
    beyond, allowed = beyond_portable(doc, old)
    assert beyond > 10 * allowed
