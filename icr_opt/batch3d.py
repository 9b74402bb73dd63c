"""Certify many grasps of one 3D (mesh) object at once: the 3D branch of :func:`~icr_opt.batch.certify_many`.

The answers are :func:`~icr_opt.analysis.analyze_grasp`'s, grasp by grasp,
on the same cone model (the ``hull`` backend's friction pyramid of
``cone_edges`` edges, or the exact circular cones of a backend with
``exact_circular``); only the work is organised differently:

1. the force maps ``G`` of every contact of every grasp are gathered from
   the per-link tables (:func:`~icr_opt.wrench3d.link_force_maps`) by one
   fancy-indexing step per number of contacts, and the pyramid edges of all
   of them by one broadcast (:func:`~icr_opt.wrench3d.pyramid_primitives`,
   elementwise: the numbers a single grasp's
   :class:`~icr_opt.wrench3d.ContactSet3D` holds);
2. a numpy screen proves many grasps not FC: the separating direction
   ``u`` of :func:`icr_opt.batch_screen._separated` (``u · x̂_i <
   -SCREEN_GAP`` for every column-normalized pyramid edge ``x̂_i``).  For
   the exact cones the pyramid is only inscribed, so ``u`` counts only when
   it separates every contact's whole circular cone too: its exact cap
   support (:meth:`~icr_opt.wrench3d.ContactSet3D.cap_support`) is below
   ``-SCREEN_GAP`` times the grasp's wrench scale.  Either way the origin
   lies outside the cone model's hull by a clear gap: not FC and ``Q = 0``
   for every backend.  Their margins (and certificates) are the backend's
   own: computed on first read of :attr:`BatchCertification.margin
   <icr_opt.batch.BatchCertification.margin>`, or at once with
   ``certificates`` (the screen is then skipped: ``analyze_grasp``'s
   certificate is the nearest facet's normal);
3. every other grasp is decided through the Backend protocol on its
   ``ContactSet3D`` (``facets`` when cheap, ``force_closure``, ``quality``),
   exactly as ``analyze_grasp`` does: same numbers, and a solver failure
   raises (:class:`~icr_opt.errors.SolverError`, the message naming
   ``grasps[i]``), never a verdict.

Soft fingers and the measures other than ``l1`` stay on the per-grasp path
of ``certify_many``.
"""

from __future__ import annotations

import numpy as np

from .analysis import as_grasp
from .batch_screen import _column_scales, _row_scale, _separated, _singular_values
from .errors import solver_context
from .model import nonnegative_friction
from .tolerance import DEFAULT, QUALITY_REL_GAP, SCREEN_GAP, Tolerances, rank_from_singular_values
from .wrench3d import (
    ContactSet3D,
    basis_3d,
    check_cone_edges,
    link_force_maps,
    pyramid_primitives,
)

__all__ = ["certify_mesh_grasps", "gather_force_maps_3d"]


def gather_force_maps_3d(obj, pairs: np.ndarray, torque_length: float = 1.0) -> np.ndarray:
    """Force maps of many grasps with the same number of contacts on a 3D object.

    Parameters
    ----------
    pairs : ndarray of int, shape (B, k, 2)
        ``(link, vertex)`` of every contact (checked by the caller).

    Returns
    -------
    ndarray, shape (B, k, d, 3)
        ``G[b, c]``: the rows of :func:`~icr_opt.wrench3d.link_force_maps` (columns ``n, t₁, t₂``).
    """
    tables = [link_force_maps(obj, i, torque_length) for i in range(obj.n_links)]
    offsets = np.concatenate([[0], np.cumsum([t.shape[0] for t in tables])]).astype(np.int64)
    table = np.concatenate(tables, axis=0)
    return table[offsets[pairs[..., 0]] + pairs[..., 1]]


def _screen(P: np.ndarray, G: np.ndarray, mu: float, exact: bool) -> tuple[np.ndarray, np.ndarray]:
    """Grasps proven not FC on the cone model, and their unit separating directions: (B,) and (B, d).

    ``P`` (B, N, d) pyramid edges, ``G`` (B, k, d, 3) force maps; ``exact``:
    the model is the circular cones (the direction must separate each whole cone).
    """
    sep, U = _separated(P)
    if exact and sep.any():
        j = np.flatnonzero(sep)
        # cap support of contact c along u_b: u·G n + μ ‖(u·G t₁, u·G t₂)‖ (icr_opt.wrench3d.cap_support)
        A = np.einsum("bd,bkdj->bkj", U[j], G[j])
        sup = A[:, :, 0] + mu * np.linalg.norm(A[:, :, 1:], axis=2)
        sep[j] = sup.max(axis=1) < -SCREEN_GAP * _row_scale(P[j])
    return sep, U


def certify_mesh_grasps(obj, grasps, be, *, basis="auto", mu: float | None = None, tol: Tolerances = DEFAULT,
                        certificates: bool = False, cone_edges: int = 8, screen: bool = True) -> dict:
    """Force closure, ``Q``, margin and rank of many grasps of a 3D object (``analyze_grasp``'s, l1, point contacts).

    Parameters
    ----------
    obj : Object3D
    grasps : sequence of Grasp or of lists of ``(link, vertex)``
        Checked as ``analyze_grasp`` checks one grasp (an InputError names the contact).
    be : Backend
        From :func:`~icr_opt.backends.get_backend`.
    basis, mu, tol, cone_edges
        As for ``analyze_grasp`` (``basis`` ``auto`` or ``relative``, with its torque length).
    certificates : bool
        Return each grasp's certificate (the screen is skipped: the backend's own).
    screen : bool
        False: every grasp through the backend (the reference the tests compare with).

    Returns
    -------
    dict or None
        None when a grasp carries soft-finger torsion (``certify_many`` then goes grasp by grasp);
        ``force_closure`` (B,) bool, ``quality``, ``margin``, ``scale`` (B,), ``rank`` (B,) int,
        ``certificates`` (list or None), ``pending`` (None, or ``(indices, compute)``: the margins
        of the screened grasps, computed by ``compute()`` when first read).
    """
    torque_length = basis_3d(basis)
    edges = check_cone_edges(cone_edges)
    mu_value = obj.friction if mu is None else nonnegative_friction(mu, "friction")
    resolved = [as_grasp(g).resolve(obj) for g in grasps]
    if any(c.torsion is not None for g in resolved for c in g.contacts):  # a grasp file's soft fingers
        return None
    pairs_of = [np.asarray(g.pairs(), dtype=np.int64).reshape(-1, 2) for g in resolved]
    B, d = len(pairs_of), obj.dim
    out = {"force_closure": np.zeros(B, dtype=bool), "quality": np.zeros(B), "margin": np.full(B, np.nan),
           "rank": np.zeros(B, dtype=int), "scale": np.ones(B), "certificates": [None] * B if certificates else None,
           "pending": None}
    exact = bool(be.exact_circular)
    screened: list = []  # (grasp index, its ContactSet3D): margins from the backend when first read
    by_k: dict = {}
    for b, a in enumerate(pairs_of):
        by_k.setdefault(a.shape[0], []).append(b)
    for k, members in by_k.items():
        idx = np.array(members)
        if k:
            G = gather_force_maps_3d(obj, np.stack([pairs_of[b] for b in members]), torque_length)  # (b, k, d, 3)
        else:
            G = np.zeros((idx.size, 0, d, 3))
        mus = np.full(k, float(mu_value))
        sets = [ContactSet3D(G[i], mus, edges) for i in range(idx.size)]
        E = sets[0].edges if k else edges
        P = pyramid_primitives(G.reshape(-1, d, 3), float(mu_value), edges).reshape(idx.size, k * E, d)
        out["scale"][idx] = _row_scale(P)
        sep = np.zeros(idx.size, dtype=bool)
        if screen and not certificates and k:
            sep, _ = _screen(P, G, float(mu_value), exact)
        if sep.any():
            j = idx[sep]
            out["force_closure"][j], out["quality"][j] = False, 0.0
            sv = _singular_values(P[sep] / _column_scales(P[sep])[:, None, :])
            out["rank"][j] = rank_from_singular_values(sv, tol.rank_rtol)
            screened.extend((int(b), sets[i]) for i, b in zip(np.flatnonzero(sep), j))
        for i in np.flatnonzero(~sep):
            b = int(idx[i])
            cs = sets[i]
            with solver_context(f"grasps[{b}] {pairs_of[b].tolist()} ({be.name} backend)"):
                F = be.facets(cs, tol) if be.cheap_facets else None
                fc = be.force_closure(cs, tol, F)
                q = (be.quality(cs, tol, F, fc=fc, rel_gap=QUALITY_REL_GAP) if exact and cs.tangent_dim == 2
                     else be.quality(cs, tol, F, fc=fc))
            out["force_closure"][b], out["quality"][b] = bool(fc.force_closure), float(q.quality)
            out["margin"][b], out["rank"][b] = float(fc.margin), int(fc.rank)
            if certificates:
                out["certificates"][b] = fc.certificate()
    if screened:
        def margins(groups=tuple(screened)):
            values = []
            for b, cs in groups:
                with solver_context(f"grasps[{b}] ({be.name} backend)"):
                    values.append(float(be.force_closure(cs, tol, be.facets(cs, tol) if be.cheap_facets
                                                         else None).margin))
            return np.array(values)

        out["pending"] = (np.array([b for b, _ in screened]), margins)
    return out
