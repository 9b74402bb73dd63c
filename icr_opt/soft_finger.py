"""Soft-finger contacts in 3D: a contact also resists a moment about its normal, ``|τ_n| ≤ γ f_n`` (docs/concepts.md §10).

``γ`` (``torsion``) is a length: the torsional friction coefficient times the
contact radius; ``γ = 0`` is the point contact.  The moment ``τ_n`` about the
inward unit normal ``n`` at a contact on link ``i`` has the generalized wrench
``τ_n Gm`` with (the rotational rows of the transposed Jacobian, see
:mod:`icr_opt.wrench3d`; ``L`` is ``torque_length``)::

    Gm[0:3] = 0
    Gm[3:6] = n / L
    Gm[5 + j] = axis_j · n / L     revolute link j, i == j or a descendant of j
              = 0                  prismatic link j, or otherwise

Two models of the contact's wrench set with unit normal force:

* polyhedral (the ``hull`` backend): the ``M`` pyramid edges ``e``, each
  taken with ``+γ Gm`` and ``−γ Gm``: ``2M`` primitives per contact, shape
  ``(k, 2M, d)`` (edges ``0..M−1`` with ``+γ``, then ``M..2M−1`` with ``−γ``);
* exact (the ``conic`` backend): ``{G [1; μ τ] + γ σ Gm : ‖τ‖ ≤ 1, |σ| ≤ 1}``,
  the cap of the circular cone plus a segment, whose support in ``u`` is
  ``u · G n + μ ‖(u · G t₁, u · G t₂)‖ + γ |u · Gm|``.  The pyramid's set lies
  inside it, and the exact set lies inside the polyhedral one of the
  circumscribed pyramid (friction ``μ / cos(π/M)``), so
  ``Q_hull(M, μ, γ) ≤ Q_exact(μ, γ) ≤ Q_hull(M, μ / cos(π/M), γ)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .backends.base import ForceClosureResult
from .errors import InputError
from .tolerance import DEFAULT, Tolerances, column_scales, rank_from_singular_values
from .wrench3d import ContactSet3D, pyramid_primitives

__all__ = ["SoftContactSet3D", "check_torsion", "moment_maps", "soft_contact_set", "soft_force_closure",
           "soft_primitives"]


def check_torsion(torsion, k: int, field: str = "torsion") -> np.ndarray:
    """``torsion`` (a number or one per contact) as a finite ``(k,)`` array ≥ 0, else an InputError on ``field``."""
    try:
        g = np.broadcast_to(np.asarray(torsion, dtype=float), (k,)).copy()
    except (TypeError, ValueError):
        raise InputError(f"torsion must be a number or one per contact ({k}), got {torsion!r}", field=field) from None
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise InputError(f"torsion must be finite and ≥ 0, got {torsion!r}", field=field)
    return g


def moment_maps(obj, pairs, torque_length: float = 1.0) -> np.ndarray:
    """``Gm`` ``(k, d)``: the generalized wrench of a unit moment about each contact's inward normal (module docstring)."""
    pairs = np.asarray(list(pairs), dtype=int).reshape(-1, 2)
    L = float(torque_length)
    out = np.zeros((pairs.shape[0], obj.dim))
    anc = obj.ancestry()
    for c, (link, v) in enumerate(pairs.tolist()):
        n = np.asarray(obj.links[link].normals[v], dtype=float)
        out[c, 3:6] = n / L
        for j in np.flatnonzero(anc[link][1:]) + 1:
            jt = obj.joints[j]
            if jt.kind == "revolute":
                out[c, 5 + j] = float(np.dot(jt.axis, n)) / L
    return out


def soft_primitives(pyramid: np.ndarray, Gm: np.ndarray, torsion: np.ndarray) -> np.ndarray:
    """``(k, 2M, d)``: the pyramid edges ``(k, M, d)`` plus and minus ``γ Gm`` (module docstring)."""
    shift = (np.asarray(torsion, dtype=float)[:, None] * np.asarray(Gm, dtype=float))[:, None, :]
    return np.concatenate([pyramid + shift, pyramid - shift], axis=1)


def soft_contact_set(cs, Gm: np.ndarray, torsion: np.ndarray) -> "SoftContactSet3D":
    """A :class:`SoftContactSet3D` with the force maps, friction and ``cone_edges`` of ``cs`` (a ContactSet3D)."""
    return SoftContactSet3D(cs.G, cs.mu, cs.cone_edges, np.asarray(Gm, dtype=float), np.asarray(torsion, dtype=float))


@dataclass(frozen=True, eq=False)
class SoftContactSet3D(ContactSet3D):
    """A 3D contact set with soft fingers: ``Gm`` ``(k, d)`` (:func:`moment_maps`) and ``torsion`` ``(k,)``.

    ``primitives`` are the ``2M`` soft primitives per contact
    (:func:`soft_primitives`); ``points`` flattens them (row ``2M c + e``).
    """

    Gm: np.ndarray | None = None
    torsion: np.ndarray | None = None

    @property
    def edges(self) -> int:
        """Primitives per contact: twice the pyramid's."""
        return 2 * super().edges

    @cached_property
    def primitives(self) -> np.ndarray:
        """Soft primitives, shape (k, 2E, d) (computed once, read-only)."""
        p = soft_primitives(pyramid_primitives(self.G, self.mu, self.cone_edges), self.Gm, self.torsion)
        p.setflags(write=False)
        return p


def soft_force_closure(cs, tol: Tolerances = DEFAULT) -> ForceClosureResult:
    """Force closure on the exact soft-finger sets (the ``conic`` backend; module docstring).

    ``max t  s.t.  Σ_c G_c [f_n; μ τ] + γ σ Gm_c = 0, Σ f_n = 1, ‖τ_c‖ ≤ f_n,c − t, |σ_c| ≤ f_n,c − t``
    in column-normalized coordinates (:func:`icr_opt.backends.conic.measure_problems.fc_soft`).
    FC iff the columns span ``R^d`` and ``t* > tol.margin``.  The certificate
    is the contact forces ``[f_n, f₁, f₂, τ_n]`` per contact (``multipliers``,
    ``(4k,)``) or the direction ``u`` the dual gives (checked: its exact
    support over every contact's set, :func:`icr_opt.measures.cone_support`, is reported as the margin bound).
    """
    import icr_opt.backends.conic.measure_problems as measure_problems

    from .measures import cone_support

    t0 = time.perf_counter()
    G, mu = np.asarray(cs.G, dtype=float), np.asarray(cs.mu, dtype=float)
    k, d = G.shape[0], G.shape[1]
    g = np.asarray(cs.torsion, dtype=float)
    C = np.concatenate([G[:, :, 0], mu[:, None] * G[:, :, 1], mu[:, None] * G[:, :, 2], g[:, None] * cs.Gm])
    D = column_scales(C)
    s = np.linalg.svd(C / D, compute_uv=False) if k else np.zeros(0)
    rank = rank_from_singular_values(s, tol.rank_rtol) if k else 0

    def result(fc, margin, forces=None, u=None):
        return ForceClosureResult(bool(fc), float(margin), int(rank), d, "conic", forces, u, tol,
                                  {"total": time.perf_counter() - t0})

    if rank < d:
        _, _, vt = np.linalg.svd(C / D, full_matrices=True)
        u = vt[-1] / D
        return result(False, 0.0, u=u / np.linalg.norm(u))
    # the origin outside the affine hull {Σ G_c [f_n; μτ] + γ σ Gm_c : Σ f_n = 1}: the SOCP is infeasible, and
    # the null vector (u, c) of [columns; Σ f_n] is a hyperplane u · w = −c holding every contact's set
    A = np.concatenate([(C / D).T, np.concatenate([np.ones(k), np.zeros(3 * k)])[None, :]])  # (d + 1, 4k)
    _, sa, va = np.linalg.svd(A.T, full_matrices=True)
    if rank_from_singular_values(sa, tol.rank_rtol) < d + 1:
        y = va[-1]
        u = y[:d] / D * (1.0 if y[d] >= 0 else -1.0)   # u · G_c n = −|c| < 0 for every contact
        return result(False, float("-inf"), u=u / np.linalg.norm(u))
    t_star, forces, y = measure_problems.fc_soft(G / D[None, :, None], mu, cs.Gm / D, g, tol)
    if t_star > tol.margin:
        return result(True, t_star, forces=forces.reshape(-1))
    support = cone_support(G, mu, cs.Gm, g, linf=False)
    cands = [c / D for c in (y, -y) if np.linalg.norm(c) > 0] or [np.eye(d)[0]]
    cands = [c / np.linalg.norm(c) for c in cands]
    best = min(cands, key=lambda c: support(c)[0])
    return result(False, t_star, u=best)
