"""Facets and the quality Q without Qhull: an incremental hull, certified by LPs.

Both grow their hulls in column-normalized coordinates
(:func:`icr_opt.tolerance.column_scales`) and map the planes back.
:func:`facets` grows the hull of every primitive
(:class:`icr_opt.polytope.IncrementalHull`) and decides incidence and merging
in the ``hull`` backend's margin coordinates; :func:`quality` grows only the
part of it that the support-function method needs.
"""

from __future__ import annotations

import time

import numpy as np

from ...cone_rule import check_cone as _check_cone
from ...errors import InputError, SolverError
from ...polytope import HullError, IncrementalHull, grow_hull, initial_simplex, merge_coplanar
from ...tolerance import (
    DEFAULT,
    HULL_EPS,
    MERGE_STEPS,
    SOLVER_SLACK,
    Tolerances,
    column_scales,
    margin_coordinates,
    wrench_scale,
)
from ...wrench import ContactSet, primitive_wrenches
from ..base import Facets, ForceClosureResult, QualityResult
from . import problems, solver
from .fc import NAME, _contact_arrays, _points, force_closure
from .inner_hull import AdjacentHull

__all__ = ["HULL_EPS", "facets", "quality"]


#: Private switch (benchmarks/bench_conic_quality.py times both ways): the inner polytope of :func:`quality`
#: (``max_iter`` None) first grown as an :class:`~.inner_hull.AdjacentHull`; False: only as before.
_ADJACENT = True


def _normalized(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(X / D, D, eps)``: column-normalized points, their column scales and the visibility tolerance."""
    D = column_scales(points)
    Xc = points / D
    return Xc, D, HULL_EPS * wrench_scale(Xc)




def _spread_rows(X: np.ndarray, radius: float) -> np.ndarray:
    """Indices of rows of ``X`` such that every row lies within ``radius`` of one of them (the first of each cluster)."""
    kept: list[int] = []
    for i in range(X.shape[0]):
        if not kept or np.min(np.linalg.norm(X[kept] - X[i], axis=1)) > radius:
            kept.append(i)
    return np.asarray(kept, dtype=np.intp)


def _inner_polytope(X0: np.ndarray, Xc: np.ndarray, D: np.ndarray, eps: float, tol: Tolerances,
                    max_iter: int | None, hull: type = IncrementalHull) -> tuple[np.ndarray, float, float, float, int]:
    """``(normal, q, lower, upper, iterations)`` of the support-function loop of :func:`quality`.

    ``Xc``: the normalized points the inner polytope is built from (all of
    them, or a subset within a merge radius of every point: its hull lies
    inside the whole hull, so ``lower`` stays a lower bound of Q); ``X0``:
    all the points, which give the upper bounds.  ``hull``: the class of the
    inner polytope (:class:`.inner_hull.AdjacentHull`: when it combined
    planes, the attaining one is recomputed from its vertices, as the base
    class computes every plane).  Raises HullError.
    """
    start = initial_simplex(Xc, tol.rank_rtol)
    if start is None:
        raise HullError("the primitive wrenches are numerically flat, although the force-closure test found"
                        " full rank; Q cannot be computed reliably for this grasp")
    P = hull(Xc, start, eps)
    upper, best = np.inf, None
    converged = False
    iterations = 0
    steps = Xc.shape[0] + 1 if max_iter is None else min(int(max_iter), Xc.shape[0] + 1)
    bounded = steps < Xc.shape[0] + 1
    for _ in range(steps):   # each unconverged step adds a new point: N + 1 steps always converge
        # the facets' planes in the original coordinates (:func:`_original`), only the nearest one's normal
        n = P.normals / D
        norm = np.sqrt(np.add.reduce(n * n, axis=1))
        h = P.offsets / norm
        j = int(h.argmin())
        above = Xc @ P.normals[j] - P.offsets[j]       # heights over facet j, normalized coordinates
        p = int(above.argmax())
        iterations += 1
        if bounded or above[p] <= eps or iterations == steps:  # the upper bound: needed at the end, or each
            a_j = n[j] / norm[j]                                 # step when the steps may run out first
            h_exact = float((X0 @ a_j).max())
            if h_exact < upper:
                upper, best = h_exact, a_j
        if above[p] <= eps:
            converged = True
            break
        if not P.add(p):  # pragma: no cover - p is beyond facet j, so it sees it
            raise HullError("a point beyond the nearest facet was not added")
    P.check(4 * eps)
    if converged and getattr(P, "combined", False):  # the attaining plane from its vertices
        nj, hj = P.planes_in(Xc, np.array([j]))
        a_j, h_j = _original(nj[0], hj[0], D)
        h = np.array([h_j])
        j, h_exact = 0, float(np.max(X0 @ a_j))
    if converged:  # P is unchanged since the last query: its nearest facet is a hull facet
        lower = max(float(h[j]), 0.0)
        return a_j, lower, lower, h_exact, iterations
    a, h = _original(P.normals, P.offsets, D)
    lower = max(float(h[int(np.argmin(h))]), 0.0)
    return best, lower, lower, upper, iterations


def _original(normals: np.ndarray, offsets: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planes ``a · (w / D) = h`` as unit normals and offsets in the original coordinates."""
    n = normals / D
    norm = np.linalg.norm(n, axis=-1)
    return n / norm[..., None], offsets / norm


def facets(cs: ContactSet, tol: Tolerances = DEFAULT) -> Facets:
    """Distinct facets of the hull of the primitive wrenches ``cs.points`` (2k, d), without Qhull.

    The hull is grown by :func:`icr_opt.polytope.grow_hull` and checked
    (every point beneath every facet within the incidence tolerance, ridges
    paired); thin hulls (the two
    primitives of each contact nearly equal, ``μ`` ≲ 1e-5) can make its
    visibility tests inconsistent, so the ways of :data:`HULL_ATTEMPTS` are
    tried in turn (other coordinates, tolerance and insertion order).  Incidence
    and merging are decided as the ``hull`` backend decides them, in the
    whitened margin coordinates (:func:`~icr_opt.tolerance.margin_coordinates`),
    whatever coordinates grew the hull: each simplex's plane is taken there
    (:func:`_margin_planes`: mapped over, or recomputed from its vertices),
    checked to bound every point within ``tol.incidence`` times the scale of the
    points there, and the simplices are merged into one facet per set of
    incident points (:func:`~icr_opt.polytope.merge_coplanar`), the first
    simplex's plane kept.  Column-normalized coordinates would not do: at
    ``μ = 10⁶`` each contact's two primitives are nearly opposite, the hull is
    thinner there than the incidence tolerance, and a primitive 1.7·Q away
    from a facet plane counted as incident to it (docs/concepts.md §4).  No
    facets for degenerate input (fewer than ``d + 1`` points, or flat).

    Raises
    ------
    icr_opt.polytope.HullError
        The incremental hull met numerically inconsistent visibility in every
        way tried (measured in docs/concepts.md §4).
    """
    points = np.asarray(cs.points, dtype=float)
    N, d = points.shape
    if N < d + 1 or d < 2 or not np.all(np.isfinite(points)):
        return Facets.empty(N, d)
    Xc, D, eps = _normalized(points)
    Tm = margin_coordinates(points, tol.rank_rtol)[0]
    Zm = points @ Tm
    inc_tol = tol.incidence * wrench_scale(Zm)
    failure = None
    for Z, T, e, order in _hull_attempts(Xc, Zm, Tm, eps):
        try:
            H = grow_hull(Z, e, tol.rank_rtol, order=order)
            if H is not None:
                H.check(tol.incidence * wrench_scale(Z))  # the facets bound every point to the incidence tolerance
                # the simplices' planes in the margin coordinates, bounding every point there too
                nm, hm = (H.normals, H.offsets) if T is not None else _margin_planes(H, D, Zm, Tm, inc_tol)
        except HullError as exc:
            failure = failure or exc
            continue
        if H is None:
            return Facets.empty(N, d)
        keep, inc = merge_coplanar(Zm, nm, hm, inc_tol)
        if T is None:
            a, h = _original(H.normals[keep], H.offsets[keep], D)
        else:
            a = H.normals[keep] @ T.T  # a'·(w T) = h'  <=>  (T a')·w = h'
            norm = np.linalg.norm(a, axis=1)
            a, h = a / norm[:, None], H.offsets[keep] / norm
        return Facets(a, h, inc, H.vertices().astype(int))
    raise HullError(f"{failure} (in every one of the {len(HULL_ATTEMPTS)} ways tried; see docs/concepts.md §4)")


def _margin_planes(H: IncrementalHull, D: np.ndarray, Zm: np.ndarray, Tm: np.ndarray,
                   slack: float) -> tuple[np.ndarray, np.ndarray]:
    """The planes of the simplices of ``H`` (grown in the coordinates ``points / D``) in ``Zm = points @ Tm``.

    Unit normals (F, d) and offsets (F,).  Each is ``H``'s own plane mapped
    over, unless a point lies more than ``slack`` beyond it or off one of
    its simplex's vertices there: then the plane is also computed afresh
    from the vertices in ``Zm``
    (:meth:`~icr_opt.polytope.IncrementalHull.planes_in`; the mapped plane
    carries its rounding over ``Tm``, which amplifies a thin direction, as at
    ``μ = 10⁶``, while the vertices of a sliver simplex, two primitives of one
    contact at ``μ = 10⁻⁹``, fix a fresh plane poorly), and the one with the
    smaller error is kept (the larger of the greatest height of a point over
    it and the greatest distance of its vertices from it).  Raises HullError
    when that error still exceeds ``slack``.
    """
    def error(n: np.ndarray, h: np.ndarray, S: np.ndarray) -> np.ndarray:
        gap = Zm @ n.T - h                           # (N, F)
        return np.maximum(gap.max(axis=0), np.abs(gap[S, np.arange(S.shape[0])[:, None]]).max(axis=1))

    n = np.linalg.solve(Tm, (H.normals / D).T).T    # a · (w / D) = h, w = z Tm⁻¹  <=>  (Tm⁻¹ (a / D)) · z = h
    norm = np.linalg.norm(n, axis=1)
    n, h = n / norm[:, None], H.offsets / norm
    err = error(n, h, H.simplices)
    bad = np.flatnonzero(err > slack)
    if bad.size:
        n2, h2 = H.planes_in(Zm, bad)
        err2 = error(n2, h2, H.simplices[bad])
        if np.any(np.minimum(err2, err[bad]) > slack):
            raise HullError("a point lies beyond a facet in the margin coordinates")
        better = bad[err2 < err[bad]]
        n[better], h[better] = n2[err2 < err[bad]], h2[err2 < err[bad]]
    return n, h


#: The ways :func:`facets` grows the hull, in turn until one is consistent: (coordinates, visibility
#: tolerance times HULL_EPS, insertion order).  ``"normalized"``: column-normalized; ``"margin"``: the hull
#: backend's margin coordinates (whitened); order None: farthest point first, else a seeded shuffle.
#: (Merging near-equal primitives is no way out here: the hull of one point per pair is not the hull.)
HULL_ATTEMPTS = (("normalized", 1.0, None), ("margin", 1.0, None), ("normalized", 0.0, None), ("margin", 0.0, None),
                 ("margin", 1.0, 0), ("margin", 1.0, 1))


def _hull_attempts(Xc: np.ndarray, Zm: np.ndarray, Tm: np.ndarray, eps: float):
    """``(Z, T, eps, order)`` per entry of :data:`HULL_ATTEMPTS`: ``Xc`` (T None), or ``Zm = points @ Tm`` (T ``Tm``)."""
    for coords, factor, seed in HULL_ATTEMPTS:
        if coords == "normalized":
            Z, T, e = Xc, None, factor * eps
        else:
            Z, T, e = Zm, Tm, factor * HULL_EPS * wrench_scale(Zm)
        order = None if seed is None else np.random.default_rng(seed).permutation(Z.shape[0])
        yield Z, T, e, order


def _support_check(X0: np.ndarray, caps: tuple | None, normal: np.ndarray, upper: float, tol: Tolerances,
                   timings: dict) -> None:
    """Clarabel's support value over the primitives ``X0`` (N, d) (``caps`` None: the LP) or over the 2D circular
    cones ``caps = (G, mu)`` (the SOCP) in direction ``normal``; SolverError unless it is ``upper`` (the closed form)
    to the solver's accuracy.  Its times are added to ``timings``."""
    scale = wrench_scale(X0)
    t0 = time.perf_counter()
    if caps is None:
        # the LP of max normal · w over the primitives, scaled to unit largest |cost| (so that a kept solver,
        # without equilibration, answers as a fresh one: tests/test_conic_reuse.py); one solver per N, updated
        v = X0 @ normal
        vmax = float(np.max(np.abs(v)))
        vmax = vmax if vmax > 0 else 1.0
        data = problems.support_polyhedral(v / vmax)
    else:
        G, mu = caps
        vmax = scale
        Gs = G / scale
        data = problems.support_circular(Gs[:, :, 0] @ normal,
                                         (np.einsum("kdj,d->jk", Gs[:, :, 1:], normal) * mu[None, :]))
    build = time.perf_counter() - t0
    sol = solver.solve(data, tol, reuse=caps is None, accept=("Solved",))
    solver.add_timing(timings, sol, build)
    h_lp = -sol.objective * vmax
    if not abs(h_lp - upper) <= SOLVER_SLACK * tol.solver * scale:
        raise SolverError(f"the support LP gives {h_lp!r} where the closed form gives {upper!r}", sol.status)


def quality(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None,
            fc: ForceClosureResult | None = None, cone: str = "polyhedral",
            max_iter: int | None = None, *, support_lp: bool = False) -> QualityResult:
    """Quality ``Q`` (distance from the origin to the nearest hull facet) without Qhull.

    Support-function method: keep an inner polytope ``P`` of primitive
    wrenches (``P ⊂ hull``) as an :class:`~icr_opt.polytope.IncrementalHull`;
    take its facet ``(a, δ)`` nearest the origin and the support
    ``h(a) = max_{w ∈ hull} a · w`` (closed form: the largest ``a · w_i``; in 2D
    both cone models give it).  ``Q ≤ h(a)`` for every unit ``a`` and, the
    origin being inside ``P``, ``Q ≥ min δ``.  When the maximiser is within
    the hull tolerance of the facet plane the facet is a hull facet and
    ``Q = δ``; otherwise the maximiser is added to ``P`` (only the facets it
    sees change).  Each step adds a new primitive, so at most ``2k − d``
    steps are taken.  At the end the facet structure of ``P`` is checked
    (every point beneath every facet, each ridge shared by two facets).  The
    upper bound is the support LP's optimum in closed form (``λ`` on the
    largest ``a · w_i``, dual value that largest ``a · w_i``: a certified
    optimum without a solver); ``support_lp`` also solves that LP / SOCP with
    Clarabel and checks that it agrees.

    Parameters
    ----------
    cs : ContactSet
    tol : Tolerances
    F : Facets, optional
        Accepted for the common backend interface and not used.
    fc : ForceClosureResult, optional
        This backend's force-closure answer for ``cs`` (same ``tol`` and
        ``cone``), so that FC is decided once per grasp; solved when absent.
    cone : {"polyhedral", "circular"}
    max_iter : int, optional
        Maximum number of support queries.  None (the default): as many as
        the points need, which always converges (each unconverged query adds
        a new point, so at most ``N − d`` are taken for ``N`` primitives; a
        fixed default of 200 left grasps of a few hundred contacts in 6–8
        dimensions with a gap of 7–19 % and no sign of it but the bounds).
        A number: when reached, ``quality`` is the proven lower bound and
        ``lower < upper`` shows the remaining gap.
    support_lp : bool
        Also solve the support problem in the final direction with Clarabel
        (before issue 26 always done: one solve, its time in ``solve``) and
        raise SolverError unless its value matches the closed form.  The
        answer is the same either way.

    Returns
    -------
    QualityResult
        ``quality`` (0 if not FC), ``lower ≤ quality ≤ upper``, ``normal`` the
        unit normal of the attaining facet (every primitive has ``a·w ≤
        upper``), ``offset = upper``, ``iterations`` = support queries,
        ``timings`` with ``build``, ``solve`` (Clarabel, summed over the
        force-closure test and, with ``support_lp``, the support problem) and ``total``
        (with ``fc`` given, its ``total`` plus this call's).

    Raises
    ------
    SolverError
        (``support_lp``) Clarabel failed, or its support value disagrees with
        the closed form by more than its accuracy.
    icr_opt.polytope.HullError
        The inner polytope met numerically inconsistent visibility, or the
        primitives are numerically flat although the FC test found full rank.
    """
    t_start = time.perf_counter()
    cone = _check_cone(cone)
    if max_iter is not None and (isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer))
                                 or max_iter < 1):
        raise InputError(f"max_iter must be None or an integer ≥ 1, got {max_iter!r}", field="max_iter")
    if not isinstance(support_lp, (bool, np.bool_)):
        raise InputError(f"support_lp must be True or False, got {support_lp!r}", field="support_lp")
    given = 0.0  # a force-closure test done before this call: its time counts in total, as its solve does in solve
    if fc is None:
        fc = force_closure(cs, tol, cone=cone)
    else:
        given = fc.timings.get("total", fc.timings.get("build", 0.0) + fc.timings.get("solve", 0.0))
    timings = {"build": fc.timings.get("build", 0.0), "solve": fc.timings.get("solve", 0.0)}
    if not fc.force_closure:
        timings["total"] = given + time.perf_counter() - t_start
        u = fc.direction
        off = float(np.max(cs.points @ u)) if u is not None and cs.k else 0.0
        return QualityResult(0.0, 0.0, max(off, 0.0), u, off, False, NAME, 0, timings)
    if cone == "polyhedral":
        X0 = _points(cs)    # the contact set's primitives (finite: the FC test checked them)
        d = X0.shape[1]
    else:
        G, mu = _contact_arrays(cs)
        d = G.shape[1]
        X0 = primitive_wrenches(G, mu).reshape(-1, d)
    Xc, D, eps = _normalized(X0)
    found = None
    if max_iter is None and _ADJACENT:  # new planes from their neighbours' (no QR each); on trouble, as before
        try:
            found = _inner_polytope(X0, Xc, D, eps, tol, None, AdjacentHull)
        except HullError:
            found = None
    for merge in MERGE_STEPS if found is None else ():  # near-coincident primitives (μ ≲ 1e-11) make
        try:                                             # degenerate simplices: merge them
            found = _inner_polytope(X0, Xc[_spread_rows(Xc, merge * eps)] if merge else Xc, D, eps, tol, max_iter)
            break
        except HullError as e:
            failure = e
    if found is None:
        raise failure
    normal, q, lower, upper, iterations = found
    if support_lp:  # cross-check the upper bound: Clarabel's support value in direction ``normal``
        _support_check(X0, None if cone == "polyhedral" else (G, mu), normal, upper, tol, timings)

    q = min(q, upper)
    lower = min(lower, q)
    timings["total"] = given + time.perf_counter() - t_start
    return QualityResult(float(q), float(lower), float(upper), normal, float(upper), True, NAME, iterations, timings)
