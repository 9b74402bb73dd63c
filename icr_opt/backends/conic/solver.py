"""Solver plumbing of the ``conic`` backend: compiled cvxpy problems re-solved by Clarabel.

Each problem is written once in cvxpy with :class:`cvxpy.Parameter` objects
(DPP, checked with ``problem.is_dpp()``) and cached in a module-level dict
keyed by its shape.  See :mod:`icr_opt.backends.conic` for the fast path and
the timings reported.  Not thread-safe: the problem cache is shared module
state.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp

import cvxpy as cp
import clarabel

from ...errors import SolverError
from ...tolerance import Tolerances

__all__ = ["clear_cache", "cache_info"]

# Instances on which the fast path of a compiled problem is validated before giving up.
_FAST_ATTEMPTS = 3


def _clarabel_settings(tol: Tolerances) -> dict:
    """Clarabel options derived from ``tol.solver``."""
    eps = float(max(tol.solver, 1e-14))
    return {
        "tol_gap_abs": eps,
        "tol_gap_rel": eps,
        "tol_feas": eps,
        "tol_infeas_abs": max(eps, 1e-12),
        "tol_infeas_rel": max(eps, 1e-12),
        "max_iter": 200,
    }


_SETTINGS_CACHE: dict = {}


def _settings_object(tol: Tolerances):
    key = float(tol.solver)
    st = _SETTINGS_CACHE.get(key)
    if st is None:
        st = clarabel.DefaultSettings()
        st.verbose = False
        for name, value in _clarabel_settings(tol).items():
            setattr(st, name, value)
        _SETTINGS_CACHE[key] = st
    return st


_OK_STATUS = ("Solved", "AlmostSolved")
_OK_CVXPY = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
_INFEASIBLE_STATUS = ("PrimalInfeasible", "AlmostPrimalInfeasible", cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


class _Infeasible(SolverError):
    """Clarabel proved the problem infeasible (handled by the callers that expect it)."""


def _status_error(status: str, solve_time: float = 0.0) -> SolverError:
    cls = _Infeasible if status in _INFEASIBLE_STATUS else SolverError
    err = cls("Clarabel did not return an optimal solution", status)
    err.solve_time = float(solve_time or 0.0)
    return err


@dataclass
class _Solution:
    """Values of one solve: variables and requested equality duals (cvxpy's sign)."""

    values: dict
    duals: dict
    status: str
    compile_time: float
    solve_time: float


@dataclass
class _Spec:
    """A cvxpy problem and the handles needed to feed and read it."""

    problem: cp.Problem
    params: dict          # name -> cp.Parameter
    variables: dict       # name -> cp.Variable
    equalities: dict = field(default_factory=dict)  # name -> cp.Constraint (Zero cone), duals wanted


class _Compiled:
    """One cached problem; see the module docstring for the fast path."""

    def __init__(self, spec: _Spec):
        if not spec.problem.is_dpp():  # pragma: no cover - formulations are DPP by construction
            raise RuntimeError("internal error: conic formulation is not DPP")
        self.spec = spec
        self.fast = None  # None: not validated yet, False: unavailable, True: in use
        self.n_solves = 0
        self._attempts = 0

    # -- public path ---------------------------------------------------------
    def _solve_cvxpy(self, values: dict, tol: Tolerances) -> _Solution:
        spec = self.spec
        for name, p in spec.params.items():
            p.value = values[name]
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": AlmostSolved is accepted on purpose.
                warnings.simplefilter("ignore", UserWarning)
                spec.problem.solve(solver=cp.CLARABEL, **_clarabel_settings(tol))
        except cp.error.SolverError as exc:
            raise SolverError(f"Clarabel failed: {exc}", "solver_error") from exc
        status = spec.problem.status
        if status not in _OK_CVXPY:
            raise _status_error(str(status), spec.problem.solver_stats.solve_time)
        vals = {n: np.asarray(v.value, dtype=float) for n, v in spec.variables.items()}
        duals = {n: np.asarray(c.dual_value, dtype=float) for n, c in spec.equalities.items()}
        stats = spec.problem.solver_stats
        return _Solution(vals, duals, str(status), float(spec.problem.compilation_time or 0.0),
                         float(stats.solve_time or 0.0))

    # -- fast path -----------------------------------------------------------
    def _build_fast(self, tol: Tolerances, reference: _Solution) -> None:
        """Extract the parameter-to-data map cvxpy compiled; validate it on ``reference``."""
        spec = self.spec
        data, _chain, _inv = spec.problem.get_problem_data(cp.CLARABEL)
        pp = data["param_prob"]
        if "P" in data or getattr(pp, "P", None) is not None:
            raise RuntimeError("quadratic objective")
        if data.get("lower_bounds") is not None or data.get("upper_bounds") is not None:
            raise RuntimeError("variable bounds")
        n = int(pp.x.size)
        ra = pp.reduced_A
        ra.cache(False)
        if ra.problem_data_index is None:
            raise RuntimeError("no reduced tensor")
        indices, indptr, shape = ra.problem_data_index
        m = int(shape[0])
        if int(shape[1]) != n + 1:
            raise RuntimeError("unexpected tensor shape")
        R = sp.csr_matrix(ra.reduced_mat)
        Q = sp.csr_matrix(pp.q)
        # Small maps are applied as dense products (scipy's per-call overhead dominates).
        small = R.shape[0] * R.shape[1] <= 250_000
        self._R = R.toarray() if small else R
        self._Q = Q.toarray() if small else Q
        self._p = int(pp.total_param_size)
        self._cols = {name: int(pp.param_id_to_col[p.id]) for name, p in spec.params.items()}
        self._sizes = {name: int(p.size) for name, p in spec.params.items()}
        nnz_a = int(indptr[n])
        self._nnz_a = nnz_a
        self._b_rows = np.asarray(indices[nnz_a:int(indptr[n + 1])], dtype=np.int64)
        self._m, self._n = m, n
        # One CSC matrix whose values are overwritten on every solve (Clarabel copies them).
        self._A = sp.csc_matrix((np.zeros(nnz_a), np.asarray(indices[:nnz_a]), np.asarray(indptr[:n + 1])),
                                shape=(m, n))
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
        self._cones = dims_to_solver_cones(data["dims"])
        self._P = sp.csc_matrix((n, n))
        # Problem data must match cvxpy's exactly.
        theta = self._theta({name: np.asarray(p.value, dtype=float) for name, p in spec.params.items()})
        q, A, b = self._data(theta)
        A_ref = sp.csc_matrix(data["A"])
        if A.shape != A_ref.shape or q.shape != data["c"].shape or b.shape != data["b"].shape:
            raise RuntimeError("data shape mismatch")
        err = max(float(np.max(np.abs(q - data["c"]), initial=0.0)),
                  float(np.max(np.abs(b - data["b"]), initial=0.0)),
                  float(abs(A - A_ref).max()) if A.nnz or A_ref.nnz else 0.0)
        if not err <= 1e-12 * max(1.0, float(abs(A_ref).max()) if A_ref.nnz else 1.0):
            raise RuntimeError(f"data mismatch {err}")
        # Variable offsets and equality-dual rows, checked against cvxpy's answer.
        self._var_slices = {}
        for name, v in spec.variables.items():
            col = pp.var_id_to_col[v.id]
            self._var_slices[name] = (int(col), int(v.size), v.shape)
        self._dual_slices = {}
        offset = 0
        zero_rows = {}
        for con in pp.constraints:
            if type(con).__name__ == "Zero":
                zero_rows[con.id] = (offset, int(con.size))
                offset += int(con.size)
        for name, con in spec.equalities.items():
            start, size = zero_rows[con.id]
            self._dual_slices[name] = (start, size, con.shape)
        self._dual_sign = 1.0
        sol = self._solve_fast_theta(theta, tol, compile_time=0.0)
        scale_v = max(1.0, max((float(np.max(np.abs(v), initial=0.0)) for v in reference.values.values()), default=1.0))
        for name, v in reference.values.items():
            if not np.allclose(sol.values[name], v, rtol=1e-6, atol=1e-6 * scale_v):
                raise RuntimeError(f"primal mismatch for {name}")
        for name, y in reference.duals.items():
            got = sol.duals[name]
            ys = max(1.0, float(np.max(np.abs(y), initial=0.0)))
            if np.allclose(got, y, rtol=1e-6, atol=1e-6 * ys):
                continue
            if np.allclose(-got, y, rtol=1e-6, atol=1e-6 * ys):
                self._dual_sign = -1.0
                continue
            raise RuntimeError(f"dual mismatch for {name}")

    def _theta(self, values: dict) -> np.ndarray:
        theta = np.zeros(self._p + 1)
        theta[-1] = 1.0
        for name, col in self._cols.items():
            size = self._sizes[name]
            theta[col:col + size] = np.asarray(values[name], dtype=float).ravel(order="F")
        return theta

    def _data(self, theta: np.ndarray):
        vals = self._R @ theta
        qfull = self._Q @ theta
        self._A.data[:] = -vals[:self._nnz_a]
        b = np.zeros(self._m)
        b[self._b_rows] = vals[self._nnz_a:]
        return np.asarray(qfull[:self._n], dtype=float), self._A, b

    def _solve_fast_theta(self, theta: np.ndarray, tol: Tolerances, compile_time: float) -> _Solution:
        q, A, b = self._data(theta)
        # A fresh solver per call: Clarabel's ``update`` path saves ~40 µs but its
        # reported solve_time then accumulates over calls.
        solver = clarabel.DefaultSolver(self._P, q, A, b, self._cones, _settings_object(tol))
        res = solver.solve()
        status = str(res.status)
        if status not in _OK_STATUS:
            raise _status_error(status, res.solve_time)
        x = np.asarray(res.x, dtype=float)
        z = np.asarray(res.z, dtype=float)
        vals = {}
        for name, (col, size, shape) in self._var_slices.items():
            vals[name] = x[col:col + size].reshape(shape, order="F")
        duals = {}
        for name, (start, size, shape) in self._dual_slices.items():
            duals[name] = self._dual_sign * z[start:start + size].reshape(shape, order="F")
        return _Solution(vals, duals, status, compile_time, float(res.solve_time))

    # -- entry point ---------------------------------------------------------
    def solve(self, values: dict, tol: Tolerances) -> _Solution:
        """Solve with parameter ``values`` (name -> ndarray of the parameter's shape)."""
        self.n_solves += 1
        if self.fast:
            return self._solve_fast_theta(self._theta(values), tol, compile_time=0.0)
        t0 = time.perf_counter()
        sol = self._solve_cvxpy(values, tol)
        if self.fast is None:
            # Validate the fast path on this instance; a failed check is retried on
            # the next instances (a degenerate instance may have several optimal
            # solutions), then the problem keeps the public path for good.
            self._attempts += 1
            try:
                self._build_fast(tol, sol)
                self.fast = True
            except Exception:  # internal layout or answers differ: keep problem.solve
                if self._attempts >= _FAST_ATTEMPTS:
                    self.fast = False
            sol.compile_time = max(0.0, time.perf_counter() - t0 - sol.solve_time)
        return sol


_CACHE: dict = {}


def _compiled(key: tuple, builder: Callable[[], _Spec]) -> _Compiled:
    prob = _CACHE.get(key)
    if prob is None:
        prob = _Compiled(builder())
        _CACHE[key] = prob
    return prob


def clear_cache() -> None:
    """Forget every compiled problem (they are rebuilt on demand)."""
    _CACHE.clear()


def cache_info() -> dict:
    """``{key: {"fast": bool | None, "solves": int}}`` for the compiled problems."""
    return {k: {"fast": v.fast, "solves": v.n_solves} for k, v in _CACHE.items()}


def _add_timing(acc: dict, sol: _Solution) -> None:
    acc["compile"] = acc.get("compile", 0.0) + sol.compile_time
    acc["solve"] = acc.get("solve", 0.0) + sol.solve_time
