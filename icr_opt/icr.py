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

The zones, the qualifying tests and the run growth are in :mod:`icr_opt.icr_zones`, the
:class:`~icr_opt.icr_regions.Region` type in :mod:`icr_opt.icr_regions`, redundant contacts in
:mod:`icr_opt.redundancy`; all are importable from here too.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from .analysis import pyramid_certificate
from .backends import get_backend
from .backends.base import Facets as Facets
from .batch import certify_many
from .choices import MAX_VERIFY_SAMPLES  # defined there for the CLI's parser
from .cone_rule import contact_masks as contact_masks
from .contacts import grasp_contacts
from .errors import IcrError, InputError
from .grasp import Grasp
from .icr_regions import Region as Region
from .icr_regions import make_region, region_boundary
from .icr_results import IcrResult as IcrResult
from .icr_results import VerifyResult as VerifyResult
from .icr_zones import (
    RULES,
    SurfaceParts,
    _zone_masks,
    cyclic_run,
    grow_regions,
    grow_run,
    qualifying_points,
    region_setup,
    search_zones,
    zone_test_slack,
)
from .icr_zones import primitive_zone_masks as primitive_zone_masks
from .model import ArticulatedObject
from .redundancy import redundancy_refuted as redundancy_refuted
from .redundancy import redundant_contacts
from .redundancy import redundant_contacts_plain as redundant_contacts_plain
from .tolerance import DEFAULT, Tolerances, check_zone_slack, wrench_scale, zone_slack
from .tolerance import (
    RESULT_RTOL as RESULT_RTOL,  # re-exported: result files are checked against it (io, results_check)
)
from .wrench import (
    PAPER_BASIS,
    WrenchBasis,
    link_primitive_wrenches,
    link_wrench_maps,
)
from .wrench import ContactSet as ContactSet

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
    "zone_test_slack",
    "MAX_VERIFY_SAMPLES",
]

#: Links with fewer boundary samples than this are tested all at once; larger
#: ones on windows that grow around the contact (:func:`grow_run`).  A performance switch: no effect on answers.
WHOLE_LINK_BELOW = 1000

#: Grasps per :func:`~icr_opt.batch.certify_many` call in :func:`verify_icrs` (answers do not depend on it).
VERIFY_CHUNK = 256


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

    Every option is keyword-only, with the names of :func:`~icr_opt.icr_mesh.compute_icrs_3d`.

    Returns
    -------
    IcrResult
        One region per contact: the run of reachable qualifying samples
        containing the contact.
    """
    return grow_regions(obj, grasp, _PARTS[getattr(obj, "space_dim", 2)](), fraction=fraction, rule=rule,
                        backend=backend, basis=basis, mu=mu, tol=tol, allow_unreachable=allow_unreachable,
                        cone_edges=cone_edges, min_quality=min_quality, redundant=redundant,
                        torque_length=torque_length)


def _contour_tests(obj: ArticulatedObject, s, rule: str, tol: Tolerances) -> list:
    """The zone test of each contact on a contour (:class:`~icr_opt.icr_zones.SurfaceParts`).

    The contacts of a link under :data:`WHOLE_LINK_BELOW` samples are tested
    all at once for the rule ``primitive``, and for ``cone`` when the backend
    offers ``cone_link_masks``; the others by :func:`qualifying_points` on the
    samples the growth asks for (every sample at once on a small link).
    """
    pairs = s.grasp.pairs()
    be, zones, q, mu = s.backend, s.zones, s.q, s.mu
    tests = [None] * len(pairs)
    cone_masks = getattr(be, "cone_link_masks", None) if rule == "cone" else None
    if rule == "primitive" or cone_masks is not None:
        whole = [link for link in sorted({link for link, _ in pairs}) if obj.links[link].size < WHOLE_LINK_BELOW]
        on = {link: [c for c, (lk, _) in enumerate(pairs) if lk == link] for link in whole}
        flat = {link: _link_primitives_t(obj, link, s.basis, mu) for link in whole}
        if cone_masks is None:
            threshold = q - zone_test_slack(s.scale, rule, be, tol)
            oks = [_zone_masks(flat[link], [zones[c] for c in on[link]], threshold) for link in whole]
        else:
            oks = cone_masks([(flat[link], [zones[c] for c in on[link]]) for link in whole], q, s.scale, tol)
        for link, ok in zip(whole, oks):  # ok: (contacts on the link, m)
            for j, c in enumerate(on[link]):
                tests[c] = (ok[j].__getitem__, True)
    for c, (link, _) in enumerate(pairs):
        if tests[c] is None:
            prims = link_primitive_wrenches(obj, link, s.basis, mu)  # (m, 2, d), computed once per object
            maps = link_wrench_maps(obj, link, s.basis) if rule == "cone" else None

            def qualify(js, c=c, prims=prims, maps=maps):
                G = None if maps is None else maps[js]
                return qualifying_points(prims[js], zones[c], q, s.scale, rule, be, G, mu, tol)

            tests[c] = (qualify, obj.links[link].size < WHOLE_LINK_BELOW)
    return tests


def _mesh_parts() -> SurfaceParts:
    from .icr_mesh import MESH_PARTS

    return MESH_PARTS


_CONTOURS = SurfaceParts(_contour_tests, lambda fields, setup: IcrResult(*fields))

#: The region parts of each kind of object, by its ``space_dim`` (the mesh's imported on first use: a 2D run
#: loads no 3D module).
_PARTS = {2: lambda: _CONTOURS, 3: _mesh_parts}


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
    g, be, basis, mu_used, q0, q, zones, scale = region_setup(obj, grasp, fraction, rule, "hull", basis, mu, tol)[:8]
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


def verify_icrs(obj: ArticulatedObject, result: IcrResult, *, samples: int = 200, seed: int = 0,
                endpoint_cap: int = 1024, backend="hull", tol: Tolerances = DEFAULT) -> VerifyResult:
    """Re-test the ICR guarantee on grasps drawn from the regions (2D and 3D alike).

    Tests ``samples`` grasps with one uniformly random point per region, and
    every combination of the regions' boundary samples (a contour run's two
    end points; on a mesh the region's vertices with a neighbour outside it;
    a random subset of ``endpoint_cap`` combinations when there are more).  A
    grasp fails when ``Q < q - allowance``, where the allowance is the slack
    the result's zone tests were allowed (:func:`zone_test_slack`, but at most
    ``tol.zone_rtol · q``) plus the accuracy of the re-computed Q (refused,
    :class:`~icr_opt.errors.IcrError`, when that is not small against ``q``).

    Q is computed on the cone model the guarantee is stated on: on a contour
    (and for frictionless contacts) the friction cones are exact for every
    backend, and ``backend`` computes Q; on a surface the rule ``cone``
    guarantees Q on the exact circular cones (``backend`` if it decides them,
    else the registry's ``conic``; its proven upper bound is used, so a
    failure is proven), the rules ``primitive`` and ``paper`` on the friction
    pyramid of the result's ``cone_edges`` (Qhull).

    ``backend`` is a name or a :class:`~icr_opt.backends.base.Backend` object;
    every option is keyword-only.

    Returns
    -------
    VerifyResult
        Grasps tested, the worst Q seen and the failures (0 when the guarantee
        held on every tested grasp).
    """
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
    edges = getattr(result, "cone_edges", None)
    options = {} if edges is None else {"cone_edges": edges}

    def contacts(pairs):
        return grasp_contacts(obj, pairs, basis=result.basis, mu=result.mu, **options)[0]

    cs0 = contacts(result.grasp.pairs())
    quality_of, numerical = _retest(be, result.rule, cs0, tol)
    scale0 = wrench_scale(cs0.points)
    # What the result's zone tests may have lost, but never more than a policy-conforming run could have.
    zone_part = min(zone_test_slack(scale0, result.rule, result.backend, tol), tol.zone_rtol * q)
    grasps = []
    ends = [region_boundary(obj, r) for r in result.regions]
    n_combos = int(np.prod([float(len(e)) for e in ends]))
    if n_combos <= endpoint_cap:
        grasps.extend(itertools.product(*ends))
    else:
        grasps.extend(tuple(e[rng.integers(len(e))] for e in ends) for _ in range(endpoint_cap))
    n_end = len(grasps)
    for _ in range(int(samples)):
        grasps.append(tuple(int(r.indices[rng.integers(r.size)]) for r in result.regions))
    worst, worst_g, worst_allowance, failures = np.inf, None, zone_part, 0
    batched = _retest_batched(be, result.rule, cs0)  # the backend Q certify_many computes, or None
    size = VERIFY_CHUNK if batched is not None else 1
    for start in range(0, len(grasps), size):  # certify_many on each chunk (or quality_of grasp by grasp)
        chunk = grasps[start:start + size]
        if batched is None:
            cs = contacts(list(zip(links, chunk[0])))
            Qs, scales = [quality_of(cs)], [wrench_scale(cs.points)]
        else:
            got = certify_many(obj, [list(zip(links, idx)) for idx in chunk], backend=batched, basis=result.basis,
                               mu=result.mu, tol=tol, margins=False, **options)
            Qs, scales = got.quality.tolist(), got.scale.tolist()
        for idx, Q, scale in zip(chunk, Qs, scales):
            q_part = zone_slack(scale, tol, solver=numerical)  # accuracy of this Q
            check_zone_slack(q_part, q, tol, f"quality values of backend {be.name} on the tested grasps")
            if Q < q - (zone_part + q_part):
                failures += 1
            if Q < worst:
                worst, worst_g, worst_allowance = Q, idx, zone_part + q_part
    method = (f"one by one ({_retest_words(be, result.rule, cs0)})" if batched is None else
              f"through certify_many in batches of {VERIFY_CHUNK} ({_retest_words(be, result.rule, cs0)})")
    return VerifyResult(len(grasps), n_end, float(worst), Grasp(list(zip(links, [int(j) for j in worst_g]))),
                        failures, q, float(worst_allowance), method)


def _retest_batched(be, rule: str, cs: ContactSet):
    """The backend whose :func:`~icr_opt.batch.certify_many` Q column is :func:`_retest`'s Q, or None.

    The backend's own Q where the primitives are the cones; the ``hull``
    backend's Q of the friction pyramid for a surface's rules ``primitive``
    and ``paper``; None for the rule ``cone`` on a surface (its proven upper
    bound is no column of ``certify_many``: re-tested grasp by grasp).
    """
    if cs.exact_primitives:
        return be
    return None if rule == "cone" else get_backend("hull")


def _retest_words(be, rule: str, cs: ContactSet) -> str:
    """How :func:`_retest` computes Q, in words (``VerifyResult.method``)."""
    if cs.exact_primitives:
        return f"Q by the {be.name} backend"
    if rule == "cone":
        exact = be if be.exact_circular else get_backend("conic")
        return f"upper bound of Q on the exact circular cones by the {exact.name} backend"
    return f"Q of the friction pyramid of {cs.cone_edges} edges by the hull backend"


def _retest(be, rule: str, cs: ContactSet, tol: Tolerances) -> tuple:
    """(Q of a contact set on the guarantee's cone model, whether that Q comes from a numerical solver)."""
    if cs.exact_primitives:  # the primitives are the cones: any backend's Q
        return (lambda c: float(be.quality(c, tol).quality)), be.numerical_solver
    if rule == "cone":  # the exact circular cones: a proven upper bound, so a failure is proven
        exact = be if be.exact_circular else get_backend("conic")

        def upper(c):
            r = exact.quality(c, tol)
            return float(r.upper) if r.force_closure else 0.0

        return upper, exact.numerical_solver
    return (lambda c: float(pyramid_certificate(c, tol)[2].quality)), False
