"""Contacts anywhere on a mesh surface: evenly spaced surface samples (see ``docs/urdf.md``).

A mesh link's candidate contacts are its vertices by default.  With
``surface_samples`` N, they are instead about N points spread evenly over
its surface, each with the inward unit normal of the face it lies on.

Conventions
-----------
* **Where the samples are.**  With ``A`` the surface area, the spacing is
  ``h = sqrt(2 A / (√3 N))`` (the edge of a hexagonal lattice whose cells,
  of area ``√3 h² / 2``, tile the area ``A`` N times).  Every triangle takes
  the points of the hexagonal lattice of *its plane* that lie inside it;
  the lattice of a plane with outward unit normal ``n`` and offset
  ``d = n·x`` is spanned by the fixed tangent frame ``t₁, t₂`` of ``n``
  (:func:`icr_opt.wrench3d.tangent_frames`) from the world origin's
  projection ``d n``, shifted by a fixed function ``(a₁, a₂)`` of the
  plane (:func:`_plane_offsets`)::

      x(i, j) = d n + h (i + a₁ + (j + a₂)/2) t₁ + h (√3/2) (j + a₂) t₂      (i, j integers)

  Coplanar triangles share one lattice, so the samples of a flat face do
  not depend on how it is triangulated (a box as 12 triangles or
  subdivided has the same samples on its faces, and the same Q for the
  same grasp).  Samples are sorted by position (x, then y, then z), so
  their indices do not depend on the face order either.  The count is
  about N, not exactly N; each sample stands for ``A / count`` of area.
  No random numbers: the pattern is fixed (a seed would be this anchor).
* **Neighbours** (for region growth): two samples are joined when they are
  closer than ``LINK_RADIUS · h`` and their normals differ by less than
  ``FOLD_ANGLE`` (120°).  Within a flat face that joins the lattice
  neighbours; across an edge of the mesh it joins the samples on both
  sides of the fold; the two sides of a wall thinner than the radius have
  opposite normals and are not joined (no step through the interior).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .mesh import MeshLink
from .tolerance import SAMPLE_MERGE_RTOL

__all__ = ["FOLD_ANGLE", "LINK_RADIUS", "MAX_SURFACE_SAMPLES", "SampledLink", "sample_surface",
           "with_surface_samples"]

#: Samples closer than this many spacings ``h`` are neighbours (a lattice point's 18 nearest, and the
#: samples across a fold, whose gap is below ``2 h``).
LINK_RADIUS = 2.2

#: Samples whose normals differ by this angle (radians) or more are never neighbours.
FOLD_ANGLE = 2 * np.pi / 3

#: Largest sample count a link may ask for.
MAX_SURFACE_SAMPLES = 1_000_000


@dataclass(frozen=True, eq=False)
class SampledLink(MeshLink):
    """A mesh link whose candidate contacts are surface samples, not its vertices.

    ``vertices`` ``(N, 3)`` and ``normals`` ``(N, 3)`` are the samples and
    their inward face normals, ``indptr``/``indices`` the sample neighbour
    graph (module docstring); ``faces`` is empty.  ``surface`` is the mesh
    itself (drawing, inside tests, distances); ``sample_faces`` ``(N,)`` the
    face of ``surface`` each sample lies on; ``spacing`` the lattice edge ``h``.
    """

    surface: MeshLink | None = None
    sample_faces: np.ndarray | None = None
    spacing: float = 0.0

    @property
    def vertex_areas(self) -> np.ndarray:
        """Each sample's share of the surface area (equal shares), shape (N,); computed once, read-only."""
        A = self.__dict__.get("_sample_areas")
        if A is None:
            A = np.full(self.size, float(self.surface.vertex_areas.sum()) / self.size)
            A.setflags(write=False)
            object.__setattr__(self, "_sample_areas", A)
        return A

    def contains(self, points: np.ndarray) -> np.ndarray:
        return self.surface.contains(points)

    def surface_distance(self, points: np.ndarray) -> np.ndarray:
        return self.surface.surface_distance(points)

    def transformed(self, rotation: np.ndarray, translation: np.ndarray, scale: float = 1.0) -> SampledLink:
        R = np.asarray(rotation, dtype=float)
        t = np.asarray(translation, dtype=float)
        return SampledLink(scale * self.vertices @ R.T + t, self.faces, self.normals @ R.T, self.indptr,
                           self.indices, self.volume * scale ** 3, scale * R @ self.centroid + t, self.inward_wound,
                           self.surface.transformed(R, t, scale), self.sample_faces, scale * self.spacing)


def _plane_offsets(n: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The lattice shift ``(a₁, a₂)`` in ``[0, 1)²`` (in spacings) of each plane ``(n (F, 3), d (F,))``; shape (F, 2).

    A fixed function of the plane alone (so coplanar faces share it), and
    one that changes quickly from plane to plane: on a finely curved mesh
    the lattice points of neighbouring faces are uncorrelated, so each face
    holds on average its area over the cell area (without the shift every
    face of a sphere about the origin would hold its plane's lattice origin).
    """
    g = np.array([[0.7548776662, 0.5698402910, 0.3247179572], [0.4142135624, 0.7320508076, 0.2360679775]])
    s = 1009.0 * (n @ g.T) + np.outer(d, [0.6180339887, 0.3819660113])
    return s - np.floor(s)


def _lattice_candidates(P: np.ndarray, h: float):
    """Lattice indices inside each triangle's bounding box in its plane's ``(u, v)`` coordinates.

    ``P`` ``(F, 3, 2)``: the corners' coordinates.  Returns ``(face, i, j)`` int arrays.
    """
    row = h * np.sqrt(3.0) / 2
    j0 = np.ceil(P[:, :, 1].min(axis=1) / row).astype(np.int64)
    j1 = np.floor(P[:, :, 1].max(axis=1) / row).astype(np.int64)
    nj = np.maximum(j1 - j0 + 1, 0)
    face = np.repeat(np.arange(P.shape[0]), nj)
    start = np.repeat(np.cumsum(nj) - nj, nj)
    j = j0[face] + (np.arange(face.size) - start)
    # each row j: the i with u = h (i + j/2) inside the triangle's u range
    u0, u1 = P[face, :, 0].min(axis=1), P[face, :, 0].max(axis=1)
    i0 = np.ceil(u0 / h - j / 2).astype(np.int64)
    i1 = np.floor(u1 / h - j / 2).astype(np.int64)
    ni = np.maximum(i1 - i0 + 1, 0)
    rows = np.repeat(np.arange(face.size), ni)
    start = np.repeat(np.cumsum(ni) - ni, ni)
    i = i0[rows] + (np.arange(rows.size) - start)
    return face[rows], i, j[rows]


def sample_surface(link: MeshLink, n: int, field_name: str | None = None, source: str | None = None) -> SampledLink:
    """About ``n`` evenly spaced samples on ``link``'s surface (module docstring), as a :class:`SampledLink`."""
    from scipy.spatial import cKDTree

    from .wrench3d import tangent_frames

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 4 <= n <= MAX_SURFACE_SAMPLES:
        raise InputError(f"surface_samples must be an integer in 4..{MAX_SURFACE_SAMPLES}, got {n!r}", source,
                         field_name)
    mesh = link.surface if isinstance(link, SampledLink) else link
    V, F = mesh.vertices, mesh.faces
    T = V[F]                                                   # (F, 3, 3)
    cross = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    dbl = np.linalg.norm(cross, axis=1)
    outward = (-1.0 if mesh.inward_wound else 1.0) * cross / dbl[:, None]
    h = float(np.sqrt(2.0 * (0.5 * dbl.sum()) / (np.sqrt(3.0) * int(n))))
    t1, t2 = tangent_frames(outward)
    d = np.einsum("fi,fi->f", outward, T[:, 0])
    a = _plane_offsets(outward, d / h)
    # the shift in lattice coordinates: uniform over one cell when (a₁, a₂) is uniform over [0, 1)²
    anchor = d[:, None] * outward + h * ((a[:, :1] + a[:, 1:] / 2) * t1 + (np.sqrt(3.0) / 2 * a[:, 1:]) * t2)
    rel = T - anchor[:, None, :]
    P = np.stack([np.einsum("fki,fi->fk", rel, t1), np.einsum("fki,fi->fk", rel, t2)], axis=2)  # (F, 3, 2)
    face, i, j = _lattice_candidates(P, h)
    uv = np.stack([h * (i + j / 2), h * np.sqrt(3.0) / 2 * j], axis=1)
    # barycentric coordinates of each candidate in its triangle (u, v)
    a, b, c = P[face, 0], P[face, 1], P[face, 2]
    e1, e2, q = b - a, c - a, uv - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    s = (q[:, 0] * e2[:, 1] - q[:, 1] * e2[:, 0]) / det
    t = (e1[:, 0] * q[:, 1] - e1[:, 1] * q[:, 0]) / det
    keep = (s >= -SAMPLE_MERGE_RTOL) & (t >= -SAMPLE_MERGE_RTOL) & (s + t <= 1 + SAMPLE_MERGE_RTOL)
    face, uv = face[keep], uv[keep]
    X = anchor[face] + uv[:, :1] * t1[face] + uv[:, 1:] * t2[face]
    # one sample per point found by several coplanar triangles (a shared edge or corner)
    tree = cKDTree(X)
    dup = tree.query_pairs(SAMPLE_MERGE_RTOL * h, output_type="ndarray")
    drop = np.zeros(X.shape[0], dtype=bool)
    drop[np.maximum(dup[:, 0], dup[:, 1])] = True
    X, face = X[~drop], face[~drop]
    if X.shape[0] < 4:
        raise InputError(f"surface_samples {n} gives only {X.shape[0]} samples on this mesh; ask for more", source,
                         field_name)
    key = np.round(X / (SAMPLE_MERGE_RTOL ** 0.5 * h))
    order = np.lexsort((key[:, 2], key[:, 1], key[:, 0]))
    X, face = X[order], face[order]
    normals = -outward[face]
    indptr, indices = _neighbours(X, normals, h)
    return SampledLink(X, np.zeros((0, 3), dtype=np.int64), normals, indptr, indices, mesh.volume, mesh.centroid,
                       mesh.inward_wound, mesh, face, h)


def _neighbours(X: np.ndarray, normals: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """CSR graph ``(indptr (N + 1,), indices)`` of the module docstring's neighbour rule."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(X).query_pairs(LINK_RADIUS * h, output_type="ndarray")
    ok = np.einsum("pi,pi->p", normals[pairs[:, 0]], normals[pairs[:, 1]]) > np.cos(FOLD_ANGLE)
    pairs = pairs[ok]
    both = np.concatenate([pairs, pairs[:, ::-1]], axis=0)
    both = both[np.lexsort((both[:, 1], both[:, 0]))]
    indptr = np.zeros(X.shape[0] + 1, dtype=np.int64)
    np.add.at(indptr, both[:, 0] + 1, 1)
    return np.cumsum(indptr), both[:, 1].astype(np.int64)


def with_surface_samples(obj, n: int, source: str | None = None):
    """``obj`` (an :class:`~icr_opt.object3d.Object3D`) with every link sampled by :func:`sample_surface`."""
    from .object3d import Object3D

    links = tuple(sample_surface(L, n, f"links[{k}].surface_samples", source) for k, L in enumerate(obj.links))
    return Object3D(links, obj.joints, obj.friction, obj.origin, obj.name, obj.default_contacts, obj.link_names,
                    obj.torsion)
