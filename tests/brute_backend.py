"""A test backend built on the protocol alone: brute-force facet enumeration, no Qhull, no solver.

It shows that a new backend is one module plus one registry line
(:func:`icr_opt.backends.register_backend`): it implements only the
protocol's required members (``name``, the capability flags, ``facets``,
``force_closure``, ``is_force_closure``, ``quality``, ``cone_zone_hits``) and
none of the optional ones (no batched ``certify_many``, no
``cone_link_masks``, no ``subset_qualities``), so every caller goes through
its generic path.  Meant for small grasps: the enumeration tries every
``d``-subset of the primitive wrenches (:func:`icr_opt.polytope.enumerate_facets`).

Definitions (those of ``hull``, so the answers agree): the margin is the
smallest facet margin (:func:`icr_opt.backends.base.facet_margins`), the rank
that of the column-normalized primitives, FC ``rank == d and margin >
tol.margin``, ``Q`` the smallest facet offset when FC, else 0.
"""

from __future__ import annotations

import time

import numpy as np

from icr_opt.backends.base import ForceClosureResult, QualityResult, facet_margins
from icr_opt.cone_rule import cone_zone_hits as _cone_zone_hits
from icr_opt.polytope import enumerate_facets
from icr_opt.tolerance import DEFAULT, column_scales, force_closure_verdict, numerical_rank, zone_slack
from icr_opt.wrench import primitive_wrenches

NAME = "brute"


class BruteBackend:
    """Facets of ``CH(cs.points)`` by enumeration of d-subsets; FC from the rank and the facets."""

    name = NAME
    requirement = "numpy"
    certificates = False
    exact_circular = False
    cheap_facets = False  # an enumeration: callers ask for facets only when an algorithm needs them
    numerical_solver = False

    def __init__(self):
        self.calls = {"facets": 0, "force_closure": 0, "is_force_closure": 0, "quality": 0, "cone_zone_hits": 0}

    def facets(self, cs, tol=DEFAULT):
        self.calls["facets"] += 1
        return enumerate_facets(cs.points, tol)

    def _margin_rank(self, cs, tol, F):
        points = cs.points
        rank = numerical_rank(points / column_scales(points), tol.rank_rtol) if points.shape[0] else 0
        if F.n_facets == 0:  # degenerate hull: the origin is not interior
            return 0.0, rank, -1
        margins = facet_margins(points, F)
        k = int(np.argmin(margins))
        return float(margins[k]), rank, k

    def force_closure(self, cs, tol=DEFAULT, F=None):
        self.calls["force_closure"] += 1
        t0 = time.perf_counter()
        F = self.facets(cs, tol) if F is None else F
        margin, rank, k = self._margin_rank(cs, tol, F)
        fc = force_closure_verdict(rank, cs.dim, margin, tol)
        return ForceClosureResult(fc, margin, rank, cs.dim, NAME, None, None, tol, {"total": time.perf_counter() - t0})

    def is_force_closure(self, cs, tol=DEFAULT, F=None):
        self.calls["is_force_closure"] += 1
        F = self.facets(cs, tol) if F is None else F
        margin, rank, _ = self._margin_rank(cs, tol, F)
        return force_closure_verdict(rank, cs.dim, margin, tol)

    def quality(self, cs, tol=DEFAULT, F=None, fc=None):
        self.calls["quality"] += 1
        t0 = time.perf_counter()
        F = self.facets(cs, tol) if F is None else F
        is_fc = self.force_closure(cs, tol, F).force_closure if fc is None else bool(fc.force_closure)
        # the nearest facet's plane (none for a degenerate hull); Q is its offset when FC, else 0 (exact bounds)
        k = F.nearest() if F.n_facets else None
        offset = 0.0 if k is None else float(F.offsets[k])
        q = offset if is_fc else 0.0
        upper = q if is_fc else max(offset, 0.0)
        return QualityResult(q, q, upper, None if k is None else F.normals[k].copy(), offset, is_fc, NAME, 0,
                             {"total": time.perf_counter() - t0})

    def cone_zone_hits(self, G, mu, zones, threshold, scale, tol=DEFAULT, primitives=None):
        self.calls["cone_zone_hits"] += 1
        P = primitive_wrenches(np.asarray(G, dtype=float), mu) if primitives is None else primitives
        return _cone_zone_hits(P, zones, threshold, zone_slack(scale, tol))

    def __repr__(self) -> str:
        return "<backend 'brute' (facet enumeration, tests only)>"
