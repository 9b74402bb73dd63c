"""Convex polytopes in numpy: facet hyperplanes by brute force, affine rank.

Solver-free (numpy only, no Qhull): the ``conic`` backend lists facets with
these helpers, and they serve as an independent reference for Qhull in the
tests.  Sign convention (as :mod:`icr_opt.backends.base`): a facet is the
hyperplane ``{w : a · w = h}`` with unit outward normal ``a``; the polytope
lies in ``a · w ≤ h``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .backends.base import Facets
from .errors import InputError
from .tolerance import DEFAULT, Tolerances, wrench_scale

__all__ = ["MAX_SUBSETS", "affine_rank", "dedupe_planes", "enumerate_facets", "facet_planes", "subset_chunks",
           "supporting_planes"]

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
    N, d = X.shape
    Y = X[subsets]                            # (M, d, d)
    if d == 1:
        a = np.ones((Y.shape[0], 1))
        ok = np.ones(Y.shape[0], dtype=bool)
    else:
        D = Y[:, 1:, :] - Y[:, :1, :]         # (M, d-1, d): spans the plane's directions
        # Complete QR of Dᵀ: the last column of Q is orthogonal to every difference.
        Qm, Rm = np.linalg.qr(np.swapaxes(D, 1, 2), mode="complete")
        diag = np.abs(np.diagonal(Rm, axis1=1, axis2=2))
        ok = diag.min(axis=1) > 1e-9 * np.maximum(diag.max(axis=1), 1e-300)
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


def affine_rank(X: np.ndarray, rtol: float) -> int:
    if X.shape[0] == 0:
        return -1
    C = X - X.mean(axis=0)
    s = np.linalg.svd(C, compute_uv=False)
    if s.size == 0 or s[0] == 0:
        return 0
    return int(np.count_nonzero(s > rtol * max(s[0], 1e-300)))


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
    is_vertex = ev[:, 0] > 1e-12 * np.maximum(ev[:, -1], 1e-300)
    is_first = np.zeros(N, dtype=bool)
    is_first[first] = True
    vertices = np.flatnonzero(is_vertex & is_first).astype(np.int64)
    return Facets(a, h * scale, inc, vertices)
