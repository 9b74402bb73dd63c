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
