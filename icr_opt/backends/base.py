"""The backend protocol and the result types shared by every backend.

A backend is an object satisfying :class:`Backend`: a name, capability
flags, and four questions about a grasp's contact set (facets, force
closure, quality, which friction cones hit which search zones).  The
registry (:func:`icr_opt.backends.get_backend`) hands out such objects;
analysis, the grasp search and the ICR growth only talk to this interface.

Sign convention for facets (used everywhere in the project): a facet is the
hyperplane ``{w : a · w = h}`` with unit outward normal ``a`` and offset
``h``; the hull lies in ``a · w ≤ h``.  When the origin is inside, ``h`` is
the distance from the origin to the hyperplane, so ``Q = min_k h_k``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple, Protocol, Sequence, runtime_checkable

import numpy as np

from ..tolerance import DEFAULT, Tolerances, margin_coordinates, plane_margins

if TYPE_CHECKING:  # pragma: no cover
    from ..wrench import ContactSet

__all__ = ["Backend", "Facets", "ForceClosureResult", "QualityResult", "array_or_none", "facet_margins"]


def array_or_none(a):
    """JSON helper: list for arrays, None stays None."""
    return None if a is None else np.asarray(a).tolist()


@dataclass(frozen=True, eq=False)
class Facets:
    """Facets of the convex hull of ``N`` points in ``R^d``.

    Attributes
    ----------
    normals : ndarray, shape (F, d)
        Unit outward normals ``a_k``; distinct hyperplanes (coplanar pieces of
        a triangulation are merged).
    offsets : ndarray, shape (F,)
        ``h_k``; the hull is ``{w : normals @ w ≤ offsets}``.
    incidence : ndarray of bool, shape (F, N)
        ``incidence[k, j]``: point ``j`` lies on facet ``k`` (within
        ``Tolerances.incidence · scale``).
    vertices : ndarray of int, shape (V,)
        Indices of the points that are hull vertices, sorted.
    margins : ndarray, shape (F,), optional
        Each facet's dimensionless margin (:func:`facet_margins`) when the
        backend had it at hand; None means "compute it from the points".
    rank : int, optional
        The points' numerical rank (:func:`icr_opt.tolerance.numerical_rank`
        of the column-normalized points) when the backend had it at hand.
    transform : ndarray, shape (d, d), optional
        The map ``T`` to the margin coordinates ``points @ T``
        (:func:`icr_opt.tolerance.margin_coordinates`) when the backend
        computed the hull there.
    """

    normals: np.ndarray
    offsets: np.ndarray
    incidence: np.ndarray
    vertices: np.ndarray
    margins: np.ndarray | None = None
    rank: int | None = None
    transform: np.ndarray | None = None

    @classmethod
    def empty(cls, n_points: int, d: int) -> "Facets":
        """No facets (degenerate hull) for ``n_points`` points in ``R^d``."""
        return cls(np.zeros((0, d)), np.zeros(0), np.zeros((0, n_points), dtype=bool), np.zeros(0, dtype=int))

    @property
    def n_facets(self) -> int:
        return int(self.normals.shape[0])

    def nearest(self) -> int:
        """Index of the facet nearest the origin (smallest offset)."""
        return int(np.argmin(self.offsets))

    def to_dict(self) -> dict:
        return {
            "normals": self.normals.tolist(),
            "offsets": self.offsets.tolist(),
            "vertices": self.vertices.tolist(),
            "incidence": [np.flatnonzero(r).tolist() for r in self.incidence],
        }


@dataclass(frozen=True, eq=False)
class ForceClosureResult:
    """Answer to "is this grasp force closure?" with its evidence.

    Attributes
    ----------
    force_closure : bool
        Full rank and ``margin > tol.margin``.
    margin : float
        Dimensionless margin (see :mod:`icr_opt.tolerance`): signed nearest
        facet distance / scale for ``hull``, the LP's ``t*`` for ``conic``.
    rank, dim : int
        Rank of the primitive wrenches and the wrench-space dimension.
    backend : str
    multipliers : ndarray, shape (N,), optional
        ``λ > 0`` with ``Σ λ_i w_i = 0`` (a proof of FC together with full rank).
    direction : ndarray, shape (d,), optional
        ``u ≠ 0`` with ``u · w_i ≤ 0`` for all i (a proof of not FC); for a
        grasp judged not FC only because its margin is below ``tol.margin``,
        ``u · w_i`` may reach that small positive margin.
    tolerances : Tolerances
    timings : dict
        Seconds spent, by phase (e.g. ``compile``, ``solve``, ``total``).
    """

    force_closure: bool
    margin: float
    rank: int
    dim: int
    backend: str
    multipliers: np.ndarray | None = None
    direction: np.ndarray | None = None
    tolerances: Tolerances = field(default=DEFAULT)
    timings: dict = field(default_factory=dict)

    @property
    def undecided(self) -> bool:
        """Margin within ``±tol.margin_band``: too close to call."""
        return self.rank == self.dim and abs(self.margin) <= self.tolerances.margin_band

    def certificate(self) -> dict:
        """The JSON form of the evidence: ``{"kind": "multipliers", "multipliers": [...]}`` proving FC,
        ``{"kind": "separating_direction", "direction": [...]}`` proving the opposite, or ``{"kind": "none"}``."""
        if self.force_closure and self.multipliers is not None:
            return {"kind": "multipliers", "multipliers": self.multipliers.tolist()}
        if self.direction is not None:
            return {"kind": "separating_direction", "direction": self.direction.tolist()}
        return {"kind": "none"}

    def to_dict(self) -> dict:
        return {
            "force_closure": bool(self.force_closure),
            "margin": float(self.margin) if np.isfinite(self.margin) else None,
            "rank": int(self.rank),
            "dim": int(self.dim),
            "backend": self.backend,
            "multipliers": array_or_none(self.multipliers),
            "direction": array_or_none(self.direction),
            "timings": dict(self.timings),
        }


@dataclass(frozen=True, eq=False)
class QualityResult:
    """The quality ``Q`` (distance from the origin to the nearest facet).

    Attributes
    ----------
    quality : float
        Best estimate of Q; 0 when not force closure.
    lower, upper : float
        Proven bounds ``lower ≤ Q ≤ upper`` (equal for ``hull`` on FC grasps;
        for a grasp that is not FC, ``upper`` is the offset of the reported
        hyperplane when positive).
    normal : ndarray, shape (d,), optional
        Unit normal ``a`` of the supporting hyperplane attaining ``upper``:
        every primitive wrench has ``a · w ≤ upper``.
    offset : float
        ``h`` of that hyperplane (== ``upper``).
    force_closure : bool
    backend : str
    iterations : int
        Backend-specific work count (support queries for ``conic``).
    timings : dict
        Seconds spent, by phase.
    """

    quality: float
    lower: float
    upper: float
    normal: np.ndarray | None
    offset: float
    force_closure: bool
    backend: str
    iterations: int = 0
    timings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "quality": float(self.quality),
            "lower": float(self.lower),
            "upper": float(self.upper),
            "normal": array_or_none(self.normal),
            "offset": float(self.offset),
            "force_closure": bool(self.force_closure),
            "backend": self.backend,
            "iterations": int(self.iterations),
            "timings": dict(self.timings),
        }


class ManyAnswer(NamedTuple):
    """What a backend's batched :meth:`Backend.certify_many` returns for ``B`` grasps of one size.

    ``fc`` (B,) bool, ``quality`` (B,) (NaN where not asked), ``margin`` (B,)
    (NaN where computed later or not asked), ``rank`` (B,) int,
    ``certificates`` a list of B JSON certificates or None, and ``later``:
    None, or ``(rows, compute)`` where ``compute()`` returns the margins of
    the grasps ``rows`` (indices into the B), computed on first read.
    """

    fc: np.ndarray
    quality: np.ndarray
    margin: np.ndarray
    rank: np.ndarray
    certificates: list | None
    later: tuple | None = None


def facet_margins(points: np.ndarray, F: Facets) -> np.ndarray:
    """Dimensionless signed margin of each facet of ``points`` ``(N, d)``, shape (F,).

    The origin's distance to the facet hyperplane in the margin coordinates
    of :func:`icr_opt.tolerance.margin_coordinates` (column-normalized, then
    whitened at full rank), divided by the points' scale there; negative when
    the origin is outside.  The ``hull`` backend decides force closure on the
    smallest of them; the grasp search calls a facet *critical* when its
    margin is at most ``tol.margin``.
    """
    T, _ = margin_coordinates(points)
    return plane_margins(F.normals, F.offsets, points, T)


class ModuleForwarding:
    """Mixin for backend objects: attributes they lack are read from their module.

    Callers written against the module-style interface (``backend.fc_margin``,
    ``backend.linear_rank``, ...) keep working on the registry's objects.
    Subclasses set ``_module`` to their module's ``__name__``.
    """

    _module: str

    def __getattr__(self, attr):
        try:
            return getattr(sys.modules[self._module], attr)
        except AttributeError:
            raise AttributeError(attr) from None


@runtime_checkable
class Backend(Protocol):
    """What every backend offers (one small interface, capability flags).

    Attributes
    ----------
    name : str
        Registry name (``"hull"``, ``"conic"``; ``"both"`` is taken: the CLI's option of the two side by side).
    requirement : str
        pip requirement(s) that provide its dependencies (install hint).
    certificates : bool
        Force-closure answers carry a certificate (multipliers ``λ`` proving
        FC, or a separating direction proving the opposite).
    exact_circular : bool
        Can decide exact circular friction cones (SOCP), not only their
        polyhedral (edge) model.
    cheap_facets : bool
        :meth:`facets` lists every facet at the cost of one hull
        computation, so callers may ask for them on every grasp (analysis
        reports them); otherwise facets are an expensive enumeration that
        callers ask for only when an algorithm needs them (zones, search).
    numerical_solver : bool
        Answers (cone-rule decisions, Q) come from a numerical solver, so the
        slacks of tests on them include the solver's accuracy
        (:func:`icr_opt.tolerance.zone_slack` with ``solver=True``).

    Methods
    -------
    facets(cs, tol) -> Facets
        Facets of ``CH(cs.points)`` (sign convention above).
    force_closure(cs, tol, F=None) -> ForceClosureResult
        ``F``: facets already computed for ``cs`` (a backend may ignore it).
    is_force_closure(cs, tol, F=None) -> bool
        The verdict of :meth:`force_closure` alone, skipping the evidence
        (rank, certificate) the verdict does not need; the grasp search's
        inner test.
    quality(cs, tol, F=None, fc=None) -> QualityResult
        ``fc``: the force-closure answer already computed for ``cs``, so that
        FC is decided once per grasp.
    cone_zone_hits(G, mu, zones, threshold, scale, tol, primitives=None) -> ndarray of bool, shape (m, Z)
        For candidate points with force maps ``G`` ``(m, d, 2)`` and friction
        ``mu``: does point ``j``'s friction cone (unit normal force) contain a
        wrench ``w`` with ``A_z w ≥ threshold − slack`` for zone ``z`` (rows
        ``A_z`` ``(r_z, d)``)?  ``scale`` is the grasp's wrench scale, which
        the slack is relative to; ``primitives`` ``(m, 2, d)`` may pass the
        points' primitive wrenches when the caller has them.

    Those members are **required**: they are all a new backend must
    implement (one module, plus one registry line:
    :func:`icr_opt.backends.register_backend` or an entry of
    :data:`icr_opt.backends.BACKENDS`).  Analysis, ``certify_many``, the grasp
    search, the ICRs, the jobs and the CLI's ``--backend`` then accept it.

    **Optional** members (callers test with ``getattr``; each has a generic
    fallback through the required methods, with the same answers, only slower):

    cone_link_masks(links, threshold, scale, tol) -> list of ndarray of bool, each (contacts, m)
        :meth:`cone_zone_hits` of all contacts of several links at once;
        ``links`` holds ``(flat_t, zone_sets)`` per link, the link's
        primitives as columns ``flat_t`` ``(d, 2m)`` and its contacts' zones
        (``hull``: one product per link; ``conic``: the LPs of all links batched).
        Absent: the ICR growth calls :meth:`cone_zone_hits` once per contact.
    subset_qualities(W, subsets, tol, F)
        An estimate of ``Q`` of each row subset of ``W`` (``hull``; see
        ``icr_opt.icr.redundant_contacts``).  Absent: the contacts the hull
        alone leaves open get the plain test, :meth:`quality` of the grasp
        without them.
    measures : tuple of str, and measure(cs, measure, tol, *, fc, task=None, F=None, rel_gap=...) -> MeasureResult
        The quality measures the backend offers besides ``l1``
        (:mod:`icr_opt.measures`: ``linf``, ``volume``, ``task``) and the
        method computing one of them for ``cs`` (``fc``: its force-closure
        answer; ``F``: its facets when known).  Absent: ``l1`` only.
    certify_many(G, P, mu, tol, *, certificates, compute_quality, margins, chunk, where) -> ManyAnswer
        The batched form of ``force_closure`` + ``quality`` for ``B`` grasps
        with ``k`` contacts each: force maps ``G`` ``(B, k, d, 2)``, their
        primitive wrenches ``P`` ``(B, 2k, d)``, friction ``mu``; ``where``
        the grasps' indices in the caller's list (to name one in an error).
        Returns :class:`ManyAnswer`, the same numbers as the single-grasp
        methods grasp by grasp (``hull``: numpy screens plus one Qhull per
        grasp, :mod:`icr_opt.backends.hull_many`; ``conic``: numpy simplex
        bases plus block-diagonal Clarabel LPs, :mod:`icr_opt.backends.conic.many`).
        Absent: :func:`icr_opt.batch.certify_many` goes grasp by grasp through
        :func:`icr_opt.analysis.analyze_grasp` (the same columns), as it does for
        other quality measures and soft fingers (3D point contacts:
        :mod:`icr_opt.batch3d`, through the single-grasp methods).

    ``tests/brute_backend.py`` is a backend with the required members only.
    """

    name: str
    requirement: str
    certificates: bool
    exact_circular: bool
    cheap_facets: bool
    numerical_solver: bool

    def facets(self, cs: "ContactSet", tol: Tolerances = DEFAULT) -> Facets: ...

    def force_closure(self, cs: "ContactSet", tol: Tolerances = DEFAULT,
                      F: Facets | None = None) -> ForceClosureResult: ...

    def is_force_closure(self, cs: "ContactSet", tol: Tolerances = DEFAULT, F: Facets | None = None) -> bool: ...

    def quality(self, cs: "ContactSet", tol: Tolerances = DEFAULT, F: Facets | None = None,
                fc: ForceClosureResult | None = None) -> QualityResult: ...

    def cone_zone_hits(self, G: np.ndarray, mu, zones: Sequence[np.ndarray], threshold: float, scale: float,
                       tol: Tolerances = DEFAULT, primitives: np.ndarray | None = None) -> np.ndarray: ...
