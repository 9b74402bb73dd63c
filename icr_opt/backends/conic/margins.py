"""Cone-rule margins by batched Clarabel LPs / SOCPs (the conic backend's decision).

The exact, solver-free closed form of the same margins is
:func:`icr_opt.cone_rule.cone_zone_margins_closed_form`.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ...cone_rule import margin_lines
from ...tolerance import DEFAULT, Tolerances
from .problems import _build_margins_circular, _build_margins_polyhedral
from .solver import _compiled

__all__ = ["cone_zone_margins"]


def _chunks_by_rows(count: np.ndarray, B: int):
    """Pairs with at least one row, sorted by their number of rows, cut into chunks of ``B``.

    Rows are padded to a multiple of 4.  Yields ``(pairs (≤ B,), R_pad)``.
    Pairs without rows (every row ≥ 0 on the whole cone) have ``s = 0`` and are
    not sent to the solver.
    """
    active = np.flatnonzero(count > 0)
    order = active[np.argsort(count[active], kind="stable")]
    for start in range(0, order.shape[0], B):
        pairs = order[start:start + B]
        r_pad = 4 * int(math.ceil(max(int(count[pairs].max(initial=0)), 1) / 4))
        yield pairs, r_pad


def _pad_rows(v: np.ndarray, pairs: np.ndarray, B: int, R: int) -> np.ndarray:
    """``v[pairs, :R]`` as an (R, B) array, zero-padded (zero lines) in both directions."""
    out = np.zeros((R, B))
    w = min(R, v.shape[1])
    out[:w, :pairs.shape[0]] = v[pairs, :w].T
    return out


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
    SOCP (circular: ``f_t = μ τ``, ``‖τ‖ ≤ 1``), objective ``Σ s`` with ``s ≤ 0``.  Rows are
    padded with the zero line (which is the cap, so padding changes nothing)
    to a multiple of 4, and chunks to ``chunk`` pairs (a power of two ≥ 16 for
    small batches), so few compiled problems are reused.  With ``presolve`` (default) each pair's rows are
    first reduced exactly to the Pareto-minimal set (see :func:`_prune_lines`:
    rows dominated at both edges of the cone are dropped); pairs are grouped
    by their number of remaining rows.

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
        ``s ≤ 0``; accurate to about ``SOLVER_SLACK · tol.solver`` times the
        wrench scale of the points' primitives.
    """
    m, Z, scale, lines = margin_lines(G, mu, zones, threshold, cone, chunk, presolve)
    if lines is None:
        return np.zeros((m, Z))
    out = np.zeros(lines.n_pairs)
    n_active = int(np.count_nonzero(lines.count))
    if n_active == 0:
        return out.reshape(m, Z)
    # Few distinct shapes: B is ``chunk`` or, for small batches, a power of two ≥ 16.
    B = min(int(chunk), max(16, 1 << (n_active - 1).bit_length()))
    for pairs, R in _chunks_by_rows(lines.count, B):
        n = pairs.shape[0]
        if cone == "polyhedral":
            beta = _pad_rows(lines.beta, pairs, B, R)
            delta = _pad_rows(lines.delta, pairs, B, R)
            values = {f"beta{r}": beta[r] for r in range(R)}
            values.update({f"delta{r}": delta[r] for r in range(R)})
            prob = _compiled(("margins", "polyhedral", B, R), lambda: _build_margins_polyhedral(B, R))
        else:
            c = _pad_rows(lines.c, pairs, B, R)
            g = _pad_rows(lines.g, pairs, B, R)
            values = {f"c{r}": c[r] for r in range(R)}
            values.update({f"g{r}_0": g[r] for r in range(R)})
            prob = _compiled(("margins", "circular", B, R, 1), lambda: _build_margins_circular(B, R, 1))
        sol = prob.solve(values, tol)
        out[pairs] = sol.values["s"][:n]
    return np.minimum(out, 0.0).reshape(m, Z) * scale
