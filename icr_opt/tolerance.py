"""The one tolerance policy shared by every backend.

All decisions that compare a computed number with zero go through the values
here, so that the ``hull`` and ``conic`` backends agree by construction.

Scale
    Wrench-space tolerances are *relative*: they are multiplied by
    :func:`wrench_scale`, the largest Euclidean norm among the primitive
    wrenches of the grasp (so a grasp in millimetres and one in metres are
    judged alike).

Rank
    The primitive wrenches span ``R^d`` when the smallest of the ``d``
    singular values of the ``(2k, d)`` matrix, columns normalized as below,
    exceeds ``rank_rtol`` times the largest.  Rank-deficient grasps are never force closure and have ``Q = 0``.

Force closure margin
    Each backend reports a dimensionless margin:

    * ``hull``: the signed distance from the origin to the nearest facet
      hyperplane in *margin coordinates* (each coordinate divided by its
      largest absolute value over the primitives, then, at full rank, the
      points whitened by their singular values: invertible linear maps that
      change neither FC nor facet incidences), divided by the scale of the
      points there.  The verdict is then independent of the object's size,
      of ``torque_length`` and of how wide the friction cones are (at
      ``μ = 10⁶`` each contact's two primitives are nearly opposite and the
      hull is thin in column-normalized coordinates, not in these), like
      the conic margin, which no linear map changes.  Qhull runs and the
      incidence test is made in the same coordinates (the conic backend's
      facets decide incidence and merging there too, whatever coordinates
      grew their hull);
    * ``conic``: the optimal ``t`` of the LP ``max t  s.t.  Σ λ_i w_i = 0,
      Σ λ_i = 1, λ_i ≥ t`` (docs/concepts.md §4).

    A grasp is force closure when it has full rank and its margin exceeds
    ``margin`` (:func:`force_closure_verdict`, the one copy of that
    decision).  ``margin`` must be positive and not below the solver's
    accuracy ``solver``: a smaller one would let the LP's rounding decide
    (with ``margin = 0`` the LP calls a grasp FC at ``t* = 1e-12``).  Grasps whose margin lies in ``[-margin_band, margin_band]``
    are *undecided*: the two backends may legitimately differ there.

Zones
    A wrench ``w`` is in a search zone when ``a_k · w ≥ q - zone · scale`` for
    every facet normal ``a_k`` of the zone.  A facet is incident to a wrench
    when the wrench lies within ``incidence · scale`` of its hyperplane.

    The ``conic`` backend decides the cone rule by LPs but judges the exact
    margin (in numpy) of the wrench each LP found, a lower bound of the true
    margin, so its zone tests use the same slack as the exact ones.
    ``zone_slack(..., solver=True)`` is the accuracy of a margin read from a
    solver's objective.

    A zone test is only meaningful when its slack is small against ``q``:
    a grasp drawn from the regions is guaranteed ``Q ≥ q - slack``, not
    ``Q ≥ q``.  So regions are refused (an :class:`~icr_opt.errors.IcrError`
    saying why) whenever the slack exceeds ``zone_rtol · q``
    (:func:`check_zone_slack`), whatever the backend and rule; ``verify``
    counts a grasp as a failure when ``Q < q - allowance`` with an allowance
    of the same size (at most ``2 · zone_rtol · q``).

Backend agreement
    Two backends agree on a grasp (``icr-opt certify --backend both``,
    :func:`icr_opt.batch.compare_certifications`) when their FC verdicts are
    equal or either margin is within ``±margin_band``, and their ``Q`` differ
    by at most ``BACKEND_Q_RTOL`` times the grasp's :func:`wrench_scale`.

Reachability
    A boundary sample of one link is unreachable when it lies inside another
    link's closed contour and farther than ``REACH_RTOL`` times the object's
    bounding-box diagonal from that contour (docs/concepts.md §8).

Solver
    Clarabel's gap and feasibility tolerances (``solver``); the conic
    backend's answers are trusted to ``SOLVER_SLACK · solver`` (relative).

Numerical rank
    :func:`rank_from_singular_values` is the one rank rule (the singular
    values above ``rank_rtol`` times the largest, or times a given reference
    scale when that is larger); :func:`numerical_rank` and
    :func:`numerical_span` (which also returns the singular vectors) apply it
    to a matrix, :func:`affine_rank` to points centred on their mean.  Every
    module that decides a rank or a flatness from singular values goes
    through it (``tests/test_rank_rule.py`` checks that none counts them by
    hand).

Fixed thresholds
    The module-level constants below are every other tolerance of the
    library (thresholds that compare a computed number with another:
    relative cutoffs, rounding allowances, solver floors and caps whose
    value can change an answer), grouped in sections by the modules that
    use them, each with a ``#:`` comment saying what it decides.  The
    modules import them from here (``from .tolerance import SCREEN_GAP``),
    so ``icr_opt.batch.SCREEN_GAP`` and the like still name them.  No other
    module writes a small float literal or a float constant that is not on
    the list of named non-tolerances in ``tests/test_tolerance_constants.py``
    (the test fails on either); ``TINY`` is the one divide-by-zero guard.

    What is *not* a tolerance lives with the code that uses it: performance
    switches and proposals that only choose a faster path or a starting
    guess (``icr_opt.icr.WHOLE_LINK_BELOW``,
    ``icr_opt.batch.LEAN_QHULL_POINTS_PER_DIM``, ``icr_opt.batch.SCREEN_RIDGE``,
    ...), the region optimizer's search parameters
    (``icr_opt.optimize.OPTIMIZE_SCREEN_STARTS``, ...), the figures' floors
    (``icr_opt.plotting.PLOT_MIN_WIDTH``, ``icr_opt.plotting_mesh.PLOT_MIN_BOX``),
    iteration counts, chunk and block sizes, input size limits
    (``MAX_VERTICES``, ...), defaults of user options, and the definitions
    of the model (the 3D tangent frame's switch ``|n_x| ≥ 0.9``).
    ``Tolerances`` holds the ones a user may tune.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Tolerances", "DEFAULT", "column_scales", "wrench_scale", "zone_slack", "check_zone_slack",
    "force_closure_verdict", "numerical_rank", "numerical_span", "rank_from_singular_values", "affine_rank",
    "SOLVER_SLACK", "BACKEND_Q_RTOL", "TINY", "REACH_RTOL", "MAX_MAGNITUDE", "NORMAL_UNIT_TOL", "SPACING_RTOL",
    "DEGENERATE_LENGTH", "ELLIPSE_MIN_RATIO", "ROTATION_ATOL", "MESH_DEGENERATE_RTOL", "MESH_VOLUME_RTOL",
    "AXIS_PARALLEL_TOL", "SAMPLE_MERGE_RTOL", "VERTEX_RANK_RTOL", "PLANE_RTOL", "START_SIMPLEX_RTOL", "NEW_FACET_RTOL",
    "ADJACENT_MIN_NORM",
    "FACET_VOLUME_RTOL", "SOLVER_TOL_FLOOR", "SOLVER_INFEAS_FLOOR", "SVD_ROUNDING", "HULL_EPS", "MERGE_STEPS",
    "SIMPLEX_TOL", "POLISH_TOL", "SCREEN_GAP", "SCREEN_BOUNDARY", "RECHECK_BAND", "DUAL_NORM_MAX", "BASIS_GAP",
    "BASIS_NOISE", "ZERO_RTOL", "BATCH_RANK_FACTOR", "WOLFE_TOL", "WOLFE_ZERO", "MIN_DISTANCE", "MAX_CONDITION",
    "FLAT_CLEAR", "NEAR_FLAT_FACTOR", "SUPPORT_RTOL", "ROUNDING_WIDTH", "SIGN_RTOL", "AFFINE_RCOND",
    "AFFINE_ROUNDING", "AGREE_RTOL", "RESULT_RTOL", "IMPROVE_RTOL", "QUANTUM_ROUNDING", "BOUND_ARC_RTOL", "BOUND_QUALITY_RTOL",
    "SNAP_WARN_FRACTION",
    "QUALITY_REL_GAP", "QUALITY_MAX_ROUNDS", "QUALITY_SHRINK_STEPS", "QUALITY_DUPLICATE_RTOL", "CAP_ACTIVE_TOL",
    "CAP_STEP_RTOL", "CAP_ARC_OFFSETS", "DISC_ROUNDING",
]

# ===========================================================================
# Fixed thresholds, grouped by the modules that use them.  Each module
# imports its own (``from .tolerance import SCREEN_GAP``), so the old
# locations (``icr_opt.batch.SCREEN_GAP``, ...) still name the same object.
# ===========================================================================

# --- shared: solver trust, backend agreement, divide-by-zero guard ----------

#: Answers computed by Clarabel are trusted to ``SOLVER_SLACK * tol.solver`` (relative to the scale).
SOLVER_SLACK = 100.0

#: Two backends' ``Q`` agree when they differ by at most this times the grasp's wrench scale.
BACKEND_Q_RTOL = 1e-6

#: Divide-by-zero guard: a norm or a sum that divides is floored at this (a zero vector then stays zero), and a
#: divisor not above it counts as zero.  Far below any number the library computes, far above the smallest double.
TINY = 1e-300

# --- objects and input checks (model.py, object3d.py, mesh.py) ---------------

#: A sample inside another link counts as unreachable only when it is farther than
#: ``REACH_RTOL`` times the object's bounding-box diagonal from that link's contour.
REACH_RTOL = 1e-6

#: Largest coordinate magnitude accepted (beyond it, squared lengths overflow).
MAX_MAGNITUDE = 1e12

#: Given contour normals must have unit length within this tolerance.
NORMAL_UNIT_TOL = 1e-6

#: Polygon edges are cut into ``ceil(length / spacing - SPACING_RTOL)`` pieces,
#: so an edge whose length is a whole multiple of the spacing is not cut once more by rounding.
SPACING_RTOL = 1e-9

#: Below this length a polygon's edge or normal is treated as degenerate (zero).
DEGENERATE_LENGTH = 1e-12

#: An ellipse's smaller axis must be at least this fraction of the larger one.
ELLIPSE_MIN_RATIO = 1e-9

#: A 3D ``rotation`` must satisfy ``R Rᵀ = I`` to this absolute tolerance per entry (``np.allclose``'s ``atol``).
ROTATION_ATOL = 1e-9

#: A mesh face is degenerate when its doubled area is below this times the squared mesh size.
MESH_DEGENERATE_RTOL = 1e-14

#: A closed mesh encloses no volume when its signed volume is at most this times the cube of the mesh size.
MESH_VOLUME_RTOL = 1e-12

#: :func:`icr_opt.mesh.rotation_z_to`: an axis whose cosine with ``e_z`` is within this of ±1 is
#: ``e_z`` (identity) or ``-e_z`` (a half turn); the cross product is then too short to give a rotation axis.
AXIS_PARALLEL_TOL = 1e-15

#: :mod:`icr_opt.surface_samples`: a lattice point lies in a triangle when its barycentric coordinates are
#: at least ``-SAMPLE_MERGE_RTOL``, and two samples closer than this times the sample spacing are one (a
#: point on an edge shared by two coplanar triangles is found by both).
SAMPLE_MERGE_RTOL = 1e-9

# --- polytopes: brute-force and incremental hulls (polytope.py) --------------

#: A point is a vertex of the brute-force hull (:func:`icr_opt.polytope.enumerate_facets`) when its incident
#: facet normals span ``R^d``: their singular values, read as square roots of the eigenvalues of their Gram
#: matrix, all above this times the largest.  Not ``rank_rtol``: those eigenvalues are accurate only to
#: about 1e-16 of the largest, i.e. the singular values to about 1e-8.
VERTEX_RANK_RTOL = 1e-6

#: A ``d``-subset spans a hyperplane (:func:`icr_opt.polytope.supporting_planes`) when the smallest diagonal of
#: the QR factor of its edge vectors exceeds this times the largest (affinely independent to rounding).
PLANE_RTOL = 1e-9

#: The incremental hull's starting simplex is refused as degenerate when one of its facets' smallest relative
#: QR diagonal (:func:`icr_opt.polytope._simplex_planes`) is not above this.
START_SIMPLEX_RTOL = 1e-13

#: A facet the incremental hull adds is refused as degenerate (a :class:`~icr_opt.polytope.HullError`) when its
#: smallest relative QR diagonal is not above this.
NEW_FACET_RTOL = 1e-14

#: The conic Q's inner polytope (:mod:`icr_opt.backends.conic.inner_hull`) keeps a new plane combined from its two
#: neighbours, ``n = h_v n_u − h_u n_v``, when ``‖n‖ ≥ ADJACENT_MIN_NORM · (h_v − h_u)`` (1 for an orthogonal pair;
#: the combination's rounding grows by at most its inverse); below, the plane is computed from its vertices.
ADJACENT_MIN_NORM = 0.25

# --- hull backend (backends/hull.py) -----------------------------------------

#: A Qhull plane is a facet by its own simplex when ``|det [edges; unit normal]|`` exceeds this times the product
#: of the edge lengths (the simplex is not flat); otherwise the rank of all its incident points decides.
FACET_VOLUME_RTOL = 1e-9

# --- conic backend (backends/conic/) -----------------------------------------

#: Clarabel's gap and feasibility tolerances are never set below this, whatever ``tol.solver``: double
#: arithmetic cannot reach less.
SOLVER_TOL_FLOOR = 1e-14

#: Clarabel's infeasibility tolerances are never set below this (below it infeasibility is not detected reliably).
SOLVER_INFEAS_FLOOR = 1e-12

#: A singular value computed by LAPACK is taken to be within ``SVD_ROUNDING * n * ε * σ_max`` of the exact one
#: (``n`` columns, ``ε`` the machine epsilon): the factor of the proven lower bounds of ``σ_min``
#: (conic FC's affine shortcut, :func:`icr_opt.certificates.margin_lower_bound`).
SVD_ROUNDING = 8.0

#: Visibility tolerance of the incremental hull, relative to the scale of the
#: column-normalized primitives: a point counts as beyond a facet when it is
#: more than this above its plane.
HULL_EPS = 1e-12


#: Radii (times the hull tolerance) within which primitives are merged, tried in turn when the inner polytope
#: fails (conic ``Q``).
MERGE_STEPS = (0.0, 1e2, 1e4)

# --- certificates (certificates.py) ------------------------------------------

#: Reduced-cost and pivot tolerance of the batched numpy simplex (:func:`_simplex_bases`; column-normalized data).
SIMPLEX_TOL = 1e-11

#: Feasibility and optimality slack (relative to the size of ``λ`` and ``t``, at least 1; column-normalized
#: data) of an exact margin-LP vertex (:func:`_basis_vertex`, and the batch path's polishing of solver answers).
POLISH_TOL = 1e-9

# --- batch certification (batch.py) ------------------------------------------

#: The clear gap of the numpy non-FC test of ``certify_many(margins=False)``: a grasp is separated when
#: ``max_i u · x̂_i < -SCREEN_GAP``.
SCREEN_GAP = 1e-6

#: With the ``hull`` backend and no certificates, the numpy non-FC test also accepts a direction that proves the
#: hull margin at most this times ``tol.margin`` (the origin on the hull's boundary to rounding, clearly below
#: the FC threshold).
SCREEN_BOUNDARY = 0.1

#: A batched LP margin ``t*`` with ``|t* - tol.margin| ≤ RECHECK_BAND · max(1, |u|)`` (``u`` the LP's dual
#: point, which measures how much the data's rounding can move ``t*``) is re-decided by the backend alone,
#: so that the verdict equals ``analyze_grasp``'s even where solver accuracy could tip it.
RECHECK_BAND = 1e-8

#: A proven LP vertex whose dual point ``u`` (:func:`_basis_vertex`) is longer than this is left to the backend:
#: the problem is then so ill-conditioned (e.g. ``μ = 10⁶``, each contact's two primitives nearly opposite)
#: that the backend's own solver answer, which ``certify_many`` must reproduce, may differ from the exact one.
DUAL_NORM_MAX = 1e4

#: The optimal support of a batched LP solution is read off when the next ``λ_i - t`` (or BASIS_NOISE = 1e-9 of the
#: largest, the solver's noise, if more) is at most this times the smallest of the support (:func:`_polish`).
BASIS_GAP = 1e-2

#: The solver's noise in a batched LP solution: values ``λ_i - t`` below this times the largest count as zero
#: when the optimal support is read off (:func:`_polish`).
BASIS_NOISE = 1e-9

#: A support smaller than ``d`` (a degenerate vertex) also needs the other ``λ_i - t`` at most this times
#: the largest (:func:`_polish`).
ZERO_RTOL = 1e-6

#: The conic batch LPs take only grasps whose ``[X, 1]`` has full column rank at this times ``rank_rtol``
#: (clearly solvable affine systems; the others go to the backend one by one).
BATCH_RANK_FACTOR = 100.0

# --- the near-boundary margins of non-FC grasps (batch_hull.py) --------------

#: Optimality slack of Wolfe's algorithm (squared lengths, coordinates scaled to unit largest norm).
WOLFE_TOL = 1e-12

#: Smallest weight Wolfe's affine step keeps (scaled coordinates): smaller ones leave the support.
WOLFE_ZERO = 1e-14

#: A grasp is left to the caller when its nearest hull point is closer to the origin than this (times the
#: scale): the origin is on the hull or nearly, where the margin is rounding.
MIN_DISTANCE = 1e-6

#: Grasps whose column-normalized primitives have a condition number above this are left to the caller: the
#: margin coordinates then carry rounding errors large enough that two ways of computing one facet differ
#: by more than 1e-9 relative (e.g. ``μ = 10⁶`` or ``μ = 10⁻⁸``).  The same bound applies to the ``d``
#: points through which a facet found here is computed.
MAX_CONDITION = 1e4

#: ``1 - N |ȳ|²`` above this proves points in margin coordinates far from flat (see :func:`margin_frames`).
FLAT_CLEAR = 1e-8

#: The batch's flatness check uses the backend's flatness rule (affine rank below ``d``) with this times
#: ``rank_rtol``: nearly flat point sets count as flat too and go to the backend.
NEAR_FLAT_FACTOR = 10.0

#: Rounding allowed when checking that every point lies on the inner side of a facet (times the scale).
SUPPORT_RTOL = 1e-12

#: A margin proven within this of 0 (both bounds, times nothing: margins are dimensionless) is reported as 0.
ROUNDING_WIDTH = 1e-13

#: Barycentric signs of the closed-form local hulls this small (relative) are too close to 0 to tell (a point
#: on a candidate facet's hyperplane, or an affinely dependent ``d``-subset): unless that hyperplane provably
#: lies above the bound (:func:`_settle`), the grasp goes to Qhull.
SIGN_RTOL = 1e-9

#: Relative cutoff of the least-squares solve that finds a point ``y`` of an affinely dependent ``d``-subset's
#: affine hull (:func:`_local_facets`; any point of that hull gives a valid bound, the cutoff keeps it short).
AFFINE_RCOND = 1e-10

#: Rounding of ``|y|`` for that point, relative to the size of the subset's coordinates times ``1 + Σ|t|``
#: (``t`` the combination's coefficients): above ``(d + 1) √d ε`` for every dimension used here.
AFFINE_ROUNDING = 1e-13

#: Offsets of the facets nearest the minimum that must agree (times the scale) so that the backend's
#: facet merging (docs/concepts.md) cannot change the minimum.
AGREE_RTOL = 1e-12

# --- ICRs, search and the region optimizer (icr.py, search.py, optimize.py, cli.py) --

#: Relative agreement asked of a result file's ``quality`` and ``quality_threshold`` with their recomputed values.
RESULT_RTOL = 1e-6

#: The grasp search's improvement rounds accept a replacement only when it
#: raises Q by more than this fraction of the current Q.
IMPROVE_RTOL = 1e-9

#: A smallest region within this (in steps) below a whole number of steps counts as that number, so that the
#: rounding of arc lengths does not split a tie.
QUANTUM_ROUNDING = 1e-9

#: The region bound (region_bound.py) asks an arc to reach ``s`` less this fraction of its contour's length, so
#: that the summation order of arc lengths never makes it reject a box a certified region set spans.
BOUND_ARC_RTOL = 1e-9

#: A grasp counts as an obstacle of the region bound (Q < q) only when ``Q < q · (1 − this)``: a grasp whose
#: quality rounds to the threshold is left undecided, never an obstacle.
BOUND_QUALITY_RTOL = 1e-6

#: A ``point`` contact snapped farther than this fraction of the object's size (bounding-box diagonal),
#: and farther than its link's largest sample spacing, draws a warning on stderr.
SNAP_WARN_FRACTION = 0.05

# --- 3D (mesh.py, object3d.py, wrench3d.py, icr_mesh.py, conic/circular.py) --

#: Default relative gap ``(upper − lower) / upper`` at which the 3D conic ``quality`` stops.
QUALITY_REL_GAP = 1e-3

#: 3D conic ``Q``: the caps whose support in the best direction is within this fraction of the upper bound below
#: it are the active caps, whose support points join the inner polytope.
CAP_ACTIVE_TOL = 1e-6

#: 3D conic ``Q``: refinement rounds (one Qhull call each) allowed to reach the relative gap when the caller sets
#: no ``max_iter``; not reaching it within them raises SolverError.
QUALITY_MAX_ROUNDS = 60

#: 3D conic ``Q``: Qhull runs on the inner polytope's points pulled towards the origin by deterministic factors
#: ``1 − s·r``, ``r`` in [0, 1), for each ``s`` in turn until an answer passes its check (each cap's points lie in
#: one 2-D plane, a degeneracy Qhull's merging can turn into a topology error).  The pulled points still lie in
#: the wrench set (it holds the origin), so the lower bound stays proven, lowered by at most a fraction ``s``.
QUALITY_SHRINK_STEPS = (1e-9, 1e-7, 1e-5)

#: 3D conic ``Q``: a refinement point within this distance (relative to the normalized points' scale) of a
#: point already in the inner polytope is not added: it would only make the point set degenerate.
QUALITY_DUPLICATE_RTOL = 1e-9

#: 3D conic ``Q``: the local minimization of ``h(u)`` on the sphere (tangent-plane SOCP steps) stops when a step
#: lowers ``h`` by less than this fraction.
CAP_STEP_RTOL = 1e-9

#: 3D conic ``Q``: when a new best direction is found, the inner polytope gets, on the circle of each active cap,
#: the points at these angles (radians) from the cap's support point: the minimizer's curved neighbourhood, which
#: the support points of the nearest facets alone approach slowly (about one halving of the gap in two rounds).
CAP_ARC_OFFSETS = (0.1, -0.1)

#: Rounding allowed in the 3D cone-rule disc-meets-polygon test (:func:`icr_opt.icr_mesh.disc_hits_polygon`):
#: relative to the largest offset for the centre and interval tests, to a line's normal for parallel lines,
#: and to the unit radius for the distance.
DISC_ROUNDING = 1e-12


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances (all relative to :func:`wrench_scale` where they are lengths)."""

    rank_rtol: float = 1e-9
    margin: float = 1e-7
    margin_band: float = 1e-6
    zone: float = 1e-12
    incidence: float = 1e-7
    solver: float = 1e-10
    zone_rtol: float = 1e-3

    def __post_init__(self) -> None:
        from .errors import InputError

        for name in ("rank_rtol", "margin", "margin_band", "zone", "incidence", "solver", "zone_rtol"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value >= 0):
                raise InputError(f"tolerance {name} must be a finite non-negative number, got {value!r}", field=name)
        if not self.margin > 0 or self.margin < self.solver:
            raise InputError(f"tolerance margin {self.margin:g} is below the solver's accuracy (solver ="
                             f" {self.solver:g}): the force-closure verdict would be decided by rounding", field="margin")
        if not 0 < self.zone_rtol < 0.5:
            raise InputError(f"tolerance zone_rtol must be in (0, 0.5), got {self.zone_rtol:g}", field="zone_rtol")


DEFAULT = Tolerances()


def wrench_scale(points: np.ndarray) -> float:
    """Largest row norm of ``points`` (shape ``(N, d)``); 1.0 for an empty array.

    Never returns 0, so it can always divide.
    """
    points = np.asarray(points, dtype=float)
    if points.size == 0:
        return 1.0
    flat = points.reshape(-1, points.shape[-1])
    # = max(np.linalg.norm(flat, axis=1)) exactly: the same sums of squares, and sqrt is monotonic
    s = float(np.sqrt(np.add.reduce(flat * flat, axis=1).max()))
    return s if s > 0 and np.isfinite(s) else 1.0


def zone_slack(scale: float, tol: Tolerances = DEFAULT, solver: bool = False) -> float:
    """Absolute slack of zone tests: ``w`` is in a zone when ``a · w ≥ q - zone_slack``.

    ``tol.zone · scale`` for exact (numpy) tests; with ``solver=True`` also
    ``SOLVER_SLACK · tol.solver · scale`` for margins computed by Clarabel.
    """
    return float((tol.zone + (SOLVER_SLACK * tol.solver if solver else 0.0)) * scale)


def check_zone_slack(slack: float, q: float, tol: Tolerances = DEFAULT, what: str = "zone tests of this grasp") -> None:
    """Refuse (:class:`~icr_opt.errors.IcrError`) a zone ``slack`` that is not small against the threshold ``q``.

    Small means ``slack ≤ tol.zone_rtol · q``: regions grown with that slack
    guarantee ``Q ≥ q - slack ≥ (1 - zone_rtol) · q``.
    """
    if not slack <= tol.zone_rtol * q:
        from .errors import IcrError

        raise IcrError(f"the {what} are accurate to {slack:.3g}, which is not small against the quality"
                       f" threshold q = {q:.3g} (allowed: {tol.zone_rtol:g} * q); use a larger fraction, the hull"
                       " backend, or a torque_length basis that brings forces and torques to similar sizes")


def force_closure_verdict(rank: int, dim: int, margin: float, tol: Tolerances = DEFAULT) -> bool:
    """The force-closure decision of every backend: full rank and a margin strictly above ``tol.margin``."""
    return bool(rank == dim and margin > tol.margin)


def column_scales(points: np.ndarray) -> np.ndarray:
    """Largest absolute value of each coordinate over ``points`` ``(N, d)``; 1 where a column is 0.

    Dividing the coordinates by these is an invertible diagonal map: it
    changes neither force closure nor which points lie on which facet, and it
    makes rank and margin decisions independent of the units of each
    coordinate (object size, ``torque_length``).  Both backends take their
    rank and force-closure decisions in these normalized coordinates; the
    hull backend also runs Qhull and its incidence test there.
    """
    points = np.asarray(points, dtype=float)
    s = np.max(np.abs(points), axis=0) if points.shape[0] else np.ones(points.shape[-1])
    return np.where(s > 0, s, 1.0)


def rank_from_singular_values(s: np.ndarray, rtol: float, reference=None):
    """The project's one rank rule: how many singular values exceed ``rtol`` times the largest.

    ``s`` ``(..., k)`` sorted in decreasing order (LAPACK's order); 0 when the
    largest is 0 or ``k = 0``.  An int for one vector, an int array for a stack.

    ``reference`` (a float, or one per vector of the stack) is a floor for the
    scale the threshold is relative to: the count is of ``s > rtol · max(s[0],
    reference)``.  It serves matrices whose largest singular value is no
    measure of the data's size, e.g. points centred on their mean
    (:func:`affine_rank`), where a tiny spread must count as flat against the
    points' distance from the origin.
    """
    if not isinstance(s, np.ndarray):
        s = np.asarray(s, dtype=float)
    if s.ndim == 1:  # one vector of a few numbers: compared in Python, cheaper than numpy calls (a hot path)
        vals = s.tolist()
        if not (vals and vals[0] > 0):
            return 0
        top = vals[0] if reference is None else max(vals[0], float(reference))
        threshold, count = rtol * top, 0
        for v in vals:  # a plain loop: no generator object on this hot path
            if v > threshold:
                count += 1
        return count
    if s.shape[-1] == 0:
        return np.zeros(s.shape[:-1], dtype=int)
    top = s[..., :1] if reference is None else np.maximum(s[..., :1], np.asarray(reference, dtype=float)[..., None])
    return np.where(s[..., 0] > 0, np.sum(s > rtol * top, axis=-1), 0).astype(int)


def affine_rank(points: np.ndarray, rtol: float, reference: float | None = None) -> int:
    """Affine rank of the rows of ``points`` ``(N, d)``: the rank (:func:`rank_from_singular_values`) of the centred rows.

    -1 for no points (the empty set), 0 for coincident ones.  ``reference``
    as in :func:`rank_from_singular_values` (e.g. the points' largest norm,
    so that a spread far below their size counts as flat).
    """
    points = np.asarray(points, dtype=float)
    if points.shape[0] == 0:
        return -1
    s = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return rank_from_singular_values(s, rtol, reference)


def numerical_span(points: np.ndarray, rtol: float) -> tuple[int, np.ndarray]:
    """Numerical rank of the rows of ``points`` ``(N, d)`` and the right singular vectors ``V`` ``(d, d)``.

    The rank is :func:`rank_from_singular_values` (0 for an empty or
    all-zero matrix); ``V[:, :rank]`` spans the rows and ``V[:, rank:]``
    their orthogonal complement.
    """
    points = np.asarray(points, dtype=float)
    d = points.shape[-1]
    if points.shape[0] == 0 or not np.any(points):
        return 0, np.eye(d)
    # the full V is (d, d) either way; U is only needed (and small) when N < d
    _, s, vt = np.linalg.svd(points, full_matrices=points.shape[0] < d)
    return rank_from_singular_values(s, rtol), vt.T


def margin_coordinates(points: np.ndarray, rtol: float = DEFAULT.rank_rtol) -> tuple[np.ndarray, int]:
    """``(T, rank)``: the map ``Y = points @ T`` (``(d, d)``) to the coordinates of FC margins, and the rank.

    Columns are first normalized (:func:`column_scales`); when the points
    have full rank (singular values above ``rtol`` times the largest) they
    are then whitened by their singular values (``Y = U`` of the SVD
    ``X = U S Vᵀ``), an invertible linear map that changes neither force
    closure nor facet incidences.  In these coordinates a hull that is thin
    only because of the data's units or conditioning (torques far below
    forces, or friction cones so wide that each contact's two primitives are
    nearly opposite: ``μ = 10⁶``) is not thin, so the margin, like the conic
    backend's LP margin (which no linear map changes), does not shrink with
    ``μ`` or the units.  Rank-deficient points keep the column-normalized
    coordinates.
    """
    points = np.asarray(points, dtype=float)
    if points.shape[0] == 0:
        return np.eye(points.shape[-1]), 0
    return margin_coordinates_from(points, np.abs(points).max(axis=0), rtol)


_LAPACK = None


def lapack():
    """``scipy.linalg.lapack``, imported on first use (``scipy.linalg`` costs tenths of a second; ``--help`` needs none)."""
    global _LAPACK
    if _LAPACK is None:
        from scipy.linalg import lapack as module

        _LAPACK = module
    return _LAPACK


def margin_coordinates_from(points: np.ndarray, D: np.ndarray, rtol: float = DEFAULT.rank_rtol) -> tuple[np.ndarray, int]:
    """:func:`margin_coordinates` of ``points`` ``(N ≥ 1, d)`` given ``D = np.abs(points).max(axis=0)`` (modified).

    For callers that read the column maxima first (the hull backend checks
    that every coordinate is finite on them).
    """
    if not D.min() > 0:  # (column_scales, inlined: a hot path)
        if not D.any():  # all zero
            return np.eye(points.shape[-1]), 0
        D[~(D > 0)] = 1.0
    # LAPACK's dgesdd directly, as numpy's svd calls it (numpy's wrapper costs as much as the SVD here)
    _, s, vt, info = lapack().dgesdd(points / D, compute_uv=1, full_matrices=0)
    if info != 0:  # pragma: no cover - LAPACK did not converge: numpy's driver decides
        _, s, vt = np.linalg.svd(points / D, full_matrices=False)
    rank = rank_from_singular_values(s, rtol)
    if rank < points.shape[1]:
        return np.diag(1.0 / D), rank
    return (vt.T / s) / D[:, None], rank


def plane_margins(normals: np.ndarray, offsets: np.ndarray, points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Dimensionless signed margins of the hyperplanes ``normals @ w = offsets`` (normals ``(F, d)``), shape (F,).

    The origin's distance to each hyperplane in the coordinates ``Y = points @ T``
    (:func:`margin_coordinates`), divided by the scale of the points there.
    """
    # a · p = h with p = y T⁻¹  <=>  (T⁻¹ a) · y = h
    ny = np.linalg.solve(T, np.asarray(normals, dtype=float).T).T
    return np.asarray(offsets, dtype=float) / np.linalg.norm(ny, axis=1) / wrench_scale(points @ T)


def numerical_rank(points: np.ndarray, rtol: float) -> int:
    """Numerical rank of ``points`` ``(N, d)`` (:func:`rank_from_singular_values`).

    The singular values come from LAPACK's ``dgesdd`` directly (numpy's
    wrapper costs as much as the SVD itself for the small matrices here).
    """
    points = np.asarray(points, dtype=float)
    if points.shape[0] == 0 or points.shape[-1] == 0:
        return 0
    _, s, _, info = lapack().dgesdd(points, compute_uv=0)
    if info != 0:  # pragma: no cover - LAPACK did not converge: numpy's driver decides
        s = np.linalg.svd(points, compute_uv=False)
    return rank_from_singular_values(s, rtol)
