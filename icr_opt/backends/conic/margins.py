"""Cone-rule margins by batched Clarabel LPs / SOCPs (the conic backend's decision).

The exact, solver-free closed form of the same margins is
:func:`icr_opt.cone_rule.cone_zone_margins_closed_form`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...cone_rule import margin_lines
from ...tolerance import DEFAULT, Tolerances
from . import problems, solver

__all__ = ["cone_zone_margins"]


def _witness_margins(beta: np.ndarray, delta: np.ndarray, mask: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Exact capped margins ``min(0, max_c min_r (β_r + λ_c Δ_r))`` over a few candidate ``λ_c`` per pair.

    ``beta``, ``delta``, ``mask`` (n, R): each pair's lines; ``lam`` (n,): the
    solver's ``λ``.  Candidates: ``lam``, the two edges 0 and 1, and where the
    line lowest at ``lam`` crosses each other line and the cap 0 (the
    optimum is such a crossing when the solver's ``λ`` lies next to it, so
    the polish recovers it exactly).  Every candidate is a wrench of the
    cone, so the result never exceeds the true margin.
    """
    n = beta.shape[0]
    vals = np.where(mask, beta + lam[:, None] * delta, np.inf)
    k = np.argmin(vals, axis=1)
    bk, dk = beta[np.arange(n), k], delta[np.arange(n), k]
    b2 = np.concatenate([beta, np.zeros((n, 1))], axis=1)
    d2 = np.concatenate([delta, np.zeros((n, 1))], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = (b2 - bk[:, None]) / (dk[:, None] - d2)
    cross = np.clip(np.nan_to_num(cross, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)
    cand = np.concatenate([lam[:, None], np.zeros((n, 1)), np.ones((n, 1)), cross], axis=1)     # (n, C)
    phi = np.where(mask[:, None, :], beta[:, None, :] + cand[:, :, None] * delta[:, None, :], np.inf).min(axis=2)
    return np.minimum(phi.max(axis=1), 0.0)


def cone_zone_margins(G: np.ndarray, mu, zones: Sequence[np.ndarray], threshold: float,
                      cone: str = "polyhedral", chunk: int = 512, tol: Tolerances = DEFAULT,
                      presolve: bool = True) -> np.ndarray:
    """Capped zone margins of friction cones, by batched LP / SOCP solves.

    ``s[j, z] = min(0, max_w min_k (a_k · w) − threshold)`` where ``w`` ranges
    over the wrenches of point j's friction cone with unit normal force (the
    convex combinations of its two primitives) and ``a_k`` over the rows of
    zone z.  The cone hits zone z iff ``s[j, z] ≥ −hit_slack(scale, tol)``.

    The (point, zone) pairs are solved ``chunk`` at a time, one Clarabel call
    per chunk: a block-diagonal LP (polyhedral: ``λ ∈ [0, 1]`` per pair) or
    SOCP (circular: ``f_t = μ τ``, ``‖τ‖ ≤ 1``), objective ``Σ s`` with ``s ≤ 0``,
    built directly in Clarabel's form (:mod:`.problems`).  With ``presolve``
    (default) each pair's rows are first reduced exactly to the Pareto-minimal
    set (:func:`icr_opt.cone_rule.prune_lines`: rows dominated at both edges of
    the cone are dropped); pairs are grouped by their number of remaining rows.

    The value returned is not the solver's objective but the *exact* margin
    (in numpy) of the best of a few wrenches of the cone: the one the solver
    found (its ``λ`` clipped to ``[0, 1]``, or ``τ = 2λ − 1`` to ``[−1, 1]``),
    the two edges, and the crossings of the line lowest there with the others
    (:func:`_witness_margins`).  They are feasible, so ``s`` never exceeds the
    true margin and a point is accepted only on evidence that holds exactly;
    ``s`` is at least the primitive rule's margin, and equals the true margin
    once the solver's ``λ`` is next to the optimum.

    Parameters
    ----------
    G : ndarray, shape (m, d, 2)
        Force maps of the candidate points.
    mu : float or ndarray, shape (m,)
    zones : list of ndarray, each (r_z, d)
        Unit normals of each zone (an empty zone is always hit).
    threshold : float
        ``q``.
    cone : {"polyhedral", "circular"}
    chunk : int
        Pairs per solver call.
    tol : Tolerances
    presolve : bool
        Drop dominated rows before solving (exact).

    Returns
    -------
    ndarray, shape (m, Z)
        ``s ≤ 0``, with ``s ≤`` the exact margin ``≤ s + SOLVER_SLACK · tol.solver · scale``
        (``scale`` the wrench scale of the points' primitives).
    """
    m, Z, scale, lines = margin_lines(G, mu, zones, threshold, cone, chunk, presolve)
    if lines is None:
        return np.zeros((m, Z))
    out = np.zeros(lines.n_pairs)
    active = np.flatnonzero(lines.count > 0)
    # pairs with similar numbers of lines share a chunk (less padding in the mask)
    active = active[np.argsort(lines.count[active], kind="stable")]
    for start in range(0, active.shape[0], int(chunk)):
        pairs = active[start:start + int(chunk)]
        R = max(int(lines.count[pairs].max(initial=0)), 1)
        mask = np.arange(R)[None, :] < lines.count[pairs][:, None]
        if cone == "polyhedral":
            beta, delta = lines.beta[pairs, :R], lines.delta[pairs, :R]
            sol = solver.solve(problems.margins_polyhedral(beta, delta, mask), tol)
            lam = np.clip(sol.values["lam"], 0.0, 1.0)
        else:
            c, g = lines.c[pairs, :R], lines.g[pairs, :R]
            sol = solver.solve(problems.margins_circular(c, g[:, :, None], mask), tol)
            lam = (np.clip(sol.values["tau"][:, 0], -1.0, 1.0) + 1.0) / 2      # τ = 2λ − 1
        out[pairs] = _witness_margins(lines.beta[pairs, :R], lines.delta[pairs, :R], mask, lam)
    return np.minimum(out, 0.0).reshape(m, Z) * scale
