"""Certify many grasps of one object at once: columnar results.

:func:`certify_many` answers the questions of
:func:`~icr_opt.analysis.analyze_grasp` (force closure, quality ``Q``,
dimensionless margin, optionally the certificate) for a whole list of
grasps on one object, and returns them as arrays (:class:`BatchCertification`).
The answers are those of ``analyze_grasp`` grasp by grasp (the tests check
FC exactly and ``Q`` to 1e-9 relative on thousands of random grasps); only
the work is organised differently:

* the force maps of every boundary sample are computed once per link and
  gathered for all grasps with one fancy-indexing step (no per-contact
  Python loop);
* ``hull``: the numpy side of the test (column normalization, rank, the
  flatness check) runs on the stacked ``(B, 2k, d)`` array at once; only
  Qhull itself runs grasp by grasp.  A grasp where the shortcut could differ
  from the backend (degenerate hulls, nearly coincident nearest facets) is
  handed to the backend's own functions.  The margins of grasps a numpy
  test proves not FC come from the part of their hull near the origin
  (:mod:`icr_opt.batch_hull`), when first read;
* ``conic``: force closure is decided by the margin LP of every grasp at
  once: a revised simplex method in numpy proposes an optimal basis for all
  grasps together (:func:`icr_opt.certificates._simplex_bases`), whose vertex
  is solved exactly and accepted only when its primal and dual prove it
  optimal (:func:`icr_opt.certificates._basis_vertex`).  The grasps it leaves undecided go to *batched*
  Clarabel LPs, several grasps per call (one block-diagonal problem, written
  in scipy CSC and solved through Clarabel's public API); a call whose
  status is not ``Solved`` is split in halves, down to single grasps, and
  each solution is polished to the exact vertex it names (:func:`_polish`).
  So a grasp's margin does not depend on the grasps batched with it.  A
  grasp with no proven vertex, a single grasp that still does not solve
  cleanly, a rank-deficient grasp, or a margin within :data:`RECHECK_BAND`
  of the FC threshold is decided by the backend's own ``force_closure``.
  ``Q`` of the FC grasps comes from the backend's ``quality``.

The margin LP of grasp ``b`` (docs/concepts.md §4), on its column-normalized
primitives ``x_i`` (rows of ``X_b``, see
:func:`icr_opt.tolerance.column_scales`)::

    maximise  t   s.t.   Σ_i λ_i x_i = 0,  Σ_i λ_i = 1,  λ_i ≥ t

is solved as ``min Σ μ_i  s.t.  Σ_i μ_i (x_i − x̄) = −x̄, μ ≥ 0`` with
``λ = t·1 + μ``, ``t = (1 − Σ μ_i)/N`` (:func:`_margin_lps`).  Its dual
``min v  s.t.  x_i · u ≤ v,  N v − (Σ_i x_i) · u = 1`` has the same optimum;
``u`` separates the origin from the primitives whenever ``t* ≤ 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .analysis import _certificate, analyze_grasp
from .backends import get_backend
from .backends.base import ForceClosureResult
from .backends.hull import ball_proves_solid
from .batch_hull import outside_margins
from .certificates import _basis_vertex, _simplex_bases, _solve_each
from .errors import InputError, SolverError
from .grasp import Grasp
from .model import ArticulatedObject
from .polytope import HullError
from .tolerance import (
    AGREE_RTOL,
    BACKEND_Q_RTOL,
    BASIS_GAP,
    BASIS_NOISE,
    BATCH_RANK_FACTOR,
    DEFAULT,
    DUAL_NORM_MAX,
    POLISH_TOL,
    RECHECK_BAND,
    SCREEN_BOUNDARY,
    SCREEN_GAP,
    TINY,
    ZERO_RTOL,
    Tolerances,
    force_closure_verdict,
    rank_from_singular_values,
)
from .wrench import (
    DEFAULT_BASIS,
    ContactSet,
    WrenchBasis,
    as_basis,
    friction_of,
    link_wrench_maps,
    primitive_wrenches,
    with_torque_length,
)

__all__ = [
    "DEFAULT_CHUNK",
    "RECHECK_BAND",
    "BackendComparison",
    "BatchCertification",
    "certify_many",
    "compare_certifications",
    "comparison_rule",
    "gather_contacts",
]

#: Grasps per Clarabel call in the batched margin LPs of the ``conic`` backend.
DEFAULT_CHUNK = 32

#: Relaxation steps of the numpy non-FC test of ``certify_many(margins=False)`` (its threshold,
#: ``SCREEN_GAP``, is in :mod:`icr_opt.tolerance`; its step parameters are below).
SCREEN_STEPS = 20

#: Grasps per call of the batched numpy simplex (bounds its memory: about ``d (N + d)`` floats per grasp).
SIMPLEX_BLOCK = 4096

# Performance switches and proposals: they choose a faster path or a starting guess, never an answer, so they
# live here and not in :mod:`icr_opt.tolerance` (``tests/test_tolerance_constants.py`` lists them by name).

#: Screened grasps with at most this many primitives per wrench dimension that the closed-form steps of
#: :func:`icr_opt.batch_hull.outside_margins` leave get one lean Qhull run on all their points
#: (:func:`_hull_batch`) instead of Qhull on growing candidate sets: with few points (paper_ex1: 8 in 4
#: dimensions, paper_ex3: 12 in 6) one run costs about 0.1 ms, the candidate rounds several.
LEAN_QHULL_POINTS_PER_DIM = 2

#: Ridge of the numpy non-FC test's least-squares start (times the Gram matrix's trace).  Like the next two,
#: a proposal: any direction is checked afterwards (``SCREEN_GAP``), so these change no answer.
SCREEN_RIDGE = 1e-12

#: The depth ``x̂ · u ≤ -SCREEN_DEPTH`` each relaxation step of the numpy non-FC test aims at.
SCREEN_DEPTH = 1e-3

#: The step length of those relaxation steps.
SCREEN_RELAX = 0.3


@dataclass(frozen=True, eq=False)
class BatchCertification:
    """Answers for ``B`` grasps of one object, one array per quantity.

    Attributes
    ----------
    force_closure : ndarray of bool, shape (B,)
    quality : ndarray, shape (B,)
        ``Q`` (0 when not force closure; NaN everywhere when computed with
        ``compute_quality=False``).
    margin : ndarray, shape (B,)
        The backend's dimensionless FC margin (``-inf`` when the conic LP is
        infeasible).  With the ``hull`` backend, the margins of the grasps a
        numpy test proved not FC (see :func:`certify_many`) are computed when
        ``margin`` is first read (:func:`icr_opt.batch_hull.outside_margins`,
        the backend's own Qhull for the grasps it leaves), not before: a
        caller who needs FC and ``Q`` only does not pay for them.
    rank : ndarray of int, shape (B,)
        Rank of each grasp's primitive wrenches.
    scale : ndarray, shape (B,)
        Largest primitive-wrench norm of each grasp (the length that relative
        tolerances multiply, :func:`icr_opt.tolerance.wrench_scale`).
    dim : int
        Wrench-space dimension ``d``.
    backend : str
    certificates : list of dict, optional
        Per grasp, the ``certificate`` of :meth:`GraspAnalysis.to_dict`
        (``multipliers`` proving FC, or a ``separating_direction``).
    """

    force_closure: np.ndarray
    quality: np.ndarray
    _margin: np.ndarray
    rank: np.ndarray
    scale: np.ndarray
    dim: int
    backend: str
    certificates: list | None = field(default=None)
    _pending: tuple | None = field(default=None, repr=False)

    @property
    def margin(self) -> np.ndarray:
        """The margins, shape (B,); those left pending by :func:`certify_many` are computed on this first read."""
        pending = self._pending
        if pending is not None:
            idx, compute = pending
            values = np.array(self._margin, dtype=float)
            values[idx] = compute()
            object.__setattr__(self, "_margin", values)
            object.__setattr__(self, "_pending", None)
        return self._margin

    def __getstate__(self) -> dict:
        """Pickled (or deep-copied) with its margins computed: the pending computation is a closure."""
        self.margin  # noqa: B018 - fills the pending margins
        return dict(self.__dict__)

    def __len__(self) -> int:
        return int(self.force_closure.shape[0])

    @classmethod
    def from_analyses(cls, analyses) -> BatchCertification:
        """The columns of a list of :class:`~icr_opt.analysis.GraspAnalysis` (one object, one backend)."""
        from .tolerance import wrench_scale

        analyses = list(analyses)
        if not analyses:
            raise InputError("no analyses to collect")
        return cls(np.array([a.force_closure for a in analyses], dtype=bool),
                   np.array([a.quality for a in analyses], dtype=float),
                   np.array([a.fc.margin for a in analyses], dtype=float),
                   np.array([a.fc.rank for a in analyses], dtype=int),
                   np.array([wrench_scale(a.contact_set.points) for a in analyses], dtype=float),
                   int(analyses[0].fc.dim), analyses[0].backend, [_certificate(a.fc) for a in analyses])

    def row(self, i: int) -> dict:
        """JSON form of grasp ``i``: ``force_closure``, ``quality``, ``margin``, ``rank``, ``dim``, ``backend``."""
        m = float(self.margin[i])
        q = float(self.quality[i])
        out = {
            "force_closure": bool(self.force_closure[i]),
            "quality": q if np.isfinite(q) else None,
            "margin": m if np.isfinite(m) else None,
            "rank": int(self.rank[i]),
            "dim": int(self.dim),
            "backend": self.backend,
        }
        if self.certificates is not None:
            out["certificate"] = self.certificates[i]
        return out

    def rows(self) -> list:
        """:meth:`row` for every grasp."""
        return [self.row(i) for i in range(len(self))]


# --------------------------------------------------------------------------
# gathering
# --------------------------------------------------------------------------

def _pairs_array(obj: ArticulatedObject, grasps) -> list:
    """Each grasp as an int array (k, 2) of checked ``(link, index)`` pairs."""
    if isinstance(grasps, np.ndarray):
        if grasps.ndim != 3 or grasps.shape[2] != 2 or not np.issubdtype(grasps.dtype, np.integer):
            raise InputError(f"a grasp array must be integer of shape (B, k, 2), got {grasps.dtype} {grasps.shape}",
                             field="grasps")
        stacked = grasps.astype(np.int64)
        links, index = stacked[..., 0], stacked[..., 1]
        sizes = np.array([L.size for L in obj.links])
        fine = (links >= 0) & (links < obj.n_links)
        fine &= (index >= 0) & (index < sizes[np.where(fine, links, 0)])
        if fine.all():  # checked at once; otherwise the loop below names the first bad contact
            return list(stacked)
        arrays = list(stacked)
    else:
        grasps = grasps if isinstance(grasps, list) else list(grasps)
        stacked = None
        if grasps and not any(isinstance(g, Grasp) for g in grasps):
            try:  # the common case, grasps of one size as (link, index) pairs: one conversion
                stacked = np.asarray(grasps)
            except (TypeError, ValueError):
                stacked = None
        if (stacked is not None and stacked.ndim == 3 and stacked.shape[2] == 2
                and np.issubdtype(stacked.dtype, np.integer)):
            return _pairs_array(obj, stacked)
        arrays = []
        for b, g in enumerate(grasps):
            if isinstance(g, Grasp) and not g.is_resolved:
                g = g.resolve(obj)
            try:
                a = np.asarray(g.pairs() if isinstance(g, Grasp) else g)
            except (TypeError, ValueError):
                a = np.zeros((0, 3))
            if a.size == 0:
                a = a.reshape(0, 2)
            if a.ndim != 2 or a.shape[1] != 2 or not (a.size == 0 or np.issubdtype(a.dtype, np.integer)):
                raise InputError(f"a grasp is a list of (link, index) integer pairs, got {g!r}"[:160],
                                 field=f"grasps[{b}]")
            arrays.append(a.astype(np.int64))
    sizes = np.array([L.size for L in obj.links])
    for b, a in enumerate(arrays):
        bad = np.flatnonzero((a[:, 0] < 0) | (a[:, 0] >= obj.n_links))
        if bad.size:
            j = int(bad[0])
            raise InputError(f"link {a[j, 0]} does not exist (the object has links 0..{obj.n_links - 1})",
                             field=f"grasps[{b}].contacts[{j}].link")
        bad = np.flatnonzero((a[:, 1] < 0) | (a[:, 1] >= sizes[a[:, 0]]))
        if bad.size:
            j = int(bad[0])
            raise InputError(f"index {a[j, 1]} is out of range (link {a[j, 0]} has points 0..{sizes[a[j, 0]] - 1})",
                             field=f"grasps[{b}].contacts[{j}].index")
    return arrays


def gather_contacts(obj: ArticulatedObject, pairs: np.ndarray, basis: WrenchBasis = DEFAULT_BASIS,
                    tables: list | None = None) -> np.ndarray:
    """Force maps of many grasps with the same number of contacts.

    Parameters
    ----------
    pairs : ndarray of int, shape (B, k, 2)
        ``(link, index)`` of every contact (checked by the caller).
    tables : list of ndarray, optional
        ``link_wrench_maps(obj, i, basis)`` for every link ``i`` (computed
        when not given).

    Returns
    -------
    ndarray, shape (B, k, d, 2)
        ``G[b, c]`` is the force map of contact ``c`` of grasp ``b``
        (see :func:`icr_opt.wrench.wrench_maps`).
    """
    if tables is None:
        tables = [link_wrench_maps(obj, i, basis) for i in range(obj.n_links)]
    offsets = np.concatenate([[0], np.cumsum([t.shape[0] for t in tables])])
    table = np.concatenate(tables, axis=0)
    flat = offsets[pairs[..., 0]] + pairs[..., 1]
    return table[flat]


# --------------------------------------------------------------------------
# hull
# --------------------------------------------------------------------------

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


def _hull_one(points: np.ndarray, tol: Tolerances, certificates: bool):
    """The hull backend's own answer for one grasp: (fc, Q, margin, rank, certificate)."""
    hull = get_backend("hull")
    F = hull.compute_facets(points, tol)
    margin, rank, u = hull.fc_margin(points, F, tol)
    fc = force_closure_verdict(rank, points.shape[1], margin, tol)
    q = float(F.offsets[F.nearest()]) if fc and F.n_facets else 0.0
    cert = None
    if certificates:
        cert = {"kind": "none"} if fc or u is None else {"kind": "separating_direction", "direction": u.tolist()}
    return fc, q, margin, rank, cert


def _outside_hull_margins(P: np.ndarray, directions: np.ndarray, tol: Tolerances, certificates: bool = False,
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
        _, _, out[rest], _, found = _hull_batch(P[rest], tol, certificates,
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


def _hull_batch(P: np.ndarray, tol: Tolerances, certificates: bool, spectra: tuple | None = None):
    """Hull answers for ``P`` (B, N, d); see the module docstring.  ``spectra``: :func:`_spectra` of the
    column-normalized ``P``, when known."""
    from .qhull import try_hull_planes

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
        fc[b], Q[b], margin[b], rank[b], c = _hull_one(P[b], tol, certificates)
        if certificates:
            certs[b] = c
    return fc, Q, margin, rank, certs


# --------------------------------------------------------------------------
# conic: batched margin LPs
# --------------------------------------------------------------------------

def _clarabel_settings(tol: Tolerances):
    """Clarabel settings matching the conic backend's accuracy (from ``tol.solver``): the backend's own."""
    from .backends.conic.solver import settings

    return settings(tol)


_LP_STRUCTURE: dict = {}  # (M, N, d) -> the CSC pattern of the batched LP (indptr, indices) and its empty P


def _lp_structure(M: int, N: int, d: int):
    """Sparsity pattern of the batched margin LP of :func:`_margin_lps`, built once per shape.

    Column ``b·N + i`` (``μ_i`` of grasp ``b``) has ``d + 1`` entries: the
    wrench rows ``b·d … b·d + d − 1`` of the zero cone, then the row
    ``M·d + b·N + i`` of the non-negative cone.
    """
    key = (M, N, d)
    got = _LP_STRUCTURE.get(key)
    if got is None:
        import scipy.sparse as sp

        eq = (np.arange(M)[:, None, None] * d + np.arange(d)[None, None, :])             # (M, 1, d)
        nonneg = M * d + np.arange(M * N).reshape(M, N, 1)                              # (M, N, 1)
        indices = np.concatenate([np.broadcast_to(eq, (M, N, d)), nonneg], axis=2).ravel().astype(np.int64)
        indptr = np.arange(0, (d + 1) * M * N + 1, d + 1, dtype=np.int64)
        P = sp.csc_matrix((M * N, M * N))
        if len(_LP_STRUCTURE) > 64:
            _LP_STRUCTURE.clear()
        got = _LP_STRUCTURE[key] = (indptr, indices, P)
    return got


def _margin_lps(X: np.ndarray, settings):
    """Solve the margin LP of every ``X[b]`` (M, N, d) in one Clarabel call.

    With ``λ = t·1 + μ`` and ``t = (1 − Σμ)/N`` the LP of the module
    docstring is ``min Σ_i μ_i  s.t.  Σ_i μ_i (x_i − x̄) = −x̄, μ ≥ 0``
    (``x̄`` the mean of the ``x_i``): ``d`` equality rows and ``N``
    non-negative variables per grasp, block-diagonal over the grasps.  The
    matrix is written straight in CSC form (its pattern is cached per shape,
    :func:`_lp_structure`).

    Returns ``(status, t (M,), lam (M, N), u (M, d))``, or
    ``(status, None, None, None)`` when not ``Solved``.  ``u`` is the dual
    point of the original LP's dual ``min v  s.t.  x_i · u ≤ v,
    N v − (Σ_i x_i) · u = 1`` (with ``v = 1/N + x̄ · u``): from Clarabel's
    dual ``y`` of the wrench rows, ``u = −y / N``.
    """
    import clarabel
    import scipy.sparse as sp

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
    sol = clarabel.DefaultSolver(P, np.ones(M * N), A, b, cones, settings).solve()
    status = str(sol.status)
    if status != "Solved":
        return status, None, None, None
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


def _conic_batch(G: np.ndarray, mu: float, tol: Tolerances, certificates: bool, chunk: int, compute_quality: bool,
                 where: np.ndarray):
    """Conic answers for force maps ``G`` (B, k, d, 2) of the grasps ``where`` (their indices, for errors)."""
    B, k, d, _ = G.shape
    conic = get_backend("conic")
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
    settings = _clarabel_settings(tol) if todo else None
    while todo:
        idx = todo.pop()
        _, t, lam, u = _margin_lps(X[idx], settings)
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
            certs[b] = _certificate(r)
    if compute_quality:
        for b in np.flatnonzero(fc):
            # the verdict is known: the backend's quality then skips its own FC test (as in analyze_grasp)
            r = own.get(b) or ForceClosureResult(True, float(margin[b]), int(rank[b]), d, conic.name, tolerances=tol)
            Q[b] = _one_grasp(conic.quality, where, b, ContactSet.from_arrays(G[b], mu), tol, None, fc=r).quality
    return fc, Q, margin, rank, certs


# --------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------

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


def certify_many(obj: ArticulatedObject, grasps, *, backend="hull", basis: WrenchBasis = DEFAULT_BASIS,
                 mu: float | None = None, tol: Tolerances = DEFAULT, certificates: bool = False,
                 compute_quality: bool = True, margins: bool = True, chunk: int = DEFAULT_CHUNK,
                 cone_edges: int = 8, torque_length: float | None = None) -> BatchCertification:
    """Force closure, quality and margin of many grasps on ``obj``.

    Equal, grasp by grasp, to :func:`~icr_opt.analysis.analyze_grasp` with
    the same options (see the module docstring for how the work is shared).

    Parameters
    ----------
    obj : ArticulatedObject
    grasps : sequence of Grasp or of lists of ``(link, index)`` pairs, or ndarray of int, shape (B, k, 2)
        Grasps may have different numbers of contacts.
    backend : ``"hull"`` or ``"conic"``, or a Backend object with the flag ``qhull_margin`` or ``lp_margin``
        (:class:`~icr_opt.backends.base.Backend`)
    basis, mu, tol, torque_length
        As for ``analyze_grasp`` (every option is keyword-only).
    certificates : bool
        Also return each grasp's certificate (:attr:`BatchCertification.certificates`).
    compute_quality : bool
        ``False`` skips ``Q`` (left NaN): force closure and margin only.
    margins : bool
        ``hull`` backend: a quick numpy test first proves most non-FC grasps
        not FC (a direction separating the origin from every primitive
        wrench by a clear gap, or proving the origin on the hull's boundary
        to within rounding; see :func:`_separated`), and those skip Qhull.
        With ``True`` (the default) their margins are computed when
        :attr:`BatchCertification.margin` is first read (from the part of the
        hull near the origin, :mod:`icr_opt.batch_hull`, else one Qhull each:
        ``analyze_grasp``'s numbers to rounding); with ``False`` they stay NaN.
        ``conic`` backend: ``False`` lets the same test skip the LP of those
        grasps (NaN margin); ``True`` solves every LP.  With ``certificates``
        (``hull``) the grasps the test proves not FC get their margins at
        once (not on first read) and the normal of their nearest facet as
        certificate, as ``analyze_grasp`` (where facets tie, possibly another
        of them; the test's direction where the origin is on the hull's
        boundary to rounding); with ``margins=False`` the test only accepts a
        clear separation, whose direction is the certificate.  FC and ``Q`` are those of ``analyze_grasp`` either
        way.
    chunk : int
        Grasps per Clarabel call (``conic`` only: the grasps the numpy simplex leaves undecided).  Answers
        do not depend on it.
    cone_edges : int
        Edges of the friction pyramid of a 3D object's ``hull`` backend (as
        for ``analyze_grasp``; 3D objects go grasp by grasp through it).

    Raises
    ------
    InputError
        A contact that does not exist on ``obj`` (the field names the grasp
        and contact), an unknown basis or friction.
    BackendNotFound
        Unknown backend name (an InputError on field ``backend``).
    SolverError, icr_opt.polytope.HullError
        ``conic``: a grasp that neither the batched LPs nor the backend's
        own force-closure test or Q could decide; the message starts with
        ``grasps[i]:``, the first such grasp.  No grasp is ever left out of
        the answer or given a verdict that was not proven: the whole call
        raises (catch it and certify the other grasps apart if needed).
    """
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise InputError(f"chunk must be a positive integer, got {chunk!r}", field="chunk")
    basis = with_torque_length(basis, torque_length)
    if getattr(obj, "space_dim", 2) == 3:  # 3D objects: the per-grasp path of analyze_grasp, same columns
        from .three_d.analysis import backend_3d

        name = backend_3d(backend)
        grasps = list(grasps)
        if not grasps:
            return BatchCertification(np.zeros(0, dtype=bool), np.zeros(0), np.zeros(0), np.zeros(0, dtype=int),
                                      np.ones(0), obj.dim, name, [] if certificates else None)
        out = BatchCertification.from_analyses([analyze_grasp(obj, g, backend=backend, basis=basis, mu=mu, tol=tol,
                                                              cone_edges=cone_edges) for g in grasps])
        if not compute_quality:
            out = replace(out, quality=np.full(len(out), np.nan))
        return out if certificates else replace(out, certificates=None)
    be = get_backend(backend)
    name = be.name
    by_hull = bool(getattr(be, "qhull_margin", False))  # the margin of a Qhull facet: numpy screens, then Qhull
    if not by_hull and not getattr(be, "lp_margin", False):  # else the margin LP: simplex bases, batched Clarabel
        raise InputError(f"certify_many supports the backends whose margin is a Qhull facet's or the margin LP's"
                         f" (hull, conic), got {name!r}", field="backend")
    basis = as_basis(basis, obj)
    mu_value = friction_of(obj, mu)
    arrays = _pairs_array(obj, grasps)
    B, d = len(arrays), obj.dim
    out_fc = np.zeros(B, dtype=bool)
    out_q = np.zeros(B)
    out_m = np.zeros(B)
    out_r = np.zeros(B, dtype=int)
    out_s = np.ones(B)
    certs = [None] * B if certificates else None
    tables = [link_wrench_maps(obj, i, basis) for i in range(obj.n_links)] if B else []
    pending: list = []  # (grasp indices, primitives, separating directions): hull margins computed on first read
    by_k: dict = {}
    for b, a in enumerate(arrays):
        by_k.setdefault(a.shape[0], []).append(b)
    for k, members in by_k.items():
        idx = np.array(members)
        pairs = np.stack([arrays[b] for b in members]) if k else np.zeros((idx.size, 0, 2), dtype=np.int64)
        G = gather_contacts(obj, pairs, basis, tables) if k else np.zeros((idx.size, 0, d, 2))
        P = primitive_wrenches(G.reshape(-1, d, 2), mu_value).reshape(idx.size, 2 * k, d)
        out_s[idx] = _row_scale(P)
        s = vt = None
        if margins and not by_hull:
            sep, U = np.zeros(idx.size, dtype=bool), None
        else:
            if by_hull:  # one SVD of the column-normalized primitives: rank, screen and both hull paths
                s, vt = _spectra(P / _column_scales(P)[:, None, :])
            boundary = SCREEN_BOUNDARY * tol.margin if by_hull and (margins or not certificates) else None
            sep, U = _separated(P, boundary, None if s is None else (s, vt))
            j = idx[sep]
            out_fc[j], out_q[j], out_m[j] = False, 0.0 if compute_quality else np.nan, np.nan
            if sep.any():
                ss = s[sep] if s is not None else _singular_values(P[sep] / _column_scales(P[sep])[:, None, :])
                out_r[j] = rank_from_singular_values(ss, tol.rank_rtol)
            mine = (s[sep], vt[sep]) if vt is not None else None
            if margins and not certificates:  # hull: the margins of the grasps proven not FC wait until read
                pending.append((j, P[sep], U[sep], mine))
            elif margins:  # hull with certificates: margins now, the nearest facet's normal as certificate
                out_m[j], found = _outside_hull_margins(P[sep], U[sep], tol, True, mine)
                for b, c in zip(j, found):
                    certs[b] = c
            elif certificates:
                for b, u in zip(j, U[sep]):
                    certs[b] = {"kind": "separating_direction", "direction": u.tolist()}
        rest = ~sep
        if not rest.any():
            continue
        if by_hull:
            fc, Q, m, r, c = _hull_batch(P[rest], tol, certificates,
                                         None if vt is None else (s[rest], vt[rest]))
            if not compute_quality:
                Q = np.full(int(rest.sum()), np.nan)
        else:
            fc, Q, m, r, c = _conic_batch(G[rest], mu_value, tol, certificates, int(chunk), compute_quality,
                                           idx[rest])
        j = idx[rest]
        out_fc[j], out_q[j], out_m[j], out_r[j] = fc, Q, m, r
        if certificates:
            for i, b in enumerate(j):
                certs[b] = c[i]
    later = None
    pending = [group for group in pending if group[0].size]
    if pending:
        def hull_margins(groups=tuple(pending)):
            return np.concatenate([_outside_hull_margins(p, u, tol, False, sv) for _, p, u, sv in groups])

        later = (np.concatenate([group[0] for group in pending]), hull_margins)
    return BatchCertification(out_fc, out_q, out_m, out_r, out_s, d, name, certs, later)


# --------------------------------------------------------------------------
# hull vs conic
# --------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class BackendComparison:
    """Where two certifications of the same grasps agree.

    Attributes
    ----------
    fc_agree : ndarray of bool, shape (B,)
        Same FC verdict (``inscribed``: ``first`` FC implies ``second`` FC), or
        both margins inside the tolerance band (within ``±tol.margin_band`` at
        full rank: too close to call for either backend).
    quality_difference : ndarray, shape (B,)
        ``Q_first − Q_second``.
    quality_agree : ndarray of bool, shape (B,)
        ``|Q_first − Q_second| ≤ BACKEND_Q_RTOL · scale`` (``inscribed``:
        ``Q_first − Q_second ≤ BACKEND_Q_RTOL · scale``); also true when
        both margins are inside the band.
    rule : str
        The rule applied, in words (what ``icr-opt certify --backend both`` prints).
    """

    fc_agree: np.ndarray
    quality_difference: np.ndarray
    quality_agree: np.ndarray
    rule: str = ""

    @property
    def agree(self) -> np.ndarray:
        """Both FC and Q agree, shape (B,)."""
        return self.fc_agree & self.quality_agree


def comparison_rule(inscribed: bool, tol: Tolerances = DEFAULT) -> str:
    """The agreement rule of :func:`compare_certifications`, in words (2D: two-sided; 3D: ``inscribed``)."""
    band = f"unless both margins are within ±{tol.margin_band:g} (too close to call)"
    if inscribed:
        return (f"hull's pyramids lie inside conic's cones: hull FC must imply conic FC and "
                f"Q_hull - Q_conic <= {BACKEND_Q_RTOL:g} x wrench scale, {band}")
    return f"FC verdicts equal and |Q_hull - Q_conic| <= {BACKEND_Q_RTOL:g} x wrench scale, {band}"


def compare_certifications(first: BatchCertification, second: BatchCertification,
                           tol: Tolerances = DEFAULT, inscribed: bool = False) -> BackendComparison:
    """Compare two certifications of the same grasps (e.g. ``hull`` and ``conic``).

    The documented tolerances (``docs/batch.md``): FC verdicts must be equal
    unless both margins are within ``±tol.margin_band`` with full rank (a
    verdict that one backend reaches with a clear margin is never excused by
    the other's doubt); ``Q`` must agree to
    :data:`~icr_opt.tolerance.BACKEND_Q_RTOL` times the grasp's wrench
    scale.

    ``inscribed=True`` (3D objects, where ``first`` is the hull of inscribed
    friction pyramids and ``second`` the exact cones): ``first`` may only be
    weaker — FC of ``first`` implies FC of ``second``, and ``Q_first ≤
    Q_second`` within the same tolerance.  :attr:`BackendComparison.rule`
    states the rule applied.
    """
    if len(first) != len(second):
        raise InputError(f"cannot compare {len(first)} results with {len(second)}")

    def band(c: BatchCertification) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return (c.rank == c.dim) & (np.abs(c.margin) <= tol.margin_band)

    undecided = band(first) & band(second)
    diff = first.quality - second.quality
    slack = BACKEND_Q_RTOL * np.maximum(first.scale, second.scale)
    with np.errstate(invalid="ignore"):
        if inscribed:
            fc_agree = ~first.force_closure | second.force_closure | undecided
            q_agree = (diff <= slack) | undecided
        else:
            fc_agree = (first.force_closure == second.force_closure) | undecided
            q_agree = (np.abs(diff) <= slack) | undecided
    return BackendComparison(fc_agree, diff, q_agree, comparison_rule(inscribed, tol))
