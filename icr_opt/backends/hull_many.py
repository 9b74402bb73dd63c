"""The ``hull`` backend's batched form, :meth:`certify_many` (what :func:`icr_opt.batch.certify_many` calls).

For the primitives of many grasps of one size at once:

* a numpy screen first proves most non-FC grasps not FC
  (:func:`icr_opt.batch_screen._separated`: a direction separating the origin
  by a clear gap, or proving it on the hull's boundary to rounding); their
  margins are read, when first asked for, from the part of their hull near
  the origin (:func:`icr_opt.batch_hull.outside_margins`, else one Qhull
  each: :func:`_outside_hull_margins`);
* :func:`_hull_batch` runs the numpy side of the hull test (column
  normalization, rank, the flatness check) on the other grasps at once and
  Qhull grasp by grasp, in the backend's margin coordinates; a grasp it does
  not settle gets the backend's own computation (:func:`icr_opt.backends.hull.hull_answer`).

The answers are :func:`icr_opt.analysis.analyze_grasp`'s with the ``hull``
backend, grasp by grasp (``tests/test_batch.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ..batch_hull import outside_margins
from ..batch_screen import _column_scales, _row_scale, _separated, _singular_values, _spectra
from ..qhull import try_hull_planes
from ..tolerance import AGREE_RTOL, SCREEN_BOUNDARY, Tolerances, force_closure_verdict, rank_from_singular_values
from .base import ManyAnswer

__all__ = ["LEAN_QHULL_POINTS_PER_DIM", "ball_proves_solid", "certify_many"]

#: Screened grasps with at most this many primitives per wrench dimension that the closed-form steps of
#: :func:`icr_opt.batch_hull.outside_margins` leave get one lean Qhull run on all their points
#: (:func:`_hull_batch`) instead of Qhull on growing candidate sets: with few points (paper_ex1: 8 in 4
#: dimensions, paper_ex3: 12 in 6) one run costs about 0.1 ms, the candidate rounds several.
LEAN_QHULL_POINTS_PER_DIM = 2


def ball_proves_solid(r: float, n_points: int, scale: float, tol: Tolerances) -> bool:
    """``n_points`` points of scale ``scale`` are proven not flat by a ball of radius ``r`` inside their hull.

    ``r`` is the centroid's distance to the nearest facet of a hull Qhull
    returned.  Then ``σ_min(X - mean) ≥ r`` while ``σ_max ≤ 2 √N · scale``, so
    ``r`` above ``tol.rank_rtol · 2 √N · scale`` proves what the backend's
    flatness test would answer, without its SVD (which decides alone otherwise).
    """
    return r > tol.rank_rtol * 2.0 * math.sqrt(n_points) * scale


def certify_many(one, G: np.ndarray, P: np.ndarray, mu: float, tol: Tolerances, *, certificates: bool = False,
                 compute_quality: bool = True, margins: bool = True, chunk: int = 1,
                 where: np.ndarray | None = None) -> ManyAnswer:
    """FC, Q, margin and rank of ``B`` grasps of ``k`` contacts: force maps ``G`` (B, k, d, 2), primitives ``P`` (B, 2k, d).

    ``one(points, tol, certificates)``: the backend's own answer for one
    grasp ``(fc, Q, margin, rank, certificate)`` (:func:`icr_opt.backends.hull.hull_answer`),
    for the grasps the batched steps do not settle.  ``margins``,
    ``certificates``, ``compute_quality`` as for
    :func:`icr_opt.batch.certify_many` (``chunk``, ``mu`` and ``where`` are
    the protocol's, unused here: the primitives are given).
    """
    B, _, d = P.shape
    fc = np.zeros(B, dtype=bool)
    Q = np.zeros(B) if compute_quality else np.full(B, np.nan)
    m = np.zeros(B)
    rank = np.zeros(B, dtype=int)
    certs = [None] * B if certificates else None
    later = None
    s, vt = _spectra(P / _column_scales(P)[:, None, :])  # one SVD: rank, screen and both hull paths
    boundary = SCREEN_BOUNDARY * tol.margin if (margins or not certificates) else None
    sep, U = _separated(P, boundary, (s, vt))
    j = np.flatnonzero(sep)
    fc[j], Q[j], m[j] = False, 0.0 if compute_quality else np.nan, np.nan
    if j.size:
        rank[j] = rank_from_singular_values(s[sep], tol.rank_rtol)
    mine = (s[sep], vt[sep]) if vt is not None else None
    if margins and not certificates:  # the margins of the grasps proven not FC wait until read
        if j.size:
            Ps, Us = P[sep], U[sep]
            later = (j, lambda: _outside_hull_margins(one, Ps, Us, tol, False, mine))
    elif margins:  # with certificates: margins now, the nearest facet's normal as certificate
        m[j], found = _outside_hull_margins(one, P[sep], U[sep], tol, True, mine)
        for b, c in zip(j, found):
            certs[b] = c
    elif certificates:
        for b, u in zip(j, U[sep]):
            certs[b] = {"kind": "separating_direction", "direction": u.tolist()}
    rest = ~sep
    if rest.any():
        f, q, mr, r, c = _hull_batch(one, P[rest], tol, certificates, None if vt is None else (s[rest], vt[rest]))
        i = np.flatnonzero(rest)
        fc[i], m[i], rank[i] = f, mr, r
        if compute_quality:
            Q[i] = q
        if certificates:
            for n, b in enumerate(i):
                certs[b] = c[n]
    return ManyAnswer(fc, Q, m, rank, certs, later)


def _outside_hull_margins(one, P: np.ndarray, directions: np.ndarray, tol: Tolerances, certificates: bool = False,
                          spectra: tuple | None = None):
    """Hull margins of grasps proven not FC, ``P`` (B, N, d) with their separating ``directions`` (B, d).

    :func:`icr_opt.batch_hull.outside_margins` settles most of them from the
    part of the hull near the origin; the rest go through the backend's
    computation (:func:`_hull_batch`: Qhull on all their points in the margin
    coordinates, as ``analyze_grasp``, and the backend itself where that
    does not settle them).  With ``certificates``, returns ``(margins,
    certificates)``: the normal of the facet with the smallest offset, as
    ``analyze_grasp`` (the given direction where the origin is on the hull's
    boundary).  ``spectra``: :func:`_spectra` of the column-normalized ``P``,
    when known.
    """
    B, N, d = P.shape
    lean = N <= LEAN_QHULL_POINTS_PER_DIM * d
    if certificates:
        out, A = outside_margins(P, tol, directions, normals=True, spectra=spectra, candidates=not lean)
    else:
        out = outside_margins(P, tol, directions, spectra=spectra, candidates=not lean)
    rest = np.flatnonzero(np.isnan(out))
    found = None
    if rest.size:
        _, _, out[rest], _, found = _hull_batch(one, P[rest], tol, certificates,
                                                None if spectra is None else (spectra[0][rest], spectra[1][rest]))
    if not certificates:
        return out
    certs: list = [None] * B
    for b in range(B):
        u = A[b] if np.all(np.isfinite(A[b])) else directions[b]
        certs[b] = {"kind": "separating_direction", "direction": u.tolist()}
    for i, b in enumerate(rest):
        certs[b] = found[i]
    return out, certs


def _hull_batch(one, P: np.ndarray, tol: Tolerances, certificates: bool, spectra: tuple | None = None):
    """Hull answers for ``P`` (B, N, d); see the module docstring.  ``spectra``: :func:`_spectra` of the
    column-normalized ``P``, when known."""
    B, N, d = P.shape
    fc = np.zeros(B, dtype=bool)
    Q = np.zeros(B)
    margin = np.zeros(B)
    certs = [None] * B if certificates else None
    D = _column_scales(P)                       # (B, d)
    X = P / D[:, None, :]                       # column-normalized, as the backend decides
    s, vt = _spectra(X) if spectra is None else spectra
    rank = rank_from_singular_values(s, tol.rank_rtol)
    scale_x = _row_scale(X)
    centred = _singular_values(X - X.mean(axis=1, keepdims=True)) if N else np.zeros((B, d))
    flat = rank_from_singular_values(centred, tol.rank_rtol, reference=scale_x) < d
    finite = np.all(np.isfinite(P), axis=(1, 2))
    easy = np.flatnonzero(finite & ~flat & (N >= d + 1))
    done = np.zeros(B, dtype=bool)
    if easy.size:
        # Qhull in the hull backend's margin coordinates (compute_facets, margin_coordinates): the same hull,
        # the same offsets; T = V S⁻¹ D⁻¹ from the SVD of the column-normalized points (diag(D⁻¹) below full
        # rank), for all grasps at once; only Qhull runs grasp by grasp
        De = D[easy]
        whole = (rank[easy] == d)[:, None, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            T = np.where(whole, np.swapaxes(vt[easy], 1, 2) / s[easy][:, None, :], np.eye(d)) / De[:, :, None]
        Y = P[easy] @ T
        scale_y = np.sqrt(np.einsum("bnd,bnd->bn", Y, Y).max(axis=1))
        hulls = []  # Qhull's planes (F, d + 1) of each grasp, None where it failed (the backend decides those)
        for i in range(easy.size):
            H = try_hull_planes(Y[i])
            hulls.append(None if H is None else np.column_stack([H.normals, -H.offsets]))
        # every facet of every grasp in one padded array (F facets at most): unit normals (margin
        # coordinates) and offsets, the padding with zero normals and infinite offsets
        F = max((len(h) for h in hulls if h is not None), default=1)
        nx = np.zeros((easy.size, F, d))
        hx = np.full((easy.size, F), np.inf)
        qhull = np.zeros(easy.size, dtype=bool)
        for i, h in enumerate(hulls):
            if h is not None and len(h):
                nx[i, : len(h)] = h[:, :d]
                hx[i, : len(h)] = -h[:, d]
                qhull[i] = True
        # the backend's proof that the points are not flat (else it decides, by its own SVD)
        radius = (hx - np.einsum("bfd,bd->bf", nx, Y.mean(axis=1))).min(axis=1)
        solid = qhull & ball_proves_solid(radius, N, scale_y, tol)
        # the backend merges triangles with equal incidence sets and keeps the first; when the near-minimal
        # offsets are not all one number, let it decide
        low = hx.min(axis=1)
        near = hx <= (low + tol.incidence * scale_y)[:, None]
        with np.errstate(invalid="ignore"):  # a grasp Qhull failed on: all offsets inf, spread NaN (not good)
            spread = np.where(near, hx, -np.inf).max(axis=1) - low
        good = solid & (spread <= AGREE_RTOL * scale_y)  # the tie rule of batch_hull
        a = nx @ np.swapaxes(T, 1, 2)  # a'·(w T) = h'  <=>  (T a')·w = h'
        with np.errstate(divide="ignore", invalid="ignore"):
            norm = np.linalg.norm(a, axis=2)
            offsets = np.where(norm > 0, hx / norm, np.inf)
            margins = hx / scale_y[:, None]  # Qhull's normals are unit in margin coordinates (plane_margins)
        j = np.argmin(margins, axis=1)
        m = margins[np.arange(easy.size), j]
        g = easy[good]
        margin[g] = m[good]
        fc[g] = [force_closure_verdict(int(r), d, float(v), tol) for r, v in zip(rank[g], m[good])]
        Q[g] = np.where(fc[g], offsets[good].min(axis=1), 0.0)
        done[g] = True
        if certificates:  # the nearest facet's unit normal, original coordinates (only where settled here)
            gi = np.flatnonzero(good)
            u = a[gi, j[gi]] / norm[gi, j[gi]][:, None]
            for i, ui in zip(gi, u):
                certs[easy[i]] = ({"kind": "separating_direction", "direction": ui.tolist()} if m[i] <= tol.margin
                                  else {"kind": "none"})
    for b in np.flatnonzero(~done):
        fc[b], Q[b], margin[b], rank[b], c = one(P[b], tol, certificates)
        if certificates:
            certs[b] = c
    return fc, Q, margin, rank, certs
