"""Checks of force-closure certificates, in numpy (no solver needed).

A backend's :class:`~icr_opt.backends.base.ForceClosureResult` carries
evidence: multipliers ``λ > 0`` with ``Σ λ_i w_i = 0`` (FC, with full rank) or
a direction ``u`` with ``u · w_i ≤ 0`` for every primitive (not FC).  These
functions measure how well a claimed certificate holds, and
:func:`margin_lower_bound` and :func:`margin_upper_bound` turn a solver's approximate primal and dual of the
margin LP into proven bounds on its optimum (rounding included).

The margin LP itself also has a solver-free answer here, for a batch of
grasps at once: :func:`_simplex_bases` (a revised simplex method run on all
grasps at once) proposes an optimal basis and :func:`_basis_vertex` solves
its vertex exactly and accepts it only when its primal and dual prove it
optimal (used by :mod:`icr_opt.batch` and by the ``conic`` backend when
Clarabel's answers prove nothing).
"""

from __future__ import annotations

import math
import operator

import numpy as np

from .errors import InputError
from .tolerance import POLISH_TOL, SIMPLEX_TOL, SVD_ROUNDING, wrench_scale

__all__ = ["check_fc_certificate", "check_separating_direction", "margin_lower_bound",
           "margin_upper_bound"]

_EPS = float(np.finfo(float).eps)


def check_fc_certificate(points: np.ndarray, multipliers: np.ndarray) -> dict:
    """Check a force-closure certificate without a solver.

    Parameters
    ----------
    points : ndarray, shape (N, d)
        Primitive wrenches ``w_i``.
    multipliers : ndarray, shape (N,)
        Claimed ``λ``.

    Returns
    -------
    dict
        ``residual`` = ``‖Σ λ_i w_i‖ / scale`` (scale = largest ``‖w_i‖``),
        ``min_multiplier`` = ``min λ_i``, ``sum`` = ``Σ λ_i``.  The certificate
        proves FC (together with full rank) when the residual is ~0 and
        ``min_multiplier > 0``.
    """
    X = np.asarray(points, dtype=float)
    lam = np.asarray(multipliers, dtype=float).ravel()
    if X.ndim != 2 or lam.shape[0] != X.shape[0]:
        raise InputError(f"points {X.shape} and multipliers {lam.shape} do not match")
    scale = wrench_scale(X)
    return {
        "residual": float(np.linalg.norm(X.T @ lam) / scale),
        "min_multiplier": float(lam.min()) if lam.size else float("nan"),
        "sum": float(lam.sum()),
    }


def check_separating_direction(points: np.ndarray, u: np.ndarray) -> dict:
    """Check a non-force-closure certificate without a solver.

    Parameters
    ----------
    points : ndarray, shape (N, d)
    u : ndarray, shape (d,)

    Returns
    -------
    dict
        ``max_dot`` = ``max_i u · w_i / (‖u‖ · scale)``; ``≤ 0`` (up to
        rounding) proves that the origin is not strictly inside the hull.
    """
    X = np.asarray(points, dtype=float)
    u = np.asarray(u, dtype=float).ravel()
    if X.ndim != 2 or u.shape[0] != X.shape[1]:
        raise InputError(f"points {X.shape} and direction {u.shape} do not match")
    nu = float(np.linalg.norm(u))
    if nu == 0 or not np.isfinite(nu):
        return {"max_dot": float("inf")}
    if X.shape[0] == 0:
        return {"max_dot": float("-inf")}
    return {"max_dot": float(np.max(X @ u) / (nu * wrench_scale(X)))}


def _lower_bound(r: list, values: list, smin: float, xmax: float = 1.0) -> float:
    """:func:`margin_lower_bound`'s bound ``min λ − ‖Aᵀλ − e‖ / σ_min(A)`` from Python floats, rounding included.

    ``r`` (d floats) the computed ``Xᵀλ``, ``values`` (N floats) ``λ``,
    ``smin`` a lower bound of ``σ_min([X, 1])``, ``xmax ≥ max(1, |x_ij|)``.
    ``-inf`` when no bound follows.  The one copy of this arithmetic: the
    ``conic`` backend calls it directly on the solver's answer, with the
    same floats, so its verdicts are those of :func:`margin_lower_bound`.
    """
    N, d = len(values), len(r)
    total, lmin = math.fsum(values), min(values)
    rr = math.fsum(map(operator.mul, r, r)) + (total - 1.0) ** 2
    abs_sum = total if lmin >= 0 else math.fsum(map(abs, values))
    # |computed − exact| of each entry of Aᵀλ: at most (N + 1) ε Σ_i |a_ij λ_i|
    rnorm = math.sqrt(rr) + math.sqrt(d + 1) * (N + 1) * _EPS * xmax * abs_sum
    low = lmin - rnorm / smin if smin > 0 else float("-inf")
    return low if math.isfinite(low) else float("-inf")


def margin_lower_bound(points: np.ndarray, multipliers: np.ndarray, sigma_min: float | None = None,
                       target: float = 0.0, scale: float | None = None) -> tuple[float, np.ndarray | None]:
    """A proven lower bound of the margin LP's optimum ``t*`` from approximate multipliers ``λ``.

    The LP is ``t* = max t  s.t.  Σ λ_i x_i = 0, Σ λ_i = 1, λ_i ≥ t``
    (docs/concepts.md §4) over ``points`` ``(N, d)`` (rows ``x_i``).  With
    ``A = [X, 1]`` ``(N, d + 1)`` and ``e = (0, …, 0, 1)``, the exact feasible
    point nearest to ``λ`` differs from it by at most ``‖Aᵀλ − e‖ / σ_min(A)``,
    so ``t* ≥ min λ − ‖Aᵀλ − e‖ / σ_min(A)`` (the residual bounded above for
    rounding).  Nothing is trusted from the solver.  When that bound is not
    positive, ``λ`` is first moved onto the constraints by the least-norm
    correction (from the SVD of ``A``) and bounded again: a solver whose
    equality residual is large against the data's conditioning (``μ = 10⁶``,
    ``σ_min`` near 1e-6) gets no bound from its raw ``λ`` but may from the
    corrected one.  ``sigma_min``: a lower bound of ``σ_min(A)`` the caller
    already has; with it the raw ``λ`` is bounded first and, when that bound
    exceeds ``target``, returned without the SVD.  ``scale``: an upper bound
    of ``max |x_ij|`` when known (1 for column-normalized points).

    Returns ``(lower, λ')``: ``-inf`` when no bound follows (``A`` singular,
    non-finite ``λ``), ``λ'`` the multipliers the bound holds for.
    """
    X = np.asarray(points, dtype=float)
    lam = np.asarray(multipliers, dtype=float).ravel()
    N, d = X.shape
    if N == 0 or lam.shape != (N,):
        return float("-inf"), None
    xmax = max(float(np.abs(X).max()) if scale is None else float(scale), 1.0)

    def bound(lam_, smin_):
        # reduced in Python (a few dozen numbers), cheaper than numpy calls
        return _lower_bound((X.T @ lam_).tolist(), lam_.tolist(), smin_, xmax)

    if sigma_min is not None:
        lower = bound(lam, sigma_min)
        if lower > target:
            return lower, lam
    A = np.concatenate([X, np.ones((N, 1))], axis=1)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s.size < d + 1 or not s[-1] > 0:
        return float("-inf"), None
    smin = float(s[-1]) - SVD_ROUNDING * (d + 1) * _EPS * float(s[0])       # a lower bound of σ_min(A)
    e = np.zeros(d + 1)
    e[d] = 1.0
    lam_c = lam - U @ ((Vt @ (A.T @ lam - e)) / s)                          # the least-norm correction
    raw, corrected = bound(lam, smin), bound(lam_c, smin)
    return max(raw, corrected), (lam_c if corrected >= raw else lam)


def margin_upper_bound(points: np.ndarray, direction: np.ndarray, scale: float | None = None) -> float:
    """A proven upper bound of the margin LP's optimum ``t*`` (see :func:`margin_lower_bound`) from any ``u``.

    For feasible ``λ``, ``Σ λ_i (m − x_i·u) = m`` with ``m = max_i x_i·u`` and
    each term ``≥ t (m − x_i·u)``, so ``t* ≤ m / (N m − Σ_i x_i·u)`` when the
    denominator is positive; a separating ``u`` (``m ≤ 0``) gives ``t* ≤ 0``.
    With ``m < 0`` the bound needs no positive denominator: points all on a
    hyperplane ``x·u = m`` missing the origin (denominator 0) make the LP
    infeasible, and the bound is then very negative (or ``-inf``).
    Rounding of the products is bounded and included.  ``+inf`` when no bound
    follows (zero or non-finite ``u``, ``m ≥ 0`` with a zero denominator).  ``scale``: an
    upper bound of ``max |x_ij|`` when known (1 for column-normalized points).
    """
    X = np.asarray(points, dtype=float)
    u = np.asarray(direction, dtype=float).ravel()
    N, d = X.shape
    usum = math.fsum(map(abs, u.tolist()))
    if N == 0 or not (usum > 0 and math.isfinite(usum)):
        return float("inf")
    xmax = float(np.abs(X).max()) if scale is None else float(scale)
    return _upper_bound((X @ u).tolist(), usum, d, xmax)  # a few dozen numbers: reduced in Python


def _upper_bound(g: list, usum: float, d: int, xmax: float) -> float:
    """:func:`margin_upper_bound` from the computed products ``g`` (N floats, ``x_i · u``) and ``usum = Σ_j |u_j|``.

    ``usum`` positive and finite, ``xmax ≥ max |x_ij|``.  The one copy of
    this arithmetic (the ``conic`` backend calls it on its dual direction).
    """
    N = len(g)
    gmax, gmin, gsum = max(g), min(g), math.fsum(g)
    if not math.isfinite(gmax - gmin + gsum):
        return float("inf")
    err = (d + 1) * _EPS * xmax * usum                                   # ≥ |computed − exact| of each x_i·u
    slack = 2 * N * err + N * N * _EPS * max(abs(gmax), abs(gmin))      # and of the sum
    den = N * gmax - gsum  # exactly, N m − Σ x_i·u ≥ 0
    m_hi = gmax + err
    if m_hi < 0:
        # m < 0: feasible λ need t · den_exact ≤ m with 0 ≤ den_exact ≤ den + slack, so t* ≤ m_hi / (den + slack),
        # also when den_exact = 0 (every x_i·u equal: points on a hyperplane missing the origin, LP infeasible)
        return m_hi / (den + slack) if den + slack > 0 else float("inf")
    if not den - slack > 0:
        return float("inf")
    return m_hi / (den - slack)


def _solve_each(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve`` of each ``A[m] z = b[m]`` (A (M, n, n), b (M, n, 1)) -> (M, n); NaN where singular."""
    try:
        return np.linalg.solve(A, b)[:, :, 0]
    except np.linalg.LinAlgError:  # one exactly singular matrix fails the whole stack: solve them one by one
        out = np.full(A.shape[:2], np.nan)
        for m in range(A.shape[0]):
            try:
                out[m] = np.linalg.solve(A[m], b[m])[:, 0]
            except np.linalg.LinAlgError:
                pass
        return out


def _basis_vertex(X: np.ndarray, basis: np.ndarray):
    """The vertex of each margin LP with basis ``basis`` (M, d), solved exactly, and whether it is optimal.

    ``X`` (M, N, d).  Primal: ``μ_i = 0`` off the basis ``B`` and
    ``(Σ_i x_i) t + X_Bᵀ μ_B = 0``, ``N t + 1ᵀ μ_B = 1``; dual: ``x_i · u = v``
    on ``B``, ``N v − (Σ_i x_i) · u = 1`` (a square system each, one
    ``np.linalg.solve`` per grasp: the same floating-point work whatever
    ``M``).  Optimal when both systems are solved (their residuals), ``μ_B ≥
    0`` and ``x_i · u ≤ v`` for every ``i``, with ``t = v``, each to
    ``POLISH_TOL`` times the size of ``λ`` and ``t`` (at least 1): a feasible
    primal and a feasible dual with one objective.  The basis is sorted
    first, so its order does not matter.

    Returns ``(ok (M,), t (M,), lam (M, N), u (M, d))``.
    """
    M, N, d = X.shape
    basis = np.sort(basis, axis=1)
    sx = X.sum(axis=1)                                                          # (M, d)
    XB = np.take_along_axis(X, basis[:, :, None], axis=1)                       # (M, d, d)
    A = np.empty((M, d + 1, d + 1))
    A[:, :d, 0] = sx
    A[:, :d, 1:] = np.swapaxes(XB, 1, 2)
    A[:, d, 0] = N
    A[:, d, 1:] = 1.0
    Ad = np.empty((M, d + 1, d + 1))
    Ad[:, :d, :d] = XB
    Ad[:, :d, d] = -1.0
    Ad[:, d, :d] = -sx
    Ad[:, d, d] = N
    rhs = np.zeros((M, d + 1, 1))
    rhs[:, d] = 1.0
    with np.errstate(all="ignore"):
        primal = _solve_each(A, rhs)                                            # (t, μ_B)
        dual = _solve_each(Ad, rhs)                                             # (u, v)
        t, muB = primal[:, 0], primal[:, 1:]
        u, v = dual[:, :d], dual[:, d]
        eps = POLISH_TOL * np.maximum(1.0, np.maximum(np.abs(t), np.max(np.abs(muB), axis=1)))
        # both systems solved (their residuals), μ_B ≥ 0, dual feasible, equal objectives
        res_p = np.max(np.abs(np.einsum("mij,mj->mi", A, primal) - rhs[:, :, 0]), axis=1)
        res_d = np.max(np.abs(np.einsum("mij,mj->mi", Ad, dual) - rhs[:, :, 0]), axis=1)
        slack = np.einsum("mnd,md->mn", X, u) - v[:, None]
        ok = (res_p <= eps) & (res_d <= eps) & np.all(muB >= -eps[:, None], axis=1)
        ok &= np.all(slack <= eps[:, None], axis=1) & (np.abs(t - v) <= eps)
        ok &= np.isfinite(t) & np.all(np.isfinite(u), axis=1)
    lam = np.repeat(t[:, None], N, axis=1)
    np.put_along_axis(lam, basis, t[:, None] + np.maximum(muB, 0.0), axis=1)
    return ok, t, lam, u


def _simplex_bases(X: np.ndarray, max_iter: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """An optimal basis of each margin LP by a revised simplex method run on all grasps at once in numpy.

    ``X`` (M, N, d).  The LP ``min Σ μ_i  s.t.  Σ_i μ_i (x_i − x̄) = −x̄, μ ≥ 0``
    (see :func:`icr_opt.backends.conic.many._margin_lps`), rows signed so that the right-hand side is
    ``≥ 0``; phase 1 starts from ``d`` artificial columns and minimises their
    sum, phase 2 the objective (artificials may not re-enter).  Each grasp
    keeps its basis inverse ``B⁻¹`` (d, d), updated by one rank-one pivot per
    iteration (Dantzig's entering rule, the usual ratio test), all grasps in
    the same numpy operations.  The result is only a candidate: the caller
    solves its vertex exactly and checks optimality (:func:`_basis_vertex`).

    Returns ``(basis (M, d), found (M,))``: ``found`` is False where the method
    stopped without an optimal basis of real columns (iteration cap, an
    artificial left in the basis, a numerical failure).
    """
    M, N, d = X.shape
    ncol = N + d
    max_iter = max_iter or 8 * ncol
    xbar = X.mean(axis=1)
    sign = np.where(xbar > 0, -1.0, 1.0)                                         # rows with b = -x̄ ≥ 0
    full = np.empty((M, d, ncol))
    full[:, :, :N] = np.swapaxes(X - xbar[:, None, :], 1, 2) * sign[:, :, None]
    full[:, :, N:] = np.eye(d)
    xB = -xbar * sign                                                            # (M, d), ≥ 0
    basis = np.broadcast_to(np.arange(N, ncol), (M, d)).copy()
    Binv = np.broadcast_to(np.eye(d), (M, d, d)).copy()
    found = np.ones(M, dtype=bool)
    costs = (np.concatenate([np.zeros(N), np.ones(d)]), np.concatenate([np.ones(N), np.zeros(d)]))
    for phase, c in enumerate(costs):
        active = found.copy()
        for _ in range(max_iter):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            Bi, bas, xb, F = Binv[idx], basis[idx], xB[idx], full[idx]
            y = np.einsum("md,mde->me", c[bas], Bi)                               # c_Bᵀ B⁻¹
            r = c[None, :] - np.einsum("md,mdn->mn", y, F)                       # reduced costs
            np.put_along_axis(r, bas, np.inf, axis=1)
            if phase == 1:
                r[:, N:] = np.inf
            q = np.argmin(r, axis=1)
            rows = np.arange(idx.size)
            done = r[rows, q] >= -SIMPLEX_TOL
            active[idx[done]] = False
            go = np.flatnonzero(~done)
            if go.size == 0:
                break
            idx, Bi, bas, xb, F, q, rows = idx[go], Bi[go], bas[go], xb[go], F[go], q[go], rows[: go.size]
            w = np.einsum("mde,me->md", Bi, F[rows, :, q])                         # B⁻¹ a_q
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(w > SIMPLEX_TOL, xb / w, np.inf)
            p = np.argmin(ratio, axis=1)
            theta = ratio[rows, p]
            stuck = ~np.isfinite(theta)  # no leaving row: cannot happen for these bounded LPs
            found[idx[stuck]] = False
            active[idx[stuck]] = False
            keep = ~stuck
            idx, Bi, bas, xb, q, w, p, theta, rows = (idx[keep], Bi[keep], bas[keep], xb[keep], q[keep], w[keep],
                                                       p[keep], theta[keep], rows[: int(keep.sum())])
            xb = np.maximum(xb - theta[:, None] * w, 0.0)
            xb[rows, p] = theta
            pivot_row = Bi[rows, p, :] / w[rows, p][:, None]
            Bi = Bi - w[:, :, None] * pivot_row[:, None, :]
            Bi[rows, p, :] = pivot_row
            bas[rows, p] = q
            Binv[idx], basis[idx], xB[idx] = Bi, bas, xb
        else:
            found &= ~active  # iteration cap
        found &= ~active
        if phase == 0:  # feasible: the artificials are at zero
            art = basis >= N
            found &= np.sum(np.where(art, xB, 0.0), axis=1) <= SIMPLEX_TOL * np.maximum(1.0, np.abs(xbar).sum(axis=1))
    found &= np.all(basis < N, axis=1)
    return basis, found
