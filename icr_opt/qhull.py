"""The one place that calls Qhull (``scipy.spatial.ConvexHull``), with its retries.

Qhull can fail on a full-dimensional point set that it would hull in other
coordinates: a flat initial simplex in whitened coordinates (QH6154), a wide
merge (QH6271) or a concave ridge without pre-merging (QH6115).  Such a
failure says nothing about the points, so it is never read as an answer
(no facets, "not force closure", ``Q = 0``).  :func:`hull_planes` tries the
given coordinates, then Qhull's exhaustive initial-simplex search (``Qs``),
then the caller's other coordinate systems, then a joggled run (``QJ``), and
keeps an attempt only when every point lies beneath every plane it returns
(within ``slack``); when none is kept it raises :class:`QhullFailed`, a
:class:`~icr_opt.errors.SolverError`.  Deciding that the points are flat
(where a failure is expected) is the caller's business, before it retries.

Sign convention: a plane is ``normals @ x = offsets`` with unit outward
``normals``; the hull is ``normals @ x ≤ offsets``.
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Sequence

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .errors import QhullFailed

__all__ = ["HullPlanes", "QhullFailed", "checked_planes", "hull_planes", "hull_vertices_planes", "hull_volume", "try_hull_planes"]


class HullPlanes(NamedTuple):
    """Qhull's triangulated facets of ``N`` points in ``R^d`` (in the coordinates asked for).

    Attributes
    ----------
    normals : ndarray, shape (F, d)
        Unit outward normals.
    offsets : ndarray, shape (F,)
        ``normals @ x ≤ offsets`` on the hull.
    simplices : ndarray of int, shape (F, d)
        The points spanning each triangle.
    dots : ndarray, shape (F, N), or None
        ``normals @ points.T`` (None from :func:`try_hull_planes`, whose callers read only the planes).
    unmerged : bool
        Qhull ran without pre-merging (``Q0``).
    attempt : str
        Which attempt was kept (``"default"``, ``"Q0"``, ``"Qs"``, ``"coordinates 1"``, ..., ``"QJ"``;
        ``"screen"`` from :func:`try_hull_planes`).
    """

    normals: np.ndarray
    offsets: np.ndarray
    simplices: np.ndarray
    dots: np.ndarray
    unmerged: bool
    attempt: str


def _qhull(Z: np.ndarray, options: str | None):
    try:
        return ConvexHull(Z) if options is None else ConvexHull(Z, qhull_options=options)
    except (QhullError, ValueError):
        return None


def _planes_of(hull, X: np.ndarray, M: np.ndarray | None, slack: float, check: bool, unmerged: bool,
               attempt: str, with_dots: bool = True) -> HullPlanes | None:
    """Qhull's planes mapped to the coordinates of ``X`` (``Z = X @ M`` was hulled); None if a point is above one."""
    eq = hull.equations
    d = X.shape[1]
    normals, offsets = eq[:, :d], -eq[:, d]
    if M is not None:  # n · (x M) = h  <=>  (M n) · x = h
        normals = normals @ M.T
        norm = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        normals, offsets = normals / norm[:, None], offsets / norm
    if not (check or with_dots):  # the caller reads only the planes
        return HullPlanes(normals, offsets, hull.simplices, None, unmerged, attempt)
    dots = normals @ X.T
    if check and not np.all(dots <= offsets[:, None] + slack):
        return None
    return HullPlanes(normals, offsets, hull.simplices, dots, unmerged, attempt)


def try_hull_planes(X: np.ndarray) -> HullPlanes | None:
    """Qhull's planes of the rows of ``X`` ``(N, d)`` with default options, one run; None when Qhull fails.

    For screens and estimates whose callers decide without them when Qhull
    fails (never a verdict): a failure is None, not an answer.
    """
    hull = _qhull(X, None)
    return None if hull is None else _planes_of(hull, X, None, 0.0, False, False, "screen", with_dots=False)


def checked_planes(X: np.ndarray, slack: float, options: str | None = None) -> HullPlanes | None:
    """One Qhull run on the rows of ``X`` ``(N, d)`` with ``options``, kept only when it bounds every point.

    None when Qhull fails, or when a plane is not finite or a point lies more
    than ``slack`` above one (for callers with retries of their own: the 3D
    conic backend's inner polytope).
    """
    hull = _qhull(X, options)
    if hull is None or not np.all(np.isfinite(hull.equations)):
        return None
    return _planes_of(hull, X, None, slack, True, options == "Q0", "default" if options is None else options)


def hull_planes(X: np.ndarray, slack: float, *, unmerged_first: bool = False,
                alternatives: Sequence[np.ndarray] | Callable[[], Sequence[np.ndarray]] = (), retry: bool = True,
                expected_failure: Callable[[], bool] | None = None) -> HullPlanes | None:
    """Qhull's planes of the rows of ``X`` ``(N, d)``, retried until an attempt is proven to bound the points.

    Parameters
    ----------
    X : ndarray, shape (N, d)
    slack : float
        How far above a plane a point may lie (rounding) for an attempt to be kept.
    unmerged_first : bool
        First Qhull without pre-merging (``Q0``), kept only when every point
        is beneath every plane within ``slack`` (the default run is trusted
        as Qhull returns it, as before).
    alternatives : sequence of ndarray ``(d, d)``, or a callable returning one
        Invertible maps ``M``: after the default run and ``Qs`` fail, Qhull
        runs on ``X @ M`` for each in turn, its planes mapped back (a
        callable is called only then).
    retry : bool
        False: only the first attempts (``Q0``, default), :class:`QhullFailed` at once.
    expected_failure : callable, optional
        Called with no argument once, when the first attempts fail: True
        means the failure is expected (the caller proves the points flat,
        say) and None is returned instead of retrying.

    Raises
    ------
    QhullFailed
        No attempt gave planes that bound every point.
    """
    X = np.asarray(X, dtype=float)
    if unmerged_first:
        hull = _qhull(X, "Q0")
        if hull is not None:
            got = _planes_of(hull, X, None, slack, True, True, "Q0")
            if got is not None:
                return got
    hull = _qhull(X, None)
    if hull is not None:
        return _planes_of(hull, X, None, slack, False, False, "default")
    if not retry:
        raise QhullFailed(f"Qhull failed on {X.shape[0]} points in R^{X.shape[1]}")
    if expected_failure is not None and expected_failure():
        return None
    if callable(alternatives):
        alternatives = alternatives()
    attempts = [("Qs", X, None, "Qs")]
    attempts += [(None, X @ M, M, f"coordinates {i + 1}") for i, M in enumerate(alternatives)]
    attempts.append(("QJ", X, None, "QJ"))
    for options, Z, M, name in attempts:
        hull = _qhull(Z, options)
        if hull is not None:
            got = _planes_of(hull, X, M, slack, True, False, name)
            if got is not None:
                return got
    raise QhullFailed(f"Qhull failed on {X.shape[0]} points in R^{X.shape[1]} in every coordinate system and "
                      f"option tried (default, Qs, {len(alternatives)} other coordinates, QJ)")


def hull_volume(X: np.ndarray) -> float:
    """Volume of the convex hull of the rows of ``X`` ``(N, d)`` (Qhull's), full-dimensional points only.

    Tried with the default options, then ``Qs``, then joggled (``QJ``); the
    caller decides flatness first (a flat hull has volume 0 and Qhull fails
    on it).  Raises :class:`QhullFailed` when no attempt runs.
    """
    X = np.asarray(X, dtype=float)
    for options in (None, "Qs", "QJ"):
        hull = _qhull(X, options)
        if hull is not None and np.isfinite(hull.volume):
            return float(hull.volume)
    raise QhullFailed(f"Qhull failed to compute the volume of {X.shape[0]} points in R^{X.shape[1]}")


def hull_vertices_planes(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(vertices, normals, offsets)`` of the hull of the rows of ``X`` ``(N, d)``, full-dimensional points only.

    Lean: no products of the planes with the points (hulls of many facets,
    such as Minkowski sums).  Qhull runs on the column-normalized points
    (default options, then ``Qs``, then ``QJ``); the planes are mapped back
    (unit outward ``normals`` ``(F, d)``, ``normals @ x ≤ offsets``).  Raises
    :class:`QhullFailed` when no attempt runs.
    """
    X = np.asarray(X, dtype=float)
    D = np.max(np.abs(X), axis=0)
    D = np.where(D > 0, D, 1.0)
    for options in (None, "Qs", "QJ"):
        hull = _qhull(X / D, options)
        if hull is not None and np.all(np.isfinite(hull.equations)):
            d = X.shape[1]
            n = hull.equations[:, :d] / D
            norm = np.sqrt(np.einsum("ij,ij->i", n, n))
            return np.sort(hull.vertices), n / norm[:, None], -hull.equations[:, d] / norm
    raise QhullFailed(f"Qhull failed on the {X.shape[0]} points in R^{X.shape[1]} of a hull's vertices")
