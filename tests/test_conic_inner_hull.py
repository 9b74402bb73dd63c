"""The conic Q's inner polytope with new planes combined from their neighbours' (AdjacentHull): same answers.

The planes of :class:`~icr_opt.backends.conic.inner_hull.AdjacentHull` equal
the planes through the vertices of its simplices; its hulls are those of the
base class; and conic Q with it equals conic Q without it (the private switch
``_ADJACENT`` off: the loop as before) to 1e-9 relative and hull Q to the
backends' tolerance, on random FC grasps of the 2D built-ins at their friction
and at μ = 1e-6, 1e-9 (near-coincident primitives) and 1e3, on grasps with
many contacts (where planes are combined), and when the combined path fails.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import icr_opt
from icr_opt.backends import conic, hull
from icr_opt.backends.conic import inner_hull
from icr_opt.backends.conic.inner_hull import AdjacentHull
from icr_opt.contacts import grasp_contacts
from icr_opt.errors import HullError
from icr_opt.polytope import IncrementalHull, initial_simplex
from icr_opt.search import default_contacts_per_link
from icr_opt.tolerance import BACKEND_Q_RTOL, DEFAULT, wrench_scale

conic_quality = importlib.import_module("icr_opt.backends.conic.quality")

EXAMPLES_2D = ["rigid_box", "rigid_ellipse", "paper_ex1", "paper_ex2", "paper_ex3", "paper_ex4", "four_bar",
               "slider", "palm_two_fingers", "locked_triangle", "frictionless_pair", "frictionless_polygon"]


def _fc_sets(name, n, per_link=None, seed=0, mu=None, extra=0):
    """``n`` contact sets of FC grasps drawn at random on the built-in ``name`` (``extra`` contacts per link)."""
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(seed)
    counts = default_contacts_per_link(obj) if per_link is None else [per_link] * obj.n_links
    counts = [c + extra if c else 0 for c in counts]
    links = np.repeat(np.arange(obj.n_links), counts)
    sizes = np.array([link.size for link in obj.links])
    out = []
    for _ in range(40 * n):
        pairs = list(zip(links.tolist(), rng.integers(0, sizes[links]).tolist()))
        try:
            cs = grasp_contacts(obj, pairs, mu=mu)[0]
        except icr_opt.errors.InputError:  # an unreachable sample
            continue
        if conic.force_closure(cs).force_closure:
            out.append(cs)
        if len(out) == n:
            break
    assert out, name
    return out


def _both(cs, monkeypatch, may_fail=False):
    """Conic Q with the combined planes (the default) and without (the loop as before).

    ``may_fail``: either may raise HullError (then None): a few near-degenerate grasps of the slow
    sweep (μ = 1e-6 and more contacts), where the loop as before raises it too, or only it.
    """
    out = []
    for adjacent in (True, False):
        monkeypatch.setattr(conic_quality, "_ADJACENT", adjacent)
        try:
            out.append(conic.quality(cs))
        except HullError:
            if not may_fail:
                raise
            out.append(None)
    monkeypatch.setattr(conic_quality, "_ADJACENT", True)
    return tuple(out)


def _assert_same(new, old, cs):
    """Same Q to 1e-9 (relative), same upper bound to 1e-9 relative or 1e-12 of the wrench scale; hull Q too."""
    scale = wrench_scale(cs.points)
    if new is None:  # the combined path fails only where the loop as before fails (it is then that loop)
        assert old is None
        return
    if old is not None:
        assert new.force_closure and old.force_closure
        assert abs(new.quality - old.quality) <= 1e-9 * old.quality
        assert abs(new.upper - old.upper) <= max(1e-9 * old.upper, 1e-12 * scale)
    assert np.max(cs.points @ new.normal) <= new.upper * (1 + 1e-12)
    qh = hull.quality(cs).quality
    assert abs(new.quality - qh) <= BACKEND_Q_RTOL * scale


@pytest.mark.parametrize("name", EXAMPLES_2D)
@pytest.mark.parametrize("mu", [None, 1e-6, 1e3])
def test_conic_quality_with_combined_planes_equals_before_and_hull(name, mu, monkeypatch):
    for cs in _fc_sets(name, 4, mu=mu, extra=1 if mu == 1e-6 else 0):  # nearly frictionless: one contact more
        new, old = _both(cs, monkeypatch)
        _assert_same(new, old, cs)


def test_conic_quality_of_near_coincident_primitives_is_unchanged(monkeypatch):
    """μ = 1e-9: each contact's two primitives nearly coincide (degenerate simplices; the loop as before decides)."""
    for name in ("paper_ex2", "palm_two_fingers"):
        for cs in _fc_sets(name, 3, mu=1e-9, seed=3, extra=1):
            new, old = _both(cs, monkeypatch)
            _assert_same(new, old, cs)


@pytest.mark.parametrize("name,per_link", [("palm_two_fingers", 4), ("paper_ex4", 3), ("paper_ex3", 4)])
def test_many_contacts_combine_planes_and_keep_q(name, per_link, monkeypatch):
    combined = []
    real = AdjacentHull._new_planes

    def spy(self, *args):
        out = real(self, *args)
        combined.append(self.combined)
        return out

    monkeypatch.setattr(AdjacentHull, "_new_planes", spy)
    for cs in _fc_sets(name, 3, per_link=per_link, seed=1):
        new, old = _both(cs, monkeypatch)
        _assert_same(new, old, cs)
    assert any(combined)  # the combined path ran (not only the per-vertex QR)


def _grown(cls, X, order):
    start = initial_simplex(X, DEFAULT.rank_rtol)
    eps = 1e-12 * wrench_scale(X)
    H = cls(X, start, eps)
    for i in order:
        if not H.in_hull[i]:
            H.add(int(i))
    return H


@pytest.mark.parametrize("d", [3, 5, 7])
def test_combined_planes_are_the_planes_through_the_vertices(d, monkeypatch):
    """Every plane combined from its neighbours equals the plane through its simplex's vertices; same hull."""
    monkeypatch.setattr(inner_hull, "ADJACENT_MIN_FACETS", 1)  # combine every plane
    rng = np.random.default_rng(d)
    X = rng.normal(size=(60, d))
    order = rng.permutation(60)
    H, B = _grown(AdjacentHull, X, order), _grown(IncrementalHull, X, order)
    a, h = H.planes_in(X)
    assert H.combined
    assert np.abs(H.normals - a).max() <= 1e-9 and np.abs(H.offsets - h).max() <= 1e-9
    assert sorted(map(tuple, np.sort(H.simplices, axis=1))) == sorted(map(tuple, np.sort(B.simplices, axis=1)))
    H.check(4e-12 * wrench_scale(X))


def test_thin_wedges_are_planed_from_their_vertices(monkeypatch):
    """Below ADJACENT_MIN_NORM a plane comes from its vertices: with the bar at 2 (above any ratio) every one does."""
    monkeypatch.setattr(inner_hull, "ADJACENT_MIN_FACETS", 1)
    monkeypatch.setattr(inner_hull, "ADJACENT_MIN_NORM", 2.0)  # (read from icr_opt.tolerance at import)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 5))
    order = rng.permutation(40)
    H, B = _grown(AdjacentHull, X, order), _grown(IncrementalHull, X, order)
    assert not H.combined
    assert np.array_equal(H.simplices, B.simplices) and np.array_equal(H.normals, B.normals)


def test_a_failure_of_the_combined_path_falls_back_to_the_loop_as_before(monkeypatch):
    """A HullError in the combined inner polytope is a retry the old way (never a verdict): same Q as before."""
    cs = _fc_sets("palm_two_fingers", 1, per_link=4, seed=1)[0]
    monkeypatch.setattr(conic_quality, "_ADJACENT", False)
    ref = conic.quality(cs)
    monkeypatch.setattr(conic_quality, "_ADJACENT", True)

    def broken(self, *args):
        raise HullError("inconsistent")

    monkeypatch.setattr(AdjacentHull, "_new_planes", broken)
    q = conic.quality(cs)
    assert (q.quality, q.upper, q.iterations) == (ref.quality, ref.upper, ref.iterations)


def test_a_cap_on_support_queries_keeps_the_loop_as_before(monkeypatch):
    """With ``max_iter`` the combined planes are not used: bounds and iterations are those of the loop as before."""
    cs = _fc_sets("palm_two_fingers", 1, per_link=4, seed=1)[0]
    capped = conic.quality(cs, max_iter=2)
    monkeypatch.setattr(conic_quality, "_ADJACENT", False)
    ref = conic.quality(cs, max_iter=2)
    assert (capped.quality, capped.lower, capped.upper, capped.iterations) == (ref.quality, ref.lower, ref.upper,
                                                                               ref.iterations)
    assert capped.lower <= conic.quality(cs).quality <= capped.upper


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES_2D)
def test_sweep_conic_quality_equals_before(name, monkeypatch):
    """30 random FC grasps per built-in and friction, with the default contacts and two more per link."""
    n = 0
    for mu in (None, 1e-6, 1e-9, 1e3):
        for extra in (1, 2) if mu in (1e-6, 1e-9) else (0, 2):
            for cs in _fc_sets(name, 30, mu=mu, extra=extra, seed=7):
                new, old = _both(cs, monkeypatch, may_fail=True)
                _assert_same(new, old, cs)
                n += new is not None
    assert n >= 150  # Q computed on most of them (slider: 189; 6 more raise HullError both ways)


@pytest.mark.parametrize("cone", ["polyhedral", "circular"])
def test_support_lp_cross_check_gives_the_same_answer_with_one_clarabel_solve(cone):
    """Without ``support_lp`` (the default) Q given the FC answer calls no solver; with it, one support problem."""
    from icr_opt.backends.conic import solver

    kind = "support_polyhedral" if cone == "polyhedral" else "support_circular"
    for cs in _fc_sets("paper_ex4", 3, seed=2):
        fc = conic.force_closure(cs, cone=cone)
        solver.clear_cache()
        plain = conic.quality(cs, fc=fc, cone=cone)
        assert solver.cache_info() == {}
        checked = conic.quality(cs, fc=fc, cone=cone, support_lp=True)
        assert solver.cache_info()[kind]["solves"] == 1
        assert (plain.quality, plain.lower, plain.upper) == (checked.quality, checked.lower, checked.upper)
        assert np.array_equal(plain.normal, checked.normal)


@pytest.mark.parametrize("bad", [1, "yes", None])
def test_support_lp_must_be_true_or_false(bad):
    cs = _fc_sets("rigid_box", 1)[0]
    with pytest.raises(icr_opt.errors.InputError, match="support_lp"):
        conic.quality(cs, support_lp=bad)
