"""Closed-form small hulls for :func:`icr_opt.batch_hull.outside_margins`, all grasps at once in numpy.

The hull of the ``d + 1`` simplex points near the nearest point ``p`` and up
to :data:`LOCAL_EXTRA` more points is found by trying every ``d``-subset in
the simplex's barycentric coordinates (:func:`_local_facets`, the subsets of
:func:`_subsets`, their normals by :func:`_null_vectors`); :func:`_settle`
keeps the facets that support every point, and :func:`_local_hulls` grows
the point sets to those the last bound allows, at most :data:`LOCAL_ROUNDS`
times.  Also here: the batched inverses and the conditioning check
(:func:`_inverses`, :func:`_well_conditioned`) both steps use.  See the
module docstring of :mod:`icr_opt.batch_hull` for the whole method.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from .tolerance import (
    AFFINE_RCOND,
    AFFINE_ROUNDING,
    AGREE_RTOL,
    MAX_CONDITION,
    SIGN_RTOL,
    SUPPORT_RTOL,
    Tolerances,
)

__all__ = ["LOCAL_EXTRA", "LOCAL_ROUNDS"]

#: Points beyond the first simplex that the closed-form local hulls take at most (:func:`_local_hulls`; every
#: ``d``-subset is tried: C(d + 1 + LOCAL_EXTRA, d), 330 at d = 7); grasps that need more go to Qhull.
LOCAL_EXTRA = 3

#: Rounds of the closed-form local hulls: each adds the points the last bound allows.
LOCAL_ROUNDS = 3


def _inverses(A: np.ndarray) -> np.ndarray:
    """``np.linalg.inv`` of each square matrix of ``A`` (M, n, n); NaN where singular.

    The exactly singular ones (an exactly zero determinant or pivot, e.g. a
    repeated point: two contacts on one sample) are found first by their
    determinants (the same LU factorization), so that one of them does not
    fail the whole stack; a matrix whose determinant underflows to 0 counts
    as singular too (NaN: the caller then leaves the grasp to the backend).
    """
    if A.shape[0] == 0:
        return np.array(A, dtype=float)
    with np.errstate(all="ignore"):
        det = np.linalg.det(A)
    bad = ~(np.isfinite(det) & (det != 0))
    if bad.any():
        A = np.where(bad[:, None, None], np.eye(A.shape[1]), A)
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:  # a zero pivot the determinant did not show: halves, down to that matrix
        if A.shape[0] == 1:
            return np.full(A.shape, np.nan)
        h = A.shape[0] // 2
        inv = np.concatenate([_inverses(A[:h]), _inverses(A[h:])])
    if bad.any():
        inv[bad] = np.nan
    return inv


def _well_conditioned(A: np.ndarray, inverse: np.ndarray | None = None) -> np.ndarray:
    """Whether ``‖A‖_F ‖A⁻¹‖_F`` (at least the 2-norm condition number) is at most MAX_CONDITION, shape (M,).

    ``A`` (M, n, n); ``inverse`` its inverses when known.
    """
    inv = _inverses(A) if inverse is None else inverse
    with np.errstate(all="ignore"):
        bound = np.linalg.norm(A, axis=(1, 2)) * np.linalg.norm(inv, axis=(1, 2))
    return bound <= MAX_CONDITION


def _null_vectors(R: np.ndarray) -> np.ndarray:
    """A vector orthogonal to the ``m - 1`` rows of each ``R`` (..., m - 1, m): the generalized cross product.

    Component ``i`` is ``(-1)^i det(R without column i)``; its length is the
    ``(m - 1)``-volume of the rows (0 exactly when they are dependent).
    """
    m = R.shape[-1]
    if m == 1:
        return np.ones(R.shape[:-2] + (1,))
    if m == 2:
        return np.stack([R[..., 0, 1], -R[..., 0, 0]], axis=-1)
    if m == 3:
        return np.cross(R[..., 0, :], R[..., 1, :])
    return np.stack([(-1) ** i * np.linalg.det(np.delete(R, i, axis=-1)) for i in range(m)], axis=-1)


_SUBSETS: dict = {}  # (d, k) -> the index arrays of _subsets, built once per shape


def _subsets(d: int, k: int) -> list:
    """The ``d``-subsets of ``d + 1`` simplex vertices and ``k`` more points, by how many vertices they miss.

    Returns, for each ``m`` (1 to ``k + 1``), ``(J (S, m), Qs (S, m - 1), rest (S, d + 1 - m), inQ (S, k))``:
    the missing vertices, the extra points taken, the vertices kept and the extra points taken as a mask.
    """
    key = (d, k)
    if key not in _SUBSETS:
        groups = []
        for m in range(1, min(k, d) + 2):
            pairs = [(J, Qs) for J in combinations(range(d + 1), m) for Qs in combinations(range(k), m - 1)]
            J = np.array([J for J, _ in pairs], dtype=int).reshape(len(pairs), m)
            Qs = np.array([Qs for _, Qs in pairs], dtype=int).reshape(len(pairs), m - 1)
            rest = np.array([[i for i in range(d + 1) if i not in J] for J, _ in pairs], dtype=int).reshape(
                len(pairs), d + 1 - m)
            inQ = np.zeros((len(pairs), k), dtype=bool)
            if m > 1:
                np.put_along_axis(inQ, Qs, True, axis=1)
            groups.append((J, Qs, rest, inQ))
        _SUBSETS[key] = groups
    return _SUBSETS[key]


def _local_facets(Y: np.ndarray, Minv: np.ndarray, V: np.ndarray, Q: np.ndarray):
    """Every facet of ``conv(Y[b, V[b] ∪ Q[b]])`` for each grasp ``b``, in closed form (step 4's small hulls).

    ``Y`` (G, N, d); ``V`` (G, d + 1) the vertices of a simplex with
    ``Minv`` (G, d + 1, d + 1) the inverse of ``[Y_V, 1]`` (barycentric
    coordinates ``β(y) = [y, 1] Minv``); ``Q`` (G, k) ``k`` more points.  A
    hyperplane is a linear function ``ℓ(y) = a · β(y)``; the one through a
    ``d``-subset that misses the vertices ``J`` and takes the extra points
    ``Qs`` has ``a`` zero off ``J`` and orthogonal there to ``β_J(q)`` for
    ``q`` in ``Qs`` (:func:`_null_vectors`).  The subset spans a facet of the
    hull of the ``d + 1 + k`` points exactly when ``ℓ`` has one strict sign on
    all the points off it: ``a_j`` on the vertex ``j`` of ``J``, ``a · β_J(q)``
    on the extra points outside ``Qs``.  Every ``d``-subset is tried, so no
    facet is missed, except where signs are too close to 0 to tell
    (relative size :data:`SIGN_RTOL`): a point on a subset's hyperplane
    (``unsure``: perhaps a facet, oriented by the clear signs), or an
    affinely dependent subset, whose hyperplane is not determined; any
    hyperplane through it contains its affine hull, so its distance from the
    origin is at most ``|y|`` for a point ``y`` of that hull (``reach``:
    ``|y|`` and its rounding, ``y`` by least squares), and its offset at
    least ``-reach``.

    Returns ``(normal (G, F, d), h (G, F), facet (G, F), unsure (G, F), face
    (G, F, d), reach (G, F))``: for every subset its hyperplane ``normal · y
    = h`` (unit outward normal, the points on the side ``≤ h`` when it is a
    facet), whether it is a facet or unsure, its ``d`` point indices, and
    ``reach`` where it is affinely dependent (NaN elsewhere).
    """
    G, N, d = Y.shape
    k = Q.shape[1]
    yq = np.take_along_axis(Y, Q[:, :, None], axis=1)                            # (G, k, d)
    bq = yq @ Minv[:, :d, :] + Minv[:, d, None, :]                                # (G, k, d + 1)
    normals, offsets, facets, faces, unsure, reach = [], [], [], [], [], []
    bnorm = np.linalg.norm(bq, axis=2)                                           # (G, k), each ≥ 1/√(d + 1)
    tq = SIGN_RTOL * np.maximum(1.0, bnorm)[:, None, :]                           # (G, 1, k)
    for J, Qs, rest, inQ in _subsets(d, k):
        S, m = J.shape
        # R: β_J of the subset's extra points (G, S, m - 1, m)
        R = bq[:, Qs[:, :, None], J[:, None, :]] if m > 1 else np.zeros((G, S, 0, 1))
        a = _null_vectors(R)                                                    # (G, S, m)
        with np.errstate(all="ignore"):
            na = np.sqrt(np.einsum("gsm,gsm->gs", a, a))
            # ≥ na (Hadamard; β(q) whole, so that a point q near the affine hull of the kept vertices, β_J(q)
            # ≈ 0, counts as dependent however small β_J(q) is); 1 for m = 1
            volume = np.prod(bnorm[:, Qs], axis=2)
            dependent = ~(na > SIGN_RTOL * volume)
            full = np.zeros((G, S, d + 1))                                      # a on J, 0 elsewhere
            full[:, np.arange(S)[:, None], J] = a / na[:, :, None]
            lq = full @ np.swapaxes(bq, 1, 2)                                   # ℓ at the extra points (G, S, k)
        ah = np.take_along_axis(full, np.broadcast_to(J, (G, S, m)), axis=2)   # ℓ at the vertices of J
        off = ~inQ[None, :, :]
        hi, lo = ah > SIGN_RTOL, ah < -SIGN_RTOL
        qhi, qlo = (lq > tq) & off, (lq < -tq) & off
        pos = hi.all(axis=2) & (qhi | ~off).all(axis=2)
        neg = lo.all(axis=2) & (qlo | ~off).all(axis=2)
        some_pos = hi.any(axis=2) | qhi.any(axis=2)
        some_neg = lo.any(axis=2) | qlo.any(axis=2)
        # a subset with a point too close to its hyperplane may or may not span a facet, oriented by its clear
        # signs; an affinely dependent subset has no reliable hyperplane, but every hyperplane through it
        # contains its affine hull: a point y of that hull bounds its offset, h ≥ -|y|
        unsure.append(~dependent & ~(pos | neg | (some_pos & some_neg)))
        face = np.concatenate([V[:, rest], Q[:, Qs]], axis=2)
        far = np.full((G, S), np.nan)
        gi, si = np.nonzero(dependent)
        if gi.size:
            Ys = Y[gi[:, None], face[gi, si]]                                   # (n, d, d)
            D = Ys[:, 1:] - Ys[:, :1]
            t = -np.einsum("nd,nde->ne", Ys[:, 0], np.linalg.pinv(D, rcond=AFFINE_RCOND))
            y = Ys[:, 0] + np.einsum("ne,ned->nd", t, D)                      # an affine combination of them
            size = np.abs(Ys).max(axis=(1, 2)) * (1.0 + np.abs(t).sum(axis=1))
            far[gi, si] = np.linalg.norm(y, axis=1) + AFFINE_ROUNDING * size           # |y| and its rounding
        reach.append(far)
        full *= np.where(neg | (some_neg & ~some_pos), -1.0, 1.0)[:, :, None]
        A = full @ np.swapaxes(Minv[:, :d, :], 1, 2)                            # ℓ(y) = A · y + c ≥ 0 inside
        c = np.einsum("gsj,gj->gs", full, Minv[:, d, :])
        with np.errstate(all="ignore"):
            nA = np.sqrt(np.einsum("gsd,gsd->gs", A, A))
            normals.append(-A / nA[:, :, None])
            offsets.append(c / nA)
        facets.append((pos | neg) & ~dependent)
        faces.append(face)
    return (np.concatenate(normals, axis=1), np.concatenate(offsets, axis=1), np.concatenate(facets, axis=1),
            np.concatenate(unsure, axis=1), np.concatenate(faces, axis=1), np.concatenate(reach, axis=1))


def _settle(Y, dist, support, scale, g, r, inC, normal, h, facet, unsure, face, reach, tol: Tolerances):
    """Steps 3 and 4 for the hulls of candidate sets ``inC`` (G, N) with the planes of :func:`_local_facets`.

    ``g``, ``r`` (G, N) as in :func:`_candidates` (``-p / |p|`` the axis).
    Returns ``(ok, margin, normal, bound, allowed)``, each per grasp: whether
    the smallest facet offset of the candidates' hull is proven the margin,
    that margin and its facet's unit normal, the smallest offset of a facet
    that supports every point (NaN when none), and the points that bound
    allows (:func:`_candidates`; the candidates must include them all).
    """
    G, N, d = Y.shape
    sc = scale[:, None]
    with np.errstate(all="ignore"):
        over = normal @ np.swapaxes(Y, 1, 2) - h[:, :, None]                    # (G, F, N), ≤ 0 inside
        good = facet & np.isfinite(h) & np.all(over <= SUPPORT_RTOL * sc[:, :, None], axis=2)
    hg = np.where(good, h, np.inf)
    best = hg.min(axis=1)
    slack = 2.0 * tol.incidence * scale
    U = best + slack
    known = np.isfinite(best) & (U < 0)
    bound = np.where(known, best, np.nan)
    with np.errstate(all="ignore"):
        cos = np.minimum(U / -dist, 1.0)
        tan = np.sqrt(np.maximum(1.0 - cos * cos, 0.0)) / cos
        allowed = (g <= tan[:, None] * r + slack[:, None]) | support
    ok = known & ~np.any(allowed & ~inC, axis=1)
    # facets of the candidates' hull with offsets up to the bound must support every point; near-minimal ones agree
    with np.errstate(invalid="ignore"):
        low = facet & (h <= (best + slack)[:, None])
        ok &= np.all(good | ~low, axis=1)
        # a hyperplane that may or may not be a facet must lie clearly above the bound, and so must every
        # hyperplane through an affinely dependent subset (offsets at least -reach)
        ok &= ~np.any(unsure & ~(h > (best + slack)[:, None]), axis=1)
        ok &= ~np.any(~np.isnan(reach) & ~(-reach > (best + slack)[:, None]), axis=1)
        near = hg <= (best + tol.incidence * scale)[:, None]
        spread = np.where(near, hg, -np.inf).max(axis=1) - best
        ok &= spread <= AGREE_RTOL * scale
    j = np.argmin(hg, axis=1)
    rows = np.arange(G)
    fj = face[rows, j]                                                          # (G, d) the smallest facet's points
    ok &= _well_conditioned(np.take_along_axis(Y, fj[:, :, None], axis=1))
    return ok, best / scale, normal[rows, j], bound, allowed


def _local_hulls(Y: np.ndarray, p: np.ndarray, dist: np.ndarray, support: np.ndarray, scale: np.ndarray,
                 tol: Tolerances):
    """Step 4 on small candidate sets, in closed form for many grasps at once: ``(margin, bound, normal)``.

    The first candidates are the support of ``p`` and the points nearest the
    plane through ``p`` normal to ``p`` (by ``g / r``, see :func:`_candidates`),
    ``d + 1`` in all: a simplex, whose inverse ``[Y_V, 1]⁻¹`` gives barycentric
    coordinates.  The facets of the candidates' hull come from
    :func:`_local_facets`; when the candidates a supporting facet's offset
    allows (:func:`_candidates`) are all among them, the smallest offset is the
    margin (``normal`` (B, d) its facet's unit normal, margin coordinates).
    Else the candidates grow, at most :data:`LOCAL_ROUNDS` times and to
    :data:`LOCAL_EXTRA` points beyond the simplex: by the points the bound
    allows, or without a bound yet by the next two in that order.  Where
    this proves nothing (NaN), ``bound`` (a facet offset of all the points,
    NaN when none was found) helps the per-grasp step.
    """
    B, N, d = Y.shape
    margin = np.full(B, np.nan)
    bound = np.full(B, np.nan)
    unit = np.full((B, d), np.nan)
    w = -p / dist[:, None]
    s = np.einsum("bnd,bd->bn", Y, w)
    g = -dist[:, None] - s                                          # depth below the plane through p
    r = np.sqrt(np.maximum(np.einsum("bnd,bnd->bn", Y, Y) - s * s, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(support, -np.inf, g / r)
    order = np.argsort(ratio, axis=1, kind="stable")
    V = np.sort(order[:, : d + 1], axis=1)                           # (B, d + 1)
    M = np.ones((B, d + 1, d + 1))
    M[:, :, :d] = np.take_along_axis(Y, V[:, :, None], axis=1)
    Minv = _inverses(M)
    fine = _well_conditioned(M, Minv) & (support.sum(axis=1) <= d + 1)
    Q = np.zeros((B, LOCAL_EXTRA), dtype=int)
    k = np.zeros(B, dtype=int)
    todo = np.flatnonzero(fine)
    for _ in range(LOCAL_ROUNDS):
        grown = []
        for kk in np.unique(k[todo]):
            grp = todo[k[todo] == kk]
            Qg = Q[grp, :kk]
            normal, h, facet, unsure, face, reach = _local_facets(Y[grp], Minv[grp], V[grp], Qg)
            inC = np.zeros((grp.size, N), dtype=bool)
            np.put_along_axis(inC, V[grp], True, axis=1)
            np.put_along_axis(inC, Qg, True, axis=1)
            ok, m, nrm, bnd, allowed = _settle(Y[grp], dist[grp], support[grp], scale[grp], g[grp], r[grp], inC,
                                               normal, h, facet, unsure, face, reach, tol)
            margin[grp[ok]] = m[ok]
            unit[grp[ok]] = nrm[ok]
            bound[grp] = np.fmin(bound[grp], bnd)
            # the rest grow: by the points the bound allows, or (no bound yet) by the next two in the order
            add = allowed & ~inC
            count = add.sum(axis=1)
            first = np.argsort(~add, axis=1, kind="stable")
            unseen = np.take_along_axis(~inC, order[grp], axis=1)
            nxt = np.take_along_axis(order[grp], np.argsort(~unseen, axis=1, kind="stable")[:, :2], axis=1)
            for i in np.flatnonzero(~ok):
                b = grp[i]
                if np.isfinite(bnd[i]):
                    new = first[i, : count[i]] if 0 < count[i] <= LOCAL_EXTRA - kk else None
                else:
                    new = nxt[i] if kk + 2 <= LOCAL_EXTRA and N - d - 1 - kk >= 2 else None
                if new is not None:
                    Q[b, kk: kk + new.size] = new
                    k[b] = kk + new.size
                    grown.append(b)
        todo = np.array(sorted(grown), dtype=int)
        if not todo.size:
            break
    return margin, bound, unit
