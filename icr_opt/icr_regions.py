"""Regions of an ICR result: the samples found for each contact (:class:`Region`).

:func:`make_region` builds one from the sample indices of a link's surface
and, on a closed contour, measures its arc length along the contour.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .model import ArticulatedObject

__all__ = ["Region", "make_region", "region_boundary"]


@dataclass(frozen=True, eq=False)
class Region:
    """The independent contact region of one contact.

    Attributes
    ----------
    link : int
    contact_index : int
        Boundary index of the grasp's contact.
    indices : ndarray of int
        Sorted boundary indices in the region (empty only for rule ``paper``
        when the contact itself fails).
    start, stop : int
        First and last index of the run in contour order (the run may wrap
        past index 0); ``-1`` when empty, and on a mesh (a patch has no ends).
    link_size : int
        Number of boundary samples on the link.
    arc_length : float
        Length of the contour from ``start`` to ``stop`` along the run (the
        perimeter when the region is the whole contour, 0 for one sample).
    end_points : ndarray, shape (e, 2)
        Coordinates of the samples ``ends`` (``e`` = 0, 1 or 2).
    redundant : bool or None
        True when the grasp without this contact is still force closure with
        quality ≥ the threshold ``q`` (that finger may be lifted), False when
        it is not; None when it was not checked (``compute_icrs`` without
        ``redundant=True``).
    """

    link: int
    contact_index: int
    indices: np.ndarray
    start: int
    stop: int
    link_size: int
    arc_length: float = 0.0
    end_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    redundant: bool | None = None

    def __repr__(self) -> str:
        span = f"{self.start}..{self.stop}" if self.size else "empty"
        return (f"Region(link={self.link}, contact_index={self.contact_index}, {self.size} samples {span},"
                f" arc_length={self.arc_length:.4g}{', redundant' if self.redundant else ''})")

    @property
    def size(self) -> int:
        """Number of samples in the region."""
        return int(self.indices.size)

    @property
    def ends(self) -> tuple:
        """The run's two end points (one if the run has one point, none if empty)."""
        if self.size == 0:
            return ()
        return (self.start,) if self.start == self.stop else (self.start, self.stop)

    def contains(self, index: int) -> bool:
        i = np.searchsorted(self.indices, index)
        return bool(i < self.indices.size and self.indices[i] == index)

    def to_dict(self) -> dict:
        """JSON form: the sorted ``indices``, the run's ``start``/``stop``, ``size``, ``arc_length``,
        ``end_points`` (``[[x, y], …]``) and ``redundant`` (:func:`icr_opt.io.region_to_dict`)."""
        from .io import region_to_dict

        return region_to_dict(self)


def make_region(obj: ArticulatedObject, link: int, contact_index: int, indices: np.ndarray, start: int,
                stop: int, redundant: bool | None = None) -> Region:
    """A :class:`Region` with its arc length and end-point coordinates measured on ``obj`` (0 and none for a
    region without ends: empty, or a mesh patch, ``start = stop = -1``).

    Returns
    -------
    Region
    """
    pts = obj.links[link].points
    m = pts.shape[0]
    size = int(np.asarray(indices).size)
    if size == 0 or start < 0:
        arc, ends = 0.0, np.zeros((0, 2))
    else:
        seg = _segment_lengths(obj, link)
        if size == m:
            arc = float(seg.sum())
        elif start + size <= m:  # no wrap: the same segments, summed in the same order
            arc = float(np.add.reduce(seg[start:start + size - 1]))
        else:
            arc = float(seg[(start + np.arange(size - 1)) % m].sum())
        ends = pts.take([start] if start == stop else [start, stop], axis=0)
    return Region(int(link), int(contact_index), np.asarray(indices, dtype=int), int(start), int(stop), m, arc, ends,
                  None if redundant is None else bool(redundant))


def _segment_lengths(obj: ArticulatedObject, link: int) -> np.ndarray:
    """Length of each contour segment ``j → j+1`` (cyclic) of ``link``, shape (m,); cached on the object."""
    cache = getattr(obj, "_cache", None)
    key = ("segment_lengths", int(link))
    seg = cache.get(key) if cache is not None else None
    if seg is None:
        pts = obj.links[link].points
        seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
        seg.setflags(write=False)
        if cache is not None:
            cache[key] = seg
    return seg


def region_boundary(obj, region: Region) -> list:
    """The samples of ``region`` that ``verify_icrs`` combines: on a contour the run's end points; on a mesh
    surface (a link with a neighbour graph) the vertices with a neighbour outside the region, or all of them
    when none has (a one-vertex region, a whole closed surface); indices sorted on a mesh."""
    L = obj.links[region.link]
    if not hasattr(L, "neighbours"):
        return list(region.ends)
    inside = np.zeros(L.size, dtype=bool)
    inside[region.indices] = True
    out = [int(j) for j in region.indices if not np.all(inside[L.neighbours(j)])]
    return out if out else region.indices.tolist()
