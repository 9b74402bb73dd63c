"""Grasp quality measures besides ``l1``: ``linf`` (Ferrari–Canny ε∞), ``volume`` and ``task`` (docs/concepts.md §10).

Every measure is computed in the contact set's wrench coordinates (the
chosen basis and ``torque_length``), from the contacts' primitive wrenches
``P`` ``(k, E, d)`` (the polyhedral cones: 2D edges, 3D pyramids, soft-finger
primitives) or, for exact cones, from their closed-form support functions.

* ``l1``: ``Q``, the radius of the largest origin-centred ball in
  ``W₁ = conv(P)`` (unit *total* normal force); the backends' own answer.
* ``linf``: the radius of the largest origin-centred ball in the Minkowski
  sum ``W∞ = Σ_c conv({0} ∪ P_c)`` (each contact's normal force ≤ 1 on its
  own); 0 when not force closure (``W∞`` has the origin inside exactly when
  ``W₁`` does).  Two ways, the same number:

  - ``facets`` (the ``hull`` backend): the hull of the sums of one point of
    ``{0} ∪ P_c`` per contact, pruned to the hull's vertices after each
    contact (the vertices of a Minkowski sum are sums of vertices), Qhull
    through the ``hull`` backend's facets; exponential in
    ``k``, offered while each step has at most :data:`LINF_HULL_MAX_POINTS`
    sums;
  - ``support`` (the ``conic`` backend): no enumeration.  The support
    function of a Minkowski sum is the sum of the supports,
    ``h∞(u) = Σ_c max(0, max_e u · p_ce)`` (an LP, solved in closed form and
    by Clarabel at the end), attained at the sum of the maximisers.  An
    inner polytope ``P ⊂ W∞`` (the primitives, then support points) is grown
    by beneath-beyond (:class:`icr_opt.polytope.IncrementalHull`, numpy); in
    the direction ``a`` of its nearest facet (offset ``δ``), ``h∞(a) ≥ Q∞ ≥
    δ``.  When ``h∞(a) = δ`` the facet supports ``W∞``, so ``Q∞ = δ``
    exactly; otherwise the maximiser, a vertex of ``W∞`` beyond the facet,
    joins ``P``.  Each step adds a vertex of ``W∞``, so the loop ends.
* ``volume``: the volume of ``conv(P)`` (units: wrench coordinates to the
  power ``d``), Qhull only.  Reported for any grasp (0 when flat).
* ``task``: the largest ``s`` with ``s · T ⊂ conv({0} ∪ P)`` for a task
  wrench set ``T`` given by its vertices ``(n, d)``; by the facets of the
  hull (``s = min_k h_k / max_j a_k · t_j``) or by one LP
  (the ``conic`` backend's); over the exact cones an SOCP.

The solver steps are the backends': each backend's ``measure`` method calls
:func:`polyhedral_measure` or :func:`cone_measure` with its facets or its
LPs, so this module calls no solver itself.  Reported for any grasp (a grasp that is not force
  closure may still hold a task).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .choices import MEASURES  # the measure names (defined there for the CLI's parser)
from .errors import InputError, SolverError
from .polytope import HullError, IncrementalHull, initial_simplex
from .tolerance import (
    DEFAULT,
    HULL_EPS,
    QUALITY_REL_GAP,
    SOLVER_SLACK,
    TINY,
    Tolerances,
    column_scales,
    rank_from_singular_values,
    wrench_scale,
)

__all__ = [
    "LINF_HULL_MAX_POINTS",
    "MEASURES",
    "MeasureResult",
    "check_measure",
    "check_task",
    "linf_by_facets",
    "linf_by_support",
    "minkowski_vertices",
    "polyhedral_measure",
    "cone_measure",
    "cone_support",
    "polyhedral_linf_support",
    "require",
    "supported",
    "task_by_facets",
    "volume_by_hull",
]


#: Largest number of sums one step of the ``linf`` hull enumeration may hull (a size, not a tolerance).
LINF_HULL_MAX_POINTS = 20_000

#: Support queries allowed to the ``linf`` support loop before it is a SolverError (a count).
MAX_SUPPORT_QUERIES = 20_000

#: Nearest facets whose support points a round of the curved support loop adds (a count).
CURVED_FACETS_PER_ROUND = 8


@dataclass(frozen=True, eq=False)
class MeasureResult:
    """One quality measure of one grasp.

    Attributes
    ----------
    measure : str
        One of :data:`MEASURES`.
    quality : float
        Its value (0 for ``l1``/``linf`` when not force closure).
    lower, upper : float
        Proven bounds (equal where the method is exact).
    normal : ndarray, shape (d,), optional
        ``l1``/``linf``: the unit normal of the nearest facet (attaining ``upper``).
    method : str
        ``"facets"`` (Qhull), ``"support"`` (support loop), ``"lp"``, ``"socp"``.
    iterations : int
        Support queries (``support``) or hulled sums (``facets`` of ``linf``).
    timings : dict
    """

    measure: str
    quality: float
    lower: float
    upper: float
    normal: np.ndarray | None = None
    method: str = "facets"
    iterations: int = 0
    timings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"measure": self.measure, "quality": float(self.quality), "lower": float(self.lower),
                "upper": float(self.upper), "normal": None if self.normal is None else self.normal.tolist(),
                "method": self.method, "iterations": int(self.iterations), "timings": dict(self.timings)}


def check_measure(measure) -> str:
    """``measure`` if it is one of :data:`MEASURES`, else an InputError on field ``measure``."""
    if not isinstance(measure, str) or measure not in MEASURES:
        raise InputError(f"unknown measure {measure!r} (choose one of {', '.join(MEASURES)})", field="measure")
    return measure


def check_task(task, d: int) -> np.ndarray:
    """The task wrench set's vertices as a finite ``(n, d)`` array with a nonzero row, else an InputError on ``task``."""
    if task is None:
        raise InputError("measure 'task' needs the task wrench set (task=..., --task FILE): its vertices (n, d)",
                         field="task")
    T = np.asarray(task, dtype=float)
    T = T.reshape(1, -1) if T.ndim == 1 else T
    if T.ndim != 2 or T.shape[1] != d or T.shape[0] == 0:
        raise InputError(f"the task wrench set must be vertices of shape (n, {d}), got shape {np.shape(task)}",
                         field="task")
    if not np.all(np.isfinite(T)) or not np.any(T != 0):
        raise InputError("the task wrench set must be finite with a nonzero vertex", field="task")
    return T


def supported(backend) -> tuple:
    """The measures ``backend`` offers (its ``measures`` flag; ``("l1",)`` for a backend without one)."""
    return tuple(getattr(backend, "measures", ("l1",)))


def require(backend, measure: str) -> None:
    """InputError on field ``measure`` when ``backend`` does not offer ``measure``."""
    if measure not in supported(backend):
        raise InputError(f"measure {measure!r} is not offered by the {backend.name} backend (it offers "
                         f"{', '.join(supported(backend))})", field="measure")


# --------------------------------------------------------------------------- linf by enumeration

def _distinct_rows(X: np.ndarray) -> np.ndarray:
    return np.unique(X, axis=0)


def minkowski_vertices(P: np.ndarray, force_closure: bool = True, tol: Tolerances = DEFAULT) -> tuple[np.ndarray, tuple | None, int]:
    """``(V, planes, hulled)``: the vertices of ``Σ_c conv({0} ∪ P_c)``, its planes ``(normals, offsets)`` and the sums hulled.

    ``P`` ``(k, E, d)``.  Contact by contact, the sums of the points so far
    with ``{0} ∪ P_c`` are pruned to their hull's vertices when they are full
    dimensional (Qhull, :func:`icr_opt.qhull.hull_vertices_planes`).
    ``planes`` is None when the sum is flat.  InputError (field ``measure``)
    when a step would hull more than :data:`LINF_HULL_MAX_POINTS` sums.
    """
    from .qhull import hull_vertices_planes

    P = np.asarray(P, dtype=float)
    d = P.shape[-1]
    S = np.zeros((1, d))
    hulled, planes = 0, None
    for c in range(P.shape[0]):
        pts = _distinct_rows(np.vstack([np.zeros((1, d)), P[c]]))
        if S.shape[0] * pts.shape[0] > LINF_HULL_MAX_POINTS:
            raise InputError(f"measure 'linf' on the hull backend would hull {S.shape[0] * pts.shape[0]} sums at "
                             f"contact {c} (more than {LINF_HULL_MAX_POINTS}); use the conic backend, which does "
                             "not enumerate", field="measure")
        S = _distinct_rows((S[:, None, :] + pts[None, :, :]).reshape(-1, d))
        hulled += S.shape[0]
        planes = None
        if S.shape[0] > d and (c == P.shape[0] - 1 and force_closure or _solid(S, tol)):
            vertices, normals, offsets = hull_vertices_planes(S)
            S, planes = S[vertices], (normals, offsets)
    return S, planes, hulled


def _solid(S: np.ndarray, tol: Tolerances) -> bool:
    """The points are full dimensional (their affine rank is ``d``; the numerical-rank rule of icr_opt.tolerance)."""
    from .tolerance import affine_rank

    return affine_rank(S, tol.rank_rtol, wrench_scale(S)) == S.shape[1]


def linf_by_facets(P: np.ndarray, force_closure: bool, tol: Tolerances = DEFAULT) -> MeasureResult:
    """``Q∞`` from the facets of the enumerated Minkowski sum (module docstring); 0 when not force closure."""
    t0 = time.perf_counter()
    if not force_closure:  # the sum has the origin on its boundary or outside: no ball
        return MeasureResult("linf", 0.0, 0.0, 0.0, None, "facets", 0, {"total": time.perf_counter() - t0})
    _, (normals, offsets), hulled = minkowski_vertices(P, True, tol)
    j = int(np.argmin(offsets))
    q = max(float(offsets[j]), 0.0)
    return MeasureResult("linf", q, q, q, normals[j].copy(), "facets", hulled, {"total": time.perf_counter() - t0})


# --------------------------------------------------------------------------- support loop (no enumeration)

def polyhedral_linf_support(P: np.ndarray) -> Callable:
    """The support of ``Σ_c conv({0} ∪ P_c)``: ``a (d,) -> (h, x)`` with ``h = Σ_c max(0, max_e a · p_ce)``."""
    P = np.asarray(P, dtype=float)

    def support(a: np.ndarray):
        V = P @ a                                   # (k, E)
        e = np.argmax(V, axis=1)
        best = V[np.arange(V.shape[0]), e]
        on = best > 0
        return float(np.sum(best[on])), P[np.flatnonzero(on), e[on]].sum(axis=0)

    return support


def _append_row(H: IncrementalHull, x: np.ndarray, used: int) -> int:
    """Write ``x`` as row ``used`` of ``H.X`` (doubling it when full; unused rows are the origin, inside); its index."""
    if used == H.X.shape[0]:
        X = np.zeros((2 * used, H.X.shape[1]))
        X[:used] = H.X
        H.X = X
        H.in_hull = np.concatenate([H.in_hull, np.zeros(used, dtype=bool)])
    H.X[used] = x
    return used


def linf_by_support(start: np.ndarray, support: Callable, tol: Tolerances = DEFAULT, *, measure: str = "linf",
                    rel_gap: float = 0.0, max_queries: int = MAX_SUPPORT_QUERIES) -> MeasureResult:
    """The inradius about the origin of a convex set given by its support function (module docstring).

    Parameters
    ----------
    start : ndarray, shape (N, d)
        Points of the set whose hull has the origin inside (the primitives of a force-closure grasp).
    support : callable
        ``a (d,) -> (h(a), x)``: the support value in the unit direction ``a`` and a point attaining it.
    rel_gap : float
        0 for a polytope (stop when the nearest facet supports the set); for a
        curved set, stop when ``upper − lower ≤ rel_gap · upper``.

    Returns a MeasureResult with proven ``lower ≤ quality ≤ upper`` (``quality = lower``).
    Raises SolverError (or HullError) when it cannot get there within ``max_queries`` queries.
    """
    t0 = time.perf_counter()
    X0 = np.asarray(start, dtype=float)
    D = column_scales(X0)
    Xc = X0 / D
    if rel_gap > 0:
        return _curved_loop(X0, support, tol, measure, rel_gap, max_queries, t0)
    eps = HULL_EPS * wrench_scale(Xc)
    first = initial_simplex(Xc, tol.rank_rtol)
    if first is None:
        raise HullError("the primitive wrenches are numerically flat; the inner polytope cannot start")
    buf = np.zeros((max(2 * Xc.shape[0], 16), Xc.shape[1]))
    buf[:Xc.shape[0]] = Xc
    H = IncrementalHull(buf, first, eps)
    for i in range(Xc.shape[0]):
        if not H.in_hull[i]:
            H.add(i)
    used = Xc.shape[0]
    upper, best, lower = math.inf, None, 0.0
    for it in range(1, max_queries + 1):
        n = H.normals / D
        norm = np.sqrt(np.einsum("ij,ij->i", n, n))
        h = H.offsets / norm
        j = int(np.argmin(h))
        a = n[j] / norm[j]
        lower = max(float(h[j]), 0.0)
        hs, x = support(a)
        if hs < upper:
            upper, best = hs, a
        gap_c = (hs - float(h[j])) * norm[j]        # the support point's height over facet j, in the loop's coordinates
        if gap_c <= eps or (rel_gap > 0 and upper - lower <= rel_gap * upper):
            lower = min(_checked_lower(H, used, D, eps, tol), lower)
            q = min(lower, upper)
            return MeasureResult(measure, q, q, upper, best, "support", it, {"total": time.perf_counter() - t0})
        used = _append_row(H, x / D, used)
        if not H.add(used):
            raise HullError("a support point beyond the nearest facet was not added")
        used += 1
    raise SolverError(f"the support loop of measure {measure!r} did not converge in {max_queries} queries "
                      f"(bounds {lower!r} ≤ Q ≤ {upper!r})")


def _curved_loop(X0: np.ndarray, support: Callable, tol: Tolerances, measure: str, rel_gap: float,
                 max_queries: int, t0: float) -> MeasureResult:
    """:func:`linf_by_support` over a curved set: the inner polytope hulled afresh by Qhull each round.

    Support points crowd on a curved cap, where the incremental hull's
    visibility tests become inconsistent; Qhull (through
    :func:`icr_opt.qhull.hull_vertices_planes`, with its retries) hulls the
    points kept so far, as the 3D conic quality does.  Each round queries the
    support in the directions of the :data:`CURVED_FACETS_PER_ROUND` nearest
    facets and adds the support points beyond them; it stops when the
    relative gap is at most ``rel_gap``.
    """
    from .qhull import hull_vertices_planes

    X = X0.copy()
    upper, best, lower, queries = math.inf, None, 0.0, 0
    while queries < max_queries:
        _, normals, offsets = hull_vertices_planes(X)
        order = np.argsort(offsets)[:CURVED_FACETS_PER_ROUND]
        lower = max(float(offsets[order[0]]), 0.0)
        new = []
        for f in order:
            hs, x = support(normals[f])
            queries += 1
            if hs < upper:
                upper, best = hs, normals[f].copy()
            if hs > offsets[f]:
                new.append(x)
        if upper - lower <= rel_gap * upper:
            return MeasureResult(measure, lower, lower, upper, best, "support", queries,
                                 {"total": time.perf_counter() - t0})
        if not new:  # pragma: no cover - a facet below the gap has a support point beyond it
            raise SolverError(f"the support loop of measure {measure!r} found no point beyond its nearest facets")
        X = np.vstack([X, np.array(new)])
    raise SolverError(f"the support loop of measure {measure!r} did not converge in {max_queries} queries "
                      f"(bounds {lower!r} ≤ Q ≤ {upper!r})")


def _checked_lower(H: IncrementalHull, used: int, D: np.ndarray, eps: float, tol: Tolerances) -> float:
    """The origin's distance to the nearest facet of the inner polytope, its facets checked.

    The incremental hull's facets are checked (every point beneath every
    facet, :meth:`~icr_opt.polytope.IncrementalHull.check`); when they fail
    (support points crowding on a curved cap), the hull of the same points is
    grown afresh (:func:`icr_opt.polytope.grow_hull`, farthest point first)
    and checked.  Raises HullError when neither is consistent.
    """
    from .polytope import grow_hull

    try:
        H.check(4 * eps)
        G = H
    except HullError:
        G = grow_hull(H.X[:used], eps, tol.rank_rtol)
        if G is None:
            raise HullError("the inner polytope is numerically flat") from None
        G.check(4 * eps)
    n = G.normals / D
    norm = np.sqrt(np.einsum("ij,ij->i", n, n))
    return max(float(np.min(G.offsets / norm)), 0.0)


def _certify_upper(result: MeasureResult, V: np.ndarray, tol: Tolerances, scale: float,
                   support_lp: Callable) -> MeasureResult:
    """Check ``result.upper`` against the backend's Minkowski support LP ``support_lp(V, tol)`` with values
    ``V`` ``(k, E)`` in its direction."""
    h_lp = support_lp(V, tol)
    if not abs(h_lp - result.upper) <= SOLVER_SLACK * tol.solver * scale:
        raise SolverError(f"the Minkowski support LP gives {h_lp!r} where the closed form gives {result.upper!r}")
    return result


# --------------------------------------------------------------------------- volume and task by the hull

def volume_by_hull(points: np.ndarray, F, tol: Tolerances = DEFAULT) -> MeasureResult:
    """The volume of ``conv(points)`` ``(N, d)``; ``F`` its facets (no facets: flat, volume 0)."""
    from .qhull import hull_volume

    t0 = time.perf_counter()
    X = np.asarray(points, dtype=float)
    if F is None or not F.n_facets:
        v = 0.0
    else:  # column-normalized for Qhull, scaled back: vol(X) = vol(X / D) · Π D
        D = column_scales(X)
        v = hull_volume(X / D) * float(np.prod(D))
    return MeasureResult("volume", v, v, v, None, "facets", 0, {"total": time.perf_counter() - t0})


def task_by_facets(points: np.ndarray, T: np.ndarray, tol: Tolerances, facets_of: Callable) -> MeasureResult:
    """Largest ``s`` with ``s T ⊂ conv({0} ∪ points)`` from the hull's facets (module docstring).

    ``facets_of(points, tol)``: the backend's facets.  A flat hull is handled
    in its span (a task vertex out of it gives ``s = 0``).
    """
    t0 = time.perf_counter()
    X = np.vstack([np.zeros((1, points.shape[1])), np.asarray(points, dtype=float)])
    scale = wrench_scale(X)
    _, sv, vt = np.linalg.svd(X, full_matrices=False)
    r = rank_from_singular_values(sv, tol.rank_rtol)
    B = vt[:r].T                                     # (d, r) an orthonormal basis of the span
    off = T - (T @ B) @ B.T
    if r == 0 or np.any(np.linalg.norm(off, axis=1) > tol.incidence * max(scale, wrench_scale(T))):
        s = 0.0
    elif r == 1:
        x, t = X @ B[:, 0], T @ B[:, 0]
        hi, lo = float(np.max(x)), float(np.min(x))
        s = min([hi / tj for tj in t if tj > 0] + [lo / tj for tj in t if tj < 0] + [math.inf])
    else:
        Xr, Tr = X @ B, T @ B
        F = facets_of(Xr, tol)
        reach = Tr @ F.normals.T                     # (n, F)
        worst = reach.max(axis=0)
        pos = worst > tol.incidence * wrench_scale(Tr)  # a task vertex on a facet plane through the origin: no bound
        s = float(np.min(np.maximum(F.offsets[pos], 0.0) / worst[pos])) if np.any(pos) else math.inf
    if not math.isfinite(s):  # pragma: no cover - a bounded set and a nonzero task vertex
        raise SolverError("the task scale is unbounded")
    return MeasureResult("task", s, s, s, None, "facets", 0, {"total": time.perf_counter() - t0})


# --------------------------------------------------------------------------- entry points

def polyhedral_measure(P: np.ndarray, measure: str, *, force_closure: bool, tol: Tolerances = DEFAULT, task=None,
                       F=None, facets_of: Callable | None = None, support_lp: Callable | None = None,
                       task_lp: Callable | None = None) -> MeasureResult:
    """``measure`` (not ``l1``) of the polyhedral primitives ``P`` ``(k, E, d)``, by the backend's means.

    With ``facets_of(points, tol)`` (the ``hull`` backend's facets): by
    enumeration and facets (``F``: the facets of ``conv(P)`` when known).
    Else by the support loop, checked by ``support_lp(V, tol)`` (the
    Minkowski support LP), and ``task_lp(points, T, tol)`` (the ``conic``
    backend's LPs).  The backends call this (their ``measure`` method).
    """
    if facets_of is None and measure in ("linf", "task") and (support_lp if measure == "linf" else task_lp) is None:
        raise InputError(f"measure {measure!r} of bare primitives needs a backend's means: facets_of (hull) or"
                         " support_lp / task_lp (conic); analyze_grasp(..., measure=...) passes them", field="measure")
    P = np.asarray(P, dtype=float)
    d = P.shape[-1]
    points = P.reshape(-1, d)
    if measure == "linf":
        if facets_of is not None:
            return linf_by_facets(P, force_closure, tol)
        if not force_closure:
            return MeasureResult("linf", 0.0, 0.0, 0.0, None, "support")
        res = linf_by_support(points, polyhedral_linf_support(P), tol)
        return _certify_upper(res, P @ res.normal, tol, wrench_scale(points), support_lp)
    if measure == "volume":
        if facets_of is None:
            raise InputError("measure 'volume' is computed from the hull's facets only (the hull backend)",
                             field="measure")
        return volume_by_hull(points, facets_of(points, tol) if F is None else F, tol)
    if measure == "task":
        T = check_task(task, d)
        if facets_of is not None:
            return task_by_facets(points, T, tol, facets_of)
        t0 = time.perf_counter()
        s = task_lp(points, T, tol)
        return MeasureResult("task", s, s, s, None, "lp", 1, {"total": time.perf_counter() - t0})
    raise InputError(f"measure {measure!r} is the backend's own quality", field="measure")


def cone_support(G: np.ndarray, mu, Gm: np.ndarray | None = None, gamma=None, *, linf: bool) -> Callable:
    """Support of the exact-cone wrench set (3D circular cones, optionally with torsion ``|τ_n| ≤ γ f_n``).

    Per contact, with unit normal force, the support in ``a`` is
    ``a · G n + μ ‖(a · G t₁, a · G t₂)‖ + γ |a · Gm|``; ``linf`` sums the
    positive parts over the contacts (the Minkowski sum), else the largest
    is taken (``l1``).  Returns ``a -> (h, x)``.
    """
    G = np.asarray(G, dtype=float)
    k = G.shape[0]
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (k,))
    g = np.zeros(k) if gamma is None else np.broadcast_to(np.asarray(gamma, dtype=float), (k,))
    Gm = np.zeros(G.shape[:2]) if Gm is None else np.asarray(Gm, dtype=float)

    def support(a: np.ndarray):
        p = np.einsum("d,kdj->kj", a, G)             # (k, 3)
        t = np.linalg.norm(p[:, 1:], axis=1)
        m = Gm @ a
        h = p[:, 0] + mu * t + g * np.abs(m)
        dirs = p[:, 1:] / np.maximum(t, TINY)[:, None]
        pts = (G[:, :, 0] + mu[:, None] * np.einsum("kdj,kj->kd", G[:, :, 1:], dirs)
               + (g * np.sign(m))[:, None] * Gm)     # (k, d) the maximisers
        if linf:
            on = h > 0
            return float(np.sum(h[on])), pts[on].sum(axis=0)
        c = int(np.argmax(h))
        return float(h[c]), pts[c]

    return support


def cone_measure(G: np.ndarray, mu, start: np.ndarray, measure: str, *, force_closure: bool,
                 tol: Tolerances = DEFAULT, task=None, Gm: np.ndarray | None = None, gamma=None,
                 rel_gap: float = QUALITY_REL_GAP, task_socp: Callable | None = None) -> MeasureResult:
    """``measure`` over exact 3D cones (the ``conic`` backend): ``linf`` by the support loop (to ``rel_gap``),
    ``task`` by the backend's SOCP ``task_socp(G, mu, Gm, gamma, T, tol)``; ``start`` ``(N, d)``: inscribed
    primitives to start the inner polytope from."""
    d = G.shape[1]
    if measure == "linf" or (measure == "l1" and Gm is not None):
        if not force_closure:
            return MeasureResult(measure, 0.0, 0.0, 0.0, None, "support")
        return linf_by_support(start, cone_support(G, mu, Gm, gamma, linf=measure == "linf"), tol,
                               measure=measure, rel_gap=rel_gap)
    if measure == "task":
        if task_socp is None:
            raise InputError("measure 'task' over exact cones needs the conic backend's task_socp; analyze_grasp("
                             "..., measure='task') passes it", field="measure")
        T = check_task(task, d)
        t0 = time.perf_counter()
        s = task_socp(G, mu, Gm, gamma, T, tol)
        return MeasureResult("task", s, s, s, None, "socp", 1, {"total": time.perf_counter() - t0})
    raise InputError(f"measure {measure!r} is not offered on exact cones (use the hull backend)", field="measure")
