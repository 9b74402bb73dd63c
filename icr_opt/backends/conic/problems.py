"""The conic backend's problems, each written once in cvxpy (DPP, parameters for the data).

Builders return a :class:`~icr_opt.backends.conic.solver._Spec`; they are
compiled and cached by :func:`~icr_opt.backends.conic.solver._compiled`.
"""

from __future__ import annotations

import numpy as np

import cvxpy as cp

from .solver import _Spec


def _build_fc_polyhedral(d: int, N: int) -> _Spec:
    """max t  s.t.  W λ = 0,  Σ λ = 1,  λ ≥ t,  t ≤ 1.   Parameter W: (d, N)."""
    W = cp.Parameter((d, N), name="W")
    lam = cp.Variable(N, name="lam")
    t = cp.Variable(name="t")
    eq = W @ lam == 0
    prob = cp.Problem(cp.Maximize(t), [eq, cp.sum(lam) == 1, lam >= t, t <= 1])
    return _Spec(prob, {"W": W}, {"lam": lam, "t": t}, {"eq": eq})


def _build_fc_circular(d: int, k: int, nt: int) -> _Spec:
    """max t  s.t.  Σ_c G_c [f_n,c; μ_c τ_c] = 0,  Σ f_n = 1,  ‖τ_c‖ ≤ f_n,c − 2t,  t ≤ 1.

    The tangent force is written ``f_t = μ τ``, so the cone ``‖f_t‖ ≤ μ (f_n − 2t)``
    becomes ``‖τ‖ ≤ f_n − 2t``: the second-order cones do not depend on the data
    and stay strictly feasible when ``μ = 0`` (then ``τ`` does not act).
    Parameters: ``Gn`` (d, k) normal columns, ``Gt{j}`` (d, k) the j-th tangent
    columns times ``μ``.  Variables ``fn`` (k,), ``tau`` (nt, k), ``t``.
    In 2D ``τ = λ_l − λ_r`` and ``f_n = λ_l + λ_r``.
    """
    Gn = cp.Parameter((d, k), name="Gn")
    Gt = [cp.Parameter((d, k), name=f"Gt{j}") for j in range(nt)]
    fn = cp.Variable(k, name="fn")
    tau = cp.Variable((nt, k), name="tau")
    t = cp.Variable(name="t")
    wrench = Gn @ fn
    for j in range(nt):
        wrench = wrench + Gt[j] @ tau[j, :]
    eq = wrench == 0
    cons = [eq, cp.sum(fn) == 1, t <= 1, cp.SOC(fn - 2 * t, tau, axis=0)]
    params = {"Gn": Gn}
    params.update({f"Gt{j}": g for j, g in enumerate(Gt)})
    return _Spec(cp.Problem(cp.Maximize(t), cons), params, {"fn": fn, "tau": tau, "t": t}, {"eq": eq})


def _build_support_polyhedral(N: int) -> _Spec:
    """max v · λ  s.t.  Σ λ = 1, λ ≥ 0, with v = W a  (the support of the hull in direction a)."""
    v = cp.Parameter(N, name="v")
    lam = cp.Variable(N, name="lam")
    prob = cp.Problem(cp.Maximize(v @ lam), [cp.sum(lam) == 1, lam >= 0])
    return _Spec(prob, {"v": v}, {"lam": lam})


def _build_support_circular(k: int, nt: int) -> _Spec:
    """max pn·fn + Σ_j pt_j·τ_j  s.t.  Σ fn = 1, ‖τ_c‖ ≤ fn_c.

    ``pn[c] = a · G_c[:, 0]`` and ``pt_j[c] = μ_c a · G_c[:, 1 + j]`` (``f_t = μ τ``).
    """
    pn = cp.Parameter(k, name="pn")
    pt = [cp.Parameter(k, name=f"pt{j}") for j in range(nt)]
    fn = cp.Variable(k, name="fn")
    tau = cp.Variable((nt, k), name="tau")
    obj = pn @ fn
    for j in range(nt):
        obj = obj + pt[j] @ tau[j, :]
    cons = [cp.sum(fn) == 1, cp.SOC(fn, tau, axis=0)]
    params = {"pn": pn}
    params.update({f"pt{j}": p for j, p in enumerate(pt)})
    return _Spec(cp.Problem(cp.Maximize(obj), cons), params, {"fn": fn, "tau": tau})


def _build_margins_polyhedral(B: int, R: int) -> _Spec:
    """Block-diagonal margin LP for B (point, zone) pairs with R rows each.

    Pair j: ``max s_j  s.t.  s_j ≤ β_rj + λ_j Δ_rj  (r < R),  0 ≤ λ_j ≤ 1,  s_j ≤ 0``;
    objective ``Σ_j s_j`` (the blocks are independent).  One parameter vector
    per row index r (``beta{r}``, ``delta{r}``, shape (B,)): cvxpy's
    canonicalisation of an elementwise parameter product costs memory
    quadratic in the parameter's size, so R vectors of size B stay small where
    one (R·B,) vector would not.
    """
    beta = [cp.Parameter(B, name=f"beta{r}") for r in range(R)]
    delta = [cp.Parameter(B, name=f"delta{r}") for r in range(R)]
    lam = cp.Variable(B, name="lam")
    s = cp.Variable(B, name="s")
    cons = [s <= beta[r] + cp.multiply(delta[r], lam) for r in range(R)]
    cons += [lam >= 0, lam <= 1, s <= 0]
    params = {f"beta{r}": p for r, p in enumerate(beta)}
    params.update({f"delta{r}": p for r, p in enumerate(delta)})
    return _Spec(cp.Problem(cp.Maximize(cp.sum(s)), cons), params, {"s": s, "lam": lam})


def _build_margins_circular(B: int, R: int, nt: int) -> _Spec:
    """Block-diagonal margin SOCP, pair j: ``max s_j  s.t.  s_j ≤ c_rj + g_rj · τ_j, ‖τ_j‖ ≤ 1, s_j ≤ 0``.

    ``f_t = μ τ``: ``c_rj = a_r · G_j[:, 0] − q`` and ``g_rj = μ_j a_r · G_j[:, 1:]``.
    Parameters ``c{r}`` (B,), ``g{r}_{i}`` (B,) per tangent component i;
    variables ``tau`` (nt, B), ``s`` (B,).
    """
    c = [cp.Parameter(B, name=f"c{r}") for r in range(R)]
    g = [[cp.Parameter(B, name=f"g{r}_{i}") for i in range(nt)] for r in range(R)]
    tau = cp.Variable((nt, B), name="tau")
    s = cp.Variable(B, name="s")
    cons = []
    for r in range(R):
        rhs = c[r]
        for i in range(nt):
            rhs = rhs + cp.multiply(g[r][i], tau[i, :])
        cons.append(s <= rhs)
    cons += [s <= 0, cp.SOC(np.ones(B), tau, axis=0)]
    params = {f"c{r}": p for r, p in enumerate(c)}
    params.update({f"g{r}_{i}": g[r][i] for r in range(R) for i in range(nt)})
    return _Spec(cp.Problem(cp.Maximize(cp.sum(s)), cons), params, {"s": s, "tau": tau})
