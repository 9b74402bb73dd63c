"""Regressions found by reviewing the fast paths on inputs the other tests do not reach.

Each test names the property that broke; the values compared come from the
plain computations (``analyze_grasp``), never from hard-coded answers.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from icr_opt import analyze_grasp, certify_many, load_object


@pytest.mark.parametrize("name, mu, grasp", [
    ("paper_ex3", 1e-14, [(0, 19), (0, 104), (1, 23), (1, 103), (2, 131), (2, 115), (3, 57), (3, 121)]),
    ("palm_two_fingers", 1e-12, [(0, 4), (0, 148), (1, 39), (1, 14), (2, 42), (2, 58), (3, 65), (3, 76), (4, 60),
                                 (4, 51)]),
])
@pytest.mark.parametrize("certificates", [False, True])
def test_certify_many_is_silent_when_qhull_fails_on_a_grasp(name, mu, grasp, certificates):
    """Nearly coincident primitives (μ ≈ 1e-14) make Qhull fail on the whole point set: the batch's padded
    facet array then holds a row of infinite offsets (and zero normals), which must not emit a RuntimeWarning
    (inf − inf; with certificates, 0 / 0 when normalizing the nearest facet's normal)."""
    obj = load_object(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = certify_many(obj, [grasp, grasp[:-1]], mu=mu, certificates=certificates)
        margins = res.margin
    for b, g in enumerate([grasp, grasp[:-1]]):
        a = analyze_grasp(obj, g, mu=mu)
        assert bool(res.force_closure[b]) == a.force_closure
        assert res.quality[b] == pytest.approx(a.quality, rel=1e-9, abs=1e-12)
        assert np.isfinite(margins[b])
