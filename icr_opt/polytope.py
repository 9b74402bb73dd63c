"""Convex polytopes in numpy: facet hyperplanes by brute force, affine rank.

Solver-free (numpy only, no Qhull): the ``conic`` backend lists facets with
these helpers, and they serve as an independent reference for Qhull in the
tests.  Sign convention (as :mod:`icr_opt.backends.base`): a facet is the
hyperplane ``{w : a · w = h}`` with unit outward normal ``a``; the polytope
lies in ``a · w ≤ h``.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from .backends.base import Facets
from .errors import HullError, InputError
from .tolerance import (
    DEFAULT,
    NEW_FACET_RTOL,
    PLANE_RTOL,
    START_SIMPLEX_RTOL,
    TINY,
    VERTEX_RANK_RTOL,
    Tolerances,
    affine_rank,
    rank_from_singular_values,
    wrench_scale,
)

__all__ = ["MAX_SUBSETS", "HullError", "IncrementalHull", "affine_rank", "dedupe_planes", "enumerate_facets",
           "facet_planes", "grow_hull", "initial_simplex", "merge_coplanar", "other_planes", "subset_chunks", "supporting_planes"]

#: Largest number of ``d``-subsets :func:`enumerate_facets` will examine.
MAX_SUBSETS = 5_000_000


def subset_chunks(pool: np.ndarray, r: int, fixed: np.ndarray | None, chunk: int):
    """Yield arrays (M, r [+ len(fixed)]) of index subsets: r-combinations of ``pool`` (+ ``fixed``)."""
    extra = 0 if fixed is None else fixed.shape[0]
    if r == 0:
        if extra:
            yield np.asarray(fixed, dtype=np.int64)[None, :]
        return
    it = itertools.combinations(range(pool.shape[0]), r)
    while True:
        flat = np.fromiter(itertools.chain.from_iterable(itertools.islice(it, chunk)), dtype=np.int64)
        if flat.size == 0:
            return
        sub = pool[flat.reshape(-1, r)]
        if extra:
            sub = np.concatenate([np.broadcast_to(fixed, (sub.shape[0], extra)), sub], axis=1)
        yield sub


def supporting_planes(X: np.ndarray, subsets: np.ndarray, eps: float):
    """Supporting hyperplanes of the points ``X`` (N, d) through each d-subset.

    Returns outward unit normals (M', d) and offsets (M',) for the subsets that
    are affinely independent and leave every point on one side (within ``eps``).
    """
    d = X.shape[1]
    Y = X[subsets]                            # (M, d, d)
    if d == 1:
        a = np.ones((Y.shape[0], 1))
        ok = np.ones(Y.shape[0], dtype=bool)
    else:
        D = Y[:, 1:, :] - Y[:, :1, :]         # (M, d-1, d): spans the plane's directions
        # Complete QR of Dᵀ: the last column of Q is orthogonal to every difference.
        Qm, Rm = np.linalg.qr(np.swapaxes(D, 1, 2), mode="complete")
        diag = np.abs(np.diagonal(Rm, axis1=1, axis2=2))
        ok = diag.min(axis=1) > PLANE_RTOL * np.maximum(diag.max(axis=1), TINY)
        a = Qm[:, :, -1]
    h = np.einsum("md,md->m", a, Y[:, 0, :])
    S = X @ a.T - h                           # (N, M) signed distances
    above = np.any(S > eps, axis=0)
    below = np.any(S < -eps, axis=0)
    keep = ok & ~(above & below)
    a, h, above = a[keep], h[keep], above[keep]
    sign = np.where(above, -1.0, 1.0)
    return a * sign[:, None], h * sign


def dedupe_planes(X: np.ndarray, a: np.ndarray, h: np.ndarray, eps: float, maximal: bool = True):
    """Keep one plane per facet: merge planes with the same incident point set.

    With ``maximal``, also drop planes whose incident set is strictly contained
    in another's: two facets of a polytope never have nested vertex sets, so
    such a plane is the same facet seen through a subset whose incidence test
    missed a point lying within ``eps`` of the tolerance (or a supporting plane
    through a lower-dimensional face plus nearly coplanar points).
    """
    if a.shape[0] == 0:
        return a, h
    inc = np.abs(X @ a.T - h) <= eps          # (N, M)
    keys = np.packbits(inc, axis=0).T         # (M, ceil(N/8))
    _, first = np.unique(keys, axis=0, return_index=True)
    first = np.sort(first)
    a, h = a[first], h[first]
    if maximal and first.shape[0] > 1:
        inc_f = inc[:, first].T.astype(np.float32)   # (F, N)
        size = inc_f.sum(axis=1)
        drop = np.zeros(first.shape[0], dtype=bool)
        for start in range(0, inc_f.shape[0], 1024):
            overlap = inc_f[start:start + 1024] @ inc_f.T  # (b, F): |S_i ∩ S_j|
            sub = (overlap == size[start:start + 1024, None]) & (size[None, :] > size[start:start + 1024, None])
            drop[start:start + 1024] = sub.any(axis=1)
        a, h = a[~drop], h[~drop]
    return a, h


def facet_planes(X: np.ndarray, eps: float, pool: np.ndarray | None = None):
    """Every facet hyperplane of conv(X) by brute force over d-subsets of ``pool`` indices."""
    N, d = X.shape
    pool = np.arange(N) if pool is None else pool
    n_sub = math.comb(int(pool.shape[0]), d)
    if n_sub > MAX_SUBSETS:
        raise InputError(
            f"brute-force facet enumeration would examine C({pool.shape[0]}, {d}) = {n_sub} subsets "
            f"(limit {MAX_SUBSETS}); use the hull backend for point sets this large")
    chunk = max(256, min(50_000, int(2_000_000 // max(N, 1))))
    parts_a, parts_h = [], []
    for sub in subset_chunks(pool, d, None, chunk):
        a, h = supporting_planes(X, sub, eps)
        if a.shape[0]:
            a, h = dedupe_planes(X, a, h, eps, maximal=False)
            parts_a.append(a)
            parts_h.append(h)
    if not parts_a:
        return np.zeros((0, d)), np.zeros(0)
    return dedupe_planes(X, np.concatenate(parts_a), np.concatenate(parts_h), eps)


def enumerate_facets(points: np.ndarray, tol: Tolerances = DEFAULT) -> Facets:
    """Facets of ``conv(points)`` by brute force over d-subsets (no Qhull).

    Each affinely independent d-subset defines a hyperplane (null space of the
    differences, via SVD); it is a facet plane when every point lies on one
    side within ``tol.incidence · scale``.  Planes with the same incident point
    set are merged.

    Parameters
    ----------
    points : ndarray, shape (N, d)
    tol : Tolerances

    Returns
    -------
    Facets
        ``normals`` (F, d) unit outward, ``offsets`` (F,) with the hull
        ``{w : normals @ w ≤ offsets}``, ``incidence`` (F, N) ``|a·w − h| ≤
        tol.incidence · scale``, ``vertices`` sorted indices of the points whose
        incident facet normals span ``R^d`` (of exact duplicates only the first).
        Degenerate input (N < d + 1 or affine rank < d) gives 0 facets and no
        vertices.

    Raises
    ------
    InputError
        ``C(N_distinct, d) > MAX_SUBSETS`` (the enumeration would be too slow),
        or ``points`` is not a finite 2-D array.
    """
    X0 = np.asarray(points, dtype=float)
    if X0.ndim != 2:
        raise InputError(f"points must have shape (N, d), got {X0.shape}")
    if not np.all(np.isfinite(X0)):
        raise InputError("points contain non-finite values")
    N, d = X0.shape
    if d == 0 or N < d + 1:
        return Facets.empty(N, d)
    scale = wrench_scale(X0)
    X = X0 / scale
    if affine_rank(X, tol.rank_rtol) < d:
        return Facets.empty(N, d)
    eps = tol.incidence
    _, first = np.unique(X0, axis=0, return_index=True)
    first = np.sort(first)
    if d == 1:
        x = X[:, 0]
        a = np.array([[1.0], [-1.0]])
        h = np.array([x.max(), -x.min()])
    else:
        a, h = facet_planes(X, eps, pool=first)
    inc = np.abs(a @ X.T - h[:, None]) <= eps          # (F, N)
    gram = np.einsum("kj,ka,kb->jab", inc.astype(float), a, a)
    ev = np.linalg.eigvalsh(gram)                       # (N, d) ascending
    sv = np.sqrt(np.maximum(ev[:, ::-1], 0.0))          # singular values of each point's incident normals
    is_vertex = rank_from_singular_values(sv, VERTEX_RANK_RTOL) == d
    is_first = np.zeros(N, dtype=bool)
    is_first[first] = True
    vertices = np.flatnonzero(is_vertex & is_first).astype(np.int64)
    return Facets(a, h * scale, inc, vertices)


# --------------------------------------------------------------------------
# incremental convex hull (beneath-beyond)
# --------------------------------------------------------------------------

def initial_simplex(X: np.ndarray, rtol: float) -> np.ndarray | None:
    """Indices of ``d + 1`` affinely independent rows of ``X`` (N, d), or None when ``X`` is flat.

    Greedy pivoting, ``d`` steps: start with the point farthest from the
    centroid, then repeatedly take the point farthest from the affine hull of
    those chosen.  None when that distance is ``≤ rtol`` times the points'
    spread at some step (affine rank below ``d`` at that tolerance).  The
    greedy steps are those of a QR factorization with column pivoting of the
    differences to the first point (LAPACK's ``dgeqp3``: each pivot is the
    column of largest residual norm, which is ``|R_kk|``).
    """
    N, d = X.shape
    if N < d + 1:
        return None
    C = X - X.mean(axis=0)
    dist = np.sqrt(np.add.reduce(C * C, axis=1))       # = np.linalg.norm(C, axis=1)
    first = int(np.argmax(dist))
    spread = float(dist[first])
    if spread == 0.0:
        return None
    from scipy.linalg import lapack  # on first use: importing this module loads no scipy

    R, pivots, _, _, info = lapack.dgeqp3((X - X[first]).T)
    if info != 0:  # pragma: no cover - only for invalid arguments
        raise HullError(f"LAPACK dgeqp3 failed (info = {info})")
    if not np.all(np.abs(R.diagonal()[:d]) > rtol * spread):
        return None
    chosen = np.concatenate([[first], pivots[:d] - 1])   # dgeqp3's pivots count from 1
    # of exact duplicates take the first, as a greedy argmax does (dgeqp3 breaks ties by its swapped order)
    return np.argmax(np.all(X[chosen][:, None, :] == X[None, :, :], axis=2), axis=1).astype(np.int64)


@functools.lru_cache(maxsize=None)
def _powers(base: int, n: int) -> np.ndarray:
    """``base ** arange(n)`` as int64 (read-only): the digits of a key code."""
    p = base ** np.arange(n, dtype=np.int64)
    p.setflags(write=False)
    return p


@functools.lru_cache(maxsize=None)
def _tables(d: int) -> tuple[np.ndarray, np.ndarray]:
    """Index tables of simplicial facets in ``R^d`` (read-only), computed once per ``d``.

    ``omit`` (d + 1, d): the facets of a ``d``-simplex, facet ``j`` omitting
    vertex ``j``; ``others`` (d, d − 1): the positions other than ``k`` in a
    facet (the ridge opposite position ``k``).
    """
    omit = np.array([[i for i in range(d + 1) if i != j] for j in range(d + 1)], dtype=np.int64)
    others = np.array([[m for m in range(d) if m != k] for k in range(d)], dtype=np.int64)
    for a in (omit, others):
        a.setflags(write=False)
    return omit, others


def _simplex_planes(Y: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Planes through the ``d`` points of each row of ``Y`` (M, d, d), oriented away from ``inside`` (d,).

    Returns unit normals (M, d), offsets (M,) and the smallest relative
    diagonal of the QR factor (M,) (≈ 0 for an affinely dependent row).
    """
    D = Y[:, 1:, :] - Y[:, :1, :]
    Qm, Rm = np.linalg.qr(D.transpose(0, 2, 1), mode="complete")
    diag = np.abs(Rm.diagonal(axis1=1, axis2=2))
    quality = diag.min(axis=1) / np.maximum(diag.max(axis=1), TINY)
    a = Qm[:, :, -1]
    h = np.einsum("md,md->m", a, Y[:, 0, :])
    sign = np.where(a @ inside > h, -1.0, 1.0)     # orient away from ``inside``
    return a * sign[:, None], h * sign, quality


def _ridge_codes(S: np.ndarray, n_pts: int) -> np.ndarray:
    """One int64 per ridge of each simplex of ``S`` (F, d): ``[f, k]`` codes its vertices but position ``k``.

    Equal codes, equal vertex sets (the sorted vertices as digits in base ``n_pts``; when ``n_pts^(d − 1)``
    does not fit, the ids of the distinct sorted rows).
    """
    F, d = S.shape
    _, others = _tables(d)
    ridges = np.sort(S[:, others], axis=2)              # (F, d, d − 1)
    if (d - 1) * math.log2(max(n_pts, 2)) < 62:
        return ridges @ _powers(n_pts, d - 1)
    _, ids = np.unique(ridges.reshape(-1, d - 1), axis=0, return_inverse=True)
    return ids.reshape(F, d)


class IncrementalHull:
    """Convex hull of rows of ``X`` (N, d), ``d ≥ 2``, grown one point at a time (beneath-beyond).

    The boundary is kept as simplicial facets: ``simplices`` (F, d) vertex
    indices into ``X``, unit outward ``normals`` (F, d) and ``offsets`` (F,)
    (the hull is ``normals @ w ≤ offsets``).  Adding a point removes the
    facets it sees (``a · p > h + eps``) and cones the horizon ridges (the
    ridges of exactly one visible facet, found by sorting the visible facets'
    ridges) to it; every other facet is untouched.  Points within ``eps`` of a
    facet plane count as beneath it, so coplanar points are not vertices and
    the facets of one face stay separate simplices (see :meth:`distinct`).

    Parameters
    ----------
    X : ndarray, shape (N, d)
    start : ndarray of int, shape (d + 1,)
        Affinely independent rows (:func:`initial_simplex`).
    eps : float
        Absolute visibility tolerance, in the units of ``X``.
    """

    def __init__(self, X: np.ndarray, start: np.ndarray, eps: float):
        self.X = X
        self.eps = float(eps)
        N, d = X.shape
        if d < 2:
            raise InputError(f"IncrementalHull needs d ≥ 2, got d = {d}")
        start = np.asarray(start, dtype=np.int64)
        self.inside = np.add.reduce(X[start], axis=0) / (d + 1)   # = X[start].mean(axis=0)
        S = start[_tables(d)[0]]                                 # facet j omits start[j]
        a, h, qual = _simplex_planes(X[S], self.inside)
        if not np.all(qual > START_SIMPLEX_RTOL):
            raise HullError("the starting simplex is degenerate")
        self.start = start
        self.simplices, self.normals, self.offsets = S, a, h
        self.in_hull = np.zeros(N, dtype=bool)
        self.in_hull[start] = True

    @property
    def n_facets(self) -> int:
        return int(self.offsets.shape[0])

    def heights(self, idx: np.ndarray | None = None) -> np.ndarray:
        """``max_f (a_f · x − h_f)`` for the rows ``idx`` of ``X`` (all rows by default): > eps means outside."""
        Y = self.X if idx is None else self.X[idx]
        return (Y @ self.normals.T - self.offsets).max(axis=1)

    def add(self, i: int) -> bool:
        """Add row ``i`` of ``X``; False (nothing changes) when it is not beyond any facet."""
        p = self.X[i]
        vis = self.normals @ p - self.offsets > self.eps
        self.in_hull[i] = True
        fv = np.flatnonzero(vis)
        if not fv.size:
            return False
        S = self.simplices
        d = S.shape[1]
        # horizon ridges: the ridges of the visible facets that only one visible facet has
        codes = _ridge_codes(S[fv], self.X.shape[0]).ravel()     # (v·d,): ridge opposite position k of facet fv[r]
        order = codes.argsort(kind="stable")
        c = codes[order]
        same = c[1:] == c[:-1]
        if (same[1:] & same[:-1]).any():
            raise HullError("a ridge of three visible facets (numerically inconsistent visibility)")
        single = np.ones(c.shape[0], dtype=bool)
        single[1:] &= ~same
        single[:-1] &= ~same
        horizon = order[single]
        horizon.sort()
        hf, hk = np.divmod(horizon, d)                             # row-major: (visible facet, position)
        if not hf.size:
            raise HullError("the visible facets have no horizon (numerically inconsistent visibility)")
        new_S = S[fv[hf]]
        new_S[np.arange(hf.shape[0]), hk] = i
        if d == 2 and new_S.shape[0] != 2:
            raise HullError("the horizon of a polygon must have two vertices")
        a, h = self._new_planes(new_S, i, fv[hf], hk, vis)
        keep = ~vis
        self.simplices = np.concatenate([S[keep], new_S])
        self.normals = np.concatenate([self.normals[keep], a])
        self.offsets = np.concatenate([self.offsets[keep], h])
        return True

    def _new_planes(self, new_S: np.ndarray, i: int, parents: np.ndarray, positions: np.ndarray,
                    vis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit outward normals (M, d) and offsets (M,) of the new simplices ``new_S`` (M, d) of :meth:`add`.

        ``new_S[r]`` cones the ridge of facet ``parents[r]`` opposite position
        ``positions[r]`` to the new point, row ``i`` of ``X``; ``vis`` (F,): the facets it sees.
        Here: each plane afresh from its vertices (QR); HullError when one is
        degenerate.  (A subclass may take them from the neighbouring planes.)
        """
        a, h, qual = _simplex_planes(self.X[new_S], self.inside)
        if not (qual > NEW_FACET_RTOL).all():
            raise HullError("a new facet is degenerate")
        return a, h

    def vertices(self) -> np.ndarray:
        """Sorted indices of the rows of ``X`` that are vertices of some facet."""
        return np.unique(self.simplices)

    def planes_in(self, Y: np.ndarray, idx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The facets' planes in other coordinates: unit outward normals (F', d) and offsets (F',).

        ``Y`` (N, d) holds the rows of ``X`` under an invertible linear map
        (``Y = X @ M``); ``idx``: the facets wanted (all by default).  Each
        simplex's plane is computed afresh from its vertices' rows of ``Y``
        (not mapped from ``normals``, which would carry their rounding over
        the map's conditioning) and oriented away from the centroid of the
        starting simplex there.
        """
        Y = np.asarray(Y, dtype=float)
        S = self.simplices if idx is None else self.simplices[idx]
        a, h, _ = _simplex_planes(Y[S], np.add.reduce(Y[self.start], axis=0) / (Y.shape[1] + 1))
        return a, h

    def check(self, slack: float) -> None:
        """Raise :class:`HullError` unless the facets bound every added point (within ``slack``) and close up.

        Checks that every point added so far lies beneath every facet plane and
        that each ridge is shared by exactly two facets (a closed boundary):
        together, the facets are the boundary of the convex hull of the added
        points.
        """
        idx = np.flatnonzero(self.in_hull)
        if (self.heights(idx) > slack).any():
            raise HullError("a point lies beyond a facet")
        c = np.sort(_ridge_codes(self.simplices, self.X.shape[0]).ravel())
        if c.shape[0] % 2 or (c[0::2] != c[1::2]).any() or (c[2::2] == c[1:-1:2]).any():
            raise HullError("a ridge is not shared by exactly two facets")


def grow_hull(X: np.ndarray, eps: float, rtol: float, start: np.ndarray | None = None,
              order: np.ndarray | None = None) -> IncrementalHull | None:
    """The :class:`IncrementalHull` of every row of ``X``, farthest point first; None when ``X`` is flat.

    ``order``: add the rows in this order instead (each when beyond some facet), then the farthest ones.
    """
    start = initial_simplex(X, rtol) if start is None else start
    if start is None:
        return None
    H = IncrementalHull(X, start, eps)
    for i in (() if order is None else order):
        if not H.in_hull[i]:
            H.add(int(i))
    for _ in range(X.shape[0]):                       # at most one addition per point
        out = np.flatnonzero(~H.in_hull)
        if out.size == 0:
            break
        ht = H.heights(out)
        j = int(np.argmax(ht))
        if ht[j] <= eps:
            break
        H.add(int(out[j]))
    return H


def other_planes(rep: np.ndarray, normals: np.ndarray, offsets: np.ndarray, slack: float,
                 scale: float) -> np.ndarray:
    """Planes that share their incidence row with ``rep`` (the row's first plane) but are not its plane.

    Two planes with unit normals ``n, n'`` and offsets ``h, h'`` are one
    plane when ``|n − n'| · scale + |h − h'| ≤ slack`` (then they differ by at
    most ``slack`` over the ball of radius ``scale`` that holds the points).
    A hull thinner than the incidence tolerance has one incidence row for
    planes on both sides of it; each distinct one must stay a facet.  Returns
    the indices (sorted) of the planes to keep beside the rows' first ones,
    one per distinct plane.
    """
    def gap(f, g) -> np.ndarray:
        diff = normals[g] - normals[f]  # its norm below as np.linalg.norm(diff, axis=-1) takes it
        return np.sqrt(np.add.reduce(diff * diff, axis=-1)) * scale + np.abs(offsets[g] - offsets[f])

    merged = np.flatnonzero(rep != np.arange(rep.size))  # a row's first plane is its own plane (gap 0)
    others = merged[gap(rep[merged], merged) > slack]
    added: list[int] = []
    for f in others.tolist():  # rare (thin hulls): compare with the planes already added for the same row
        same_row = [g for g in added if rep[g] == rep[f]]
        if not same_row or (gap(f, np.asarray(same_row)) > slack).all():
            added.append(f)
    return np.asarray(added, dtype=np.intp)


def merge_coplanar(X: np.ndarray, normals: np.ndarray, offsets: np.ndarray, eps: float):
    """One plane per facet: ``(keep indices, incidence (F', N))``.

    ``incidence[k, j]``: ``|a_k · x_j − h_k| ≤ eps``.  Planes with the same
    incident set and the same plane (:func:`other_planes`, slack ``eps``) are
    simplices of one face; the first is kept.
    """
    inc = np.abs(normals @ X.T - offsets[:, None]) <= eps
    keys = np.packbits(inc, axis=1)
    _, keep, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    extra = other_planes(keep[inverse.ravel()], normals, offsets, eps,
                         float(np.linalg.norm(X, axis=1).max()) if X.size else 0.0)
    keep = np.sort(np.concatenate([keep, extra])) if extra.size else np.sort(keep)
    return keep, inc[keep]
