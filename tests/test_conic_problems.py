"""Each conic problem solved both ways: its cvxpy specification and the direct Clarabel build.

The backend's hot path uses only :mod:`icr_opt.backends.conic.problems`'
direct builders; here every builder is checked against the cvxpy
formulation of the same problem on random instances (with unique optimal
solutions, so that primal values and duals are comparable): equal optimal
values, variables and duals.  The dual sign convention (Clarabel's ``z`` of
the rows equals cvxpy's ``dual_value``) is part of what is checked.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from icr_opt.backends.conic import problems, solver
from icr_opt.tolerance import DEFAULT

cp = pytest.importorskip("cvxpy")

N_EACH = 40          # instances per problem kind; 6 kinds -> 240 problems
RTOL = 1e-6
# the backend's Clarabel settings (icr_opt.backends.conic.solver.settings), passed to cvxpy too
_st = solver.settings(DEFAULT)
SETTINGS = {name: getattr(_st, name) for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_infeas_abs",
                                                  "tol_infeas_rel", "max_iter")}


def _instances(kind: str, rng: np.random.Generator):
    """Random inputs for problem ``kind``."""
    if kind == "fc_polyhedral":
        r = int(rng.integers(2, 6))
        N = int(rng.integers(r + 2, 3 * r + 4))
        W = rng.normal(size=(r, N))
        if rng.random() < 0.5:
            W += rng.normal(size=(r, 1)) * rng.uniform(0, 2)   # often not FC: t* < 0
        return (W,)
    if kind == "fc_circular":
        r, nt = int(rng.integers(2, 6)), int(rng.integers(1, 3))
        k = int(rng.integers(-(-(r + 2) // (1 + nt)), 8))    # enough unknowns: the LP is feasible
        return rng.normal(size=(r, k)), rng.normal(size=(nt, r, k)) * rng.uniform(0.1, 1.0)
    if kind == "support_polyhedral":
        return (rng.normal(size=int(rng.integers(2, 30))),)
    if kind == "support_circular":
        k, nt = int(rng.integers(1, 8)), int(rng.integers(1, 3))
        return rng.normal(size=k), rng.normal(size=(nt, k))
    B, R = int(rng.integers(1, 12)), int(rng.integers(1, 6))
    mask = np.arange(R)[None, :] < rng.integers(1, R + 1, size=B)[:, None]
    # every line negative on the whole cone: the cap s ≤ 0 is inactive and the optimum unique
    if kind == "margins_polyhedral":
        delta = rng.normal(size=(B, R)) * 2
        return -np.abs(rng.normal(size=(B, R))) - np.abs(delta) - 0.1, delta, mask
    nt = int(rng.integers(1, 3))
    g = rng.normal(size=(B, R, nt))
    return -np.abs(rng.normal(size=(B, R))) - np.linalg.norm(g, axis=2) - 0.1, g, mask


KINDS = ["fc_polyhedral", "fc_circular", "support_polyhedral", "support_circular", "margins_polyhedral",
         "margins_circular"]


# The optimal τ of a margin SOCP is pinned only by lines with a small slope ``g`` when the cap is far:
# a gap of ε moves it by about ε / |g|.  Its consequence, the witness margin, is compared tightly.
LOOSE = {("margins_circular", "tau"): 1e-4}


def _close(a, b, rtol=RTOL):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=rtol)


@pytest.mark.parametrize("kind", KINDS)
def test_direct_clarabel_equals_cvxpy_specification(kind):
    rng = np.random.default_rng(zlib.crc32(kind.encode()))
    build, spec = getattr(problems, kind), getattr(problems, kind + "_cvxpy")
    solved = 0
    for _ in range(N_EACH):
        args = _instances(kind, rng)
        prob, variables, constraints = spec(*args)
        prob.solve(solver=cp.CLARABEL, **SETTINGS)
        assert prob.status == cp.OPTIMAL
        sol = solver.solve(build(*args), DEFAULT)
        assert sol.status == "Solved"
        # Clarabel minimises; every specification maximises
        assert -sol.objective == pytest.approx(prob.value, rel=RTOL, abs=RTOL)
        for name, var in variables.items():
            rtol = LOOSE.get((kind, name), RTOL)
            assert _close(sol.values[name], var.value, rtol), (kind, name, sol.values[name], var.value)
        if kind == "margins_circular":
            c, g, mask = args
            witness = [np.where(mask, c + np.einsum("brn,bn->br", g, t), np.inf).min(axis=1)
                       for t in (sol.values["tau"], variables["tau"].value)]
            assert _close(witness[0], witness[1])
        assert set(sol.duals) == set(constraints)
        for name, con in constraints.items():
            assert _close(sol.duals[name], con.dual_value), (kind, name, sol.duals[name], con.dual_value)
        solved += 1
    assert solved == N_EACH


def test_direct_build_reuses_the_sparsity_pattern():
    """FC LPs of one shape share one CSC matrix; each build writes its own values into it."""
    rng = np.random.default_rng(5)
    solver.clear_cache()
    W1, W2 = rng.normal(size=(4, 9)), rng.normal(size=(4, 9))
    a = problems.fc_polyhedral(W1)
    t1 = float(solver.solve(a, DEFAULT).values["t"])
    b = problems.fc_polyhedral(W2)
    assert b.A is a.A
    assert np.array_equal(b.A.toarray()[:4, :9], W2)
    fresh = problems.fc_polyhedral_cvxpy(W1)[0]
    fresh.solve(solver=cp.CLARABEL, **SETTINGS)
    assert t1 == pytest.approx(fresh.value, abs=1e-9)
