"""Independent contact regions (docs/concepts.md §6–7, paper Algorithm 2).

From an FC grasp with quality ``Q_0`` and threshold ``q = fraction · Q_0``:

* every primitive wrench ``v`` that is a vertex of ``CH(W_c)`` gets the
  search zone ``S_v = {w : a_k · w ≥ q for every facet k incident to v}``;
* a boundary point of a contact's link *qualifies* under the chosen rule:

  - ``primitive``: each zone of the contact holds one of the point's two
    primitive wrenches;
  - ``cone``: each zone holds some wrench of the point's friction cone
    (a convex combination of its primitives);
  - ``paper``: one primitive lies in the intersection of all the contact's
    zones (the paper's literal wording; the most conservative; when even the
    contact's own point fails, its region is empty);

* the region of a contact is the run of *reachable* qualifying points along
  its closed contour that contains the contact (what Algorithm 2's flood
  fill finds), so it never crosses a stretch buried inside another link.

Any grasp with one point from each region is FC with quality ≥ q
(``verify_icrs`` re-tests that).  Containment: ``paper ⊆ primitive ⊆ cone``.

The zones come from the facets of the initial grasp's hull given by the
chosen backend (Qhull for ``hull``, Qhull-free enumeration for ``conic``);
the ``cone`` rule is decided by a closed form with ``hull`` and by batched
Clarabel LPs with ``conic``.  Points are tested in vectorized batches on
windows that grow geometrically around the contact (:func:`grow_run`), so
the work follows the region's size; :func:`compute_icrs_naive` is a
deliberately per-point reference.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from .analysis import as_grasp
from .backends import get_backend
from .backends.base import Facets
from .cone_rule import contact_masks
from .errors import IcrError, InputError, NotForceClosure
from .grasp import Grasp, check_reachable
from .model import ArticulatedObject, positive_number
from .tolerance import DEFAULT, Tolerances, check_zone_slack, wrench_scale, zone_slack
from .tolerance import RESULT_RTOL as RESULT_RTOL  # re-exported: result files are checked against it (io, three_d)
from .wrench import (
    PAPER_BASIS,
    ContactSet,
    WrenchBasis,
    as_basis,
    contact_set,
    friction_of,
    link_primitive_wrenches,
    link_wrench_maps,
    with_torque_length,
)

__all__ = [
    "RULES",
    "Region",
    "make_region",
    "IcrResult",
    "VerifyResult",
    "search_zones",
    "qualifying_points",
    "primitive_zone_masks",
    "cyclic_run",
    "grow_run",
    "compute_icrs",
    "compute_icrs_naive",
    "redundant_contacts",
    "redundant_contacts_plain",
    "redundancy_refuted",
    "verify_icrs",
    "icr_result_from_dict",
    "zone_test_slack",
    "MAX_VERIFY_SAMPLES",
]

RULES = ("primitive", "cone", "paper")

#: Links with fewer boundary samples than this are tested all at once; larger
#: ones on windows that grow around the contact (:func:`grow_run`).  A performance switch: no effect on answers.
WHOLE_LINK_BELOW = 1000

#: Largest number of random grasps :func:`verify_icrs` draws (and of end-point grasps it tests).
MAX_VERIFY_SAMPLES = 1_000_000


@dataclass(frozen=True, eq=False)
class Region:
    """The independent contact region of one contact.

    Attributes
    ----------
    link : int
    contact_index : int
        Boundary index of the grasp's contact.
    indices : ndarray of int
        Sorted boundary indices in the region (empty only for rule ``paper``
        when the contact itself fails).
    start, stop : int
        First and last index of the run in contour order (the run may wrap
        past index 0); ``-1`` when empty.
    link_size : int
        Number of boundary samples on the link.
    arc_length : float
        Length of the contour from ``start`` to ``stop`` along the run (the
        perimeter when the region is the whole contour, 0 for one sample).
    end_points : ndarray, shape (e, 2)
        Coordinates of the samples ``ends`` (``e`` = 0, 1 or 2).
    redundant : bool or None
        True when the grasp without this contact is still force closure with
        quality ≥ the threshold ``q`` (that finger may be lifted), False when
        it is not; None when it was not checked (``compute_icrs`` without
        ``redundant=True``).
    """

    link: int
    contact_index: int
    indices: np.ndarray
    start: int
    stop: int
    link_size: int
    arc_length: float = 0.0
    end_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    redundant: bool | None = None

    def __repr__(self) -> str:
        span = f"{self.start}..{self.stop}" if self.size else "empty"
        return (f"Region(link={self.link}, contact_index={self.contact_index}, {self.size} samples {span},"
                f" arc_length={self.arc_length:.4g}{', redundant' if self.redundant else ''})")

    @property
    def size(self) -> int:
        """Number of samples in the region."""
        return int(self.indices.size)

    @property
    def ends(self) -> tuple:
        """The run's two end points (one if the run has one point, none if empty)."""
        if self.size == 0:
            return ()
        return (self.start,) if self.start == self.stop else (self.start, self.stop)

    def contains(self, index: int) -> bool:
        i = np.searchsorted(self.indices, index)
        return bool(i < self.indices.size and self.indices[i] == index)

    def to_dict(self) -> dict:
        """JSON form: the sorted ``indices``, the run's ``start``/``stop``, ``size``, ``arc_length``,
        ``end_points`` (``[[x, y], …]``) and ``redundant`` (:func:`icr_opt.io.region_to_dict`)."""
        from .io import region_to_dict

        return region_to_dict(self)


def make_region(obj: ArticulatedObject, link: int, contact_index: int, indices: np.ndarray, start: int,
                stop: int, redundant: bool | None = None) -> Region:
    """A :class:`Region` with its arc length and end-point coordinates measured on ``obj``.

    Returns
    -------
    Region
    """
    pts = obj.links[link].points
    m = pts.shape[0]
    size = int(np.asarray(indices).size)
    if size == 0:
        arc, ends = 0.0, np.zeros((0, 2))
    else:
        seg = _segment_lengths(obj, link)
        if size == m:
            arc = float(seg.sum())
        elif start + size <= m:  # no wrap: the same segments, summed in the same order
            arc = float(np.add.reduce(seg[start:start + size - 1]))
        else:
            arc = float(seg[(start + np.arange(size - 1)) % m].sum())
        ends = pts.take([start] if start == stop else [start, stop], axis=0)
    return Region(int(link), int(contact_index), np.asarray(indices, dtype=int), int(start), int(stop), m, arc, ends,
                  None if redundant is None else bool(redundant))


def _segment_lengths(obj: ArticulatedObject, link: int) -> np.ndarray:
    """Length of each contour segment ``j → j+1`` (cyclic) of ``link``, shape (m,); cached on the object."""
    cache = getattr(obj, "_cache", None)
    key = ("segment_lengths", int(link))
    seg = cache.get(key) if cache is not None else None
    if seg is None:
        pts = obj.links[link].points
        seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
        seg.setflags(write=False)
        if cache is not None:
            cache[key] = seg
    return seg


def _link_primitives_t(obj: ArticulatedObject, link: int, basis: WrenchBasis, mu: float) -> np.ndarray:
    """:func:`~icr_opt.wrench.link_primitive_wrenches` of ``link`` as one C-contiguous ``(d, 2m)`` array (column
    ``2j + e`` is primitive ``e`` of sample ``j``), the layout of the zone tests' product; cached on the object."""
    cache = getattr(obj, "_cache", None)
    key = ("primitives_t", int(link), basis, float(mu))
    arr = cache.get(key) if cache is not None else None
    if arr is None:
        prims = link_primitive_wrenches(obj, link, basis, mu)
        arr = np.ascontiguousarray(prims.reshape(-1, prims.shape[-1]).T)
        arr.setflags(write=False)
        if cache is not None:
            cache[key] = arr
    return arr


@dataclass(frozen=True, eq=False)
class IcrResult:
    """Independent contact regions of one FC grasp.

    Attributes
    ----------
    grasp : Grasp
    regions : tuple of Region
        One per contact, in grasp order.
    quality : float
        ``Q_0`` of the grasp.
    quality_threshold : float
        ``q``: every grasp drawn from the regions has Q ≥ q.  Either
        ``fraction · Q_0`` or the absolute ``min_quality``.
    fraction : float
        ``q / Q_0``.
    rule, backend : str
    basis : WrenchBasis
    mu : float
        Friction used.
    n_zones : list of int
        Search zones per contact.
    timings : dict
        Seconds: ``zones`` (hull + zones), ``regions`` (qualification and
        runs), ``total``.
    min_quality : float or None
        The absolute threshold asked for, when ``q`` was set that way.
    """

    grasp: Grasp
    regions: tuple
    quality: float
    quality_threshold: float
    fraction: float
    rule: str
    backend: str
    basis: WrenchBasis
    mu: float
    n_zones: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    min_quality: float | None = None

    def __repr__(self) -> str:
        sizes = ", ".join(str(r.size) for r in self.regions)
        return (f"IcrResult(Q0={self.quality:.4g}, q={self.quality_threshold:.4g}, rule={self.rule!r},"
                f" backend={self.backend!r}, region sizes [{sizes}])")

    @property
    def sizes(self) -> list:
        """Number of samples of each region, in grasp order."""
        return [r.size for r in self.regions]

    @property
    def arc_lengths(self) -> list:
        """Arc length of each region, in grasp order."""
        return [float(r.arc_length) for r in self.regions]

    def to_dict(self, obj: ArticulatedObject | None = None) -> dict:
        """JSON form (``icr-opt solve --out``; :func:`icr_opt.io.icr_result_to_dict`, read back by
        :func:`icr_opt.io.icr_result_from_dict`)."""
        from .io import icr_result_to_dict

        return icr_result_to_dict(self, obj)

    def to_json(self, obj: ArticulatedObject | None = None) -> str:
        """:meth:`to_dict` as JSON text (``icr-opt verify`` reads it back)."""
        from .io import dumps

        return dumps(self.to_dict(obj))

    def csv_rows(self, obj: ArticulatedObject) -> list:
        """One row per region sample: ``(contact, link, index, x, y, nx, ny)``, regions in grasp order.

        Returns
        -------
        list of tuple
            Samples of each region in contour order from ``start``.
        """
        rows = []
        for c, r in enumerate(self.regions):
            L = obj.links[r.link]
            order = (r.start + np.arange(r.size)) % r.link_size if r.size else np.zeros(0, dtype=int)
            for j in order.tolist():
                rows.append((c, r.link, j, *L.points[j].tolist(), *L.normals[j].tolist()))
        return rows


def search_zones(F: Facets, k: int) -> list:
    """Zones per contact: ``zones[c]`` is a list of ``(r, d)`` arrays of facet normals.

    One zone per primitive wrench of contact ``c`` (rows ``2c``, ``2c+1`` of
    the points) that is a hull vertex; its rows are the unit normals of the
    facets incident to that vertex (in facet order).  The arrays are read-only
    slices of one array holding every zone's rows, zone after zone.
    """
    N = F.incidence.shape[1]
    is_vertex = np.zeros(N, dtype=bool)
    is_vertex[F.vertices] = True
    ps = np.flatnonzero(is_vertex[:2 * k])
    at = F.incidence.T[ps]                      # (V, F): the facets at each vertex
    _, f = np.nonzero(at)                       # facet indices, vertex after vertex
    rows = F.normals[f]
    rows.setflags(write=False)
    zones = [[] for _ in range(k)]
    end = 0
    for p, n in zip(ps.tolist(), np.add.reduce(at, axis=1).tolist()):
        if n:
            zones[p // 2].append(rows[end:end + n])
            end += n
    return zones


def qualifying_points(prims: np.ndarray, zones: list, q: float, scale: float, rule: str, backend: str = "hull",
                      G: np.ndarray | None = None, mu: float | None = None, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Which boundary points qualify for one contact.

    Parameters
    ----------
    prims : ndarray, shape (m, 2, d)
        Primitive wrenches of the link's boundary points.
    zones : list of ndarray (r, d)
        The contact's search zones (facet normals).
    q : float
        Quality threshold: ``w`` is in a zone when ``A w ≥ q - slack``
        (slack from :func:`icr_opt.tolerance.zone_slack` at ``scale``).
    scale : float
        Wrench scale of the grasp.
    rule : ``"primitive"``, ``"cone"`` or ``"paper"``
    backend : backend name or :class:`~icr_opt.backends.base.Backend`
        Decides the ``cone`` rule (:meth:`~icr_opt.backends.base.Backend.cone_zone_hits`).
    G, mu : force maps ``(m, d, 2)`` and friction, needed by the ``cone`` rule.

    Returns
    -------
    ndarray of bool, shape (m,)
    """
    m = prims.shape[0]
    if not zones:
        return np.ones(m, dtype=bool)
    threshold = q - zone_test_slack(scale, rule, "hull", tol)
    flat = prims.reshape(-1, prims.shape[-1])  # (2m, d): one 2-D product instead of m small ones
    if rule == "primitive":
        return primitive_zone_masks(prims, [zones], threshold)[:, 0]
    if rule == "paper":
        inside = np.logical_and.reduce(np.concatenate(zones, axis=0) @ flat.T >= threshold, axis=0)  # (2m,)
        return np.logical_or.reduce(inside.reshape(m, -1), axis=1)
    if rule == "cone":
        return np.all(get_backend(backend).cone_zone_hits(G, mu, zones, q, scale, tol, primitives=prims), axis=1)
    raise InputError(f"unknown rule {rule!r} (choose one of {', '.join(RULES)})", field="rule")


def primitive_zone_masks(prims: np.ndarray, zone_sets: list, threshold: float) -> np.ndarray:
    """Rule ``primitive`` for several contacts of one link at once: which points qualify for each.

    Parameters
    ----------
    prims : ndarray, shape (m, 2, d)
        Primitive wrenches of the link's boundary points.
    zone_sets : list of list of ndarray (r, d)
        The search zones of each contact (as :func:`search_zones`).
    threshold : float
        ``w`` is in a zone ``A`` when ``A w ≥ threshold`` (``q`` minus the slack).

    Returns
    -------
    ndarray of bool, shape (m, len(zone_sets))
        Column ``j`` equals :func:`qualifying_points` of contact ``j`` (one
        product of all points with every zone's normals instead of one per zone).
    """
    return _zone_masks(prims.reshape(-1, prims.shape[-1]).T, zone_sets, threshold).T


def _zone_masks(flat_t: np.ndarray, zone_sets: list, threshold: float) -> np.ndarray:
    """:func:`primitive_zone_masks` of the primitives ``flat_t`` ``(d, 2m)`` (column ``2j + e``); shape (len(zone_sets), m).

    Returned contact by contact, each contact's mask contiguous.
    """
    m = flat_t.shape[1] // 2
    rows = [A for zones in zone_sets for A in zones]
    if not rows:
        return np.ones((len(zone_sets), m), dtype=bool)
    # (R, 2m): every zone row against every primitive (zone rows first: the reductions below run along
    # contiguous rows of one block per zone)
    inside = np.concatenate(rows) @ flat_t >= threshold
    every = np.logical_and.reduce
    in_zone = np.empty((len(rows), 2 * m), dtype=bool)  # (Z, 2m): the primitive is in the zone
    start = 0
    for z, A in enumerate(rows):
        every(inside[start:start + A.shape[0]], axis=0, out=in_zone[z])
        start += A.shape[0]
    hit = in_zone[:, 0::2] | in_zone[:, 1::2]  # (Z, m): one of the point's two primitives is in the zone
    return contact_masks(hit, [len(zones) for zones in zone_sets])


def zone_test_slack(scale: float, rule: str, backend: str, tol: Tolerances = DEFAULT) -> float:
    """Absolute slack of the zone tests of ``rule`` decided by ``backend``, for a grasp of wrench ``scale``.

    :func:`~icr_opt.tolerance.zone_slack` for every rule and backend: the
    tests are exact numpy tests (rules ``primitive`` and ``paper``, ``cone``
    by the closed form of ``hull``), or, for the cone rule decided by Clarabel
    LPs (``conic``), exact margins of the wrenches the LPs found, which never
    exceed the true margins (:func:`icr_opt.backends.conic.cone_zone_margins`).
    """
    return zone_slack(scale, tol, solver=(rule == "cone" and get_backend(backend).numerical_solver))


def cyclic_run(mask: np.ndarray, start: int) -> tuple:
    """The run of True values of a closed contour's ``mask`` containing ``start``.

    Returns ``(sorted indices, first, last)`` with ``first``/``last`` in
    contour order (``-1, -1`` when ``mask[start]`` is False).
    """
    m = mask.size
    if not mask[start]:
        return np.zeros(0, dtype=int), -1, -1
    # nxt: the first failing index after start, prv: the last one before it (both unwrapped); argmin of a bool
    # array is its first False, or 0 when there is none (index 0 of each view below is True: mask[start])
    ahead = int(mask[start:].argmin())
    if ahead:
        nxt = start + ahead
    else:
        wrapped = int(mask[:start].argmin()) if start else 0
        if not start or mask[wrapped]:
            return np.arange(m), (start + 1) % m, start  # whole contour; ends are arbitrary neighbours
        nxt = wrapped + m
    behind = int(mask[start::-1].argmin())
    prv = start - behind if behind else -1 - int(mask[:start:-1].argmin())  # a failing index exists: nxt
    if prv < -1:  # the run wraps past index 0 from below
        idx = np.concatenate([np.arange(nxt), np.arange(prv + 1 + m, m)])
    elif nxt > m:  # ... or from above
        idx = np.concatenate([np.arange(nxt - m), np.arange(prv + 1, m)])
    else:
        idx = np.arange(prv + 1, nxt)
    return idx, (prv + 1) % m, (nxt - 1) % m


def grow_run(qualify, start: int, m: int, window: int = 32) -> tuple:
    """:func:`cyclic_run` of a closed contour of ``m`` points without testing all of them.

    ``qualify(js)`` maps an int array of indices to a bool array.  It is
    called on windows ``start ± w`` with ``w`` growing ×4 until both ends of
    the run are inside the window (or the window covers the contour), so the
    work is proportional to the region's size, each call vectorized.
    """
    w = int(window)
    while True:
        if 2 * w + 1 >= m:
            return cyclic_run(np.asarray(qualify(np.arange(m)), dtype=bool), start)
        ok = np.asarray(qualify((start + np.arange(-w, w + 1)) % m), dtype=bool)
        if not ok[w]:
            return np.zeros(0, dtype=int), -1, -1
        fwd, bwd = ok[w:], ok[w::-1]
        if not fwd.all() and not bwd.all():
            a, b = int(np.argmin(fwd)), int(np.argmin(bwd))  # first failing offsets ahead / behind
            run = (start + np.arange(-(b - 1), a)) % m
            return np.sort(run), int(run[0]), int(run[-1])
        w *= 4


def _setup(obj, grasp, fraction, rule, backend, basis, mu, tol, min_quality=None):
    if rule not in RULES:
        raise InputError(f"unknown rule {rule!r} (choose one of {', '.join(RULES)})", field="rule")
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float, np.floating)) or not (0 < fraction <= 1):
        raise InputError(f"fraction must be in (0, 1], got {fraction!r}", field="fraction")
    if min_quality is not None:
        min_quality = positive_number(min_quality, "min_quality")
    g = as_grasp(grasp).resolve(obj)
    be = get_backend(backend)
    basis = as_basis(basis, obj)
    mu_used = friction_of(obj, mu)
    cs = contact_set(obj, g.pairs(), basis, mu_used)
    F = be.facets(cs, tol)
    scale = wrench_scale(cs.points)
    if F.n_facets == 0 or not be.is_force_closure(cs, tol, F):
        raise NotForceClosure("the grasp is not force closure, so it has no independent contact regions")
    q0 = float(F.offsets.min())
    if min_quality is not None and min_quality > q0:
        raise IcrError(f"min_quality {min_quality:.6g} is above the grasp's quality Q0 = {q0:.6g}: no region can"
                       " guarantee it")
    q = float(fraction) * q0 if min_quality is None else min_quality
    check_zone_slack(zone_test_slack(scale, rule, be, tol), q, tol,
                     f"zone tests of this grasp (rule {rule}, backend {be.name})")
    zones = search_zones(F, cs.k)
    return g, be, basis, mu_used, q0, q, zones, scale, cs, F


def compute_icrs(obj: ArticulatedObject, grasp, *, fraction: float = 0.5, rule: str = "primitive", backend="hull",
                 basis: WrenchBasis = PAPER_BASIS, mu: float | None = None, tol: Tolerances = DEFAULT,
                 allow_unreachable: bool = False, cone_edges: int = 8, min_quality: float | None = None,
                 redundant: bool = False, torque_length: float | None = None) -> IcrResult:
    """Independent contact regions of an FC ``grasp``.

    Parameters
    ----------
    obj : ArticulatedObject
    grasp : Grasp or list of (link, index)
        Must be force closure (else :class:`~icr_opt.errors.IcrError`).
    fraction : float in (0, 1]
        ``q = fraction · Q_0`` (the paper uses 1).
    rule : ``"primitive"`` (default), ``"cone"`` or ``"paper"``
    backend : ``"hull"`` or ``"conic"``, or a :class:`~icr_opt.backends.base.Backend` object
    basis, mu, tol : wrench basis, friction override, tolerances
    allow_unreachable : bool
        A contact on a sample buried inside another link
        (docs/concepts.md §8) is an :class:`~icr_opt.errors.InputError`
        unless this is True; its region then holds the contact and the
        reachable qualifying samples connected to it.
    min_quality : float, optional
        An absolute threshold ``q`` (``0 < q ≤ Q_0``) instead of
        ``fraction · Q_0``.
    redundant : bool
        True: mark each region's contact ``redundant`` (True or False) when
        the grasp without it is still FC with quality ≥ q
        (:func:`redundant_contacts`: most contacts decided from the grasp's
        own hull, the others by one hull each).  The default False leaves
        every flag None ("not checked"): the flags are not part of the
        paper's algorithm, never change a region, and make the call about
        1.5× as long on the paper's examples (`benchmarks/report.md`).
        ``icr-opt solve`` always computes them.

    cone_edges : int
        3D objects only: edges of the friction pyramid (``docs/three_d.md``).
    torque_length : float, optional
        Divides the rotational wrench coordinates; None: the basis's own.

    Every option is keyword-only, with the names of :func:`~icr_opt.three_d.icr.compute_icrs_3d`.

    Returns
    -------
    IcrResult
        One region per contact: the run of reachable qualifying samples
        containing the contact.
    """
    if not isinstance(redundant, (bool, np.bool_)):
        raise InputError(f"redundant must be True or False, got {redundant!r}", field="redundant")
    basis = with_torque_length(basis, torque_length)
    if getattr(obj, "space_dim", 2) == 3:  # 3D objects: regions on the mesh graph (docs/three_d.md)
        from .three_d.icr import compute_icrs_3d

        return compute_icrs_3d(obj, grasp, fraction=fraction, rule=rule, backend=backend, basis=basis, mu=mu, tol=tol,
                               allow_unreachable=allow_unreachable, cone_edges=cone_edges, min_quality=min_quality,
                               redundant=bool(redundant))
    t0 = time.perf_counter()
    g, be, basis, mu_used, q0, q, zones, scale, cs, F = _setup(obj, grasp, fraction, rule, backend, basis, mu, tol,
                                                               min_quality)
    pairs = g.pairs()
    reach = {link: obj.reachable(link) for link in {link for link, _ in pairs}}
    if not allow_unreachable and not all(reach[link][index] for link, index in pairs):
        check_reachable(obj, g)  # raises, naming the first buried contact
    t1 = time.perf_counter()
    flags = (redundant_contacts(obj, g, q, backend=be, basis=basis, mu=mu_used, tol=tol, cs=cs, facets=F) if redundant
             else [None] * cs.k)
    masks = {}  # links tested whole: every contact of a link at once (rules primitive and, when the backend
    cone_masks = getattr(be, "cone_link_masks", None) if rule == "cone" else None  # offers it, cone)
    if rule == "primitive" or cone_masks is not None:
        whole = [link for link in sorted(reach) if obj.links[link].size < WHOLE_LINK_BELOW]
        on = {link: [c for c, (lk, _) in enumerate(pairs) if lk == link] for link in whole}
        flat = {link: _link_primitives_t(obj, link, basis, mu_used) for link in whole}
        if cone_masks is None:
            threshold = q - zone_test_slack(scale, rule, be, tol)
            oks = [_zone_masks(flat[link], [zones[c] for c in on[link]], threshold) for link in whole]
        else:
            oks = cone_masks([(flat[link], [zones[c] for c in on[link]]) for link in whole], q, scale, tol)
        for link, ok in zip(whole, oks):  # ok: (contacts on the link, m)
            on_link = on[link]
            mask = ok & reach[link]
            for j, c in enumerate(on_link):
                index = pairs[c][1]
                mask[j, index] = ok[j, index]  # a buried contact (allow_unreachable): its own sample counts
                masks[c] = mask[j]
    regions = []
    for c, (link, index) in enumerate(pairs):
        if c in masks:
            regions.append(make_region(obj, link, index, *cyclic_run(masks[c], index), flags[c]))
            continue
        m = obj.links[link].size
        ok = reach[link]
        if not ok[index]:  # allow_unreachable accepted a buried contact: its own sample counts as reachable
            ok = ok.copy()
            ok[index] = True
        prims = link_primitive_wrenches(obj, link, basis, mu_used)  # (m, 2, d), computed once per object
        maps = link_wrench_maps(obj, link, basis) if rule == "cone" else None

        def qualify(js, c=c, prims=prims, maps=maps, ok=ok):
            G = None if maps is None else maps[js]
            return qualifying_points(prims[js], zones[c], q, scale, rule, be, G, mu_used, tol) & ok[js]

        if m < WHOLE_LINK_BELOW:
            idx, first, last = cyclic_run(qualify(slice(None)), index)
        else:
            idx, first, last = grow_run(qualify, index, m)
        regions.append(make_region(obj, link, index, idx, first, last, flags[c]))
    t2 = time.perf_counter()
    return IcrResult(g, tuple(regions), q0, q, float(fraction) if min_quality is None else q / q0, rule, be.name,
                     basis, mu_used,
                     [len(z) for z in zones], {"zones": t1 - t0, "regions": t2 - t1, "total": t2 - t0}, min_quality)


def redundant_contacts(obj: ArticulatedObject, grasp: Grasp, q: float, *, backend="hull",
                       basis: WrenchBasis = PAPER_BASIS, mu: float | None = None, tol: Tolerances = DEFAULT,
                       shortcuts: bool = True, cs: ContactSet | None = None, facets: Facets | None = None) -> list:
    """Which contacts may be removed: the grasp without contact ``c`` is FC with quality ≥ ``q``.

    The answer is that of :func:`redundant_contacts_plain` (the backend's Q of
    every grasp with one contact removed, within the zone tolerance of
    :func:`icr_opt.tolerance.zone_slack`).  With ``shortcuts`` (the default)
    it gets there with less work:

    1. most contacts are proven not redundant from the whole grasp's hull
       alone (:func:`redundancy_refuted`: a direction in which the remaining
       wrenches reach clearly less than ``q``);
    2. for the others, a backend that offers ``subset_qualities`` (``hull``:
       one Qhull run per contact in the whole grasp's margin coordinates,
       none of the plain test's rank and margin work) estimates ``Q`` of the
       remaining wrenches; an estimate farther than ``tol.incidence · s``
       from the bar decides (``s`` the remaining wrenches' scale);
    3. only what is still open gets the plain test.

    Parameters
    ----------
    grasp : Grasp
        Resolved.
    q : float
        Quality the remaining contacts must still reach.
    shortcuts : bool
        False: the plain test for every contact.
    cs, facets : ContactSet and Facets of the whole grasp, when the caller has them.

    Returns
    -------
    list of bool
        One entry per contact, in grasp order.
    """
    be = get_backend(backend) if isinstance(backend, str) else backend
    pairs = grasp.pairs()
    k = len(pairs)
    if 2 * (k - 1) < obj.dim + 1:  # too few primitives left to span the wrench space
        return [False] * k
    if not shortcuts:
        return redundant_contacts_plain(obj, grasp, q, backend=be, basis=basis, mu=mu, tol=tol)
    cs = contact_set(obj, pairs, basis, mu) if cs is None else cs
    F = be.facets(cs, tol) if facets is None else facets
    W = cs.points
    N, d = W.shape
    owner = np.arange(N) // 2
    rest = owner != np.arange(k)[:, None]                                 # (k, N): the rows left without contact c
    s = _rest_scales(W, rest)
    bar = q - zone_slack(1.0, tol, solver=True) * s                         # the plain test's bar, per contact
    band = tol.incidence * s
    refuted = _refuted(W, F, q, tol, rest, s) if F.n_facets else np.zeros(k, dtype=bool)
    open_ = np.flatnonzero(~refuted)
    decided = np.where(refuted, 0, -1)
    estimate = getattr(be, "subset_qualities", None)  # a cheap estimate of Q (hull: Qhull, no verdict)
    if open_.size and estimate is not None:
        big = q >= 4.0 * (N - 2) * d * max(tol.margin, tol.rank_rtol) * s  # a ball of radius q / 2 proves FC
        for c, Q in zip(open_, estimate(W, [np.flatnonzero(rest[c]) for c in open_], tol, F)):
            if Q < bar[c] - band[c]:  # the exact Q is below the bar too
                decided[c] = 0
            elif Q >= bar[c] + band[c] and big[c]:  # see redundancy_refuted for why FC follows
                decided[c] = 1
    out = []
    for c in range(k):
        if decided[c] >= 0:
            out.append(bool(decided[c]))
            continue
        keep = np.arange(k) != c
        rest_cs = ContactSet.with_primitives(cs.G[keep], cs.mu[keep], cs.primitives[keep])
        out.append(_keeps_quality(be, rest_cs, q, tol))
    return out


def _rest_scales(W: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """:func:`~icr_opt.tolerance.wrench_scale` of the rows ``rest[c]`` of ``W``, for each ``c``; shape (k,)."""
    s = np.sqrt(np.where(rest, np.add.reduce(W * W, axis=1), 0.0).max(axis=1))
    s[~((s > 0) & np.isfinite(s))] = 1.0
    return s


def redundant_contacts_plain(obj: ArticulatedObject, grasp: Grasp, q: float, *, backend="hull",
                             basis: WrenchBasis = PAPER_BASIS, mu: float | None = None,
                             tol: Tolerances = DEFAULT) -> list:
    """:func:`redundant_contacts` by one quality computation per contact (the reference; slower).

    Contact ``c`` is redundant when the grasp without it is FC with quality
    ``Q ≥ q - zone_slack(scale, solver=True)`` (``scale`` of the remaining
    primitive wrenches).

    Returns
    -------
    list of bool
    """
    be = get_backend(backend) if isinstance(backend, str) else backend
    pairs = grasp.pairs()
    out = []
    for c in range(len(pairs)):
        rest = pairs[:c] + pairs[c + 1:]
        if 2 * len(rest) < obj.dim + 1:
            out.append(False)
            continue
        out.append(_keeps_quality(be, contact_set(obj, rest, basis, mu), q, tol))
    return out


def _keeps_quality(be, cs: ContactSet, q: float, tol: Tolerances) -> bool:
    Q = be.quality(cs, tol).quality
    return bool(Q > 0 and Q >= q - zone_slack(wrench_scale(cs.points), tol, solver=True))


def _planes_through(Y: np.ndarray, scale: float, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Normals ``n`` ``(M, d)`` of the hyperplanes ``n · w = 1`` through the ``d`` rows of each ``Y[i]`` ``(M, d, d)``.

    Solved with ``Y + tol.rank_rtol · scale · I``, so a (nearly) singular
    ``Y[i]``, whose rows lie in a hyperplane through the origin, gives a long
    ``n`` along that hyperplane's normal instead of an error.  Empty when
    even that fails.
    """
    d = Y.shape[-1]
    try:
        return np.linalg.solve(Y + tol.rank_rtol * scale * np.eye(d), np.ones(Y.shape[:2] + (1,)))[..., 0]
    except np.linalg.LinAlgError:
        return np.zeros((0, d))


def redundancy_refuted(W: np.ndarray, F: Facets, q: float, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Contacts the hull of a whole grasp proves *not* redundant, without a hull per contact; shape (k,).

    ``W`` ``(2k, d)`` are the grasp's primitive wrenches (rows ``2c``, ``2c+1``
    of contact ``c``) and ``F`` their facets; ``R_c`` are the rows without
    contact ``c``, ``s_c`` their :func:`~icr_opt.tolerance.wrench_scale` and
    ``h_c(u) = max_{w ∈ R_c} u · w`` their support function.  Contact ``c`` is
    refuted when some unit direction ``u`` has

        h_c(u) < q - 2 zone_slack(s_c, solver=True) - tol.incidence · s_c:

    ``Q(R_c) ≤ h_c(u)`` (or ``R_c`` is not FC), which lies below the bar
    ``q - zone_slack(s_c, solver=True)`` of :func:`redundant_contacts_plain`
    by more than any backend's error on Q, so the plain test says "not
    redundant" too.  Any direction gives a valid bound, so the candidates
    need no accuracy: the coordinate axes (both signs; in the paper's basis
    a link's torque is reached only by contacts on it and the links after
    it), at each primitive the sum ``a`` of its incident facet normals (the
    middle of its normal cone, where removing it lowers the support most),
    and the hyperplane through the ``d`` wrenches of ``R_c`` highest along
    that ``a`` (where a facet of ``CH(R_c)`` replacing the removed ones
    usually lies), both of its normals.

    The converse is not tried here: :func:`redundant_contacts` decides the
    contacts left by the hull of ``R_c``.  (Were the hull's answer ``Q ≥ q``,
    then ``q ≥ 4 N d max(tol.margin, tol.rank_rtol) s_c``, with ``N`` rows
    in ``R_c``, also proves the plain test's force-closure verdict for both
    backends: a ball of radius ``r ≥ q / 2`` inside ``CH(R_c)`` gives
    column-normalized singular values ``≥ r / s_c``, a hull margin in
    whitened coordinates ``≥ r / (s_c √(N d))`` and the conic LP's ``t* ≥
    r / (2 N s_c)``.)
    """
    W = np.asarray(W, dtype=float)
    N = W.shape[0]
    rest = np.arange(N) // 2 != np.arange(N // 2)[:, None]                # (k, N): the rows of R_c
    return _refuted(W, F, q, tol, rest, _rest_scales(W, rest))


#: ``[I; -I]`` per dimension ``d``: the coordinate axes, both signs (directions of :func:`redundancy_refuted`).
_AXES: dict = {}


def _refuted(W: np.ndarray, F: Facets, q: float, tol: Tolerances, rest: np.ndarray, s: np.ndarray) -> np.ndarray:
    """:func:`redundancy_refuted` given ``rest`` ``(k, N)`` (the rows of each ``R_c``) and their scales ``s``."""
    N, d = W.shape
    bar = q - (2.0 * zone_slack(1.0, tol, solver=True) + tol.incidence) * s
    mid = F.incidence.T.astype(float) @ F.normals                         # (N, d): sum of incident facet normals
    axes = _AXES.get(d)
    if axes is None:
        axes = _AXES.setdefault(d, np.concatenate([np.eye(d), -np.eye(d)]))
    if d <= N - 2:
        # the d rows of R_c (c = owner of row p) highest along mid[p]
        owner = np.arange(N) // 2
        along = mid @ W.T
        np.putmask(along, owner[:, None] == owner, -np.inf)
        n = _planes_through(W[np.argpartition(along, N - d, axis=1)[:, N - d:]], float(s.max()), tol)
        U = np.concatenate([axes, mid, n, -n])
    else:
        U = np.concatenate([axes, mid])
    # h_c(u) for every direction (k, M), compared with bar_c |u| (zero directions never refute: 0 < 0 is false)
    h = np.where(rest[:, None, :], U @ W.T, -np.inf).max(axis=2)
    return np.logical_or.reduce(h < bar[:, None] * np.sqrt(np.add.reduce(U * U, axis=1)), axis=1)


def _point_qualifies_naive(w_pair: np.ndarray, zones: list, threshold: float, rule: str) -> bool:
    """Per-point test for rules ``primitive`` and ``paper`` with plain Python loops."""
    def in_zone(w, A):
        return all(float(np.dot(a, w)) >= threshold for a in A)
    if rule == "primitive":
        return all(any(in_zone(w, A) for w in w_pair) for A in zones)
    return any(all(in_zone(w, A) for A in zones) for w in w_pair)


def compute_icrs_naive(obj: ArticulatedObject, grasp, *, fraction: float = 0.5, rule: str = "primitive",
                       basis: WrenchBasis = PAPER_BASIS, mu: float | None = None, tol: Tolerances = DEFAULT) -> IcrResult:
    """Reference flood fill, one point at a time (rules ``primitive``/``paper``, hull zones).

    Deliberately slow: walks each contour both ways from the contact and
    tests each point with Python loops, stopping at unreachable samples like
    :func:`compute_icrs`.  For tests and benchmarks only.
    """
    if rule not in ("primitive", "paper"):
        raise InputError("the naive reference supports rules 'primitive' and 'paper'", field="rule")
    t0 = time.perf_counter()
    g, be, basis, mu_used, q0, q, zones, scale, _, _ = _setup(obj, grasp, fraction, rule, "hull", basis, mu, tol)
    threshold = q - zone_test_slack(scale, rule, "hull", tol)
    regions = []
    for c, (link, index) in enumerate(g.pairs()):
        prims = link_primitive_wrenches(obj, link, basis, mu_used)
        m = prims.shape[0]
        reach = obj.reachable(link)
        if not _point_qualifies_naive(prims[index], zones[c], threshold, rule):
            regions.append(make_region(obj, link, index, np.zeros(0, dtype=int), -1, -1))
            continue
        members = {index}
        first = last = index
        for step in range(1, m):  # walk forward
            j = (index + step) % m
            if not reach[j] or not _point_qualifies_naive(prims[j], zones[c], threshold, rule):
                break
            members.add(j)
            last = j
        if len(members) < m:
            for step in range(1, m):  # walk backward
                j = (index - step) % m
                if j in members or not reach[j] or not _point_qualifies_naive(prims[j], zones[c], threshold, rule):
                    break
                members.add(j)
                first = j
        else:
            first, last = (index + 1) % m, index
        regions.append(make_region(obj, link, index, np.array(sorted(members)), first, last))
    return IcrResult(g, tuple(regions), q0, q, float(fraction), rule, "hull", basis, mu_used,
                     [len(z) for z in zones], {"total": time.perf_counter() - t0})


@dataclass(frozen=True, eq=False)
class VerifyResult:
    """Outcome of :func:`verify_icrs`.

    Attributes
    ----------
    n_grasps : int
        Grasps re-tested (random ones plus end-point combinations).
    n_endpoint_grasps : int
    worst_quality : float
        Smallest Q seen.
    worst_grasp : Grasp
    failures : int
        Grasps with ``Q < threshold - allowance``.
    threshold : float
        ``q`` of the result.
    allowance : float
        Numerical allowance: the slack of the result's zone tests plus the
        accuracy of the Q re-computation (each at most ``tol.zone_rtol · q``).
    """

    n_grasps: int
    n_endpoint_grasps: int
    worst_quality: float
    worst_grasp: Grasp
    failures: int
    threshold: float
    allowance: float = 0.0

    @property
    def ok(self) -> bool:
        """No tested grasp below ``threshold - allowance``; equivalently ``worst_quality ≥ threshold - allowance``."""
        return self.failures == 0

    @property
    def verdict(self) -> str:
        """One phrase that agrees with ``ok`` and with how ``worst_quality`` compares to ``threshold``."""
        if not self.ok:
            return "GUARANTEE VIOLATED"
        if self.worst_quality >= self.threshold:
            return "guarantee holds on every tested grasp"
        return (f"every tested grasp reaches q up to the numerical allowance (worst Q is"
                f" {self.threshold - self.worst_quality:.3g} below q, allowance {self.allowance:.3g})")

    def to_dict(self) -> dict:
        """JSON form (``icr-opt verify --json``; :func:`icr_opt.io.verify_to_dict`)."""
        from .io import verify_to_dict

        return verify_to_dict(self)


def verify_icrs(obj: ArticulatedObject, result: IcrResult, *, samples: int = 200, seed: int = 0,
                endpoint_cap: int = 1024, backend="hull", tol: Tolerances = DEFAULT) -> VerifyResult:
    """Re-test the ICR guarantee on grasps drawn from the regions.

    Tests ``samples`` grasps with one uniformly random point per region, and
    every combination of region end points (a random subset of ``endpoint_cap``
    of them when there are more).  A grasp fails when ``Q < q - allowance``,
    where the allowance is the slack the result's zone tests were allowed
    (:func:`zone_test_slack`, but at most ``tol.zone_rtol · q``) plus the
    accuracy of ``backend``'s Q (refused, :class:`~icr_opt.errors.IcrError`,
    when that is not small against ``q``).

    ``backend`` is a name or a :class:`~icr_opt.backends.base.Backend` object;
    every option is keyword-only, with the names of :func:`~icr_opt.three_d.icr.verify_icrs_3d`.

    Returns
    -------
    VerifyResult
        Grasps tested, the worst Q seen and the failures (0 when the guarantee
        held on every tested grasp).
    """
    if getattr(obj, "space_dim", 2) == 3:  # 3D: boundary-vertex combinations, see docs/three_d.md
        from .three_d.icr import verify_icrs_3d

        return verify_icrs_3d(obj, result, samples=samples, seed=seed, endpoint_cap=endpoint_cap, backend=backend,
                              tol=tol)
    for name, v in (("samples", samples), ("seed", seed), ("endpoint_cap", endpoint_cap)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise InputError(f"{name} must be a non-negative integer, got {v!r}", field=name)
        if name != "seed" and v > MAX_VERIFY_SAMPLES:
            raise InputError(f"{name} {v} is above the limit {MAX_VERIFY_SAMPLES}", field=name)
    if samples == 0 and endpoint_cap == 0:
        raise InputError("nothing to test: samples and endpoint_cap are both 0", field="samples")
    if any(r.size == 0 for r in result.regions):
        raise IcrError("a region is empty (rule 'paper' can give that): there is no grasp to draw")
    q = float(result.quality_threshold)
    if not (np.isfinite(q) and q > 0):
        raise InputError(f"the quality threshold must be a finite number > 0, got {q!r}", field="quality_threshold")
    rng = np.random.default_rng(seed)
    be = get_backend(backend)
    links = [r.link for r in result.regions]
    scale0 = wrench_scale(contact_set(obj, result.grasp.pairs(), result.basis, result.mu).points)
    # What the result's zone tests may have lost, but never more than a policy-conforming run could have.
    zone_part = min(zone_test_slack(scale0, result.rule, result.backend, tol), tol.zone_rtol * q)
    grasps = []
    ends = [r.ends for r in result.regions]
    n_combos = int(np.prod([len(e) for e in ends]))
    if n_combos <= endpoint_cap:
        grasps.extend(itertools.product(*ends))
    else:
        grasps.extend(tuple(e[rng.integers(len(e))] for e in ends) for _ in range(endpoint_cap))
    n_end = len(grasps)
    for _ in range(int(samples)):
        grasps.append(tuple(int(r.indices[rng.integers(r.size)]) for r in result.regions))
    worst, worst_g, worst_allowance, failures = np.inf, None, zone_part, 0
    for idx in grasps:
        cs = contact_set(obj, list(zip(links, idx)), result.basis, result.mu)
        Q = be.quality(cs, tol).quality
        q_part = zone_slack(wrench_scale(cs.points), tol, solver=be.numerical_solver)  # accuracy of this Q
        check_zone_slack(q_part, q, tol, f"quality values of backend {be.name} on the tested grasps")
        if Q < q - (zone_part + q_part):
            failures += 1
        if Q < worst:
            worst, worst_g, worst_allowance = Q, idx, zone_part + q_part
    return VerifyResult(len(grasps), n_end, float(worst), Grasp(list(zip(links, worst_g))), failures, q,
                        float(worst_allowance))


def icr_result_from_dict(data, obj: ArticulatedObject, source: str | None = None, backend: str = "hull",
                         tol: Tolerances = DEFAULT) -> IcrResult:
    """Rebuild an :class:`IcrResult` from the JSON of ``icr-opt solve --out``: :func:`icr_opt.results_check.icr_result_from_dict`.

    Returns
    -------
    IcrResult
    """
    from .results_check import icr_result_from_dict as read

    return read(data, obj, source, backend, tol)
