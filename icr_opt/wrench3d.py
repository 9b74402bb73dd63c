"""3D generalized wrenches, tangent frames and pyramid primitives (see ``docs/three_d.md``).

Wrench of a force ``f`` at ``p`` on link ``i`` (the transposed contact
Jacobian, ``W = J_i(p)ᵀ f``), shape ``(d,)`` with ``d = 6 + n − 1``::

    W[0:3] = f
    W[3:6] = (p − origin) × f / L
    W[5 + j] = axis_j · ((p − at_j) × f) / L   revolute link j, i == j or a descendant of j
             = axis_j · f                        prismatic link j, same condition
             = 0                                 otherwise

``L`` is ``torque_length`` (default 1): it divides the rotational
components only.

Tangent frame (fixed, so results are reproducible across tools): for an
inward unit normal ``n``, ``a = e_x`` unless ``|n_x| ≥ 0.9``, then ``a = e_y``;
``t₁ = (n × a) / ‖n × a‖``, ``t₂ = n × t₁``.

Force maps ``G`` ``(m, d, 3)``: columns are the wrenches of ``n``, ``t₁``,
``t₂``; a contact force ``f_n n + f₁ t₁ + f₂ t₂`` has wrench ``G @ [f_n, f₁, f₂]``.
Primitive wrenches (the inscribed pyramid of ``M = cone_edges`` edges, unit
normal component): edge ``e`` is ``n + μ (cos(2πe/M) t₁ + sin(2πe/M) t₂)``,
shape ``(m, M, d)``.  Frictionless contacts (``μ = 0``): the cone is the
normal ray, one primitive ``G n`` per contact (shape ``(m, 1, d)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .choices import DEFAULT_CONE_EDGES, MAX_CONE_EDGES  # defined there for the CLI's parser
from .errors import InputError
from .kinematics import WrenchBasis, as_basis
from .mesh_tables import LazyRows, cached_table, ring_expansion
from .model import nonnegative_friction, positive_number
from .object3d import Object3D
from .wrench import ContactSet

__all__ = [
    "DEFAULT_CONE_EDGES",
    "MAX_CONE_EDGES",
    "basis_3d",
    "cap_support",
    "ContactSet3D",
    "check_cone_edges",
    "cone_edge_count",
    "contact_set_3d",
    "force_maps",
    "generalized_wrenches",
    "jacobian_transpose",
    "link_force_maps",
    "link_pyramids",
    "lazy_force_maps",
    "lazy_pyramids",
    "pyramid_primitives",
    "tangent_frames",
]




def basis_3d(basis) -> float:
    """The ``torque_length`` of ``basis`` for a 3D object, whose one basis is the Jacobian (relative) one.

    ``auto`` and ``relative`` are accepted; ``absolute`` (link angles) is an InputError.
    """
    b = as_basis(basis)
    if b.kind == "absolute":
        raise InputError("the absolute basis (link angles) is not defined for 3D objects; use 'relative' or 'auto'",
                         field="basis")
    return b.torque_length


def mesh_contacts(obj: Object3D, pairs, basis, mu, cone_edges) -> tuple:
    """(ContactSet3D, the basis used) of ``pairs`` on a 3D object; ``basis`` ``auto`` or ``relative``."""
    torque_length = basis_3d(basis)
    cs = contact_set_3d(obj, pairs, mu, torque_length, check_cone_edges(cone_edges))
    return cs, WrenchBasis("relative", torque_length)


def cap_support(G: np.ndarray, mu, U: np.ndarray) -> np.ndarray:
    """Exact support of each cap in each direction.

    Parameters
    ----------
    G : ndarray, shape (k, d, 3)
    mu : float or ndarray, shape (k,)
    U : ndarray, shape (r, d)
        Directions (any length).

    Returns
    -------
    ndarray, shape (r, k)
        ``max {u · w : w in cap c} = u · G_c n + μ_c ‖(u · G_c t₁, u · G_c t₂)‖``.
    """
    G = np.asarray(G, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])
    U = np.atleast_2d(np.asarray(U, dtype=float))
    P = np.einsum("rd,kdj->rkj", U, G)  # (r, k, 3)
    return P[:, :, 0] + mu[None, :] * np.linalg.norm(P[:, :, 1:], axis=2)


def check_cone_edges(m) -> int:
    """``m`` as an int if it is an integer in ``3..MAX_CONE_EDGES``, else an InputError."""
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 3 <= m <= MAX_CONE_EDGES:
        raise InputError(f"cone_edges must be an integer in 3..{MAX_CONE_EDGES}, got {m!r}", field="cone_edges")
    return int(m)


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fixed tangent frame ``(t₁, t₂)`` of unit normals ``(m, 3)``; each ``(m, 3)``, unit, ``n, t₁, t₂`` right-handed."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    a = np.zeros_like(n)
    use_y = np.abs(n[:, 0]) >= 0.9
    a[~use_y, 0] = 1.0
    a[use_y, 1] = 1.0
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(n, t1)
    return t1, t2


def _skew_rows(r: np.ndarray) -> np.ndarray:
    """``S`` ``(m, 3, 3)`` with ``S @ f = r × f``."""
    S = np.zeros(r.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -r[..., 2], r[..., 1]
    S[..., 1, 0], S[..., 1, 2] = r[..., 2], -r[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -r[..., 1], r[..., 0]
    return S


def jacobian_transpose(obj: Object3D, link: int, points: np.ndarray, torque_length: float = 1.0) -> np.ndarray:
    """``Jᵀ`` of ``points`` ``(m, 3)`` on ``link``: ``W = Jᵀ f``, shape ``(m, d, 3)``."""
    L = positive_number(torque_length, "torque_length")
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    m, d = P.shape[0], obj.dim
    JT = np.zeros((m, d, 3))
    JT[:, 0:3, :] = np.eye(3)
    JT[:, 3:6, :] = _skew_rows(P - obj.origin) / L
    anc = obj.ancestry()[link]
    for j in np.flatnonzero(anc[1:]) + 1:
        jt = obj.joints[j]
        if jt.kind == "revolute":
            # axis · ((p − at) × f) = (axis × (p − at)) · f
            JT[:, 5 + j, :] = np.cross(jt.axis[None, :], P - jt.at) / L
        else:
            JT[:, 5 + j, :] = jt.axis
    return JT


def generalized_wrenches(obj: Object3D, link: int, points: np.ndarray, forces: np.ndarray,
                         torque_length: float = 1.0) -> np.ndarray:
    """Wrenches ``(m, d)`` of forces ``(m, 3)`` at ``points`` ``(m, 3)`` on ``link``."""
    F = np.asarray(forces, dtype=float).reshape(-1, 3)
    return np.einsum("mdi,mi->md", jacobian_transpose(obj, link, points, torque_length), F)


def force_maps(obj: Object3D, link: int, points: np.ndarray, normals: np.ndarray,
               torque_length: float = 1.0) -> np.ndarray:
    """Force maps ``G`` ``(m, d, 3)``: wrenches of ``n``, ``t₁``, ``t₂`` (module docstring)."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    t1, t2 = tangent_frames(n)
    frame = np.stack([n, t1, t2], axis=2)  # (m, 3, 3), columns n, t1, t2
    return jacobian_transpose(obj, link, points, torque_length) @ frame


def link_force_maps(obj: Object3D, link: int, torque_length: float = 1.0) -> np.ndarray:
    """:func:`force_maps` of every vertex of ``link``; shape ``(V, d, 3)``.

    Computed once per object, link and ``torque_length``, then shared
    (read-only): slice it rather than recomputing.
    """
    L = positive_number(torque_length, "torque_length")
    cache = obj.__dict__.setdefault("_force_maps", {})
    key = (int(link), float(L))
    G = cache.get(key)
    if G is None:
        M = obj.links[int(link)]
        G = force_maps(obj, int(link), M.vertices, M.normals, L)
        G.setflags(write=False)
        cache[key] = G
    return G


def link_pyramids(obj: Object3D, link: int, mu, cone_edges: int = DEFAULT_CONE_EDGES,
                  torque_length: float = 1.0) -> np.ndarray:
    """:func:`pyramid_primitives` of every vertex of ``link``, shape ``(V, E, d)`` (cached like the force maps)."""
    mu = nonnegative_friction(mu, "friction")
    M = check_cone_edges(cone_edges)
    cache = obj.__dict__.setdefault("_pyramids", {})
    key = (int(link), float(mu), M, float(positive_number(torque_length, "torque_length")))
    P = cache.get(key)
    if P is None:
        P = pyramid_primitives(link_force_maps(obj, link, torque_length), mu, M)
        P.setflags(write=False)
        cache[key] = P
    return P


#: Links with more vertices than this get their per-vertex tables row by row (:func:`lazy_force_maps`); smaller
#: ones all at once (measured in benchmarks/bench_icr3d_steps.py: at 20,000 vertices the whole tables cost less
#: than a growth's calls for its rows, at 80,000 more).  A performance switch: no effect on answers.
LAZY_TABLES_ABOVE = 50_000


def lazy_force_maps(obj: Object3D, link: int, torque_length: float = 1.0):
    """:func:`link_force_maps` row by row on demand (:class:`~icr_opt.mesh_tables.LazyRows`; ``table[js]``).

    The full table when it is cached already or the link has at most :data:`LAZY_TABLES_ABOVE` vertices;
    else rows computed by :func:`force_maps` the first time they are asked for, the same numbers (both are
    row-wise), and kept on the object.
    """
    L = positive_number(torque_length, "torque_length")
    link = int(link)
    full = obj.__dict__.get("_force_maps", {}).get((link, float(L)))
    mesh = obj.links[link]
    if full is not None or mesh.size <= LAZY_TABLES_ABOVE:
        return link_force_maps(obj, link, L) if full is None else full
    return cached_table(obj, "_lazy_force_maps", (link, float(L)), lambda: LazyRows(
        mesh.size, (obj.dim, 3), lambda idx: force_maps(obj, link, mesh.vertices[idx], mesh.normals[idx], L),
        ring_expansion(mesh.indptr, mesh.indices)))


def lazy_pyramids(obj: Object3D, link: int, mu, cone_edges: int = DEFAULT_CONE_EDGES, torque_length: float = 1.0):
    """:func:`link_pyramids` row by row on demand, from :func:`lazy_force_maps` (as that is from the maps)."""
    mu = nonnegative_friction(mu, "friction")
    M = check_cone_edges(cone_edges)
    link = int(link)
    key = (link, float(mu), M, float(positive_number(torque_length, "torque_length")))
    full = obj.__dict__.get("_pyramids", {}).get(key)
    if full is not None or obj.links[link].size <= LAZY_TABLES_ABOVE:
        return link_pyramids(obj, link, mu, M, torque_length) if full is None else full
    G, mesh = lazy_force_maps(obj, link, torque_length), obj.links[link]
    return cached_table(obj, "_lazy_pyramids", key, lambda: LazyRows(
        len(G), (cone_edge_count(mu, M), obj.dim), lambda idx: pyramid_primitives(G[idx], mu, M),
        ring_expansion(mesh.indptr, mesh.indices)))


def cone_edge_count(mu, cone_edges: int = DEFAULT_CONE_EDGES) -> int:
    """Edges per contact of the pyramids: ``cone_edges``, or 1 when every ``μ`` is 0 (frictionless: the normal ray)."""
    M = check_cone_edges(cone_edges)
    mu = np.asarray(mu, dtype=float)
    return 1 if mu.size and np.all(mu == 0) else M


def pyramid_primitives(G: np.ndarray, mu, cone_edges: int = DEFAULT_CONE_EDGES) -> np.ndarray:
    """Edges of the inscribed friction pyramid: ``(m, M, d)`` from ``G`` ``(m, d, 3)``.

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


@dataclass(frozen=True, eq=False)
class ContactSet3D(ContactSet):
    """The contacts of one 3D grasp: a :class:`~icr_opt.wrench.ContactSet` whose force maps have three columns.

    Attributes
    ----------
    G : ndarray, shape (k, d, 3)
        Force maps (module docstring).
    mu : ndarray, shape (k,)
    cone_edges : int
        ``M``, edges of the pyramid the ``hull`` backend uses (1 is used
        when every contact is frictionless, :attr:`edges`).

    ``k``, ``dim`` and ``points`` (the primitives flattened contact-major,
    ``(k·E, d)``, row ``E c + e``) are the 2D contact set's.
    """

    cone_edges: int = DEFAULT_CONE_EDGES

    #: The m edges of a pyramid share their normal component: a very degenerate hull, so the ``hull`` backend
    #: asks Qhull for unmerged facets first (docs/three_d.md).
    degenerate_hull = True

    @property
    def exact_primitives(self) -> bool:
        """The pyramid is the friction cone only when every contact is frictionless (the cone is its ray)."""
        return bool(self.k == 0 or np.all(self.mu == 0))

    def cap_support(self, U: np.ndarray) -> np.ndarray:
        """Exact support ``(r, k)`` of each contact's cap (unit normal force, circular cone) along ``U`` ``(r, d)``."""
        return cap_support(self.G, self.mu, U)

    @property
    def edges(self) -> int:
        """Primitives per contact: ``cone_edges``, or 1 when frictionless."""
        return cone_edge_count(self.mu, self.cone_edges) if self.k else int(self.cone_edges)

    @cached_property
    def primitives(self) -> np.ndarray:
        """Pyramid edge wrenches, shape (k, E, d) with ``E = edges`` (computed once, read-only)."""
        p = pyramid_primitives(self.G, self.mu, self.cone_edges)
        p.setflags(write=False)
        return p


def contact_set_3d(obj: Object3D, pairs, mu: float | None = None, torque_length: float = 1.0,
                   cone_edges: int = DEFAULT_CONE_EDGES) -> ContactSet3D:
    """ContactSet3D of ``pairs`` ``(link, vertex)`` in grasp order."""
    pairs = np.asarray(list(pairs), dtype=int).reshape(-1, 2)
    mu = obj.friction if mu is None else nonnegative_friction(mu, "friction")
    G = np.zeros((pairs.shape[0], obj.dim, 3))
    for link in np.unique(pairs[:, 0]):  # rows of the cached per-link maps: the numbers the regions test
        rows = np.flatnonzero(pairs[:, 0] == link)
        G[rows] = lazy_force_maps(obj, int(link), torque_length)[pairs[rows, 1]]
    return ContactSet3D(G, np.full(pairs.shape[0], float(mu)), check_cone_edges(cone_edges))
