"""A lean numpy reimplementation of the steps of a 3D ICR call as the C++ ICR library (icrcpp) takes them.

The reference the 3D step benchmark (``bench_icr3d_steps.py``) compares the
toolkit with, step by step, because icrcpp itself (C++, Eigen, libqhullcpp,
libobj) cannot be built in the benchmark's environment.  Its steps, as its
sources describe them, written here in numpy with no checks, no options and
no generality (one rigid link, the primitive rule):

1. *OBJ loading* (its ``ObjectLoader``): the ``v`` and ``f`` lines, area-weighted
   vertex normals (here turned inward, the toolkit's convention), and each
   vertex's neighbours from the faces' edges.
2. *Per-vertex tables* (each finger's ``OWS``: a wrench cone at every contact
   point of the object, built when the grasp is initialised): the pyramid
   edges ``n + μ (cos θ_e t₁ + sin θ_e t₂)`` of every vertex and their wrenches
   ``[f, (p − origin) × f]``, in the toolkit's tangent frame (so the numbers
   are comparable).
3. *Search zones* (``SearchZones``): the convex hull of the grasp's primitive
   wrenches (Qhull, scipy's defaults), ``Q₀`` the smallest facet offset, and
   for each primitive that is a hull vertex the normals of its facets.
4. *Region growth* (``IndependentContactRegions::computeContactRegion``): a
   breadth-first search from the contact over the mesh graph; a vertex joins
   when, for every zone of its finger, one of its primitives satisfies all of
   the zone's rows (``a · w ≥ q``).  icrcpp visits vertex by vertex; the numpy
   form tests a whole ring of new neighbours at once.

Nothing here is part of the package; it is the benchmark's yardstick.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull


def load_obj(path: str) -> tuple:
    """(vertices (V, 3), faces (F, 3), inward unit normals (V, 3), CSR neighbours (indptr, indices))."""
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().split("\n")
    v = np.array(" ".join(t[2:] for t in lines if t.startswith("v ")).split(), dtype=float).reshape(-1, 3)
    f = np.array(" ".join(t[2:] for t in lines if t.startswith("f ")).replace("/", " ").split(),
                 dtype=np.int64).reshape(len([t for t in lines if t.startswith("f ")]), -1)[:, :3] - 1
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # 2 × area × outward normal (CCW faces)
    n = np.zeros_like(v)
    for c in range(3):
        np.add.at(n, f[:, c], fn)
    n /= -np.linalg.norm(n, axis=1)[:, None]  # inward
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.concatenate([e, e[:, ::-1]]), axis=0)  # both directions, sorted by source vertex
    indptr = np.searchsorted(e[:, 0], np.arange(v.shape[0] + 1))
    return v, f, n, (indptr, e[:, 1].copy())


def pyramid_table(vertices: np.ndarray, normals: np.ndarray, origin: np.ndarray, mu: float, edges: int) -> np.ndarray:
    """Every vertex's pyramid edge wrenches ``(V, E, 6)`` (``[f, (p − origin) × f]``, torque length 1)."""
    n = normals
    a = np.zeros_like(n)
    use_y = np.abs(n[:, 0]) >= 0.9
    a[~use_y, 0], a[use_y, 1] = 1.0, 1.0
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(n, t1)
    ang = 2 * np.pi * np.arange(edges) / edges
    f = n[:, None, :] + mu * (np.cos(ang)[None, :, None] * t1[:, None, :] + np.sin(ang)[None, :, None] * t2[:, None, :])
    r = (vertices - origin)[:, None, :]
    return np.concatenate([f, np.cross(np.broadcast_to(r, f.shape), f)], axis=2)


def search_zones(grasp_prims: np.ndarray, fraction: float) -> tuple:
    """(zones per contact: lists of (r, 6) normal arrays, q) of the grasp's primitives ``(k, E, 6)``."""
    k, E, d = grasp_prims.shape
    hull = ConvexHull(grasp_prims.reshape(-1, d))
    normals, offsets = hull.equations[:, :d], -hull.equations[:, d]
    q = fraction * float(offsets.min())
    zones: list = [[] for _ in range(k)]
    for p in np.unique(hull.simplices):
        facets = np.flatnonzero((hull.simplices == p).any(axis=1))
        zones[p // E].append(normals[facets])
    return zones, q


def grow(csr: tuple, table: np.ndarray, zones: list, q: float, start: int) -> np.ndarray:
    """The sorted vertices of the region grown from ``start`` (primitive rule)."""
    indptr, indices = csr
    A = np.concatenate(zones)
    starts = np.cumsum([0] + [z.shape[0] for z in zones])[:-1]
    seen = np.zeros(indptr.size - 1, dtype=bool)
    member = seen.copy()
    seen[start] = True
    ring = np.array([start])
    while ring.size:
        S = table[ring] @ A.T >= q                                      # (r, E, rows)
        ok = np.all(np.any(np.logical_and.reduceat(S, starts, axis=2), axis=1), axis=1)
        good = ring[ok]
        member[good] = True
        counts = indptr[good + 1] - indptr[good]
        first = np.repeat(indptr[good], counts)                        # each gathered slot's row start
        within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        nb = np.unique(indices[first + within])
        ring = nb[~seen[nb]]
        seen[ring] = True
    return np.flatnonzero(member)
