"""Generalized wrenches and primitive wrenches (docs/concepts.md §2–3).

Wrench layout: ``W = [f_x, f_y, τ_0, …, τ_{n-1}]`` in ``R^d``, ``d = n + 2``.

Paper basis (``basis="absolute"``, default): ``τ_k`` is the generalized
force conjugate to the absolute angle of link ``k``.  For a force ``f`` at
``P`` on link ``i``::

    τ_k = (anchors[c] - anchors[k]) × f   if k is a proper ancestor of i and
                                           c is its child on the path to i
    τ_k = (P - anchors[k]) × f            if k == i
    τ_k = 0                               otherwise

with ``a × b = a_x b_y - a_y b_x``.  For a serial chain this is the paper's
``τ_k = r_k × f`` (k < i), ``p × f`` (k = i), 0 (k > i).

Relative basis (``basis="relative"``): ``τ_k`` is conjugate to the angle of
link ``k`` relative to its parent, i.e. the torque of ``f`` about joint ``k``
for every ancestor-or-self ``k`` of ``i``: ``τ_rel = T τ_abs`` with
``T[k, j] = 1`` when ``j`` is ``k`` or a descendant of ``k``.

``torque_length = L`` divides every torque by ``L`` (makes all coordinates
forces).  Force closure is the same in every basis; Q is not.

Primitive wrenches: with inward normal ``n``, tangent ``t = rot90(n) =
(-n_y, n_x)`` and friction ``μ``, the edges of the friction cone are
``f^l = n + μ t`` (index 0) and ``f^r = n - μ t`` (index 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .model import ArticulatedObject, positive_number

__all__ = [
    "WrenchBasis",
    "ContactSet",
    "cross2",
    "torque_arms",
    "basis_matrix",
    "wrench_maps",
    "link_wrench_maps",
    "generalized_wrenches",
    "primitive_wrenches",
    "link_primitive_wrenches",
    "contact_set",
    "friction_of",
    "as_basis",
]


@dataclass(frozen=True)
class WrenchBasis:
    """Choice of coordinates for the torque part of the wrench.

    kind : ``"absolute"`` (the paper's, default) or ``"relative"``.
    torque_length : torques are divided by this length (default 1.0).
    """

    kind: str = "absolute"
    torque_length: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in ("absolute", "relative"):
            raise InputError(f"unknown wrench basis {self.kind!r} (choose 'absolute' or 'relative')", field="basis")
        positive_number(self.torque_length, "torque_length")


PAPER_BASIS = WrenchBasis()


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2D cross product ``a_x b_y - a_y b_x`` over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _ancestry(parents: np.ndarray) -> np.ndarray:
    """``A[i, k]`` True when ``k`` is ``i`` or an ancestor of ``i``; shape (n, n)."""
    n = parents.shape[0]
    A = np.eye(n, dtype=bool)
    for i in range(n):
        p = parents[i]
        if p >= 0:
            A[i] |= A[p]
    return A


def torque_arms(obj: ArticulatedObject, link: int, points: np.ndarray) -> np.ndarray:
    """Moment arms of each torque coordinate for points on ``link``.

    Parameters
    ----------
    points : ndarray, shape (m, 2)

    Returns
    -------
    ndarray, shape (m, n, 2)
        ``arms[j, k]`` such that ``τ_k = arms[j, k] × f`` (absolute basis).
    """
    n = obj.n_links
    fixed = np.zeros((n, 2))
    # Walk from link up to the root: each proper ancestor's arm runs from its
    # anchor to the anchor of its child on the path.
    child = link
    k = obj.parents[link]
    while k >= 0:
        fixed[k] = obj.anchors[child] - obj.anchors[k]
        child, k = k, obj.parents[k]
    arms = np.broadcast_to(fixed, (points.shape[0], n, 2)).copy()
    arms[:, link, :] = points - obj.anchors[link]
    return arms


def basis_matrix(obj: ArticulatedObject, basis: WrenchBasis = PAPER_BASIS) -> np.ndarray:
    """Matrix ``B`` (d, d) mapping paper-basis wrenches to ``basis``: ``W_basis = B @ W``."""
    n = obj.n_links
    B = np.eye(n + 2)
    if basis.kind == "relative":
        # τ_rel[k] = Σ_j τ_abs[j] over j in the subtree of k  <=>  T[k, j] = anc[j, k]
        B[2:, 2:] = _ancestry(obj.parents).T.astype(float)
    B[2:, :] /= basis.torque_length
    return B


def generalized_wrenches(obj: ArticulatedObject, link: int, points: np.ndarray, forces: np.ndarray,
                         basis: WrenchBasis = PAPER_BASIS) -> np.ndarray:
    """Generalized wrenches of forces ``(m, 2)`` applied at ``points (m, 2)`` on ``link``; shape (m, d)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    forces = np.asarray(forces, dtype=float).reshape(-1, 2)
    arms = torque_arms(obj, link, points)
    tau = cross2(arms, forces[:, None, :])  # (m, n)
    W = np.concatenate([forces, tau], axis=1)
    if basis != PAPER_BASIS:
        W = W @ basis_matrix(obj, basis).T
    return W


def wrench_maps(obj: ArticulatedObject, link: int, points: np.ndarray, normals: np.ndarray,
                basis: WrenchBasis = PAPER_BASIS) -> np.ndarray:
    """Contact force maps ``G`` of shape (m, d, 2).

    Column 0 is the wrench of the unit inward normal force ``n``, column 1 that
    of the unit tangent force ``t = rot90(n)``.  A contact force with normal
    component ``f_n`` and tangential ``f_t`` has wrench ``G @ [f_n, f_t]``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    normals = np.asarray(normals, dtype=float).reshape(-1, 2)
    tangents = np.stack([-normals[:, 1], normals[:, 0]], axis=1)
    arms = torque_arms(obj, link, points)  # (m, n, 2)
    G = np.empty((points.shape[0], obj.dim, 2))
    G[:, :2, 0] = normals
    G[:, :2, 1] = tangents
    G[:, 2:, 0] = cross2(arms, normals[:, None, :])
    G[:, 2:, 1] = cross2(arms, tangents[:, None, :])
    if basis != PAPER_BASIS:
        G = np.einsum("ij,mjk->mik", basis_matrix(obj, basis), G)
    return G


def link_wrench_maps(obj: ArticulatedObject, link: int, basis: WrenchBasis = PAPER_BASIS) -> np.ndarray:
    """:func:`wrench_maps` for every boundary sample of ``link``; shape (m, d, 2)."""
    L = obj.links[link]
    return wrench_maps(obj, link, L.points, L.normals, basis)


def primitive_wrenches(G: np.ndarray, mu) -> np.ndarray:
    """Friction-cone edge wrenches from force maps.

    Parameters
    ----------
    G : ndarray, shape (m, d, 2)
    mu : float or ndarray of shape (m,)

    Returns
    -------
    ndarray, shape (m, 2, d)
        ``[:, 0]`` is ``f^l = n + μ t``, ``[:, 1]`` is ``f^r = n - μ t``.
    """
    mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])
    n_part = G[:, :, 0]
    t_part = G[:, :, 1] * mu[:, None]
    return np.stack([n_part + t_part, n_part - t_part], axis=1)


def link_primitive_wrenches(obj: ArticulatedObject, link: int, basis: WrenchBasis = PAPER_BASIS,
                            mu: float | None = None) -> np.ndarray:
    """Primitive wrenches of every boundary sample of ``link``; shape (m, 2, d)."""
    return primitive_wrenches(link_wrench_maps(obj, link, basis), friction_of(obj, mu))


@dataclass(frozen=True, eq=False)
class ContactSet:
    """The contacts of one grasp, as the backends see them.

    Attributes
    ----------
    G : ndarray, shape (k, d, 2)
        Force maps (see :func:`wrench_maps`).
    mu : ndarray, shape (k,)
        Friction coefficient of each contact.
    """

    G: np.ndarray
    mu: np.ndarray

    @property
    def k(self) -> int:
        """Number of contacts."""
        return int(self.G.shape[0])

    @property
    def dim(self) -> int:
        """Wrench-space dimension ``d``."""
        return int(self.G.shape[1])

    @property
    def primitives(self) -> np.ndarray:
        """Primitive wrenches, shape (k, 2, d)."""
        return primitive_wrenches(self.G, self.mu)

    @property
    def points(self) -> np.ndarray:
        """Primitive wrenches flattened contact-major, shape (2k, d): row ``2c + e``."""
        return self.primitives.reshape(-1, self.dim)

    @staticmethod
    def from_arrays(G, mu) -> "ContactSet":
        """Build from a ``(k, d, 2)`` array and a scalar or ``(k,)`` friction."""
        G = np.asarray(G, dtype=float)
        if G.ndim != 3 or G.shape[2] != 2:
            raise InputError(f"G must have shape (k, d, 2), got {G.shape}")
        mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1]).copy()
        return ContactSet(G, mu)


def friction_of(obj: ArticulatedObject, mu=None) -> float:
    """The friction to use: ``mu`` when given (checked: a finite number > 0), else the object's."""
    return obj.friction if mu is None else positive_number(mu, "friction")


def as_basis(basis) -> WrenchBasis:
    """Accept a :class:`WrenchBasis` or its kind as a string (``"absolute"``, ``"relative"``)."""
    if isinstance(basis, WrenchBasis):
        return basis
    if isinstance(basis, str):
        return WrenchBasis(basis)
    raise InputError(f"basis must be a WrenchBasis or 'absolute'/'relative', got {basis!r}", field="basis")


def contact_set(obj: ArticulatedObject, contacts, basis: WrenchBasis = PAPER_BASIS,
                mu: float | None = None) -> ContactSet:
    """ContactSet of ``contacts`` (pairs ``(link, index)``) on ``obj``, in grasp order."""
    pairs = np.asarray(list(contacts), dtype=int).reshape(-1, 2)
    G = np.zeros((pairs.shape[0], obj.dim, 2))
    for link in np.unique(pairs[:, 0]):
        rows = np.flatnonzero(pairs[:, 0] == link)
        L = obj.links[link]
        j = pairs[rows, 1]
        G[rows] = wrench_maps(obj, int(link), L.points[j], L.normals[j], basis)
    return ContactSet.from_arrays(G, friction_of(obj, mu))
