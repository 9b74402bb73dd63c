"""Certify a grasp on a 3D object: force closure, quality and the nearest facet.

Two backends answer the same questions:

* ``hull``: Qhull on the inscribed pyramids (``cone_edges`` edges per
  contact, :func:`icr_opt.wrench3d.pyramid_primitives`); exact for the
  pyramid, so ``Q_exact(μ cos(π/m)) ≤ Q_hull(m, μ) ≤ Q_exact(μ)``;
* ``conic``: the exact circular cones (:mod:`icr_opt.backends.conic.circular`): FC by an
  SOCP with a certificate, Q with proven lower and upper bounds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .analysis import GraspAnalysis
from .backends import get_backend
from .backends.base import ForceClosureResult, QualityResult
from .backends.conic import circular as conic
from .backends.hull import compute_facets, fc_margin
from .errors import InputError, solver_context
from .grasp import Grasp
from .object3d import Object3D
from .tolerance import DEFAULT, QUALITY_REL_GAP, Tolerances, wrench_scale
from .wrench import WrenchBasis, as_basis, with_torque_length
from .wrench3d import DEFAULT_CONE_EDGES, ContactSet3D, check_cone_edges, contact_set_3d

__all__ = ["BACKENDS_3D", "EXACT_CONES_3D", "exact_cones_3d", "GraspAnalysis3D", "analyze_grasp_3d", "backend_3d", "hull_certify", "resolve_grasp_3d"]

#: The 3D backends and their cone model: exact circular cones (the ``exact_circular`` flag of the backend of
#: that name: ``conic``) or friction pyramids (``hull``).  A table, so that choosing a model loads no backend.
EXACT_CONES_3D = {"hull": False, "conic": True}

BACKENDS_3D = tuple(EXACT_CONES_3D)


def basis_3d(basis) -> float:
    """The ``torque_length`` of ``basis`` for a 3D object, whose one basis is the Jacobian (relative) one.

    ``auto`` and ``relative`` are accepted; ``absolute`` (link angles) is an InputError.
    """
    b = as_basis(basis)
    if b.kind == "absolute":
        raise InputError("the absolute basis (link angles) is not defined for 3D objects; use 'relative' or 'auto'",
                         field="basis")
    return b.torque_length


def resolve_grasp_3d(grasp, obj: Object3D) -> Grasp:
    """Check every contact of ``grasp`` against ``obj``; snap ``point`` contacts to the nearest vertex."""
    return (grasp if isinstance(grasp, Grasp) else Grasp(grasp)).resolve(obj)


@dataclass(frozen=True, eq=False)
class GraspAnalysis3D(GraspAnalysis):
    """:class:`~icr_opt.analysis.GraspAnalysis` of a 3D grasp; adds ``cone_edges`` and the cone model.

    ``contact_set`` is a :class:`~icr_opt.wrench3d.ContactSet3D`; for
    ``conic`` the FC certificate is the contact forces ``[f_n, f₁, f₂]``.
    """

    cone_edges: int = DEFAULT_CONE_EDGES

    @property
    def exact_cones(self) -> bool:
        """Decided on exact circular cones (``conic``), not on friction pyramids of ``cone_edges`` edges (``hull``)."""
        return EXACT_CONES_3D[self.backend]

    def to_dict(self, obj=None) -> dict:
        out = super().to_dict(obj)
        out["space_dim"] = 3
        frictionless = self.contact_set.k > 0 and bool(np.all(self.contact_set.mu == 0))
        out["cone"] = "ray" if frictionless else "circular" if self.exact_cones else "pyramid"
        out["cone_edges"] = None if self.exact_cones else int(self.cone_edges)
        if self.exact_cones and self.fc.force_closure and self.fc.multipliers is not None:
            out["certificate"] = {"kind": "contact_forces",
                                  "forces": self.fc.multipliers.reshape(-1, 3).tolist()}
        return out


def hull_certify(cs: ContactSet3D, tol: Tolerances = DEFAULT):
    """(facets, ForceClosureResult, QualityResult) of the pyramid primitives by Qhull."""
    t0 = time.perf_counter()
    X = cs.points
    F = compute_facets(X, tol, unmerged_first=True)  # pyramids are very degenerate: Q0 first, docs/three_d.md
    margin, rank, u = fc_margin(X, F, tol)
    fc_ok = rank == cs.dim and margin > tol.margin
    t1 = time.perf_counter()
    fc = ForceClosureResult(fc_ok, margin, rank, cs.dim, "hull", None, None if fc_ok else u, tol, {"total": t1 - t0})
    if F.n_facets:
        k = F.nearest()
        normal, offset = F.normals[k].copy(), float(F.offsets[k])
    else:
        normal, offset = None, 0.0
    q = offset if fc_ok else 0.0
    qr = QualityResult(q, q, q if fc_ok else max(offset, 0.0), normal, offset, fc_ok, "hull", 0, {"total": t1 - t0})
    return F, fc, qr


def backend_3d(backend) -> str:
    """The name of ``backend`` (a name or a :class:`~icr_opt.backends.base.Backend` object) for a 3D object.

    3D objects have the ``hull`` (pyramids, Qhull) and ``conic`` (exact cones)
    backends; anything else is an :class:`~icr_opt.errors.InputError` on field ``backend``.
    """
    # a Backend object gives its name (else BackendNotFound, an InputError on field backend); a name is
    # checked without loading its module (conic's cvxpy is not needed in 3D)
    name = backend if isinstance(backend, str) else get_backend(backend).name
    if name not in BACKENDS_3D:
        raise InputError(f"unknown backend {name!r} for a 3D object (choose one of {', '.join(BACKENDS_3D)})",
                         field="backend")
    return name


def exact_cones_3d(backend) -> bool:
    """The 3D backend ``backend`` (checked by :func:`backend_3d`) decides exact cones, not pyramids."""
    return EXACT_CONES_3D[backend_3d(backend)]


def analyze_grasp_3d(obj: Object3D, grasp, *, backend="hull", basis="auto", mu: float | None = None,
                     tol: Tolerances = DEFAULT, cone_edges: int = DEFAULT_CONE_EDGES,
                     rel_gap: float = QUALITY_REL_GAP, torque_length: float | None = None) -> GraspAnalysis3D:
    """Force closure and quality of ``grasp`` on a 3D object.

    Parameters
    ----------
    obj : Object3D
    grasp : Grasp or list of (link, vertex)
    backend : ``"hull"`` (pyramids, Qhull) or ``"conic"`` (exact circular cones), or that Backend object
    basis : ``"auto"`` or ``"relative"`` (a 3D object's one basis) or a WrenchBasis of those kinds
    mu : friction overriding the object's
    tol : tolerances
    cone_edges : edges of the pyramid (``hull``)
    rel_gap : relative gap of the ``conic`` quality bounds (not reached: SolverError naming the grasp)
    torque_length : divides the rotational wrench components; None: the basis's (default 1)

    The options are keyword-only and those of :func:`icr_opt.analysis.analyze_grasp`, in its order.
    """
    backend = backend_3d(backend)
    torque_length = basis_3d(with_torque_length(basis, torque_length))
    cone_edges = check_cone_edges(cone_edges)
    g = resolve_grasp_3d(grasp, obj)
    cs = contact_set_3d(obj, g.pairs(), mu, torque_length, cone_edges)
    with solver_context(f"grasp {g.pairs()} ({backend} backend)"):  # a solver failure names the grasp
        if not EXACT_CONES_3D[backend]:  # friction pyramids: Qhull
            F, fc, q = hull_certify(cs, tol)
            pts = cs.primitives  # (k, M, d)
        else:
            F = None
            fc = conic.force_closure(cs, tol)
            q = conic.quality(cs, tol, rel_gap=rel_gap, fc=fc)
            pts = None
    on_facet: list = []
    if q.normal is not None and cs.k:
        if pts is not None:
            gap = np.abs(pts @ q.normal - q.offset)  # (k, M)
            on_facet = np.flatnonzero(np.any(gap <= tol.incidence * wrench_scale(cs.points), axis=1)).tolist()
        else:
            sup = conic.cap_support(cs.G, cs.mu, q.normal[None, :])[0]  # (k,)
            scale = wrench_scale(cs.points)
            on_facet = np.flatnonzero(sup >= q.offset - max(rel_gap * abs(q.offset), tol.incidence * scale)).tolist()
    return GraspAnalysis3D(g, bool(fc.force_closure), float(q.quality), fc, q, on_facet, cs, F,
                           WrenchBasis("relative", torque_length), backend, cone_edges)
