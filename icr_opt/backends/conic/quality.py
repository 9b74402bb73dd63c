"""Facets (brute force, no Qhull) and the quality Q by support-function queries."""

from __future__ import annotations

import math
import time

import numpy as np

from ...cone_rule import check_cone as _check_cone
from ...errors import InputError
from ...polytope import MAX_SUBSETS, affine_rank, dedupe_planes, enumerate_facets, facet_planes, subset_chunks, \
    supporting_planes
from ...tolerance import DEFAULT, Tolerances, wrench_scale
from ...wrench import ContactSet, primitive_wrenches
from ..base import Facets, QualityResult
from .fc import NAME, _contact_arrays, force_closure
from .problems import _build_support_circular, _build_support_polyhedral
from .solver import _add_timing, _compiled

__all__ = ["facets", "quality"]

# Relative weight above which a variable of a support LP "carries weight".
_WEIGHT_RTOL = 1e-3

# Relative tolerance of the inner polytope's facet planes in :func:`quality`.
_EXACT_EPS = 1e-12


def facets(cs: ContactSet, tol: Tolerances = DEFAULT) -> Facets:
    """:func:`enumerate_facets` of the primitive wrenches ``cs.points`` (2k, d)."""
    return enumerate_facets(cs.points, tol)


def _exact_support(G: np.ndarray, mu: np.ndarray, a: np.ndarray) -> float:
    """``max`` of ``a · w`` over the friction cones with ``f_n`` summing to 1 (closed form).

    For each contact ``a · G_c[:, 0] + |μ_c| ‖G_c[:, 1:]ᵀ a‖``; in 2D this is the
    largest ``a · w_i`` over the primitives, for both cone models.
    """
    pn = G[:, :, 0] @ a
    pt = np.einsum("kdj,d->kj", G[:, :, 1:], a)
    return float(np.max(pn + np.abs(mu) * np.linalg.norm(pt, axis=1)))


class _InnerPolytope:
    """Points known to lie in the hull and the facet planes of their convex hull."""

    def __init__(self, X: np.ndarray, eps: float):
        self.X = X
        self.eps = eps
        self.a, self.h = facet_planes(X, eps)

    def add(self, p: np.ndarray) -> None:
        X, eps = self.X, self.eps
        n_old, d = X.shape
        Xn = np.vstack([X, p[None, :]])
        keep = self.a @ p <= self.h + eps
        a_old, h_old = self.a[keep], self.h[keep]
        parts_a, parts_h = [a_old], [h_old]
        pool = np.arange(n_old)
        if math.comb(n_old, d - 1) > MAX_SUBSETS:
            raise InputError("inner polytope too large for brute-force facet updates")
        chunk = max(256, min(50_000, int(2_000_000 // max(n_old + 1, 1))))
        for sub in subset_chunks(pool, d - 1, np.array([n_old]), chunk):
            a, h = supporting_planes(Xn, sub, eps)
            parts_a.append(a)
            parts_h.append(h)
        self.X = Xn
        self.a, self.h = dedupe_planes(Xn, np.concatenate(parts_a), np.concatenate(parts_h), eps)


def _support_query(G: np.ndarray, mu: np.ndarray, X: np.ndarray, a: np.ndarray, cone: str,
                   tol: Tolerances, timings: dict):
    """Solve the support problem in direction ``a`` (normalised data).

    Returns ``(h_solver, candidates)`` where candidates are rows of primitive
    points (N_c, d) carrying weight in the solution (2D: the maximising edges).
    """
    k = G.shape[0]
    if cone == "polyhedral":
        N = X.shape[0]
        prob = _compiled(("support", "polyhedral", N), lambda: _build_support_polyhedral(N))
        v = X @ a
        sol = prob.solve({"v": v}, tol)
        lam = sol.values["lam"]
        h = float(v @ lam)
        idx = np.flatnonzero(lam > _WEIGHT_RTOL * lam.max())
        cand = X[idx]
    else:
        nt = G.shape[2] - 1
        prob = _compiled(("support", "circular", k, nt), lambda: _build_support_circular(k, nt))
        pn = G[:, :, 0] @ a
        pt = np.einsum("kdj,d->jk", G[:, :, 1:], a) * mu[None, :]
        values = {"pn": pn}
        for j in range(nt):
            values[f"pt{j}"] = pt[j]
        sol = prob.solve(values, tol)
        fn, tau = sol.values["fn"], sol.values["tau"]
        h = float(pn @ fn + np.sum(pt * tau))
        cs_idx = np.flatnonzero(fn > _WEIGHT_RTOL * fn.max())
        if nt == 1:
            # 2D: the support of a contact's cone is one of its edges, τ = ±f_n
            # (edge 0 for +, edge 1 for −; both on a tie).
            ratio = tau[0, cs_idx] / np.maximum(fn[cs_idx], 1e-300)
            tie = np.abs(ratio) <= 1e-6
            edge = np.where(ratio >= 0, 0, 1)
            rows = [2 * cs_idx + edge, 2 * cs_idx[tie] + (1 - edge[tie])]
            cand = X[np.concatenate(rows)]
        else:  # the support point of each weighted cone (not a primitive)
            dirn = tau[:, cs_idx] / np.maximum(fn[cs_idx], 1e-300) * mu[cs_idx][None, :]
            cand = G[cs_idx, :, 0] + np.einsum("kdj,jk->kd", G[cs_idx, :, 1:], dirn)
    _add_timing(timings, sol)
    return h, cand


def _refit_plane(X: np.ndarray, a: np.ndarray, h: float, eps: float):
    """Least-squares plane through the points of ``X`` within ``eps`` of ``a·w = h``."""
    on = X[np.abs(X @ a - h) <= eps]
    d = X.shape[1]
    if on.shape[0] < d:
        return a, h
    c = on.mean(axis=0)
    _, s, vt = np.linalg.svd(on - c, full_matrices=True)
    n = vt[-1]
    if n @ a < 0:
        n = -n
    if np.linalg.norm(n - a) > 1e-6:
        return a, h
    return n, float(n @ c)


def quality(cs: ContactSet, tol: Tolerances = DEFAULT, F: Facets | None = None, cone: str = "polyhedral",
            max_iter: int = 200) -> QualityResult:
    """Quality ``Q`` (distance from the origin to the nearest hull facet) without Qhull.

    Support-function method (Zheng 2013): keep an inner polytope ``P`` of
    primitive wrenches (so ``P ⊂ hull``), take the facet ``(a, δ)`` of ``P``
    nearest the origin, query the support ``h(a) = max_{w ∈ hull} a · w`` with
    Clarabel (LP for polyhedral cones, SOCP for circular ones).  ``Q ≤ h(a)``
    for every unit ``a`` and, once the origin is inside ``P``, ``Q ≥ δ``.  If
    ``h(a) − δ ≤ tol.solver · scale`` the facet of ``P`` is a facet of the hull
    and ``Q = δ``; otherwise the primitives carrying weight in the support
    solution are added to ``P``.  The upper bound uses the exact support
    (closed form in numpy, equal to the solver's value to its accuracy), and
    the final plane is refitted through the primitives lying on it, so the
    result is exact to rounding for polyhedral cones (and circular cones in
    2D, where the two models are the same set).

    Parameters
    ----------
    cs : ContactSet
    tol : Tolerances
    cone : {"polyhedral", "circular"}
    max_iter : int
        Maximum number of support queries.  When reached, ``quality`` is the
        proven lower bound and ``lower < upper`` shows the remaining gap.

    Returns
    -------
    QualityResult
        ``quality`` (0 if not FC), ``lower ≤ quality ≤ upper``, ``normal`` the
        unit normal of the attaining facet (every primitive has ``a·w ≤
        upper``), ``offset = upper``, ``iterations`` = support queries,
        ``timings`` with ``compile``, ``solve`` (summed over all solves,
        including the force-closure test) and ``total``.
    """
    t_start = time.perf_counter()
    cone = _check_cone(cone)
    if max_iter < 1:
        raise InputError(f"max_iter must be ≥ 1, got {max_iter!r}", field="max_iter")
    fc = force_closure(cs, tol, cone=cone)
    timings = {"compile": fc.timings.get("compile", 0.0), "solve": fc.timings.get("solve", 0.0)}
    if not fc.force_closure:
        timings["total"] = time.perf_counter() - t_start
        u = fc.direction
        off = float(np.max(cs.points @ u)) if u is not None and cs.k else 0.0
        return QualityResult(0.0, 0.0, max(off, 0.0), u, off, False, NAME, 0, timings)
    G, mu = _contact_arrays(cs)
    d = G.shape[1]
    X0 = primitive_wrenches(G, mu).reshape(-1, d)
    scale = wrench_scale(X0)
    X = X0 / scale
    Gs = G / scale
    # P's facets are supporting to within _EXACT_EPS (relative), not
    # tol.incidence: Q is then the exact nearest-facet distance (as Qhull's),
    # not that of a plane merged from nearly coplanar facets.
    eps = _EXACT_EPS
    stop = max(tol.solver, 1e-13)

    # Initial inner polytope: the primitives extreme along ±e_j (a valid P ⊂ hull);
    # grown along null directions until full-dimensional.
    chosen = set(np.argmax(X, axis=0).tolist()) | set(np.argmin(X, axis=0).tolist())
    while True:
        idx = np.array(sorted(chosen))
        P = X[idx]
        if affine_rank(P, tol.rank_rtol) >= d:
            break
        C = P - P.mean(axis=0)
        _, _, vt = np.linalg.svd(C, full_matrices=True)
        u = vt[-1]
        before = len(chosen)
        chosen |= {int(np.argmax(X @ u)), int(np.argmin(X @ u))}
        if len(chosen) == before:  # pragma: no cover - impossible for a full-rank set
            chosen |= set(range(X.shape[0]))
    inner = _InnerPolytope(X[np.array(sorted(chosen))], eps)

    upper = np.inf
    best_a = None
    iterations = 0
    converged = False
    a = inner.a[0]
    delta = float(inner.h[0])
    while iterations < max_iter:
        j = int(np.argmin(inner.h))
        a, delta = inner.a[j], float(inner.h[j])
        _, cand = _support_query(Gs, mu, X, a, cone, tol, timings)
        iterations += 1
        h_exact = _exact_support(Gs, mu, a)
        if h_exact < upper:
            upper, best_a = h_exact, a.copy()
        if h_exact - delta <= stop:
            converged = True
            break
        new = cand[cand @ a > delta + stop]
        if new.shape[0] == 0:
            # the solver's support points are off by its accuracy: use the exact maximiser
            new = X[[int(np.argmax(X @ a))]]
        added = False
        for p in new:
            if not np.any(np.all(inner.X == p, axis=1)):
                inner.add(p)
                added = True
        if not added:
            # Every maximiser is already in P: it lies within _EXACT_EPS of the
            # facet plane (P's facets are supporting within that tolerance), so the
            # facet is a hull facet up to that tolerance.
            converged = True
            break

    lower = max(delta, 0.0) if converged else max(float(np.min(inner.h)), 0.0)
    if converged:
        a_fit, q = _refit_plane(X, a, delta, eps)
        h_fit = float(np.max(X @ a_fit))
        normal, up = a_fit, h_fit
        q = min(max(q, 0.0), up)
        lower = min(lower, q)
    else:
        normal, up = best_a, upper
        q = lower
    timings["total"] = time.perf_counter() - t_start
    return QualityResult(float(q * scale), float(lower * scale), float(up * scale), normal,
                         float(up * scale), True, NAME, iterations, timings)
