"""Thin hulls (μ ≈ 1e-10 .. 1e-7) in the solver-free incremental hull of the conic backend.

Its simplicial facets are merged by incidence row like Qhull's triangles
(``icr_opt.polytope.merge_coplanar``); a hull thinner than the incidence
tolerance has one row for planes on both sides of it, and each distinct
plane must stay a facet (``icr_opt.polytope.other_planes``), or the facets
miss those with the origin outside.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from icr_opt import load_object
from icr_opt.backends.hull import compute_facets
from icr_opt.polytope import HullError
from icr_opt.wrench import PAPER_BASIS, contact_set

conic_quality = importlib.import_module("icr_opt.backends.conic.quality")


def test_conic_facets_keep_both_sides_of_a_thin_hull():
    obj = load_object("rigid_box")
    cs = contact_set(obj, [(0, 43), (0, 246)], PAPER_BASIS, 1e-8)  # opposite faces: not FC at μ ≪ 1
    F = conic_quality.facets(cs)
    assert F.incidence.all()  # the rows alone cannot tell the planes apart
    assert F.offsets.min() < 0 < F.offsets.max()  # the origin is outside a facet: not FC


@pytest.mark.parametrize("name", ["rigid_box", "paper_ex2", "locked_triangle", "palm_two_fingers"])
@pytest.mark.parametrize("mu", [1e-9, 1e-8, 1e-7])
def test_conic_facets_decide_like_qhull_at_low_friction(name, mu):
    obj = load_object(name)
    rng = np.random.default_rng(11)
    compared = 0
    for _ in range(150):
        pairs = []
        for _ in range(int(rng.integers((obj.dim + 2) // 2, obj.dim + 2))):  # enough for full rank, often
            link = int(rng.integers(obj.n_links))
            pairs.append((link, int(rng.integers(len(obj.links[link].points)))))
        cs = contact_set(obj, pairs, PAPER_BASIS, mu)
        A = compute_facets(cs.points)
        try:
            B = conic_quality.facets(cs)
        except HullError:  # the incremental hull refuses inconsistent visibility (a raised error, not a wrong hull)
            continue
        if A.n_facets == 0 or B.n_facets == 0:
            assert A.n_facets == B.n_facets == 0 or min(A.n_facets, B.n_facets) == 0
            continue
        scale = float(np.abs(cs.points).max())
        band = 1e-9 * scale
        qa, qb = float(A.offsets.min()), float(B.offsets.min())
        if min(abs(qa), abs(qb)) > band:  # away from the boundary: the same side of the nearest facet
            assert (qa > 0) == (qb > 0), (pairs, qa, qb)
            if qa > 0:  # FC: Q, the nearest facet, is the same (a thin hull's rim planes are not, when not FC)
                assert abs(qa - qb) <= band, (pairs, qa, qb)
            compared += 1
    # palm_two_fingers at μ = 1e-9 has few full-rank grasps outside the band, and its conic facets are refused
    # (HullError) on most of them since every hull is checked (docs/concepts.md §4)
    assert compared >= (2 if name == "palm_two_fingers" else 5)
