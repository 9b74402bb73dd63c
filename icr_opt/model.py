"""Articulated 2D objects: links, contours, joints and kinematics (docs/concepts.md §1).

Conventions
-----------
* Links are numbered from 0 (link 0 is the paper's ``L_1``).
* ``joints`` has shape ``(n + 1, 2)``: ``joints[0]`` is the base of link 0,
  ``joints[i]`` (0 < i < n) the revolute joint between link ``i - 1`` and
  link ``i``, ``joints[n]`` the free end of the last link.
* A link's boundary is an ordered closed contour: ``points`` ``(m, 2)`` with
  ``m ≥ 3`` and ``normals`` ``(m, 2)``, unit vectors pointing **into** the
  link.  Index ``j`` is followed by ``(j + 1) % m``.
* The kinematic description is a tree: ``parents[i]`` is the link that link
  ``i`` hangs from (``-1`` for the root, link 0, always; every other parent
  is an earlier link), ``joint_types[i]`` says whether that joint is
  revolute (about ``anchors[i]``) or prismatic (along the unit ``axes[i]``),
  and ``origin`` is the point about which the root's angle is measured.  For
  a serial chain given by ``joints``: ``origin = joints[0]`` and
  ``anchors = joints[:-1]``.  ``loops`` are extra revolute joints between
  two links that close kinematic loops.  The wrench map
  (:mod:`icr_opt.wrench`, model in docs/kinematics.md) uses only these.
* ``friction`` may be 0: frictionless contacts.
* A rigid object (one link) may be built without joints: the torque
  reference point (``origin``) is then the link's area centroid.
* Reachability (docs/concepts.md §8): :meth:`ArticulatedObject.reachable`
  is the mask of boundary samples not buried inside another link.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .checks import nonnegative_friction, positive_number
from .errors import InputError
from .kinematics import loop_null_space
from .surface import cyclic_run, grow_run, masked
from .tolerance import DEGENERATE_LENGTH, ELLIPSE_MIN_RATIO, MAX_MAGNITUDE, NORMAL_UNIT_TOL, SPACING_RTOL

__all__ = [
    "Link",
    "ArticulatedObject",
    "link_from_points",
    "link_from_polygon",
    "link_from_ellipse",
    "serial_object",
    "tree_object",
    "positive_number",
    "nonnegative_friction",
    "area_centroid",
    "LoopJoint",
    "JOINT_TYPES",
]


def _as_array(value, shape_tail: tuple[int, ...], what: str, field_name: str | None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be numbers", field=field_name) from None
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        want = "(N, " + ", ".join(str(s) for s in shape_tail) + ")"
        raise InputError(f"{what} must have shape {want}, got {arr.shape}", field=field_name)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} contains NaN or infinity", field=field_name)
    if arr.size and np.max(np.abs(arr)) > MAX_MAGNITUDE:
        raise InputError(f"{what} must be at most {MAX_MAGNITUDE:g} in magnitude", field=field_name)
    return arr


def _unit_rows(v: np.ndarray, what: str, field_name: str | None) -> np.ndarray:
    """Rows of ``v`` scaled to unit length without overflow or underflow; refuses zero rows."""
    big = np.max(np.abs(v), axis=1)
    if np.any(~(big > 0)):
        raise InputError(f"{what} {int(np.flatnonzero(~(big > 0))[0])} has zero length", field=field_name)
    w = v / big[:, None]
    return w / np.linalg.norm(w, axis=1)[:, None]


def _signed_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def area_centroid(points) -> np.ndarray:
    """Centroid of the region enclosed by the closed polygon ``points`` ``(m, 2)``; shape (2,).

    The centroid of the enclosed area (shoelace formula), not the mean of the
    samples, so it does not depend on how densely the contour is sampled.
    Coordinates are taken relative to the first point to avoid cancellation.
    """
    pts = np.asarray(points, dtype=float)
    o = pts[0]
    p = pts - o
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    a = cross.sum()
    if a == 0.0:
        raise InputError("the contour encloses no area, so it has no area centroid")
    return o + ((p + q) * cross[:, None]).sum(axis=0) / (3.0 * a)


def _check_simple_polygon(verts: np.ndarray, field_name: str | None) -> None:
    """InputError when the polygon's edges cross or touch each other (not a simple polygon)."""
    import shapely

    ring = shapely.LinearRing(verts)
    if not ring.is_simple:
        raise InputError("the polygon's edges cross each other (a link must be a simple polygon)", field=field_name)


@dataclass(frozen=True, eq=False)
class Link:
    """One rigid link: a closed contour of boundary samples with inward unit normals.

    Attributes
    ----------
    points : ndarray, shape (m, 2)
    normals : ndarray, shape (m, 2)
        Unit, pointing into the link.
    """

    points: np.ndarray
    normals: np.ndarray

    def __repr__(self) -> str:
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        return (f"Link({self.size} samples, x {lo[0]:.4g}..{hi[0]:.4g}, y {lo[1]:.4g}..{hi[1]:.4g})")

    @property
    def size(self) -> int:
        """Number of boundary samples ``m``."""
        return int(self.points.shape[0])

    def nearest_index(self, point: Sequence[float]) -> tuple[int, float]:
        """Index of the boundary sample nearest to ``point`` and its distance."""
        d = np.linalg.norm(self.points - np.asarray(point, dtype=float), axis=1)
        j = int(np.argmin(d))
        return j, float(d[j])

    @property
    def sample_measures(self) -> np.ndarray:
        """Each sample's share of the contour's length: half of its two adjacent segments; shape (m,)."""
        seg = np.linalg.norm(np.roll(self.points, -1, axis=0) - self.points, axis=1)  # j -> j + 1
        return 0.5 * (seg + np.roll(seg, 1))

    def neighbours(self, j: int) -> np.ndarray:
        """The two samples next to ``j`` along the closed contour (one when ``m = 2``, none when ``m = 1``)."""
        m = self.size
        return np.unique(np.array([(j - 1) % m, (j + 1) % m])) if m > 1 else np.zeros(0, dtype=int)

    def grow(self, start: int, qualify, reach: np.ndarray | None = None, *, whole: bool = False) -> tuple:
        """The run of qualifying (and reachable) samples containing ``start``: ``(sorted indices, first, last)``
        (:class:`icr_opt.surface.Surface`; windows growing around ``start``, or every sample with ``whole``)."""
        test = masked(qualify, reach)
        if whole:
            return cyclic_run(np.asarray(test(slice(None)), dtype=bool), start)
        return grow_run(test, start, self.size)

    def transformed(self, rotation: np.ndarray, translation: np.ndarray, scale: float = 1.0) -> "Link":
        """The link after ``x -> scale * R x + t`` (normals rotate, stay unit)."""
        pts = scale * self.points @ rotation.T + translation
        nrm = self.normals @ rotation.T
        return Link(pts, nrm)

    def rolled(self, shift: int) -> "Link":
        """The same contour with its start index moved by ``shift``."""
        return Link(np.roll(self.points, -shift, axis=0), np.roll(self.normals, -shift, axis=0))


def link_from_points(points, normals, field_name: str | None = None, check_inward: bool = True) -> Link:
    """Link from explicit samples; checks shapes, finiteness, unit and inward normals.

    ``check_inward`` tests each normal against the contour's orientation: for a
    simple closed contour the inward direction is the left of the travel
    direction when the contour runs counter-clockwise, the right otherwise.
    A normal making an angle of more than 90° with that inward side is refused.
    """
    pts = _as_array(points, (2,), "points", None if field_name is None else f"{field_name}.points")
    nrm = _as_array(normals, (2,), "normals", None if field_name is None else f"{field_name}.normals")
    nf = None if field_name is None else f"{field_name}.normals"
    if pts.shape[0] < 3:
        raise InputError(f"a link needs at least 3 boundary points, got {pts.shape[0]}",
                         field=None if field_name is None else f"{field_name}.points")
    if nrm.shape[0] != pts.shape[0]:
        raise InputError(f"{nrm.shape[0]} normals for {pts.shape[0]} points", field=nf)
    length = np.linalg.norm(nrm, axis=1)
    bad = np.flatnonzero(np.abs(length - 1.0) > NORMAL_UNIT_TOL)
    if bad.size:
        j = int(bad[0])
        what = "zero" if length[j] == 0 else f"not unit (length {length[j]:.6g})"
        raise InputError(f"normal {j} is {what}", field=nf)
    area = _signed_area(pts)
    if area == 0.0:
        raise InputError("the contour encloses no area (all points collinear?)",
                         field=None if field_name is None else f"{field_name}.points")
    if check_inward:
        # Central-difference tangent along the contour; inward = left of travel for CCW.
        tangent = np.roll(pts, -1, axis=0) - np.roll(pts, 1, axis=0)
        left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        inward = left if area > 0 else -left
        dots = np.einsum("ij,ij->i", inward, nrm)
        bad = np.flatnonzero(dots < 0)
        if bad.size:
            raise InputError(f"normal {int(bad[0])} points out of the link (normals must point inward)", field=nf)
    return Link(pts, nrm / length[:, None])


def link_from_polygon(vertices, spacing: float, field_name: str | None = None) -> Link:
    """Sample a simple polygon's boundary every ``spacing`` (either orientation).

    Each edge is split into ``ceil(len / spacing)`` equal pieces; samples are
    the piece starts, so every vertex is a sample.  A sample at a vertex gets
    the normalized sum of its two edge normals (the bisector); the others get
    the inward normal of their edge.
    """
    vf = None if field_name is None else f"{field_name}.polygon"
    verts = _as_array(vertices, (2,), "polygon vertices", vf)
    if verts.shape[0] < 3:
        raise InputError(f"a polygon needs at least 3 vertices, got {verts.shape[0]}", field=vf)
    try:
        spacing = float(spacing)
    except (TypeError, ValueError):
        raise InputError("spacing must be a number", field=None if field_name is None else f"{field_name}.spacing") from None
    if not (np.isfinite(spacing) and spacing > 0):
        raise InputError(f"spacing must be a positive number, got {spacing!r}",
                         field=None if field_name is None else f"{field_name}.spacing")
    area = _signed_area(verts)
    if area == 0.0:
        raise InputError("the polygon encloses no area", field=vf)
    edges = np.roll(verts, -1, axis=0) - verts
    lengths = np.linalg.norm(edges, axis=1)
    if np.any(lengths == 0):
        raise InputError(f"polygon vertex {int(np.flatnonzero(lengths == 0)[0])} repeats the next one", field=vf)
    _check_simple_polygon(verts, vf)
    left = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / lengths[:, None]
    inward = left if area > 0 else -left
    with np.errstate(over="ignore"):
        pieces_f = np.maximum(1.0, np.ceil(lengths / spacing - SPACING_RTOL))
    if not np.all(np.isfinite(pieces_f)) or pieces_f.sum() > 10_000_000:
        raise InputError(f"spacing {spacing:g} gives {pieces_f.sum():.3g} samples (limit 10^7)",
                         field=None if field_name is None else f"{field_name}.spacing")
    pieces = pieces_f.astype(int)
    edge_id = np.repeat(np.arange(len(verts)), pieces)
    offsets = np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    frac = offsets / pieces[edge_id]
    pts = verts[edge_id] + frac[:, None] * edges[edge_id]
    nrm = inward[edge_id].copy()
    corner = offsets == 0
    prev_edge = (edge_id[corner] - 1) % len(verts)
    bis = inward[edge_id[corner]] + inward[prev_edge]
    bn = np.linalg.norm(bis, axis=1)
    ok = bn > DEGENERATE_LENGTH
    nrm[np.flatnonzero(corner)[ok]] = bis[ok] / bn[ok, None]
    return Link(pts, _unit_rows(nrm, "normal", vf))


def link_from_ellipse(center, axes, angle: float = 0.0, samples: int = 100, field_name: str | None = None) -> Link:
    """Ellipse with semi-axes ``axes = (a, b)`` rotated by ``angle`` (radians), ``samples`` points CCW."""
    ef = None if field_name is None else f"{field_name}.ellipse"
    c = _as_array([center], (2,), "ellipse center", None if ef is None else f"{ef}.center")[0]
    ab = _as_array([axes], (2,), "ellipse axes", None if ef is None else f"{ef}.axes")[0]
    if np.any(ab <= 0):
        raise InputError(f"ellipse axes must be positive, got {ab.tolist()}", field=None if ef is None else f"{ef}.axes")
    if ab.min() < ELLIPSE_MIN_RATIO * ab.max():
        raise InputError(f"ellipse is too flat (axes {ab.tolist()}; the ratio must be at least {ELLIPSE_MIN_RATIO:g})",
                         field=None if ef is None else f"{ef}.axes")
    if np.abs(c).max() + ab.max() > MAX_MAGNITUDE:
        raise InputError(f"ellipse coordinates must stay within {MAX_MAGNITUDE:g}", field=ef)
    try:
        angle = float(angle)
    except (TypeError, ValueError):
        raise InputError("ellipse angle must be a number", field=None if ef is None else f"{ef}.angle") from None
    if not np.isfinite(angle):
        raise InputError("ellipse angle must be finite", field=None if ef is None else f"{ef}.angle")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 3:
        raise InputError(f"samples must be an integer ≥ 3, got {samples!r}",
                         field=None if field_name is None else f"{field_name}.samples")
    s = np.linspace(0.0, 2 * np.pi, int(samples), endpoint=False)
    local = np.stack([ab[0] * np.cos(s), ab[1] * np.sin(s)], axis=1)
    # Outward normal of (a cos s, b sin s) is (b cos s, a sin s); inward is its negative.
    nloc = -np.stack([ab[1] * np.cos(s), ab[0] * np.sin(s)], axis=1)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    pts = local @ rot.T + c
    nrm = _unit_rows(nloc / ab.max(), "normal", ef) @ rot.T
    return Link(pts, nrm)


#: Joint kinds of non-root links.
JOINT_TYPES = ("revolute", "prismatic")


@dataclass(frozen=True)
class LoopJoint:
    """A revolute joint closing a kinematic loop: links ``a`` and ``b`` are pinned together at ``at``.

    Attributes
    ----------
    a, b : int
        The two links (distinct).
    at : tuple of float
        The joint's position ``(x, y)``.
    """

    a: int
    b: int
    at: tuple


class Reachability:
    """What 2D and 3D objects share: which samples of their links a finger can touch, their derived data.

    The class sets ``_compute_burial(links)``: per link, an int array of the
    link burying each sample (or -1); it is computed once per object and
    kept in ``_burial``.  ``_cache`` holds the other derived data.
    """

    @property
    def n_links(self) -> int:
        """Number of links ``n``."""
        return len(self.links)

    def _check_default_contacts(self) -> None:
        """``default_contacts`` (None, or contacts per link for the grasp search) checked and stored as a tuple."""
        dc, n = self.default_contacts, len(self.links)
        if dc is not None:
            if (not isinstance(dc, (list, tuple)) or len(dc) != n or any(isinstance(c, bool)
                    or not isinstance(c, (int, np.integer)) or not 0 <= c <= 1000 for c in dc) or sum(dc) == 0):
                raise InputError(f"default_contacts must list {n} integers in 0..1000, not all 0, got {dc!r}",
                                 field="default_contacts")
            object.__setattr__(self, "default_contacts", tuple(int(c) for c in dc))

    def _burial_table(self) -> tuple:
        """Per link, an int array ``(m_i,)``: a link the sample is buried in, or -1 (computed once)."""
        cached = self.__dict__.get("_burial")
        if cached is None:
            cached = type(self)._compute_burial(self.links)
            object.__setattr__(self, "_burial", cached)
        return cached

    def reachable(self, link: int) -> np.ndarray:
        """Which boundary samples of ``link`` a finger can touch (docs/concepts.md §8).

        Returns
        -------
        ndarray of bool, shape (m,)
            False for a sample that lies inside another link's closed contour
            (a 3D link's closed mesh), farther than
            :data:`icr_opt.tolerance.REACH_RTOL` times the object's
            bounding-box diagonal from it.  Read-only; computed once per
            object for all links.
        """
        return self._burial_table()[self._link_number(link)] < 0

    def buried_in(self, link: int) -> np.ndarray:
        """For each boundary sample of ``link``, a link it lies inside, or -1 when reachable.

        Returns
        -------
        ndarray of int, shape (m,)
            The lowest-numbered link whose contour (or mesh) buries the sample.
        """
        return self._burial_table()[self._link_number(link)]

    def _share_derived(self, out):
        """``out`` (this object with another friction) given this one's reachability table and derived data
        (``_cache``: loop null spaces, per-link tables; their keys name any friction they depend on)."""
        if "_burial" in self.__dict__:
            object.__setattr__(out, "_burial", self.__dict__["_burial"])
        out._cache.update(self._cache)
        return out

    def _link_number(self, link) -> int:
        if isinstance(link, bool) or not isinstance(link, (int, np.integer)) or not 0 <= link < self.n_links:
            raise InputError(f"link {link!r} does not exist (the object has links 0..{self.n_links - 1})", field="link")
        return int(link)


@dataclass(frozen=True, eq=False)
class ArticulatedObject(Reachability):
    """A planar articulated object: a kinematic tree of links, optionally closed by loop joints.

    Generalized coordinates (docs/kinematics.md): the root link's pose
    ``(x, y, θ)`` with θ about ``origin``, then one coordinate per non-root
    link ``i``: the relative angle of its revolute joint at ``anchors[i]``,
    or its displacement along the unit ``axes[i]`` (prismatic).

    Attributes
    ----------
    links : tuple of Link, length n
    joints : ndarray, shape (n + 1, 2), or None
        ``Q_0 .. Q_n`` of a serial revolute chain given that way (see the
        module docstring); None for objects described joint by joint.
    friction : float
        Coulomb friction coefficient μ ≥ 0 shared by all contacts (0:
        frictionless, one primitive wrench per contact).
    parents : ndarray of int, shape (n,)
        ``parents[i]`` is the link link ``i`` hangs from (an earlier link),
        ``-1`` for link 0, the root.
    anchors : ndarray, shape (n, 2)
        ``anchors[0]`` is ``origin``; for a revolute link the joint's
        position; for a prismatic link where its axis is drawn (default the
        link's area centroid; it does not enter the wrenches).
    name : str
    default_contacts : tuple of int, optional
        Contacts per link the grasp search uses when none are given.
    joint_types : tuple of str, length n
        ``"root"`` for link 0, ``"revolute"`` or ``"prismatic"`` for the others.
    axes : ndarray, shape (n, 2)
        Unit axis of each prismatic link (rows of other links are 0).
    origin : ndarray, shape (2,)
        Reference point of the root's rotation: ``joints[0]`` for a chain
        given by ``joints``, else link 0's area centroid unless given.
    loops : tuple of LoopJoint
        Revolute joints that close kinematic loops.
    """

    links: tuple
    joints: np.ndarray | None
    friction: float
    parents: np.ndarray = field(default=None)
    anchors: np.ndarray = field(default=None)
    name: str = ""
    default_contacts: tuple | None = None
    joint_types: tuple | None = None
    axes: np.ndarray | None = None
    origin: np.ndarray | None = None
    loops: tuple = ()

    def __post_init__(self) -> None:
        n = len(self.links)
        if n < 1:
            raise InputError("an object needs at least one link", field="links")
        if self.joints is not None:
            j = _as_array(self.joints, (2,), "joints", "joints")
            if j.shape[0] != n + 1:
                raise InputError(f"{n} links need {n + 1} joints, got {j.shape[0]}", field="joints")
            object.__setattr__(self, "joints", j)
        if self.parents is None:
            object.__setattr__(self, "parents", np.arange(n) - 1)
        parents = np.asarray(self.parents, dtype=int)
        if parents.shape != (n,) or parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, n)):
            raise InputError("parents must list, for each link, an earlier link (-1 for link 0)", field="parents")
        object.__setattr__(self, "parents", parents)
        types = ("root",) + ("revolute",) * (n - 1) if self.joint_types is None else tuple(self.joint_types)
        if len(types) != n or types[0] != "root" or any(t not in JOINT_TYPES for t in types[1:]):
            raise InputError(f"joint_types must be 'root' then one of {', '.join(JOINT_TYPES)} per link",
                             field="joint_types")
        object.__setattr__(self, "joint_types", types)
        prismatic = np.array([t == "prismatic" for t in types])
        axes = np.zeros((n, 2)) if self.axes is None else _as_array(self.axes, (2,), "axes", "axes")
        if axes.shape[0] != n:
            raise InputError(f"axes must have {n} rows, got {axes.shape[0]}", field="axes")
        axes = axes.copy()
        axes[~prismatic] = 0.0
        if prismatic.any():
            axes[prismatic] = _unit_rows(axes[prismatic], "prismatic axis", "axes")
        object.__setattr__(self, "axes", axes)
        if self.anchors is None:
            if self.joints is not None:
                anchors = self.joints[:n].copy()
            elif n == 1:
                anchors = np.zeros((1, 2))
            else:
                raise InputError("links 1.. need joint positions (anchors or joints)", field="anchors")
        else:
            anchors = _as_array(self.anchors, (2,), "anchors", "anchors").copy()
            if anchors.shape[0] != n:
                raise InputError(f"anchors must have {n} rows, got {anchors.shape[0]}", field="anchors")
        if self.origin is not None:
            origin = _as_array([self.origin], (2,), "origin", "origin")[0]
        elif self.joints is not None:
            origin = self.joints[0].copy()
        elif self.anchors is not None:
            origin = anchors[0].copy()
        else:
            origin = area_centroid(self.links[0].points)
        anchors[0] = origin
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "anchors", anchors)
        loops = []
        for i, lp in enumerate(self.loops):
            if not isinstance(lp, LoopJoint):
                try:
                    lp = LoopJoint(*lp)
                except TypeError:
                    raise InputError(f"a loop joint is (a, b, at), got {lp!r}", field=f"loops[{i}]") from None
            a, b = lp.a, lp.b
            if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < n for v in (a, b)):
                raise InputError(f"loop links must be links of the object (0..{n - 1}), got {[a, b]!r}",
                                 field=f"loops[{i}].links")
            if a == b:
                raise InputError(f"a loop joint links two different links, got link {a} twice", field=f"loops[{i}].links")
            at = _as_array([lp.at], (2,), "loop joint position", f"loops[{i}].at")[0]
            loops.append(LoopJoint(int(a), int(b), (float(at[0]), float(at[1]))))
        object.__setattr__(self, "loops", tuple(loops))
        object.__setattr__(self, "friction", nonnegative_friction(self.friction, "friction"))
        self._check_default_contacts()
        object.__setattr__(self, "_cache", {})  # derived data (loop null spaces, per-link tables), filled on first use

    def __repr__(self) -> str:
        sizes = ", ".join(str(L.size) for L in self.links)
        return (f"ArticulatedObject({self.name!r}, {self.n_links} links with [{sizes}] samples,"
                f" friction {self.friction:g})")

    @property
    def n_coordinates(self) -> int:
        """Generalized coordinates before loop constraints: ``n + 2``."""
        return len(self.links) + 2

    @property
    def dim(self) -> int:
        """Dimension of the generalized wrench space: ``n + 2`` minus the rank of the loop constraints."""
        if not self.loops:
            return len(self.links) + 2
        return int(loop_null_space(self).shape[1])

    @property
    def is_serial_revolute(self) -> bool:
        """True for a loop-free object whose joints are all revolute (trees included)."""
        return not self.loops and all(t != "prismatic" for t in self.joint_types)

    def _replace(self, **changes) -> "ArticulatedObject":
        return dataclasses.replace(self, **changes)

    def with_friction(self, mu: float) -> "ArticulatedObject":
        """The same object with friction coefficient ``mu`` (≥ 0)."""
        return self._share_derived(self._replace(friction=mu))

    @staticmethod
    def _compute_burial(links) -> tuple:
        """:class:`Reachability`'s table for contours (shapely, docs/concepts.md §8)."""
        return _burial(links)


    def transformed(self, rotation_angle: float = 0.0, translation=(0.0, 0.0), scale: float = 1.0) -> "ArticulatedObject":
        """The object after a similarity ``x -> scale * R(angle) x + translation`` (``scale > 0``)."""
        scale = positive_number(scale, "scale")
        c, s = np.cos(rotation_angle), np.sin(rotation_angle)
        rot = np.array([[c, -s], [s, c]])
        t = np.asarray(translation, dtype=float)

        def move(p):
            return scale * np.asarray(p, dtype=float) @ rot.T + t

        return self._replace(
            links=tuple(l.transformed(rot, t, scale) for l in self.links),
            joints=None if self.joints is None else move(self.joints),
            anchors=move(self.anchors),
            axes=self.axes @ rot.T,
            origin=move(self.origin),
            loops=tuple(LoopJoint(lp.a, lp.b, tuple(move(lp.at))) for lp in self.loops),
        )


def _burial(links) -> tuple:
    """For every link, the index of a link burying each sample (-1 for reachable ones).

    Vectorized point-in-polygon and point-to-contour distance (shapely), with a
    bounding-box prefilter; the tolerance is ``REACH_RTOL`` times the bounding-box
    diagonal of all the links.
    """
    import shapely

    from .tolerance import REACH_RTOL

    allpts = np.concatenate([L.points for L in links])
    tol = REACH_RTOL * float(np.linalg.norm(np.ptp(allpts, axis=0)))
    polys = [shapely.Polygon(L.points) for L in links]
    rings = [shapely.LinearRing(L.points) for L in links]
    shapely.prepare(polys)  # spatial indexes: point-in-polygon and distance tests in O(log m) per point
    shapely.prepare(rings)
    lo = [L.points.min(axis=0) for L in links]
    hi = [L.points.max(axis=0) for L in links]
    out = []
    for i, L in enumerate(links):
        owner = np.full(L.size, -1, dtype=int)
        for j in range(len(links)):
            if j == i:
                continue
            cand = np.flatnonzero(np.all((L.points >= lo[j]) & (L.points <= hi[j]), axis=1) & (owner < 0))
            if cand.size == 0:
                continue
            pts = L.points[cand]
            inside = shapely.contains_xy(polys[j], pts[:, 0], pts[:, 1])
            if not inside.any():
                continue
            cand, pts = cand[inside], pts[inside]
            far = ~shapely.dwithin(rings[j], shapely.points(pts), tol)
            owner[cand[far]] = j
        owner.setflags(write=False)
        out.append(owner)
    return tuple(out)


def serial_object(links: Sequence[Link], joints, friction: float, name: str = "",
                  default_contacts=None) -> ArticulatedObject:
    """A serial chain: link ``i`` hangs from link ``i - 1`` at ``joints[i]``.

    ``joints`` must have ``len(links) + 1`` rows.  For a rigid object (one
    link) ``joints=None`` places the torque reference point at the link's
    area centroid (docs/concepts.md §2).
    """
    if joints is None:
        if len(links) != 1:
            raise InputError(f"{len(links)} links need {len(links) + 1} joints; only a one-link (rigid) object may"
                             " omit them", field="joints")
        c = area_centroid(links[0].points)
        joints = [c, c]
    j = _as_array(joints, (2,), "joints", "joints")
    if j.shape[0] != len(links) + 1:
        raise InputError(f"{len(links)} links need {len(links) + 1} joints, got {j.shape[0]}", field="joints")
    return ArticulatedObject(tuple(links), j, friction, None, None, name, default_contacts)


def tree_object(links: Sequence[Link], friction: float, parents, joint_types=None, anchors=None, axes=None,
                origin=None, loops=(), name: str = "", default_contacts=None) -> ArticulatedObject:
    """A kinematic tree (optionally closed by ``loops``) described joint by joint.

    ``parents[i]`` is an earlier link (``-1`` for link 0); ``joint_types[i]``
    (``"revolute"`` or ``"prismatic"``, ignored for link 0) defaults to
    revolute; ``anchors[i]`` is a revolute joint's position, or where a
    prismatic joint's axis is drawn (row 0 is ignored; may be omitted when
    every joint is prismatic: the links' area centroids); ``axes[i]`` a
    prismatic joint's axis; ``origin`` defaults to link 0's area centroid;
    ``loops`` lists ``(a, b, (x, y))``.
    """
    n = len(links)
    types = ("root",) + ("revolute",) * (n - 1) if joint_types is None else ("root",) + tuple(joint_types)[1:]
    if anchors is None:
        if "revolute" in types[1:]:
            raise InputError("revolute joints need their positions: give anchors", field="anchors")
        anchors = np.zeros((n, 2))
        for i in range(1, n):  # prismatic joints only: draw each axis at its link's centroid
            anchors[i] = area_centroid(links[i].points)
    anchors = _as_array(anchors, (2,), "anchors", "anchors").copy()
    if origin is None:
        origin = area_centroid(links[0].points)
    return ArticulatedObject(tuple(links), None, friction, parents, anchors, name, default_contacts, types, axes,
                             origin, tuple(loops))
