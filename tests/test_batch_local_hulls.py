"""The closed-form small hulls of icr_opt.batch_local_hulls (``_local_facets``, ``_local_hulls``).

The hull of the ``d + 1`` simplex points near the nearest point and up to
three more is computed by trying every ``d``-subset in the simplex's
barycentric coordinates.  Here its facets are compared with Qhull's on the
same points (none missed, none extra), its refusals are checked on
degenerate sets (a point on a facet's hyperplane, affinely dependent
subsets), and the margins it settles (with one, two and three extra points)
with the hull backend's on point sets shaped like grasps: blocks of points
in a linear subspace (contacts on the first links have zero torques on the
others), repeated points, integer lattices.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import icr_opt.batch_hull as bh
import icr_opt.batch_local_hulls as blh
from icr_opt.backends.hull import compute_facets, fc_margin


def _frame(Y: np.ndarray, V: np.ndarray) -> np.ndarray:
    M = np.ones((len(V), Y.shape[1] + 1))
    M[:, :-1] = Y[V]
    return np.linalg.inv(M)


@pytest.mark.parametrize("d", [3, 4, 6, 7])
@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_local_facets_are_qhulls_facets(d, k):
    rng = np.random.default_rng(100 * d + k)
    G = 25
    Y = rng.normal(size=(G, d + 1 + k + 3, d))
    V = np.tile(np.arange(d + 1), (G, 1))
    Q = np.tile(np.arange(d + 1, d + 1 + k), (G, 1))
    Minv = np.stack([_frame(Y[g], V[g]) for g in range(G)])
    normal, h, facet, unsure, face, reach = blh._local_facets(Y, Minv, V, Q)
    assert np.all(np.isnan(reach)) and not unsure.any()   # random points: every subset independent, signs clear
    for g in range(G):
        C = np.concatenate([V[g], Q[g]])
        hull = ConvexHull(Y[g, C])
        want = {frozenset(C[s].tolist()) for s in hull.simplices}
        got = {frozenset(face[g, f].tolist()) for f in np.flatnonzero(facet[g])}
        assert got == want, (d, k, g)
        for f in np.flatnonzero(facet[g]):             # the hyperplane through the face, every point inside
            assert np.allclose(Y[g, face[g, f]] @ normal[g, f], h[g, f], atol=1e-10)
            assert np.all(Y[g, C] @ normal[g, f] <= h[g, f] + 1e-10)
            assert np.linalg.norm(normal[g, f]) == pytest.approx(1.0)


def test_local_facets_flag_points_on_a_hyperplane_and_bound_dependent_subsets():
    """A point on a subset's hyperplane makes that subset unsure (not a facet, not ruled out); an affinely
    dependent subset is no facet, and its ``reach`` (a point of its affine hull, rounding included) is at
    least the distance from the origin to that hull, which bounds the offset of any hyperplane through it."""
    rng = np.random.default_rng(5)
    d = 4
    Y = rng.normal(size=(3, 8, d))
    Y[0, 5] = np.array([0.4, 0.3, 0.2, 0.1]) @ Y[0, :4]                # on the plane of vertices 0..3
    Y[1, 5] = 0.3 * Y[1, 0] + 0.7 * Y[1, 1]                             # on the edge 0-1: dependent subsets
    Y[2, 6] = Y[2, 5]                                                    # a repeated extra point
    V = np.tile(np.arange(d + 1), (3, 1))
    Minv = np.stack([_frame(Y[g], V[g]) for g in range(3)])
    _, _, facet, unsure, face, reach = blh._local_facets(Y[:1], Minv[:1], V[:1], np.array([[5]]))
    on_plane = [f for f in range(face.shape[1]) if set(face[0, f]) == {0, 1, 2, 3}]
    assert len(on_plane) == 1 and unsure[0, on_plane].all() and not facet[0, on_plane].any()
    assert np.all(np.isnan(reach))
    _, _, facet, unsure, face, reach = blh._local_facets(Y, Minv, V, np.array([[5, 6]] * 3))
    for g in (1, 2):
        dep = np.flatnonzero(~np.isnan(reach[g]))
        assert dep.size and not facet[g, dep].any()
        for f in dep:
            S = Y[g, face[g, f]]
            # the distance from the origin to the affine hull of S, by least squares on a basis of it
            E = S[1:] - S[0]
            u, sv, vt = np.linalg.svd(E)
            B = vt[: int(np.sum(sv > 1e-9 * sv[0]))]
            y = S[0] - (S[0] @ B.T) @ B
            assert reach[g, f] >= np.linalg.norm(y) - 1e-12


def _grasp_like_sets(rng, kind: int, B: int, N: int, d: int) -> np.ndarray:
    P = rng.normal(size=(B, N, d))
    if kind == 1:                     # a block in a linear subspace, as contacts on the first links
        m = int(rng.integers(d // 2, N))
        P[:, :m, -1] = 0.0
        P[:, : m // 2, -2] = 0.0
    elif kind == 2:                   # a repeated point, as two contacts on one sample
        P[:, 1] = P[:, 0]
    elif kind == 3:                   # integer lattice: many coplanar points
        P = rng.integers(-2, 3, size=(B, N, d)).astype(float)
    return P + rng.normal(size=(B, 1, d)) * rng.uniform(0.5, 3.0)   # the origin mostly outside


def test_margins_of_the_closed_form_hulls_are_the_backends(monkeypatch):
    """Margins settled without any Qhull run on candidates (``candidates=False``) equal the hull backend's,
    including grasps settled only after one, two and three points were added to the simplex."""
    real = blh._local_facets
    extra_used = set()
    dependent_seen = []

    def recording(Y, Minv, V, Q):
        extra_used.add(Q.shape[1])
        out = real(Y, Minv, V, Q)
        dependent_seen.append(bool(np.any(~np.isnan(out[5]))))
        return out

    monkeypatch.setattr(blh, "_local_facets", recording)
    rng = np.random.default_rng(11)
    settled = 0
    for trial in range(24):
        d = 3 + trial % 5
        N = int(rng.integers(d + 3, 2 * d + 4))
        P = _grasp_like_sets(rng, trial % 4, 30, N, d)
        ref = np.array([fc_margin(P[b], compute_facets(P[b]))[0] for b in range(len(P))])
        got = bh.outside_margins(P, candidates=False)
        ok = np.isfinite(got)
        settled += int(ok.sum())
        assert np.allclose(got[ok], ref[ok], rtol=1e-9, atol=1e-12), (trial, d, N)
    assert settled >= 300
    assert extra_used >= {0, 1, 2, 3}
    assert any(dependent_seen)                       # affinely dependent subsets were met (and bounded)
