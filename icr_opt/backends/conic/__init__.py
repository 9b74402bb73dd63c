"""The ``conic`` backend: hull questions as LP / SOCP problems, solved by Clarabel.

No Qhull here.  Every question of the ``hull`` backend is posed over the
friction cones and solved by Clarabel through cvxpy; facets, when they are
needed, come from a brute-force enumeration in numpy.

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
Each problem is written once in cvxpy with :class:`cvxpy.Parameter` objects
(DPP, checked with ``problem.is_dpp()``) and cached in a module-level dict
keyed by its shape.  The first solve of a cached problem goes through
``problem.solve(solver=cp.CLARABEL)``; it compiles the problem.  After that a
*fast path* is used when it could be validated: the affine map from parameter
values to Clarabel's ``(q, A, b)`` that cvxpy built during compilation is
applied with one sparse product, Clarabel is called directly, and the
variables (and equality duals) are read back at the offsets cvxpy assigned.
The fast path reads cvxpy's compiled parametric program (``ParamConeProg``:
its reduced parameter tensor, ``param_id_to_col`` and ``var_id_to_col``),
which is not public API, so it is checked against cvxpy's own answer on the
first solves (problem data, primal values and duals must agree); if anything
differs the problem keeps using ``problem.solve`` (about 2–3 ms per small LP
instead of about 0.5 ms).  Timings: ``compile`` is the time cvxpy spent
compiling (the first solve of a shape, including the fast-path check; 0 on
re-solves through the fast path; cvxpy's parameter re-application time on the
public path), ``solve`` is Clarabel's own ``solve_time``, ``total`` the wall
time of the call.

Infeasible margin LPs are avoided rather than detected: whether the origin
is in the affine hull of the primitives is decided in numpy first (Clarabel's
infeasibility detection proved unreliable on such degenerate equality
systems), and rank-deficient sets are solved in the span of their primitives.

Dual sign convention (measured for cvxpy 1.9 + Clarabel)
--------------------------------------------------------
For ``Maximize(t)`` with the constraint ``W @ λ == 0`` cvxpy reports the dual
``y`` of the equivalent minimisation of ``-t`` with Lagrangian term
``+ yᵀ (W λ)``; the dual LP then gives ``w_i · y ≥ -t*`` for every primitive
``w_i``.  So ``u = -y`` satisfies ``u · w_i ≤ t*``: a separating direction
whenever ``t* ≤ 0``.

Layout
------
:mod:`.solver` (compiled problems and Clarabel calls), :mod:`.problems` (the
cvxpy formulations), :mod:`.fc` (force closure), :mod:`.quality` (facets and
Q), :mod:`.margins` (cone-rule margins).  Solver-free pieces live outside the
backend: :mod:`icr_opt.polytope` (facets by brute force),
:mod:`icr_opt.certificates` (certificate checks) and :mod:`icr_opt.cone_rule`
(the closed-form cone-rule margins); they are re-exported here under their
old names.

Not thread-safe: the problem cache is shared module state.
"""

from __future__ import annotations

from ...certificates import check_fc_certificate, check_separating_direction
from ...cone_rule import CONES, cone_zone_margins_closed_form, hit_slack
from ...polytope import MAX_SUBSETS, enumerate_facets
from ...tolerance import DEFAULT, SOLVER_SLACK, zone_slack
from .fc import NAME, force_closure
from .margins import cone_zone_margins
from .quality import facets, quality
from .solver import cache_info, clear_cache

__all__ = [
    "NAME",
    "CONES",
    "MAX_SUBSETS",
    "SOLVER_SLACK",
    "ZONE_SLACK",
    "force_closure",
    "check_fc_certificate",
    "check_separating_direction",
    "quality",
    "enumerate_facets",
    "facets",
    "cone_zone_margins",
    "cone_zone_margins_closed_form",
    "hit_slack",
    "clear_cache",
    "cache_info",
]

#: Relative hit slack for LP margins with the default tolerances:
#: ``DEFAULT.zone + SOLVER_SLACK * DEFAULT.solver`` (= 1.1e-8).  A cone hits a zone
#: when ``s ≥ −ZONE_SLACK · scale``; :func:`hit_slack` does the same for any
#: ``Tolerances`` and scale (the policy lives in :mod:`icr_opt.tolerance`).
ZONE_SLACK = zone_slack(1.0, DEFAULT, solver=True)
