"""Solver plumbing of the ``conic`` backend: one call into Clarabel's public API.

A problem is handed over as :class:`ConicData`, Clarabel's standard form

    minimise ½ xᵀ P x + qᵀ x   subject to   A x + s = b,  s ∈ K,

with ``K`` a product of the cones listed in ``cones`` (``ZeroConeT`` for
equalities, ``NonnegativeConeT`` for ``A x ≤ b``, ``SecondOrderConeT``), and
the names of the blocks of ``x`` (variables) and of the rows of ``A`` (whose
duals ``z`` are read back).  :mod:`.problems` builds these data directly
and also writes each problem in cvxpy as its readable specification.

A solve that does not end ``Solved`` or ``AlmostSolved`` raises
:class:`~icr_opt.errors.SolverError` carrying Clarabel's status (never a
silent fallback); a proven infeasibility is its subclass :class:`Infeasible`.

Problems whose data carry a ``pattern`` key (a fixed sparsity pattern and
cone list, e.g. the FC LP of one shape) can be solved with ``reuse=True``:
one ``clarabel.DefaultSolver`` per pattern is kept and its numbers are
replaced by Clarabel's public ``DefaultSolver.update`` (no new KKT
structure, no symbolic factorization).  Data updates need Clarabel's
presolve off; equilibration is off too, so that a kept solver holds no
scaling computed from an earlier problem and every answer is a function of
its own data only.  The callers use this only for data whose rows and
columns already have unit largest magnitude (where Clarabel's equilibration
is the identity), so the answer equals that of a fresh solver with the
default settings (tested).

The module counts solves per problem kind (:func:`cache_info`), which the
tests use to bound the work of a call; it keeps no other state besides a
cache of Clarabel settings, of sparsity patterns and of the kept solvers
(:func:`clear_cache`).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from functools import cached_property

import clarabel
import numpy as np
import scipy.sparse as sp

from ...errors import SolverError
from ...tolerance import SOLVER_INFEAS_FLOOR, SOLVER_TOL_FLOOR, Tolerances

__all__ = ["ConicData", "Infeasible", "Solution", "cache_info", "clear_cache", "settings", "solve"]

OK_STATUS = ("Solved", "AlmostSolved")
INFEASIBLE_STATUS = ("PrimalInfeasible", "AlmostPrimalInfeasible")

#: Interior-point iterations allowed per solve (Clarabel's own cap; reaching it is a SolverError).
MAX_ITER = 200

#: Kept solvers (``reuse=True``) per thread; the oldest is dropped beyond this many patterns.
MAX_KEPT = 64


class Infeasible(SolverError):
    """Clarabel proved the problem infeasible (handled by the callers that expect it)."""


@dataclass
class ConicData:
    """One problem in Clarabel's form plus the layout needed to read its answer.

    Attributes
    ----------
    P : scipy.sparse.csc_matrix, shape (n, n)
        Upper triangle of the quadratic term (all zero here: LPs and SOCPs).
    q : ndarray, shape (n,)
    A : scipy.sparse.csc_matrix, shape (m, n)
    b : ndarray, shape (m,)
    cones : list of Clarabel cone objects, dimensions summing to ``m``
    variables : dict name -> (start, shape)
        ``x[start:start + prod(shape)]`` reshaped (C order) is the variable.
    rows : dict name -> (start, shape)
        Rows of ``A`` whose duals ``z`` are returned under ``name``.
    kind : str
        Problem kind, for :func:`cache_info`.
    pattern : tuple, optional
        Key of a fixed sparsity pattern of ``P`` and ``A`` and of the cones:
        equal keys promise equal structure, which :func:`solve` needs to
        update a kept solver (``reuse=True``).  ``A``'s values are copied
        into it unless ``constant_A``; ``q`` and ``b`` are compared by
        identity, so data with a pattern never change them in place (new
        values, new arrays).
    constant_A : bool
        The pattern also fixes ``A``'s values (e.g. the support LP, whose
        ``A`` depends on the number of points only): a kept solver keeps them.
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    cones: list
    variables: dict
    rows: dict = field(default_factory=dict)
    kind: str = "problem"
    pattern: tuple | None = None
    constant_A: bool = False


class Solution:
    """Variables and requested duals of one solve, Clarabel's status and solve time (s).

    ``values`` and ``duals`` (dicts name -> ndarray, laid out as the data's
    ``variables`` and ``rows``) are read from Clarabel's ``x`` and ``z`` on
    first access.  ``x`` (Clarabel's list of floats) is read at once, ``z``
    and ``objective`` from Clarabel's result when first asked for (callers
    on a hot path read a few entries of the lists directly).

    ``solve_time`` is the wall time of the Clarabel calls of this solve
    (building or updating the solver, and solving), measured by
    :func:`solve` with ``time.perf_counter``, the clock of the callers'
    ``total``: Clarabel's own ``solve_time`` of a kept solver also counts
    the setup of its first problem, so it could exceed the call that used it.
    """

    def __init__(self, result, variables: dict, rows: dict, status: str, solve_time: float):
        self._result, self._z = result, None
        self.x = result.x
        self._variables, self._rows = variables, rows
        self.status, self.solve_time = status, float(solve_time)

    @property
    def z(self) -> list:
        if self._z is None:  # a plain property: cheaper than a cached_property on the hot path
            self._z = self._result.z
        return self._z

    @property
    def objective(self) -> float:
        return float(self._result.obj_val)

    @cached_property
    def values(self) -> dict:
        return _read(np.asarray(self.x, dtype=float), self._variables)

    @cached_property
    def duals(self) -> dict:
        return _read(np.asarray(self.z, dtype=float), self._rows)

    def __repr__(self) -> str:
        return f"<Solution {self.status}, objective {self.objective:.6g}>"


_SETTINGS: dict = {}
_SOLVES: dict = {}
_LOCAL = threading.local()


def patterns() -> dict:
    """This thread's cache of problem templates (sparsity patterns and the buffers their values are written to).

    Per thread, like the kept solvers: a template's values are overwritten by
    the next problem of its shape, so two threads must not share one.
    """
    cache = getattr(_LOCAL, "patterns", None)
    if cache is None:
        cache = _LOCAL.patterns = {}
    return cache


def settings(tol: Tolerances, updatable: bool = False) -> clarabel.DefaultSettings:
    """Clarabel settings for ``tol.solver`` (gap and feasibility tolerances), cached per value.

    ``updatable``: the same with presolve and equilibration off, for solvers
    kept and updated (``solve(..., reuse=True)``).
    """
    key = (float(tol.solver), bool(updatable))
    st = _SETTINGS.get(key)
    if st is None:
        eps = float(max(tol.solver, SOLVER_TOL_FLOOR))
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.tol_gap_abs = eps
        st.tol_gap_rel = eps
        st.tol_feas = eps
        st.tol_infeas_abs = max(eps, SOLVER_INFEAS_FLOOR)
        st.tol_infeas_rel = max(eps, SOLVER_INFEAS_FLOOR)
        st.max_iter = MAX_ITER
        if updatable:
            st.presolve_enable = False
            st.equilibrate_enable = False
        _SETTINGS[key] = st
    return st


def _kept() -> dict:
    kept = getattr(_LOCAL, "solvers", None)
    if kept is None:
        kept = _LOCAL.solvers = {}
    return kept


def _solver_for(data: ConicData, tol: Tolerances, reuse: bool):
    """A fresh ``DefaultSolver`` for ``data``, or (``reuse``) the kept one of its pattern, updated."""
    if not (reuse and data.pattern is not None):
        return clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones, settings(tol))
    kept = getattr(_LOCAL, "solvers", None)
    if kept is None:
        kept = _kept()
    key = (data.pattern, tol.solver)
    entry = kept.get(key)
    if entry is None:
        solver = clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones, settings(tol, updatable=True))
        if len(kept) >= MAX_KEPT:
            kept.pop(next(iter(kept)))
        kept[key] = [solver, data.q, data.b]
        return solver
    solver = entry[0]
    if not data.constant_A:
        solver.update(A=data.A.data)
    # q and b are compared by identity (a template's constant arrays): new values come in new arrays
    if data.q is not entry[1]:
        solver.update(q=data.q)
        entry[1] = data.q
    if data.b is not entry[2]:
        solver.update(b=data.b)
        entry[2] = data.b
    return solver


def _read(vec: np.ndarray, layout: dict) -> dict:
    return {name: vec[start:start + math.prod(shape)].reshape(shape) for name, (start, shape) in layout.items()}


def solve(data: ConicData, tol: Tolerances, reuse: bool = False, accept: tuple = OK_STATUS) -> Solution:
    """Solve ``data`` with a fresh ``clarabel.DefaultSolver`` (or, ``reuse``, the kept one of its pattern).

    ``accept``: the statuses returned as answers (default ``Solved`` and
    ``AlmostSolved``); any other raises.

    Raises
    ------
    Infeasible
        Clarabel proved primal infeasibility.
    SolverError
        Any other status than those in ``accept``; ``status`` is Clarabel's.
    """
    _SOLVES[data.kind] = _SOLVES.get(data.kind, 0) + 1
    t0 = time.perf_counter()
    solver = _solver_for(data, tol, reuse)
    res = solver.solve()
    seconds = time.perf_counter() - t0  # not res.solve_time: see Solution
    status = str(res.status)
    if status not in accept:
        if reuse:  # start the next problem of this pattern from a fresh solver
            _kept().pop((data.pattern, tol.solver), None)
        cls = Infeasible if status in INFEASIBLE_STATUS else SolverError
        err = cls(f"Clarabel did not solve the {data.kind} problem", status)
        err.solve_time = seconds
        raise err
    return Solution(res, data.variables, data.rows, status, seconds)


def clear_cache() -> None:
    """Forget the cached settings, this thread's sparsity patterns and kept solvers, and reset the solve counts."""
    _SETTINGS.clear()
    _SOLVES.clear()
    patterns().clear()
    _kept().clear()


def cache_info() -> dict:
    """``{kind: {"solves": int}}``: Clarabel solves per problem kind since the last :func:`clear_cache`."""
    return {k: {"solves": v} for k, v in _SOLVES.items()}


def add_timing(acc: dict, sol: Solution, build_time: float = 0.0) -> None:
    """Accumulate ``build`` (numpy time to assemble the data) and ``solve`` (Clarabel's) into ``acc``."""
    acc["build"] = acc.get("build", 0.0) + float(build_time)
    acc["solve"] = acc.get("solve", 0.0) + sol.solve_time
