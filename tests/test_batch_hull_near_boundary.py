"""icr_opt.batch_hull near the hull's boundary: small margins are the backend's, not rounded to 0.

The built-in grasp sets of tests/test_batch.py hold no grasp whose origin
lies just outside its hull (their screened margins are either rounding, about
1e-15, or far from 0), so a review found that a rounding width of 1e-4
instead of 1e-13 in ``outside_margins`` passed every test.  Here the origin is put just beyond the middle of
a facet of random point sets, at depths from 1e-5 to 1e-2 (just above the
``MIN_DISTANCE`` below which the backend decides), and the margins must be
the hull backend's (1e-9 relative), with and without a separating direction.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from icr_opt.backends.hull import compute_facets, fc_margin
from icr_opt.batch_hull import outside_margins


def _origin_beyond_a_facet(rng, N: int, d: int, depth: float) -> np.ndarray:
    """``N`` points of ``R^d`` with the origin at ``depth`` beyond the centre of one facet of their hull."""
    X = rng.normal(size=(N, d))
    hull = ConvexHull(X)
    f = int(rng.integers(len(hull.simplices)))
    centre = X[hull.simplices[f]].mean(axis=0)
    return X - centre - depth * hull.equations[f, :d]


def test_margins_just_outside_the_hull_are_the_backends():
    rng = np.random.default_rng(11)
    checked = 0
    for d in (3, 4, 6):
        for N in (2 * d, 4 * d):
            sets = [_origin_beyond_a_facet(rng, N, d, 10.0 ** rng.uniform(-5, -2)) for _ in range(12)]
            ref, dirs = [], []
            for X in sets:
                m, _, u = fc_margin(X, compute_facets(X))
                ref.append(m)
                dirs.append(u)
            ref = np.array(ref)
            assert np.all(ref < 0) and np.all(ref > -1e-2)
            P = np.stack(sets)
            for directions in (None, np.array(dirs)):
                got = outside_margins(P, directions=directions)
                settled = np.isfinite(got)
                checked += int(np.sum(settled))
                assert np.allclose(got[settled], ref[settled], rtol=1e-9, atol=1e-14), (d, N, got, ref)
    assert checked >= 60   # most are settled, at margins well above rounding


def test_inverses_of_a_stack_with_singular_matrices_are_nan_only_there():
    """A repeated point (two contacts on one sample) makes a matrix of the stack exactly singular: that one is
    NaN, every other is its own inverse (found without halving the stack down to the singular one)."""
    from icr_opt.batch_hull import _inverses

    rng = np.random.default_rng(3)
    A = rng.normal(size=(9, 5, 5))
    A[2, 1] = A[2, 3]                      # two equal rows
    A[7] = 0.0                             # all zero
    A[5, :, 4] = 2.0 * A[5, :, 0]          # two dependent columns
    got = _inverses(A)
    for m in range(A.shape[0]):
        if m in (2, 5, 7):
            assert np.all(np.isnan(got[m])), m
        else:
            assert np.allclose(got[m] @ A[m], np.eye(5), atol=1e-10), m
            assert np.array_equal(got[m], np.linalg.inv(A[m])) or np.allclose(got[m], np.linalg.inv(A[m]),
                                                                             rtol=1e-12, atol=0), m
    assert _inverses(np.zeros((0, 3, 3))).shape == (0, 3, 3)
