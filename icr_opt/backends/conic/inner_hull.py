"""An incremental hull whose new facet planes come from their neighbours' planes: no QR per new facet.

:class:`AdjacentHull` is the :class:`~icr_opt.polytope.IncrementalHull` of
the support-query loop of :func:`.quality.quality` (its inner polytope),
with one change: the plane of a new facet is computed from the two planes
that meet at its horizon ridge, not from its vertices.

A new facet cones a horizon ridge ``R`` to the new point ``p``.  ``R`` is
shared by a facet ``v`` that ``p`` sees and a facet ``u`` it does not; both
unit normals ``n_v, n_u`` are orthogonal to ``R``, and so is the new facet's,
so it is ``n = h_v n_u − h_u n_v`` with ``h_f = n_f · p − δ_f`` the height of
``p`` over facet ``f`` (then ``n · (p − r) = h_v h_u − h_u h_v = 0`` for a
vertex ``r`` of ``R``; with ``h_v > 0 ≥ h_u`` it points away from the
interior, as ``n_v`` and ``n_u`` do).  A handful of array operations per
added point, whatever the number of new facets, where the vertex planes
need one small QR factorization each.

The combination loses accuracy when ``n_v`` and ``n_u`` nearly cancel (a
thin wedge at ``R``): a new plane whose ``‖n‖`` is below
:data:`~icr_opt.tolerance.ADJACENT_MIN_NORM` times ``h_v − h_u`` is computed from its vertices
instead (the rounding of the combined planes then grows by at most that
factor's inverse per generation).  The callers recompute the one plane they
report from its vertices (:meth:`~icr_opt.polytope.IncrementalHull.planes_in`)
and check the hull at the end, as for the base class.
"""

from __future__ import annotations

import numpy as np

from ...errors import HullError
from ...polytope import IncrementalHull, _ridge_codes
from ...tolerance import ADJACENT_MIN_NORM

__all__ = ["ADJACENT_MIN_FACETS", "ADJACENT_MIN_NORM", "AdjacentHull"]

#: Fewer new facets than this are planed from their vertices (a QR each costs less than the neighbour lookup then).
ADJACENT_MIN_FACETS = 16



class AdjacentHull(IncrementalHull):
    """:class:`~icr_opt.polytope.IncrementalHull` with new planes from the planes at their horizon ridges.

    ``combined``: some plane so far was combined (not computed from its vertices).
    """

    combined = False

    def _new_planes(self, new_S: np.ndarray, i: int, parents: np.ndarray, positions: np.ndarray,
                    vis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if new_S.shape[0] < ADJACENT_MIN_FACETS:  # few: the QR of each costs less than the lookup
            return super()._new_planes(new_S, i, parents, positions, vis)
        S = self.simplices
        d = S.shape[1]
        codes = _ridge_codes(S, self.X.shape[0])          # (F, d): ridge opposite position k of facet f
        ridge = codes[parents, positions]                 # (M,): the horizon ridges
        hidden = np.flatnonzero(~vis)
        cu = codes[hidden].ravel()
        order = cu.argsort()
        at = np.minimum(np.searchsorted(cu[order], ridge), cu.shape[0] - 1)
        if cu.shape[0] == 0 or not np.array_equal(cu[order[at]], ridge):
            raise HullError("a horizon ridge has no facet on the hidden side (numerically inconsistent visibility)")
        nb = hidden[order[at] // d]                       # the hidden facet at each horizon ridge
        p = self.X[i]
        hv = self.normals[parents] @ p - self.offsets[parents]   # > eps: p sees them
        hu = self.normals[nb] @ p - self.offsets[nb]              # ≤ eps
        n = hv[:, None] * self.normals[nb] - hu[:, None] * self.normals[parents]
        norm = np.sqrt(np.add.reduce(n * n, axis=1))
        a = n / norm[:, None]
        bad = np.flatnonzero(~(norm >= ADJACENT_MIN_NORM * (hv - hu)))
        if bad.size:  # a thin wedge (or a non-finite value): these planes from their vertices
            a_b, _ = super()._new_planes(new_S[bad], i, parents[bad], positions[bad], vis)
            a[bad] = a_b
        self.combined = self.combined or bad.size < a.shape[0]
        return a, a @ p
