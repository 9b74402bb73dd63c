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

What is the same in both dimensions is in :mod:`icr_opt.wrench`: the contact
set (``ContactSet3D`` is :class:`~icr_opt.wrench.ContactSet`), the pyramids
and caps (:func:`~icr_opt.wrench.pyramid_primitives`,
:func:`~icr_opt.wrench.cap_support`, re-exported here) and the cache of the
per-link tables.
"""

from __future__ import annotations

import numpy as np

from .choices import DEFAULT_CONE_EDGES, MAX_CONE_EDGES  # defined there for the CLI's parser
from .errors import InputError
from .kinematics import as_basis
from .mesh_tables import LazyRows, ring_expansion
from .model import nonnegative_friction, positive_number
from .object3d import Object3D
from .wrench import (
    ContactSet,
    _link_store,
    cap_support,
    check_cone_edges,
    cone_edge_count,
    friction_of,
    gather_rows,
    link_table,
    pyramid_primitives,
)

#: The one contact set of both dimensions, under its 3D name (``cone_edges`` is its pyramid).
ContactSet3D = ContactSet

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
    """:func:`force_maps` of every vertex of ``link``; shape ``(V, d, 3)`` (:func:`~icr_opt.wrench.link_table`)."""
    L, mesh = positive_number(torque_length, "torque_length"), obj.links[int(link)]
    return link_table(obj, ("force_maps", int(link), float(L)),
                      lambda: force_maps(obj, int(link), mesh.vertices, mesh.normals, L))


def link_pyramids(obj: Object3D, link: int, mu, cone_edges: int = DEFAULT_CONE_EDGES,
                  torque_length: float = 1.0) -> np.ndarray:
    """:func:`pyramid_primitives` of every vertex of ``link``, shape ``(V, E, d)`` (cached like the force maps)."""
    key = _pyramid_key(link, mu, cone_edges, torque_length)
    return link_table(obj, key, lambda: pyramid_primitives(link_force_maps(obj, link, key[4]), key[2], key[3]))


def _pyramid_key(link, mu, cone_edges, torque_length) -> tuple:
    return ("pyramids", int(link), float(nonnegative_friction(mu, "friction")), check_cone_edges(cone_edges),
            float(positive_number(torque_length, "torque_length")))


#: Links with more vertices than this get their per-vertex tables row by row (:func:`lazy_force_maps`); smaller
#: ones all at once (measured in benchmarks/bench_icr3d_steps.py: at 20,000 vertices the whole tables cost less
#: than a growth's calls for its rows, at 80,000 more).  A performance switch: no effect on answers.
LAZY_TABLES_ABOVE = 50_000


def _whole_or_rows(obj: Object3D, key: tuple, whole, rows):
    """The whole table ``key`` when it is cached already or its link has at most :data:`LAZY_TABLES_ABOVE`
    vertices (``whole()``), else the :class:`~icr_opt.mesh_tables.LazyRows` ``rows()`` (kept on the object)."""
    full = (_link_store(obj) or {}).get(key)
    if full is not None:
        return full
    return whole() if obj.links[key[1]].size <= LAZY_TABLES_ABOVE else link_table(obj, ("lazy", *key), rows)


def lazy_force_maps(obj: Object3D, link: int, torque_length: float = 1.0):
    """:func:`link_force_maps` row by row on demand (:class:`~icr_opt.mesh_tables.LazyRows`; ``table[js]``).

    Rows computed by :func:`force_maps` the first time they are asked for, the same numbers (both are
    row-wise), and kept on the object; the full table when that is cached or small (:func:`_whole_or_rows`).
    """
    L, link = positive_number(torque_length, "torque_length"), int(link)
    mesh = obj.links[link]
    return _whole_or_rows(obj, ("force_maps", link, float(L)), lambda: link_force_maps(obj, link, L), lambda: LazyRows(
        mesh.size, (obj.dim, 3), lambda idx: force_maps(obj, link, mesh.vertices[idx], mesh.normals[idx], L),
        ring_expansion(mesh.indptr, mesh.indices)))


def lazy_pyramids(obj: Object3D, link: int, mu, cone_edges: int = DEFAULT_CONE_EDGES, torque_length: float = 1.0):
    """:func:`link_pyramids` row by row on demand, from :func:`lazy_force_maps` (as that is from the maps)."""
    key = _pyramid_key(link, mu, cone_edges, torque_length)
    _, link, mu, M, L = key
    mesh = obj.links[link]

    def rows():
        G = lazy_force_maps(obj, link, L)
        return LazyRows(len(G), (cone_edge_count(mu, M), obj.dim), lambda idx: pyramid_primitives(G[idx], mu, M),
                        ring_expansion(mesh.indptr, mesh.indices))

    return _whole_or_rows(obj, key, lambda: link_pyramids(obj, link, mu, M, L), rows)


def contact_set_3d(obj: Object3D, pairs, mu: float | None = None, torque_length: float = 1.0,
                   cone_edges: int = DEFAULT_CONE_EDGES) -> ContactSet:
    """The :class:`~icr_opt.wrench.ContactSet` of ``pairs`` ``(link, vertex)`` in grasp order."""
    pairs, mu = np.asarray(list(pairs), dtype=int).reshape(-1, 2), float(friction_of(obj, mu))
    G = gather_rows(pairs, lambda link: lazy_force_maps(obj, link, torque_length), (obj.dim, 3))
    return ContactSet(G, np.full(pairs.shape[0], mu), check_cone_edges(cone_edges))
