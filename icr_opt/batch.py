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
  each solution is polished to the exact vertex it names (:func:`icr_opt.backends.conic.many._polish`).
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
``λ = t·1 + μ``, ``t = (1 − Σ μ_i)/N`` (:func:`icr_opt.backends.conic.many._margin_lps`).  Its dual
``min v  s.t.  x_i · u ≤ v,  N v − (Σ_i x_i) · u = 1`` has the same optimum;
``u`` separates the origin from the primitives whenever ``t* ≤ 0``.

The numpy screen, the spectra and the batched hull path are in
:mod:`icr_opt.batch_screen` (shared), the batched forms in each backend: :mod:`icr_opt.backends.hull_many`
(Qhull) and :mod:`icr_opt.backends.conic.many` (the margin LPs).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .analysis import analyze_grasp
from .backends import get_backend
from .backends.base import ForceClosureResult as ForceClosureResult
from .batch_screen import SCREEN_DEPTH as SCREEN_DEPTH
from .batch_screen import SCREEN_RELAX as SCREEN_RELAX
from .batch_screen import SCREEN_RIDGE as SCREEN_RIDGE
from .batch_screen import SCREEN_STEPS as SCREEN_STEPS
from .batch_screen import _row_scale
from .errors import InputError
from .errors import SolverError as SolverError
from .grasp import Grasp
from .measures import check_measure
from .model import ArticulatedObject
from .polytope import HullError as HullError
from .tolerance import AGREE_RTOL as AGREE_RTOL
from .tolerance import BACKEND_Q_RTOL, DEFAULT, RECHECK_BAND, Tolerances
from .tolerance import BASIS_GAP as BASIS_GAP
from .tolerance import DUAL_NORM_MAX as DUAL_NORM_MAX
from .tolerance import SCREEN_GAP as SCREEN_GAP
from .tolerance import ZERO_RTOL as ZERO_RTOL
from .wrench import (
    DEFAULT_BASIS,
    WrenchBasis,
    as_basis,
    friction_of,
    link_wrench_maps,
    primitive_wrenches,
    with_torque_length,
)
from .wrench import ContactSet as ContactSet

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
    measure: str = "l1"  # the measure ``quality`` holds (icr_opt.measures)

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
                   int(analyses[0].fc.dim), analyses[0].backend, [a.fc.certificate() for a in analyses],
                   measure=getattr(analyses[0], "measure", "l1"))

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
        if self.measure != "l1":
            out["measure"] = self.measure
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



def certify_many(obj: ArticulatedObject, grasps, *, backend="hull", basis: WrenchBasis = DEFAULT_BASIS,
                 mu: float | None = None, tol: Tolerances = DEFAULT, certificates: bool = False,
                 compute_quality: bool = True, margins: bool = True, chunk: int = DEFAULT_CHUNK,
                 cone_edges: int = 8, torque_length: float | None = None, measure: str = "l1", task=None,
                 torsion=None) -> BatchCertification:
    """Force closure, quality and margin of many grasps on ``obj``.

    Equal, grasp by grasp, to :func:`~icr_opt.analysis.analyze_grasp` with
    the same options (see the module docstring for how the work is shared).

    Parameters
    ----------
    obj : ArticulatedObject
    grasps : sequence of Grasp or of lists of ``(link, index)`` pairs, or ndarray of int, shape (B, k, 2)
        Grasps may have different numbers of contacts.
    backend : a registered backend's name (``"hull"``, ``"conic"``, ...) or a Backend object
        (:class:`~icr_opt.backends.base.Backend`).  One with the batched method ``certify_many``
        (``hull``, ``conic``) is batched as the module docstring says; any other goes grasp by grasp
        through :func:`~icr_opt.analysis.analyze_grasp` (the same columns).  3D objects: :mod:`icr_opt.batch3d`
        (gathered and screened in numpy, the rest through the backend as ``analyze_grasp``; soft fingers
        and measures other than ``l1`` grasp by grasp).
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
        for ``analyze_grasp``).
    measure, task, torsion
        As for ``analyze_grasp``: ``quality`` holds the measure (``l1``, the
        default, is batched; another measure, or soft fingers, goes grasp by
        grasp through ``analyze_grasp``).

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
    measure = check_measure(measure)
    three_d = getattr(obj, "space_dim", 2) == 3  # the batched forms are written for contour objects
    be = get_backend(backend)
    name = be.name
    many = getattr(be, "certify_many", None)  # the backend's batched form (optional: Backend protocol)
    batched = many is not None and not three_d and measure == "l1" and torsion is None  # else grasp by grasp
    if three_d and measure == "l1" and torsion is None and getattr(obj, "torsion", None) is None:  # point contacts
        from .batch3d import certify_mesh_grasps  # on a mesh: gathered and screened in numpy (soft fingers: below)

        grasps = list(grasps)
        got = certify_mesh_grasps(obj, grasps, be, basis=basis, mu=mu, tol=tol, certificates=certificates,
                                  cone_edges=cone_edges)
        if got is not None:  # None: a grasp file's soft fingers (grasp by grasp, below)
            q3 = got["quality"] if compute_quality else np.full(len(got["quality"]), np.nan)
            return BatchCertification(got["force_closure"], q3, got["margin"], got["rank"], got["scale"], obj.dim,
                                      name, got["certificates"], got["pending"] if margins else None)
    if not batched:  # 3D soft fingers, other measures, backends with the single-grasp methods only
        # (a 2D grasp's contacts are checked here first, with the batched path's field names)
        grasps = list(grasps) if three_d else [[tuple(p) for p in a.tolist()] for a in _pairs_array(obj, grasps)]
        if not grasps:
            return BatchCertification(np.zeros(0, dtype=bool), np.zeros(0), np.zeros(0), np.zeros(0, dtype=int),
                                      np.ones(0), obj.dim, name, [] if certificates else None, measure=measure)
        out = BatchCertification.from_analyses([analyze_grasp(obj, g, backend=backend, basis=basis, mu=mu, tol=tol,
                                                              cone_edges=cone_edges, measure=measure, task=task,
                                                              torsion=torsion) for g in grasps])
        if not compute_quality:
            out = replace(out, quality=np.full(len(out), np.nan))
        return out if certificates else replace(out, certificates=None)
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
    pending: list = []  # (grasp indices, compute): margins computed on first read
    by_k: dict = {}
    for b, a in enumerate(arrays):
        by_k.setdefault(a.shape[0], []).append(b)
    for k, members in by_k.items():
        idx = np.array(members)
        pairs = np.stack([arrays[b] for b in members]) if k else np.zeros((idx.size, 0, 2), dtype=np.int64)
        G = gather_contacts(obj, pairs, basis, tables) if k else np.zeros((idx.size, 0, d, 2))
        P = primitive_wrenches(G.reshape(-1, d, 2), mu_value).reshape(idx.size, 2 * k, d)
        out_s[idx] = _row_scale(P)
        ans = many(G, P, mu_value, tol, certificates=certificates, compute_quality=compute_quality,
                   margins=margins, chunk=int(chunk), where=idx)
        out_fc[idx], out_q[idx], out_m[idx], out_r[idx] = ans.fc, ans.quality, ans.margin, ans.rank
        if certificates:
            for i, b in enumerate(idx):
                certs[b] = ans.certificates[i]
        if ans.later is not None and len(ans.later[0]):
            pending.append((idx[ans.later[0]], ans.later[1]))
    later = None
    if pending:
        def pending_margins(groups=tuple(pending)):
            return np.concatenate([compute() for _, compute in groups])

        later = (np.concatenate([rows for rows, _ in pending]), pending_margins)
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
