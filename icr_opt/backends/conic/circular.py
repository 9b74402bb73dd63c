"""Exact circular friction cones in 3D: FC by an SOCP, Q by support queries (see ``docs/three_d.md``).

The friction cone of a contact is ``{f_n n + f₁ t₁ + f₂ t₂ : ‖(f₁, f₂)‖ ≤ μ f_n}``;
with the force maps ``G_c`` ``(d, 3)`` of :mod:`icr_opt.wrench3d` its
wrenches with unit normal force form the disc ("cap")
``{G_c [1; μ τ] : ‖τ‖ ≤ 1}``.  The grasp's wrench set is the convex hull of
the caps.

Force closure: the FC SOCP of :func:`.problems.fc_circular`, the one the
contour's circular model solves too (one margin scaling for every tangent
dimension; solved by Clarabel through :func:`.solver.solve`)::

    max t  s.t.  Σ_c G_c [f_n,c; μ τ_c] = 0,  Σ_c f_n,c = 1,  ‖τ_c‖ ≤ f_n,c − 2t,  t ≤ 1

(on a contour ``2t`` makes ``t*`` the polyhedral LP's margin: ``λ_l, λ_r ≥ t``)

in column-normalized coordinates (:func:`icr_opt.tolerance.column_scales` of
the caps' extreme coordinates).  FC iff the caps span ``R^d`` and
``t* > tol.margin``.  Certificates: the contact forces ``(k, 3)`` (checked by
:func:`check_contact_forces`) or a direction ``u`` whose exact support over
every cap is ≤ 0 (:func:`check_separating_direction`).  Degenerate input
(caps not spanning ``R^d``, or all on a hyperplane missing the origin) is
decided in numpy before any solve.

Quality: ``Q = min_{‖u‖=1} h(u)`` with the closed-form support
``h(u) = max_c (u · G_c n + μ ‖(u · G_c t₁, u · G_c t₂)‖)``.  Every ``h(u)`` is
an upper bound (the smallest found by tangent-plane SOCP steps from the
polytope's best facet normal); an inner polytope of cap points (an inscribed
pyramid, then the exact support points of its nearest facets and arcs of
the caps active at the best direction) gives the lower bound (its facets
are listed by Qhull, in column-normalized coordinates).  Iterates until the
relative gap is below ``rel_gap`` and raises SolverError when it cannot get
there; returns both bounds.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ...errors import InputError, SolverError
from ...qhull import checked_planes
from ...tolerance import (
    CAP_ACTIVE_TOL,
    CAP_ARC_OFFSETS,
    CAP_STEP_RTOL,
    DEFAULT,
    QUALITY_DUPLICATE_RTOL,
    QUALITY_MAX_ROUNDS,
    QUALITY_REL_GAP,
    QUALITY_SHRINK_STEPS,
    TINY,
    Tolerances,
    column_scales,
    rank_from_singular_values,
    wrench_scale,
)
from ...wrench3d import ContactSet3D, cap_support, pyramid_primitives
from ..base import ForceClosureResult, QualityResult
from . import problems
from .margins import _solve_blocks
from .quality import _original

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

#: Tangent-plane steps (one SOCP each) of the local minimization of ``h`` in :func:`quality`.
LOCAL_STEPS = 30

#: Facets nearest the origin whose support points join the inner polytope per refinement round, per dimension.
REFINE_FACETS_PER_DIM = 2

_OK = ("Solved", "AlmostSolved")


def _solve(q, A, b, cones, tol: Tolerances):
    """One Clarabel call: ``min qᵀx  s.t.  A x + s = b, s ∈ cones``; returns (x, z, solve_time)."""
    from . import solver

    n = A.shape[1]
    data = solver.ConicData(sp.csc_matrix((n, n)), np.asarray(q, dtype=float), sp.csc_matrix(A),
                            np.asarray(b, dtype=float), cones, {}, kind="circular")
    sol = solver.solve(data, tol, accept=_OK)  # any other status: SolverError (Infeasible when proven so)
    return np.asarray(sol.x, dtype=float), np.asarray(sol.z, dtype=float), float(sol.solve_time)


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
    # the FC SOCP every cone model shares (problems.fc_circular, one margin scaling: ‖τ_c‖ ≤ f_n,c − 2t)
    from . import problems, solver

    data = problems.fc_circular(Gs[:, :, 0].T, np.stack([(mu[:, None] * Gs[:, :, 1]).T, (mu[:, None] * Gs[:, :, 2]).T]))
    sol = solver.solve(data, tol)
    timings["solve"] += sol.solve_time
    t_star = float(sol.values["t"])
    tau = sol.values["tau"]  # (2, k)
    forces = np.stack([sol.values["fn"], mu * tau[0], mu * tau[1]], axis=1)  # (k, 3)
    z = np.asarray(sol.z, dtype=float)
    if t_star > tol.margin:
        return result(True, t_star, rank, forces=forces)
    y = z[:d]
    cands = [c / np.linalg.norm(c) for c in (y, -y) if np.linalg.norm(c) > 0] or [e0]
    sup = [float(np.max(cap_support(Gs, mu, c[None, :]))) for c in cands]
    return result(False, t_star, rank, u=back(cands[int(np.argmin(sup))]))


def _local_min(Gn: np.ndarray, mu: np.ndarray, D: np.ndarray, u0: np.ndarray,
               tol: Tolerances) -> tuple[np.ndarray, float, float]:
    """A local minimizer of ``h(u)`` on the unit sphere from ``u0``: ``(u (d,), h(u), Clarabel seconds)``.

    Tangent-plane steps: from the unit ``u_k``, ``u`` minimizing ``h`` over
    the plane ``u_k · u = 1`` (an SOCP, Clarabel) gives ``u_{k+1} = u / ‖u‖``
    with ``h(u_{k+1}) = h(u) / ‖u‖ ≤ h(u_k)``; a fixed point is a stationary
    point of ``h`` on the sphere.  Exact at the kinks of ``h`` (a cap whose
    whole disc lies in the supporting plane: ``‖(u·G t₁, u·G t₂)‖ = 0``),
    where a smooth method crawls (SLSQP ran out of iterations there).  Each
    step is solved in the column-normalized coordinates of :func:`quality`
    (``Gn = G / D``, ``u = D⁻¹ w``) with the objective divided by ``h(u_k)``,
    so that its data and value are near 1 whatever the units.  Stops when a
    step gains less than :data:`~icr_opt.tolerance.CAP_STEP_RTOL`
    (relative), after :data:`LOCAL_STEPS` steps, or when Clarabel does not
    solve a step (the directions found so far still give proven upper bounds).
    """
    import clarabel

    k, d, _ = Gn.shape
    G = Gn * D[None, :, None]
    u = u0 / np.linalg.norm(u0)
    hu = float(np.max(cap_support(G, mu, u[None, :])))
    ii = np.arange(k)
    n = d + 1 + k
    # rows: [c · w = 1] [a_c · w − s + μ_c t_c ≤ 0] [(t_c, t₁_c · w, t₂_c · w) ∈ SOC]
    cones = [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(k)] + [clarabel.SecondOrderConeT(3)] * k
    b = np.zeros(1 + 4 * k)
    b[0] = 1.0
    q = np.zeros(n)
    q[d] = 1.0
    seconds = 0.0
    for _ in range(LOCAL_STEPS):
        if not (hu > 0 and np.isfinite(hu)):
            break
        c = u / D
        c = c / np.linalg.norm(c)
        A = np.zeros((1 + 4 * k, n))
        A[0, :d] = c
        A[1 + ii, :d] = Gn[:, :, 0] / hu
        A[1 + ii, d] = -1.0
        A[1 + ii, d + 1 + ii] = mu
        A[1 + k + 3 * ii, d + 1 + ii] = -1.0
        A[2 + k + 3 * ii, :d] = -Gn[:, :, 1] / hu
        A[3 + k + 3 * ii, :d] = -Gn[:, :, 2] / hu
        try:
            x, _, st = _solve(q, sp.csc_matrix(A), b, cones, tol)
        except SolverError:
            break
        seconds += st
        un = x[:d] / D
        nrm = float(np.linalg.norm(un))
        if not (nrm > 0 and np.all(np.isfinite(un))):
            break
        un = un / nrm
        hn = float(np.max(cap_support(G, mu, un[None, :])))
        if not hn < hu:
            break
        gain = hu - hn
        u, hu = un, hn
        if gain <= CAP_STEP_RTOL * hu:
            break
    return u, hu, seconds


def _hull_planes(X: np.ndarray, tol: Tolerances, unmerged_first: bool = False):
    """Unit outward normals ``(F, d)`` and offsets ``(F,)`` of the hull of ``X``, or of points in ``conv(X ∪ 0)``.

    Every answer is checked: each point Qhull was given lies beneath each of
    its planes within the incidence tolerance.  In turn, until one passes:
    with ``unmerged_first`` (the starting pyramid, whose points are very
    degenerate) Qhull without pre-merging (``Q0``) on ``X``; then, for each
    ``s`` of :data:`~icr_opt.tolerance.QUALITY_SHRINK_STEPS`, the points
    pulled towards the origin by the factors ``1 − s·r_i`` (``r_i`` the
    fractional parts of ``i`` times the golden ratio: deterministic and
    distinct), without and then with Qhull's default merging; at last ``X``
    with the default merging, as :func:`icr_opt.backends.hull.compute_facets`
    does.  The points of one cap all lie in one 2-D plane, and on such input
    Qhull's merging can end in a topology error ("wide merge due to
    dupridge": rare on random grasps, but each of the issue-21
    reproduction grasps met it in its first refinement round, which then
    ended the refinement).  The pulled points are in general position and
    still inside the wrench set (it holds the origin), so their planes still
    give a lower bound of Q, lowered by at most a fraction ``s``; without
    merging Qhull is two to three times as fast on them as with merging on ``X``.

    Raises
    ------
    SolverError
        Qhull failed, or gave planes that do not bound its points, in every way tried.
    """
    r = np.arange(X.shape[0]) * ((np.sqrt(5.0) - 1) / 2) % 1.0
    ways = [(0.0, "Q0")] if unmerged_first else []
    ways += [(s, opt) for s in QUALITY_SHRINK_STEPS for opt in ("Q0", None)] + [(0.0, None)]
    for s, options in ways:
        P = X if s == 0 else X * (1 - s * r)[:, None]
        H = checked_planes(P, tol.incidence * wrench_scale(P), options)  # icr_opt.qhull: the one door to Qhull
        if H is not None:
            return H.normals.copy(), H.offsets
    raise SolverError(f"Qhull failed on the {X.shape[0]} points of the inner polytope of the exact cones in every"
                      f" one of the {len(ways)} ways tried (or gave planes that do not bound its points)")


def _new_points(X: np.ndarray, new: np.ndarray, radius: float) -> np.ndarray:
    """The rows of ``new`` farther than ``radius`` from every row of ``X`` and from the rows of ``new`` kept before."""
    kept: list = []
    for p in new:
        if np.min(np.linalg.norm(X - p, axis=1)) > radius and all(np.linalg.norm(q - p) > radius for q in kept):
            kept.append(p)
    return np.asarray(kept).reshape(-1, X.shape[1])


def quality(cs: ContactSet3D, tol: Tolerances = DEFAULT, rel_gap: float = QUALITY_REL_GAP,
            max_iter: int | None = None, initial_edges: int = 4,
            fc: ForceClosureResult | None = None) -> QualityResult:
    """Q on the exact circular cones with proven bounds (module docstring).

    ``lower`` is the Q of an inner polytope of cap points (the inscribed
    pyramid of ``initial_edges`` edges, refined round by round by the exact
    support points of the facets nearest the origin that keep the gap open,
    by the support points of the caps active in the best direction and, when
    that direction is new, by points of those caps' circles around them:
    :func:`_arc_points`); ``upper`` the smallest exact support ``h(u)`` over
    the polytope's facet normals and local minimizations of ``h`` on the unit
    sphere (:func:`_local_min`) from the best of them.  Both are proven:
    ``lower ≤ Q ≤ upper``.  The hull is computed in column-normalized
    coordinates (the caps' extreme coordinates, as for force closure), where
    it is well conditioned whatever the units, and its planes are mapped
    back: Q, ``lower`` and ``upper`` are in the original coordinates.  (Scaled
    by the largest wrench only, a long object's hull was thinner than Qhull's
    precision in the force directions: at scale 1e9 the starting pyramid's
    nearest facet came out at −1.6e-11 and Q at 0.)  Every inscribed
    pyramid has ``Q_hull(m) ≤ Q ≤ upper ≤ lower / (1 − rel_gap)``: its Q
    exceeds ``quality`` by at most the gap.

    Parameters
    ----------
    cs : ContactSet3D
    rel_gap : float
        Stop refining when ``upper − lower ≤ rel_gap · upper``.
    max_iter : int, optional
        Refinement rounds of the inner polytope (each one Qhull call).  None
        (the default): as many as the gap needs, at most
        :data:`~icr_opt.tolerance.QUALITY_MAX_ROUNDS`, and SolverError if the
        gap is still not reached (never seen on the built-in examples).  A
        number: at most that many, and the bounds reached are returned
        (``upper − lower`` then shows the gap left).
    initial_edges : int
        Edges of the inscribed pyramid the inner polytope starts from.
    fc : ForceClosureResult, optional
        This module's verdict for ``cs`` if already computed.

    Returns
    -------
    QualityResult
        ``quality`` = ``lower`` (0 when not FC), ``upper``, ``normal`` the
        direction attaining ``upper``, ``iterations`` refinement rounds.

    Raises
    ------
    SolverError
        Qhull failed on the inner polytope in every way tried
        (:func:`_hull_planes`), or (``max_iter`` None) the relative gap was
        not reached.
    """
    t0 = time.perf_counter()
    if isinstance(rel_gap, bool) or not isinstance(rel_gap, (int, float)) or not 0 <= rel_gap < 1:
        raise InputError(f"rel_gap must be in [0, 1), got {rel_gap!r}", field="rel_gap")
    if max_iter is not None and (isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer))
                                 or max_iter < 0):
        raise InputError(f"max_iter must be None or an integer ≥ 0, got {max_iter!r}", field="max_iter")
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
    D = _cap_scales(G, mu)
    Gn = G / D[None, :, None]
    X = pyramid_primitives(Gn, mu, initial_edges).reshape(-1, d)
    radius = QUALITY_DUPLICATE_RTOL * wrench_scale(X)
    rounds = QUALITY_MAX_ROUNDS if max_iter is None else int(max_iter)
    upper, best_u, lower, it = np.inf, None, 0.0, 0
    while True:
        a, h = _original(*_hull_planes(X, tol, unmerged_first=it == 0), D)
        lower = max(lower, float(h.min()), 0.0)
        hs = np.max(cap_support(G, mu, a), axis=1)
        j = int(np.argmin(hs))
        moved = False
        if hs[j] < upper:
            upper, best_u = float(hs[j]), a[j].copy()
            u, hu, st = _local_min(Gn, mu, D, best_u, tol)
            timings["solve"] += st
            if hu < upper:
                upper, best_u = hu, u
            moved = True
        if upper - lower <= rel_gap * upper:
            break
        near = np.flatnonzero(h < (1 - rel_gap) * upper)   # the facets keeping the gap open
        near = near[np.argsort(h[near])[:REFINE_FACETS_PER_DIM * d]]
        sup = cap_support(G, mu, best_u[None, :])[0]
        active = np.flatnonzero(sup >= upper * (1 - CAP_ACTIVE_TOL))
        pts = [support_points(Gn, mu, a[near] * D), _cap_points(Gn, mu, best_u * D, active)]
        if moved:  # a new best direction: arcs of its active caps' circles around their support points
            pts.append(_arc_points(Gn, mu, best_u * D, active, upper))
        new = _new_points(X, np.concatenate(pts, axis=0), radius)
        if it >= rounds or not new.shape[0]:
            if max_iter is None:
                raise SolverError(f"the bounds of the exact-cone Q, [{lower!r}, {upper!r}], are still"
                                  f" {(upper - lower) / upper:.3g} apart (relative) after {it} refinement"
                                  f" rounds, not within rel_gap = {rel_gap!r}")
            break
        X = np.concatenate([X, new], axis=0)
        it += 1
    lower = min(lower, upper)
    timings["total"] = time.perf_counter() - t0
    return QualityResult(float(lower), float(lower), float(upper), best_u, float(upper), True, NAME, it, timings)


def _arc_points(Gn: np.ndarray, mu: np.ndarray, v: np.ndarray, caps: np.ndarray, upper: float) -> np.ndarray:
    """Points of the circles of ``caps`` near their support points in direction ``v``; ``(r, d)``.

    At the angles :data:`~icr_opt.tolerance.CAP_ARC_OFFSETS` from each support point.

    ``Gn``, ``v`` in the same (normalized) coordinates.  Caps whose support
    in ``v`` hardly depends on the angle (``μ ‖(v·G t₁, v·G t₂)‖ ≤
    CAP_ACTIVE_TOL · upper``: the whole disc lies in the supporting plane)
    get none.
    """
    Gc = Gn[caps]
    pt = np.einsum("d,kdj->kj", v, Gc[:, :, 1:])                  # (r, 2)
    curved = mu[caps] * np.linalg.norm(pt, axis=1) > CAP_ACTIVE_TOL * upper
    Gc, pt, m = Gc[curved], pt[curved], mu[caps][curved]
    ang = np.arctan2(pt[:, 1], pt[:, 0])[:, None] + np.asarray(CAP_ARC_OFFSETS)[None, :]  # (r, o)
    tau = np.stack([np.cos(ang), np.sin(ang)], axis=2)              # (r, o, 2)
    pts = Gc[:, None, :, 0] + m[:, None, None] * np.einsum("kdj,koj->kod", Gc[:, :, 1:], tau)  # (r, o, d)
    return pts.reshape(-1, Gn.shape[1])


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
    SOCP (:func:`.problems.margins_circular`, the 2D circular cone's with a
    two-dimensional ``τ``) per ``chunk`` (point, zone) pairs, each pair's
    lines built when its chunk is solved.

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
    G = np.asarray(G, dtype=float)
    m, d = G.shape[:2]
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (m,))
    Z = len(zones)
    if m == 0 or Z == 0:
        return np.zeros((m, Z))
    scale = wrench_scale(pyramid_primitives(G, mu, 8).reshape(-1, d))
    Gs = G / scale
    rows = [np.asarray(A, dtype=float).reshape(-1, d) for A in zones]
    R = max(max(A.shape[0] for A in rows), 1)
    Apad = np.zeros((Z, R, d))                       # zone rows, padded; the mask says which are lines
    mask = np.arange(R)[None, :] < np.array([A.shape[0] for A in rows])[:, None]
    for z, A in enumerate(rows):
        Apad[z, :A.shape[0]] = A

    def build(idx):                                  # pair p = z * m + j
        z, j = np.divmod(idx, m)
        c = np.einsum("brd,bd->br", Apad[z], Gs[j, :, 0]) - float(threshold) / scale
        g = mu[j][:, None, None] * np.einsum("brd,bdt->brt", Apad[z], Gs[j, :, 1:])
        return problems.margins_circular(c, g, mask[z])

    s = np.zeros(Z * m)
    for idx, sol in _solve_blocks("margins_circular", build, Z * m, chunk, tol, accept=_OK):
        s[idx] = sol.values["s"]
    return np.minimum(s, 0.0).reshape(Z, m).T * scale
