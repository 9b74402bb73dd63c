"""Exact circular friction cones in 3D: FC by an SOCP, Q by support queries (see ``docs/three_d.md``).

The friction cone of a contact is ``{f_n n + f₁ t₁ + f₂ t₂ : ‖(f₁, f₂)‖ ≤ μ f_n}``;
with the force maps ``G_c`` ``(d, 3)`` of :mod:`icr_opt.three_d.wrench` its
wrenches with unit normal force form the disc ("cap")
``{G_c [1; μ τ] : ‖τ‖ ≤ 1}``.  The grasp's wrench set is the convex hull of
the caps.

Force closure (Clarabel, public API: ``clarabel.DefaultSolver`` with a scipy
CSC matrix and ``ZeroConeT`` / ``SecondOrderConeT`` cones)::

    max t  s.t.  Σ_c G_c [f_n,c; μ τ_c] = 0,  Σ_c f_n,c = 1,  ‖τ_c‖ ≤ f_n,c − t

in column-normalized coordinates (:func:`icr_opt.tolerance.column_scales` of
the caps' extreme coordinates).  FC iff the caps span ``R^d`` and
``t* > tol.margin``.  Certificates: the contact forces ``(k, 3)`` (checked by
:func:`check_contact_forces`) or a direction ``u`` whose exact support over
every cap is ≤ 0 (:func:`check_separating_direction`).  Degenerate input
(caps not spanning ``R^d``, or all on a hyperplane missing the origin) is
decided in numpy before any solve.

Quality: ``Q = min_{‖u‖=1} h(u)`` with the closed-form support
``h(u) = max_c (u · G_c n + μ ‖(u · G_c t₁, u · G_c t₂)‖)``.  Every ``h(u)`` is
an upper bound; an inner polytope of cap points (an inscribed pyramid, then
the exact support points of its nearest facets) gives the lower bound
(its facets are listed by Qhull).  Iterates until the relative gap is below
``rel_gap``; returns both bounds.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.spatial import ConvexHull, QhullError

from ..backends.base import ForceClosureResult, QualityResult
from ..errors import InputError, SolverError
from ..tolerance import (
    CAP_ACTIVE_TOL,
    CAP_SLSQP_FTOL,
    DEFAULT,
    QUALITY_REL_GAP,
    TINY,
    Tolerances,
    column_scales,
    rank_from_singular_values,
    wrench_scale,
)
from .wrench import ContactSet3D, pyramid_primitives

__all__ = [
    "NAME",
    "QUALITY_REL_GAP",
    "cap_support",
    "check_contact_forces",
    "check_separating_direction",
    "cone_zone_margins",
    "force_closure",
    "quality",
    "support_points",
]

NAME = "conic"

_OK = ("Solved", "AlmostSolved")


def _solve(q, A, b, cones, tol: Tolerances):
    """One Clarabel call: ``min qᵀx  s.t.  A x + s = b, s ∈ cones``; returns (x, z, solve_time)."""
    import clarabel

    from ..backends.conic.solver import settings as _clarabel_settings

    n = A.shape[1]
    solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), np.asarray(q, dtype=float), sp.csc_matrix(A),
                                    np.asarray(b, dtype=float), cones, _clarabel_settings(tol))
    res = solver.solve()
    status = str(res.status)
    if status not in _OK:
        raise SolverError("Clarabel did not return an optimal solution", status)
    return np.asarray(res.x, dtype=float), np.asarray(res.z, dtype=float), float(res.solve_time)


def cap_support(G: np.ndarray, mu, U: np.ndarray) -> np.ndarray:
    """Exact support of each cap in each direction.

    Parameters
    ----------
    G : ndarray, shape (k, d, 3)
    mu : float or ndarray, shape (k,)
    U : ndarray, shape (r, d)
        Directions (any length).

    Returns
    -------
    ndarray, shape (r, k)
        ``max {u · w : w in cap c} = u · G_c n + μ_c ‖(u · G_c t₁, u · G_c t₂)‖``.
    """
    G = np.asarray(G, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])
    U = np.atleast_2d(np.asarray(U, dtype=float))
    P = np.einsum("rd,kdj->rkj", U, G)  # (r, k, 3)
    return P[:, :, 0] + mu[None, :] * np.linalg.norm(P[:, :, 1:], axis=2)


def support_points(G: np.ndarray, mu, U: np.ndarray) -> np.ndarray:
    """The wrench attaining the support of the whole wrench set in each direction ``U`` ``(r, d)``; ``(r, d)``."""
    G = np.asarray(G, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])
    U = np.atleast_2d(np.asarray(U, dtype=float))
    c = np.argmax(cap_support(G, mu, U), axis=1)  # (r,)
    Gc = G[c]                                     # (r, d, 3)
    pt = np.einsum("rd,rdj->rj", U, Gc[:, :, 1:])  # (r, 2)
    nrm = np.linalg.norm(pt, axis=1)
    tau = np.where(nrm[:, None] > 0, pt / np.maximum(nrm, TINY)[:, None], 0.0)
    return Gc[:, :, 0] + mu[c][:, None] * np.einsum("rdj,rj->rd", Gc[:, :, 1:], tau)


def check_contact_forces(G: np.ndarray, mu, forces: np.ndarray) -> dict:
    """Check an FC certificate without a solver.

    ``forces`` ``(k, 3)`` are ``[f_n, f₁, f₂]`` per contact.  Returns
    ``residual = ‖Σ G_c f_c‖ / (scale · Σ f_n)`` and ``min_cone_slack =
    min_c (μ f_n − ‖(f₁, f₂)‖) / Σ f_n``: the forces prove FC (with full rank)
    when the residual is ~0 and every force is strictly inside its cone.
    """
    G = np.asarray(G, dtype=float)
    f = np.asarray(forces, dtype=float).reshape(-1, 3)
    if f.shape[0] != G.shape[0]:
        raise InputError(f"{f.shape[0]} forces for {G.shape[0]} contacts")
    mu = np.broadcast_to(np.asarray(mu, dtype=float), G.shape[:1])
    total = float(np.sum(f[:, 0]))
    scale = wrench_scale(pyramid_primitives(G, mu, 8).reshape(-1, G.shape[1]))
    W = np.einsum("kdj,kj->d", G, f)
    denom = total if total > 0 else 1.0
    ft = np.linalg.norm(f[:, 1:], axis=1)
    # a frictionless contact's cone is its normal ray: inside it when f_t = 0 and f_n > 0
    slack = np.where(mu > 0, mu * f[:, 0] - ft, np.where(ft > 0, -ft, f[:, 0]))
    return {"residual": float(np.linalg.norm(W) / (scale * denom)),
            "min_cone_slack": float(np.min(slack) / denom), "sum_normal": total}


def check_separating_direction(G: np.ndarray, mu, u: np.ndarray) -> dict:
    """Check a not-FC certificate without a solver: ``max_dot = max_c h_c(u) / (‖u‖ · scale)`` (≤ 0 proves it)."""
    G = np.asarray(G, dtype=float)
    u = np.asarray(u, dtype=float).ravel()
    nu = float(np.linalg.norm(u))
    if G.shape[0] == 0:
        return {"max_dot": float("-inf")}
    if not nu > 0 or not np.isfinite(nu):
        return {"max_dot": float("inf")}
    scale = wrench_scale(pyramid_primitives(G, mu, 8).reshape(-1, G.shape[1]))
    return {"max_dot": float(np.max(cap_support(G, mu, u[None, :])) / (nu * scale))}


def _cap_scales(G: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Largest ``|w_i|`` over all caps, per coordinate (exact), as column scales; shape (d,)."""
    ext = np.abs(G[:, :, 0]) + mu[:, None] * np.linalg.norm(G[:, :, 1:], axis=2)  # (k, d)
    return column_scales(ext)


def force_closure(cs: ContactSet3D, tol: Tolerances = DEFAULT) -> ForceClosureResult:
    """Force closure on the exact circular cones (module docstring).

    Returns
    -------
    ForceClosureResult
        ``margin = t*``; ``multipliers`` the contact forces ``(k·3,)``
        (``[f_n, f₁, f₂]`` per contact, ``Σ f_n = 1``) when FC, else
        ``direction`` ``(d,)`` unit with cap supports ≤ ~0 (≤ ``t*`` scaled when
        ``0 < t* ≤ tol.margin``).  ``timings``: ``solve`` (Clarabel), ``total``.
    """
    t0 = time.perf_counter()
    G = np.asarray(cs.G, dtype=float)
    mu = np.broadcast_to(np.asarray(cs.mu, dtype=float), G.shape[:1]).astype(float)
    if G.ndim != 3 or G.shape[2] != 3 or not np.all(np.isfinite(G)) or not np.all(np.isfinite(mu)):
        raise InputError(f"contact set must have finite force maps of shape (k, d, 3), got {G.shape}")
    k, d = G.shape[0], G.shape[1]
    timings = {"solve": 0.0}
    e0 = np.zeros(d)
    e0[0] = 1.0

    def result(fc, margin, rank, forces=None, u=None):
        timings["total"] = time.perf_counter() - t0
        return ForceClosureResult(bool(fc), float(margin), int(rank), d, NAME,
                                  None if forces is None else forces.reshape(-1), u, tol, timings)

    if k == 0:
        return result(False, float("-inf"), 0, u=e0)
    D = _cap_scales(G, mu)
    Gs = G / D[None, :, None]
    cols = np.concatenate([Gs[:, :, 0], mu[:, None] * Gs[:, :, 1], mu[:, None] * Gs[:, :, 2]], axis=0)  # (3k, d)

    def back(u):
        u = u / D
        return u / max(float(np.linalg.norm(u)), TINY)

    _, s, vt = np.linalg.svd(cols, full_matrices=True)
    rank = rank_from_singular_values(s, tol.rank_rtol)
    if rank < d:
        # every cap wrench is orthogonal to u: u · w = 0 (not FC, exact certificate)
        return result(False, 0.0, rank, u=back(vt[-1]))
    # Is the origin in the affine hull  {Σ G_c [f_n; μτ] : Σ f_n = 1}?
    M = np.concatenate([np.concatenate([Gs[:, :, 0].T, mu * Gs[:, :, 1].T, mu * Gs[:, :, 2].T], axis=1),
                        np.concatenate([np.ones(k), np.zeros(2 * k)])[None, :]], axis=0)  # (d+1, 3k)
    sm = np.linalg.svd(M, compute_uv=False)
    if rank_from_singular_values(sm, tol.rank_rtol) < d + 1:
        # all caps lie on a hyperplane u · w = −c missing the origin
        _, _, vtm = np.linalg.svd(M.T, full_matrices=True)
        y = vtm[-1]
        u, c = y[:d], y[d]
        u = u / c if abs(c) > TINY else u
        return result(False, float("-inf"), rank, u=back(u))
    # variables x = [fn (k), tau1 (k), tau2 (k), t]
    n = 3 * k + 1
    rows_eq = M  # (d+1, 3k) in the variable order above
    A_eq = np.concatenate([rows_eq, np.zeros((d + 1, 1))], axis=1)
    b_eq = np.zeros(d + 1)
    b_eq[d] = 1.0
    # SOC per contact: (fn_c − t, tau1_c, tau2_c) = b − A x  with  b = 0
    ii = np.arange(k)
    r0 = 3 * ii
    data = np.concatenate([-np.ones(k), np.ones(k), -np.ones(k), -np.ones(k)])
    rr = np.concatenate([r0, r0, r0 + 1, r0 + 2])
    cc = np.concatenate([ii, np.full(k, 3 * k), k + ii, 2 * k + ii])
    A_soc = sp.csc_matrix((data, (rr, cc)), shape=(3 * k, n))
    A = sp.vstack([sp.csc_matrix(A_eq), A_soc], format="csc")
    b = np.concatenate([b_eq, np.zeros(3 * k)])
    q = np.zeros(n)
    q[-1] = -1.0
    import clarabel

    cones = [clarabel.ZeroConeT(d + 1)] + [clarabel.SecondOrderConeT(3)] * k
    x, z, st = _solve(q, A, b, cones, tol)
    timings["solve"] += st
    t_star = float(x[-1])
    forces = np.stack([x[:k], mu * x[k:2 * k], mu * x[2 * k:3 * k]], axis=1)  # (k, 3)
    if t_star > tol.margin:
        return result(True, t_star, rank, forces=forces)
    y = z[:d]
    cands = [c / np.linalg.norm(c) for c in (y, -y) if np.linalg.norm(c) > 0] or [e0]
    sup = [float(np.max(cap_support(Gs, mu, c[None, :]))) for c in cands]
    return result(False, t_star, rank, u=back(cands[int(np.argmin(sup))]))


def _local_min(G: np.ndarray, mu: np.ndarray, u0: np.ndarray) -> np.ndarray:
    """A local minimizer of ``h(u)`` on the unit sphere from ``u0`` (SLSQP on ``min s, s ≥ h_c(u), ‖u‖ = 1``)."""
    from scipy.optimize import minimize

    d = G.shape[1]
    A = G[:, :, 0]                 # (k, d)
    B = G[:, :, 1:]                # (k, d, 2)

    def cons(x):
        u = x[:d]
        bt = np.einsum("kdj,d->kj", B, u)
        return x[d] - (A @ u + mu * np.linalg.norm(bt, axis=1))

    def cons_jac(x):
        u = x[:d]
        bt = np.einsum("kdj,d->kj", B, u)
        nb = np.linalg.norm(bt, axis=1)
        grad = A + mu[:, None] * np.einsum("kdj,kj->kd", B, bt / np.maximum(nb, TINY)[:, None])
        return np.concatenate([-grad, np.ones((G.shape[0], 1))], axis=1)

    x0 = np.concatenate([u0, [float(np.max(cap_support(G, mu, u0[None, :])))]])
    res = minimize(lambda x: x[d], x0, jac=lambda x: np.eye(d + 1)[d], method="SLSQP",
                   constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac},
                                {"type": "eq", "fun": lambda x: x[:d] @ x[:d] - 1.0,
                                 "jac": lambda x: np.concatenate([2 * x[:d], [0.0]])}],
                   options={"maxiter": 40, "ftol": CAP_SLSQP_FTOL})
    u = res.x[:d]
    n = np.linalg.norm(u)
    return u / n if n > 0 and np.all(np.isfinite(u)) else u0


def _hull_planes(X: np.ndarray, tol: Tolerances, unmerged_first: bool = False):
    """Unit outward normals ``(F, d)`` and offsets ``(F,)`` of ``conv(X)`` by Qhull.

    With ``unmerged_first`` (the starting pyramid, whose points are very
    degenerate), Qhull without pre-merging (``Q0``) first, kept when it
    finishes and every point lies beneath every plane within the incidence
    tolerance; else (and always otherwise) Qhull with its default merging,
    as :func:`icr_opt.backends.hull.compute_facets` does.
    """
    if unmerged_first:
        try:
            h = ConvexHull(X, qhull_options="Q0")
            eq = h.equations
            if np.all(X @ eq[:, :-1].T + eq[:, -1] <= tol.incidence * wrench_scale(X)):
                return eq[:, :-1].copy(), -eq[:, -1]
        except (QhullError, ValueError):
            pass
    h = ConvexHull(X)
    return h.equations[:, :-1].copy(), -h.equations[:, -1]


def quality(cs: ContactSet3D, tol: Tolerances = DEFAULT, rel_gap: float = QUALITY_REL_GAP, max_iter: int = 4,
            initial_edges: int = 4, fc: ForceClosureResult | None = None) -> QualityResult:
    """Q on the exact circular cones with proven bounds (module docstring).

    ``lower`` is the Q of an inner polytope of cap points (the inscribed
    pyramid of ``initial_edges`` edges, refined up to ``max_iter`` times by the
    exact support points of its facets nearest the origin); ``upper`` the
    smallest exact support ``h(u)`` over the polytope's facet normals and a
    local minimization of ``h`` on the unit sphere (SLSQP) from the best of
    them.  Both are proven: ``lower ≤ Q ≤ upper``.

    Parameters
    ----------
    cs : ContactSet3D
    rel_gap : float
        Stop refining when ``upper − lower ≤ rel_gap · upper``.
    max_iter : int
        Refinement rounds of the inner polytope (each one Qhull call).
    initial_edges : int
        Edges of the inscribed pyramid the inner polytope starts from.
    fc : ForceClosureResult, optional
        This module's verdict for ``cs`` if already computed.

    Returns
    -------
    QualityResult
        ``quality`` = ``lower`` (0 when not FC), ``upper``, ``normal`` the
        direction attaining ``upper``, ``iterations`` refinement rounds.
    """
    t0 = time.perf_counter()
    if isinstance(rel_gap, bool) or not isinstance(rel_gap, (int, float)) or not 0 <= rel_gap < 1:
        raise InputError(f"rel_gap must be in [0, 1), got {rel_gap!r}", field="rel_gap")
    fc = force_closure(cs, tol) if fc is None else fc
    timings = {"solve": fc.timings.get("solve", 0.0)}
    G = np.asarray(cs.G, dtype=float)
    mu = np.broadcast_to(np.asarray(cs.mu, dtype=float), G.shape[:1]).astype(float)
    if not fc.force_closure:
        u = fc.direction
        up = float(np.max(cap_support(G, mu, u[None, :]))) if u is not None and cs.k else 0.0
        timings["total"] = time.perf_counter() - t0
        return QualityResult(0.0, 0.0, max(up, 0.0), u, up, False, NAME, 0, timings)
    d = G.shape[1]
    X = pyramid_primitives(G, mu, initial_edges).reshape(-1, d)
    scale = wrench_scale(X)
    Gs = G / scale
    X = X / scale
    upper, best_u, lower, it = np.inf, None, 0.0, 0
    while True:
        try:
            a, h = _hull_planes(X, tol, unmerged_first=it == 0)
        except QhullError:  # pragma: no cover - FC rules out flat point sets
            break
        lower = max(lower, float(h.min()), 0.0)
        hs = np.max(cap_support(Gs, mu, a), axis=1)
        order = np.argsort(hs)
        if hs[order[0]] < upper:
            upper, best_u = float(hs[order[0]]), a[order[0]].copy()
        if it == 0:
            for j in order[:1]:
                u = _local_min(Gs, mu, a[j])
                hu = float(np.max(cap_support(Gs, mu, u[None, :])))
                if hu < upper:
                    upper, best_u = hu, u
        if upper - lower <= rel_gap * upper or it >= max_iter:
            break
        near = np.flatnonzero(h < upper)
        near = near[np.argsort(h[near])[:2 * d]]
        sup = cap_support(Gs, mu, best_u[None, :])[0]
        active = np.flatnonzero(sup >= upper - CAP_ACTIVE_TOL)
        new = np.concatenate([support_points(Gs, mu, a[near]), _cap_points(Gs, mu, best_u, active)], axis=0)
        X = np.concatenate([X, new], axis=0)
        it += 1
    timings["total"] = time.perf_counter() - t0
    return QualityResult(float(lower * scale), float(lower * scale), float(upper * scale), best_u,
                         float(upper * scale), True, NAME, it, timings)


def _cap_points(G: np.ndarray, mu: np.ndarray, u: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """The support point of each cap in ``caps`` in direction ``u``; ``(len(caps), d)``."""
    Gc = G[caps]
    pt = np.einsum("d,kdj->kj", u, Gc[:, :, 1:])
    nrm = np.linalg.norm(pt, axis=1)
    tau = np.where(nrm[:, None] > 0, pt / np.maximum(nrm, TINY)[:, None], 0.0)
    return Gc[:, :, 0] + mu[caps][:, None] * np.einsum("kdj,kj->kd", Gc[:, :, 1:], tau)


def cone_zone_margins(G: np.ndarray, mu, zones, threshold: float, tol: Tolerances = DEFAULT,
                      chunk: int = 256) -> np.ndarray:
    """Capped zone margins of circular cones by batched SOCPs (Clarabel).

    ``s[j, z] = min(0, max_{‖τ‖ ≤ 1} min_r (a_r · G_j [1; μ τ]) − threshold)``
    for the rows ``a_r`` of zone ``z``: the cone of point ``j`` hits zone ``z``
    when ``s ≥ −zone_slack(scale, tol, solver=True)``.  One block-diagonal
    SOCP per ``chunk`` (point, zone) pairs.

    Parameters
    ----------
    G : ndarray, shape (m, d, 3)
    mu : float or ndarray, shape (m,)
    zones : list of ndarray, each (r_z, d)
    threshold : float

    Returns
    -------
    ndarray, shape (m, Z)
    """
    import clarabel

    G = np.asarray(G, dtype=float)
    m = G.shape[0]
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (m,))
    Z = len(zones)
    out = np.zeros((m, Z))
    if m == 0 or Z == 0:
        return out
    scale = wrench_scale(pyramid_primitives(G, mu, 8).reshape(-1, G.shape[1]))
    Gs = G / scale
    q = float(threshold) / scale
    pairs = [(j, z) for z in range(Z) for j in range(m)]
    lines_c, lines_g = [], []
    for z, A in enumerate(zones):
        A = np.asarray(A, dtype=float)
        c = np.einsum("rd,md->mr", A, Gs[:, :, 0]) - q                        # (m, r)
        g = mu[:, None, None] * np.einsum("rd,mdj->mrj", A, Gs[:, :, 1:])     # (m, r, 2)
        lines_c.append(c)
        lines_g.append(g)
    for start in range(0, len(pairs), int(chunk)):
        block = pairs[start:start + int(chunk)]
        B = len(block)
        # per pair variables (s, τ1, τ2); rows: r lines  s − g·τ ≤ c,  s ≤ 0,  SOC (1, τ)
        A_rows, A_cols, A_vals, b = [], [], [], []
        row = 0
        cones_nn = 0
        for p, (j, z) in enumerate(block):
            c, g = lines_c[z][j], lines_g[z][j]
            r = c.shape[0]
            base = 3 * p
            rr = row + np.arange(r)
            A_rows += [rr, rr, rr]
            A_cols += [np.full(r, base), np.full(r, base + 1), np.full(r, base + 2)]
            A_vals += [np.ones(r), -g[:, 0], -g[:, 1]]
            b.append(c)
            row += r
            A_rows.append(np.array([row]))
            A_cols.append(np.array([base]))
            A_vals.append(np.ones(1))
            b.append(np.zeros(1))
            row += 1
            cones_nn += r + 1
        soc_start = row
        for p in range(B):
            base = 3 * p
            A_rows += [np.array([row + 1, row + 2])]
            A_cols += [np.array([base + 1, base + 2])]
            A_vals += [-np.ones(2)]
            b.append(np.array([1.0, 0.0, 0.0]))
            row += 3
        A = sp.csc_matrix((np.concatenate(A_vals), (np.concatenate(A_rows), np.concatenate(A_cols))),
                          shape=(row, 3 * B))
        bb = np.concatenate(b)
        assert bb.shape[0] == row and soc_start == cones_nn
        qv = np.zeros(3 * B)
        qv[0::3] = -1.0
        cones = [clarabel.NonnegativeConeT(cones_nn)] + [clarabel.SecondOrderConeT(3)] * B
        x, _, _ = _solve(qv, A, bb, cones, tol)
        for p, (j, z) in enumerate(block):
            out[j, z] = min(float(x[3 * p]), 0.0)
    return out * scale
