"""The conic FC test on primitives that all lie on an affine hyperplane missing the origin (docs/concepts.md §4).

Found by a review: with every primitive on a hyperplane ``x · u = -1`` (two
contacts of frictionless_polygon or four_bar at μ = 1e6, three contacts in a
6-dimensional wrench space, a frictionless four-bar scaled by 1e-6) the
margin LP is infeasible.  ``certificates.margin_upper_bound`` returned
``+inf`` ("no bound") there, because the denominator ``N m − Σ x_i · u`` is
0, so the separator was not accepted and the LP went to Clarabel, whose
``PrimalInfeasible`` is not trusted: a SolverError where the hull backend
says not FC.  With ``m < 0`` the bound needs no positive denominator:
``t · den ≤ m`` for every feasible λ, and ``0 ≤ den`` exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from icr_opt import analyze_grasp, certify_many
from icr_opt.certificates import margin_upper_bound

REPORTED = [
    ("frictionless_polygon", [(0, 235), (0, 258)], 1e6),
    ("four_bar", [(2, 43), (1, 114)], 1e6),
    ("frictionless_pair", [(1, 109), (0, 60)], 1e6),
]


def _lp_optimum(X: np.ndarray) -> float | None:
    """t* of ``max t  s.t.  Σ λ_i x_i = 0, Σ λ_i = 1, λ_i ≥ t`` by HiGHS, in the form ``λ = t + μ``, ``μ ≥ 0``.

    Then ``t = (1 − Σ μ) / N`` and the LP is ``min Σ μ  s.t.  Σ μ_i (x_i − x̄) = −x̄``: -inf when infeasible,
    None when HiGHS gives no answer.
    """
    N, _ = X.shape
    xbar = X.mean(axis=0)
    res = linprog(np.ones(N), A_eq=(X - xbar).T, b_eq=-xbar, bounds=[(0, None)] * N, method="highs")
    if res.status == 2:
        return float("-inf")
    return (1.0 - res.fun) / N if res.status == 0 else None


def _on_hyperplane(rng, N: int, d: int, noise: float):
    """``N`` points of ``R^d`` (largest |entry| 1) within ``noise`` of the hyperplane ``x · u = -c`` (c > 0), and ``u``."""
    u = rng.normal(size=d)
    X = rng.normal(size=(N, d))
    X -= np.outer(X @ u + 1.0, u) / (u @ u)        # now X @ u = -1
    X += noise * rng.normal(size=X.shape)
    s = np.abs(X).max()
    return X / s, u


def test_points_on_a_hyperplane_missing_the_origin_get_a_very_negative_bound():
    rng = np.random.default_rng(3)
    for d in (3, 4, 6):
        for N in (2, d, d + 1, 3 * d):
            X, u = _on_hyperplane(rng, N, d, 0.0)
            bound = margin_upper_bound(X, u, scale=1.0)
            assert bound < -1e6, (d, N, bound)          # was +inf: "no bound"
            t = _lp_optimum(X)
            assert t is None or t <= bound


def test_the_upper_bound_holds_near_and_off_the_hyperplane():
    """Valid (t* ≤ bound) for directions that separate, nearly separate or do not, with points near a hyperplane."""
    rng = np.random.default_rng(4)
    checked = 0
    for trial in range(120):
        d = int(rng.integers(2, 7))
        N = int(rng.integers(d + 1, 4 * d))
        X, u = _on_hyperplane(rng, N, d, 10.0 ** rng.uniform(-14, -1))
        if trial % 3 == 1:
            u = u + rng.normal(size=d) * 10.0 ** rng.uniform(-6, 0)
        elif trial % 3 == 2:
            u = rng.normal(size=d)
        bound = margin_upper_bound(X, u, scale=1.0)
        t = _lp_optimum(X)
        if t is None:
            continue
        if np.isfinite(bound):
            checked += 1
        assert t <= bound + 1e-9 * max(1.0, abs(bound)), (trial, t, bound)
    assert checked >= 60


@pytest.mark.parametrize("name,grasp,mu", REPORTED)
def test_reported_grasps_are_not_force_closure_for_both_backends(examples, name, grasp, mu):
    obj = examples[name]
    conic = analyze_grasp(obj, grasp, backend="conic", mu=mu)  # was a SolverError (PrimalInfeasible)
    hull = analyze_grasp(obj, grasp, mu=mu)
    assert not conic.force_closure and not hull.force_closure
    assert conic.fc.margin == float("-inf")
    u = conic.fc.direction
    P = conic.contact_set.points
    assert np.max(P @ u) <= 1e-9 * np.abs(P).max() * np.linalg.norm(u)   # a separating direction
    batch = certify_many(obj, [grasp], backend="conic", mu=mu)
    assert not batch.force_closure[0]


def test_scaled_frictionless_grasp_on_a_hyperplane_is_decided(examples):
    obj = examples["four_bar"].with_friction(0.0).transformed(0.0, (0.0, 0.0), 1e-6)
    rng = np.random.default_rng(5)
    for _ in range(60):  # 5 of these were SolverErrors, e.g. [(0, 55), (2, 78), (3, 44), (0, 190)]
        k = int(rng.integers(2, obj.dim + 1))
        grasp = [(int(l), int(rng.integers(obj.links[l].size))) for l in rng.integers(0, obj.n_links, k)]
        conic = analyze_grasp(obj, grasp, backend="conic")
        assert conic.force_closure == analyze_grasp(obj, grasp).force_closure, grasp
