"""The quality measures' LPs and SOCPs in Clarabel's form (docs/concepts.md §10), solved through :mod:`.solver`.

Sign conventions as in :mod:`.problems`: ``min qᵀx  s.t.  A x + s = b, s ∈ K``
(``ZeroConeT`` rows are equalities, ``NonnegativeConeT`` rows ``A x ≤ b``).

``minkowski_support(V)`` — ``V`` (k, E): ``max Σ_c Σ_e λ_ce V_ce  s.t.  Σ_e λ_ce ≤ 1, λ ≥ 0``:
    the support of the Minkowski sum ``Σ_c conv({0} ∪ {p_ce})`` in the
    direction ``u`` when ``V_ce = u · p_ce`` (the ``linf`` wrench set);
    ``x = [λ (k·E)]``.
``task_scale(points, T)`` — ``points`` (N, d), ``T`` (n, d):
    ``max s  s.t.  Σ_i λ_ji p_i = s t_j, Σ_i λ_ji ≤ 1, λ ≥ 0`` for every task vertex ``j``:
    the largest ``s`` with ``s T ⊂ conv({0} ∪ points)``; ``x = [s, λ (n·N)]``.
``task_scale_cones(G, mu, Gm, gamma, T)`` — the same over exact 3D cones (``G`` (k, d, 3)),
    optionally soft fingers (``Gm`` (k, d): the wrench of a unit moment about
    each contact's normal, ``gamma`` (k,)): per task vertex ``j`` and contact
    ``c`` a force ``[f_n, μ τ₁, μ τ₂]`` with ``‖τ‖ ≤ f_n`` and a moment
    ``γ σ`` with ``|σ| ≤ f_n``; ``Σ_c f_n ≤ 1``;
    ``x = [s, (f_n, τ₁, τ₂, σ) per (j, c)]``.
``fc_soft(G, mu, Gm, gamma)`` — force closure on exact soft-finger sets:
    ``max t  s.t.  Σ_c G_c [f_n; μ τ] + γ σ Gm_c = 0, Σ f_n = 1, ‖τ_c‖ ≤ f_n,c − t,
    |σ_c| ≤ f_n,c − t, t ≤ 1``; ``x = [(f_n, τ₁, τ₂, σ) per c, t]``; the dual ``y``
    of the ``d`` equality rows has ``h_c(y) ≥ −t*`` for every contact's set
    (so ``−y`` separates when ``t* ≤ 0``, as for :func:`.problems.fc_polyhedral`).
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from ...tolerance import TINY, Tolerances
from . import problems, solver

__all__ = ["fc_soft", "minkowski_support", "task_scale", "task_scale_cones"]


def _zero(n: int) -> sp.csc_matrix:
    return sp.csc_matrix((n, n))


def minkowski_support(V: np.ndarray, tol: Tolerances) -> float:
    """``max Σ λ_ce V_ce`` over ``0 ≤ λ``, ``Σ_e λ_ce ≤ 1`` (module docstring); ``V`` (k, E).  Raises SolverError."""
    V = np.asarray(V, dtype=float)
    k, E = V.shape
    n = k * E
    vmax = float(np.max(np.abs(V))) if V.size else 1.0
    vmax = vmax if vmax > 0 else 1.0
    sums = sp.kron(sp.eye(k), np.ones((1, E)))              # (k, kE): Σ_e λ_ce ≤ 1
    A = sp.vstack([sums, -sp.eye(n)], format="csc")
    b = np.concatenate([np.ones(k), np.zeros(n)])
    data = solver.ConicData(_zero(n), -V.ravel() / vmax, A, b, [clarabel.NonnegativeConeT(k + n)],
                            {"lam": (0, (k, E))}, kind="minkowski_support")
    sol = solver.solve(data, tol, accept=("Solved",))
    return -sol.objective * vmax


def task_scale(points: np.ndarray, T: np.ndarray, tol: Tolerances) -> float:
    """Largest ``s`` with ``s T ⊂ conv({0} ∪ points)`` (module docstring).  Raises SolverError."""
    X = np.asarray(points, dtype=float)
    T = np.asarray(T, dtype=float)
    N, d = X.shape
    nT = T.shape[0]
    D = np.maximum(np.max(np.abs(np.vstack([X, T])), axis=0), TINY)  # column scales: the same s
    Xs, Ts = X / D, T / D
    n = 1 + nT * N
    # equalities: for each j, Xsᵀ λ_j − s t_j = 0
    eq = sp.hstack([sp.csc_matrix(-Ts.reshape(-1, 1)), sp.kron(sp.eye(nT), Xs.T)], format="csc")
    sums = sp.hstack([sp.csc_matrix((nT, 1)), sp.kron(sp.eye(nT), np.ones((1, N)))], format="csc")
    nonneg = sp.hstack([sp.csc_matrix((nT * N, 1)), -sp.eye(nT * N)], format="csc")
    A = sp.vstack([eq, sums, nonneg], format="csc")
    b = np.concatenate([np.zeros(nT * d), np.ones(nT), np.zeros(nT * N)])
    q = np.zeros(n)
    q[0] = -1.0
    cones = [clarabel.ZeroConeT(nT * d), clarabel.NonnegativeConeT(nT + nT * N)]
    data = solver.ConicData(_zero(n), q, A, b, cones, {"s": (0, ()), "lam": (1, (nT, N))}, kind="task_scale")
    return float(solver.solve(data, tol, accept=("Solved",)).values["s"])


def task_scale_cones(G: np.ndarray, mu, Gm: np.ndarray | None, gamma, T: np.ndarray, tol: Tolerances) -> float:
    """Largest ``s`` with ``s T`` inside the exact-cone wrench set of unit total normal force (module docstring)."""
    G = np.asarray(G, dtype=float)
    T = np.asarray(T, dtype=float)
    k, d, _ = G.shape
    nT = T.shape[0]
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (k,))
    soft = Gm is not None
    cols = [G[:, :, 0], mu[:, None] * G[:, :, 1], mu[:, None] * G[:, :, 2]]
    if soft:
        cols.append(np.broadcast_to(np.asarray(gamma, dtype=float), (k,))[:, None] * np.asarray(Gm, dtype=float))
    C = np.stack(cols, axis=2)                            # (k, d, v): v variables per contact
    v = C.shape[2]
    D = np.maximum(np.max(np.abs(np.concatenate([C.transpose(0, 2, 1).reshape(-1, d), T])), axis=0), TINY)
    Cs, Ts = C / D[None, :, None], T / D
    block = Cs.transpose(1, 0, 2).reshape(d, k * v)       # one task vertex's wrench rows over (c, var)
    n = 1 + nT * k * v
    eq = sp.hstack([sp.csc_matrix(-Ts.reshape(-1, 1)), sp.kron(sp.eye(nT), block)], format="csc")
    pick_n = np.zeros((1, v))
    pick_n[0, 0] = 1.0
    sums = sp.hstack([sp.csc_matrix((nT, 1)), sp.kron(sp.eye(nT), np.tile(pick_n, (1, k)))], format="csc")
    rows, cones = [eq, sums], [clarabel.ZeroConeT(nT * d), clarabel.NonnegativeConeT(nT)]
    unit = sp.eye(nT * k, format="csc")
    if soft:  # f_n − σ ≥ 0 and f_n + σ ≥ 0
        for sign in (1.0, -1.0):
            sel = np.zeros((1, v))
            sel[0, 0], sel[0, 3] = -1.0, sign
            rows.append(sp.hstack([sp.csc_matrix((nT * k, 1)), sp.kron(unit, sel)], format="csc"))
        cones.append(clarabel.NonnegativeConeT(2 * nT * k))
    # second-order cones (f_n, τ₁, τ₂), one per (j, c): s = b − A x = (f_n, τ₁, τ₂)
    soc = np.zeros((3, v))
    soc[0, 0], soc[1, 1], soc[2, 2] = -1.0, -1.0, -1.0
    rows.append(sp.hstack([sp.csc_matrix((3 * nT * k, 1)), sp.kron(unit, soc)], format="csc"))
    cones += [clarabel.SecondOrderConeT(3)] * (nT * k)
    A = sp.vstack(rows, format="csc")
    b = np.concatenate([np.zeros(nT * d), np.ones(nT), np.zeros(A.shape[0] - nT * d - nT)])
    q = np.zeros(n)
    q[0] = -1.0
    data = solver.ConicData(_zero(n), q, A, b, cones, {"s": (0, ())}, kind="task_scale_cones")
    return float(solver.solve(data, tol, accept=("Solved",)).values["s"])


def fc_soft(G: np.ndarray, mu, Gm: np.ndarray, gamma, tol: Tolerances) -> tuple[float, np.ndarray, np.ndarray]:
    """``(t*, forces (k, 4), y (d,))`` of the soft-finger FC problem (module docstring; built by
    :func:`.problems.fc_soft`); raises SolverError."""
    G = np.asarray(G, dtype=float)
    k = G.shape[0]
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (k,))
    g = np.broadcast_to(np.asarray(gamma, dtype=float), (k,))
    data = problems.fc_soft(G, mu, Gm, g)
    sol = solver.solve(data, tol)
    x = sol.values["x"]
    forces = np.stack([x[:, 0], mu * x[:, 1], mu * x[:, 2], g * x[:, 3]], axis=1)
    return float(sol.values["t"]), forces, np.asarray(sol.duals["eq"], dtype=float)
