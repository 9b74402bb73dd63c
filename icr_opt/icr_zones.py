"""Search zones and the qualifying tests of :func:`icr_opt.icr.compute_icrs` (docs/concepts.md §6).

* :func:`search_zones`: the zone ``S_v = {w : a_k · w ≥ q for every facet k
  incident to v}`` of every primitive wrench ``v`` that is a vertex of the
  initial grasp's hull;
* :func:`qualifying_points`, :func:`primitive_zone_masks`: which boundary
  points qualify under a rule (``primitive``, ``cone``, ``paper``; see
  :data:`RULES`), within :func:`zone_test_slack`;
* :func:`cyclic_run`, :func:`grow_run`: the run of qualifying points along a
  closed contour that contains the contact (testing all points, or windows
  that grow geometrically around it).
"""

from __future__ import annotations

import numpy as np

from .backends import get_backend
from .backends.base import Facets
from .cone_rule import contact_masks
from .errors import InputError
from .threads import blas_threads
from .tolerance import DEFAULT, Tolerances, zone_slack

__all__ = [
    "RULES",
    "search_zones",
    "qualifying_points",
    "primitive_zone_masks",
    "zone_test_slack",
    "cyclic_run",
    "grow_run",
]


#: The rules a boundary point may qualify by (see the module docstring of :mod:`icr_opt.icr`).
RULES = ("primitive", "cone", "paper")


def search_zones(F: Facets, k: int) -> list:
    """Zones per contact: ``zones[c]`` is a list of ``(r, d)`` arrays of facet normals.

    One zone per primitive wrench of contact ``c`` (rows ``2c``, ``2c+1`` of
    the points) that is a hull vertex; its rows are the unit normals of the
    facets incident to that vertex (in facet order).  The arrays are read-only
    slices of one array holding every zone's rows, zone after zone.
    """
    N = F.incidence.shape[1]
    is_vertex = np.zeros(N, dtype=bool)
    is_vertex[F.vertices] = True
    ps = np.flatnonzero(is_vertex[:2 * k])
    at = F.incidence.T[ps]                      # (V, F): the facets at each vertex
    _, f = np.nonzero(at)                       # facet indices, vertex after vertex
    rows = F.normals[f]
    rows.setflags(write=False)
    zones = [[] for _ in range(k)]
    end = 0
    for p, n in zip(ps.tolist(), np.add.reduce(at, axis=1).tolist()):
        if n:
            zones[p // 2].append(rows[end:end + n])
            end += n
    return zones


def qualifying_points(prims: np.ndarray, zones: list, q: float, scale: float, rule: str, backend: str = "hull",
                      G: np.ndarray | None = None, mu: float | None = None, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Which boundary points qualify for one contact.

    Parameters
    ----------
    prims : ndarray, shape (m, 2, d)
        Primitive wrenches of the link's boundary points.
    zones : list of ndarray (r, d)
        The contact's search zones (facet normals).
    q : float
        Quality threshold: ``w`` is in a zone when ``A w ≥ q - slack``
        (slack from :func:`icr_opt.tolerance.zone_slack` at ``scale``).
    scale : float
        Wrench scale of the grasp.
    rule : ``"primitive"``, ``"cone"`` or ``"paper"``
    backend : backend name or :class:`~icr_opt.backends.base.Backend`
        Decides the ``cone`` rule (:meth:`~icr_opt.backends.base.Backend.cone_zone_hits`).
    G, mu : force maps ``(m, d, 2)`` and friction, needed by the ``cone`` rule.

    Returns
    -------
    ndarray of bool, shape (m,)
    """
    m = prims.shape[0]
    if not zones:
        return np.ones(m, dtype=bool)
    threshold = q - zone_test_slack(scale, rule, "hull", tol)
    flat = prims.reshape(-1, prims.shape[-1])  # (2m, d): one 2-D product instead of m small ones
    if rule == "primitive":
        return primitive_zone_masks(prims, [zones], threshold)[:, 0]
    if rule == "paper":
        inside = np.logical_and.reduce(np.concatenate(zones, axis=0) @ flat.T >= threshold, axis=0)  # (2m,)
        return np.logical_or.reduce(inside.reshape(m, -1), axis=1)
    if rule == "cone":
        return np.all(get_backend(backend).cone_zone_hits(G, mu, zones, q, scale, tol, primitives=prims), axis=1)
    raise InputError(f"unknown rule {rule!r} (choose one of {', '.join(RULES)})", field="rule")


def primitive_zone_masks(prims: np.ndarray, zone_sets: list, threshold: float) -> np.ndarray:
    """Rule ``primitive`` for several contacts of one link at once: which points qualify for each.

    Parameters
    ----------
    prims : ndarray, shape (m, 2, d)
        Primitive wrenches of the link's boundary points.
    zone_sets : list of list of ndarray (r, d)
        The search zones of each contact (as :func:`search_zones`).
    threshold : float
        ``w`` is in a zone ``A`` when ``A w ≥ threshold`` (``q`` minus the slack).

    Returns
    -------
    ndarray of bool, shape (m, len(zone_sets))
        Column ``j`` equals :func:`qualifying_points` of contact ``j`` (one
        product of all points with every zone's normals instead of one per zone).
    """
    return _zone_masks(prims.reshape(-1, prims.shape[-1]).T, zone_sets, threshold).T


def _zone_masks(flat_t: np.ndarray, zone_sets: list, threshold: float) -> np.ndarray:
    """:func:`primitive_zone_masks` of the primitives ``flat_t`` ``(d, 2m)`` (column ``2j + e``); shape (len(zone_sets), m).

    Returned contact by contact, each contact's mask contiguous.
    """
    m = flat_t.shape[1] // 2
    rows = [A for zones in zone_sets for A in zones]
    if not rows:
        return np.ones((len(zone_sets), m), dtype=bool)
    # (R, 2m): every zone row against every primitive (zone rows first: the reductions below run along
    # contiguous rows of one block per zone)
    A = np.concatenate(rows)
    with blas_threads(size=A.size * flat_t.shape[1]):  # a small product: threads only cost here (icr_opt.threads)
        inside = A @ flat_t >= threshold
    every = np.logical_and.reduce
    in_zone = np.empty((len(rows), 2 * m), dtype=bool)  # (Z, 2m): the primitive is in the zone
    start = 0
    for z, A in enumerate(rows):
        every(inside[start:start + A.shape[0]], axis=0, out=in_zone[z])
        start += A.shape[0]
    hit = in_zone[:, 0::2] | in_zone[:, 1::2]  # (Z, m): one of the point's two primitives is in the zone
    return contact_masks(hit, [len(zones) for zones in zone_sets])


def zone_test_slack(scale: float, rule: str, backend: str, tol: Tolerances = DEFAULT) -> float:
    """Absolute slack of the zone tests of ``rule`` decided by ``backend``, for a grasp of wrench ``scale``.

    :func:`~icr_opt.tolerance.zone_slack` for every rule and backend: the
    tests are exact numpy tests (rules ``primitive`` and ``paper``, ``cone``
    by the closed form of ``hull``), or, for the cone rule decided by Clarabel
    LPs (``conic``), exact margins of the wrenches the LPs found, which never
    exceed the true margins (:func:`icr_opt.backends.conic.cone_zone_margins`).
    """
    return zone_slack(scale, tol, solver=(rule == "cone" and get_backend(backend).numerical_solver))


def cyclic_run(mask: np.ndarray, start: int) -> tuple:
    """The run of True values of a closed contour's ``mask`` containing ``start``.

    Returns ``(sorted indices, first, last)`` with ``first``/``last`` in
    contour order (``-1, -1`` when ``mask[start]`` is False).
    """
    m = mask.size
    if not mask[start]:
        return np.zeros(0, dtype=int), -1, -1
    # nxt: the first failing index after start, prv: the last one before it (both unwrapped); argmin of a bool
    # array is its first False, or 0 when there is none (index 0 of each view below is True: mask[start])
    ahead = int(mask[start:].argmin())
    if ahead:
        nxt = start + ahead
    else:
        wrapped = int(mask[:start].argmin()) if start else 0
        if not start or mask[wrapped]:
            return np.arange(m), (start + 1) % m, start  # whole contour; ends are arbitrary neighbours
        nxt = wrapped + m
    behind = int(mask[start::-1].argmin())
    prv = start - behind if behind else -1 - int(mask[:start:-1].argmin())  # a failing index exists: nxt
    if prv < -1:  # the run wraps past index 0 from below
        idx = np.concatenate([np.arange(nxt), np.arange(prv + 1 + m, m)])
    elif nxt > m:  # ... or from above
        idx = np.concatenate([np.arange(nxt - m), np.arange(prv + 1, m)])
    else:
        idx = np.arange(prv + 1, nxt)
    return idx, (prv + 1) % m, (nxt - 1) % m


def grow_run(qualify, start: int, m: int, window: int = 32) -> tuple:
    """:func:`cyclic_run` of a closed contour of ``m`` points without testing all of them.

    ``qualify(js)`` maps an int array of indices to a bool array.  It is
    called on windows ``start ± w`` with ``w`` growing ×4 until both ends of
    the run are inside the window (or the window covers the contour), so the
    work is proportional to the region's size, each call vectorized.
    """
    w = int(window)
    while True:
        if 2 * w + 1 >= m:
            return cyclic_run(np.asarray(qualify(np.arange(m)), dtype=bool), start)
        ok = np.asarray(qualify((start + np.arange(-w, w + 1)) % m), dtype=bool)
        if not ok[w]:
            return np.zeros(0, dtype=int), -1, -1
        fwd, bwd = ok[w:], ok[w::-1]
        if not fwd.all() and not bwd.all():
            a, b = int(np.argmin(fwd)), int(np.argmin(bwd))  # first failing offsets ahead / behind
            run = (start + np.arange(-(b - 1), a)) % m
            return np.sort(run), int(run[0]), int(run[-1])
        w *= 4
