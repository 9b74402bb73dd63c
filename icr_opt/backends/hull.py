"""The ``hull`` backend: Qhull (``scipy.spatial.ConvexHull``) in the wrench space.

Decides force closure, computes Q and lists the facets of ``CH(W_c)`` with
their incidences.  Degenerate input (too few points, rank-deficient or flat
point sets) is "not force closure, Q = 0", proven by the rank or a flat
normal.  A Qhull failure on points that are not flat is no answer: it is
retried (:func:`icr_opt.qhull.hull_planes`) and raises
:class:`~icr_opt.qhull.QhullFailed` (a ``SolverError``) when every retry
fails, so it never reads as "not FC" or ``Q = 0``.  Sign convention: see
:mod:`icr_opt.backends.base`.  The backend object is :data:`BACKEND`
(see :class:`icr_opt.backends.base.Backend`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..cone_rule import cone_link_masks as _cone_link_masks
from ..cone_rule import cone_zone_hits as _cone_zone_hits
from ..errors import SolverError
from ..polytope import other_planes
from ..qhull import hull_planes, try_hull_planes
from ..tolerance import (
    DEFAULT,
    FACET_VOLUME_RTOL,
    Tolerances,
    affine_rank,
    column_scales,
    force_closure_verdict,
    margin_coordinates,
    margin_coordinates_from,
    numerical_rank,
    wrench_scale,
    zone_slack,
)
from ..wrench import ContactSet, primitive_wrenches
from .base import Facets, ForceClosureResult, ModuleForwarding, QualityResult, facet_margins
from .hull_many import ball_proves_solid as ball_proves_solid
from .hull_many import certify_many as _certify_many

__all__ = ["NAME", "BACKEND", "HullBackend", "compute_facets", "facet_margins", "fc_margin", "is_force_closure",
           "facets", "force_closure", "quality", "linear_rank", "cone_zone_hits", "cone_link_masks", "subset_qualities"]

NAME = "hull"


def linear_rank(points: np.ndarray, tol: Tolerances = DEFAULT) -> int:
    """Rank of the ``(N, d)`` matrix ``points`` (columns normalized) under ``tol.rank_rtol``."""
    if points.shape[0] == 0:
        return 0
    return numerical_rank(points / column_scales(points), tol.rank_rtol)


def _is_flat(X: np.ndarray, tol: Tolerances) -> bool:
    """The points ``X`` ``(N, d)`` lie in an affine hyperplane (within ``tol.rank_rtol``)."""
    return affine_rank(X, tol.rank_rtol, reference=wrench_scale(X)) < X.shape[1]


def _flat_normal(points: np.ndarray, tol: Tolerances) -> np.ndarray | None:
    """If the points lie in an affine hyperplane, its unit normal ``u`` with ``u · points ≤ 0``; else None."""
    if not _is_flat(points, tol):
        return None
    u = np.linalg.svd(points - points.mean(axis=0), full_matrices=True)[2][-1]
    return u if points.mean(axis=0) @ u <= 0 else -u


def _row_keys(incidence: np.ndarray) -> np.ndarray:
    """One 1-D key per row of a bool matrix ``(F, N)``: equal keys iff equal rows."""
    packed = np.packbits(incidence, axis=1)  # (F, ceil(N / 8)) bytes
    width = packed.shape[1]
    if width <= 8:  # the row fits one unsigned 64-bit integer
        padded = np.zeros((packed.shape[0], 8), dtype=np.uint8)
        padded[:, :width] = packed
        return padded.view(np.uint64).ravel()
    return np.ascontiguousarray(packed).view(np.dtype((np.void, width))).ravel()


def _spans_facet(X: np.ndarray, simplices: np.ndarray, normals: np.ndarray, incidence: np.ndarray,
                 tol: Tolerances) -> np.ndarray:
    """Which planes are facets: their incident points span ``d − 1`` dimensions; bool ``(F,)``.

    First the plane's own simplex (``simplices`` ``(F, d)``): the volume
    ``|det [edges; unit normal]|`` of its edge vectors (all in the plane)
    against the product of their lengths; a plane whose simplex is
    degenerate is decided by the rank of all its incident points.
    """
    d = X.shape[1]
    E = X[simplices[:, 1:]] - X[simplices[:, :1]]                  # (F, d - 1, d)
    vol = np.abs(np.linalg.det(np.concatenate([E, normals[:, None, :]], axis=1)))
    ok = vol > FACET_VOLUME_RTOL * np.sqrt(np.prod(np.einsum("fij,fij->fi", E, E), axis=1))
    for f in np.flatnonzero(~ok):
        Y = X[incidence[f]]
        ok[f] = Y.shape[0] >= d and numerical_rank(Y[1:] - Y[0], tol.rank_rtol) >= d - 1
    return ok


def _distinct_planes(incidence: np.ndarray, nx: np.ndarray, hx: np.ndarray, slack: float, scale: float) -> np.ndarray:
    """Sorted indices of the planes that are distinct facets, from Qhull's triangles' planes.

    Triangles with one incidence row (``incidence`` ``(F, N)``, compared
    through one 1-D key per row) are one facet, and the first of them in
    Qhull's order is kept, but only when their planes agree:
    ``|n − n'| · scale + |h − h'| ≤ slack`` (unit normals ``nx``, offsets
    ``hx``; the planes then differ by at most ``slack`` over the ball of
    radius ``scale`` holding the points,
    :func:`~icr_opt.polytope.other_planes`).  A hull thinner than the
    incidence tolerance (every point within ``slack`` of every plane, e.g.
    grasps at ``μ ≈ 1e-8``) has one row for all its planes, planes on both
    sides of the origin among them: each distinct plane stays a facet, so
    the margin sees the facets with the origin outside.  Triangles of one
    Qhull facet share its plane and are merged.
    """
    F, N = incidence.shape
    if N <= 53:  # each row as the integer of its bits, exact in a float64 (one matrix-vector product)
        keys = incidence.astype(float) @ _BITS[:N]
    else:
        keys = _row_keys(incidence)
    if keys.dtype.kind != "V":  # numbers (not the bytes of long rows): sorted directly
        order = keys.argsort(kind="stable")  # equal keys keep their order: the first comes first
        ordered = keys[order]
        dup = ordered[1:] == ordered[:-1]  # sorted position i + 1 has the row of position i
        if not dup.any():  # all distinct (no two triangles on one hyperplane)
            return np.arange(F)
        later, before = order[1:][dup], order[:-1][dup]  # each later triangle of a row, and the one before it
        # Every triangle carries its row's first plane iff each carries the plane of the one before it.
        if (nx[later] == nx[before]).all() and (hx[later] == hx[before]).all():
            kept = np.ones(F, dtype=bool)
            kept[later] = False
            return kept.nonzero()[0]  # the first of each row (gaps 0, nothing to add)
        first = np.empty(F, dtype=bool)
        first[:1] = True
        np.logical_not(dup, out=first[1:])
        heads = order[first]
        rep = np.empty(F, dtype=np.intp)  # the first plane of each plane's row
        rep[order] = heads[np.cumsum(first) - 1]
        keep = np.sort(heads)
    else:
        _, keep, inverse = np.unique(keys, return_index=True, return_inverse=True)
        if keep.size == F:
            return np.arange(F)
        rep = keep[inverse.ravel()]
        keep = np.sort(keep)
        merged = (rep != np.arange(F)).nonzero()[0]
        head = rep[merged]
        if (nx[merged] == nx[head]).all() and (hx[merged] == hx[head]).all():
            return keep  # the triangles of Qhull's merged facets carry their facet's plane: gaps 0, nothing to add
    added = other_planes(rep, nx, hx, slack, scale)
    if not added.size:
        return keep
    return np.sort(np.concatenate([keep, added.astype(keep.dtype)]))


#: 2^j for the keys of :func:`_distinct_planes` (integers below 2^53 are exact in a float64).
_BITS = 2.0 ** np.arange(53)


def compute_facets(points: np.ndarray, tol: Tolerances = DEFAULT, unmerged_first: bool = False) -> Facets:
    """Distinct facets of the hull of ``points`` ``(N, d)`` through Qhull.

    Qhull runs, and the incidence test is made, in the margin coordinates of
    :func:`~icr_opt.tolerance.margin_coordinates` (column-normalized, then
    whitened at full rank), where a hull is never thin because of units or
    very wide friction cones; the facets are mapped back to the original
    coordinates.  Qhull triangulates
    facets; triangles on one hyperplane have the same set of incident points
    and are merged into one facet (the first of them in Qhull's order is
    kept; rows compared through one 1-D key each), but only when their
    planes agree too (:func:`_distinct_planes`: in a hull thinner than the
    incidence tolerance every point is incident to every plane).  ``Facets.margins`` holds
    the facets' dimensionless margins (:func:`facet_margins`), read off the
    hull in margin coordinates, and ``Facets.rank`` the points' numerical rank
    (from the same SVD).  Returns no facets (shapes ``(0, d)`` …) for degenerate
    input: fewer than ``d + 1`` points, or points in an affine hyperplane
    (:func:`_is_flat`; its SVD is skipped when Qhull's facets already prove
    the points are not flat, see below).  When Qhull fails on points that
    are not flat, it is retried in the column-normalized and in the original
    coordinates, then with options ``Qs`` and ``QJ``
    (:func:`icr_opt.qhull.hull_planes`; an attempt is kept only when every
    point lies beneath its planes within the incidence tolerance).

    Raises
    ------
    SolverError
        Non-finite coordinates, or Qhull failed on non-flat points in every
        attempt (:class:`~icr_opt.qhull.QhullFailed`).

    ``unmerged_first`` (used for the very degenerate point sets of 3D
    friction pyramids, ``docs/three_d.md``): first run Qhull without
    pre-merging (option ``Q0``, about 3× faster there), and keep that
    answer only when Qhull finished without a precision error and every
    point lies on the inner side of every facet hyperplane within the
    incidence tolerance; otherwise run Qhull again with its default
    merging.  Without merging, Qhull's triangulation may hold degenerate
    simplices (zero volume; their planes support the hull along a face of
    lower dimension): a plane whose incident points do not span a ``d − 1``
    dimensional face is dropped (:func:`_spans_facet`).  Every plane kept
    supports the hull, and the non-degenerate simplices cover its boundary,
    so the facets are the hull's.
    """
    points = np.asarray(points, dtype=float)
    N, d = points.shape
    if N < d + 1:  # never full-dimensional
        return Facets.empty(N, d)
    D = np.abs(points).max(axis=0)  # the column maxima: finite iff every coordinate is
    if not math.isfinite(D.max()):
        raise SolverError(f"the hull of {N} wrenches with non-finite coordinates is undefined")
    T, rank = margin_coordinates_from(points, D, tol.rank_rtol)
    X = points @ T
    sx = math.sqrt(float(np.einsum("ij,ij->i", X, X).max()))  # = wrench_scale(X)
    sx = sx if sx > 0 else 1.0
    # a Qhull failure is no answer: unless the points are flat, retry in the column-normalized and the
    # original coordinates (X T⁻¹ D⁻¹ = points / D, X T⁻¹ = points), then Qs and QJ (icr_opt.qhull)
    def other_coordinates():  # maps of X to points / D and to points, inverted only when Qhull failed
        Ti = np.linalg.inv(T)
        return Ti / D, Ti

    H = hull_planes(X, tol.incidence * sx, unmerged_first=unmerged_first, alternatives=other_coordinates,
                    expected_failure=lambda: _is_flat(X, tol))
    if H is None:
        return Facets.empty(N, d)
    nx, hx, dots, unmerged = H.normals, H.offsets, H.dots, H.unmerged
    r = float((hx - dots.sum(axis=1) / N).min())  # the centroid's distance to the nearest facet
    if not ball_proves_solid(r, N, sx, tol) and _is_flat(X, tol):
        return Facets.empty(N, d)
    incidence = np.abs(dots - hx[:, None]) <= tol.incidence * sx
    keep = _distinct_planes(incidence, nx, hx, tol.incidence * sx, sx)
    if unmerged and keep.size:
        keep = keep[_spans_facet(X, H.simplices[keep], nx[keep], incidence[keep], tol)]
    # a'·(w T) = h'  <=>  (T a')·w = h'
    a = nx[keep] @ T.T
    norm = np.sqrt(np.einsum("ij,ij->i", a, a))
    if keep.size == hx.size:  # every plane kept, in order (keep is sorted): the arrays themselves
        hk, inc = hx, incidence
    else:
        hk, inc = hx[keep], incidence[keep]
    # Qhull's normals are unit in the margin coordinates, so hk / sx is each facet's margin
    vertices = np.bincount(H.simplices.ravel(), minlength=N).nonzero()[0]  # = np.sort(hull.vertices)
    return Facets(a / norm[:, None], hk / norm, inc, vertices, hk / sx, rank, T)


def subset_qualities(points: np.ndarray, subsets, tol: Tolerances = DEFAULT, F: Facets | None = None) -> np.ndarray:
    """Estimates of ``Q`` of several subsets of the rows of ``points`` ``(N, d)``, one Qhull run each, shape (S,).

    Each subset's hull is computed in the margin coordinates of *all* the
    points (one SVD for every subset) and its smallest facet offset mapped
    back: the distance from the origin to the nearest facet hyperplane,
    negative when the origin is outside; NaN when Qhull fails.  Neither the
    subset's own rank nor its force-closure margin is decided here: callers
    that need the backend's exact verdict near a threshold call
    :func:`quality` (``icr_opt.icr.redundant_contacts`` does).  ``F``: the
    facets of all the points, whose ``transform`` is reused.
    """
    points = np.asarray(points, dtype=float)
    T = F.transform if F is not None and F.transform is not None else margin_coordinates(points, tol.rank_rtol)[0]
    X = points @ T
    out = np.full(len(subsets), np.nan)
    for i, idx in enumerate(subsets):
        H = try_hull_planes(X[idx])
        if H is None:  # no estimate (the caller decides exactly)
            continue
        a = H.normals @ T.T  # a'·(w T) = h'  <=>  (T a')·w = h'
        out[i] = float(np.min(H.offsets / np.sqrt(np.einsum("ij,ij->i", a, a))))
    return out


def facets(cs: ContactSet, tol: Tolerances = DEFAULT) -> Facets:
    """:func:`compute_facets` of the grasp's primitive wrenches ``cs.points`` (unmerged facets first for a
    contact set whose ``degenerate_hull`` says so: 3D pyramids)."""
    return compute_facets(cs.points, tol, unmerged_first=cs.degenerate_hull)


def _margins_of(points: np.ndarray, F: Facets) -> np.ndarray:
    return F.margins if F.margins is not None else facet_margins(points, F)


def _rank_of(points: np.ndarray, F: Facets, tol: Tolerances) -> int:
    """The points' rank: the one :func:`compute_facets` found with their margin coordinates, else by SVD."""
    return F.rank if F.rank is not None else linear_rank(points, tol)


def fc_margin(points: np.ndarray, F: Facets, tol: Tolerances = DEFAULT) -> tuple[float, int, np.ndarray | None]:
    """(dimensionless margin, rank, separating direction or None) of ``points`` with facets ``F``.

    Force closure iff :func:`~icr_opt.tolerance.force_closure_verdict` (rank
    ``d`` and ``margin > tol.margin``).  The margin is the signed distance
    from the origin to the nearest facet in margin coordinates
    (:func:`facet_margins`).
    """
    d = points.shape[1]
    if F.n_facets:
        margins = _margins_of(points, F)
        k = int(np.argmin(margins))
        m = float(margins[k])
        return m, _rank_of(points, F, tol), (F.normals[k].copy() if m <= tol.margin else None)
    rank = linear_rank(points, tol)
    D = column_scales(points)
    X = points / D
    # Degenerate hull: the origin is not interior.  Report how far it is.
    if rank < d:
        vt = np.linalg.svd(X, full_matrices=True)[2] if points.shape[0] else np.eye(d)
        u = vt[-1] / D
        return 0.0, rank, u / np.linalg.norm(u)
    ux = _flat_normal(X, tol)
    if ux is not None:
        u = ux / D
        return float(X.mean(axis=0) @ ux) / wrench_scale(X), rank, u / np.linalg.norm(u)
    # Flat in the margin coordinates, where compute_facets decides (at the rank tolerance the whitened
    # points may be flat where the column-normalized ones are not): the normal there, mapped back
    T = margin_coordinates(points, tol.rank_rtol)[0]
    Y = points @ T
    uy = _flat_normal(Y, tol)
    if uy is None:  # no facets of a set flat in neither: no answer to give (compute_facets raises there)
        raise SolverError(f"no facets of {points.shape[0]} full-dimensional wrenches in R^{d}: FC undecided")
    u = T @ uy  # uy · (w T) = (T uy) · w
    return float(Y.mean(axis=0) @ uy) / wrench_scale(Y), rank, u / np.linalg.norm(u)


def is_force_closure(points: np.ndarray, F: Facets, tol: Tolerances = DEFAULT) -> bool:
    """The verdict of :func:`fc_margin` for ``points`` ``(N, d)`` and their facets (no rank SVD when the margin decides)."""
    if not F.n_facets:
        return False  # a degenerate hull never contains the origin in its interior
    m = float(_margins_of(points, F).min())
    if m <= tol.margin:  # decided without the rank
        return False
    return force_closure_verdict(_rank_of(points, F, tol), points.shape[1], m, tol)


def force_closure(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None) -> ForceClosureResult:
    """Force closure by Qhull: full rank and a margin (see :func:`fc_margin`) above ``tol.margin``.

    ``F`` may pass facets already computed for ``cs``.  When not FC,
    ``direction`` is the normal of the most violated facet (``u · w_i ≤ 0``).
    """
    t0 = time.perf_counter()
    points = cs.points
    F = facets(cs, tol) if F is None else F
    margin, rank, u = fc_margin(points, F, tol)
    fc = force_closure_verdict(rank, cs.dim, margin, tol)
    return ForceClosureResult(fc, margin, rank, cs.dim, NAME, None, None if fc else u, tol,
                              {"total": time.perf_counter() - t0})


def quality(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None,
            fc: ForceClosureResult | None = None) -> QualityResult:
    """Q = smallest facet offset when force closure, else 0 (exact: ``lower == upper``).

    ``F`` and ``fc`` may pass the facets and the force-closure answer already
    computed for ``cs`` (then neither is recomputed).
    """
    t0 = time.perf_counter()
    F = facets(cs, tol) if F is None else F
    is_fc = force_closure(cs, tol, F).force_closure if fc is None else bool(fc.force_closure)
    if F.n_facets:
        k = F.nearest()
        normal, offset = F.normals[k].copy(), float(F.offsets[k])
    else:
        normal, offset = None, 0.0
    q = offset if is_fc else 0.0
    return QualityResult(q, q, q if is_fc else max(offset, 0.0), normal, offset, is_fc, NAME, 0,
                         {"total": time.perf_counter() - t0})


def cone_zone_hits(G: np.ndarray, mu, zones, threshold: float, scale: float, tol: Tolerances = DEFAULT,
                   primitives: np.ndarray | None = None) -> np.ndarray:
    """Cone-rule hits ``(m, Z)`` decided exactly in numpy, one interval intersection per (point, zone).

    See :func:`icr_opt.cone_rule.cone_zone_hits`; slack ``zone_slack(scale, tol)``.
    ``primitives`` ``(m, 2, d)`` may pass ``primitive_wrenches(G, mu)`` when the
    caller has them.
    """
    P = primitive_wrenches(np.asarray(G, dtype=float), mu) if primitives is None else primitives
    return _cone_zone_hits(P, zones, threshold, zone_slack(scale, tol))


def cone_link_masks(links: list, threshold: float, scale: float, tol: Tolerances = DEFAULT) -> list:
    """The cone rule for all contacts of several links, one ``(contacts, m)`` mask per link (:meth:`cone_zone_hits`).

    ``links``: ``(flat_t, zone_sets)`` per link, ``flat_t`` ``(d, 2m)`` the
    link's primitive wrenches as columns (``2j``: ``w_l``, ``2j + 1``:
    ``w_r``), ``zone_sets`` the zones of each of its contacts.  See
    :func:`icr_opt.cone_rule.cone_link_masks`; slack ``zone_slack(scale, tol)``.
    """
    t = float(threshold) - zone_slack(scale, tol)
    return [_cone_link_masks(flat_t, sets, t) for flat_t, sets in links]


def hull_answer(points: np.ndarray, tol: Tolerances, certificates: bool):
    """The backend's own answer for one grasp's primitives: ``(fc, Q, margin, rank, certificate)``."""
    F = compute_facets(points, tol)
    margin, rank, u = fc_margin(points, F, tol)
    fc = force_closure_verdict(rank, points.shape[1], margin, tol)
    q = float(F.offsets[F.nearest()]) if fc and F.n_facets else 0.0
    cert = None
    if certificates:
        cert = {"kind": "none"} if fc or u is None else {"kind": "separating_direction", "direction": u.tolist()}
    return fc, q, margin, rank, cert


def measure_of(cs: ContactSet, measure: str, tol: Tolerances = DEFAULT, *, fc: ForceClosureResult, task=None,
               F: Facets | None = None, rel_gap: float | None = None):
    """A measure other than ``l1`` (:mod:`icr_opt.measures`) from the primitives' hull (edges, pyramids or
    soft-finger primitives): enumeration and facets; ``F`` the facets of ``cs`` when known."""
    from ..measures import polyhedral_measure

    return polyhedral_measure(cs.primitives, measure, force_closure=bool(fc.force_closure), tol=tol, task=task,
                              F=F, facets_of=compute_facets)


def _fc_verdict(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None) -> bool:
    return is_force_closure(cs.points, facets(cs, tol) if F is None else F, tol)


class HullBackend(ModuleForwarding):
    """The ``hull`` backend as a :class:`~icr_opt.backends.base.Backend` object."""

    _module = __name__
    name = NAME
    NAME = NAME  # the module attribute older callers read
    requirement = "scipy"
    certificates = False
    exact_circular = False
    cheap_facets = True
    numerical_solver = False
    measures = ("l1", "linf", "volume", "task")  # quality measures offered (icr_opt.measures)

    facets = staticmethod(facets)
    force_closure = staticmethod(force_closure)
    is_force_closure = staticmethod(_fc_verdict)
    quality = staticmethod(quality)
    measure = staticmethod(measure_of)
    cone_zone_hits = staticmethod(cone_zone_hits)
    cone_link_masks = staticmethod(cone_link_masks)
    compute_facets = staticmethod(compute_facets)
    subset_qualities = staticmethod(subset_qualities)

    def certify_many(self, G, P, mu, tol=DEFAULT, **options):
        """The batched form for many grasps of one size (:func:`icr_opt.backends.hull_many.certify_many`)."""
        return _certify_many(hull_answer, G, P, mu, tol, **options)

    def __repr__(self) -> str:
        return "<backend 'hull' (Qhull)>"


#: The backend object the registry hands out.
BACKEND = HullBackend()
