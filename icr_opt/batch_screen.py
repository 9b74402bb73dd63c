"""The numpy side of :func:`icr_opt.batch.certify_many` that every batched path shares: spectra and the non-FC screen.

* :func:`_spectra` and the row and column scales of the stacked ``(B, N, d)``
  primitives, shared by the backends' batched forms
  (:mod:`icr_opt.backends.hull_many`, :mod:`icr_opt.backends.conic.many`)
  and :mod:`icr_opt.batch3d`;
* :func:`_separated`: the numpy non-FC screen (a direction ``u`` with
  ``u · w_i < 0`` for every primitive, proposed by relaxation steps and the
  numpy simplex, then checked against ``SCREEN_GAP``).
"""

from __future__ import annotations

import numpy as np

from .certificates import _basis_vertex, _simplex_bases, _solve_each
from .tolerance import (
    SCREEN_GAP,
    TINY,
)

__all__ = ["SCREEN_DEPTH", "SCREEN_RELAX", "SCREEN_RIDGE", "SCREEN_STEPS"]


#: Relaxation steps of the numpy non-FC test of ``certify_many(margins=False)`` (its threshold,
#: ``SCREEN_GAP``, is in :mod:`icr_opt.tolerance`; its step parameters are below).
SCREEN_STEPS = 20

# Performance switches and proposals: they choose a faster path or a starting guess, never an answer, so they
# live here and not in :mod:`icr_opt.tolerance` (``tests/test_tolerance_constants.py`` lists them by name).

#: Ridge of the numpy non-FC test's least-squares start (times the Gram matrix's trace).  Like the next two,
#: a proposal: any direction is checked afterwards (``SCREEN_GAP``), so these change no answer.
SCREEN_RIDGE = 1e-12

#: The depth ``x̂ · u ≤ -SCREEN_DEPTH`` each relaxation step of the numpy non-FC test aims at.
SCREEN_DEPTH = 1e-3

#: The step length of those relaxation steps.
SCREEN_RELAX = 0.3


def _row_scale(X: np.ndarray) -> np.ndarray:
    """:func:`~icr_opt.tolerance.wrench_scale` of each ``X[b]`` (B, N, d) -> (B,)."""
    if X.shape[1] == 0:
        return np.ones(X.shape[0])
    s = np.max(np.linalg.norm(X, axis=2), axis=1)
    return np.where((s > 0) & np.isfinite(s), s, 1.0)


def _column_scales(P: np.ndarray) -> np.ndarray:
    """:func:`~icr_opt.tolerance.column_scales` of each ``P[b]`` (B, N, d) -> (B, d)."""
    if P.shape[1] == 0:
        return np.ones((P.shape[0], P.shape[2]))
    s = np.max(np.abs(P), axis=1)
    return np.where(s > 0, s, 1.0)


def _singular_values(X: np.ndarray) -> np.ndarray:
    """Singular values of each ``X[b]``, padded with zeros to ``d``; shape (B, d)."""
    B, N, d = X.shape
    out = np.zeros((B, d))
    if N:
        s = np.linalg.svd(X, compute_uv=False)
        out[:, : s.shape[1]] = s
    return out


def _spectra(X: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The SVD ``X[b] = U S Vᵀ`` of each ``X[b]`` (B, N, d), computed once and shared by the steps that need it.

    Returns ``(s (B, d), vt (B, d, d))``: the singular values (padded with
    zeros to ``d`` when ``N < d``) and ``Vᵀ`` (None when ``N < d``).  The rank
    (:func:`~icr_opt.tolerance.rank_from_singular_values`), the screen's
    boundary bound (:func:`_separated`), the margin coordinates of the hull
    path (:func:`_hull_batch`, ``T = V S⁻¹ D⁻¹`` as
    :func:`~icr_opt.tolerance.margin_coordinates`) and of the margins of
    screened grasps (:func:`icr_opt.batch_hull.margin_frames`) all read it.
    """
    B, N, d = X.shape
    if N < d or B == 0:
        return _singular_values(X), None
    _, s, vt = np.linalg.svd(X, full_matrices=False)
    return s, vt


def _separated(P: np.ndarray, boundary: float | None = None,
               spectra: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Grasps proven not FC in numpy: a direction ``u`` with ``u · w_i < 0`` for every primitive.

    ``P`` (B, N, d) primitives.  A least-squares start (``X̂ u ≈ -1`` on the
    column-normalized, unit-length primitives ``X̂``, by its normal equations)
    and a few relaxation steps (on the grasps some primitive still violates:
    the others no longer move); for the grasps that leaves, the dual point of
    the margin LP (the numpy simplex of :func:`_simplex_bases`, solved exactly
    by :func:`_basis_vertex`).  A grasp counts as separated when
    ``max_i u · x̂_i < -SCREEN_GAP``, so the origin lies outside the hull by a
    clear gap and every backend says "not FC" (the start and the steps only
    propose ``u``; this test decides).  With ``boundary`` (the ``hull``
    backend, no certificates) a grasp also counts when the LP's direction
    proves the hull margin of the hull backend at most ``boundary`` (the
    origin on the hull's boundary to within rounding, e.g. a contact
    structure that can never close; its direction then only satisfies
    ``u · w_i ≤`` a rounding error).  ``spectra``: :func:`_spectra` of the
    column-normalized ``P``, when known.  Returns the mask (B,) and unit
    directions (B, d) in the original coordinates (a separating-direction
    certificate).
    """
    B, N, d = P.shape
    if N == 0 or B == 0:
        return np.zeros(B, dtype=bool), np.zeros((B, d))
    D = _column_scales(P)
    X = P / D[:, None, :]
    norms = np.linalg.norm(X, axis=2, keepdims=True)
    Xn = X / np.where(norms > 0, norms, 1.0)
    # least squares X̂ u ≈ -1 by the normal equations, a tiny ridge for rank-deficient X̂ (any u is only a proposal)
    gram = np.einsum("bnd,bne->bde", Xn, Xn)
    ridge = SCREEN_RIDGE * np.trace(gram, axis1=1, axis2=2) + TINY
    with np.errstate(all="ignore"):
        u = _solve_each(gram + ridge[:, None, None] * np.eye(d), -Xn.sum(axis=1)[:, :, None])
    u[~np.all(np.isfinite(u), axis=1)] = 0.0
    active = np.arange(B)
    for _ in range(SCREEN_STEPS):
        ua = u[active]
        ua = ua / np.maximum(np.linalg.norm(ua, axis=1, keepdims=True), TINY)
        u[active] = ua
        Xa = Xn[active] if active.size < B else Xn
        viol = np.maximum(np.einsum("bnd,bd->bn", Xa, ua) + SCREEN_DEPTH, 0.0)
        moving = np.flatnonzero(viol.max(axis=1) > 0)  # the others have every x̂ · u ≤ -SCREEN_DEPTH: u stays
        if not moving.size:
            break
        u[active[moving]] = ua[moving] - SCREEN_RELAX * np.einsum("bn,bnd->bd", viol[moving], Xa[moving])
        active = active[moving]
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), TINY)
    finite = np.all(np.isfinite(P), axis=(1, 2))
    sep = finite & (np.einsum("bnd,bd->bn", Xn, u).max(axis=1) < -SCREEN_GAP)
    # the rest: the dual point of the margin LP (numpy simplex, exact vertex), when it separates by the same gap
    rest = np.flatnonzero(finite & ~sep & (N >= d + 1))
    if rest.size:
        basis, found = _simplex_bases(X[rest])
        sel = np.flatnonzero(found)
        if sel.size:
            Xr = X[rest[sel]]
            ok, t, _, ul = _basis_vertex(Xr, basis[sel])
            un = ul / np.maximum(np.linalg.norm(ul, axis=1, keepdims=True), TINY)
            clear = ok & (t < 0) & (np.einsum("bnd,bd->bn", Xn[rest[sel]], un).max(axis=1) < -SCREEN_GAP)
            if boundary is not None:
                # every x_i within eps of the halfspace x·û ≤ 0: the hull margin (whitened coordinates, Y = U of
                # the SVD X = U S Vᵀ, rows of length ≥ √(d/N) at the longest) is at most eps √(N/d) / σ_min(X)
                eps = np.maximum(np.einsum("bnd,bd->bn", Xr, un).max(axis=1), 0.0)
                smin = (_singular_values(Xr) if spectra is None else spectra[0][rest[sel]])[:, -1]
                with np.errstate(divide="ignore", invalid="ignore"):
                    bound = eps * np.sqrt(N / d) / smin
                clear |= ok & (smin > 0) & (bound <= boundary)
            hit = rest[sel[clear]]
            sep[hit] = True
            u[hit] = un[clear]
    w = u / D
    return sep, w / np.maximum(np.linalg.norm(w, axis=1, keepdims=True), TINY)
