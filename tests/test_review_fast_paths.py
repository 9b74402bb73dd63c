"""Regressions found by reviewing the fast paths on inputs the other tests do not reach.

Each test names the property that broke; the values compared come from the
plain computations (``analyze_grasp``), never from hard-coded answers.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from icr_opt import analyze_grasp, certify_many, load_object
from icr_opt.tolerance import DEFAULT, SOLVER_SLACK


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


def _almost_solved_sets():
    import json
    from pathlib import Path

    from icr_opt.wrench import ContactSet

    data = json.loads((Path(__file__).parent / "data" / "review_conic_almost_solved.json").read_text())
    return [ContactSet.from_arrays(np.array(v["G"]), v["mu"]) for k, v in sorted(data.items()) if k != "description"]


def _exact_margin(points):
    """The margin LP's optimum of column-normalized ``points`` (N, d), solved and proven exactly in numpy."""
    from icr_opt.certificates import _basis_vertex, _simplex_bases

    X = points / np.abs(points).max(axis=0)
    basis, found = _simplex_bases(X[None])
    ok, t, _, _ = _basis_vertex(X[None], basis)
    assert found[0] and ok[0]
    return float(t[0])


def test_batched_conic_margin_is_the_exact_optimum_where_clarabel_ends_almost_solved():
    from icr_opt.backends.conic import fc as conic_fc
    from icr_opt.batch import _conic_batch

    for cs in _almost_solved_sets():
        exact = _exact_margin(cs.points)
        one = conic_fc.force_closure(cs)
        fc, _, margin, _, _ = _conic_batch(np.asarray(cs.G)[None], float(cs.mu[0]), DEFAULT, False, 32, False,
                                        np.arange(1))
        assert bool(fc[0]) == one.force_closure and margin[0] == pytest.approx(exact, rel=1e-12)


def test_conic_margin_is_accurate_where_clarabel_ends_almost_solved():
    from icr_opt.backends.conic import fc as conic_fc

    for cs in _almost_solved_sets():
        exact = _exact_margin(cs.points)
        assert conic_fc.force_closure(cs).margin == pytest.approx(exact, rel=SOLVER_SLACK * DEFAULT.solver)
