"""Generalized wrenches and primitive wrenches through the contact Jacobian (docs/kinematics.md).

Coordinates: the root link's pose ``(x, y, θ)`` (θ about ``obj.origin``),
then one coordinate per non-root link ``j`` (column ``2 + j``): the relative
angle of its revolute joint at ``anchors[j]``, or its displacement along the
unit ``axes[j]`` (prismatic).  The generalized wrench of a force ``f`` at
``p`` on link ``i`` is ``W = J_i(p)ᵀ f`` ``∈ R^{n+2}``::

    W = [f_x, f_y, (p - origin) × f, τ_1, …, τ_{n-1}]
    τ_j = (p - anchors[j]) × f    if j is i or an ancestor of i, revolute
    τ_j = axes[j] · f             if j is i or an ancestor of i, prismatic
    τ_j = 0                       otherwise

with ``a × b = a_x b_y - a_y b_x``.  This is the ``relative`` basis.

Absolute basis (``basis="absolute"``, the paper's; revolute joints and no
loops only): column ``2 + k`` is conjugate to the absolute angle of link
``k``, ``φ_k = φ_parent(k) + q_k``, so ``τ_abs[k] = τ_rel[k] - Σ τ_rel[c]``
over the children ``c`` of ``k``.  For a force at ``P`` on link ``i`` that
is ``(anchors[c] - anchors[k]) × f`` for a proper ancestor ``k`` whose child
on the path to ``i`` is ``c``, ``(P - anchors[i]) × f`` for ``k = i`` and 0
otherwise: for a serial chain, the paper's ``τ_k = r_k × f`` (k < i),
``p × f`` (k = i), 0 (k > i).

``basis="auto"`` (the default) is ``absolute`` where it is defined and
``relative`` otherwise (prismatic joints or loops).

``torque_length = L`` divides the rotational coordinates (θ and revolute
joints) by ``L``; prismatic coordinates are forces already.

Loops: a loop joint at ``c`` between links ``a`` and ``b`` constrains the
velocities to ``(J_a(c) - J_b(c)) q̇ = 0``.  With ``N`` ``(n+2, d)`` an
orthonormal basis of the null space of every loop constraint (computed once
per object and ``torque_length``; its columns do not mix forces and moments,
:func:`loop_null_space`), the reduced wrench is ``Nᵀ W`` ``∈ R^d``.
Force closure is the same in every basis and for every ``N``; Q is the same
for every orthonormal ``N``, not across bases.

Primitive wrenches: with inward normal ``n``, tangent ``t = rot90(n) =
(-n_y, n_x)`` and friction ``μ``, the edges of the friction cone are
``f^l = n + μ t`` (index 0) and ``f^r = n - μ t`` (index 1).  For ``μ = 0``
(frictionless) both are the normal force: one distinct primitive per
contact, kept in the same ``(…, 2, d)`` layout.

Shared with surfaces (:mod:`icr_opt.wrench3d` keeps only their Jacobian,
tangent frames and lazy tables): one :class:`ContactSet` for both
dimensions, the friction cones of both (two edges here, the pyramids of
:func:`pyramid_primitives` there) and the per-object cache of the per-link
tables (:func:`link_table`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .checks import nonnegative_friction
from .choices import DEFAULT_CONE_EDGES, MAX_CONE_EDGES
from .errors import InputError
from .kinematics import (
    BASIS_KINDS,
    DEFAULT_BASIS,
    PAPER_BASIS,
    WrenchBasis,
    _jacobian_wrenches,
    _link_terms,
    ancestry,
    as_basis,
    basis_matrix,
    cross2,
    loop_constraints,
    loop_null_space,
    resolve_basis,
    with_torque_length,
)
from .model import ArticulatedObject

__all__ = [
    "BASIS_KINDS",
    "WrenchBasis",
    "DEFAULT_BASIS",
    "PAPER_BASIS",
    "ContactSet",
    "cap_support",
    "check_cone_edges",
    "cone_edge_count",
    "gather_rows",
    "link_table",
    "pyramid_primitives",
    "cross2",
    "ancestry",
    "resolve_basis",
    "basis_matrix",
    "loop_constraints",
    "loop_null_space",
    "wrench_maps",
    "link_wrench_maps",
    "generalized_wrenches",
    "primitive_wrenches",
    "link_primitive_wrenches",
    "link_tables",
    "contact_set",
    "friction_of",
    "distinct_primitives",
    "as_basis",
    "with_torque_length",
]

def _coordinate_map(obj: ArticulatedObject, basis: WrenchBasis) -> np.ndarray | None:
    """``M`` (n + 2, d) with ``W = W_jac @ M`` in the resolved ``basis``; None for the identity (cached)."""
    key = ("coordinate_map", basis.kind, basis.torque_length)
    if key not in obj._cache:
        M = basis_matrix(obj, basis).T
        if obj.loops:
            M = M @ loop_null_space(obj, basis)
        elif basis.kind == "relative" and basis.torque_length == 1.0:
            M = None
        if M is not None:
            M.setflags(write=False)
        obj._cache[key] = M
    return obj._cache[key]


def _basis_wrenches(obj: ArticulatedObject, link: int, points: np.ndarray, forces: np.ndarray,
                    basis) -> np.ndarray:
    """Wrenches (m, s, d) of forces (m, s, 2) at ``points`` (m, 2) in ``basis``, loop-reduced."""
    W = _jacobian_wrenches(obj, link, points, forces)
    M = _coordinate_map(obj, resolve_basis(obj, basis))
    if M is None:
        return W
    m, s, c = W.shape
    return (W.reshape(m * s, c) @ M).reshape(m, s, M.shape[1])


def generalized_wrenches(obj: ArticulatedObject, link: int, points: np.ndarray, forces: np.ndarray,
                         basis=DEFAULT_BASIS) -> np.ndarray:
    """Generalized wrenches of forces ``(m, 2)`` applied at ``points (m, 2)`` on ``link``; shape (m, d)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    forces = np.asarray(forces, dtype=float).reshape(-1, 2)
    return _basis_wrenches(obj, link, points, forces[:, None, :], basis)[:, 0, :]


def wrench_maps(obj: ArticulatedObject, link: int, points: np.ndarray, normals: np.ndarray,
                basis=DEFAULT_BASIS) -> np.ndarray:
    """Contact force maps ``G`` of shape (m, d, 2).

    Column 0 is the wrench of the unit inward normal force ``n``, column 1 that
    of the unit tangent force ``t = rot90(n)``.  A contact force with normal
    component ``f_n`` and tangential ``f_t`` has wrench ``G @ [f_n, f_t]``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    normals = np.asarray(normals, dtype=float).reshape(-1, 2)
    forces = np.empty((normals.shape[0], 2, 2))
    forces[:, 0] = normals
    forces[:, 1, 0] = -normals[:, 1]  # the tangent rot90(n)
    forces[:, 1, 1] = normals[:, 0]
    return _basis_wrenches(obj, link, points, forces, basis).transpose(0, 2, 1)  # (m, d, 2)


def _link_store(obj) -> dict | None:
    """The object's cache of derived arrays (``_cache``: 2D and 3D objects, copied by ``with_friction``), or None."""
    store = getattr(obj, "_cache", None)
    return store if isinstance(store, dict) else None


def link_table(obj, key: tuple, compute):
    """``compute()`` kept in the object's cache under ``key`` (an array read-only): a whole link's table, both dimensions.

    Objects are immutable, so a table is computed once per object and key, then shared: slice it rather than
    recomputing windows.
    """
    store = _link_store(obj)
    arr = None if store is None else store.get(key)
    if arr is None:
        arr = compute()
        if isinstance(arr, np.ndarray):
            arr.setflags(write=False)
        if store is not None:
            store[key] = arr
    return arr


def link_wrench_maps(obj: ArticulatedObject, link: int, basis=DEFAULT_BASIS) -> np.ndarray:
    """:func:`wrench_maps` for every boundary sample of ``link``; shape (m, d, 2) (:func:`link_table`)."""
    L = obj.links[link]
    return link_table(obj, ("maps", int(link), basis), lambda: wrench_maps(obj, link, L.points, L.normals, basis))


def primitive_wrenches(G: np.ndarray, mu) -> np.ndarray:
    """Friction-cone edge wrenches from force maps.

    Parameters
    ----------
    G : ndarray, shape (m, d, 2)
    mu : float or ndarray of shape (m,)

    Returns
    -------
    ndarray, shape (m, 2, d)
        ``[:, 0]`` is ``f^l = n + μ t``, ``[:, 1]`` is ``f^r = n - μ t`` (equal when μ = 0).
    """
    n_part = G[:, :, 0]
    if isinstance(mu, float) or np.ndim(mu) == 0:  # one friction for all: the same products as with a (m,) array of it
        t_part = G[:, :, 1] * float(mu)
    else:
        t_part = G[:, :, 1] * np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])[:, None]
    out = np.empty((G.shape[0], 2, G.shape[1]))
    np.add(n_part, t_part, out=out[:, 0])
    np.subtract(n_part, t_part, out=out[:, 1])
    return out


def check_cone_edges(m) -> int:
    """``m`` as an int if it is an integer in ``3..MAX_CONE_EDGES``, else an InputError."""
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 3 <= m <= MAX_CONE_EDGES:
        raise InputError(f"cone_edges must be an integer in 3..{MAX_CONE_EDGES}, got {m!r}", field="cone_edges")
    return int(m)


def cone_edge_count(mu, cone_edges: int = DEFAULT_CONE_EDGES) -> int:
    """Edges per contact of the pyramids: ``cone_edges``, or 1 when every ``μ`` is 0 (frictionless: the normal ray)."""
    M = check_cone_edges(cone_edges)
    mu = np.asarray(mu, dtype=float)
    return 1 if mu.size and np.all(mu == 0) else M


def pyramid_primitives(G: np.ndarray, mu, cone_edges: int = DEFAULT_CONE_EDGES) -> np.ndarray:
    """Edges of the inscribed friction pyramid of surface contacts: ``(m, M, d)`` from ``G`` ``(m, d, 3)``.

    Edge ``e`` is ``G @ [1, μ cos(2πe/M), μ sin(2πe/M)]``.  Frictionless
    contacts (every ``μ`` 0): the cone is the normal ray, one primitive
    ``G n`` per contact, shape ``(m, 1, d)`` (:func:`cone_edge_count`).
    """
    G = np.asarray(G, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])
    M = cone_edge_count(mu, cone_edges) if G.shape[0] else check_cone_edges(cone_edges)
    if M == 1:
        return G[:, None, :, 0].copy()
    ang = 2 * np.pi * np.arange(M) / M
    c, s = np.cos(ang), np.sin(ang)
    return (G[:, None, :, 0] + mu[:, None, None] * (c[None, :, None] * G[:, None, :, 1]
                                                    + s[None, :, None] * G[:, None, :, 2]))


def cap_support(G: np.ndarray, mu, U: np.ndarray) -> np.ndarray:
    """Exact support ``(r, k)`` of each surface contact's cap along directions ``U`` ``(r, d)`` (any length).

    ``max {u · w : w in cap c} = u · G_c n + μ_c ‖(u · G_c t₁, u · G_c t₂)‖`` for ``G`` ``(k, d, 3)`` and
    ``mu`` a number or ``(k,)``.
    """
    G = np.asarray(G, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])
    U = np.atleast_2d(np.asarray(U, dtype=float))
    P = np.einsum("rd,kdj->rkj", U, G)  # (r, k, 3)
    return P[:, :, 0] + mu[None, :] * np.linalg.norm(P[:, :, 1:], axis=2)


def link_primitive_wrenches(obj: ArticulatedObject, link: int, basis=DEFAULT_BASIS,
                            mu: float | None = None) -> np.ndarray:
    """Primitive wrenches of every boundary sample of ``link``; shape (m, 2, d) (:func:`link_table`, per friction)."""
    mu = friction_of(obj, mu)
    return link_table(obj, ("primitives", int(link), basis, float(mu)),
                   lambda: primitive_wrenches(link_wrench_maps(obj, link, basis), mu))


def link_tables(obj: ArticulatedObject, links, basis=DEFAULT_BASIS, mu: float | None = None) -> tuple:
    """:func:`link_wrench_maps` and :func:`link_primitive_wrenches` of several links at once.

    Returns ``(maps, prims, stacked)``: a list of ``(m_i, d, 2)`` and one of
    ``(m_i, 2, d)`` arrays, one per link of ``links`` (in that order), the
    numbers the per-link functions give, and ``stacked``, the ``prims``
    stacked in one ``(Σ m_i, 2, d)`` array (the per-link arrays are its
    slices), or None when they were not computed together.  The arrays are
    stored in the object's cache like the per-link functions' (read-only).

    When none of the links is cached yet (a new object; no prismatic
    coordinate on their paths), the element-wise work (forces, lever arms,
    torques, friction edges) is done once for all their samples; the basis
    change stays one matrix product per link, the same product as
    :func:`wrench_maps` makes (its rounding may depend on the product's
    shape).  Otherwise each link is read from the cache or computed alone.
    """
    mu = friction_of(obj, mu)
    links = [int(i) for i in links]
    store = _link_store(obj)
    terms = [_link_terms(obj, i) for i in links]
    if (store is None or not links or any(("maps", i, basis) in store for i in links)
            or any(t[2].size for t in terms)):
        maps = [link_wrench_maps(obj, i, basis) for i in links]
        return maps, [link_primitive_wrenches(obj, i, basis, mu) for i in links], None
    sizes = [obj.links[i].points.shape[0] for i in links]
    starts = [0, *itertools.accumulate(sizes)]
    points = np.concatenate([np.asarray(obj.links[i].points, dtype=float).reshape(-1, 2) for i in links])
    normals = np.concatenate([np.asarray(obj.links[i].normals, dtype=float).reshape(-1, 2) for i in links])
    total = points.shape[0]
    # The columns of wrench_maps' forces (rows: each sample's normal n, then its tangent rot90(n)) and of its
    # repeated points, as 1-D arrays: the same numbers, each operation over all rows at once.
    fx, fy = np.empty(2 * total), np.empty(2 * total)
    fx[0::2] = normals[:, 0]
    np.negative(normals[:, 1], out=fx[1::2])
    fy[0::2] = normals[:, 1]
    fy[1::2] = normals[:, 0]
    W = np.zeros((2 * total, obj.n_links + 2))  # as _jacobian_wrenches, every link's rows
    W[:, 0] = fx
    W[:, 1] = fy
    cols = sorted(set(itertools.chain.from_iterable(t[0].tolist() for t in terms)))  # revolute coordinates used
    if cols:
        px, py = np.repeat(points[:, 0], 2), np.repeat(points[:, 1], 2)
        anchors = obj.anchors[np.array(cols, dtype=np.intp) - 2]  # (r, 2)
        torque = {}
        for c, (ax, ay) in zip(cols, anchors):  # (p_x - a_x) f_y - (p_y - a_y) f_x, as _jacobian_wrenches
            torque[c] = (px - ax) * fy - (py - ay) * fx
        for k, t in enumerate(terms):  # each link's rows get the coordinates on its path
            a, b = 2 * starts[k], 2 * starts[k + 1]
            for c in t[0].tolist():
                W[a:b, c] = torque[c][a:b]
    M = _coordinate_map(obj, resolve_basis(obj, basis))
    if M is not None:  # one product per link, as wrench_maps
        W = np.concatenate([W[2 * a:2 * b] @ M for a, b in zip(starts[:-1], starts[1:])])
    d = W.shape[1]
    stacked_maps = W.reshape(total, 2, d).transpose(0, 2, 1)  # (total, d, 2)
    stacked = primitive_wrenches(stacked_maps, mu)
    for arr in (W, stacked_maps, stacked):
        arr.setflags(write=False)
    maps, prims = [], []
    for i, a, b in zip(links, starts[:-1], starts[1:]):
        m_i, p_i = stacked_maps[a:b], stacked[a:b]  # (views of read-only arrays: read-only)
        maps.append(store.setdefault(("maps", i, basis), m_i))
        prims.append(store.setdefault(("primitives", i, basis, float(mu)), p_i))
    return maps, prims, stacked


@dataclass(frozen=True, eq=False)
class ContactSet:
    """The contacts of one grasp, as the backends see them: on a contour or on a surface.

    Attributes
    ----------
    G : ndarray, shape (k, d, 1 + tangent_dim)
        Force maps: the wrenches of the unit inward normal and of the unit
        tangents (:func:`wrench_maps`; :func:`icr_opt.wrench3d.force_maps`).
    mu : ndarray, shape (k,)
        Friction coefficient of each contact.
    cone_edges : int
        ``M``, the edges of a surface contact's pyramid (1 is used when
        every contact is frictionless, :attr:`edges`); a contour's cone has
        its two edges.

    ``points`` flattens the primitives contact-major, ``(k·E, d)``, row ``E c + e``.
    """

    G: np.ndarray
    mu: np.ndarray
    cone_edges: int = DEFAULT_CONE_EDGES

    @property
    def degenerate_hull(self) -> bool:
        """Whether the ``hull`` backend asks Qhull for unmerged facets first: on a surface, whose pyramid's m
        edges share their normal component, a very degenerate hull (docs/three_d.md)."""
        return self.tangent_dim == 2

    @property
    def exact_primitives(self) -> bool:
        """The primitives span the friction cones exactly: on a contour (a cone is the conic hull of its two
        edges) and for frictionless contacts (the ray).  Else (pyramids) a backend with ``exact_circular``
        replaces them by the circular cones."""
        return bool(self.tangent_dim == 1 or self.k == 0 or np.all(self.mu == 0))

    @property
    def tangent_dim(self) -> int:
        """Tangent directions per contact: 1 on a contour, 2 on a surface (``G`` has ``1 + tangent_dim`` columns)."""
        return int(self.G.shape[2]) - 1

    @property
    def k(self) -> int:
        """Number of contacts."""
        return int(self.G.shape[0])

    @property
    def dim(self) -> int:
        """Wrench-space dimension ``d``."""
        return int(self.G.shape[1])

    @property
    def edges(self) -> int:
        """Primitives per contact: 2 on a contour; on a surface ``cone_edges``, or 1 when frictionless."""
        return 2 if self.tangent_dim == 1 else cone_edge_count(self.mu, self.cone_edges)

    def cap_support(self, U: np.ndarray) -> np.ndarray:
        """Exact support ``(r, k)`` of each surface contact's cap (unit normal force, circular cone) along ``U``."""
        return cap_support(self.G, self.mu, U)

    @cached_property
    def primitives(self) -> np.ndarray:
        """Primitive wrenches ``(k, E, d)``, ``E = edges``: two cone edges, or a pyramid (computed once, read-only)."""
        p = (primitive_wrenches(self.G, self.mu) if self.tangent_dim == 1
             else pyramid_primitives(self.G, self.mu, self.cone_edges))
        p.setflags(write=False)
        return p

    @cached_property
    def points(self) -> np.ndarray:
        """Primitive wrenches flattened contact-major, shape (k·E, d): row ``E c + e`` (read-only)."""
        return self.primitives.reshape(-1, self.dim)

    @staticmethod
    def with_primitives(G: np.ndarray, mu: np.ndarray, primitives: np.ndarray,
                        cone_edges: int = DEFAULT_CONE_EDGES) -> "ContactSet":
        """A contact set whose primitive wrenches ``(k, E, d)`` are already known (sliced from a link's cache).

        ``primitives`` must equal the set's own ``primitives`` (two edges on a
        contour, the pyramid of ``cone_edges`` edges on a surface); it is stored, not recomputed.
        """
        cs = ContactSet(G, mu, cone_edges)
        cs.__dict__["primitives"] = primitives  # fills the cached properties
        cs.__dict__["points"] = primitives.reshape(-1, primitives.shape[-1])
        return cs

    @staticmethod
    def from_arrays(G, mu) -> "ContactSet":
        """Build from a ``(k, d, 2)`` array and a scalar or ``(k,)`` friction."""
        G = np.asarray(G, dtype=float)
        if G.ndim != 3 or G.shape[2] != 2:
            raise InputError(f"G must have shape (k, d, 2), got {G.shape}")
        mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1]).copy()
        return ContactSet(G, mu)


def friction_of(obj: ArticulatedObject, mu=None) -> float:
    """The friction to use: ``mu`` when given (checked: a finite number ≥ 0), else the object's."""
    return obj.friction if mu is None else nonnegative_friction(mu, "friction")


def distinct_primitives(k: int, mu: float) -> int:
    """Distinct primitive wrenches of ``k`` contacts: ``2k``, or ``k`` when frictionless."""
    return k if mu == 0 else 2 * k


def gather_rows(pairs: np.ndarray, table, shape: tuple) -> np.ndarray:
    """Rows ``table(link)[index]`` ``(k, *shape)`` of ``pairs`` ``(k, 2)``, in grasp order (each link's table once)."""
    tables: dict = {}  # rows of the cached per-link tables: the numbers the regions test
    rows = [(tables[link] if link in tables else tables.setdefault(link, table(link)))[j] for link, j in pairs.tolist()]
    return np.stack(rows) if rows else np.zeros((0, *shape))


def contact_set(obj: ArticulatedObject, contacts, basis=DEFAULT_BASIS,
                mu: float | None = None) -> ContactSet:
    """ContactSet of ``contacts`` (pairs ``(link, index)``) on ``obj``, in grasp order."""
    pairs = np.asarray(list(contacts), dtype=int).reshape(-1, 2)
    basis = resolve_basis(obj, basis)
    mu = float(friction_of(obj, mu))
    G = gather_rows(pairs, lambda link: link_wrench_maps(obj, link, basis), (obj.dim, 2))
    P = gather_rows(pairs, lambda link: link_primitive_wrenches(obj, link, basis, mu), (2, obj.dim))
    return ContactSet.with_primitives(G, np.full(pairs.shape[0], mu), P)
