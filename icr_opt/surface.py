"""Surfaces: what the region growth needs of a link's boundary, a closed contour (2D) or a mesh (3D).

A region is the connected qualifying component around a contact on its
link's surface (docs/concepts.md).  Both kinds of link,
:class:`icr_opt.model.Link` (a closed contour of samples) and
:class:`icr_opt.mesh.MeshLink` (a closed triangle mesh), offer the members of
:class:`Surface`, so the growth, the search and the figures ask the link,
not the dimension:

* ``size``, ``points`` ``(m, D)``, ``normals`` ``(m, D)`` (unit, inward);
* ``sample_measures`` ``(m,)``: each sample's share of the boundary (half
  the two adjacent segments on a contour, a third of the faces around a
  vertex on a mesh), summing to its length or area;
* ``neighbours(j)``: the samples adjacent to ``j`` (the two contour
  neighbours, the vertices sharing a mesh edge);
* ``nearest_index(point)``: the nearest sample and its distance;
* ``grow(start, qualify, reach=None, *, whole=False)``: ``(indices, first,
  last)``, the sorted samples of the connected component of qualifying
  (and reachable) samples containing ``start``; ``first``/``last`` are the
  run's ends in contour order, ``-1`` on a mesh.  ``qualify(js)`` maps an
  index array to a bool array and is called only on the component and its
  border (``whole``: on every sample at once, for small links; a contour
  then passes ``slice(None)``).

The functions below are the two growths: :func:`cyclic_run` and
:func:`grow_run` along a contour, :func:`grow_component` on a mesh graph.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .mesh_tables import csr_neighbours

__all__ = ["Surface", "cyclic_run", "grow_component", "grow_run"]


@runtime_checkable
class Surface(Protocol):
    """The members a link's boundary offers the algorithms (module docstring)."""

    @property
    def size(self) -> int: ...

    points: np.ndarray
    normals: np.ndarray

    @property
    def sample_measures(self) -> np.ndarray: ...

    def neighbours(self, j: int) -> np.ndarray: ...

    def nearest_index(self, point) -> tuple: ...

    def grow(self, start: int, qualify, reach: np.ndarray | None = None, *, whole: bool = False) -> tuple: ...


def masked(qualify, reach: np.ndarray | None):
    """``qualify`` restricted to the samples ``reach`` marks (itself when ``reach`` is None)."""
    if reach is None:
        return qualify
    return lambda js: np.asarray(qualify(js), dtype=bool) & reach[js]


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


def grow_component(L, reach: np.ndarray, start: int, qualify) -> np.ndarray:
    """Connected qualifying, reachable vertices containing ``start`` (breadth first on the mesh graph).

    Each ring of new neighbours is qualified in one vectorized call, so only
    the region and its one-vertex border are ever tested.  Sorted indices.
    """
    seen = np.zeros(L.size, dtype=bool)
    member = np.zeros(L.size, dtype=bool)
    seen[start] = True
    frontier = np.array([start])
    while frontier.size:
        frontier = frontier[reach[frontier]]
        good = frontier[np.asarray(qualify(frontier), dtype=bool)] if frontier.size else frontier
        member[good] = True
        if good.size == 0:
            break
        nb = np.unique(csr_neighbours(L.indptr, L.indices, good))
        nb = nb[~seen[nb]]
        seen[nb] = True
        frontier = nb
    return np.flatnonzero(member)
