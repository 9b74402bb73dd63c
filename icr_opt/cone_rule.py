"""The cone rule's geometry in numpy: margins of friction cones against search zones.

Solver-free.  For a candidate point with force map ``G`` (d, 2) the wrenches
of its friction cone with unit normal force are ``λ w_l + (1 − λ) w_r``,
``λ ∈ [0, 1]`` (both cone models in 2D).  A zone ``{w : a_k · w ≥ q}`` is hit
when some such wrench satisfies every row; the capped margin
``s = min(0, max_λ min_k (a_k · w(λ)) − q)`` measures it.  The ``hull``
backend decides the rule with :func:`cone_zone_hits` (an interval
intersection per point and zone, linear in the zone's rows; for all
contacts of one link at once :func:`cone_link_masks`);
:func:`cone_zone_margins_closed_form` gives the margins' values (cubic in
the rows: a reference); the ``conic`` backend solves the same margins as
batched LPs and shares the input handling (:func:`margin_lines`) defined
here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import InputError
from .tolerance import DEFAULT, Tolerances, wrench_scale, zone_slack
from .wrench import primitive_wrenches

__all__ = ["CONES", "ZoneLines", "check_cone", "cone_link_masks", "cone_zone_hits", "cone_zone_margins_closed_form",
           "contact_masks", "hit_slack", "margin_inputs", "margin_lines", "prune_lines", "segment_hits",
           "zone_rows"]

#: Friction-cone models: the conic hull of the two edges, or ``‖f_t‖ ≤ μ f_n``.
CONES = ("polyhedral", "circular")


def check_cone(cone: str) -> str:
    if cone not in CONES:
        raise InputError(f"unknown cone model {cone!r} (choose 'polyhedral' or 'circular')", field="cone")
    return cone


def hit_slack(scale: float, tol: Tolerances = DEFAULT, exact: bool = False) -> float:
    """Slack for the hit test ``s[j, z] ≥ −hit_slack(...)`` on zone margins.

    ``(tol.zone + SOLVER_SLACK · tol.solver) · scale`` for margins computed by
    Clarabel (:func:`cone_zone_margins`), ``tol.zone · scale`` for the exact
    :func:`cone_zone_margins_closed_form`.  ``scale`` is the wrench scale the
    zones are judged in (the grasp's, see :mod:`icr_opt.tolerance`).
    """
    return zone_slack(scale, tol, solver=not exact)


def zone_rows(zones: Sequence[np.ndarray], d: int) -> tuple[np.ndarray, np.ndarray]:
    """Stack zones (r_z, d) into (Z, R, d) with a validity mask (Z, R), R = max r_z ≥ 1."""
    arrs = []
    for z, A in enumerate(zones):
        A = np.asarray(A, dtype=float)
        if A.size == 0:
            A = A.reshape(0, d)
        if A.ndim != 2 or A.shape[1] != d:
            raise InputError(f"zone {z} must have shape (r, {d}), got {A.shape}", field=f"zones[{z}]")
        if not np.all(np.isfinite(A)):
            raise InputError(f"zone {z} has non-finite normals", field=f"zones[{z}]")
        arrs.append(A)
    R = max([A.shape[0] for A in arrs] + [1])
    rows = np.zeros((len(arrs), R, d))
    mask = np.zeros((len(arrs), R), dtype=bool)
    for z, A in enumerate(arrs):
        rows[z, :A.shape[0]] = A
        mask[z, :A.shape[0]] = True
    return rows, mask


def margin_inputs(G, mu, zones, threshold, cone, chunk):
    check_cone(cone)
    G = np.asarray(G, dtype=float)
    if G.ndim != 3 or G.shape[2] != 2:
        raise InputError(f"G must have shape (m, d, 2), got {G.shape}")
    m, d = G.shape[0], G.shape[1]
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (m,)).astype(float)
    threshold = float(threshold)
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(mu)) and np.isfinite(threshold)):
        raise InputError("non-finite force maps, friction or threshold")
    if int(chunk) < 1:
        raise InputError(f"chunk must be ≥ 1, got {chunk}", field="chunk")
    rows, mask = zone_rows(list(zones), d)
    return G, mu, threshold, rows, mask


class ZoneLines:
    """The margin lines of every (point, zone) pair, in normalised units.

    Pair ``p = j * Z + z``.  For row r of zone z, the wrench ``λ w_l + (1 − λ) w_r``
    of point j has margin ``a_r · w − q = β + λ Δ`` (``β`` at the edge ``w_r``,
    ``β + Δ`` at ``w_l``).  In the circular parametrisation
    ``w = G[:, 0] + μ τ G[:, 1]`` with ``|τ| ≤ 1`` the same line is ``c + g τ``
    (``g`` includes ``μ``).  Rows beyond ``r_z`` are the zero line, i.e. the cap
    at 0.
    """

    def __init__(self, G, mu, threshold, rows, mask, scale, presolve: bool):
        m = G.shape[0]
        Z, R = mask.shape
        Gs = G / scale
        q = threshold / scale
        cn = np.where(mask[None], np.einsum("md,zrd->mzr", Gs[:, :, 0], rows) - q, 0.0).reshape(m * Z, R)
        gt = np.where(mask[None], np.einsum("md,zrd->mzr", Gs[:, :, 1] * mu[:, None], rows), 0.0)
        gt = gt.reshape(m * Z, R)
        at_l = cn + gt                         # margin at w_l = G [1, μ]   (τ = +1)
        at_r = cn - gt                         # margin at w_r = G [1, -μ]  (τ = -1)
        if presolve:
            idx, count = prune_lines(at_r, at_l)
        else:
            count = np.tile(mask.sum(axis=1), m)
            idx = np.where(np.tile(mask, (m, 1)), np.arange(R)[None, :], -1)
        valid = idx >= 0
        take = np.maximum(idx, 0)

        def gather(v):
            return np.where(valid, np.take_along_axis(v, take, axis=1), 0.0)

        self.beta = gather(at_r)
        self.delta = gather(at_l) - self.beta
        self.c = gather(cn)
        self.g = gather(gt)
        self.count = count
        self.n_pairs = m * Z


def prune_lines(v0: np.ndarray, v1: np.ndarray):
    """Exact presolve of the margin lines of each pair (rows of ``v0``, ``v1``: values at the two edges).

    A line that is ≥ another at both ends of the segment is ≥ it everywhere on
    it and never attains the minimum alone; a line ≥ 0 at both ends never goes
    below the cap.  Both are dropped; what remains is the Pareto-minimal set
    (sorted by ``v0`` ascending, hence ``v1`` descending).

    Returns
    -------
    idx : ndarray of int, shape (P, R')
        Kept row indices, ``-1`` beyond ``count``.
    count : ndarray of int, shape (P,)
    """
    P = v0.shape[0]
    order = np.lexsort((v1, v0), axis=-1)
    s0 = np.take_along_axis(v0, order, axis=1)
    s1 = np.take_along_axis(v1, order, axis=1)
    prev = np.concatenate([np.full((P, 1), np.inf), np.minimum.accumulate(s1, axis=1)[:, :-1]], axis=1)
    keep = (s1 < prev) & ~((s0 >= 0) & (s1 >= 0))
    count = keep.sum(axis=1)
    width = max(int(count.max(initial=0)), 1)
    pos = np.argsort(~keep, axis=1, kind="stable")[:, :width]
    idx = np.take_along_axis(order, pos, axis=1)
    idx[np.arange(width)[None, :] >= count[:, None]] = -1
    return idx, count


def margin_lines(G, mu, zones, threshold, cone, chunk, presolve):
    """Common prologue of the margin functions: ``(m, Z, scale, lines)``, ``lines`` None when empty."""
    G, mu, threshold, rows, mask = margin_inputs(G, mu, zones, threshold, cone, chunk)
    m, d = G.shape[0], G.shape[1]
    Z = rows.shape[0]
    if m == 0 or Z == 0:
        return m, Z, 1.0, None
    scale = wrench_scale(primitive_wrenches(G, mu).reshape(-1, d))
    return m, Z, scale, ZoneLines(G, mu, threshold, rows, mask, scale, presolve)


def cone_zone_margins_closed_form(G: np.ndarray, mu, zones: Sequence[np.ndarray], threshold: float,
                                  cone: str = "polyhedral", chunk: int = 512,
                                  tol: Tolerances = DEFAULT, presolve: bool = True) -> np.ndarray:
    """Exact, solver-free version of :func:`cone_zone_margins` (same signature and result).

    In 2D the cone's wrenches with unit normal force are ``λ w_l + (1 − λ) w_r``,
    ``λ ∈ [0, 1]`` (for both cone models), and each zone row gives a line
    ``β_k + λ Δ_k``.  ``φ(λ) = min(0, min_k (β_k + λ Δ_k))`` is concave and
    piecewise linear; its maximum over ``[0, 1]`` is attained at 0, 1 or where
    two of its lines (the zero line included) cross, so evaluating ``φ`` at
    those candidates is exact.  ``presolve`` drops dominated lines first (same
    exact reduction as the LP), ``chunk`` only bounds the memory of a numpy
    batch and ``tol`` is unused (common signature).  Hit test: ``s ≥
    −hit_slack(scale, tol, exact=True)``.
    """
    m, Z, scale, lines = margin_lines(G, mu, zones, threshold, cone, chunk, presolve)
    if lines is None:
        return np.zeros((m, Z))
    out = np.zeros(lines.n_pairs)
    order = np.argsort(lines.count, kind="stable")
    start = 0
    while start < order.shape[0]:
        # counts are sorted: the last pair of the window has the most lines
        r = int(lines.count[order[min(start + int(chunk), order.shape[0]) - 1]])
        L = r + 1                                  # kept lines + the zero line
        per = max(1, min(int(chunk), int(4_000_000 // ((2 + L * (L - 1) // 2) * L))))
        pairs = order[start:start + per]
        start += pairs.shape[0]
        r = int(lines.count[pairs].max(initial=0))
        if r == 0:
            continue
        L = r + 1
        b = np.concatenate([lines.beta[pairs, :r], np.zeros((pairs.shape[0], 1))], axis=1)
        dl = np.concatenate([lines.delta[pairs, :r], np.zeros((pairs.shape[0], 1))], axis=1)
        ii, jj = np.triu_indices(L, k=1)
        den = dl[:, ii] - dl[:, jj]
        num = b[:, jj] - b[:, ii]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(den != 0, num / den, 0.0)
        lam = np.clip(lam, 0.0, 1.0)
        cand = np.concatenate([np.zeros((pairs.shape[0], 1)), np.ones((pairs.shape[0], 1)), lam], axis=1)
        phi = np.min(b[:, None, :] + cand[:, :, None] * dl[:, None, :], axis=2)   # (n, C)
        out[pairs] = np.max(phi, axis=1)
    return np.minimum(out, 0.0).reshape(m, Z) * scale


def cone_zone_hits(prims: np.ndarray, zones: Sequence[np.ndarray], threshold: float, slack: float,
                   max_elements: int = 4_000_000) -> np.ndarray:
    """Which friction cones hit which zones, by one interval intersection per (point, zone).

    The wrenches of point ``j``'s cone with unit normal force are ``w(λ) = λ w_l
    + (1 − λ) w_r``, ``λ ∈ [0, 1]`` (both cone models in 2D).  Row ``a_k`` of a
    zone holds on ``w(λ)`` when ``b_k + λ (c_k − b_k) ≥ 0`` with ``b_k = a_k · w_r
    − t`` and ``c_k = a_k · w_l − t`` (``t = threshold − slack``): for every
    ``λ`` if both are ≥ 0, never if both are < 0, else for ``λ`` on one side of
    ``b_k / (b_k − c_k)``.  The cone hits the zone iff the intersection of these
    intervals with ``[0, 1]`` is not empty — the one-variable LP ``max_λ
    min_k`` decided exactly, in time and memory linear in the number of rows.
    A primitive in the zone makes ``λ = 0`` or ``1`` feasible, so the rule is
    never stricter than ``primitive`` (exactly, in floating point too).

    Parameters
    ----------
    prims : ndarray, shape (m, 2, d)
        ``[:, 0]`` is ``w_l``, ``[:, 1]`` is ``w_r`` (see :func:`icr_opt.wrench.primitive_wrenches`).
    zones : list of ndarray, each (r_z, d)
        Unit facet normals of each zone (an empty zone is always hit).
    threshold : float
        ``q``.
    slack : float
        Absolute slack: a row holds when ``a_k · w ≥ threshold − slack``.
    max_elements : int
        Points are processed in batches of at most this many ``(point, row)`` values.

    Returns
    -------
    ndarray of bool, shape (m, Z)
    """
    prims = np.asarray(prims, dtype=float)
    m = prims.shape[0]
    t = float(threshold) - float(slack)
    out = np.ones((m, len(zones)), dtype=bool)
    for z, A in enumerate(zones):
        A = np.asarray(A, dtype=float)
        r = A.shape[0]
        if r == 0:
            continue
        step = max(1, int(max_elements) // (2 * r))
        for s in range(0, m, step):
            chunk = prims[s:s + step]
            # (n, 2, r): rows at w_l (λ = 1) and w_r (λ = 0); one 2-D product instead of n small ones
            V = (chunk.reshape(-1, chunk.shape[-1]) @ A.T).reshape(chunk.shape[0], chunk.shape[1], r)
            V -= t
            neg = V < 0
            # a row negative at both edges is negative on the whole segment: those points miss the zone
            alive = np.flatnonzero(~np.any(neg[:, 0] & neg[:, 1], axis=1))
            hit = np.zeros(V.shape[0], dtype=bool)
            if alive.size:
                hit[alive] = segment_hits(V[alive, 1], V[alive, 0])
            out[s:s + step, z] = hit
    return out


def segment_hits(b: np.ndarray, c: np.ndarray, starts: np.ndarray | None = None) -> np.ndarray:
    """Whether some ``λ ∈ [0, 1]`` has ``b_k + λ (c_k − b_k) ≥ 0`` for every ``k``: the interval test of one row each.

    ``b`` and ``c`` ``(n, r)`` are each line's values at ``λ = 0`` and ``1``
    (in :func:`cone_zone_hits`, a zone row at ``w_r`` and at ``w_l`` less
    ``t``), and no row may be negative at both ends (such a pair is a miss,
    decided before).  A row negative at ``λ = 0`` only needs ``λ ≥ b / (b −
    c)``, one negative at ``λ = 1`` only ``λ ≤ b / (b − c)``.  ``starts``: the
    columns where each of several blocks of rows begins (:func:`cone_link_masks`:
    one block per zone); the test is then made per block.

    Returns
    -------
    ndarray of bool, shape (n,), or (n, blocks) with ``starts``
    """
    neg_b, neg_c = b < 0, c < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = b / (b - c)                       # where a row changes sign (used where the signs differ)
    lo, hi = np.where(neg_b, cross, 0.0), np.where(neg_c, cross, 1.0)
    if starts is None:
        return np.max(lo, axis=1) <= np.min(hi, axis=1)
    return np.maximum.reduceat(lo, starts, axis=1) <= np.minimum.reduceat(hi, starts, axis=1)


def contact_masks(hit: np.ndarray, counts: Sequence[int]) -> np.ndarray:
    """Per contact, the points that hit all of its zones: ``hit`` ``(Z, m)`` holds one row per zone, contact by
    contact, ``counts[c]`` of them for contact ``c``; shape (len(counts), m), all True for a contact with none."""
    out = np.ones((len(counts), hit.shape[1]), dtype=bool)
    z = 0
    for c, n in enumerate(counts):  # a loop: a link holds one or two contacts, and this is the ICRs' hot path
        if n:
            np.logical_and.reduce(hit[z:z + n], axis=0, out=out[c])
        z += n
    return out


def cone_link_masks(flat_t: np.ndarray, zone_sets: Sequence[Sequence[np.ndarray]], t: float) -> np.ndarray:
    """:func:`cone_zone_hits` for several contacts of one link at once: which points qualify for each.

    The same interval intersection per (point, zone), from one product of
    every zone row of every contact with all of the link's primitives, and
    reductions over each zone's block of rows.  That product is the one the
    rule ``primitive`` tests (``icr_opt.icr.primitive_zone_masks``), so a point
    qualifying under ``primitive`` qualifies here too, bit for bit.

    Parameters
    ----------
    flat_t : ndarray, shape (d, 2m)
        The link's primitive wrenches, column ``2j`` is ``w_l`` and ``2j + 1``
        is ``w_r`` of sample ``j``.
    zone_sets : list of list of ndarray (r, d)
        The search zones of each contact.
    t : float
        A row holds on ``w`` when ``a_k · w − t ≥ 0`` (``t`` = ``q`` minus the slack).

    Returns
    -------
    ndarray of bool, shape (len(zone_sets), m)
        Row ``c``: the points whose cone hits every zone of contact ``c`` (all
        True for a contact without zones).
    """
    m = flat_t.shape[1] // 2
    kept = [[A for A in zones if A.shape[0]] for zones in zone_sets]  # an empty zone is always hit
    rows = [A for zones in kept for A in zones]
    if not rows:
        return np.ones((len(zone_sets), m), dtype=bool)
    V = np.concatenate(rows) @ flat_t                  # (R, 2m): every zone row against every primitive
    V -= t
    neg = V < 0                                        # the row fails at the primitive (column 2j: w_l, λ = 1)
    starts = np.cumsum([0] + [A.shape[0] for A in rows[:-1]])
    some = np.logical_or.reduceat
    miss = some(neg, starts, axis=0)                   # (Z, 2m): the primitive is not in the zone
    hit = ~(miss[:, 0::2] & miss[:, 1::2])             # (Z, m): a primitive in the zone, λ = 0 or 1 works
    dead = some(neg[:, 0::2] & neg[:, 1::2], starts, axis=0)  # a row fails on the whole segment
    open_ = np.flatnonzero(~np.logical_and.reduce(hit | dead, axis=0))  # points some zone leaves undecided
    if open_.size:  # the interval test on those points, zone by zone (a dead zone stays a miss)
        hit[:, open_] = segment_hits(V[:, 2 * open_ + 1].T, V[:, 2 * open_].T, starts).T & ~dead[:, open_]
    return contact_masks(hit, [len(zones) for zones in kept])
