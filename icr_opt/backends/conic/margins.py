"""Cone-rule margins and hits by batched Clarabel LPs / SOCPs (the conic backend's decision).

The exact, solver-free closed form of the same margins is
:func:`icr_opt.cone_rule.cone_zone_margins_closed_form`; the ``hull``
backend decides the hits by interval intersections
(:func:`icr_opt.cone_rule.cone_zone_hits`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...cone_rule import margin_lines, prune_lines, segment_hits
from ...errors import SolverError
from ...tolerance import DEFAULT, Tolerances
from . import problems, solver

__all__ = ["HIT_CHUNK", "cone_zone_hits_lp", "cone_zone_hits_lp_groups", "cone_zone_margins"]

#: Most (point, zone) pairs in one block-diagonal LP of :func:`cone_zone_hits_lp`.  Clarabel's
#: tolerances apply to the whole problem, so smaller blocks keep each pair's answer accurate.
HIT_CHUNK = 64


def _solve_blocks(kind: str, build, n: int, chunk: int, tol: Tolerances, unsolved_ok: bool = False,
                 accept: tuple = ("Solved",)) -> list:
    """Solve pairs ``0..n-1`` ``chunk`` at a time; ``build(idx)`` gives the data of pairs ``idx``.

    Only the statuses ``accept`` (default ``Solved``) are accepted: a chunk
    ending otherwise is split in two and solved again; a single pair that still
    does not end so raises its :class:`~icr_opt.errors.SolverError`, or,
    with ``unsolved_ok``, comes back with the solution None (the caller
    decides it without Clarabel).  Returns ``[(idx, solution), ...]``.
    """
    todo = [np.arange(s, min(s + int(chunk), n)) for s in range(0, n, int(chunk))][::-1]
    out = []
    while todo:
        idx = todo.pop()
        try:
            out.append((idx, solver.solve(build(idx), tol, accept=accept)))
        except SolverError as exc:
            if idx.size == 1:
                if unsolved_ok:
                    out.append((idx, None))
                    continue
                raise SolverError(f"Clarabel did not solve the {kind} problem of one (point, zone) pair",
                                  exc.status) from exc
            h = idx.size // 2
            todo += [idx[h:], idx[:h]]
    return out


def _witness_margins(beta: np.ndarray, delta: np.ndarray, mask: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Exact capped margins ``min(0, max_c min_r (β_r + λ_c Δ_r))`` over a few candidate ``λ_c`` per pair.

    ``beta``, ``delta``, ``mask`` (n, R): each pair's lines; ``lam`` (n,): the
    solver's ``λ``.  Candidates: ``lam``, the two edges 0 and 1, and the
    nearest points left and right of ``lam`` where the line lowest at ``lam``
    crosses another line or the cap 0 (the concave ``min_r`` follows that
    line up to there, so when the solver's ``λ`` lies next to the optimum
    the polish recovers it exactly).  Every candidate is a wrench of the
    cone, so the result never exceeds the true margin.  Time and memory
    linear in ``R`` per pair.
    """
    n = beta.shape[0]
    rows = np.arange(n)
    vals = np.where(mask, beta + lam[:, None] * delta, np.inf)
    k = np.argmin(vals, axis=1)
    bk, dk = beta[rows, k], delta[rows, k]
    b2 = np.concatenate([beta, np.zeros((n, 1))], axis=1)            # the lines and the cap 0
    d2 = np.concatenate([delta, np.zeros((n, 1))], axis=1)
    live = np.concatenate([mask, np.ones((n, 1), dtype=bool)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = (b2 - bk[:, None]) / (dk[:, None] - d2)
    cross = np.where(live & np.isfinite(cross), cross, np.nan)
    with np.errstate(invalid="ignore"):
        right = np.min(np.where(cross > lam[:, None], cross, np.inf), axis=1)
        left = np.max(np.where(cross < lam[:, None], cross, -np.inf), axis=1)
    cand = np.stack([lam, np.zeros(n), np.ones(n), np.clip(left, 0.0, 1.0), np.clip(right, 0.0, 1.0)], axis=1)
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
    the two edges, and the nearest crossings of the line lowest there with the others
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

    def rows(idx):
        pairs = active[idx]
        R = max(int(lines.count[pairs].max(initial=0)), 1)
        return pairs, R, np.arange(R)[None, :] < lines.count[pairs][:, None]

    def build(idx):
        pairs, R, mask = rows(idx)
        if cone == "polyhedral":
            return problems.margins_polyhedral(lines.beta[pairs, :R], lines.delta[pairs, :R], mask)
        return problems.margins_circular(lines.c[pairs, :R], lines.g[pairs, :R][:, :, None], mask)

    for idx, sol in _solve_blocks(f"margins_{cone}", build, active.shape[0], chunk, tol):
        pairs, R, mask = rows(idx)
        if cone == "polyhedral":
            lam = np.clip(sol.values["lam"], 0.0, 1.0)
        else:
            lam = (np.clip(sol.values["tau"][:, 0], -1.0, 1.0) + 1.0) / 2      # τ = 2λ − 1
        out[pairs] = _witness_margins(lines.beta[pairs, :R], lines.delta[pairs, :R], mask, lam)
    return np.minimum(out, 0.0).reshape(m, Z) * scale


def cone_zone_hits_lp(prims: np.ndarray, zones: Sequence[np.ndarray], threshold: float, slack: float,
                      tol: Tolerances = DEFAULT, chunk: int = HIT_CHUNK) -> np.ndarray:
    """Which friction cones hit which zones, decided by batched one-variable LPs.

    The cone of point ``j`` hits zone ``z`` when some wrench ``w(λ) = λ w_l +
    (1 − λ) w_r``, ``λ ∈ [0, 1]``, has ``a_k · w ≥ t`` for every row ``a_k``
    (``t = threshold − slack``).  With ``b_k = a_k · w_r − t`` and ``c_k = a_k ·
    w_l − t`` (the row's values at ``λ = 0`` and ``1``, exact numpy margins of
    the two primitives):

    * every ``b_k ≥ 0`` or every ``c_k ≥ 0``: a primitive is a witness — hit;
    * some row has ``b_k < 0`` and ``c_k < 0``: that row is negative on the
      whole segment (an exact certificate) — miss;
    * otherwise (each row negative at most at one end) the answer depends on
      an interior ``λ``: these pairs, usually a few per cent, go to Clarabel,
      one block-diagonal LP (:func:`~.problems.margins_polyhedral`) per
      ``chunk`` pairs after the exact presolve
      (:func:`~icr_opt.cone_rule.prune_lines`), each pair's lines divided by
      their largest magnitude.  The LP's ``λ`` is then judged exactly: the pair
      is a hit only when the numpy margin of a witness wrench of the cone (the
      LP's ``λ`` or the nearest crossings of the line lowest there, :func:`_witness_margins`)
      is ``≥ 0``.

    So every hit rests on an exact margin of a wrench of the cone (as for
    :func:`cone_zone_margins`), and only ``Solved`` LPs are used
    (:func:`_solve_blocks`); a pair whose LP does not end ``Solved`` even
    alone (e.g. one pair of ``paper_ex1`` at ``μ = 1e8`` ends ``AlmostSolved``)
    is decided by the exact interval test of the ``hull`` backend
    (:func:`icr_opt.cone_rule.segment_hits`) instead of raising.

    Parameters
    ----------
    prims : ndarray, shape (m, 2, d)
        ``[:, 0]`` is ``w_l``, ``[:, 1]`` is ``w_r`` (:func:`icr_opt.wrench.primitive_wrenches`).
    zones : list of ndarray, each (r_z, d)
        Unit facet normals of each zone (an empty zone is always hit).
    threshold, slack : float
        ``q`` and the absolute zone slack.
    tol : Tolerances
    chunk : int
        Pairs per Clarabel call.

    Returns
    -------
    ndarray of bool, shape (m, Z)
    """
    return cone_zone_hits_lp_groups([(prims, zones)], threshold, slack, tol, chunk)[0]


def cone_zone_hits_lp_groups(groups: Sequence[tuple], threshold: float, slack: float, tol: Tolerances = DEFAULT,
                             chunk: int = HIT_CHUNK) -> list:
    """:func:`cone_zone_hits_lp` of several ``(prims, zones)`` groups (e.g. links) whose LPs are batched together.

    The undecided pairs of every group share the chunks of one sequence of
    Clarabel calls; each pair's answer is judged as in :func:`cone_zone_hits_lp`.

    Returns
    -------
    list of ndarray of bool, one ``(m_g, Z_g)`` per group
    """
    t = float(threshold) - float(slack)
    outs, open_b, open_c, where = [], [], [], []
    for g, (prims, zones) in enumerate(groups):
        prims = np.asarray(prims, dtype=float)
        m = prims.shape[0]
        out = np.ones((m, len(zones)), dtype=bool)
        outs.append(out)
        for z, A in enumerate(zones):
            A = np.asarray(A, dtype=float)
            r = A.shape[0]
            if r == 0 or m == 0:
                continue
            V = (prims.reshape(-1, prims.shape[-1]) @ A.T).reshape(m, 2, r)
            V -= t
            c, b = V[:, 0], V[:, 1]
            hit = np.all(b >= 0, axis=1) | np.all(c >= 0, axis=1)
            undecided = ~hit & ~np.any((b < 0) & (c < 0), axis=1)
            out[:, z] = hit
            j = np.flatnonzero(undecided)
            if j.size:
                open_b.append(b[j])
                open_c.append(c[j])
                where.append((g, z, j))
    if not where:
        return outs
    R = max(v.shape[1] for v in open_b)
    P = sum(v.shape[0] for v in open_b)
    # rows beyond a zone's own are the zero line (≥ 0 at both ends: dropped by the presolve)
    b, c = np.zeros((P, R)), np.zeros((P, R))
    start = 0
    for vb, vc in zip(open_b, open_c):
        b[start:start + vb.shape[0], :vb.shape[1]] = vb
        c[start:start + vb.shape[0], :vb.shape[1]] = vc
        start += vb.shape[0]
    idx, count = prune_lines(b, c)
    keep = idx >= 0
    take = np.maximum(idx, 0)
    beta = np.where(keep, np.take_along_axis(b, take, axis=1), 0.0)           # value at λ = 0
    delta = np.where(keep, np.take_along_axis(c, take, axis=1), 0.0) - beta   # slope in λ
    # one positive factor per pair: the LP's argmax λ is unchanged, its blocks are of unit size
    norm = np.maximum(np.max(np.abs(beta), axis=1), np.max(np.abs(beta + delta), axis=1))
    norm = np.where(norm > 0, norm, 1.0)
    order = np.argsort(count, kind="stable")                                  # similar sizes share a chunk
    hit = np.zeros(b.shape[0], dtype=bool)

    def rows(i):
        pairs = order[i]
        Rp = max(int(count[pairs].max(initial=0)), 1)
        return pairs, Rp, np.arange(Rp)[None, :] < count[pairs][:, None]

    def build(i):
        pairs, Rp, mask = rows(i)
        return problems.margins_polyhedral(beta[pairs, :Rp] / norm[pairs, None],
                                           delta[pairs, :Rp] / norm[pairs, None], mask)

    for i, sol in _solve_blocks("margins_polyhedral", build, order.shape[0], chunk, tol, unsolved_ok=True):
        pairs, Rp, mask = rows(i)
        if sol is None:  # a pair whose LP Clarabel does not solve even alone: the exact interval test decides it
            hit[pairs] = segment_hits(b[pairs], c[pairs])
            continue
        lam = np.clip(sol.values["lam"], 0.0, 1.0)
        hit[pairs] = _witness_margins(beta[pairs, :Rp], delta[pairs, :Rp], mask, lam) >= 0.0
    start = 0
    for g, z, j in where:
        outs[g][j, z] = hit[start:start + j.size]
        start += j.size
    return outs
