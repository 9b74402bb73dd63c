"""Hull margins of many grasps whose origin lies outside the hull, mostly without a full Qhull run.

The ``hull`` backend's margin of a grasp (docs/concepts.md, docs/batch.md)
is ``min_k h_k / s``: the smallest offset ``h_k`` of a facet hyperplane
``n_k · y = h_k`` (``|n_k| = 1``) of ``conv(Y)``, ``Y`` the primitive
wrenches in margin coordinates (:func:`icr_opt.tolerance.margin_coordinates`),
``s`` their largest norm.  When the origin lies outside, the minimum is
negative and only facets near the origin's side matter.  This module finds
it exactly from a small part of the hull:

1. ``p``, a point of ``conv(Y)`` close to the origin: the minimum-norm point
   by Wolfe's algorithm, run on all grasps at once in numpy
   (:func:`nearest_points`).  Every facet satisfies ``h_k ≥ n_k · p``
   whatever ``p`` is, as long as it lies in the hull; closeness only makes
   the next steps cheap.
2. An upper bound ``U``: the offset of some true facet, the hyperplane
   through the support of ``p`` when that is ``d`` points and every point
   lies on its inner side; its offset then equals ``-|p|`` (to rounding),
   the lower bound, and is the margin.  Else the facets that support every
   point of the hull of a few points near ``p``: the simplex of ``d + 1``
   (the support, then the points that sort first below), then up to
   :data:`~icr_opt.batch_local_hulls.LOCAL_EXTRA` more, in closed form for all grasps at once
   (:func:`icr_opt.batch_local_hulls._local_hulls`, :func:`~icr_opt.batch_local_hulls._local_facets`: every ``d``-subset in the
   simplex's barycentric coordinates), or Qhull on a few more points, one
   grasp at a time (:func:`_from_candidates`).
3. Which points can lie on a facet with ``h ≤ U``: such a facet's unit
   normal ``u`` has ``u · p ≤ h ≤ U``, so it lies within the angle ``θ``
   (``cos θ = U / L``, ``L = -|p|``) of ``w = -p / |p|``; and each of its
   points ``y`` has ``u · (y - p) ≥ 0``.  With ``g = L - w · y`` (how far
   ``y`` lies below the plane through ``p`` normal to ``w``) and ``r`` the
   length of ``y``'s component orthogonal to ``w``, that needs
   ``g ≤ r tan θ`` (:func:`_candidates`).  The candidates ``V`` are the
   points passing this test (with a slack), plus the support of ``p``.
4. Every facet of ``conv(Y)`` with ``h ≤ U`` has its points in ``V``, so it
   is a facet of ``conv(V)``; every facet of ``conv(V)`` with ``h ≤ U``
   supports ``conv(Y)`` (the other points lie strictly on its inner side by
   step 3, checked again in numpy).  So once the points a bound allows are
   all among those whose hull was computed (the closed-form hulls of step
   2, grown to the allowed points at most :data:`~icr_opt.batch_local_hulls.LOCAL_ROUNDS` times, or
   Qhull's input, grown at most :data:`MAX_ROUNDS` times), the smallest
   facet offset of that hull is the margin.

The facets found are the hyperplanes Qhull finds on all the points, so the
margins equal ``analyze_grasp``'s to rounding.  Whatever is not proven this
way (rank-deficient, nearly flat or ill-conditioned point sets, see
:data:`MAX_CONDITION`; the origin near the hull but not on it to rounding;
Qhull errors; in the closed-form hulls, a point within :data:`SIGN_RTOL`
of a candidate facet's hyperplane near the minimum, or an affinely dependent
``d``-subset whose affine hull comes close enough to the origin's side to
carry such a facet; near-minimal facets whose offsets differ by less than the
incidence tolerance but more than rounding, which the backend's facet
merging could resolve either way) is left to the caller, who runs the
backend's own computation.  The origin on the hull's boundary to rounding
(both bounds within :data:`ROUNDING_WIDTH` of 0, the upper one from a
separating direction the caller passes) gives the margin 0.
"""

from __future__ import annotations

import numpy as np

from .batch_local_hulls import _inverses, _local_hulls, _well_conditioned
from .qhull import try_hull_planes
from .tolerance import AFFINE_RCOND as AFFINE_RCOND
from .tolerance import AFFINE_ROUNDING as AFFINE_ROUNDING
from .tolerance import (
    AGREE_RTOL,
    DEFAULT,
    FLAT_CLEAR,
    MAX_CONDITION,
    MIN_DISTANCE,
    NEAR_FLAT_FACTOR,
    ROUNDING_WIDTH,
    SUPPORT_RTOL,
    WOLFE_TOL,
    WOLFE_ZERO,
    Tolerances,
    rank_from_singular_values,
)
from .tolerance import SIGN_RTOL as SIGN_RTOL

__all__ = ["nearest_points", "outside_margins"]

#: Iterations of the batched Wolfe algorithm, per primitive wrench.
WOLFE_ITER = 6

#: Qhull runs on candidate sets per grasp at most (each on more points).
MAX_ROUNDS = 4


def margin_frames(P: np.ndarray, tol: Tolerances = DEFAULT, spectra: tuple | None = None):
    """:func:`~icr_opt.tolerance.margin_coordinates` of each ``P[b]`` (B, N, d), at once.

    ``spectra`` ``(s (B, d), vt (B, d, d))``: the SVD of the column-normalized
    ``P`` (``np.linalg.svd(P / D, full_matrices=False)``), when the caller has
    it; else computed here.

    Returns ``(Y (B, N, d), rank (B,), scale (B,), flat (B,), Tinv (B, d, d), T (B, d, d))``:
    the points in margin coordinates ``Y = P @ T`` (only meaningful where
    ``rank == d``), their rank, their largest norm, whether they are flat or
    nearly (the backend's flatness test of ``Y``, with a factor 10 of room)
    and ``T⁻¹`` (so that ``u · w = (T⁻¹ u) · y``) and ``T`` (a plane ``n · y = h``
    is ``(T n) · w = h``).
    """
    B, N, d = P.shape
    D = np.abs(P).max(axis=1)
    D[~(D > 0)] = 1.0
    if spectra is None:
        _, s, vt = np.linalg.svd(P / D[:, None, :], full_matrices=False)
    else:
        s, vt = spectra
    rank = rank_from_singular_values(s, tol.rank_rtol)
    whole = rank == d
    s = np.where(whole[:, None], s, 1.0)                 # the others are not used: any invertible T
    T = (np.swapaxes(vt, 1, 2) / s[:, None, :]) / D[:, :, None]
    Y = np.einsum("bnd,bde->bne", P, T)
    scale = np.sqrt(np.einsum("bnd,bnd->bn", Y, Y).max(axis=1))
    flat = ~whole
    # Y = U of the SVD has orthonormal columns, so the centred points' Gram matrix is I - N ȳ ȳᵀ: their
    # singular values are 1 and sqrt(1 - N |ȳ|²).  Where that is clearly above the flatness threshold (with
    # room for the rounding of Y at a condition number up to MAX_CONDITION), no SVD is needed
    mean = Y.mean(axis=1)
    clear = whole & (1.0 - N * np.einsum("bd,bd->b", mean, mean) >= FLAT_CLEAR)
    check = np.flatnonzero(whole & ~clear)
    if check.size:
        c = np.linalg.svd(Y[check] - mean[check][:, None, :], compute_uv=False)
        # the backend's flatness rule (affine rank below d) with NEAR_FLAT_FACTOR (10) times its tolerance:
        # nearly flat counts too
        flat[check] = rank_from_singular_values(c, NEAR_FLAT_FACTOR * tol.rank_rtol, reference=scale[check]) < d
    Tinv = (vt * s[:, :, None]) * D[:, None, :]          # diag(s) Vᵀ diag(D)
    # condition number above MAX_CONDITION (rank below d at rtol 1 / MAX_CONDITION): left to the backend
    flat |= rank_from_singular_values(s, 1.0 / MAX_CONDITION) < d
    return Y, rank, scale, flat, Tinv, T


def nearest_points(Z: np.ndarray, max_iter: int | None = None) -> np.ndarray:
    """Weights ``λ`` (B, N) of a point of each ``conv(Z[b])`` near the origin (Wolfe's algorithm, all at once).

    ``Z`` (B, N, d) with rows of length at most about 1.  ``λ ≥ 0``,
    ``Σ λ = 1``; the point is ``λ @ Z[b]``.  Wolfe's minimum-norm-point
    algorithm: a corral of at most ``d + 1`` affinely independent points
    (slots of an index array) and the minimum-norm point of their affine
    hull, stepped back into their convex hull when a weight turns negative;
    the point most against ``x`` joins while ``min_i z_i · x < |x|²``.
    Every grasp makes one small affine solve per iteration, until optimal,
    ``max_iter`` or a numerical failure; the weights are a point of the hull
    whatever the stop (callers rely only on that).
    """
    M, N, d = Z.shape
    max_iter = max_iter or WOLFE_ITER * N
    k = d + 1                                            # corral slots
    first = np.argmin(np.einsum("mnd,mnd->mn", Z, Z), axis=1)
    slots = np.full((M, k), -1)
    slots[:, 0] = first
    w = np.zeros((M, k))
    w[:, 0] = 1.0
    settled = np.ones(M, dtype=bool)                     # w is the affine minimum of the corral, all positive
    live = np.ones(M, dtype=bool)
    rhs = np.zeros((k + 1, 1))
    rhs[k] = 1.0
    eye = np.eye(k)
    for _ in range(max_iter):
        a = np.flatnonzero(live)
        if not a.size:
            break
        sa, wa, used = slots[a], w[a], slots[a] >= 0
        Zc = Z[a[:, None], np.where(used, sa, 0)] * used[:, :, None]          # (A, k, d)
        # major step: the point most against x joins, unless x is optimal
        m = np.flatnonzero(settled[a])
        if m.size:
            x = np.einsum("mk,mkd->md", wa[m], Zc[m])
            g = np.einsum("mnd,md->mn", Z[a[m]], x)
            j = np.argmin(g, axis=1)
            member = np.any(sa[m] == j[:, None], axis=1)
            stop = (g[np.arange(m.size), j] >= np.einsum("md,md->m", x, x) - WOLFE_TOL) | member | used[m].all(axis=1)
            live[a[m[stop]]] = False
            grow = m[~stop]
            free = np.argmin(used[grow], axis=1)         # first empty slot
            sa[grow, free] = j[~stop]
            used[grow, free] = True
            Zc[grow, free] = Z[a[grow], j[~stop]]
            slots[a[grow]] = sa[grow]
            settled[a[grow]] = False
            go = ~np.isin(np.arange(a.size), m[stop])
            a, sa, wa, used, Zc = a[go], sa[go], wa[go], used[go], Zc[go]
        if not a.size:
            break
        # the minimum-norm point of the corral's affine hull (empty slots pinned to weight 0)
        ua = used.astype(float)
        K = np.empty((a.size, k + 1, k + 1))
        K[:, :k, :k] = Zc @ np.swapaxes(Zc, 1, 2) + eye * (1.0 - ua)[:, None, :]
        K[:, :k, k] = ua
        K[:, k, :k] = ua
        K[:, k, k] = 0.0
        with np.errstate(all="ignore"):
            try:
                sol = np.linalg.solve(K, np.broadcast_to(rhs, (a.size, k + 1, 1)))[:, :k, 0]
            except np.linalg.LinAlgError:  # one singular system fails the stack: solve one by one
                sol = np.full((a.size, k), np.nan)
                for i in range(a.size):
                    try:
                        sol[i] = np.linalg.solve(K[i], rhs)[:k, 0]
                    except np.linalg.LinAlgError:
                        pass
        bad = ~np.all(np.isfinite(sol), axis=1)
        live[a[bad]] = False
        a, sol, used, wa, sa = a[~bad], sol[~bad], used[~bad], wa[~bad], sa[~bad]
        inside = np.all(~used | (sol > WOLFE_ZERO), axis=1)
        w[a[inside]] = np.where(used[inside], sol[inside], 0.0)
        settled[a[inside]] = True
        # minor step: from w toward the affine minimum, up to the first weight that reaches 0
        out = ~inside
        if out.any():
            b, sb, wb, ub = a[out], sol[out], wa[out], used[out]
            drop = ub & (sb <= WOLFE_ZERO)
            with np.errstate(divide="ignore", invalid="ignore"):
                # a weight already at or below its affine value (both at most WOLFE_ZERO) leaves at once: else
                # its ratio would be inf or NaN, no slot would leave, and the grasp would repeat the same step
                ratio = np.where(drop, np.where(wb > sb, wb / (wb - sb), 0.0), np.inf)
            kk = np.argmin(ratio, axis=1)
            theta = np.clip(ratio[np.arange(b.size), kk], 0.0, 1.0)
            new = wb + theta[:, None] * (sb - wb)
            new[np.arange(b.size), kk] = 0.0
            keep = ub & (new > 0)
            w[b] = np.where(keep, new, 0.0)
            slots[b] = np.where(keep, sa[out], -1)
    lam = np.zeros((M, N))
    used = slots >= 0
    np.add.at(lam, (np.nonzero(used)[0], slots[used]), np.maximum(w[used], 0.0))
    total = lam.sum(axis=1, keepdims=True)
    return np.where(total > 0, lam / np.where(total > 0, total, 1.0), 1.0 / N)


def _candidates(Y: np.ndarray, p: np.ndarray, U: float, slack: float) -> np.ndarray | None:
    """Points of ``Y`` (N, d) that can lie on a facet with offset ``≤ U`` (step 3 of the module docstring).

    ``p`` a point of ``conv(Y)`` with ``|p| > 0``, ``U < 0``; ``slack`` a
    length.  None when ``U ≥ 0`` (no bound).
    """
    L = -float(np.linalg.norm(p))
    if not U < 0 or not L < 0:
        return None
    c = min(U / L, 1.0)
    tan = np.sqrt(max(1.0 - c * c, 0.0)) / c
    w = p / L
    s = Y @ w
    g = L - s
    r = np.sqrt(np.maximum(np.einsum("nd,nd->n", Y, Y) - s * s, 0.0))
    return g <= tan * r + slack


def _supporting(Y: np.ndarray, normals: np.ndarray, offsets: np.ndarray, scale: float) -> np.ndarray:
    """Which planes ``normals @ y = offsets`` have every point of ``Y`` on their inner side (to rounding)."""
    return np.all(normals @ Y.T <= offsets[:, None] + SUPPORT_RTOL * scale, axis=1)


def _min_offset(offsets: np.ndarray, scale: float, tol: Tolerances) -> float | None:
    """The smallest offset, when the offsets within the incidence tolerance of it agree (else None)."""
    k = int(np.argmin(offsets))
    near = offsets <= offsets[k] + tol.incidence * scale
    if np.ptp(offsets[near]) > AGREE_RTOL * scale:
        return None
    return float(offsets[k])


def _hull_planes(Y: np.ndarray):
    """Unit normals, offsets and vertex indices (F, d) of Qhull's facets of the rows of ``Y``; None if Qhull fails."""
    H = try_hull_planes(Y)
    return None if H is None else (H.normals, H.offsets, H.simplices)


def _from_candidates(Y: np.ndarray, p: np.ndarray, support: np.ndarray, U: float | None, scale: float,
                     tol: Tolerances):
    """Steps 2 (without a facet through the support) to 4 of the module docstring for one grasp; NaN if unproven.

    ``Y`` (N, d) in margin coordinates, ``p`` a point of their hull with
    weights on ``support`` (N,), ``U`` a known facet offset or None.
    Returns the margin, the unit normal (margin coordinates) of the facet
    with the smallest offset and the ``(d, d)`` matrix of its points (whose
    conditioning the caller checks), or ``(NaN, None, None)``.
    """
    N, d = Y.shape
    slack = 2.0 * tol.incidence * scale  # room for the backend's merging of near-equal facets
    order = None
    if U is not None:
        chosen = _candidates(Y, p, U + slack, slack)
        if chosen is None:
            return np.nan, None, None
        chosen |= support
    else:
        # the points nearest the plane through p normal to p first (by g / r, see _candidates)
        dist = float(np.linalg.norm(p))
        w = -p / dist
        s = Y @ w
        r = np.sqrt(np.maximum(np.einsum("nd,nd->n", Y, Y) - s * s, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(support, -np.inf, (-dist - s) / r)
        order = np.argsort(ratio, kind="stable")
        chosen = np.zeros(N, dtype=bool)
        chosen[order[: d + 1]] = True
        chosen |= support
    # 4. Qhull on the candidates; without a facet that supports every point yet, on more of them
    for _ in range(MAX_ROUNDS):
        count = int(chosen.sum())
        planes = _hull_planes(Y[chosen]) if count >= d + 1 else None
        allowed = None
        if planes is not None:
            normals, offsets, simplices = planes
            good = _supporting(Y, normals, offsets, scale)
            if good.any():
                bound = float(offsets[good].min())
                allowed = _candidates(Y, p, bound + slack, slack)
        if allowed is None:  # no facet of all the points on the origin's side yet (or a flat start)
            if order is None or count >= N:
                return np.nan, None, None
            chosen[order[: min(count + 2, N)]] = True       # two more points
            continue
        allowed |= support
        if not np.any(allowed & ~chosen):
            # every facet of conv(Y) with offset ≤ bound + slack is a facet of conv(Y[chosen]), and those
            # facets of conv(Y[chosen]) support conv(Y): the smallest offset is the margin
            low = offsets <= bound + slack
            if not np.all(good[low]):
                return np.nan, None, None
            m = _min_offset(offsets[low], scale, tol)
            k = int(np.argmin(offsets))
            if m is None:
                return np.nan, None, None
            return m / scale, normals[k], Y[chosen][simplices[k]]
        chosen = allowed | chosen
        order = None                                         # from now on the bound decides which points
    return np.nan, None, None


def outside_margins(P: np.ndarray, tol: Tolerances = DEFAULT, directions: np.ndarray | None = None,
                    normals: bool = False, spectra: tuple | None = None, candidates: bool = True):
    """The ``hull`` backend's margins of ``P`` (B, N, d), NaN where not proven by the module's method.

    Meant for grasps already known not to be force closure; every grasp the
    method cannot settle (see the module docstring) comes back NaN.  A grasp
    with a number has the margin ``analyze_grasp`` reports, to rounding.
    ``directions`` (B, d), optional: unit directions ``u`` in the original
    coordinates with ``u · w_i`` at most about 0 for every primitive (e.g.
    separating directions); they bound the margin from above, which settles
    the grasps whose origin lies on the hull's boundary to rounding: their
    margin is proven within :data:`ROUNDING_WIDTH` of 0 and reported as 0.
    With ``normals``, returns ``(margins, A)``: ``A`` (B, d) the unit outward
    normal, in the original coordinates, of the facet with the smallest
    offset (a separating direction: ``A[b] · w_i ≤ 0`` for every primitive),
    NaN where not known (margins NaN, or the origin on the boundary).
    ``spectra`` ``(s (B, d), vt (B, d, d))``: the SVD of the column-normalized
    ``P``, when known (see :func:`margin_frames`).  ``candidates=False`` skips
    the per-grasp Qhull runs on candidate sets (:func:`_from_candidates`):
    the grasps the closed-form steps leave come back NaN, for a caller to
    whom one Qhull run on all their points is cheaper (few points).
    """
    B, N, d = P.shape
    out = np.full(B, np.nan)
    A = np.full((B, d), np.nan)
    done_early = (out, A) if normals else out
    if B == 0 or N < d + 1:
        return done_early
    fine = np.all(np.isfinite(P), axis=(1, 2))
    if directions is not None:
        fine &= np.all(np.isfinite(directions), axis=1)
    idx = np.flatnonzero(fine)
    if not idx.size:
        return done_early
    Y, rank, scale, flat, Tinv, T = margin_frames(P[idx], tol, None if spectra is None else
                                                  (spectra[0][idx], spectra[1][idx]))
    keep = (rank == d) & ~flat & (scale > 0) & np.all(np.isfinite(Y), axis=(1, 2))
    idx, Y, scale, Tinv, T = idx[keep], Y[keep], scale[keep], Tinv[keep], T[keep]
    if not idx.size:
        return done_early
    ny = np.full((idx.size, d), np.nan)                      # the smallest facet's normal, margin coordinates
    lam = nearest_points(Y / scale[:, None, None])
    p = np.einsum("bn,bnd->bd", lam, Y)
    dist = np.linalg.norm(p, axis=1)
    support = lam > 0
    lower = -dist / scale                                   # every facet offset is at least -|p|
    done = np.zeros(idx.size, dtype=bool)
    # the origin on the boundary to rounding: -|p| ≤ margin ≤ max(max_i u · y_i, 0) for a unit u (Y coordinates)
    if directions is not None:
        u = directions[idx]
        uy = np.einsum("bde,be->bd", Tinv, u)                # u · w = (T⁻¹ u) · y
        with np.errstate(all="ignore"):
            upper = np.maximum(np.einsum("bnd,bd->bn", P[idx], u).max(axis=1) / np.linalg.norm(uy, axis=1), 0.0)
        hit = (upper / scale - lower <= ROUNDING_WIDTH)
        out[idx[hit]] = 0.0
        done |= hit
    # the support of p is d points and their hyperplane a facet at distance |p|: its offset is the margin
    far = ~done & (dist > MIN_DISTANCE * scale)
    facet = np.flatnonzero(far & (support.sum(axis=1) == d))
    U = np.full(idx.size, np.nan)
    if facet.size:
        order = np.argsort(~support[facet], axis=1, kind="stable")[:, :d]
        YS = np.take_along_axis(Y[facet], order[:, :, None], axis=1)             # (F, d, d)
        YSinv = _inverses(YS)
        n = YSinv.sum(axis=2)                                                     # n · y = 1 through them
        with np.errstate(all="ignore"):
            norm = np.linalg.norm(n, axis=1)
            normal, off = -n / norm[:, None], -1.0 / norm                          # outward: the origin beyond
            gap = off[:, None] - np.einsum("fnd,fd->fn", Y[facet], normal)         # ≥ 0 on the inner side
        sc = scale[facet]
        np.put_along_axis(gap, order, np.inf, axis=1)
        ok = np.isfinite(norm) & np.all(gap >= -SUPPORT_RTOL * sc[:, None], axis=1) & _well_conditioned(YS, YSinv)
        U[facet[ok]] = off[ok]
        # any other point on the plane within the incidence tolerance must be on it to rounding
        ok &= np.all((gap > tol.incidence * sc[:, None]) | (np.abs(gap) <= AGREE_RTOL * sc[:, None]), axis=1)
        ok &= off / sc - lower[facet] <= AGREE_RTOL
        out[idx[facet[ok]]] = off[ok] / sc[ok]
        ny[facet[ok]] = normal[ok]
        done[facet[ok]] = True
    # the hull of d + 1 points near p, a simplex: its facets in closed form, for all the other grasps at once
    rest = np.flatnonzero(far & ~done)
    if rest.size:
        m, bound, nrm = _local_hulls(Y[rest], p[rest], dist[rest], support[rest], scale[rest], tol)
        hit = np.isfinite(m)
        out[idx[rest[hit]]] = m[hit]
        ny[rest[hit]] = nrm[hit]
        done[rest[hit]] = True
        U[rest] = np.fmin(U[rest], bound)
    settled, faces = [], []
    for i in np.flatnonzero(far & ~done) if candidates else ():
        m, nrm, face = _from_candidates(Y[i], p[i], support[i], None if np.isnan(U[i]) else float(U[i]),
                                        float(scale[i]), tol)
        if face is not None:
            out[idx[i]], ny[i] = m, nrm
            settled.append(i)
            faces.append(face)
    if settled:  # the facets found must be computed accurately (one check for all)
        settled = np.array(settled)
        poor = settled[~_well_conditioned(np.stack(faces))]
        out[idx[poor]] = np.nan
        ny[poor] = np.nan
    if not normals:
        return out
    a = np.einsum("bde,be->bd", T, ny)                     # n · y = h  <=>  (T n) · w = h
    A[idx] = a / np.linalg.norm(a, axis=1, keepdims=True)
    return out, A
