"""Search zones and the qualifying tests of :func:`icr_opt.icr.compute_icrs` (docs/concepts.md §6).

* :func:`search_zones`: the zone ``S_v = {w : a_k · w ≥ q for every facet k
  incident to v}`` of every primitive wrench ``v`` that is a vertex of the
  initial grasp's hull;
* :func:`qualifying_points`, :func:`primitive_zone_masks`: which boundary
  points qualify under a rule (``primitive``, ``cone``, ``paper``; see
  :data:`RULES`), within :func:`zone_test_slack`;
* :func:`cyclic_run`, :func:`grow_run`: the run of qualifying points along a
  closed contour that contains the contact (testing all points, or windows
  that grow geometrically around it);
* :func:`grow_regions`: the region computation of both surfaces, given the
  parts written per surface (:class:`SurfaceParts`).
"""

from __future__ import annotations

import time
from typing import Callable, NamedTuple

import numpy as np

from .analysis import as_grasp, pyramid_certificate
from .backends import get_backend
from .backends.base import Facets
from .choices import RULES  # the rules a point may qualify by (defined there for the CLI's parser)
from .cone_rule import contact_masks
from .contacts import grasp_contacts
from .errors import BelowThreshold, InputError, NotForceClosure
from .grasp import check_reachable
from .icr_regions import make_region
from .redundancy import redundant_contacts
from .surface import cyclic_run as cyclic_run
from .surface import grow_run as grow_run
from .threads import blas_threads
from .tolerance import DEFAULT, Tolerances, check_zone_slack, wrench_scale, zone_slack
from .wrench import ContactSet, WrenchBasis, friction_of, with_torque_length

__all__ = [
    "RULES",
    "RegionSetup",
    "SurfaceParts",
    "grow_regions",
    "region_setup",
    "search_zones",
    "qualifying_points",
    "primitive_zone_masks",
    "zone_test_slack",
    "cyclic_run",
    "grow_run",
]




class RegionSetup(NamedTuple):
    """What the region growth of either surface starts from (:func:`region_setup`); ``facet_backend`` is the
    backend whose facets ``facets`` are (the one chosen on a contour, ``hull`` on a surface's pyramids)."""

    grasp: object
    backend: object
    basis: WrenchBasis
    mu: float
    q0: float
    q: float
    zones: list
    scale: float
    contact_set: ContactSet
    facets: Facets
    facet_backend: object


def region_setup(obj, grasp, fraction, rule, backend, basis, mu, tol, min_quality=None, cone_edges=None) -> RegionSetup:
    """Check the options, certify the grasp, fix the threshold ``q`` and compute the search zones.

    The zones come from the facets of the primitive wrenches: the backend's on
    a contour; on a surface the friction pyramid's by Qhull whatever the
    backend (:func:`~icr_opt.analysis.pyramid_certificate`), whose ``Q_0`` the
    threshold is relative to.  ``q`` is ``fraction · Q_0`` or the absolute
    ``min_quality`` (``0 < q ≤ Q_0``), and must be large against the zone
    tests' slack (:func:`~icr_opt.tolerance.check_zone_slack`).
    """
    if rule not in RULES:
        raise InputError(f"unknown rule {rule!r} (choose one of {', '.join(RULES)})", field="rule")
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float, np.floating)) or not (0 < fraction <= 1):
        raise InputError(f"fraction must be in (0, 1], got {fraction!r}", field="fraction")
    if min_quality is not None:
        from .checks import positive_number

        min_quality = positive_number(min_quality, "min_quality")
    g = as_grasp(grasp).resolve(obj)
    be = get_backend(backend)
    options = {} if cone_edges is None else {"cone_edges": cone_edges}
    cs, basis = grasp_contacts(obj, g.pairs(), basis=basis, mu=mu, **options)
    mu_used = friction_of(obj, mu)
    scale = wrench_scale(cs.points)
    if cs.tangent_dim == 1:  # a contour: the backend's facets
        fb, F = be, be.facets(cs, tol)
        fc = F.n_facets > 0 and be.is_force_closure(cs, tol, F)
    else:  # a surface: the pyramid's, by Qhull
        (F, fcr, _), fb = pyramid_certificate(cs, tol), get_backend("hull")
        fc = F.n_facets > 0 and fcr.force_closure
    if not fc:
        on = "" if cs.exact_primitives else " (on the friction pyramids)"
        raise NotForceClosure(f"the grasp is not force closure{on}, so it has no independent contact regions")
    q0 = float(F.offsets.min())
    if min_quality is not None and min_quality > q0:
        raise BelowThreshold(f"min_quality {min_quality:.6g} is above the grasp's quality Q0 = {q0:.6g}: no region"
                             " can guarantee it", quality=q0, threshold=min_quality)
    q = float(fraction) * q0 if min_quality is None else min_quality
    check_zone_slack(zone_test_slack(scale, rule, be, tol), q, tol,
                     f"zone tests of this grasp (rule {rule}, backend {be.name})")
    zones = search_zones(F, cs.k, cs.points.shape[0] // max(cs.k, 1))
    return RegionSetup(g, be, basis, mu_used, q0, q, zones, scale, cs, F, fb)


class SurfaceParts(NamedTuple):
    """The parts of :func:`grow_regions` written per kind of surface."""

    #: ``(obj, setup, rule, tol)`` -> one ``(qualify, whole)`` per contact: the test of its link's samples (an
    #: index array to a bool array) and whether to apply it to every sample at once (:meth:`icr_opt.surface.Surface.grow`)
    tests: Callable
    #: ``(IcrResult's fields in order, setup)`` -> the result
    result: Callable


def grow_regions(obj, grasp, parts: SurfaceParts, *, fraction, rule, backend, basis, mu, tol, allow_unreachable,
                 cone_edges, min_quality, redundant, torque_length):
    """:func:`icr_opt.icr.compute_icrs` (its options) on the surfaces ``parts`` describes.

    :func:`region_setup`, the reachability of the contacts, the redundant
    contacts (:func:`~icr_opt.redundancy.redundant_contacts` on the zones'
    facets), then per contact the link's :meth:`~icr_opt.surface.Surface.grow`
    with the test ``parts.tests`` gives it, restricted to the reachable
    samples (a buried contact accepted by ``allow_unreachable`` counts its own).
    """
    t0 = time.perf_counter()
    if not isinstance(redundant, (bool, np.bool_)):
        raise InputError(f"redundant must be True or False, got {redundant!r}", field="redundant")
    s = region_setup(obj, grasp, fraction, rule, backend, with_torque_length(basis, torque_length), mu, tol,
                     min_quality, cone_edges)
    pairs = s.grasp.pairs()
    reach = {link: obj.reachable(link) for link in {link for link, _ in pairs}}
    if not allow_unreachable and not all(reach[link][index] for link, index in pairs):
        check_reachable(obj, s.grasp)  # raises, naming the first buried contact
    t1 = time.perf_counter()
    flags = (redundant_contacts(obj, s.grasp, s.q, backend=s.facet_backend, basis=s.basis, mu=s.mu, tol=tol,
                                cs=s.contact_set, facets=s.facets) if redundant else [None] * len(pairs))
    regions = []
    for (link, index), (qualify, whole), flag in zip(pairs, parts.tests(obj, s, rule, tol), flags):
        ok = reach[link]
        if not ok[index]:  # allow_unreachable accepted a buried contact: its own sample counts as reachable
            ok = ok.copy()
            ok[index] = True
        regions.append(make_region(obj, link, index, *obj.links[link].grow(index, qualify, ok, whole=whole), flag))
    t2 = time.perf_counter()
    return parts.result((s.grasp, tuple(regions), s.q0, s.q, float(fraction) if min_quality is None else s.q / s.q0,
                         rule, s.backend.name, s.basis, s.mu, [len(z) for z in s.zones],
                         {"zones": t1 - t0, "regions": t2 - t1, "total": t2 - t0},
                         None if min_quality is None else s.q), s)


def search_zones(F: Facets, k: int, per_contact: int = 2) -> list:
    """Zones per contact: ``zones[c]`` is a list of ``(r, d)`` arrays of facet normals.

    One zone per primitive wrench of contact ``c`` (rows ``E c`` to
    ``E c + E − 1`` of the points, ``E = per_contact``: 2 on a contour, a
    pyramid's edges on a surface) that is a hull vertex; its rows are the unit
    normals of the facets incident to that vertex (in facet order).  The
    arrays are read-only slices of one array holding every zone's rows, zone
    after zone.
    """
    N = F.incidence.shape[1]
    is_vertex = np.zeros(N, dtype=bool)
    is_vertex[F.vertices] = True
    ps = np.flatnonzero(is_vertex[:per_contact * k])
    at = F.incidence.T[ps]                      # (V, F): the facets at each vertex
    _, f = np.nonzero(at)                       # facet indices, vertex after vertex
    rows = F.normals[f]
    rows.setflags(write=False)
    zones = [[] for _ in range(k)]
    end = 0
    for p, n in zip(ps.tolist(), np.add.reduce(at, axis=1).tolist()):
        if n:
            zones[p // per_contact].append(rows[end:end + n])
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
    A = np.concatenate(rows)
    with blas_threads(size=A.size * flat_t.shape[1]):  # a small product: threads only cost here (icr_opt.threads)
        inside = A @ flat_t >= threshold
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


