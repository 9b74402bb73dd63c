"""Checks of force-closure certificates, in numpy (no solver needed).

A backend's :class:`~icr_opt.backends.base.ForceClosureResult` carries
evidence: multipliers ``λ > 0`` with ``Σ λ_i w_i = 0`` (FC, with full rank) or
a direction ``u`` with ``u · w_i ≤ 0`` for every primitive (not FC).  These
functions measure how well a claimed certificate holds.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .tolerance import wrench_scale

__all__ = ["check_fc_certificate", "check_separating_direction"]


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
