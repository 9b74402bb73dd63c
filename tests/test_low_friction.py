"""Force closure and Q at very low friction (μ ≈ 1e-12 .. 1e-6): hull and conic agree.

At such μ each contact's two primitive wrenches are nearly equal; in margin
coordinates the hull of a grasp can be thinner than the incidence tolerance
while still full-dimensional, so every point is incident to every Qhull
plane.  Planes with one incidence row are one facet only when they are the
same plane (``icr_opt.backends.hull._same_planes_only``); before, all
planes but the first were dropped and grasps with the origin outside the
hull were called force closure.
"""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt import analyze_grasp, load_object
from icr_opt.backends import get_backend
from icr_opt.backends.hull import compute_facets
from icr_opt.batch import certify_many
from icr_opt.errors import IcrError
from icr_opt.tolerance import DEFAULT
from icr_opt.wrench import contact_set

HULL, CONIC = get_backend("hull"), get_backend("conic")
BOX_PAIR = [(0, 43), (0, 246)]  # two contacts on rigid_box: not FC at any μ ≪ 1


def test_thin_hull_keeps_the_facets_with_the_origin_outside():
    obj = load_object("rigid_box")
    cs = contact_set(obj, BOX_PAIR, mu=1e-8)
    F = compute_facets(cs.points)
    # a thin tetrahedron (4 points, d = 3): at least its two large opposite faces, one on each side of the origin
    assert F.n_facets >= 2
    assert F.incidence.all()  # every point within tolerance of every plane: the rows alone cannot tell facets apart
    assert F.margins.min() < -0.1 < 0.1 < F.margins.max()
    # every kept facet supports the points (no point beyond a plane by more than the incidence tolerance)
    scale = np.abs(cs.points).max()
    assert np.all(cs.points @ F.normals.T - F.offsets <= DEFAULT.incidence * scale * 10)


def test_low_friction_box_pair_is_not_force_closure_in_every_path():
    obj = load_object("rigid_box")
    for backend in ("hull", "conic"):
        r = analyze_grasp(obj, BOX_PAIR, backend, mu=1e-8)
        assert not r.force_closure and r.quality == 0.0 and r.fc.margin < -0.1, backend
    batch = certify_many(obj, [BOX_PAIR], "hull", mu=1e-8)
    assert not batch.force_closure[0] and batch.quality[0] == 0.0
    assert batch.margin[0] < -0.1  # the lazily computed margin agrees with the verdict
    full = certify_many(obj, [BOX_PAIR], "hull", mu=1e-8, margins=True, certificates=True)
    assert not full.force_closure[0] and full.margin[0] < -0.1


def _random_pairs(obj, rng, k):
    out = []
    for _ in range(k):
        link = int(rng.integers(obj.n_links))
        out.append((link, int(rng.integers(len(obj.links[link].points)))))
    return out


@pytest.mark.parametrize("name", ["rigid_box", "locked_triangle", "palm_two_fingers", "paper_ex2", "slider",
                                  "rigid_ellipse"])
def test_hull_and_conic_agree_at_low_friction(name):
    """Random grasps at μ ∈ {1e-10, 1e-8, 1e-7}: the same verdict wherever the conic margin is clear of the band."""
    obj = load_object(name)
    rng = np.random.default_rng(11)
    compared = fc = 0
    for mu in (1e-10, 1e-8, 1e-7):
        for _ in range(60):
            cs = contact_set(obj, _random_pairs(obj, rng, int(rng.integers(2, 7))), mu=mu)
            h = HULL.force_closure(cs)
            try:
                c = CONIC.force_closure(cs)
            except IcrError:
                continue
            if abs(c.margin) <= DEFAULT.margin_band:
                continue
            compared += 1
            fc += c.force_closure
            assert h.force_closure == c.force_closure, (name, mu, cs.k, h.margin, c.margin)
            if h.rank == cs.dim:  # a rank-deficient grasp's margin is 0 on the hull backend
                assert (h.margin > 0) == (c.margin > 0), (name, mu, cs.k, h.margin, c.margin)
    assert compared >= 120
    if name in ("rigid_box", "locked_triangle", "rigid_ellipse"):
        assert fc > 0  # FC grasps in the sample too, not only non-FC ones


def _compare_redundancy(obj, grasp) -> int:
    from icr_opt.icr import redundant_contacts, redundant_contacts_plain

    g = grasp.resolve(obj)
    cs = contact_set(obj, g.pairs())
    F = HULL.facets(cs)
    assert CONIC.force_closure(cs).force_closure  # the search's grasp is FC for the other backend too
    for fraction in (0.3, 0.7, 1.0):
        q = fraction * float(F.offsets.min())
        assert redundant_contacts(obj, g, q, HULL, cs=cs, facets=F) == redundant_contacts_plain(obj, g, q, HULL)
    return 3


def test_fast_redundancy_equals_plain_on_a_thin_hull():
    """A star and a convex link at μ = 1e-9 (the search once returned a grasp whose hull was thin, not FC)."""
    from strategies import build_object

    from icr_opt.search import find_fc_grasp

    obj = build_object(("star", "convex"), 1e-9, 112227987, 38, name="thin")
    _compare_redundancy(obj, find_fc_grasp(obj, [3, 2], seed=0).grasp)


@pytest.mark.slow
def test_fast_redundancy_equals_plain_at_nearly_zero_friction():
    """μ = 1e-9 on unseen random chains: thin hulls, where the merged facets decided the fast test wrongly."""
    from strategies import build_object, default_counts

    from icr_opt.search import find_fc_grasp

    rng = np.random.default_rng(7)
    shapes = ("convex", "star", "ellipse")
    compared = 0
    for i in range(12):
        kinds = tuple(shapes[j] for j in rng.integers(0, 3, int(rng.integers(1, 4))))
        obj = build_object(kinds, 1e-9, int(rng.integers(2**31)), int(rng.integers(24, 60)), name=f"chain{i}")
        for seed in range(3):
            counts = [c + int(rng.integers(0, 2)) for c in (obj.default_contacts or default_counts(obj.n_links))]
            try:
                g = find_fc_grasp(obj, counts, seed=seed).grasp
            except IcrError:
                continue
            compared += _compare_redundancy(obj, g)
    assert compared >= 60
