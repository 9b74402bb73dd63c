"""Force closure by the margin LP (polyhedral cones) or SOCP (circular cones)."""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from ...certificates import (
    _basis_vertex,
    _lower_bound,
    _simplex_bases,
    _upper_bound,
    margin_lower_bound,
    margin_upper_bound,
)
from ...cone_rule import check_cone as _check_cone
from ...errors import InputError, SolverError
from ...tolerance import (
    DEFAULT,
    SVD_ROUNDING,
    TINY,
    Tolerances,
    force_closure_verdict,
    margin_coordinates,
    numerical_span,
    rank_from_singular_values,
)
from ...wrench import ContactSet, primitive_wrenches
from ..base import Facets, ForceClosureResult
from . import problems, solver

__all__ = ["NAME", "force_closure"]

NAME = "conic"

_EPS = float(np.finfo(float).eps)
_dgesdd = lapack.dgesdd


def _norm(v: np.ndarray) -> float:
    """``float(np.linalg.norm(v))`` of a float vector ``v`` (d,), bit for bit (its ``sqrt(v · v)``), without its wrapper."""
    return math.sqrt(float(v.dot(v)))


def _contact_arrays(cs: ContactSet) -> tuple[np.ndarray, np.ndarray]:
    """``G`` (k, d, 2) and ``mu`` (k,) as finite float arrays."""
    G = np.asarray(cs.G, dtype=float)
    if G.ndim != 3 or G.shape[2] != 2:
        raise InputError(f"contact set G must have shape (k, d, 2), got {G.shape}")
    mu = np.asarray(cs.mu, dtype=float)
    if mu.shape != G.shape[:1]:
        mu = np.full(G.shape[0], float(mu)) if mu.ndim == 0 else np.broadcast_to(mu, G.shape[:1]).astype(float)
    if not (np.isfinite(G).all() and np.isfinite(mu).all()):
        raise InputError("contact set contains non-finite force maps or friction coefficients")
    return G, mu


def _points(cs: ContactSet) -> np.ndarray:
    """The primitive wrenches (2k, d) (the contact set's cached ones when it has them); not checked finite."""
    G = np.asarray(cs.G)
    if G.ndim != 3 or G.shape[2] != 2:
        raise InputError(f"contact set G must have shape (k, d, 2), got {G.shape}")
    pts = getattr(cs, "points", None)
    if not (isinstance(pts, np.ndarray) and pts.shape == (2 * G.shape[0], G.shape[1])):
        G, mu = _contact_arrays(cs)
        pts = primitive_wrenches(G, mu).reshape(-1, G.shape[1])
    return pts


def _affinely_full(M: np.ndarray, tol: Tolerances) -> float | None:
    """``M = [Xs, 1]`` (N, d + 1) has full column rank (:func:`~icr_opt.tolerance.rank_from_singular_values`, N ≥ d + 1).

    Then ``Xs`` has rank ``d`` under the same threshold (interlacing:
    ``σ_d(Xs) ≥ σ_{d+1}([Xs, 1])`` and ``σ_1(Xs) ≤ σ_1([Xs, 1])``) and
    :func:`_affine_separator` finds no separator: the tests of the general
    path, decided by one SVD.  Returns a lower bound of ``σ_min(M)`` (for
    :func:`~icr_opt.certificates.margin_lower_bound`) when full, else None.
    """
    N, d1 = M.shape
    if N < d1:
        return None
    _, sv, _, info = _dgesdd(M, compute_uv=0)
    if info != 0:  # pragma: no cover - LAPACK did not converge: numpy's driver decides
        sv = np.linalg.svd(M, compute_uv=False)
    if rank_from_singular_values(sv, tol.rank_rtol) != d1:
        return None
    first, last = sv[0], sv[d1 - 1]
    return max(float(last) - SVD_ROUNDING * d1 * _EPS * float(first), 0.0)


def _affine_separator(Xr: np.ndarray, tol: Tolerances) -> np.ndarray | None:
    """``u`` with ``Xr u = -1`` (all points on a hyperplane missing the origin), or None.

    ``Xr`` (N, r) has full column rank r.  The system ``Σ λ_i x_i = 0, Σ λ_i = 1``
    is solvable iff ``[Xr, 1]`` has rank ``r + 1``; otherwise its null vector
    ``(u, c)`` (with ``c ≠ 0``) gives ``Xr u = −c 1``.
    """
    N, r = Xr.shape
    rank, V = numerical_span(np.concatenate([Xr, np.ones((N, 1))], axis=1), tol.rank_rtol)
    if rank == r + 1:
        return None
    u, c = V[:r, -1], V[r, -1]
    if abs(c) < TINY:  # pragma: no cover - impossible when Xr has full column rank
        return None
    return u / c


def _lp_answer(sol: solver.Solution, N: int) -> tuple[float, np.ndarray]:
    """``(t*, λ (N,))`` of a solution of the polyhedral FC LP, read off Clarabel's list ``x = [λ (N), t]`` (:mod:`.problems`)."""
    x = sol.x
    return x[N], np.array(x[:N])


class _Setup(NamedTuple):
    """The margin LP's data of the primitives ``X`` (N, d), built once by :func:`_lp_setup`."""

    D: np.ndarray               #: (d,) column scales (:func:`~icr_opt.tolerance.column_scales`; 1 for a zero column)
    Xs: np.ndarray              #: (N, d) ``X / D``; polyhedral: a view of ``data``'s values (the LP of ``Xs``)
    data: solver.ConicData | None  #: polyhedral: the cached FC LP of shape (d, N) holding ``Xs``; circular: None
    sigma_min: float | None     #: :func:`_affinely_full` of ``[Xs, 1]``: None when rank-deficient


def _lp_setup(X: np.ndarray, tol: Tolerances, polyhedral: bool = True) -> _Setup:
    """Column-normalize the primitives ``X`` (N, d), N ≥ 1, and test ``[Xs, 1]`` for full column rank.

    Decisions are taken in column-normalized coordinates (the shared policy,
    :func:`icr_opt.tolerance.column_scales`): ``t*`` and ``λ`` do not change
    under this diagonal map; a direction ``u`` found for ``w / D`` is ``u / D``
    for ``w``.  Polyhedral: ``Xs`` is written straight into the values of the
    FC LP of its shape (:func:`.problems.fc_polyhedral_buffer`), where the
    coefficients of the sum row form a column of ones beside it, so that the
    LP is built and its buffer holds ``[Xs, 1]``; circular: a fresh array
    holds ``[Xs, 1]``.

    ``sigma_min``: :func:`_affinely_full` of ``[Xs, 1]`` (None when rank-deficient).

    Raises
    ------
    InputError
        ``X`` is not finite.
    """
    N, d = X.shape
    D = np.maximum.reduce(np.abs(X), axis=0)   # column_scales(X), inlined on this hot path (not ndarray.max's wrapper)
    Dl = D.tolist()              # d numbers: tested in Python, cheaper than numpy calls here
    if not math.isfinite(sum(Dl)):   # a NaN or an infinity in X reaches its column's maximum (D ≥ 0)
        raise InputError("contact set contains non-finite force maps or friction coefficients")
    if 0.0 in Dl:
        D[D == 0] = 1.0
    data, body = problems.fc_polyhedral_buffer(d, N) if polyhedral else (None, np.empty((N, d + 1)))
    Xs = np.divide(X, D, out=body[:, :d])
    if data is None:
        body[:, d] = 1.0
    # tuple.__new__: the named tuple without the Python-level __new__ of its class, on this hot path
    return tuple.__new__(_Setup, (D, Xs, data, _affinely_full(body[:, :d + 1], tol)))


def _fc_solve(G: np.ndarray, mu: np.ndarray, Xs: np.ndarray, V: np.ndarray | None, cone: str,
              tol: Tolerances, timings: dict):
    """Margin LP / SOCP on normalised data.

    ``Xs`` (N, r) are the primitives in the coordinates of their span (``V``
    (d, r), or None for the identity when full rank); ``G`` is normalised the
    same way.  Returns ``(t*, λ (N,), solution)``; :func:`_dual_direction`
    reads the dual of the wrench equality from the solution when needed.
    (The common case, the polyhedral LP of a full-rank grasp, is built in
    place by :func:`_lp_setup` and solved by :func:`_common_case`.)
    """
    t0 = time.perf_counter()
    if cone == "polyhedral":
        data = problems.fc_polyhedral(Xs.T)
    else:
        nt = G.shape[2] - 1
        Gr = G if V is None else np.einsum("kdj,dr->krj", G, V)
        data = problems.fc_circular(Gr[:, :, 0].T, np.stack([(Gr[:, :, 1 + j] * mu[:, None]).T for j in range(nt)]))
    build = time.perf_counter() - t0
    # full rank: Xs has unit largest magnitude per coordinate, the kept solver of its shape is updated
    sol = solver.solve(data, tol, reuse=cone == "polyhedral" and V is None)
    solver.add_timing(timings, sol, build)
    if cone == "polyhedral":
        return (*_lp_answer(sol, Xs.shape[0]), sol)
    fn = sol.values["fn"]
    tau = sol.values["tau"][0]
    # edge multipliers: f_n = λ_l + λ_r, τ = λ_l − λ_r
    lam = np.stack([(fn + tau) / 2, (fn - tau) / 2], axis=1).reshape(-1)
    return float(sol.values["t"]), np.asarray(lam, dtype=float), sol


def _proven_verdict(Xs: np.ndarray, t_star: float, lam: np.ndarray | None, u: np.ndarray | None, tol: Tolerances,
                    sigma_min: float | None = None):
    """``(fc, margin, λ, u)`` when ``λ`` and ``u`` prove the verdict on the full-rank ``Xs`` (N, d), else None.

    :func:`~icr_opt.certificates.margin_lower_bound` and
    :func:`~icr_opt.certificates.margin_upper_bound` give ``lower ≤ t* ≤
    upper`` from the multipliers ``λ`` and the direction ``u`` (in the
    coordinates of ``Xs``; the side ``t_star`` points to is tried first, the
    other only when needed).  FC is proven when ``lower > tol.margin``, not
    FC when ``upper ≤ tol.margin``; when neither but both bounds lie in the
    undecided band ``[-tol.margin_band, tol.margin_band]`` (docs/concepts.md
    §9, where the backends may differ) ``t_star`` decides.  The margin is
    ``t_star``, replaced by the proven bound when it lies on the other side
    of ``tol.margin`` than the verdict, ``λ`` the multipliers the lower bound
    holds for, ``u`` unit or None (when not needed).  ``u`` may be a function
    computing it (called only when needed).  ``sigma_min``: a lower bound of the
    smallest singular value of ``[Xs, 1]`` when known.
    """
    lower, upper, lam_c = float("-inf"), float("inf"), lam
    unit = [None]

    def low():
        if lam is None:
            return float("-inf"), lam
        return margin_lower_bound(Xs, lam, sigma_min, tol.margin, scale=1.0)  # Xs: column-normalized

    def up():
        v = u() if callable(u) else u
        nv = float(np.linalg.norm(v)) if v is not None else 0.0
        if not (nv > 0 and math.isfinite(nv)):
            return float("inf")
        unit[0] = v / nv
        return margin_upper_bound(Xs, unit[0], scale=1.0)

    fc = None
    if t_star > tol.margin:
        lower, lam_c = low()
        if lower > tol.margin:
            fc = True
        else:
            upper = up()
    else:
        upper = up()
        if not upper <= tol.margin:
            lower, lam_c = low()
            fc = True if lower > tol.margin else None
    t = float(t_star)
    if fc is None:
        if upper <= tol.margin:
            fc = False
        elif -tol.margin_band <= lower and upper <= tol.margin_band:
            t = float(min(max(t, lower), upper))
            fc = force_closure_verdict(Xs.shape[1], Xs.shape[1], t, tol)
        else:
            return None
    if fc != force_closure_verdict(Xs.shape[1], Xs.shape[1], t, tol):  # the solver's t* on the wrong side
        t = lower if fc else upper
    return fc, t, (lam_c if lam_c is not None else lam), unit[0]


def _quick_verdict(Xs: np.ndarray, t_star: float, lam: np.ndarray, sol: solver.Solution, tol: Tolerances,
                   sigma_min: float):
    """:func:`_solution_verdict` in its two common cases, from Clarabel's lists directly; None otherwise.

    For the LP of the full-rank ``Xs`` (N, d) itself (no change of
    coordinates) with ``sigma_min`` known: FC when ``t* > tol.margin`` and the
    raw ``λ``'s lower bound exceeds ``tol.margin``; not FC when ``t* ≤
    tol.margin`` and the dual direction's upper bound is at most
    ``tol.margin``.  The same floats as :func:`_proven_verdict` (the same
    products, then :func:`~icr_opt.certificates._lower_bound` /
    :func:`~icr_opt.certificates._upper_bound`), so the same answer
    (``tests/test_conic_quick_verdict.py`` compares them); any other case is
    None, and the caller asks :func:`_solution_verdict`.
    """
    N, d = Xs.shape
    if t_star > tol.margin:
        lower = _lower_bound((Xs.T @ lam).tolist(), sol.x[:N], sigma_min)  # Xs column-normalized: xmax = 1
        return (True, t_star, lam, None) if lower > tol.margin else None
    if not t_star <= tol.margin:  # NaN
        return None
    y = np.array(sol.z[:d])  # the dual of the rows "eq" (0..d-1); u = −y (sign: .problems)
    nv = _norm(y)
    if not (nv > 0 and math.isfinite(nv)):
        return None
    unit = y / -nv  # = (−y) / ‖y‖ exactly
    usum = math.fsum(map(abs, unit.tolist()))
    if not (usum > 0 and math.isfinite(usum)):
        return None
    if _upper_bound((Xs @ unit).tolist(), usum, d, 1.0) <= tol.margin:
        return False, t_star, lam, unit
    return None


def _solution_verdict(Xs: np.ndarray, t_star: float, lam: np.ndarray, sol: solver.Solution, V: np.ndarray | None,
                      tol: Tolerances, sigma_min: float | None = None):
    """:func:`_proven_verdict` of a Clarabel solution (its dual mapped back by ``V``)."""
    return _proven_verdict(Xs, t_star, lam, lambda: -_dual_direction(sol, V), tol, sigma_min)  # w·y ≥ -t* (.problems)


def _numpy_verdict(Xs: np.ndarray, W: np.ndarray, tol: Tolerances):
    """The verdict without Clarabel, for the full-rank ``Xs`` (N, d) that Clarabel could not decide; None if none.

    First the margin LP's optimal vertex by the numpy revised simplex of the
    batch path (:func:`icr_opt.certificates._simplex_bases`, its vertex solved
    exactly by :func:`icr_opt.certificates._basis_vertex`), on ``Xs`` and on
    the whitened ``Xs W``; then the candidate separating directions of the data's
    SVDs (all points near an affine hyperplane missing the origin: the null
    vector of ``[Xs, 1]``; near a hyperplane through it: ``±`` the last
    singular vector of ``Xs``).  Each answer is proven by
    :func:`_proven_verdict`, else discarded.
    """
    for Wm in (None, W):
        got = _vertex_verdict(Xs, tol, Wm)
        if got is not None:
            return got
    N, d = Xs.shape
    v = np.linalg.svd(np.concatenate([Xs, np.ones((N, 1))], axis=1))[2][-1]
    last = np.linalg.svd(Xs)[2][-1]
    for u in ([v[:d] / v[d]] if v[d] != 0 else []) + [last, -last]:
        got = _proven_verdict(Xs, float("inf"), None, u, tol)
        if got is not None and not got[0]:
            return got
    return None


def _vertex_verdict(Xs: np.ndarray, tol: Tolerances, W: np.ndarray | None = None, exact: bool = False):
    """The verdict proven from the numpy simplex's optimal vertex of the margin LP of ``Xs``; None if none.

    The vertex is found on ``Xs`` or, with ``W``, on the whitened ``Xs W``
    (:func:`icr_opt.certificates._simplex_bases`), solved exactly
    (:func:`icr_opt.certificates._basis_vertex`) and proven by
    :func:`_proven_verdict` on ``Xs``.  ``exact``: only a vertex checked
    optimal is used, so that the margin returned is the LP's optimum.
    """
    M = Xs if W is None else Xs @ W
    basis, found = _simplex_bases(M[None])
    if not found[0]:
        return None
    ok, t, lam, u = _basis_vertex(M[None], basis)
    if not np.isfinite(t[0]) or (exact and not ok[0]):
        return None
    return _proven_verdict(Xs, float(t[0]), lam[0], u[0] if W is None else W @ u[0], tol)


def _clarabel_verdict(Xs: np.ndarray, t_star: float, lam: np.ndarray, sol: solver.Solution, V: np.ndarray | None,
                      tol: Tolerances, sigma_min: float | None = None, verdict: tuple | None = None):
    """The verdict proven from Clarabel's answer ``(t*, λ, sol)`` on the full-rank ``Xs`` (N, d); None if none.

    ``verdict``: one already proven from that answer (:func:`_quick_verdict`'s),
    else :func:`_solution_verdict` proves it (``V``: the coordinates the LP
    was solved in, as there).  A solve that ended ``AlmostSolved`` may have a
    ``t*`` off by far more than the solver tolerance (1e-3 relative on random
    closed chains; docs/batch.md), though its verdict is proven: the numpy
    simplex's optimal vertex of ``Xs``, solved and checked exactly
    (:func:`_vertex_verdict`, ``exact=True``), then replaces it when its own
    proof gives the same verdict; otherwise the verdict is kept.
    """
    if verdict is None:
        verdict = _solution_verdict(Xs, t_star, lam, sol, V, tol, sigma_min)
    if verdict is not None and sol.status != "Solved":
        got = _vertex_verdict(Xs, tol, exact=True)
        if got is not None and got[0] == verdict[0]:
            verdict = got
    return verdict


def _dual_direction(sol: solver.Solution, V: np.ndarray | None) -> np.ndarray:
    """The dual ``y`` (d,) of the wrench equality (sign: :mod:`.problems`), mapped back to ``R^d``."""
    y = np.asarray(sol.duals["eq"], dtype=float)
    return y if V is None else V @ y


def force_closure(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None,
                  cone: str = "polyhedral") -> ForceClosureResult:
    """Force-closure test by the margin LP (polyhedral) or SOCP (circular).

    Solves ``max t  s.t.  Σ λ_i w_i = 0, Σ λ_i = 1, λ_i ≥ t`` (docs/concepts.md §4)
    over the primitive wrenches (each coordinate divided by its largest
    absolute value, :func:`icr_opt.tolerance.column_scales`).  The circular
    model solves ``Σ G_c f_c = 0, Σ f_n = 1, ‖f_t‖ ≤ μ (f_n − 2t)``, which in
    2D is the same LP (``λ_l, λ_r ≥ t ⟺ μ f_n − |f_t| ≥ 2 μ t``).

    Parameters
    ----------
    cs : ContactSet
        ``k`` contacts in ``R^d``.
    tol : Tolerances
    F : Facets, optional
        Accepted for the common backend interface and not used: the LP needs
        no facets.
    cone : {"polyhedral", "circular"}

    Returns
    -------
    ForceClosureResult
        ``margin = t*``; FC iff rank ``d`` and ``t* > tol.margin``.  ``margin``
        is ``-inf`` when the LP is infeasible (the origin is not even in the
        affine hull of the primitives, e.g. ``2k ≤ d``, or no contact); this is
        detected in numpy before any solve.  Rank-deficient sets are solved in
        the span of their primitives (``rank`` equality rows, full row rank).
        ``multipliers`` (2k,) edge multipliers when FC (``λ > 0``, ``Σ λ w = 0``,
        ``Σ λ = 1``); otherwise ``direction`` (d,), unit, with ``u · w_i ≤ 0``
        (the LP dual, or a vector orthogonal to the primitives when
        rank-deficient, whichever checks out better).  When full rank and
        ``0 < t* ≤ tol.margin`` the origin is (barely) inside and no exact
        separating direction exists: the dual's ``u`` then has ``u · w_i ≤ t*``
        only.  ``timings``: ``build`` (numpy assembly of the LP), ``solve`` (Clarabel), ``total``.

    Raises
    ------
    InputError
        Unknown ``cone`` or non-finite input.
    SolverError
        Clarabel did not solve the problem, nor the same problem on whitened
        primitives (tried when the first solve fails: same ``t*`` and ``λ``).
    """
    t_start = time.perf_counter()
    if cone == "polyhedral":
        return _common_case(cs, tol, t_start)
    return _general(cs, tol, _check_cone(cone), t_start)


def _common_case(cs: ContactSet, tol: Tolerances, t_start: float) -> ForceClosureResult:
    """:func:`force_closure` (polyhedral), kept short for a grasp whose ``[Xs, 1]`` has full column rank.

    The common case: the LP of the column-normalized primitives ``Xs``,
    written into its shape's template by :func:`_lp_setup`, is solved by the
    kept solver of that shape, and :func:`_quick_verdict` proves the verdict
    from Clarabel's lists.  Every other grasp goes to :func:`_general` with
    the setup (and the solve) done here, which it does not repeat: before any
    solve when there is no primitive or ``[Xs, 1]`` is rank-deficient; after
    it when Clarabel failed, ended ``AlmostSolved`` (the margin is polished
    there) or its answer is not proven by the quick verdict.
    """
    X = _points(cs)
    N, d = X.shape
    if not N:
        return _general(cs, tol, "polyhedral", t_start)
    setup = _lp_setup(X, tol)
    D, Xs, data, sigma_min = setup
    if sigma_min is None:
        return _general(cs, tol, "polyhedral", t_start, setup=setup)
    timings = {"build": 0.0, "solve": 0.0}
    try:
        sol = solver.solve(data, tol, reuse=True)
    except SolverError as exc:
        return _general(cs, tol, "polyhedral", t_start, timings, exc, setup)
    timings["solve"] = sol.solve_time
    t_star, lam = _lp_answer(sol, N)
    verdict = _quick_verdict(Xs, t_star, lam, sol, tol, sigma_min)
    if verdict is None or sol.status != "Solved":
        return _general(cs, tol, "polyhedral", t_start, timings, (t_star, lam, sol, verdict), setup)
    fc, t_star, lam, u = verdict
    if fc:
        timings["total"] = time.perf_counter() - t_start
        return ForceClosureResult(True, t_star, d, d, NAME, lam, None, tol, timings)
    u = u / D
    u /= max(_norm(u), TINY)
    timings["total"] = time.perf_counter() - t_start
    return ForceClosureResult(False, t_star, d, d, NAME, None, u, tol, timings)


def _general(cs: ContactSet, tol: Tolerances, cone: str, t_start: float, timings: dict | None = None,
             solved=None, setup: _Setup | None = None) -> ForceClosureResult:
    """:func:`force_closure` of any grasp.

    From :func:`_common_case`: ``setup`` its :func:`_lp_setup` of the
    primitives, ``solved`` its solve's failure (a ``SolverError``) or ``(t*,
    λ, solution, quick)`` with ``quick`` :func:`_quick_verdict`'s answer
    (None when it proved nothing).
    """
    if cone == "circular":
        G, mu = _contact_arrays(cs)
        X = primitive_wrenches(G, mu).reshape(-1, G.shape[1])
    else:  # the LP needs only the primitives: finite primitives mean finite force maps and friction
        G, mu = cs.G, cs.mu
        X = _points(cs)
    k, d = G.shape[0], G.shape[1]
    N = X.shape[0]
    if timings is None:
        timings = {"build": 0.0, "solve": 0.0}

    def result(fc, margin, rank, multipliers=None, direction=None):
        timings["total"] = time.perf_counter() - t_start
        return ForceClosureResult(bool(fc), float(margin), int(rank), d, NAME, multipliers, direction,
                                  tol, timings)

    if k == 0:
        return result(False, float("-inf"), 0, direction=np.eye(1, d)[0])
    # column-normalized coordinates (see _lp_setup)
    D, Xs, _, sigma_min = _lp_setup(X, tol, cone == "polyhedral") if setup is None else setup

    def back(u):
        u = u / D
        return u / max(_norm(u), TINY)

    if sigma_min is not None:
        # [Xs, 1] has full column rank: so has Xs (rank d), and the origin is in the
        # affine hull of the primitives (the common case: one SVD)
        rank, V, Vr, Xr, sep = d, None, None, Xs, None
    else:
        Xs = Xs.copy()  # not a view of an LP's buffer, which the general path may reuse
        rank, V = numerical_span(Xs, tol.rank_rtol)
        if rank == 0:  # every primitive is 0: λ uniform, t* = 1/N; any u certifies
            return result(False, 1.0 / N, 0, direction=np.eye(1, d)[0])
        # Work in the span of the primitives (r × N equalities of full row rank).
        Vr = None if rank == d else V[:, :rank]
        Xr = Xs if Vr is None else Xs @ Vr
        sep = _affine_separator(Xr, tol)
    if sep is not None:
        # No affine combination of the primitives reaches the origin: they all lie on the hyperplane
        # u·w = −1 and the LP is infeasible.  At full rank this must be proven (the null vector of [Xs, 1]
        # may be Xs's own smallest direction, when σ_min(Xs) is barely above rank_rtol: locked_triangle at
        # μ = 1e-9, where u is huge and separates nothing); otherwise the LP decides.
        u = sep if Vr is None else Vr @ sep
        if rank < d or margin_upper_bound(Xs, u, scale=1.0) <= tol.margin:
            return result(False, float("-inf"), rank, direction=back(u))
    Gs = G / D[None, :, None] if cone == "circular" else G
    quick = None
    try:
        if solved is not None:  # the common case's solve (see _common_case): its failure or its answer
            if isinstance(solved, SolverError):
                raise solved
            t_star, lam, sol, quick = solved
        else:
            t_star, lam, sol = _fc_solve(Gs, mu, Xr, Vr, cone, tol, timings)
    except solver.Infeasible as exc:  # borderline case the numpy test let through
        timings["solve"] += exc.solve_time
        u = np.linalg.lstsq(Xs, -np.ones(N), rcond=None)[0]
        return result(False, float("-inf"), rank, direction=back(u))
    except SolverError:
        sol = None  # stalled (e.g. μ ≈ 1e-8): solved again on whitened primitives below
    if rank == d:
        # The verdict must be proven from the solver's answer (certificates.margin_lower_bound / margin_upper_bound, exact in numpy at
        # the data's scale).  When it is not (μ = 1e6: the equality residual of λ is large against the data's
        # conditioning), or Clarabel stalled, t* and λ do not change under an invertible linear map of the
        # wrenches: the same LP is solved once more on whitened primitives (Xr W with orthonormal columns) and
        # checked again; an answer still unproven is a SolverError, never an unproven verdict.
        # Both failing (μ = 1e-8: all points within 1e-8 of an affine hyperplane missing the origin, so the LP's
        # optimum is -1e7 and Clarabel stalls on both), the numpy simplex or an SVD direction proves the verdict.
        verdict = None if sol is None else _clarabel_verdict(Xs, t_star, lam, sol, Vr, tol, sigma_min, quick)
        if verdict is None:
            Xs = Xr = Xs.copy()  # not a view of the LP buffer that the next solve may rewrite
            W = margin_coordinates(Xr, tol.rank_rtol)[0]  # Xs W = U of the SVD (the columns of Xs have unit maxima)
            status = "Unproven" if sol is not None else "InsufficientProgress"
            try:
                t_star, lam, sol = _fc_solve(Gs, mu, Xr @ W, W, cone, tol, timings)
                verdict = _clarabel_verdict(Xs, t_star, lam, sol, W, tol)
            except SolverError as exc:  # a stall, or an (unproven) infeasibility claim
                status = exc.status
            if verdict is None:
                t0 = time.perf_counter()
                verdict = _numpy_verdict(Xs, W, tol)
                timings["numpy"] = time.perf_counter() - t0  # the phase that decided (Clarabel did not)
            if verdict is None:
                raise SolverError("the margin LP could not be decided: no answer of Clarabel (on the primitives and"
                                  " on whitened ones) nor of the numpy simplex proves the optimum on one side of the"
                                  " tolerance", status=status)
        fc, t_star, lam_c, u_dual = verdict
        if fc:
            return result(True, t_star, rank, multipliers=lam_c)
        return result(False, t_star, rank, direction=back(np.eye(1, d)[0] if u_dual is None else u_dual))
    if sol is None:
        Xs, Xr = Xs.copy(), Xr.copy()
        W = margin_coordinates(Xr, tol.rank_rtol)[0]  # invertible (orthonormal columns of Xr W when well ranked)
        Vr = W if Vr is None else Vr @ W
        t_star, lam, sol = _fc_solve(Gs, mu, Xr @ W, Vr, cone, tol, timings)
    y = _dual_direction(sol, Vr)
    ny = float(np.linalg.norm(y))
    u_dual = -y / ny if ny > 0 and np.isfinite(ny) else None   # w_i · y ≥ -t*  (sign: see .problems)
    # rank-deficient: the dual's u or a vector orthogonal to every primitive, whichever checks out better
    candidates = [V[:, -1], -V[:, -1]] + ([] if u_dual is None else [u_dual])
    dots = [float(np.max(Xs @ u)) for u in candidates]
    return result(False, t_star, rank, direction=back(candidates[int(np.argmin(dots))]))


def points_fc_lp(X: np.ndarray, tol: Tolerances = DEFAULT) -> tuple[bool, float, np.ndarray]:
    """Force closure of the points ``X`` ``(N, d)`` by the FC LP alone (no facets, no certificate check).

    The FC LP of :func:`.problems.fc_polyhedral` on the column-normalized
    points: ``max t  s.t.  Σ λ_i x_i = 0, Σ λ_i = 1, λ_i ≥ t``.  Returns
    ``(fc, t*, u)`` with ``u`` ``(d,)`` unit and ``u · x_i ≤ ~t*`` (a
    separating direction when ``t* ≤ 0``).  Rank deficiency gives ``(False,
    0, null vector)``.  Clarabel failing is "not FC" only when a direction
    ``u`` with ``u · x_i < 0`` for every ``i`` proves the origin outside the
    points' affine hull; any other failure raises :class:`SolverError`.  The
    3D mesh search's quick test of a pyramid grasp (its FC answer is then
    confirmed by the registry's hull).
    """
    X = np.asarray(X, dtype=float)
    N, d = X.shape
    D = np.maximum.reduce(np.abs(X), axis=0)
    D[D == 0] = 1.0
    Xs = X / D
    _, s, vt = np.linalg.svd(Xs, full_matrices=True)
    if rank_from_singular_values(s, tol.rank_rtol) < d:
        u = vt[-1] / D
        return False, 0.0, u / np.linalg.norm(u)
    try:
        sol = solver.solve(problems.fc_polyhedral(Xs.T), tol)
    except SolverError:  # infeasible when the origin is outside the points' affine hull: proven by u, else no answer
        ux = np.linalg.lstsq(Xs, -np.ones(N), rcond=None)[0]  # u · x_i = -1 for every i, when it exists
        if not np.all(Xs @ ux < 0):
            raise
        u = ux / D
        return False, float("-inf"), u / max(np.linalg.norm(u), TINY)
    t = float(sol.x[N])
    y = np.asarray(sol.z[:d], dtype=float)
    best = None
    for c in (y, -y):
        if np.linalg.norm(c) > 0:
            v = float(np.max(Xs @ c) / np.linalg.norm(c))
            if best is None or v < best[0]:
                best = (v, c)
    u = (best[1] if best is not None else np.eye(d)[0]) / D
    return t > tol.margin, t, u / np.linalg.norm(u)
