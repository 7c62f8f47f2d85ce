"""Checks of make_refs.py's comparison rules (strict and portable) on small synthetic images.

    python3 -m pytest tests/opengl/test_make_refs.py
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_refs  # noqa: E402

SIZE = 64  # 4,096 pixels: COVERAGE_FLIPS_ALLOWED lets 4 of them change ids


def images():
    rng = np.random.default_rng(7)
    colour = rng.integers(2, 250, (SIZE, SIZE, 4), dtype=np.uint8)
    ids = rng.integers(0, 255, (SIZE, SIZE, 4), dtype=np.uint8)
    return colour, ids


def test_identical_images_pass_both_rules():
    c, i = images()
    assert make_refs.compare(c, c.copy(), i, i.copy(), strict=True) == (None, "identical")
    assert make_refs.compare(c, c.copy(), i, i.copy(), strict=False) == (None, "identical")


def test_one_level_passes_only_the_portable_rule():
    c, i = images()
    fresh = c.copy()
    fresh[3, 5, 0] += 1
    fresh[40, 9, 2] -= 1
    assert make_refs.compare(c, fresh, i, i, strict=True)[0] is not None
    failure, note = make_refs.compare(c, fresh, i, i, strict=False)
    assert failure is None and note.startswith("2 pixels within 1 level")


def test_two_levels_with_the_same_ids_fail_the_portable_rule():
    c, i = images()
    fresh = c.copy()
    fresh[10, 10, 1] += 2
    assert "1 pixels with the same ids" in make_refs.compare(c, fresh, i, i, strict=False)[0]


def test_coverage_flips_pass_up_to_the_allowance():
    c, i = images()
    allowed = int(make_refs.COVERAGE_FLIPS_ALLOWED * SIZE * SIZE)
    fresh, fresh_ids = c.copy(), i.copy()
    for k in range(allowed):
        fresh[k, 0] = 255 - fresh[k, 0]      # another triangle: any colour
        fresh_ids[k, 0, 0] ^= 1
    assert make_refs.compare(c, fresh, i, fresh_ids, strict=False)[0] is None
    fresh[allowed, 0] = 255 - fresh[allowed, 0]
    fresh_ids[allowed, 0, 0] ^= 1
    assert make_refs.compare(c, fresh, i, fresh_ids, strict=False)[0] is not None
