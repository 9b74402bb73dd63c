"""The conic FC verdict is proven in numpy, never taken from the solver on trust (docs/concepts.md §4).

Reported by a review:

* paper_ex2 at μ = 1e6, grasp ``[(0,106),(0,115),(1,110),(2,93),(2,103)]``:
  Clarabel returned t* = 0.036 with an equality residual of 8.3e-8 against
  data whose smallest singular value is 8e-7; the conic backend called the
  grasp FC, the hull (margin -0.085) and an exact vertex check not FC;
* palm_two_fingers at μ = 1e-8, grasp
  ``[(4,2),(1,90),(2,52),(0,103),(2,76),(3,22)]``: every primitive lies
  within 1e-8 (relative) of an affine hyperplane missing the origin, the
  LP's optimum is about -1.3e7 and Clarabel stalled on the data and on
  whitened data (a SolverError where hull says not FC, margin -0.36).

Now the solver's multipliers and dual direction are turned into proven
bounds ``lower ≤ t* ≤ upper`` (``icr_opt.certificates``); an answer that
proves nothing is solved again on whitened data, then by the numpy simplex
of the batch path, and only then is a SolverError.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

import icr_opt
from icr_opt import analyze_grasp, certify_many, load_object
from icr_opt.backends import get_backend
from icr_opt.certificates import check_fc_certificate, margin_lower_bound, margin_upper_bound
from icr_opt.search import default_contacts_per_link
from icr_opt.tolerance import DEFAULT, margin_coordinates
from icr_opt.wrench import contact_set

CONIC = get_backend("conic")

REPORTED = [
    ("paper_ex2", [(0, 106), (0, 115), (1, 110), (2, 93), (2, 103)], 1e6),
    ("palm_two_fingers", [(4, 2), (1, 90), (2, 52), (0, 103), (2, 76), (3, 22)], 1e-8),
]


def _lp_optimum(X: np.ndarray) -> float:
    """The margin LP's t* by HiGHS (scipy), an independent reference."""
    return _lp_solution(X)[0]


def _lp_solution(X: np.ndarray):
    """``(t*, λ*)`` of the margin LP by HiGHS; ``(-inf, None)`` when it is infeasible."""
    N, d = X.shape
    c = np.zeros(N + 1)
    c[-1] = -1.0
    A_eq = np.zeros((d + 1, N + 1))
    A_eq[:d, :N] = X.T
    A_eq[d, :N] = 1.0
    A_ub = np.concatenate([-np.eye(N), np.ones((N, 1))], axis=1)
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(N), A_eq=A_eq, b_eq=np.eye(1, d + 1, d)[0],
                  bounds=[(None, None)] * (N + 1), method="highs")
    if res.status == 2:  # infeasible: the origin is not in the affine hull of the rows
        return float("-inf"), None
    assert res.status == 0
    return -res.fun, res.x[:N]


@pytest.mark.parametrize("name,grasp,mu", REPORTED)
def test_reported_grasps_get_the_hull_verdict_with_proof(name, grasp, mu):
    obj = load_object(name)
    hull = analyze_grasp(obj, grasp, mu=mu)
    conic = analyze_grasp(obj, grasp, backend="conic", mu=mu)
    assert not hull.force_closure and hull.fc.margin < -DEFAULT.margin_band
    assert conic.force_closure is False
    # the direction proves it: every primitive on the far side of a hyperplane through the origin
    X = conic.contact_set.points
    Xs = X / np.abs(X).max(axis=0)
    u = conic.fc.direction * np.abs(X).max(axis=0)
    assert margin_upper_bound(Xs, u) <= DEFAULT.margin
    # the batched path says the same
    batch = certify_many(obj, [grasp], backend="conic", mu=mu)
    assert not batch.force_closure[0] and batch.margin[0] == pytest.approx(conic.fc.margin, rel=1e-6)


def test_the_reported_solver_answer_proves_nothing():
    """Clarabel's raw λ at μ = 1e6: t* looks positive, but its residual allows the optimum to be negative."""
    from icr_opt.backends.conic import fc as fc_module

    name, grasp, mu = REPORTED[0]
    X = contact_set(load_object(name), grasp, mu=mu).points
    Xs = X / np.abs(X).max(axis=0)
    t, lam, _ = fc_module._fc_solve(None, None, Xs.copy(), None, "polyhedral", DEFAULT, {})
    lower, _ = margin_lower_bound(Xs, lam)
    exact = _lp_optimum(Xs @ margin_coordinates(Xs)[0])  # t* does not change under a linear map
    assert exact < 0 and lower <= exact
    assert t > DEFAULT.margin or lower <= DEFAULT.margin  # whatever Clarabel says, it is not taken on trust


def _random_sets(rng, count):
    out = []
    for _ in range(count):
        N, d = int(rng.integers(5, 14)), int(rng.integers(2, 6))
        X = rng.normal(size=(N, d))
        if rng.random() < 0.5:
            X += rng.normal(size=d) * rng.uniform(0, 2)  # shift: some not FC
        if rng.random() < 0.3:
            X[:, 0] *= 10.0 ** rng.uniform(-7, -3)     # ill-conditioned
        out.append(X / np.abs(X).max(axis=0))
    return out


def test_bounds_bracket_the_exact_optimum_and_are_tight_for_good_answers():
    rng = np.random.default_rng(3)
    tight = 0
    for X in _random_sets(rng, 60):
        exact = _lp_optimum(X)
        N = X.shape[0]
        if exact == float("-inf"):
            assert not CONIC.force_closure(_as_contacts(X)).force_closure
            continue
        # a perturbed feasible-ish λ and a perturbed direction: bounds must still hold
        lam = np.full(N, 1.0 / N) + 1e-3 * rng.normal(size=N)
        lower, _ = margin_lower_bound(X, lam)
        assert lower <= exact + 1e-12
        for u in (rng.normal(size=X.shape[1]), -np.linalg.lstsq(X, np.ones(N), rcond=None)[0]):
            assert margin_upper_bound(X, u) >= exact - 1e-12
        cs = _as_contacts(X)
        res = CONIC.force_closure(cs)
        exact = _lp_optimum(cs.points)  # the contact set repeats each row (two equal primitives)
        if res.multipliers is not None:
            lower, _ = margin_lower_bound(cs.points, res.multipliers)
            assert lower <= exact + 1e-12 and lower == pytest.approx(exact, abs=1e-8)
            tight += 1
        assert res.force_closure == (exact > DEFAULT.margin) or abs(exact) <= DEFAULT.margin_band
    assert 10 <= tight < 60


def _as_contacts(X):
    """A frictionless contact set whose primitive wrenches are the rows of X, each twice (2N, d)."""
    from icr_opt.wrench import ContactSet

    N, d = X.shape
    G = np.zeros((N, d, 2))
    G[:, :, 0] = X
    return ContactSet.from_arrays(G, 0.0)


def _random_reachable(obj, n, rng):
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    pools = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    return [[(int(l), int(pools[l][rng.integers(pools[l].size)])) for l in links] for _ in range(n)]


def _sweep(names, mus, n, seed):
    rng = np.random.default_rng(seed)
    counts = {"grasps": 0, "fc": 0}
    for name in names:
        obj = load_object(name)
        for mu in mus:
            grasps = _random_reachable(obj, n, rng)
            batch = certify_many(obj, grasps, backend="conic", mu=mu, compute_quality=False)
            for i, g in enumerate(grasps):
                h = analyze_grasp(obj, g, mu=mu)
                c = CONIC.force_closure(h.contact_set)
                counts["grasps"] += 1
                counts["fc"] += c.force_closure
                if h.force_closure != c.force_closure:
                    assert min(abs(h.fc.margin), abs(c.margin)) <= DEFAULT.margin_band, (name, mu, g)
                assert batch.force_closure[i] == c.force_closure, (name, mu, g)
                if c.force_closure:
                    cert = check_fc_certificate(h.contact_set.points, c.multipliers)
                    assert cert["residual"] <= 1e-8 and cert["min_multiplier"] > 0
    return counts


def test_conic_agrees_with_hull_at_extreme_friction():
    counts = _sweep(["paper_ex2", "palm_two_fingers", "slider"], [1e-8, 1e6], 25, 5)
    assert counts["grasps"] == 150 and 0 < counts["fc"] < 150


@pytest.mark.slow
def test_conic_agrees_with_hull_over_every_builtin_and_friction():
    counts = _sweep(sorted(icr_opt.builtin_examples()), [1e-12, 1e-10, 1e-9, 1e-8, 1e-6, 0.5, 1e3, 1e6], 40, 8)
    assert counts["grasps"] == 12 * 8 * 40


def test_rank_boundary_is_decided_alike_by_both_backends():
    """locked_triangle [(1,131),(1,34),(1,77)] at μ = 1e-9 = rank_rtol: σ_min/σ_max of the column-normalized
    primitives is 1.02e-9, so both backends count rank 3 (tolerance.rank_from_singular_values).  The conic
    backend's shortcut, the rank of [X, 1] (σ_min/σ_max 9.8e-10), took X's own thin direction for an affine
    separator and answered margin -inf; the separator is now proven or dropped, and the LP says FC (t* =
    0.116, proven by its multipliers), as hull does.  Across the boundary the two agree on rank and FC."""
    obj = load_object("locked_triangle")
    grasp = [(1, 131), (1, 34), (1, 77)]
    ranks = set()
    for mu in (5e-10, 9e-10, 9.8e-10, 1e-9, 1.05e-9, 2e-9, 1e-8):
        h = analyze_grasp(obj, grasp, mu=mu)
        c = analyze_grasp(obj, grasp, backend="conic", mu=mu)
        assert h.fc.rank == c.fc.rank, mu
        assert h.force_closure == c.force_closure == (h.fc.rank == 3), mu
        ranks.add(h.fc.rank)
        if c.force_closure:
            assert margin_lower_bound(c.contact_set.points, c.fc.multipliers)[0] > DEFAULT.margin
            assert c.quality == pytest.approx(h.quality, rel=1e-6)
    assert ranks == {2, 3}


def test_an_exact_affine_separator_is_a_proof():
    """frictionless_polygon [(0,269),(0,240),(0,270),(0,236)] at μ = 1e6 (found by the sweep): every
    primitive lies on one affine plane missing the origin (σ_min of [X, 1] is 3e-16), so every x_i·u is -1
    and the ratio bound has no denominator; a strict separator still proves t* ≤ 0 (was a SolverError)."""
    obj = load_object("frictionless_polygon")
    grasp = [(0, 269), (0, 240), (0, 270), (0, 236)]
    conic = analyze_grasp(obj, grasp, backend="conic", mu=1e6)
    assert not conic.force_closure and not analyze_grasp(obj, grasp, mu=1e6).force_closure
    X = conic.contact_set.points
    assert margin_upper_bound(X, np.linalg.lstsq(X, -np.ones(len(X)), rcond=None)[0]) <= 0.0
    assert margin_upper_bound(np.ones((4, 2)), np.array([1.0, 0.0])) == float("inf")  # m > 0: no proof


def _fc_point_sets():
    """FC primitive sets: the random ones of ``_random_sets`` with t* > 0, and paper_ex1/2 FC grasps (normalized)."""
    sets = [X for X in _random_sets(np.random.default_rng(11), 80) if _lp_optimum(X) > 0]
    for name in ("paper_ex1", "paper_ex2"):
        obj = load_object(name)
        for seed in range(4):
            X = analyze_grasp(obj, icr_opt.search.find_fc_grasp(obj, seed=seed).grasp).contact_set.points
            sets.append(X / np.abs(X).max(axis=0))
    return sets


def test_margin_lower_bound_never_exceeds_the_lp_optimum_for_rescaled_or_perturbed_multipliers():
    """A certificate check must never prove more than the optimum.  The bound needs ‖Aᵀλ − e‖ with the
    (Σλ − 1)² term: without it, λ* · 10 'proves' 10 t* (issue 21: +0.757 against t* = 0.0757).  Each set's
    optimal λ* is rescaled and perturbed; every bound, with and without a known σ_min, stays ≤ t*."""
    rng = np.random.default_rng(4)
    sets = _fc_point_sets()
    assert len(sets) >= 30
    for X in sets:
        t, lam = _lp_solution(X)
        N, d = X.shape
        slack = 1e-9 * max(1.0, abs(t))  # HiGHS's own accuracy
        A = np.concatenate([X, np.ones((N, 1))], axis=1)
        s = np.linalg.svd(A, compute_uv=False)
        smin = float(s[-1]) * (1 - 1e-12) - 8 * (d + 1) * np.finfo(float).eps * float(s[0])
        assert margin_lower_bound(X, lam)[0] == pytest.approx(t, abs=1e-7)  # λ* itself: a tight bound
        candidates = [lam * c for c in (1e-3, 0.5, 0.99, 1.01, 2.0, 10.0, 1e3)]
        candidates += [lam + e * rng.normal(size=N) for e in (1e-9, 1e-6, 1e-3, 1e-1) for _ in range(3)]
        candidates += [lam + e for e in (1e-6, 1e-3, 0.1)]  # every multiplier raised: Σλ > 1
        for cand in candidates:
            for sigma in (None, smin):
                lower, used = margin_lower_bound(X, cand, sigma_min=sigma)
                assert lower <= t + slack, (X.shape, t, lower, sigma)
                if np.isfinite(lower):  # the bound holds for the multipliers it names
                    assert used is not None and used.shape == (N,)
