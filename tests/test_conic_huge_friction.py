"""Conic facets at huge friction: incidence and merging decided in the margin coordinates.

At ``μ ≥ 10³`` each contact's two primitives are nearly opposite
(``n ± μ t``): in column-normalized coordinates the hull of the primitives
is thinner than the incidence tolerance (paper_ex2, μ = 10⁶: singular
values 3.6 … 2.5e-7, tolerance 1.8e-7), so the conic backend used to count
a primitive 1.7·Q0 below a facet plane as incident to it and merged
distinct facets into one (24 facets where the hull has 32): zones lost
their rows and contacts missed their own regions.  Now the conic backend
decides incidence and merging as the hull backend does, in the whitened
margin coordinates (docs/concepts.md §4).  The grasps below are ones where
it used to go wrong (measured on the code before, for each: the largest
distance of an incident primitive from its facet plane, in units of Q0).
"""

from __future__ import annotations

import numpy as np
import pytest

import icr_opt
import icr_opt.icr as icr_module
from icr_opt import compute_icrs, load_object
from icr_opt.backends import get_backend
from icr_opt.polytope import grow_hull
from icr_opt.search import find_fc_grasp
from icr_opt.tolerance import DEFAULT, HULL_EPS, wrench_scale
from icr_opt.wrench import contact_set

CONIC, HULL = get_backend("conic"), get_backend("hull")

#: (object, μ, grasp); before the change: the largest distance of an incident primitive from its facet plane
#: (times Q0) and the conic / hull facet counts
CASES = [
    ("paper_ex4", 1e3, [(0, 178), (0, 47), (1, 13), (3, 36), (3, 50)]),          # 4.9e-4, 36 / 36
    ("paper_ex2", 1e4, [(0, 87), (0, 93), (1, 108), (2, 137), (2, 5)]),          # 8.0e-3, 28 / 32
    ("palm_two_fingers", 1e5, [(0, 145), (0, 103), (1, 51), (2, 27), (2, 29), (3, 12), (4, 14), (4, 11)]),  # 1.08
    ("paper_ex1", 1e6, [(0, 102), (0, 109), (1, 131), (1, 154)]),                # 1.02, regions 4, 0, 1, 1
    ("rigid_box", 1e8, [(0, 251), (0, 78), (0, 32)]),                            # 5.18, 6 / 8, regions empty
    ("paper_ex4", 1e8, [(0, 171), (0, 165), (1, 84), (3, 4), (3, 117)]),         # 4.32, 2 / 32
]
IDS = [f"{name}-{mu:g}" for name, mu, _ in CASES]

#: An incident primitive may lie this far (times Q0) from its facet plane: far below the zone slack
#: (1e-12 of the wrench scale, 3e-5·Q0 on paper_ex2 at μ = 10⁶) and far below the errors above.
INCIDENT_GAP = 1e-5


@pytest.mark.parametrize("name, mu, grasp", CASES, ids=IDS)
def test_conic_incidence_is_the_hull_incidence_at_huge_friction(name, mu, grasp):
    obj = load_object(name)
    cs = contact_set(obj, grasp, mu=mu)
    Fh, Fc = HULL.facets(cs, DEFAULT), CONIC.facets(cs, DEFAULT)
    q0 = float(Fh.offsets.min())
    assert Fc.n_facets == Fh.n_facets
    assert {r.tobytes() for r in Fc.incidence} == {r.tobytes() for r in Fh.incidence}
    assert np.array_equal(Fc.vertices, Fh.vertices)
    gap = np.abs(Fc.normals @ cs.points.T - Fc.offsets[:, None])    # original coordinates
    assert gap[Fc.incidence].max() <= INCIDENT_GAP * q0
    # every facet bounds every primitive, and every point off a facet is clearly off it
    assert np.all(Fc.normals @ cs.points.T - Fc.offsets[:, None] <= INCIDENT_GAP * q0)
    assert np.isclose(float(Fc.offsets.min()), q0, rtol=INCIDENT_GAP)


@pytest.mark.parametrize("name, mu, grasp", CASES[3:], ids=IDS[3:])
def test_conic_regions_are_the_hull_regions_at_huge_friction(name, mu, grasp):
    obj = load_object(name)
    hull = compute_icrs(obj, grasp, fraction=0.5, mu=mu)
    conic = compute_icrs(obj, grasp, fraction=0.5, mu=mu, backend="conic")
    assert [r.indices.tolist() for r in conic.regions] == [r.indices.tolist() for r in hull.regions]
    assert all(r.contact_index in r.indices for r in conic.regions)


def test_planes_in_other_coordinates_are_the_mapped_planes():
    # IncrementalHull.planes_in: each simplex's plane recomputed in linearly mapped coordinates is the
    # hull's own plane mapped over (a · x = h, y = x M  <=>  (M⁻¹ a) · y = h), outward as before
    rng = np.random.default_rng(4)
    X = rng.normal(size=(40, 4))
    H = grow_hull(X, HULL_EPS * wrench_scale(X), DEFAULT.rank_rtol)
    M = rng.normal(size=(4, 4)) + 4 * np.eye(4)
    n, h = H.planes_in(X @ M)
    m = np.linalg.solve(M, H.normals.T).T
    norm = np.linalg.norm(m, axis=1)
    assert np.allclose(n, m / norm[:, None], atol=1e-9)
    assert np.allclose(h, H.offsets / norm, atol=1e-9)
    some = np.array([3, 0, 5])
    n3, h3 = H.planes_in(X @ M, some)
    assert np.array_equal(n3, n[some]) and np.array_equal(h3, h[some])


def test_conic_cone_regions_at_huge_friction_do_not_depend_on_the_batching(monkeypatch):
    # paper_ex1, μ = 1e8: batching the LPs of both links put the stalled pair alone in a chunk (SolverError),
    # where the per-contact growth path had solved it among others.  Both paths must give the same regions.
    obj = icr_opt.load_object("paper_ex1")
    g = find_fc_grasp(obj, seed=2, mu=1e8, max_iter=400).grasp
    kw = dict(fraction=0.05, rule="cone", backend="conic", mu=1e8)
    whole = compute_icrs(obj, g, **kw)
    monkeypatch.setattr(icr_module, "WHOLE_LINK_BELOW", 0)  # every link by growth, contact by contact
    grown = compute_icrs(obj, g, **kw)
    assert [r.indices.tolist() for r in whole.regions] == [r.indices.tolist() for r in grown.regions]
    assert all(r.size > 0 for r in whole.regions)


def test_conic_regions_at_huge_friction_contain_their_contacts():
    # paper_ex2, μ = 1e6, q = 0.05 Q0: every contact's primitive in each of its zones by at least 0.95 Q0 on the
    # true hull, so every region holds its contact; hull's regions (11, 52, 1, 55, 62 samples) do.
    obj = icr_opt.load_object("paper_ex2")
    g = find_fc_grasp(obj, seed=1, mu=1e6, max_iter=400).grasp
    hull = compute_icrs(obj, g, fraction=0.05, mu=1e6)
    assert all(r.size > 0 for r in hull.regions)
    conic = compute_icrs(obj, g, fraction=0.05, mu=1e6, backend="conic")
    assert [r.contact_index in r.indices for r in conic.regions] == [True] * len(conic.regions)

