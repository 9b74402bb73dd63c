"""Per-vertex tables of a mesh link built lazily: only the rows a grasp or a region growth asks for.

A region grows from its contact over the region and its one-vertex border
(:func:`icr_opt.icr_mesh.compute_icrs_3d`), and a grasp's contact set needs
the rows of its contacts alone; on an 80,000-vertex link the full tables
(:func:`~icr_opt.wrench3d.link_force_maps`, ``(V, d, 3)``, and
:func:`~icr_opt.wrench3d.link_pyramids`, ``(V, E, d)``) cost most of a
first ICR call.  :func:`~icr_opt.wrench3d.lazy_force_maps` and
:func:`~icr_opt.wrench3d.lazy_pyramids` give them row by row instead.  :class:`LazyRows` computes a row the first time it is
asked for and keeps it, so each vertex's row is computed at most once per
object.  The rows are the same numbers as the full tables' (the same
row-wise formulas, :func:`~icr_opt.wrench3d.force_maps` and
:func:`~icr_opt.wrench3d.pyramid_primitives`, applied to the requested
rows), and a full table already built is used as it is.

A performance switch without effect on answers: regions, Q and the
certificates are identical with either table (``tests/test_mesh_tables.py``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["LazyRows", "csr_neighbours", "ring_expansion"]


class LazyRows:
    """Rows ``(n, *shape)`` of a table computed on first use: ``table[js]`` for an index array ``js``.

    ``compute(idx)`` returns the rows ``idx`` (sorted, unique, not yet
    computed), shape ``(len(idx), *shape)``.  ``expand(idx)``, when given,
    widens a miss to the rows likely asked for next (:func:`ring_expansion`:
    the next rings of a growth), so that a growth computes its rows in a few
    calls rather than one per ring.  Indexing returns a new array (as fancy
    indexing of an ndarray does).
    """

    def __init__(self, n: int, shape: tuple, compute: Callable[[np.ndarray], np.ndarray],
                 expand: Callable[[np.ndarray], np.ndarray] | None = None):
        self._rows = np.empty((int(n), *shape))
        self._have = np.zeros(int(n), dtype=bool)
        self._compute = compute
        self._expand = expand
        self.shape = (int(n), *shape)

    @property
    def computed(self) -> int:
        """How many rows have been computed so far."""
        return int(self._have.sum())

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, js):
        js = np.asarray(js, dtype=np.intp)
        missing = js[~self._have[js]]
        if missing.size:
            if self._expand is not None:
                missing = self._expand(missing)
                missing = missing[~self._have[missing]]
            missing = np.unique(missing)
            self._rows[missing] = self._compute(missing)
            self._have[missing] = True
        return self._rows[js]


def csr_neighbours(indptr: np.ndarray, indices: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """All neighbours of ``verts`` in a CSR graph (``indices[indptr[j]:indptr[j + 1]]``), with repeats."""
    lo, hi = indptr[verts], indptr[verts + 1]
    cnt = hi - lo
    pos = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
    return indices[pos]


#: Rings of neighbours a miss of a lazy table also computes (:func:`ring_expansion`; a performance switch).
PREFETCH_RINGS = 2


def ring_expansion(indptr: np.ndarray, indices: np.ndarray, rings: int = PREFETCH_RINGS):
    """``expand`` for :class:`LazyRows` on a mesh: the requested vertices and ``rings`` rings around them."""
    n = indptr.size - 1

    def expand(idx: np.ndarray) -> np.ndarray:
        mark = np.zeros(n, dtype=bool)
        mark[idx] = True
        frontier = idx
        for _ in range(rings):
            nb = csr_neighbours(indptr, indices, frontier)
            frontier = nb[~mark[nb]]
            mark[frontier] = True
        return np.flatnonzero(mark)
    return expand

