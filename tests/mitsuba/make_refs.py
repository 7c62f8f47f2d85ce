#!/usr/bin/env python3
"""Make (or check) the committed Mitsuba reference renders of tests/mitsuba/refs/.

    python3 tests/mitsuba/make_refs.py            # render every reference, write manifest.json
    python3 tests/mitsuba/make_refs.py --check    # re-render into a temp dir, compare, exit 1
                                                  # with a message if anything does not match

Run it through make_refs.sh, which installs the environment (setup.sh) and builds refshade.

For each scene of SCENES (tests/mitsuba/scenes/NAME.toml) it exports the resolved scene with
`cargo run --release -- export` and renders, with Mitsuba 3.9.1 llvm_ad_rgb and the gl_direct
plugins (render.py), a box filter and a float32 film:

- NAME.grid4.exr: deterministic. Mitsuba's `stratified` sampler with jitter off, 4 x 4 cell
  centres per pixel (the points of refshade's `grid` sampler at spp 16), RGBA.
- NAME.independent.seedS.exr for S in STAT_SEEDS: statistical. The `independent` sampler,
  STAT_SPP samples per pixel, channels R G B A (the pixel mean) and sq.R sq.G sq.B sq.A (the
  pixel mean of the samples' squares, for the variance).

manifest.json records, per file, the scene file, Mitsuba and Dr.Jit versions, variant,
sampler, sample count, seed and the file's sha256, plus the sha256 of the scene file and of its
export (the exact input Mitsuba rendered). tests/mitsuba_crosscheck.rs reads it.

--check proves the committed files came from this Mitsuba set-up: it verifies every checksum,
re-exports each scene (the export must be byte-identical to the one recorded: otherwise the
scene or refshade's export changed and the references must be remade), re-renders every
reference (in memory; the exports go to a temporary directory, refs/ is never written) with the
same sampler, sample count and seed, and compares per pixel and channel:

- portable (the default, on any x86-64 CPU): Dr.Jit compiles its kernels for the CPU it runs
  on, so a fresh render on another CPU differs from the committed one by what legitimately
  differs between CPUs: the order of the float32 film's atomic adds, FMA contraction, vector
  width and the approximate reciprocal square root behind every normalisation (refined
  rsqrtps on AVX2, rsqrt14 on AVX-512). The bound, per channel of a pixel whose larger value
  of the two is m, is
      |fresh - committed| <= (spp + 16) u m + 2 delta A,    delta = CPU_DELTA u,  u = 2^-24
  with A = e La ka + (1 + e) Ld kd + (1 + e + s) Ls ks, the scene's largest amplitude of the
  error of a dot product of unit vectors after the spot exponent e and shininess s (ka, kd, ks
  the largest material channels, La, Ld, Ls the sums over the lights of 1/a times the largest
  channel of Ia, Id, Is): the bound of tests/mitsuba_crosscheck.rs with the scene's maxima in
  place of the pixel's, twice over because each render is off the exact value by up to it. For
  the mean of squares the same bound is multiplied by 2 V (d(x^2) = 2 x dx), V the largest value
  a sample can take (every term at full strength).
- strict (--strict, for regenerating on the machine that made the references): only the film's
  summation order may differ, |fresh - committed| <= spp 2^-24 m (the error bound of a float32
  sum of spp positive terms). On the CPU that made them the fresh renders are bit-identical.

In both modes REPRODUCE_ALLOWED of the pixels may exceed the bound (samples within rounding of
an edge or a shadow boundary go the other way). This is what identifies the files as this
Mitsuba's renders: any other correct renderer's image would pass a statistical test. The
statistical references must also pass the noise bound: the per-pixel two-sample z-test of
zscore() (pooled variance of both renders' samples, float32 rounding floors) with a
Bonferroni-corrected family-wise significance of ALPHA over all pixel-channels.

manifest.json records the CPU that made the references (tests/bridge/host_cpu.py); --check
prints it beside this machine's.
"""

import argparse
import gzip
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), 'bridge'))
import host_cpu  # noqa: E402
import render as bridge  # noqa: E402

REFS = os.path.join(HERE, 'refs')
MANIFEST = os.path.join(REFS, 'manifest.json')
SCENES = ['diffuse_point', 'diffuse_directional', 'blinn_shininess', 'phong_shininess',
          'faceted', 'smooth_coarse', 'camera_ortho', 'camera_perspective', 'spot', 'shadows',
          'analytic_vs_tess', 'multi_light']
GRID_N = 4
STAT_SPP = 256
STAT_SEEDS = (1, 2)
ALPHA = 0.01
# --check: fraction of pixels of a fresh render allowed beyond the rounding bound of the
# committed one (samples within rounding of an edge, should another CPU's LLVM code round
# differently; on the machine that made them the renders are bit-identical).
REPRODUCE_ALLOWED = 1e-3
U = 2.0 ** -24          # float32 unit roundoff
# Portable --check: ulps by which one CPU's float32 dot product of unit vectors may be off the
# exact value, as in tests/mitsuba_crosscheck.rs (the ray, the hit point, the normalisations and
# the dot product, a few ulps each; Dr.Jit's rsqrt is 2 ulps from correctly rounded on AVX2,
# measured with dr.rsqrt on 2^20 random floats). Measured between an AVX-512 Intel Xeon's
# references and an AVX2 AMD EPYC's fresh renders: at most 4.5 of these 16 (diffuse_directional,
# a silhouette pixel), 0.5 elsewhere (results/mitsuba/README.md).
CPU_DELTA = 16
# --check: largest relative difference (floor 1 on the magnitude) allowed between a fresh export
# and the committed one when their bytes differ: mesh data is float32 rounded once from an f64
# computed with the C library's sin and cos, whose CPU variants may differ by an ulp and so
# round to the neighbouring float32: 2 float32 ulps.
EXPORT_RTOL = 2 * U
MEAN_CHANNELS = ['R', 'G', 'B', 'A']
SQUARE_CHANNELS = ['sq.R', 'sq.G', 'sq.B', 'sq.A']


def sha256(path):
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def rel(path):
    return os.path.relpath(path, ROOT)


def export(name, out_dir):
    """Exports scenes/NAME.toml with cargo run --release; returns the JSON path."""
    scene = f'tests/mitsuba/scenes/{name}.toml'
    out = os.path.join(out_dir, f'{name}.json')
    subprocess.run(['cargo', 'run', '--release', '--quiet', '--', 'export', scene, '-o', out],
                   cwd=ROOT, check=True)
    return scene, out


def write_export(json_path, name):
    """Commits the export Mitsuba renders from as refs/NAME.export.json.gz (gzip without a
    timestamp, so the same export gives the same file); returns its file name."""
    out = f'{name}.export.json.gz'
    with open(json_path, 'rb') as f, open(os.path.join(REFS, out), 'wb') as raw:
        with gzip.GzipFile(filename='', mode='wb', fileobj=raw, mtime=0) as gz:
            gz.write(f.read())
    return out


def export_differences(fresh, committed, path='$'):
    """(count, largest relative difference, first difference) of two resolved scenes' JSON
    trees, or raises ValueError naming the first place where their structure differs."""
    if isinstance(fresh, dict) and isinstance(committed, dict):
        if fresh.keys() != committed.keys():
            raise ValueError(f'{path}: keys {sorted(fresh)} against {sorted(committed)}')
        parts = [export_differences(fresh[k], committed[k], f'{path}.{k}') for k in fresh]
    elif isinstance(fresh, list) and isinstance(committed, list):
        if len(fresh) != len(committed):
            raise ValueError(f'{path}: {len(fresh)} items against {len(committed)}')
        parts = [export_differences(a, b, f'{path}[{i}]')
                 for i, (a, b) in enumerate(zip(fresh, committed))]
    elif (isinstance(fresh, (int, float)) and isinstance(committed, (int, float))
          and not isinstance(fresh, bool) and not isinstance(committed, bool)):
        if fresh == committed:
            return 0, 0.0, None
        d = abs(fresh - committed) / max(abs(fresh), abs(committed), 1.0)
        return 1, d, f'{path}: {fresh!r} against {committed!r}'
    else:
        if fresh != committed:
            raise ValueError(f'{path}: {fresh!r} against {committed!r}')
        return 0, 0.0, None
    count = sum(p[0] for p in parts)
    worst = max((p[1] for p in parts), default=0.0)
    first = next((p[2] for p in parts if p[2]), None)
    return count, worst, first


def write_exr(path, channels, names, metadata):
    mi = bridge.init_mitsuba()
    data = np.ascontiguousarray(np.concatenate(channels, axis=-1).astype(np.float32))
    bitmap = mi.Bitmap(data, mi.Bitmap.PixelFormat.MultiChannel, names)
    for key, value in metadata.items():
        bitmap.metadata()[key] = str(value)
    bitmap.write(path)


def read_exr(path):
    mi = bridge.init_mitsuba()
    bitmap = mi.Bitmap(path)
    names = [bitmap.struct_()[i].name for i in range(bitmap.channel_count())]
    data = np.array(bitmap, dtype=np.float64)
    return {n: data[..., i] for i, n in enumerate(names)}


def z_critical(tests, alpha=ALPHA):
    """|z| above which a two-sided normal test rejects at alpha / tests (Bonferroni)."""
    target = alpha / tests
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if math.erfc(mid / math.sqrt(2.0)) > target:
            lo = mid
        else:
            hi = mid
    return hi


def zscore(mean_a, sq_a, n_a, mean_b, sq_b, n_b, f32_sums):
    """Per-pixel-channel |z| of the difference of two renders' pixel means (n_a and n_b
    samples; means of the samples and of their squares given).

    The variance is the pooled sample variance of all n_a + n_b samples: both renders estimate
    the same pixel integral under the null hypothesis, and a pixel where only one render saw a
    rare event (an edge crossed by few samples) then gets that event's variance in both terms.
    Rounding floors: each render summed f32_sums float32 terms per pixel (Mitsuba's film), so
    each mean may be off by f32_sums 2^-24 |mean| (tau, added to the standard error) and each
    mean of squares by f32_sums 2^-24 sq, which the variance inherits about threefold (the
    second moment and the squared mean); without that floor a flat pixel, whose true variance
    is below float32 resolution, would give 0 / 0."""
    n = n_a + n_b
    grand = (n_a * mean_a + n_b * mean_b) / n
    second = (n_a * sq_a + n_b * sq_b) / n
    var = np.maximum(second - grand * grand, 0.0) * n / (n - 1)
    var += 3.0 * f32_sums * U * np.maximum(sq_a, sq_b)
    tau = f32_sums * U * np.maximum(np.abs(mean_a), np.abs(mean_b))
    se = np.sqrt(var * (1.0 / n_a + 1.0 / n_b) + tau * tau)
    d = np.abs(mean_a - mean_b)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(se > 0, d / se, np.where(d > 0, np.inf, 0.0))


def amplitudes(doc):
    """(A, V) of the portable bound (module doc): A the largest amplitude of a dot product's
    error after the spot exponent and shininess, V the largest value one sample can take."""
    mats = [o['material'] for o in doc['objects']]
    mats += [o['back_material'] for o in doc['objects'] if o.get('back_material')]

    def largest(key):
        return max(max(m[key][:3]) for m in mats)

    ka, kd, ks = largest('ambient'), largest('diffuse'), largest('specular')
    s = max(m['shininess'] for m in mats)
    la = ld = ls = e = 0.0
    for light in doc['lights']:
        att = 1.0 if light['kind'] == 'directional' else 1.0 / light['attenuation'][0]
        la += att * max(light['ambient'][:3])
        ld += att * max(light['diffuse'][:3])
        ls += att * max(light['specular'][:3])
        if light['kind'] == 'spot':
            e = max(e, light['spot_exponent'])
    emission = max(max(m['emission'][:3]) for m in mats)
    ambient = max(doc['render']['global_ambient'][:3]) * ka
    a = e * la * ka + (1 + e) * ld * kd + (1 + e + s) * ls * ks
    v = la * ka + ld * kd + ls * ks + ambient + emission
    return a, v


def reproduction_bound(m, spp, mode, amps, squares=False):
    """Per-channel bound on |fresh - committed| (module doc), m = max(|fresh|, |committed|)."""
    if mode == 'strict':
        return spp * U * m
    a, v = amps
    cpu = 2.0 * CPU_DELTA * U * a
    return (spp + 16) * U * m + (2.0 * v * cpu if squares else cpu)


def reproduction(fresh, old, spp, mode, amps, squares=None):
    """(pixels beyond, largest ratio, bit-identical) of a fresh render against the committed
    one with the same samples, under reproduction_bound() in `mode`; `squares` marks the
    channels that hold means of squares."""
    a, b = fresh.astype(np.float64), old.astype(np.float64)
    m = np.maximum(np.abs(a), np.abs(b))
    sq = np.zeros(a.shape[-1], dtype=bool) if squares is None else np.asarray(squares)
    bound = np.where(sq, reproduction_bound(m, spp, mode, amps, True),
                     reproduction_bound(m, spp, mode, amps, False))
    d = np.abs(a - b)
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = np.where(d == 0, 0.0, np.where(bound > 0, d / bound, np.inf))
    per_pixel = ratio.max(axis=-1)
    return (int((per_pixel > 1.0).sum()), float(per_pixel.max()),
            bool(np.array_equal(fresh.astype(np.float32), old.astype(np.float32))))


def render_deterministic(doc):
    mean, _ = bridge.render(doc, GRID_N * GRID_N, 'stratified_grid', 0)
    return mean


def render_statistical(doc, seed):
    return bridge.render_moments(doc, STAT_SPP, 'independent', seed)


def metadata(scene, sampler, spp, seed):
    return {'refshade_source': scene, 'mitsuba_version': bridge_versions()['mitsuba'],
            'mitsuba_variant': bridge.VARIANT, 'mitsuba_integrator': 'gl_direct',
            'mitsuba_sampler': sampler, 'spp': spp, 'seed': seed, 'rfilter': 'box'}


def bridge_versions():
    mi = bridge.init_mitsuba()
    import drjit as dr
    return {'mitsuba': mi.__version__, 'drjit': dr.__version__}


def make(names):
    os.makedirs(REFS, exist_ok=True)
    versions = bridge_versions()
    cpu = host_cpu.identity()
    commit = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    entries = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            start = time.perf_counter()
            scene, json_path = export(name, tmp)
            doc = bridge.load_scene(json_path)
            entry = {'name': name, 'scene': scene, 'scene_sha256': sha256(os.path.join(ROOT, scene)),
                     'export_file': write_export(json_path, name),
                     'export_sha256': sha256(json_path),
                     'width': doc['camera']['width'], 'height': doc['camera']['height']}
            det_file = f'{name}.grid{GRID_N}.exr'
            mean = render_deterministic(doc)
            write_exr(os.path.join(REFS, det_file), [mean], MEAN_CHANNELS,
                      metadata(scene, f'stratified (jitter=false, {GRID_N}x{GRID_N})',
                               GRID_N * GRID_N, 0))
            entry['deterministic'] = {
                'file': det_file, 'mitsuba': versions['mitsuba'], 'variant': bridge.VARIANT,
                'sampler': 'stratified', 'jitter': False, 'grid_n': GRID_N,
                'spp': GRID_N * GRID_N, 'seed': 0, 'channels': MEAN_CHANNELS, 'cpu': cpu,
                'sha256': sha256(os.path.join(REFS, det_file))}
            entry['statistical'] = []
            stats = []
            for seed in STAT_SEEDS:
                stat_file = f'{name}.independent.seed{seed}.exr'
                mean, sq = render_statistical(doc, seed)
                stats.append((mean, sq))
                write_exr(os.path.join(REFS, stat_file), [mean, sq], MEAN_CHANNELS + SQUARE_CHANNELS,
                          metadata(scene, 'independent', STAT_SPP, seed))
                entry['statistical'].append({
                    'file': stat_file, 'mitsuba': versions['mitsuba'], 'variant': bridge.VARIANT,
                    'sampler': 'independent', 'spp': STAT_SPP, 'seed': seed,
                    'channels': MEAN_CHANNELS + SQUARE_CHANNELS, 'cpu': cpu,
                    'sha256': sha256(os.path.join(REFS, stat_file))})
            (m1, s1), (m2, s2) = stats
            z = zscore(m1, s1, STAT_SPP, m2, s2, STAT_SPP, STAT_SPP)
            zc = z_critical(z.size)
            print(f'{name}: {time.perf_counter() - start:.1f} s; Mitsuba seed {STAT_SEEDS[0]} vs '
                  f'{STAT_SEEDS[1]}: max |z| {z.max():.2f} (Bonferroni critical {zc:.2f}), '
                  f'{int((z > zc).sum())} pixel-channels beyond')
            entries.append(entry)
    manifest = {
        'format': 'refshade-mitsuba-references', 'version': 1,
        'generated_by': 'tests/mitsuba/make_refs.sh',
        'mitsuba': versions['mitsuba'], 'drjit': versions['drjit'], 'variant': bridge.VARIANT,
        'integrator': 'gl_direct (tests/mitsuba/plugins)', 'rfilter': 'box',
        'film': 'hdrfilm, float32, premultiplied RGBA (render.py)',
        'refshade_commit': commit,
        'cpu': cpu,
        'scenes': entries,
    }
    with open(MANIFEST, 'w') as f:
        json.dump(manifest, f, indent=1)
        f.write('\n')
    print(f'wrote {rel(MANIFEST)} ({len(entries)} scenes)')


def check(strict=False):
    failures = []
    mode = 'strict' if strict else 'portable'

    def fail(msg):
        failures.append(msg)
        print('FAIL ' + msg)

    if not os.path.exists(MANIFEST):
        print(f'make_refs.py --check: {rel(MANIFEST)} is missing; run tests/mitsuba/make_refs.sh')
        return 1
    with open(MANIFEST) as f:
        manifest = json.load(f)
    here = host_cpu.identity()
    maker = manifest.get('cpu', {})
    same_cpu = host_cpu.same_kind(maker, here)
    print(f'references made on: {host_cpu.describe(maker)}')
    print(f'this machine:       {host_cpu.describe(here)}'
          f' ({"the same kind" if same_cpu else "another kind"}; {mode} bound)')
    if strict and not same_cpu:
        fail('--strict applies the same-machine bound only on the kind of CPU that made the '
             'references; '
             'this is another kind: use the portable check (no --strict), or remake the '
             'references here (bash tests/mitsuba/make_refs.sh)')
        return 1
    versions = bridge_versions()
    for key in ('mitsuba', 'drjit'):
        if manifest.get(key) != versions[key]:
            fail(f'manifest: made with {key} {manifest.get(key)}, this environment has '
                 f'{versions[key]} (tests/mitsuba/requirements.txt)')
    if manifest.get('variant') != bridge.VARIANT:
        fail(f'manifest: variant {manifest.get("variant")}, render.py uses {bridge.VARIANT}')
    listed = [e['name'] for e in manifest['scenes']]
    if listed != SCENES:
        fail(f'manifest lists {listed}, make_refs.py has {SCENES}: rerun make_refs.sh')
    drifted = []
    with tempfile.TemporaryDirectory() as tmp:
        for entry in manifest['scenes']:
            name = entry['name']
            start = time.perf_counter()
            files = [entry['deterministic']] + entry['statistical']
            bad = False
            for ref in files:
                path = os.path.join(REFS, ref['file'])
                if not os.path.exists(path):
                    fail(f'{name}: {rel(path)} is missing')
                    bad = True
                elif sha256(path) != ref['sha256']:
                    fail(f'{name}: {rel(path)}: sha256 {sha256(path)} differs from the '
                         f'manifest\'s {ref["sha256"]}: the file was changed after it was made')
                    bad = True
            if sha256(os.path.join(ROOT, entry['scene'])) != entry['scene_sha256']:
                fail(f'{name}: {entry["scene"]} changed since the references were made; rerun '
                     'tests/mitsuba/make_refs.sh')
                bad = True
            committed_export = os.path.join(REFS, entry.get('export_file', f'{name}.export.json.gz'))
            if not os.path.exists(committed_export):
                fail(f'{name}: {rel(committed_export)} (the export the references were rendered '
                     'from) is missing; rerun tests/mitsuba/make_refs.sh')
                continue
            with gzip.open(committed_export, 'rb') as f:
                committed_bytes = f.read()
            if hashlib.sha256(committed_bytes).hexdigest() != entry['export_sha256']:
                fail(f'{name}: {rel(committed_export)} is not the export recorded in the manifest '
                     '(sha256 of its content differs)')
                continue
            scene, json_path = export(name, tmp)
            export_msg = 'export byte-identical'
            if sha256(json_path) != entry['export_sha256']:
                # Bytes are defined to match only where refshade's export uses correctly rounded
                # operations; tessellation takes sin and cos from the C library, whose CPU
                # variants may differ in the last bit, which can round an f32 vertex the other way.
                with open(json_path) as f:
                    fresh_doc = json.load(f)
                try:
                    count, worst, first = export_differences(fresh_doc, json.loads(committed_bytes))
                except ValueError as e:
                    count, worst, first = -1, math.inf, str(e)
                if count < 0 or worst > EXPORT_RTOL:
                    fail(f'{name}: `refshade export {scene}` now writes a different resolved scene '
                         f'than the one the references were rendered from ({first}): the scene '
                         'or refshade\'s export changed; rerun tests/mitsuba/make_refs.sh')
                    continue
                export_msg = (f'export: {count} numbers within rounding of the committed one '
                              f'(largest {worst:.2g} relative, {first})')
            # Mitsuba renders the committed export: the exact input of the references.
            committed_json = os.path.join(tmp, f'{name}.committed.json')
            with open(committed_json, 'wb') as f:
                f.write(committed_bytes)
            doc = bridge.load_scene(committed_json)
            amps = amplitudes(doc)

            det = entry['deterministic']
            old = read_exr(os.path.join(REFS, det['file']))
            fresh = render_deterministic(doc)
            old = np.stack([old[ch] for ch in MEAN_CHANNELS], axis=-1)
            beyond, worst, identical = reproduction(fresh, old, det['spp'], mode, amps)
            det_msg = 'bit-identical' if identical else (
                f'{beyond} pixels beyond the {mode} bound, max |diff| / bound {worst:.3g}')
            if beyond > REPRODUCE_ALLOWED * fresh.shape[0] * fresh.shape[1]:
                drifted.append(name)
                fail(f'{name}: {det["file"]}: {beyond} pixels of a fresh render differ from the '
                     f'committed file by more than the {mode} bound (up to {worst:.3g} x)')

            stat_msgs = []
            squares = [False] * len(MEAN_CHANNELS) + [True] * len(SQUARE_CHANNELS)
            for ref in entry['statistical']:
                old = read_exr(os.path.join(REFS, ref['file']))
                mean, sq = render_statistical(doc, ref['seed'])
                old_mean = np.stack([old[ch] for ch in MEAN_CHANNELS], axis=-1)
                old_sq = np.stack([old[ch] for ch in SQUARE_CHANNELS], axis=-1)
                n = ref['spp']
                beyond, worst, same = reproduction(np.concatenate([mean, sq], axis=-1),
                                                   np.concatenate([old_mean, old_sq], axis=-1), n,
                                                   mode, amps, squares)
                z = zscore(mean.astype(np.float64), sq.astype(np.float64), n, old_mean, old_sq, n, n)
                zc = z_critical(z.size)
                z_beyond = int((z > zc).sum())
                stat_msgs.append(f'seed {ref["seed"]}: ' + ('bit-identical' if same else
                                 f'{beyond} pixels beyond the {mode} bound (max {worst:.3g} x), '
                                 f'max |z| {z.max():.2f} (critical {zc:.2f})'))
                if beyond > REPRODUCE_ALLOWED * mean.shape[0] * mean.shape[1]:
                    drifted.append(name)
                    fail(f'{name}: {ref["file"]}: {beyond} pixels of a fresh render at the same '
                         f'seed {ref["seed"]} differ from the committed file by more than the '
                         f'{mode} bound (up to {worst:.3g} x)')
                if z_beyond:
                    drifted.append(name)
                    fail(f'{name}: {ref["file"]}: {z_beyond} pixel-channels of a fresh render at '
                         f'seed {ref["seed"]} differ beyond the Bonferroni noise bound '
                         f'|z| > {zc:.2f} (max {z.max():.3g})')
            print(f'{name}: {time.perf_counter() - start:.1f} s; {export_msg}; deterministic '
                  f'{det_msg}; ' + '; '.join(stat_msgs))
    if failures:
        print(f'\nmake_refs.py --check: {len(failures)} failure(s) (above).')
        if drifted:
            print(explain_drift(sorted(set(drifted)), mode, same_cpu))
        return 1
    print(f'make_refs.py --check: all {len(manifest["scenes"])} scenes match fresh Mitsuba renders '
          f'({mode} bound)')
    return 0


def explain_drift(names, mode, same_cpu):
    """What a fresh render beyond the bound most likely means, most likely cause first."""
    causes = [
        'the Mitsuba bridge renders these scenes differently from when the references were '
        'made: tests/mitsuba/render.py or plugins/ changed (git log -- tests/mitsuba); if the '
        'change is intended, remake the references (bash tests/mitsuba/make_refs.sh) and '
        'commit them',
    ]
    if mode == 'strict':
        causes.append('on this CPU the strict bound assumes the same compiled kernels; LLVM '
                      '(libllvm19) or Dr.Jit differ from the ones that made the references')
    elif not same_cpu:
        causes.append('this CPU\'s compiled code differs from the references\' CPU by more than '
                      'CPU_DELTA allows (a new instruction-set path in Dr.Jit or Embree): '
                      'compare with `--strict` on the references\' kind of CPU before widening '
                      'the bound')
    return (f'{", ".join(names)}: a fresh Mitsuba render differs from the committed file beyond '
            f'what differs between runs and CPUs. Most likely:\n'
            + '\n'.join(f'  {i + 1}. {c}' for i, c in enumerate(causes)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--check', action='store_true',
                        help='re-render into a temp dir and compare with the committed files')
    parser.add_argument('--strict', action='store_true',
                        help='with --check: the same-machine bound (only the film\'s summation '
                             'order may differ), for the CPU that made the references')
    args = parser.parse_args()
    if args.strict and not args.check:
        parser.error('--strict needs --check')
    if args.check:
        return check(strict=args.strict)
    make(SCENES)
    return 0


if __name__ == '__main__':
    sys.exit(main())
