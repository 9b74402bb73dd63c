"""3D objects: mesh links joined by revolute or prismatic joints (see ``docs/three_d.md``).

Conventions
-----------
* Links are numbered from 0; link 0 is the root.  Every other link ``i`` has
  a :class:`Joint3D` whose ``parent`` is an earlier link (a kinematic tree;
  closed chains are refused for now).
* A revolute joint turns about the unit ``axis`` through the point ``at``; a
  prismatic joint slides along the unit ``axis`` (``at`` unused).
* ``origin`` ``(3,)`` is the point the root's moments are taken about
  (default: link 0's volume centroid).
* The generalized wrench space has dimension ``d = 6 + (n − 1)``: the root's
  force and moment, then one coordinate per non-root link
  (:mod:`icr_opt.wrench3d`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .kinematics import ancestry
from .mesh import MeshLink
from .model import Reachability, nonnegative_friction, positive_number
from .tolerance import ROTATION_ATOL

__all__ = ["JOINT_TYPES", "Joint3D", "Object3D"]

JOINT_TYPES = ("revolute", "prismatic")


@dataclass(frozen=True, eq=False)
class Joint3D:
    """The joint between a link and its parent.

    Attributes
    ----------
    kind : ``"revolute"`` or ``"prismatic"``
    parent : int
        An earlier link.
    axis : ndarray, shape (3,)
        Unit axis (rotation axis or sliding direction).
    at : ndarray, shape (3,)
        A point on a revolute joint's axis (zeros for prismatic joints).
    """

    kind: str
    parent: int
    axis: np.ndarray
    at: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if self.kind not in JOINT_TYPES:
            raise InputError(f"unknown joint type {self.kind!r} (one of {', '.join(JOINT_TYPES)})", field="joint.type")
        axis = np.asarray(self.axis, dtype=float).reshape(-1)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)):
            raise InputError("axis must be three finite numbers", field="joint.axis")
        big = float(np.max(np.abs(axis)))
        if not big > 0:
            raise InputError("axis must not be zero", field="joint.axis")
        axis = axis / big
        object.__setattr__(self, "axis", axis / np.linalg.norm(axis))
        at = np.asarray(self.at, dtype=float).reshape(-1)
        if at.shape != (3,) or not np.all(np.isfinite(at)):
            raise InputError("at must be three finite numbers", field="joint.at")
        object.__setattr__(self, "at", at)

    def to_dict(self) -> dict:
        out = {"type": self.kind, "parent": int(self.parent), "axis": self.axis.tolist()}
        if self.kind == "revolute":
            out["at"] = self.at.tolist()
        return out


@dataclass(frozen=True, eq=False)
class Object3D(Reachability):
    """A rigid or articulated 3D object.

    Attributes
    ----------
    links : tuple of MeshLink, length n
    joints : tuple, length n
        ``joints[0]`` is None (the root), ``joints[i]`` a :class:`Joint3D`.
    friction : float
        μ ≥ 0, shared by all contacts (0: frictionless, each contact pushes along its normal only).
    origin : ndarray, shape (3,)
        Default: link 0's volume centroid.
    name : str
    default_contacts : tuple of int, optional
        Contacts per link for the grasp search.
    link_names : dict, optional
        ``{name: link index}`` for contacts that name their link (a URDF's
        link names; a fixed child maps to the link it merged into, a link
        with no geometry to None).
    torsion : tuple of float, optional
        Soft fingers: each link's ``γ`` (a length, torsional friction ×
        contact radius; ``|τ_n| ≤ γ f_n``) for the contacts on it, used by
        :func:`~icr_opt.analysis.analyze_grasp` when it is given no
        ``torsion``; None: point contacts.
    """

    links: tuple
    joints: tuple
    friction: float
    origin: np.ndarray | None = None
    name: str = ""
    default_contacts: tuple | None = None
    link_names: dict | None = None
    torsion: tuple | None = None

    #: Dimension of the space the object lives in (2D objects have no such attribute).
    space_dim = 3

    def __post_init__(self) -> None:
        links = tuple(self.links)
        n = len(links)
        if n < 1:
            raise InputError("an object needs at least one link", field="links")
        if not all(isinstance(L, MeshLink) for L in links):
            raise InputError("3D links must be MeshLink objects", field="links")
        object.__setattr__(self, "links", links)
        joints = tuple(self.joints) if self.joints is not None else (None,) * n
        if len(joints) != n or joints[0] is not None:
            raise InputError("joints must list None for link 0 and a Joint3D for every other link", field="joints")
        for i, j in enumerate(joints[1:], start=1):
            if not isinstance(j, Joint3D):
                raise InputError(f"link {i} needs a joint", field=f"links[{i}].joint")
            if isinstance(j.parent, bool) or not isinstance(j.parent, (int, np.integer)) or not 0 <= j.parent < i:
                raise InputError(f"parent must be an earlier link (0..{i - 1}), got {j.parent!r}",
                                 field=f"links[{i}].joint.parent")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "friction", nonnegative_friction(self.friction, "friction"))
        origin = links[0].centroid if self.origin is None else self.origin
        origin = np.asarray(origin, dtype=float).reshape(-1)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise InputError("origin must be three finite numbers", field="origin")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "_cache", {})  # derived data (the per-link tables), filled on first use
        self._check_default_contacts()
        names = self.link_names
        if names is not None:
            if not isinstance(names, dict) or not all(isinstance(k, str) and (v is None or (
                    isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v < n))
                    for k, v in names.items()):
                raise InputError(f"link_names must map names to link indices 0..{n - 1} (or None)", field="link_names")
            object.__setattr__(self, "link_names", dict(names))
        if self.torsion is not None:
            g = np.asarray(self.torsion, dtype=float).reshape(-1) if not isinstance(self.torsion, bool) else None
            if g is None or g.shape != (n,) or not np.all(np.isfinite(g)) or np.any(g < 0):
                raise InputError(f"torsion must list {n} finite numbers ≥ 0 (one per link), got {self.torsion!r}",
                                 field="torsion")
            object.__setattr__(self, "torsion", tuple(float(x) for x in g))

    @property
    def dim(self) -> int:
        """Dimension ``6 + n − 1`` of the generalized wrench space."""
        return 5 + len(self.links)

    @property
    def parents(self) -> np.ndarray:
        """``parents[i]`` (``-1`` for the root), shape (n,)."""
        return np.array([-1] + [j.parent for j in self.joints[1:]], dtype=int)

    def ancestry(self) -> np.ndarray:
        """``A[i, j]`` True when link ``j`` is ``i`` or an ancestor of ``i``; shape (n, n)."""
        return ancestry(self.parents)

    def with_friction(self, mu: float) -> Object3D:
        """The same object with friction ``mu`` (the reachability table and the per-link tables are shared)."""
        return self._share_derived(Object3D(self.links, self.joints, mu, self.origin, self.name,
                                            self.default_contacts, self.link_names, self.torsion))

    @staticmethod
    def _compute_burial(links) -> tuple:
        """:class:`~icr_opt.model.Reachability`'s table for meshes (generalized winding numbers)."""
        return _burial(links)

    def transformed(self, rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0),
                    scale: float = 1.0) -> Object3D:
        """The object after ``x -> scale · R x + t`` (joints and origin move with it)."""
        R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=ROTATION_ATOL) or np.linalg.det(R) < 0:
            raise InputError("rotation must be a proper 3×3 rotation matrix", field="rotation")
        scale = positive_number(scale, "scale")
        t = np.asarray(translation, dtype=float)
        joints = (None,) + tuple(Joint3D(j.kind, j.parent, R @ j.axis, scale * R @ j.at + t) for j in self.joints[1:])
        return Object3D(tuple(L.transformed(R, t, scale) for L in self.links), joints, self.friction,
                        scale * R @ self.origin + t, self.name, self.default_contacts, self.link_names,
                        None if self.torsion is None else tuple(scale * g for g in self.torsion))  # γ is a length


def _burial(links) -> tuple:
    """Per link, an int array ``(V_i,)``: a link whose closed mesh buries the vertex, or -1."""
    from .tolerance import REACH_RTOL

    allv = np.concatenate([L.vertices for L in links], axis=0)
    tol = REACH_RTOL * float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0)))
    out = []
    for i, L in enumerate(links):
        buried = np.full(L.size, -1, dtype=np.int64)
        for j, M in enumerate(links):
            if j == i:
                continue
            free = np.flatnonzero(buried < 0)
            if free.size == 0:
                break
            inside = M.contains(L.vertices[free])
            rows = free[inside]
            if rows.size:
                far = M.surface_distance(L.vertices[rows]) > tol
                buried[rows[far]] = j
        buried.setflags(write=False)
        out.append(buried)
    return tuple(out)
