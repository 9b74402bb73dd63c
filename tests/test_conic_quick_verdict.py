"""The conic FC test's fast verdict equals its general proof on every grasp (docs/concepts.md §4).

``force_closure`` first tries ``_quick_verdict``: for a full-rank grasp it
bounds the LP optimum from Clarabel's raw multipliers (FC) or dual direction
(not FC) with the arithmetic of ``icr_opt.certificates`` on Clarabel's lists,
and only when that proves nothing goes the general way
(``_solution_verdict``: corrected multipliers, whitened re-solve, numpy
simplex).  Switching the fast verdict off must change nothing: the same
verdict, margin, rank, multipliers and direction, bit for bit, on random
grasps of several objects at default, tiny (1e-9) and huge (1e6) friction
and without friction.
"""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt import load_object
from icr_opt.backends.conic import fc as fc_module
from icr_opt.certificates import check_fc_certificate, margin_lower_bound, margin_upper_bound
from icr_opt.search import default_contacts_per_link
from icr_opt.tolerance import DEFAULT
from icr_opt.wrench import contact_set

CASES = [("rigid_ellipse", None), ("rigid_ellipse", 1e-9), ("rigid_ellipse", 1e6), ("rigid_box", 0.0),
         ("frictionless_polygon", None), ("paper_ex1", None), ("paper_ex2", 1e6), ("paper_ex3", 1e-9),
         ("four_bar", None), ("palm_two_fingers", 1e-9), ("slider", 1e6), ("locked_triangle", 0.0)]


def _random_reachable(obj, n, rng):
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    pools = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    return [[(int(l), int(pools[l][rng.integers(pools[l].size)])) for l in links] for _ in range(n)]


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and np.array_equal(a, b)


def test_quick_verdict_equals_the_general_proof(monkeypatch):
    rng = np.random.default_rng(11)
    real = fc_module._quick_verdict
    taken = {"fc": 0, "not_fc": 0, "none": 0}

    def counting(*args):
        got = real(*args)
        taken["none" if got is None else ("fc" if got[0] else "not_fc")] += 1
        return got

    sets = []
    for name, mu in CASES:
        obj = load_object(name)
        sets += [contact_set(obj, g, mu=mu) for g in _random_reachable(obj, 25, rng)]
    monkeypatch.setattr(fc_module, "_quick_verdict", counting)
    fast = [fc_module.force_closure(cs) for cs in sets]
    monkeypatch.setattr(fc_module, "_quick_verdict", lambda *args: None)
    slow = [fc_module.force_closure(cs) for cs in sets]
    assert len(sets) == 300
    for cs, a, b in zip(sets, fast, slow):
        assert a.force_closure == b.force_closure and a.rank == b.rank
        assert a.margin == b.margin or (np.isnan(a.margin) and np.isnan(b.margin))
        assert _same(a.multipliers, b.multipliers) and _same(a.direction, b.direction)
        # and the fast answer carries its own proof
        X = cs.points
        D = np.abs(X).max(axis=0)
        D[D == 0] = 1.0
        if a.force_closure:
            assert margin_lower_bound(X / D, a.multipliers)[0] > DEFAULT.margin
            assert check_fc_certificate(X, a.multipliers)["min_multiplier"] > 0
        elif a.rank == X.shape[1] and np.isfinite(a.margin) and a.margin < -DEFAULT.margin_band:
            assert margin_upper_bound(X / D, a.direction * D) <= DEFAULT.margin
    # the fast verdict decides most grasps, both ways, and leaves some to the general proof
    assert taken["fc"] >= 50 and taken["not_fc"] >= 50, taken
    assert taken["fc"] + taken["not_fc"] >= 0.8 * sum(taken.values()), taken


@pytest.mark.parametrize("answer", ["fc", "not_fc"])
def test_quick_verdict_refuses_what_it_cannot_prove(answer):
    """A perturbed solver answer (λ off the constraints, a dual direction that separates nothing) proves nothing."""
    obj = load_object("paper_ex1")
    rng = np.random.default_rng(2)
    for g in _random_reachable(obj, 200, rng):
        res = fc_module.force_closure(contact_set(obj, g))
        if res.force_closure == (answer == "fc") and res.rank == 4:
            break
    X = contact_set(obj, g).points
    Xs = X / np.abs(X).max(axis=0)
    N, d = Xs.shape

    class Fake:
        x = [0.0] * (N + 1)
        z = [0.0] * (N + d + 2)

    if answer == "fc":
        lam = res.multipliers + 1e-3 * rng.normal(size=N)        # a large equality residual
        Fake.x = lam.tolist() + [float(lam.min())]
        assert fc_module._quick_verdict(Xs, float(lam.min()), lam, Fake, DEFAULT, 1e-3) is None
        assert fc_module._quick_verdict(Xs, float(res.margin), res.multipliers, Fake, DEFAULT, 0.0) is None
    else:
        Fake.z[:d] = (-Xs.sum(axis=0)).tolist()                   # u = Σ x_i: points to the primitives
        assert fc_module._quick_verdict(Xs, -0.1, np.full(N, 1.0 / N), Fake, DEFAULT, 1.0) is None
        Fake.z[:d] = [0.0] * d                                     # no direction at all
        assert fc_module._quick_verdict(Xs, -0.1, np.full(N, 1.0 / N), Fake, DEFAULT, 1.0) is None


def _almost_solved_sets():
    import json
    from pathlib import Path

    from icr_opt.wrench import ContactSet

    data = json.loads((Path(__file__).parent / "data" / "review_conic_almost_solved.json").read_text())
    return [ContactSet.from_arrays(np.array(v["G"]), v["mu"]) for k, v in sorted(data.items()) if k != "description"]


def test_a_grasp_handed_to_the_general_path_is_set_up_and_solved_once(monkeypatch):
    """The common case hands its setup (normalized primitives, the LP, the rank test of [Xs, 1]) and its solve on.

    Grasps it cannot decide itself: a rank-deficient ``[Xs, 1]`` (every contact at one point), solves that end
    ``AlmostSolved`` (tests/data/review_conic_almost_solved.json), answers the quick proof does not prove (switched
    off).  Each is set up with one SVD of ``[Xs, 1]`` and solved at most once on its own LP (the kept solver; a
    whitened re-solve uses a fresh one), with the same answer as when the quick proof is on.
    """
    from icr_opt.backends.conic import solver

    obj = load_object("paper_ex1")
    rng = np.random.default_rng(5)
    one_point = [contact_set(load_object("rigid_ellipse"), [(0, 7)] * 3)]
    random_sets = [contact_set(obj, g) for g in _random_reachable(obj, 40, rng)]
    expected = [fc_module.force_closure(cs) for cs in one_point + _almost_solved_sets() + random_sets]
    calls = {"svd": 0, "own": 0, "statuses": []}
    real_svd, real_solve = fc_module._dgesdd, solver.solve

    def svd(M, **kwargs):
        calls["svd"] += 1
        return real_svd(M, **kwargs)

    def solve(data, tol, reuse=False, **kwargs):
        sol = real_solve(data, tol, reuse=reuse, **kwargs)
        if reuse and data.kind == "fc_polyhedral":
            calls["own"] += 1
            calls["statuses"].append(sol.status)
        return sol

    monkeypatch.setattr(fc_module, "_dgesdd", svd)
    monkeypatch.setattr(solver, "solve", solve)
    for quick_off, sets, first in ((False, one_point + _almost_solved_sets(), 0), (True, random_sets, 3)):
        if quick_off:
            monkeypatch.setattr(fc_module, "_quick_verdict", lambda *args: None)
        for i, cs in enumerate(sets):
            calls.update(svd=0, own=0)
            got = fc_module.force_closure(cs)
            assert calls["svd"] == 1 and calls["own"] == int(got.rank == got.dim), (i, calls)
            want = expected[first + i]
            assert (got.force_closure, got.margin, got.rank) == (want.force_closure, want.margin, want.rank)
            assert _same(got.multipliers, want.multipliers) and _same(got.direction, want.direction)
    assert one_point[0].points.shape[0] >= 4 and expected[0].rank == 2  # [Xs, 1] (6, 4) is tested by its SVD
    assert calls["statuses"].count("AlmostSolved") == 2 and calls["statuses"].count("Solved") >= 30, calls
