"""The ``conic`` backend's batched form, :meth:`certify_many` (what :func:`icr_opt.batch.certify_many` calls).

With ``margins=False`` the numpy non-FC screen of
:func:`icr_opt.batch_screen._separated` first settles the grasps it proves
not FC (their margins stay NaN).  :func:`_conic_batch` decides force closure of many grasps at once: the numpy
simplex (:func:`icr_opt.certificates._simplex_bases`) proposes a basis,
whose vertex is solved exactly (:func:`icr_opt.certificates._basis_vertex`);
the rest go to block-diagonal Clarabel LPs (:func:`_margin_lps`, the LP
built by :func:`.problems.fc_batched`), split in halves when not ``Solved``, each
solution polished to the exact vertex it names (:func:`_polish`).  See the
docstring of :mod:`icr_opt.batch` for the LP itself.
"""

from __future__ import annotations

import numpy as np

from ...batch_screen import _column_scales, _separated, _singular_values
from ...certificates import _basis_vertex, _simplex_bases
from ...errors import SolverError
from ...polytope import HullError
from ...tolerance import (
    BASIS_GAP,
    BASIS_NOISE,
    BATCH_RANK_FACTOR,
    DUAL_NORM_MAX,
    POLISH_TOL,
    RECHECK_BAND,
    ZERO_RTOL,
    Tolerances,
    force_closure_verdict,
    rank_from_singular_values,
)
from ...wrench import (
    ContactSet,
    primitive_wrenches,
)
from ..base import ForceClosureResult, ManyAnswer

__all__ = ["SIMPLEX_BLOCK", "certify_many"]

#: Grasps per call of the batched numpy simplex (bounds its memory: about ``d (N + d)`` floats per grasp).
SIMPLEX_BLOCK = 4096



def _margin_lps(X: np.ndarray, tol: Tolerances):
    """Solve the margin LP of every ``X[b]`` (M, N, d) in one Clarabel call.

    With ``λ = t·1 + μ`` and ``t = (1 − Σμ)/N`` the LP of the module
    docstring is ``min Σ_i μ_i  s.t.  Σ_i μ_i (x_i − x̄) = −x̄, μ ≥ 0``
    (``x̄`` the mean of the ``x_i``): ``d`` equality rows and ``N``
    non-negative variables per grasp, block-diagonal over the grasps.  The
    matrix is written straight in CSC form (its pattern is cached per shape,
    :func:`.problems.fc_batched`).

    Returns ``(status, t (M,), lam (M, N), u (M, d))``, or
    ``(status, None, None, None)`` when not ``Solved``.  ``u`` is the dual
    point of the original LP's dual ``min v  s.t.  x_i · u ≤ v,
    N v − (Σ_i x_i) · u = 1`` (with ``v = 1/N + x̄ · u``): from Clarabel's
    dual ``y`` of the wrench rows, ``u = −y / N``.
    """
    from . import problems, solver

    M, N, d = X.shape
    try:
        sol = solver.solve(problems.fc_batched(X), tol, accept=("Solved",))
    except SolverError as exc:  # the caller decides these grasps one by one
        return exc.status, None, None, None
    status = sol.status
    mu = np.asarray(sol.x).reshape(M, N)
    t = (1.0 - mu.sum(axis=1)) / N
    y = np.asarray(sol.z)[: M * d].reshape(M, d)
    return status, t, t[:, None] + mu, -y / N


def _polish(X: np.ndarray, t: np.ndarray, lam: np.ndarray, u: np.ndarray):
    """The exact optimum of each margin LP, from a solver's near-optimal solution.

    ``X`` (M, N, d) column-normalized primitives; ``t`` (M,), ``lam`` (M, N)
    and the dual point ``u`` (M, d) from :func:`_margin_lps`.  With
    ``λ = t·1 + μ`` (``μ ≥ 0``) an optimal vertex has ``μ_i = 0`` off a set
    ``S`` of at most ``d`` indices.  ``S`` is read off the solution (the
    largest ``μ_i``, taken only when they stand clearly apart from the others:
    the next one at most ``BASIS_GAP`` times the smallest of them, and, when
    fewer than ``d``, the others also at most ``ZERO_RTOL`` of the largest),
    then everything is solved exactly in numpy:

    * ``|S| = d`` (a basis): the primal ``(Σ_i x_i) t + X_Sᵀ μ_S = 0``,
      ``N t + 1ᵀ μ_S = 1`` and the dual ``x_i · u = v`` on ``S``,
      ``N v − (Σ_i x_i) · u = 1`` (a square system each); the vertex is
      accepted when it proves itself optimal: ``μ_S ≥ 0`` and ``x_i · u ≤ v``
      for every ``i`` (to ``POLISH_TOL`` times the size of ``λ`` and ``t``, as
      are the checks below);
    * ``|S| < d`` (a degenerate vertex, e.g. the origin exactly on the hull's
      boundary): the same primal system, overdetermined, by least squares,
      accepted when consistent and ``μ_S ≥ 0``, and when the solver's dual
      point is feasible with the same objective (to ``POLISH_TOL``).  Its
      ``u`` is the solver's, so ``exact_dual`` is False there;
    * ``|S| > d`` (several optimal ``λ``, e.g. frictionless contacts, whose
      two primitives coincide): the dual system on ``S``, overdetermined, by
      least squares, accepted when consistent and feasible, and when the
      solver's ``λ`` has the same objective; ``t = v`` and ``u`` are exact,
      ``λ`` is the solver's (``exact_primal`` False).

    The answers (``t``, and ``λ`` or ``u`` where exact) then depend on the grasp and on ``S`` only
    (every step per grasp, in the same floating-point order whatever ``M``),
    not on which other grasps shared the solver call or how far the solver
    went: batched margins do not depend on the chunking.

    Returns ``(ok, exact_primal, exact_dual, t)`` (each (M,)), ``lam`` (M, N)
    and ``u`` (M, d); where ``ok`` is False (no clear ``S``, or a check
    failed) the grasp must be decided by the backend alone.
    """
    M, N, d = X.shape
    mu = lam - t[:, None]
    order = np.argsort(-mu, axis=1, kind="stable")
    ranked = np.take_along_axis(mu, order, axis=1)
    top = np.maximum(ranked[:, 0], 0.0)
    nxt = np.concatenate([ranked[:, 1:], np.zeros((M, 1))], axis=1)  # the value after each position
    floor = BASIS_NOISE * top                                         # solver noise: below this is zero
    scale = np.maximum(1.0, np.maximum(top, np.abs(t)))               # of λ, t and v: the checks are relative
    apart = np.maximum(nxt, floor[:, None]) <= BASIS_GAP * ranked     # position j+1 stands clearly below j
    size = np.zeros(M, dtype=int)
    size[apart[:, d - 1]] = d
    zero = apart & (nxt <= ZERO_RTOL * top[:, None])  # position j+1 onwards is zero: a support of j + 1
    for s in range(1, N):
        if s != d:
            pick = (size == 0) & zero[:, s - 1]
            size[pick] = s
    sx = X.sum(axis=1)                                                # (M, d)
    ok = np.zeros(M, dtype=bool)
    exact_dual = np.zeros(M, dtype=bool)
    exact_primal = np.ones(M, dtype=bool)
    tp = np.full(M, np.nan)
    lam_p = np.full((M, N), np.nan)
    u_p = u.copy()
    rhs = np.zeros(d + 1)
    rhs[d] = 1.0
    full = np.flatnonzero(size == d)
    if full.size:
        good, t_f, lam_f, u_f = _basis_vertex(X[full], order[full, :d])
        ok[full], exact_dual[full], tp[full], lam_p[full], u_p[full] = good, good, t_f, lam_f, u_f
    for m in np.flatnonzero((size > 0) & (size != d)):
        S = np.sort(order[m, : size[m]])
        xm = X[m].mean(axis=0)
        eps = POLISH_TOL * scale[m]
        with np.errstate(all="ignore"):
            if size[m] < d:  # degenerate vertex: the primal exactly, checked against the solver's dual
                A = np.empty((d + 1, S.size + 1))
                A[:d, 0] = sx[m]
                A[:d, 1:] = X[m, S].T
                A[d, 0] = N
                A[d, 1:] = 1.0
                z = np.linalg.lstsq(A, rhs, rcond=None)[0]
                v = 1.0 / N + xm @ u[m]
                good = (np.linalg.norm(A @ z - rhs) <= eps and np.all(z[1:] >= -eps)
                        and np.max(X[m] @ u[m]) - v <= eps and abs(z[0] - v) <= eps)
                if good:
                    ok[m], tp[m] = True, z[0]
                    lam_p[m] = z[0]
                    lam_p[m, S] = z[0] + np.maximum(z[1:], 0.0)
            else:  # several optimal λ: the dual exactly (x_i · u = v on S), checked against the solver's λ
                A = np.empty((S.size + 1, d + 1))
                A[:-1, :d] = X[m, S]
                A[:-1, d] = -1.0
                A[-1, :d] = -sx[m]
                A[-1, d] = N
                e = np.zeros(S.size + 1)
                e[-1] = 1.0
                z = np.linalg.lstsq(A, e, rcond=None)[0]
                uz, v = z[:d], z[d]
                good = (np.linalg.norm(A @ z - e) <= eps and np.max(X[m] @ uz) - v <= eps
                        and np.min(mu[m]) >= -eps and abs(t[m] - v) <= eps)
                if good:
                    ok[m], exact_dual[m], tp[m], u_p[m] = True, True, v, uz
                    lam_p[m] = lam[m]
                    exact_primal[m] = False
    return ok, exact_primal, exact_dual, tp, lam_p, u_p


def _one_grasp(call, where: np.ndarray, b: int, *args, **kwargs):
    """``call(*args, **kwargs)`` for grasp ``b``; a solver or hull failure is re-raised naming ``grasps[where[b]]``."""
    try:
        return call(*args, **kwargs)
    except SolverError as e:
        err = SolverError(f"grasps[{int(where[b])}]: {e}")  # the message already names the status
        err.status = e.status
        raise err from e
    except HullError as e:
        raise HullError(f"grasps[{int(where[b])}]: {e}") from e


def certify_many(conic, G: np.ndarray, P: np.ndarray, mu: float, tol: Tolerances, *, certificates: bool = False,
                 compute_quality: bool = True, margins: bool = True, chunk: int = 1,
                 where: np.ndarray | None = None) -> ManyAnswer:
    """FC, Q, margin and rank of ``B`` grasps of ``k`` contacts: force maps ``G`` (B, k, d, 2), primitives ``P`` (B, 2k, d).

    ``conic``: the backend (its ``force_closure`` and ``quality`` decide the
    grasps the batched LPs leave); ``where``: the grasps' indices in the
    caller's list (named in errors); other options as for
    :func:`icr_opt.batch.certify_many`.
    """
    B = P.shape[0]
    where = np.arange(B) if where is None else np.asarray(where)
    if margins:
        fc, Q, m, r, c = _conic_batch(conic, G, mu, tol, certificates, int(chunk), compute_quality, where)
        return ManyAnswer(fc, Q, m, r, c)
    fc = np.zeros(B, dtype=bool)
    Q = np.zeros(B) if compute_quality else np.full(B, np.nan)
    m = np.full(B, np.nan)
    rank = np.zeros(B, dtype=int)
    certs = [None] * B if certificates else None
    sep, U = _separated(P)
    j = np.flatnonzero(sep)
    if j.size:
        rank[j] = rank_from_singular_values(_singular_values(P[sep] / _column_scales(P[sep])[:, None, :]),
                                            tol.rank_rtol)
        if certificates:
            for b, u in zip(j, U[sep]):
                certs[b] = {"kind": "separating_direction", "direction": u.tolist()}
    rest = np.flatnonzero(~sep)
    if rest.size:
        f, q, mr, r, c = _conic_batch(conic, G[rest], mu, tol, certificates, int(chunk), compute_quality, where[rest])
        fc[rest], Q[rest], m[rest], rank[rest] = f, q, mr, r
        if certificates:
            for n, b in enumerate(rest):
                certs[b] = c[n]
    return ManyAnswer(fc, Q, m, rank, certs)


def _conic_batch(conic, G: np.ndarray, mu: float, tol: Tolerances, certificates: bool, chunk: int,
                 compute_quality: bool, where: np.ndarray):
    """Conic answers for force maps ``G`` (B, k, d, 2) of the grasps ``where`` (their indices, for errors)."""
    B, k, d, _ = G.shape
    P = primitive_wrenches(G.reshape(-1, d, 2), mu).reshape(B, 2 * k, d)
    N = 2 * k
    fc = np.zeros(B, dtype=bool)
    margin = np.full(B, np.nan)
    Q = np.zeros(B) if compute_quality else np.full(B, np.nan)
    certs = [None] * B if certificates else None
    D = _column_scales(P)
    X = P / D[:, None, :]
    # batch only grasps whose affine system Σλx = 0, Σλ = 1 is clearly solvable: [X, 1] clearly of full column
    # rank, which makes X clearly of rank d too (interlacing: σ_d(X) ≥ σ_{d+1}([X, 1]), σ_1(X) ≤ σ_1([X, 1]))
    safe = BATCH_RANK_FACTOR * tol.rank_rtol
    ok = np.all(np.isfinite(P), axis=(1, 2)) & (N >= d + 2) & (k > 0)
    if ok.any():
        aug = np.concatenate([X, np.ones((B, N, 1))], axis=2)
        sa = np.linalg.svd(aug, compute_uv=False)
        ok &= rank_from_singular_values(sa, safe) == d + 1
    rank = np.full(B, d, dtype=int)
    if not ok.all():
        s = _singular_values(X[~ok])
        rank[~ok] = rank_from_singular_values(s, tol.rank_rtol)
    single: list = list(np.flatnonzero(~ok))

    def decide(idx, good, t, lam, u) -> None:
        """Record the exact vertices ``good`` of the grasps ``idx``; the others go to the backend."""
        # the backend's own answer is uncertain by about its accuracy times |u| (the LP's sensitivity to the data)
        norm_u = np.linalg.norm(u, axis=1) if len(idx) else np.zeros(0)
        band = RECHECK_BAND * np.maximum(1.0, norm_u)
        for j, b in enumerate(idx):
            if not good[j] or abs(t[j] - tol.margin) <= band[j] or not norm_u[j] <= DUAL_NORM_MAX:
                single.append(int(b))
                continue
            margin[b] = t[j]
            fc[b] = force_closure_verdict(int(rank[b]), d, float(t[j]), tol)   # rank[b] == d: batched grasps are full rank
            if certificates:
                if fc[b]:
                    certs[b] = {"kind": "multipliers", "multipliers": lam[j].tolist()}
                else:
                    w = u[j] / D[b]
                    certs[b] = {"kind": "separating_direction", "direction": (w / np.linalg.norm(w)).tolist()}

    # 1. every batched grasp: a numpy simplex finds its optimal basis, the vertex is solved and checked exactly
    todo_lp = []
    for start in range(0, int(ok.sum()), SIMPLEX_BLOCK):
        idx = np.flatnonzero(ok)[start:start + SIMPLEX_BLOCK]
        basis, found = _simplex_bases(X[idx])
        good = np.zeros(idx.size, dtype=bool)
        if found.any():
            sel = np.flatnonzero(found)
            ok_v, t, lam, u = _basis_vertex(X[idx[sel]], basis[sel])
            ok_v &= np.linalg.norm(u, axis=1) <= DUAL_NORM_MAX  # else Clarabel, then (by decide) the backend
            good[sel[ok_v]] = True
            decide(idx[sel[ok_v]], np.ones(int(ok_v.sum()), dtype=bool), t[ok_v], lam[ok_v], u[ok_v])
        todo_lp.append(idx[~good])
    # 2. the rest: batched Clarabel LPs, each solution polished to the vertex it names
    rest = np.concatenate(todo_lp) if todo_lp else np.zeros(0, dtype=int)
    todo = [rest[i:i + chunk] for i in range(0, rest.size, max(1, chunk))]
    while todo:
        idx = todo.pop()
        _, t, lam, u = _margin_lps(X[idx], tol)
        if t is None:
            if idx.size == 1:
                single.append(int(idx[0]))
            else:
                h = idx.size // 2
                todo += [idx[:h], idx[h:]]
            continue
        good, exact_primal, exact_dual, t, lam, u = _polish(X[idx], t, lam, u)
        if certificates:  # a certificate must not depend on the chunking either: else the backend's
            good &= np.where(t > tol.margin, exact_primal, exact_dual)
        decide(idx, good, t, lam, u)
    own: dict = {}  # grasps decided by the backend itself: its ForceClosureResult
    for b in single:
        r = own[b] = _one_grasp(conic.force_closure, where, b, ContactSet.from_arrays(G[b], mu), tol)
        fc[b], margin[b], rank[b] = r.force_closure, r.margin, r.rank
        if certificates:
            certs[b] = r.certificate()
    if compute_quality:
        for b in np.flatnonzero(fc):
            # the verdict is known: the backend's quality then skips its own FC test (as in analyze_grasp)
            r = own.get(b) or ForceClosureResult(True, float(margin[b]), int(rank[b]), d, conic.name, tolerances=tol)
            Q[b] = _one_grasp(conic.quality, where, b, ContactSet.from_arrays(G[b], mu), tol, None, fc=r).quality
    return fc, Q, margin, rank, certs
