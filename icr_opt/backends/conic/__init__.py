"""The ``conic`` backend: hull questions as LP / SOCP problems, solved by Clarabel.

No Qhull here.  Every question of the ``hull`` backend is posed over the
friction cones and solved by Clarabel; facets and Q come from an incremental
(beneath-beyond) hull in numpy, certified by LPs.

Conventions (see docs/concepts.md §2–§6 and :mod:`icr_opt.backends.base`)
------------------------------------------------------------------
* A contact set ``cs`` has force maps ``cs.G`` of shape ``(k, d, 2)``: column 0
  is the wrench of the unit inward normal force, column 1 that of the unit
  tangent force; a contact force ``(f_n, f_t)`` has wrench ``G_c @ [f_n, f_t]``.
* Primitive wrenches ``cs.points`` have shape ``(2k, d)``; row ``2c`` is
  ``G_c @ [1, μ_c]``, row ``2c + 1`` is ``G_c @ [1, -μ_c]``.
* Facets: hyperplane ``{w : a · w = h}``, ``a`` unit and outward, the hull is
  ``{w : a · w ≤ h}``; ``Q = min h`` when the origin is inside.

Cone models
-----------
``cone="polyhedral"``
    The friction cone is the conic hull of its two edges; one LP variable
    ``λ ≥ 0`` per edge.
``cone="circular"``
    The cone ``‖f_t‖ ≤ μ f_n`` as a second-order cone constraint on the
    normal component and the tangent *vector* ``f_t`` (length 1 in 2D; the
    formulations take ``G`` of shape ``(k, d, 1 + n_t)`` internally so a 3D
    contact with a 2-vector tangent fits the same code).  The tangent force is
    written ``f_t = μ τ`` with ``‖τ‖ ≤ f_n``: the cones then carry no data (μ
    enters the parameters) and stay strictly feasible for ``μ = 0``.  In 2D
    both models describe the same set and every answer agrees to solver
    accuracy.

Solving
-------
Each problem is written once in cvxpy as its readable specification
(``problems.<name>_cvxpy``) and built directly in Clarabel's standard form
with scipy CSC matrices and explicit cones (``problems.<name>``; the FC LP
reuses its sparsity pattern per shape); the hot path uses only the direct
build and ``clarabel.DefaultSolver`` (:mod:`.solver`); the FC LP of a
full-rank grasp goes to one kept solver per shape whose data are replaced
through ``DefaultSolver.update`` (equal answers to a fresh solver, tested).
The cone rule settles in numpy the (point, zone) pairs a primitive decides
exactly and sends the others to block-diagonal LPs
(:func:`.margins.cone_zone_hits_lp`).  The tests solve every problem both
ways and compare values and duals.  A status other than
``Solved``/``AlmostSolved`` is a :class:`~icr_opt.errors.SolverError` carrying
Clarabel's status.  Timings: ``build`` is the numpy time to assemble the
problem data, ``solve`` the wall time of the Clarabel calls (not Clarabel's own
``solve_time``, which for a kept solver also counts the setup of its first
problem), ``total`` the wall time of the call; all on one clock, so
``build + solve <= total``.

Infeasible margin LPs are avoided rather than detected: whether the origin
is in the affine hull of the primitives is decided in numpy first (Clarabel's
infeasibility detection proved unreliable on such degenerate equality
systems), and rank-deficient sets are solved in the span of their primitives.

Dual sign convention (checked by the tests for the pinned cvxpy and Clarabel)
-----------------------------------------------------------------------------
The FC LP's dual ``y`` of ``W λ = 0`` (Clarabel's ``z`` of those rows, equal
to cvxpy's ``dual_value``) satisfies ``w_i · y ≥ -t*`` for every primitive
``w_i``.  So ``u = -y`` satisfies ``u · w_i ≤ t*``: a separating direction
whenever ``t* ≤ 0``.

Layout
------
:mod:`.solver` (Clarabel calls), :mod:`.problems` (each problem in cvxpy and
in Clarabel's form), :mod:`.fc` (force closure), :mod:`.quality` (facets and
Q), :mod:`.margins` (cone-rule margins).  Solver-free pieces live outside the
backend: :mod:`icr_opt.polytope` (incremental and brute-force facets),
:mod:`icr_opt.certificates` (certificate checks) and :mod:`icr_opt.cone_rule`
(the closed-form cone-rule margins); they are re-exported here under their
old names.

The problem templates and kept solvers are per thread, so threads may call the
backend at once; the settings cache and the solve counts are shared module state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...certificates import check_fc_certificate, check_separating_direction
from ...cone_rule import CONES, cone_zone_margins_closed_form, contact_masks, hit_slack
from ...polytope import MAX_SUBSETS, enumerate_facets
from ...tolerance import DEFAULT, QUALITY_REL_GAP, SOLVER_SLACK, Tolerances, zone_slack
from ...wrench import ContactSet, primitive_wrenches
from ..base import Facets, ForceClosureResult, ModuleForwarding, QualityResult
from . import circular
from .fc import NAME, force_closure
from .fc import points_fc_lp as _points_fc_lp
from .many import certify_many as _certify_many
from .margins import cone_zone_hits_lp, cone_zone_hits_lp_groups, cone_zone_margins
from .quality import facets, quality
from .solver import cache_info, clear_cache

__all__ = [
    "CONES",
    "MAX_SUBSETS",
    "NAME",
    "SOLVER_SLACK",
    "ZONE_SLACK",
    "cache_info",
    "check_fc_certificate",
    "check_separating_direction",
    "clear_cache",
    "cone_link_masks",
    "cone_zone_hits_lp",
    "cone_zone_hits_lp_groups",
    "cone_zone_margins",
    "cone_zone_margins_closed_form",
    "enumerate_facets",
    "facets",
    "force_closure",
    "hit_slack",
    "quality",
]

#: Relative hit slack for LP margins with the default tolerances:
#: ``DEFAULT.zone + SOLVER_SLACK * DEFAULT.solver`` (= 1.1e-8).  A cone hits a zone
#: when ``s ≥ −ZONE_SLACK · scale``; :func:`hit_slack` does the same for any
#: ``Tolerances`` and scale (the policy lives in :mod:`icr_opt.tolerance`).
ZONE_SLACK = zone_slack(1.0, DEFAULT, solver=True)


def cone_zone_hits(G: np.ndarray, mu, zones: Sequence[np.ndarray], threshold: float, scale: float,
                   tol: Tolerances = DEFAULT, primitives: np.ndarray | None = None) -> np.ndarray:
    """Cone-rule hits ``(m, Z)`` decided by batched Clarabel LPs (:func:`.margins.cone_zone_hits_lp`).

    Pairs that a primitive of the cone decides exactly (a primitive in the
    zone, or a zone row violated at both primitives) are settled in numpy; the
    others by LPs whose answers are judged by the exact margin of the wrench
    they found, never above the true margin, so the slack is the exact tests'
    ``zone_slack(scale, tol)``.  ``primitives`` ``(m, 2, d)`` may pass
    ``primitive_wrenches(G, mu)`` when the caller has them.

    Surface points (``G`` ``(m, d, 3)``): the exact circular cones, by the
    batched SOCPs of :func:`.circular.cone_zone_margins`, whose margins are
    the solver's (slack ``zone_slack(scale, tol, solver=True)``).
    """
    if np.shape(G)[2] == 3:
        s = circular.cone_zone_margins(np.asarray(G, dtype=float), mu, zones, threshold, tol)
        return s >= -zone_slack(scale, tol, solver=True)
    P = primitive_wrenches(np.asarray(G, dtype=float), mu) if primitives is None else primitives
    return cone_zone_hits_lp(P, zones, threshold, zone_slack(scale, tol), tol)


def cone_link_masks(links: list, threshold: float, scale: float, tol: Tolerances = DEFAULT) -> list:
    """The cone rule for all contacts of several links at once, as :func:`cone_zone_hits` of each contact.

    ``links``: ``(flat_t, zone_sets)`` per link, ``flat_t`` ``(d, 2m)`` the
    link's primitive wrenches as columns (``2j``: ``w_l``, ``2j + 1``:
    ``w_r``), ``zone_sets`` the zones of each of its contacts.  Returns one
    ``(contacts, m)`` mask per link.  The undecided (point, zone) pairs of all
    links share the batched LPs (:func:`.margins.cone_zone_hits_lp_groups`),
    so a grasp costs a few Clarabel calls instead of a few per contact.
    """
    groups = [(ft.T.reshape(ft.shape[1] // 2, 2, ft.shape[0]), [A for zs in sets for A in zs]) for ft, sets in links]
    hits = cone_zone_hits_lp_groups(groups, threshold, zone_slack(scale, tol), tol)
    return [contact_masks(h.T, [len(zs) for zs in sets]) for (_, sets), h in zip(links, hits)]


def cone_force_closure(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None,
                       cone: str = "polyhedral") -> ForceClosureResult:
    """The backend's force closure: on a surface's contacts (two tangent directions) the exact circular cones
    (:func:`.circular.force_closure`, an SOCP; soft fingers: also ``|τ_n| ≤ γ f_n``,
    :func:`icr_opt.soft_finger.soft_force_closure`), on a contour's the LP of :func:`.fc.force_closure`."""
    if getattr(cs, "torsion", None) is not None:
        from ...soft_finger import soft_force_closure

        return soft_force_closure(cs, tol)
    if cs.tangent_dim == 2:
        return circular.force_closure(cs, tol)
    return force_closure(cs, tol, F, cone)


def cone_quality(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None,
                 fc: ForceClosureResult | None = None, cone: str = "polyhedral", max_iter: int | None = None,
                 rel_gap: float = QUALITY_REL_GAP) -> QualityResult:
    """The backend's Q: on a surface's contacts the exact circular cones' Q with proven bounds within
    ``rel_gap`` (:func:`.circular.quality`; soft fingers :func:`icr_opt.measures_3d.soft_quality`), on a
    contour's :func:`.quality.quality` (exact)."""
    if getattr(cs, "torsion", None) is not None:
        from ...measures_3d import soft_quality

        return soft_quality(cs, tol, rel_gap, fc)
    if cs.tangent_dim == 2:
        return circular.quality(cs, tol, rel_gap=rel_gap, max_iter=max_iter, fc=fc)
    return quality(cs, tol, F, fc, cone, max_iter)


def cone_measure_of(cs: ContactSet, measure: str, tol: Tolerances = DEFAULT, *, fc: ForceClosureResult,
                    task=None, F: Facets | None = None, rel_gap: float = QUALITY_REL_GAP):
    """A measure other than ``l1`` (:mod:`icr_opt.measures`): over a surface's exact cones ``linf`` by the
    support loop and ``task`` by an SOCP; on a contour's edges by the support loop and LPs."""
    from ...measures import cone_measure, polyhedral_measure
    from . import measure_problems

    if cs.tangent_dim == 2:
        soft = hasattr(cs, "torsion")
        return cone_measure(cs.G, cs.mu, cs.points, measure, force_closure=bool(fc.force_closure), tol=tol,
                            task=task, Gm=cs.Gm if soft else None, gamma=cs.torsion if soft else None,
                            rel_gap=rel_gap, task_socp=measure_problems.task_scale_cones)
    return polyhedral_measure(cs.primitives, measure, force_closure=bool(fc.force_closure), tol=tol, task=task,
                              F=F, support_lp=measure_problems.minkowski_support, task_lp=measure_problems.task_scale)


def _fc_verdict(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None) -> bool:
    return bool(cone_force_closure(cs, tol, F).force_closure)


class ConicBackend(ModuleForwarding):
    """The ``conic`` backend as a :class:`~icr_opt.backends.base.Backend` object.

    ``numerical_solver`` is False: Clarabel finds the evidence, but every
    number the backend reports is checked exactly (cone-rule margins of the
    wrenches the LPs found, Q from the incremental hull).
    """

    _module = __name__
    name = NAME
    NAME = NAME  # the module attribute older callers read
    requirement = "cvxpy clarabel"
    certificates = True
    exact_circular = True
    cheap_facets = False
    numerical_solver = False
    measures = ("l1", "linf", "task")  # quality measures offered (icr_opt.measures): volume needs the facets

    facets = staticmethod(facets)
    force_closure = staticmethod(cone_force_closure)
    is_force_closure = staticmethod(_fc_verdict)
    quality = staticmethod(cone_quality)
    measure = staticmethod(cone_measure_of)
    cone_zone_hits = staticmethod(cone_zone_hits)
    cone_link_masks = staticmethod(cone_link_masks)
    points_fc_lp = staticmethod(_points_fc_lp)  # the FC LP of bare points (the 3D mesh search's quick test)

    def certify_many(self, G, P, mu, tol=DEFAULT, **options):
        """The batched form for many grasps of one size (:func:`icr_opt.backends.conic.many.certify_many`)."""
        return _certify_many(self, G, P, mu, tol, **options)

    def __repr__(self) -> str:
        return "<backend 'conic' (Clarabel)>"


#: The backend object the registry hands out.
BACKEND = ConicBackend()
