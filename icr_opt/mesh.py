"""Closed triangle meshes as 3D links (see ``docs/three_d.md``).

Conventions
-----------
* A link is a closed (watertight), consistently oriented triangle mesh:
  ``vertices`` ``(V, 3)`` and ``faces`` ``(F, 3)`` of 0-based vertex indices.
* Contacts are mesh **vertices**, indexed in the file's own vertex order:
  vertices are never merged, dropped or reordered (STL, which has no shared
  vertex list, is the one exception: its corners are merged by exact
  position, numbered in order of first appearance).
* ``normals`` ``(V, 3)`` are unit vertex normals pointing **into** the link:
  the area-weighted sum of the normals of the faces around the vertex,
  oriented by the sign of the mesh's signed volume, so a mesh whose faces
  are wound inward (negative signed volume, common for scans) still gets
  inward normals.
* Neighbours (for region growth) are the mesh edges, as a CSR adjacency
  ``(indptr (V + 1,), indices)``.

Only :func:`mesh_from_file` and :func:`mesh_from_primitive` need trimesh (the
``mesh`` extra); an inline mesh (vertices and faces) needs numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .surface import grow_component
from .tolerance import AXIS_PARALLEL_TOL, MAX_MAGNITUDE, MESH_DEGENERATE_RTOL, MESH_VOLUME_RTOL, TINY

__all__ = [
    "MAX_SUBDIVISIONS",
    "MAX_VERTICES",
    "PRIMITIVES",
    "MeshLink",
    "mesh_from_file",
    "mesh_from_primitive",
    "mesh_link",
    "subdivide",
]

#: Primitive solids made by ``trimesh.creation`` (JSON keys of a link).
PRIMITIVES = ("box", "cylinder", "sphere", "capsule")

#: Largest number of midpoint subdivisions a link may ask for.
MAX_SUBDIVISIONS = 7

#: Largest number of vertices of one link.
MAX_VERTICES = 2_000_000


@dataclass(frozen=True, eq=False)
class MeshLink:
    """One rigid 3D link: a closed triangle mesh with inward unit vertex normals.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3)
        In the file's order (contact indices refer to these rows).
    faces : ndarray of int, shape (F, 3)
        As given (orientation may be outward or inward).
    normals : ndarray, shape (V, 3)
        Unit, pointing into the link.
    indptr, indices : ndarray of int
        CSR adjacency along mesh edges: the neighbours of vertex ``j`` are
        ``indices[indptr[j]:indptr[j + 1]]`` (sorted).
    volume : float
        Enclosed volume (> 0, whatever the winding).
    centroid : ndarray, shape (3,)
        Centre of the enclosed volume.
    inward_wound : bool
        True when the faces are wound inward (negative signed volume).
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    volume: float
    centroid: np.ndarray
    inward_wound: bool = False

    @property
    def size(self) -> int:
        """Number of vertices ``V`` (the candidate contact points)."""
        return int(self.vertices.shape[0])

    @property
    def points(self) -> np.ndarray:
        """The vertices (the name shared with 2D links), shape (V, 3)."""
        return self.vertices

    @property
    def vertex_areas(self) -> np.ndarray:
        """Each vertex's share of the surface: a third of the area of every face around it; shape (V,).

        Sums to the mesh's surface area (computed once, read-only).
        """
        A = self.__dict__.get("_vertex_areas")
        if A is None:
            T = self.vertices[self.faces]
            area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
            A = np.bincount(self.faces.ravel(), weights=np.repeat(area / 3.0, 3), minlength=self.size)
            A.setflags(write=False)
            object.__setattr__(self, "_vertex_areas", A)
        return A

    @property
    def sample_measures(self) -> np.ndarray:
        """:attr:`vertex_areas` (the name shared with contours, :class:`icr_opt.surface.Surface`)."""
        return self.vertex_areas

    def neighbours(self, j: int) -> np.ndarray:
        """Vertices sharing a mesh edge with vertex ``j``."""
        return self.indices[self.indptr[j]:self.indptr[j + 1]]

    def grow(self, start: int, qualify, reach: np.ndarray | None = None, *, whole: bool = False) -> tuple:
        """The connected qualifying (and reachable) vertices containing ``start``: ``(sorted indices, -1, -1)``.

        Breadth first on the mesh graph (:func:`icr_opt.surface.grow_component`),
        each ring qualified in one call; ``whole``: every vertex qualified at once first.
        """
        ok = np.ones(self.size, dtype=bool) if reach is None else reach
        if whole:
            ok = ok & np.asarray(qualify(np.arange(self.size)), dtype=bool)
            return grow_component(self, ok, start, lambda js: np.ones(len(js), dtype=bool)), -1, -1
        return grow_component(self, ok, start, qualify), -1, -1

    @property
    def edges(self) -> np.ndarray:
        """Undirected mesh edges ``(E, 2)`` with ``edges[:, 0] < edges[:, 1]``."""
        rows = np.repeat(np.arange(self.size), np.diff(self.indptr))
        keep = rows < self.indices
        return np.stack([rows[keep], self.indices[keep]], axis=1)

    def nearest_index(self, point: Sequence[float]) -> tuple[int, float]:
        """Index of the vertex nearest to ``point`` ``(3,)`` and its distance."""
        d = np.linalg.norm(self.vertices - np.asarray(point, dtype=float), axis=1)
        j = int(np.argmin(d))
        return j, float(d[j])

    def transformed(self, rotation: np.ndarray, translation: np.ndarray, scale: float = 1.0) -> MeshLink:
        """The link after ``x -> scale · R x + t`` (``R`` a rotation; normals rotate)."""
        R = np.asarray(rotation, dtype=float)
        t = np.asarray(translation, dtype=float)
        return MeshLink(scale * self.vertices @ R.T + t, self.faces, self.normals @ R.T, self.indptr, self.indices,
                        self.volume * scale ** 3, scale * R @ self.centroid + t, self.inward_wound)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Which ``points`` ``(P, 3)`` lie inside the closed mesh; shape (P,) bool.

        Decided by the generalized winding number (the sum of the faces'
        signed solid angles, van Oosterom–Strackee): ``|w| > 1/2`` is inside,
        for either winding.  Vectorized over faces; points are processed in
        chunks, after a bounding-box prefilter.
        """
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros(P.shape[0], dtype=bool)
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        cand = np.flatnonzero(np.all((P >= lo) & (P <= hi), axis=1))
        if cand.size == 0:
            return out
        T = self.vertices[self.faces]  # (F, 3, 3)
        chunk = max(1, int(4_000_000 // max(self.faces.shape[0], 1)))
        for s in range(0, cand.size, chunk):
            rows = cand[s:s + chunk]
            A = T[None, :, 0, :] - P[rows, None, :]
            B = T[None, :, 1, :] - P[rows, None, :]
            C = T[None, :, 2, :] - P[rows, None, :]
            a, b, c = (np.linalg.norm(X, axis=2) for X in (A, B, C))
            det = np.einsum("pfi,pfi->pf", A, np.cross(B, C))
            den = (a * b * c + np.einsum("pfi,pfi->pf", A, B) * c + np.einsum("pfi,pfi->pf", B, C) * a
                   + np.einsum("pfi,pfi->pf", C, A) * b)
            w = np.sum(np.arctan2(det, den), axis=1) / (2 * np.pi)
            out[rows] = np.abs(w) > 0.5
        return out

    def surface_distance(self, points: np.ndarray) -> np.ndarray:
        """Euclidean distance from each point ``(P, 3)`` to the nearest triangle; shape (P,)."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.empty(P.shape[0])
        T = self.vertices[self.faces]
        chunk = max(1, int(2_000_000 // max(self.faces.shape[0], 1)))
        for s in range(0, P.shape[0], chunk):
            out[s:s + chunk] = np.min(_point_triangle_distance(P[s:s + chunk], T), axis=1)
        return out


def _point_triangle_distance(P: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Distances ``(p, F)`` from points ``(p, 3)`` to triangles ``(F, 3, 3)``.

    The nearest point of a triangle is inside it (the plane distance) or on
    one of its edges; both are evaluated and the valid minimum kept.
    """
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    X = P[:, None, :] - a[None, :, :]                         # (p, F, 3)
    h = np.einsum("pfi,fi->pf", X, n)
    proj = P[:, None, :] - h[:, :, None] * n[None, :, :]     # projection on each plane
    inside = np.ones(h.shape, dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("pfi,fi->pf", np.cross(v - u, proj - u[None]), n) >= 0
    best = np.where(inside, np.abs(h), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        e = v - u
        t = np.clip(np.einsum("pfi,fi->pf", P[:, None, :] - u[None], e) / np.einsum("fi,fi->f", e, e), 0.0, 1.0)
        q = u[None] + t[:, :, None] * e[None]
        best = np.minimum(best, np.linalg.norm(P[:, None, :] - q, axis=2))
    return best


def _field(where: str | None, name: str) -> str | None:
    return None if where is None else f"{where}.{name}"


def mesh_link(vertices, faces, field_name: str | None = None, source: str | None = None) -> MeshLink:
    """A :class:`MeshLink` from explicit vertices ``(V, 3)`` and faces ``(F, 3)``.

    Checks: finite coordinates, face indices naming existing vertices, no
    degenerate (zero-area) face, no vertex outside every face, a closed
    (watertight) surface with consistently oriented faces, non-zero volume.
    Each failure is one :class:`~icr_opt.errors.InputError` naming ``source``
    and ``field_name``.
    """
    vf, ff = _field(field_name, "vertices"), _field(field_name, "faces")
    try:
        V = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise InputError("mesh vertices must be numbers", source, vf) from None
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] < 4:
        raise InputError(f"mesh vertices must have shape (V, 3) with V ≥ 4, got {V.shape}", source, vf)
    if V.shape[0] > MAX_VERTICES:
        raise InputError(f"{V.shape[0]} vertices is above the limit {MAX_VERTICES}", source, vf)
    if not np.all(np.isfinite(V)):
        raise InputError("mesh vertices contain NaN or infinity", source, vf)
    if np.max(np.abs(V)) > MAX_MAGNITUDE:
        raise InputError(f"mesh vertices must be at most {MAX_MAGNITUDE:g} in magnitude", source, vf)
    try:
        Fa = np.asarray(faces)
    except (TypeError, ValueError):
        raise InputError("mesh faces must be integer triples", source, ff) from None
    if Fa.ndim != 2 or Fa.shape[1] != 3 or Fa.shape[0] < 4:
        raise InputError(f"mesh faces must have shape (F, 3) with F ≥ 4, got {Fa.shape}", source, ff)
    if Fa.dtype.kind == "f" and np.all(np.isfinite(Fa)) and np.all(Fa == np.round(Fa)):
        Fa = Fa.astype(np.int64)
    if Fa.dtype.kind not in "iu":
        raise InputError("mesh faces must be integer vertex indices", source, ff)
    F = Fa.astype(np.int64)
    nV = V.shape[0]
    bad = np.flatnonzero(np.any((F < 0) | (F >= nV), axis=1))
    if bad.size:
        f = int(bad[0])
        raise InputError(f"face {f} indexes a missing vertex ({F[f].tolist()}; the mesh has vertices 0..{nV - 1})",
                         source, ff)
    if np.any((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])):
        f = int(np.flatnonzero((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2]))[0])
        raise InputError(f"face {f} is degenerate (repeats a vertex: {F[f].tolist()})", source, ff)
    T = V[F]
    cross = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])  # (F, 3): 2·area·unit normal (right-hand winding)
    size = float(np.max(np.ptp(V, axis=0)))
    dbl_area = np.linalg.norm(cross, axis=1)
    flat = np.flatnonzero(dbl_area <= MESH_DEGENERATE_RTOL * size * size)
    if flat.size:
        raise InputError(f"face {int(flat[0])} is degenerate (zero area)", source, ff)
    used = np.zeros(nV, dtype=bool)
    used[F.ravel()] = True
    if not used.all():
        raise InputError(f"vertex {int(np.flatnonzero(~used)[0])} belongs to no face (it would have no normal)",
                         source, vf)
    # Watertight and consistently oriented: every directed edge appears once and
    # its reverse once (so each undirected edge is shared by exactly two faces
    # that traverse it in opposite directions).
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], axis=0)
    key = directed[:, 0] * nV + directed[:, 1]  # integer keys: one sort of (3F,) ints, no row-wise unique
    rkey = directed[:, 1] * nV + directed[:, 0]
    sorted_keys = np.sort(key)
    twice = np.flatnonzero(sorted_keys[1:] == sorted_keys[:-1])
    if twice.size:
        e = sorted_keys[twice[0]]
        raise InputError(f"the mesh is not a closed, consistently oriented surface: edge ({e // nV}, {e % nV}) is "
                         "traversed twice in the same direction (flipped faces or a non-manifold edge)", source, ff)
    if not np.array_equal(np.sort(rkey), sorted_keys):  # some edge has no reverse: name the first, in face order
        at = np.minimum(np.searchsorted(sorted_keys, rkey), sorted_keys.size - 1)
        e = int(np.flatnonzero(sorted_keys[at] != rkey)[0])
        a, b = directed[e]
        raise InputError(f"the mesh is not watertight: edge ({a}, {b}) borders only one face", source, ff)
    # Signed volume by the divergence theorem (sum of signed tetrahedra from the origin, shifted for accuracy).
    c0 = V.mean(axis=0)
    Tc = T - c0
    tet = np.einsum("fi,fi->f", Tc[:, 0], np.cross(Tc[:, 1], Tc[:, 2])) / 6.0
    signed = float(tet.sum())
    if not abs(signed) > MESH_VOLUME_RTOL * size ** 3:
        raise InputError("the mesh encloses no volume (degenerate)", source, vf)
    centroid = c0 + (tet[:, None] * Tc.sum(axis=1) / 4.0).sum(axis=0) / signed
    sign = -1.0 if signed > 0 else 1.0  # outward-wound faces: inward = −(right-hand normal)
    # the face normals summed at their vertices, corner 0 of every face, then 1, then 2 (bincount adds in input order)
    corners = F.T.ravel()
    acc = np.stack([np.bincount(corners, weights=np.tile(cross[:, k], 3), minlength=nV) for k in range(3)], axis=1)
    length = np.linalg.norm(acc, axis=1)
    zero = np.flatnonzero(~(length > TINY))
    if zero.size:
        raise InputError(f"vertex {int(zero[0])} has no normal (its face normals cancel)", source, vf)
    normals = sign * acc / length[:, None]
    # Adjacency along undirected edges: on a closed surface every edge is traversed once each way, so the
    # sorted directed keys list each vertex's neighbours, by vertex, in increasing order.
    indptr = np.zeros(nV + 1, dtype=np.int64)
    indptr[1:] = np.cumsum(np.bincount(sorted_keys // nV, minlength=nV))
    return MeshLink(V, F, normals, indptr, (sorted_keys % nV).astype(np.int64), abs(signed), centroid, signed < 0)


def _trimesh():
    try:
        import trimesh
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise InputError(f"3D meshes from files and primitives need trimesh ({exc}); install with: "
                         'pip install "icr_opt[mesh]" (from a clone of the repository: pip install ".[mesh]")') from None
    return trimesh


def mesh_from_file(path: str, field_name: str | None = None, source: str | None = None) -> MeshLink:
    """Read an OBJ, STL or PLY file through trimesh (vertices in the file's order, see module docstring)."""
    return mesh_link(*mesh_arrays_from_file(path, field_name, source), field_name, source)


def mesh_arrays_from_file(path: str, field_name: str | None = None,
                          source: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The vertices ``(V, 3)`` and faces ``(F, 3)`` :func:`mesh_from_file` reads (not checked yet)."""
    trimesh = _trimesh()
    import os

    if not os.path.isfile(path):
        raise InputError(f"mesh file {path!r} does not exist", source, field_name)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".obj", ".stl", ".ply"):
        raise InputError(f"mesh file {path!r}: unsupported format {ext or '(none)'} (use .obj, .stl or .ply)",
                         source, field_name)
    try:
        kwargs = {"maintain_order": True} if ext == ".obj" else {}
        m = trimesh.load(path, process=False, force="mesh", **kwargs)
        V = np.asarray(m.vertices, dtype=float)
        F = np.asarray(m.faces, dtype=np.int64)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds on a bad file
        raise InputError(f"cannot read mesh file {path!r}: {type(exc).__name__}: {exc}".splitlines()[0],
                         source, field_name) from None
    if V.ndim != 2 or V.shape[0] == 0 or F.ndim != 2 or F.shape[0] == 0:
        raise InputError(f"cannot read mesh file {path!r}: no triangles found", source, field_name)
    if ext == ".stl":
        V, F = _merge_by_position(V, F)
    return V, F


def _merge_by_position(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge exactly coincident vertices, numbered by first appearance (STL corners)."""
    _, first, inverse = np.unique(V, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(first, kind="stable")       # unique rows by first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return V[np.sort(first)], rank[inverse][F]


def _vector(value, n: int, what: str, where: str | None, source: str | None) -> np.ndarray:
    if (not isinstance(value, (list, tuple)) or len(value) != n
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)):
        raise InputError(f"{what} must be a list of {n} numbers, got {value!r}"[:120], source, where)
    v = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > MAX_MAGNITUDE:
        raise InputError(f"{what} must be finite numbers", source, where)
    return v


def _positive(value, what: str, where: str | None, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise InputError(f"{what} must be a finite number > 0, got {value!r}", source, where)
    if value > MAX_MAGNITUDE:
        raise InputError(f"{what} must be at most {MAX_MAGNITUDE:g}", source, where)
    return float(value)


def _count(value, what: str, low: int, high: int, where: str | None, source: str | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise InputError(f"{what} must be an integer in {low}..{high}, got {value!r}", source, where)
    return int(value)


def rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix ``(3, 3)`` taking ``e_z`` to the unit vector along ``axis`` (≠ 0)."""
    a = axis / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ a)
    if c > 1 - AXIS_PARALLEL_TOL:
        return np.eye(3)
    if c < -1 + AXIS_PARALLEL_TOL:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, a)
    s = np.linalg.norm(v)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    return np.eye(3) + s * K + (1 - c) * K @ K


_PRIMITIVE_KEYS = {
    "box": ({"extents", "center"}, {"extents"}),
    "cylinder": ({"radius", "height", "sections", "center", "axis"}, {"radius", "height"}),
    "sphere": ({"radius", "center", "subdivisions"}, {"radius"}),
    "capsule": ({"radius", "height", "count", "center", "axis"}, {"radius", "height"}),
}


def mesh_from_primitive(kind: str, spec, field_name: str | None = None, source: str | None = None) -> MeshLink:
    """A primitive solid made by ``trimesh.creation``.

    ``box``: ``extents [a, b, c]``, ``center``.  ``cylinder``: ``radius``,
    ``height``, ``sections`` (default 32), ``center``, ``axis`` (default
    ``[0, 0, 1]``).  ``sphere``: ``radius``, ``center``, ``subdivisions``
    (icosphere level, default 2).  ``capsule``: ``radius``, ``height`` (of the
    cylindrical part), ``count`` (default 16), ``center``, ``axis``.
    """
    where = field_name if field_name is not None else kind
    if kind not in _PRIMITIVE_KEYS:
        raise InputError(f"unknown primitive {kind!r} (one of {', '.join(PRIMITIVES)})", source, where)
    if not isinstance(spec, dict):
        raise InputError("must be a JSON object", source, where)
    allowed, required = _PRIMITIVE_KEYS[kind]
    missing = sorted(required - spec.keys())
    if missing:
        raise InputError(f"missing field {missing[0]!r}", source, where)
    extra = sorted(set(spec) - allowed)
    if extra:
        raise InputError(f"unknown field {extra[0]!r} (allowed: {', '.join(sorted(allowed))})", source, where)
    trimesh = _trimesh()
    center = _vector(spec.get("center", [0.0, 0.0, 0.0]), 3, "center", f"{where}.center", source)
    T = np.eye(4)
    if "axis" in spec:
        axis = _vector(spec["axis"], 3, "axis", f"{where}.axis", source)
        if not np.linalg.norm(axis) > 0:
            raise InputError("axis must not be zero", source, f"{where}.axis")
        T[:3, :3] = rotation_z_to(axis)
    T[:3, 3] = center
    if kind == "box":
        ext = _vector(spec["extents"], 3, "extents", f"{where}.extents", source)
        if np.any(ext <= 0):
            raise InputError(f"extents must be positive, got {ext.tolist()}", source, f"{where}.extents")
        m = trimesh.creation.box(extents=ext, transform=T)
    elif kind == "cylinder":
        r = _positive(spec["radius"], "radius", f"{where}.radius", source)
        h = _positive(spec["height"], "height", f"{where}.height", source)
        sec = _count(spec.get("sections", 32), "sections", 3, 100_000, f"{where}.sections", source)
        m = trimesh.creation.cylinder(radius=r, height=h, sections=sec, transform=T)
    elif kind == "sphere":
        r = _positive(spec["radius"], "radius", f"{where}.radius", source)
        sub = _count(spec.get("subdivisions", 2), "subdivisions", 0, MAX_SUBDIVISIONS, f"{where}.subdivisions", source)
        m = trimesh.creation.icosphere(subdivisions=sub, radius=r)
        m.apply_transform(T)
    else:
        r = _positive(spec["radius"], "radius", f"{where}.radius", source)
        h = _positive(spec["height"], "height", f"{where}.height", source)
        cnt = _count(spec.get("count", 16), "count", 4, 10_000, f"{where}.count", source)
        m = trimesh.creation.capsule(height=h, radius=r, count=[cnt, cnt], transform=T)
    return mesh_link(np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64), where, source)


def subdivide(link: MeshLink, times: int, field_name: str | None = None, source: str | None = None) -> MeshLink:
    """Split every triangle into four, ``times`` times (midpoint subdivision, no smoothing).

    The original vertices keep their indices; the new edge midpoints follow.
    The surface (and its volume) is unchanged.
    """
    V, F = link.vertices, link.faces
    for _ in range(int(times)):
        if 4 * F.shape[0] > 4 * MAX_VERTICES:
            raise InputError(f"subdividing gives more than {MAX_VERTICES} vertices", source, field_name)
        edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], axis=0), axis=1)
        und, inv = np.unique(edges, axis=0, return_inverse=True)
        inv = inv.ravel()
        mid = V.shape[0] + inv.reshape(3, -1).T  # (F, 3): midpoints of edges 01, 12, 20
        V = np.concatenate([V, 0.5 * (V[und[:, 0]] + V[und[:, 1]])], axis=0)
        a, b, c = F[:, 0], F[:, 1], F[:, 2]
        m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
        F = np.concatenate([np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                            np.stack([m20, m12, c], 1), np.stack([m01, m12, m20], 1)], axis=0)
    return mesh_link(V, F, field_name, source)
