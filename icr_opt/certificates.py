"""Checks of force-closure certificates, in numpy (no solver needed).

A backend's :class:`~icr_opt.backends.base.ForceClosureResult` carries
evidence: multipliers ``λ > 0`` with ``Σ λ_i w_i = 0`` (FC, with full rank) or
a direction ``u`` with ``u · w_i ≤ 0`` for every primitive (not FC).  These
functions measure how well a claimed certificate holds, and
:func:`margin_lower_bound` and :func:`margin_upper_bound` turn a solver's approximate primal and dual of the
margin LP into proven bounds on its optimum (rounding included).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .tolerance import wrench_scale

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
        r = (X.T @ lam_).tolist()  # reduced in Python (a few dozen numbers), cheaper than numpy calls
        values = lam_.tolist()
        total, lmin = math.fsum(values), min(values)
        rr = math.fsum(x * x for x in r) + (total - 1.0) ** 2
        abs_sum = total if lmin >= 0 else math.fsum(map(abs, values))
        # |computed − exact| of each entry of Aᵀλ: at most (N + 1) ε Σ_i |a_ij λ_i|
        rnorm = math.sqrt(rr) + math.sqrt(d + 1) * (N + 1) * _EPS * xmax * abs_sum
        low = lmin - rnorm / smin_ if smin_ > 0 else float("-inf")
        return low if math.isfinite(low) else float("-inf")

    if sigma_min is not None:
        lower = bound(lam, sigma_min)
        if lower > target:
            return lower, lam
    A = np.concatenate([X, np.ones((N, 1))], axis=1)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s.size < d + 1 or not s[-1] > 0:
        return float("-inf"), None
    smin = float(s[-1]) - 8.0 * (d + 1) * _EPS * float(s[0])                # a lower bound of σ_min(A)
    e = np.zeros(d + 1)
    e[d] = 1.0
    lam_c = lam - U @ ((Vt @ (A.T @ lam - e)) / s)                          # the least-norm correction
    lower = max(bound(lam, smin), bound(lam_c, smin))
    return lower, (lam_c if bound(lam_c, smin) >= bound(lam, smin) else lam)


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
    g = (X @ u).tolist()  # a few dozen numbers: reduced in Python, cheaper than numpy calls
    gmax, gmin, gsum = max(g), min(g), math.fsum(g)
    if not math.isfinite(gmax - gmin + gsum):
        return float("inf")
    xmax = float(np.abs(X).max()) if scale is None else float(scale)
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
