"""The conic backend's problems: each written once in cvxpy, and built directly for Clarabel.

Every force-closure LP and SOCP of the package is built here: point
contacts in any tangent dimension with one margin scaling (``λ_i ≥ t`` on
edges, ``‖τ_c‖ ≤ f_n,c − 2t`` on circular cones, so that a 2D contact's two
models agree), soft fingers with their own (``f_n,c − t`` on each cone).

For every problem but ``fc_batched`` and ``fc_soft`` (tested through their
callers, the batched certification and the soft fingers) there are two
functions with the same inputs:

* ``<name>_cvxpy(...)`` — the readable specification: a ``cvxpy.Problem``
  over constant data, with its variables and the constraints whose duals
  matter (cvxpy is imported only when one of these is called; the backend's
  hot path never uses them, the tests solve both and compare);
* ``<name>(...)`` — the same problem as :class:`~.solver.ConicData` in
  Clarabel's form ``min qᵀx  s.t.  A x + s = b, s ∈ K``.

Layout and sign conventions of the Clarabel form (``x`` blocks in order):

``fc_polyhedral(W)`` — ``W`` (r, N): ``max t  s.t.  W λ = 0, Σ λ = 1, λ ≥ t, t ≤ 1``.
    ``x = [λ (N), t]``; rows ``eq`` (r, zero cone: ``W λ = 0``), ``sum``
    (1, zero), ``lower`` (N, nonnegative: ``λ − t ≥ 0``), ``cap`` (1:
    ``1 − t ≥ 0``).  The dual ``y = z[eq]`` satisfies ``w_i · y ≥ −t*`` for
    every column ``w_i`` of ``W`` (so ``u = −y`` has ``u · w_i ≤ t*``), the
    same sign as cvxpy's ``dual_value`` of ``W @ lam == 0``.
``fc_circular(Gn, Gt)`` — ``Gn`` (r, k), ``Gt`` (nt, r, k) (tangent columns times μ):
    ``max t  s.t.  Gn f_n + Σ_j Gt_j τ_j = 0, Σ f_n = 1, ‖τ_c‖ ≤ f_n,c − 2t, t ≤ 1``.
    ``x = [f_n (k), τ (nt, k), t]``; rows ``eq`` (r, zero), ``sum``,
    ``cap``, then one second-order cone ``(f_n,c − 2t, τ_c)`` per contact.
``fc_batched(X)`` — ``X`` (M, N, d): the FC LPs of ``M`` grasps in one block-diagonal LP,
    with ``λ = t·1 + μ`` and ``t = (1 − Σ μ)/N``: ``min Σ_i μ_i  s.t.  Σ_i μ_i (x_i − x̄) = −x̄,
    μ ≥ 0`` per grasp (``x̄`` the mean of its ``x_i``); ``x = [μ (M·N)]`` (the batched
    certification, :mod:`.many`; no cvxpy twin: the tests compare it with :func:`fc_polyhedral`).
``fc_soft(G, mu, Gm, gamma)`` — the FC SOCP of exact soft-finger sets
    (:mod:`.measure_problems`' docstring, where it is solved).
``support_polyhedral(v)`` — ``max v · λ  s.t.  Σ λ = 1, λ ≥ 0``; ``x = [λ]``.
``support_circular(pn, pt)`` — ``max pn · f_n + Σ_j pt_j · τ_j  s.t.  Σ f_n = 1, ‖τ_c‖ ≤ f_n,c``;
    ``x = [f_n (k), τ (nt, k)]``.
``margins_polyhedral(beta, delta, mask)`` — (B, R) arrays; pair j:
    ``max s_j  s.t.  s_j ≤ β_rj + λ_j Δ_rj (rows r with mask), 0 ≤ λ_j ≤ 1, s_j ≤ 0``,
    objective ``Σ_j s_j``; ``x = [λ (B), s (B)]``.
``margins_circular(c, g, mask)`` — (B, R, nt) ``g``; pair j:
    ``max s_j  s.t.  s_j ≤ c_rj + g_rj · τ_j, ‖τ_j‖ ≤ 1, s_j ≤ 0``; ``x = [τ (B, nt), s (B)]``.

Every problem is an LP or SOCP (``P = 0``).
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from .solver import ConicData, patterns

__all__ = [
    "fc_batched",
    "fc_circular",
    "fc_circular_cvxpy",
    "fc_polyhedral",
    "fc_polyhedral_buffer",
    "fc_soft",
    "fc_polyhedral_cvxpy",
    "margins_circular",
    "margins_circular_cvxpy",
    "margins_polyhedral",
    "margins_polyhedral_cvxpy",
    "support_circular",
    "support_circular_cvxpy",
    "support_polyhedral",
    "support_polyhedral_cvxpy",
]


_ZERO_P: dict = {}


def _zero_P(n: int) -> sp.csc_matrix:
    """The (n, n) zero matrix, one per size (never changed: Clarabel copies what it is given)."""
    P = _ZERO_P.get(n)
    if P is None:
        P = _ZERO_P[n] = sp.csc_matrix((n, n))
    return P


def _put(rows: list, cols: list, vals: list, r, c, v) -> None:
    """Append one block of COO triplets."""
    rows.append(r)
    cols.append(c)
    vals.append(v)


def _csc(rows, cols, vals, shape) -> sp.csc_matrix:
    """CSC matrix of COO triplets without duplicates, assembled in numpy (sorted by column, then row).

    The arrays are handed to scipy as ``(data, indices, indptr)``: no COO
    conversion inside scipy, which costs more than the rest of a build here.
    """
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    order = np.lexsort((rows, cols))
    indptr = np.zeros(shape[1] + 1, dtype=np.int32)
    np.cumsum(np.bincount(cols, minlength=shape[1]), out=indptr[1:])
    return sp.csc_matrix((np.asarray(vals, dtype=float)[order], rows[order].astype(np.int32), indptr), shape=shape)


# --------------------------------------------------------------------------- force closure

def _fc_polyhedral_template(r: int, N: int):
    """The FC LP's data for shape (r, N), cached: ``A`` (r + N + 2, N + 1) has a fixed sparsity pattern."""
    key = ("fc_polyhedral", r, N)
    tpl = patterns().get(key)
    if tpl is None:
        # column j < N: rows 0..r-1 (W), r (sum), r + 1 + j (lower); column N: lower rows and cap
        cols = [np.r_[np.arange(r), r, r + 1 + j] for j in range(N)] + [np.arange(r + 1, r + N + 2)]
        indices = np.concatenate(cols).astype(np.int64)
        indptr = np.r_[0, np.cumsum([c.size for c in cols])].astype(np.int64)
        values = np.ones(indices.shape[0])
        body = values[:N * (r + 2)].reshape(N, r + 2)    # a view: column j's values are body[j]
        body[:, r + 1] = -1.0
        A = sp.csc_matrix((values, indices, indptr), shape=(r + N + 2, N + 1))
        A.data = values                                   # keep the view's buffer
        b = np.zeros(r + N + 2)
        b[r] = 1.0
        b[-1] = 1.0
        q = np.zeros(N + 1)
        q[-1] = -1.0
        cones = [clarabel.ZeroConeT(r + 1), clarabel.NonnegativeConeT(N + 1)]
        data = ConicData(_zero_P(N + 1), q, A, b, cones, {"lam": (0, (N,)), "t": (N, ())},
                         {"eq": (0, (r,)), "sum": (r, ())}, "fc_polyhedral", key)
        tpl = (data, body)
        patterns()[key] = tpl
    return tpl


def fc_polyhedral_buffer(r: int, N: int) -> tuple[ConicData, np.ndarray]:
    """The cached FC LP of shape (r, N) and the view ``body`` (N, r + 2) of its ``A`` values.

    Row ``j`` of ``body`` holds column ``j`` of ``A``: ``body[j, :r]`` is
    ``W[:, j]`` (to be written by the caller), ``body[j, r] = 1`` (the sum
    row) and ``body[j, r + 1] = -1`` (``λ_j − t ≥ 0``), never changed.  So
    ``body[:, :r + 1]`` is ``[Wᵀ, 1]``.  See :func:`fc_polyhedral`.
    """
    tpl = patterns().get(("fc_polyhedral", r, N))  # the common case first: this shape's template exists
    return tpl if tpl is not None else _fc_polyhedral_template(int(r), int(N))


def fc_polyhedral(W: np.ndarray) -> ConicData:
    """The FC LP of the columns of ``W`` (r, N).

    One :class:`~.solver.ConicData` per shape is cached and returned again:
    its ``A`` values are overwritten by the next call of the same shape
    (Clarabel copies them when a solver is built or updated, so solve before
    building the next problem); ``pattern`` is the shape's key (a kept solver
    can be updated).
    """
    W = np.asarray(W, dtype=float)
    r, N = W.shape
    data, body = _fc_polyhedral_template(r, N)
    body[:, :r] = W.T
    return data


def fc_polyhedral_cvxpy(W: np.ndarray):
    import cvxpy as cp

    N = W.shape[1]
    lam = cp.Variable(N, name="lam")
    t = cp.Variable(name="t")
    eq = W @ lam == 0
    total = cp.sum(lam) == 1
    prob = cp.Problem(cp.Maximize(t), [eq, total, lam >= t, t <= 1])
    return prob, {"lam": lam, "t": t}, {"eq": eq, "sum": total}


def fc_circular(Gn: np.ndarray, Gt: np.ndarray) -> ConicData:
    Gn = np.asarray(Gn, dtype=float)
    Gt = np.asarray(Gt, dtype=float)
    r, k = Gn.shape
    nt = Gt.shape[0]
    n = k + nt * k + 1
    it = n - 1
    tau0 = k                                             # τ[j, c] at tau0 + j * k + c
    rows, cols, vals = [], [], []
    # eq rows 0..r-1
    rr, cc = np.meshgrid(np.arange(r), np.arange(k), indexing="ij")
    _put(rows, cols, vals, rr.ravel(), cc.ravel(), Gn.ravel())
    for j in range(nt):
        _put(rows, cols, vals, rr.ravel(), tau0 + j * k + cc.ravel(), Gt[j].ravel())
    # sum row r, cap row r + 1
    _put(rows, cols, vals, np.full(k, r), np.arange(k), np.ones(k))
    _put(rows, cols, vals, [r + 1], [it], [1.0])
    # SOC block of contact c at rows base + c (1 + nt) ...: s = (f_n,c − 2t, τ_c)
    base = r + 2
    c = np.arange(k)
    head = base + c * (1 + nt)
    _put(rows, cols, vals, head, c, -np.ones(k))
    _put(rows, cols, vals, head, np.full(k, it), np.full(k, 2.0))
    for j in range(nt):
        _put(rows, cols, vals, head + 1 + j, tau0 + j * k + c, -np.ones(k))
    m = base + k * (1 + nt)
    A = _csc(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (m, n))
    b = np.zeros(m)
    b[r] = 1.0
    b[r + 1] = 1.0
    q = np.zeros(n)
    q[it] = -1.0
    cones = [clarabel.ZeroConeT(r + 1), clarabel.NonnegativeConeT(1)] + \
        [clarabel.SecondOrderConeT(1 + nt) for _ in range(k)]
    return ConicData(_zero_P(n), q, A, b, cones, {"fn": (0, (k,)), "tau": (tau0, (nt, k)), "t": (it, ())},
                     {"eq": (0, (r,)), "sum": (r, ())}, "fc_circular")


def fc_circular_cvxpy(Gn: np.ndarray, Gt: np.ndarray):
    import cvxpy as cp

    k = Gn.shape[1]
    nt = Gt.shape[0]
    fn = cp.Variable(k, name="fn")
    tau = cp.Variable((nt, k), name="tau")
    t = cp.Variable(name="t")
    wrench = Gn @ fn
    for j in range(nt):
        wrench = wrench + Gt[j] @ tau[j, :]
    eq = wrench == 0
    total = cp.sum(fn) == 1
    cons = [eq, total, t <= 1, cp.SOC(fn - 2 * t, tau, axis=0)]
    return cp.Problem(cp.Maximize(t), cons), {"fn": fn, "tau": tau, "t": t}, {"eq": eq, "sum": total}


_LP_STRUCTURE: dict = {}  # (M, N, d) -> the CSC pattern of the batched LP (indptr, indices) and its empty P


def _lp_structure(M: int, N: int, d: int):
    """Sparsity pattern of :func:`fc_batched`, built once per shape.

    Column ``b·N + i`` (``μ_i`` of grasp ``b``) has ``d + 1`` entries: the
    wrench rows ``b·d … b·d + d − 1`` of the zero cone, then the row
    ``M·d + b·N + i`` of the non-negative cone.
    """
    key = (M, N, d)
    got = _LP_STRUCTURE.get(key)
    if got is None:
        eq = (np.arange(M)[:, None, None] * d + np.arange(d)[None, None, :])             # (M, 1, d)
        nonneg = M * d + np.arange(M * N).reshape(M, N, 1)                              # (M, N, 1)
        indices = np.concatenate([np.broadcast_to(eq, (M, N, d)), nonneg], axis=2).ravel().astype(np.int64)
        indptr = np.arange(0, (d + 1) * M * N + 1, d + 1, dtype=np.int64)
        P = sp.csc_matrix((M * N, M * N))
        if len(_LP_STRUCTURE) > 64:
            _LP_STRUCTURE.clear()
        got = _LP_STRUCTURE[key] = (indptr, indices, P)
    return got



def fc_batched(X: np.ndarray) -> ConicData:
    """The FC LPs of ``M`` grasps ``X`` (M, N, d) as one block-diagonal LP (:func:`icr_opt.backends.conic.many._margin_lps`).

    With ``λ = t·1 + μ`` and ``t = (1 − Σμ)/N``: ``min Σ_i μ_i  s.t.
    Σ_i μ_i (x_i − x̄) = −x̄, μ ≥ 0`` per grasp; ``x = [μ (M·N)]``, the
    first ``M·d`` rows the wrench equalities.
    """
    M, N, d = X.shape
    indptr, indices, P = _lp_structure(M, N, d)
    xbar = X.mean(axis=1)                                                   # (M, d)
    data = np.empty((M, N, d + 1))
    data[:, :, :d] = X - xbar[:, None, :]
    data[:, :, d] = -1.0
    A = sp.csc_matrix((data.ravel(), indices, indptr), shape=(M * (d + N), M * N))
    b = np.zeros(M * (d + N))
    b[: M * d] = -xbar.ravel()
    cones = [clarabel.ZeroConeT(M * d), clarabel.NonnegativeConeT(M * N)]
    return ConicData(P, np.ones(M * N), A, b, cones, {}, kind="fc_batched")


def fc_soft(G: np.ndarray, mu, Gm: np.ndarray, gamma) -> ConicData:
    """The FC SOCP of exact soft-finger sets (:mod:`.measure_problems`' docstring): ``x = [(f_n, τ₁, τ₂, σ) per c, t]``."""
    G = np.asarray(G, dtype=float)
    k, d, _ = G.shape
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (k,))
    g = np.broadcast_to(np.asarray(gamma, dtype=float), (k,))
    C = np.stack([G[:, :, 0], mu[:, None] * G[:, :, 1], mu[:, None] * G[:, :, 2], g[:, None] * Gm], axis=2)
    n = 4 * k + 1
    eq = sp.hstack([sp.csc_matrix(C.transpose(1, 0, 2).reshape(d, 4 * k)), sp.csc_matrix((d, 1))], format="csc")
    pick = np.zeros((1, 4))
    pick[0, 0] = 1.0
    total = sp.hstack([sp.csc_matrix(np.tile(pick, (1, k))), sp.csc_matrix((1, 1))], format="csc")
    cap = sp.csc_matrix(([1.0], ([0], [n - 1])), shape=(1, n))
    rows = [eq, total, cap]
    unit = sp.eye(k, format="csc")
    for sign in (1.0, -1.0):  # f_n − t ∓ σ ≥ 0:  A x ≤ 0 with A = −f_n + t ± σ
        sel = np.zeros((1, 4))
        sel[0, 0], sel[0, 3] = -1.0, sign
        rows.append(sp.hstack([sp.kron(unit, sel), sp.csc_matrix(np.ones((k, 1)))], format="csc"))
    soc = np.zeros((3, 4))
    soc[0, 0], soc[1, 1], soc[2, 2] = -1.0, -1.0, -1.0
    t_col = np.zeros((3 * k, 1))
    t_col[0::3] = 1.0                                    # s₀ = f_n − t
    rows.append(sp.hstack([sp.kron(unit, soc), sp.csc_matrix(t_col)], format="csc"))
    A = sp.vstack(rows, format="csc")
    b = np.zeros(A.shape[0])
    b[d] = 1.0
    b[d + 1] = 1.0
    q = np.zeros(n)
    q[-1] = -1.0
    cones = [clarabel.ZeroConeT(d + 1), clarabel.NonnegativeConeT(1 + 2 * k)] + [clarabel.SecondOrderConeT(3)] * k
    return ConicData(_zero_P(n), q, A, b, cones, {"x": (0, (k, 4)), "t": (4 * k, ())}, {"eq": (0, (d,))},
                     kind="fc_soft")


# --------------------------------------------------------------------------- support function

def support_polyhedral(v: np.ndarray) -> ConicData:
    v = np.asarray(v, dtype=float)
    N = v.shape[0]
    key = ("support_polyhedral", N)
    tpl = patterns().get(key)
    if tpl is None:  # A, b and the cones depend on N only
        rows = np.r_[np.zeros(N, dtype=int), 1 + np.arange(N)]
        cols = np.r_[np.arange(N), np.arange(N)]
        vals = np.r_[np.ones(N), -np.ones(N)]
        b = np.zeros(N + 1)
        b[0] = 1.0
        tpl = (_csc(rows, cols, vals, (N + 1, N)), b, _zero_P(N), [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(N)])
        patterns()[key] = tpl
    A, b, P, cones = tpl
    return ConicData(P, -v, A, b, cones, {"lam": (0, (N,))}, {"sum": (0, ())}, "support_polyhedral", key, True)


def support_polyhedral_cvxpy(v: np.ndarray):
    import cvxpy as cp

    lam = cp.Variable(v.shape[0], name="lam")
    total = cp.sum(lam) == 1
    return cp.Problem(cp.Maximize(v @ lam), [total, lam >= 0]), {"lam": lam}, {"sum": total}


def support_circular(pn: np.ndarray, pt: np.ndarray) -> ConicData:
    pn = np.asarray(pn, dtype=float)
    pt = np.asarray(pt, dtype=float)
    k = pn.shape[0]
    nt = pt.shape[0]
    n = k * (1 + nt)
    c = np.arange(k)
    head = 1 + c * (1 + nt)
    rows = [np.zeros(k, dtype=int), head]
    cols = [c, c]
    vals = [np.ones(k), -np.ones(k)]
    for j in range(nt):
        _put(rows, cols, vals, head + 1 + j, k + j * k + c, -np.ones(k))
    m = 1 + k * (1 + nt)
    A = _csc(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (m, n))
    b = np.zeros(m)
    b[0] = 1.0
    q = -np.concatenate([pn, pt.ravel()])
    cones = [clarabel.ZeroConeT(1)] + [clarabel.SecondOrderConeT(1 + nt) for _ in range(k)]
    return ConicData(_zero_P(n), q, A, b, cones, {"fn": (0, (k,)), "tau": (k, (nt, k))}, {"sum": (0, ())},
                     "support_circular")


def support_circular_cvxpy(pn: np.ndarray, pt: np.ndarray):
    import cvxpy as cp

    k, nt = pn.shape[0], pt.shape[0]
    fn = cp.Variable(k, name="fn")
    tau = cp.Variable((nt, k), name="tau")
    obj = pn @ fn + sum(pt[j] @ tau[j, :] for j in range(nt))
    total = cp.sum(fn) == 1
    cons = [total, cp.SOC(fn, tau, axis=0)]
    return cp.Problem(cp.Maximize(obj), cons), {"fn": fn, "tau": tau}, {"sum": total}


# --------------------------------------------------------------------------- cone-rule margins

def margins_polyhedral(beta: np.ndarray, delta: np.ndarray, mask: np.ndarray) -> ConicData:
    beta = np.asarray(beta, dtype=float)
    delta = np.asarray(delta, dtype=float)
    B = beta.shape[0]
    pj, pr = np.nonzero(mask)                         # line rows, pair-major
    L = pj.shape[0]
    n = 2 * B
    j = np.arange(B)
    # rows: line rows s_j − Δ λ_j ≤ β, then −λ ≤ 0, λ ≤ 1, s ≤ 0.  Written straight in CSC:
    # column λ_j holds its line rows, then rows L + j and L + B + j; column s_j its line rows, then L + 2B + j
    cnt = np.bincount(pj, minlength=B)
    off = np.cumsum(cnt) - cnt                        # first line row of each pair
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.concatenate([cnt + 2, cnt + 1]), out=indptr[1:])
    indices = np.empty(indptr[-1], dtype=np.int64)
    data = np.empty(indptr[-1])
    line = np.arange(L)
    at_l = indptr[pj] + line - off[pj]                # a line's place in its λ column
    at_s = indptr[B + pj] + line - off[pj]            # and in its s column
    indices[at_l], data[at_l] = line, -delta[pj, pr]
    indices[at_s], data[at_s] = line, 1.0
    end_l, end_s = indptr[:B] + cnt, indptr[B:n] + cnt
    indices[end_l], data[end_l] = L + j, -1.0
    indices[end_l + 1], data[end_l + 1] = L + B + j, 1.0
    indices[end_s], data[end_s] = L + 2 * B + j, 1.0
    m = L + 3 * B
    A = sp.csc_matrix((data, indices.astype(np.int32), indptr.astype(np.int32)), shape=(m, n))
    b = np.concatenate([beta[pj, pr], np.zeros(B), np.ones(B), np.zeros(B)])
    q = np.r_[np.zeros(B), -np.ones(B)]
    return ConicData(_zero_P(n), q, A, b, [clarabel.NonnegativeConeT(m)], {"lam": (0, (B,)), "s": (B, (B,))},
                     {"lines": (0, (L,))},
                     "margins_polyhedral")


def margins_polyhedral_cvxpy(beta: np.ndarray, delta: np.ndarray, mask: np.ndarray):
    import cvxpy as cp

    B = beta.shape[0]
    lam = cp.Variable(B, name="lam")
    s = cp.Variable(B, name="s")
    pj, pr = np.nonzero(mask)
    lines = s[pj] <= beta[pj, pr] + cp.multiply(delta[pj, pr], lam[pj])
    cons = [lines, lam >= 0, lam <= 1, s <= 0]
    return cp.Problem(cp.Maximize(cp.sum(s)), cons), {"lam": lam, "s": s}, {"lines": lines}


def margins_circular(c: np.ndarray, g: np.ndarray, mask: np.ndarray) -> ConicData:
    c = np.asarray(c, dtype=float)
    g = np.asarray(g, dtype=float)
    B, _, nt = g.shape
    pj, pr = np.nonzero(mask)
    L = pj.shape[0]
    n = B * nt + B
    j = np.arange(B)
    s0 = B * nt                                       # τ[j, i] at j * nt + i
    rows = [np.arange(L), L + j]
    cols = [s0 + pj, s0 + j]
    vals = [np.ones(L), np.ones(B)]
    for i in range(nt):
        _put(rows, cols, vals, np.arange(L), pj * nt + i, -g[pj, pr, i])
    head = L + B + j * (1 + nt)                       # SOC (1, τ_j): s = (1, τ_j)
    for i in range(nt):
        _put(rows, cols, vals, head + 1 + i, j * nt + i, -np.ones(B))
    m = L + B + B * (1 + nt)
    A = _csc(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (m, n))
    b = np.zeros(m)
    b[:L] = c[pj, pr]
    b[head] = 1.0
    q = np.r_[np.zeros(B * nt), -np.ones(B)]
    cones = [clarabel.NonnegativeConeT(L + B)] + [clarabel.SecondOrderConeT(1 + nt) for _ in range(B)]
    return ConicData(_zero_P(n), q, A, b, cones, {"tau": (0, (B, nt)), "s": (s0, (B,))},
                     {"lines": (0, (L,))}, "margins_circular")


def margins_circular_cvxpy(c: np.ndarray, g: np.ndarray, mask: np.ndarray):
    import cvxpy as cp

    B, _, nt = g.shape
    tau = cp.Variable((B, nt), name="tau")
    s = cp.Variable(B, name="s")
    pj, pr = np.nonzero(mask)
    rhs = c[pj, pr] + cp.sum(cp.multiply(g[pj, pr, :], tau[pj, :]), axis=1)
    lines = s[pj] <= rhs
    cons = [lines, s <= 0, cp.SOC(np.ones(B), tau, axis=1)]
    return cp.Problem(cp.Maximize(cp.sum(s)), cons), {"tau": tau, "s": s}, {"lines": lines}
