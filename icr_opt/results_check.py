"""Reading results back against their object: whatever can be recomputed is recomputed and must agree.

The ``x_from_dict`` readers of the files the command line writes
(:mod:`icr_opt.io` writes them and checks their schema field by field).
``icr-opt verify`` reads its result with :func:`load_result`.  ``Q_0`` is
recomputed by a backend from the object, the grasp, the basis and the
friction; an edited number is refused with an
:class:`~icr_opt.errors.InputError` naming the field.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .analysis import analyze_grasp, pyramid_certificate
from .backends import backend_names, get_backend
from .contacts import grasp_contacts
from .errors import InputError
from .grasp import Grasp
from .icr import RESULT_RTOL, RULES, IcrResult, Region, VerifyResult, cyclic_run, make_region
from .icr_mesh import IcrResult3D
from .io.fields import _integer, _need, _number, shown
from .io.grasps import grasp_from_dict, result_grasp_rows
from .io.results import _basis_from_dict, _recorded, check_object_reference
from .optimize import OBJECTIVES, OPTIMIZE_MODES, Solution
from .region_cover import CERTIFIED_BY
from .search import SearchResult
from .tolerance import DEFAULT
from .wrench3d import DEFAULT_CONE_EDGES, check_cone_edges

__all__ = ["region_from_dict", "regions_from_dict", "icr_result_from_dict", "search_from_dict", "solution_from_dict",
           "analysis_from_dict", "verify_from_dict", "load_result"]

def region_from_dict(rd: Any, obj: Any, link: int, index: int, source: str | None = None, where: str = "region"):
    """Rebuild the :class:`~icr_opt.icr.Region` of the contact ``(link, index)`` from its JSON.

    Shared by the 2D and the 3D result readers.  ``indices`` must be
    distinct integers in range and contain the contact (or be empty: rule
    ``paper`` when the contact itself does not qualify).  On a 2D object
    they must also be one run along the contour, and ``start``, ``stop``,
    ``arc_length`` and ``end_points`` are recomputed from it; on a 3D object
    (mesh vertices) ``start = stop = -1``.  ``redundant`` is read as written
    (true, false, or null / absent: not checked).

    Returns
    -------
    Region
    """

    got = _need(rd, "link", source, where)
    if got != link or isinstance(got, bool):
        raise InputError(f"link {got!r} differs from the contact's link {link}", source, f"{where}.link")
    ind = _need(rd, "indices", source, where)
    m = obj.links[link].size
    if not isinstance(ind, list) or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < m for i in ind):
        raise InputError(f"indices must be integers in 0..{m - 1}", source, f"{where}.indices")
    if len(set(ind)) != len(ind):
        seen: set = set()
        dup = next(i for i in ind if i in seen or seen.add(i))
        raise InputError(f"index {dup} is listed twice", source, f"{where}.indices")
    if ind and index not in set(ind):
        raise InputError(f"the region does not contain its contact (index {index})", source, f"{where}.indices")
    redundant = rd.get("redundant")
    if redundant is not None and not isinstance(redundant, bool):
        raise InputError(f"must be true, false or null, got {shown(redundant)}", source,
                         f"{where}.redundant")
    if getattr(obj, "space_dim", 2) == 3:
        return Region(int(link), int(index), np.array(sorted(ind), dtype=int), -1, -1, m, redundant=redundant)
    mask = np.zeros(m, dtype=bool)
    mask[np.array(ind, dtype=int)] = True
    idx, first, last = cyclic_run(mask, index)
    if ind and idx.size != len(ind):
        raise InputError("indices are not one connected run along the contour", source, f"{where}.indices")
    return make_region(obj, link, index, idx, first, last, redundant)


def regions_from_dict(data: Any, obj: Any, grasp: Grasp, source: str | None = None) -> tuple:
    """The ``regions`` of a result: one :func:`region_from_dict` per contact of the resolved ``grasp``."""
    regions_data = _need(data, "regions", source, "")
    if not isinstance(regions_data, list) or len(regions_data) != len(grasp):
        raise InputError(f"regions must be a list with one entry per contact ({len(grasp)})", source, "regions")
    return tuple(region_from_dict(rd, obj, link, index, source, f"regions[{c}]")
                 for c, (rd, (link, index)) in enumerate(zip(regions_data, grasp.pairs())))


def icr_result_from_dict(data: Any, obj: Any, source: str | None = None, backend: str = "hull", tol: Any = None):
    """Rebuild an :class:`~icr_opt.icr.IcrResult` from the JSON of ``icr-opt solve --out`` (validated against ``obj``).

    Nothing stored is trusted that can be recomputed: ``Q_0`` of the grasp is
    recomputed by ``backend`` from the object, the grasp, the basis and the
    friction, and ``quality`` must agree with it, ``fraction`` must lie in
    ``(0, 1]`` and ``quality_threshold`` must equal ``fraction · Q_0`` (both to
    :data:`~icr_opt.tolerance.RESULT_RTOL`); regions are read by
    :func:`region_from_dict`.  ``n_zones``, ``timings`` and ``redundant`` are
    read as written.  On a 3D object ``Q_0`` is that of the friction
    pyramids with the result's ``cone_edges`` (what the regions are stated
    on), and the result an ``IcrResult3D``.  Every disagreement is an :class:`~icr_opt.errors.InputError`
    naming the field.

    Returns
    -------
    IcrResult
        Equal to the result that was written: ``icr_result_to_dict`` of it
        gives the same JSON.
    """
    tol = DEFAULT if tol is None else tol
    check_object_reference(data, obj, source)
    surface = getattr(obj, "space_dim", 2) == 3
    rows = _need(data, "grasp", source, "")
    g = grasp_from_dict(result_grasp_rows(rows) if surface else rows, source).resolve(obj)  # a surface's: points
    regions = regions_from_dict(data, obj, g, source)
    basis = _basis_from_dict(data, obj, source)
    quality = _number(data, "quality", source, "")
    threshold = _number(data, "quality_threshold", source, "")
    mu = _number(data, "friction", source, "", default=obj.friction)
    fraction = _number(data, "fraction", source, "", strict=True)
    rule, made_by = data.get("rule", "primitive"), data.get("backend", "hull")
    if rule not in RULES:
        raise InputError(f"unknown rule {rule!r} (one of {', '.join(RULES)})", source, "rule")
    if made_by not in backend_names():
        raise InputError(f"unknown backend {made_by!r}", source, "backend")
    if fraction > 1:
        raise InputError(f"fraction must be in (0, 1], got {fraction:g}", source, "fraction")
    if threshold > quality:
        raise InputError(f"quality_threshold {threshold:.6g} is above the quality {quality:.6g}", source,
                         "quality_threshold")
    options = {}
    if surface:  # the pyramids' edges the regions were stated on
        try:
            options["cone_edges"] = check_cone_edges(data.get("cone_edges", DEFAULT_CONE_EDGES))
        except InputError:
            raise InputError(f"cone_edges must be an integer in 3..4096, got {data.get('cone_edges')!r}", source,
                             "cone_edges") from None
    try:  # the basis the contact set is built in (a surface's: relative, whatever kind the file names)
        cs, basis = grasp_contacts(obj, g.pairs(), basis=basis, mu=mu, **options)
    except InputError as exc:
        raise InputError(exc.reason, source, exc.field or "basis") from None
    fc, q0, by = _guarantee_quality(cs, backend, tol)
    with_what = f"friction {mu:g}" + (f" and {options['cone_edges']} cone edges" if surface else "")
    if not fc or q0 <= 0:
        raise InputError(f"the grasp is not force closure with {with_what} (recomputed by {by})", source, "grasp")
    if not abs(quality - q0) <= RESULT_RTOL * q0:
        raise InputError(f"quality {quality:.9g} differs from Q0 = {q0:.9g} recomputed by {by} from the object,"
                         f" grasp, basis and {with_what}", source, "quality")
    if not abs(threshold - fraction * q0) <= RESULT_RTOL * q0:
        raise InputError(f"quality_threshold {threshold:.9g} is not fraction * Q0 = {fraction:g} * {q0:.9g}", source,
                         "quality_threshold")
    mq = _number(data, "min_quality", source, "", strict=True, default=None)
    if mq is not None and not abs(threshold - mq) <= RESULT_RTOL * q0:
        raise InputError(f"quality_threshold {threshold:.9g} is not the min_quality {mq:.9g} the result was asked for",
                         source, "quality_threshold")
    made = IcrResult3D if surface else IcrResult
    res = made(g, regions, quality, threshold, fraction, rule, made_by, basis, mu, min_quality=mq, **options)
    return _recorded(res, data, source)


def _guarantee_quality(cs, backend, tol) -> tuple:
    """(FC, Q_0, by what) of a result's grasp on the cone model its regions are stated on: a contour's
    primitives by ``backend``, a surface's friction pyramids by the registry's hull (as the ICRs compute them)."""
    if cs.tangent_dim == 1:
        q = get_backend(backend).quality(cs, tol)
        return bool(q.force_closure), float(q.quality), backend if isinstance(backend, str) else backend.name
    _, fc, q = pyramid_certificate(cs, tol)
    return bool(fc.force_closure), float(q.quality), "the pyramids' hull"


def search_from_dict(data: Any, grasp: Grasp, obj: Any = None, source: str | None = None, where: str = "search"):
    """Rebuild a :class:`~icr_opt.search.SearchResult` whose FC grasp is ``grasp`` (the result's).

    Returns
    -------
    SearchResult
        With an empty ``path`` and ``centroid_distances`` (not stored);
        ``quality`` is ``quality_at_fc`` when the file predates that field.
    """

    if not isinstance(data, dict):
        raise InputError("must be a JSON object", source, where)
    init = grasp_from_dict(_need(data, "initial_grasp", source, where), source)
    if obj is not None:
        init = init.resolve(obj)
    at_fc = _number(data, "quality_at_fc", source, where)
    cpl = _need(data, "contacts_per_link", source, where)
    if not isinstance(cpl, list):
        raise InputError("must be a list of integers ≥ 0", source, f"{where}.contacts_per_link")
    counts = tuple(_integer(c, source, f"{where}.contacts_per_link[{i}]") for i, c in enumerate(cpl))
    return SearchResult(grasp, init, _number(data, "quality", source, where, default=at_fc), at_fc,
                        _integer(_need(data, "iterations", source, where), source, f"{where}.iterations"),
                        _integer(_need(data, "restarts", source, where), source, f"{where}.restarts"),
                        _integer(_need(data, "improve_rounds", source, where), source, f"{where}.improve_rounds"),
                        _number(data, "seconds", source, where),
                        seed=_integer(_need(data, "seed", source, where), source, f"{where}.seed"),
                        contacts_per_link=counts)


def solution_from_dict(data: Any, obj: Any, source: str | None = None, backend: str = "hull", tol: Any = None):
    """Rebuild the :class:`~icr_opt.optimize.Solution` of a ``solve --out`` result (see :func:`icr_result_from_dict`).

    Returns
    -------
    Solution
        Equal to the written one: :func:`solution_to_dict` of it gives the same JSON.
    """

    icrs = icr_result_from_dict(data, obj, source, backend, tol)
    opt = data.get("optimization")
    first = icrs
    if opt is not None:
        where = "optimization"
        if not isinstance(opt, dict):
            raise InputError("must be a JSON object", source, where)
        mode = _need(opt, "mode", source, where)
        if mode not in OPTIMIZE_MODES:
            raise InputError(f"unknown optimize mode {mode!r}", source, f"{where}.mode")
        first_data = _need(opt, "first", source, where)
        try:
            first = icr_result_from_dict(first_data, obj, source, backend, tol)
        except InputError as exc:
            raise InputError(exc.reason, source, f"{where}.first" + (f".{exc.field}" if exc.field else "")) from None
        moves = opt.get("moves", {})
        if not isinstance(moves, dict):
            raise InputError("must be an object of counts", source, f"{where}.moves")
        moves = {str(k): _integer(v, source, f"{where}.moves.{k}") for k, v in moves.items()}
    search = None
    if "search" in data:
        search = search_from_dict(data["search"], first.grasp, obj, source)
    if opt is None:
        return Solution(icrs, icrs, search)
    return Solution(icrs, first, search, mode, _integer(_need(opt, "evaluations", source, where), source,
                                                         f"{where}.evaluations", 1),
                    _integer(_need(opt, "restarts", source, where), source, f"{where}.restarts"),
                    _number(opt, "seconds", source, where), _number(opt, "budget", source, where, strict=True),
                    moves, *_bound_fields(opt, source, where))


def _bound_fields(opt: dict, source, where: str) -> tuple:
    """``(objective, upper_bound, probes, certified_by, enumerated)`` of an ``optimization`` object (absent in older
    files: the defaults)."""
    objective = opt.get("objective", "smallest")
    if objective not in OBJECTIVES:
        raise InputError(f"unknown objective {objective!r}", source, f"{where}.objective")
    upper = opt.get("upper_bound")
    if upper is not None:
        upper = _number(opt, "upper_bound", source, where)
    how = opt.get("certified_by", "zones")
    if how not in CERTIFIED_BY:
        raise InputError(f"unknown certified_by {how!r} (one of {', '.join(CERTIFIED_BY)})", source,
                         f"{where}.certified_by")
    return (objective, upper, _integer(opt.get("probes", 0), source, f"{where}.probes"), how,
            _integer(opt.get("enumerated", 0), source, f"{where}.enumerated"))


def analysis_from_dict(data: Any, obj: Any, source: str | None = None, tol: Any = None):
    """Rebuild the :class:`~icr_opt.analysis.GraspAnalysis` of a ``certify --json`` result by certifying again.

    The grasp is certified again on ``obj`` with the backend, basis,
    friction and cone edges the file names; ``force_closure`` must agree and
    ``quality`` (relative) and ``margin`` (relative, or absolute below 1) must
    agree to :data:`~icr_opt.tolerance.RESULT_RTOL` (InputError naming the field
    otherwise).  ``gates`` is not read back:
    it is the verdict of command-line flags, given again to certify.

    Returns
    -------
    GraspAnalysis
        :func:`analysis_to_dict` of it gives the written JSON (but ``gates``).
    """

    check_object_reference(data, obj, source)
    g = grasp_from_dict(_need(data, "grasp", source, ""), source).resolve(obj)
    backend = _need(data, "backend", source, "")
    if backend not in backend_names():
        raise InputError(f"unknown backend {backend!r} (one of {', '.join(backend_names())})", source, "backend")
    fc = _need(data, "force_closure", source, "")
    if not isinstance(fc, bool):
        raise InputError(f"must be true or false, got {shown(fc)}", source, "force_closure")
    quality = _number(data, "quality", source, "")
    mu = _number(data, "friction", source, "", default=None)
    edges = data.get("cone_edges")
    edges = 8 if edges is None else _integer(edges, source, "cone_edges", 3)
    res = analyze_grasp(obj, g, backend=backend, basis=_basis_from_dict(data, obj, source), mu=mu,
                        tol=DEFAULT if tol is None else tol, cone_edges=edges)
    if res.force_closure != fc:
        raise InputError(f"force_closure {str(fc).lower()} differs from the recomputed verdict"
                         f" ({str(res.force_closure).lower()}, backend {backend})", source, "force_closure")
    if not abs(quality - res.quality) <= RESULT_RTOL * abs(res.quality):
        raise InputError(f"quality {quality:.9g} differs from Q = {res.quality:.9g} recomputed by {backend}", source,
                         "quality")
    margin = _number(data, "margin", source, "", low=-math.inf, default=None)
    if margin is not None:
        recomputed = float(res.fc.margin)
        if not (np.isfinite(recomputed) and abs(margin - recomputed) <= RESULT_RTOL * max(abs(recomputed), 1.0)):
            raise InputError(f"margin {margin:.9g} differs from {recomputed:.9g} recomputed by {backend}", source,
                             "margin")
    return res


def verify_from_dict(data: Any, source: str | None = None):
    """Rebuild a :class:`~icr_opt.icr.VerifyResult` from ``verify --json`` (None when no grasp was tested)."""

    n = _integer(_need(data, "n_grasps", source, ""), source, "n_grasps")
    if n == 0:
        return None
    return VerifyResult(n, _integer(_need(data, "n_endpoint_grasps", source, ""), source, "n_endpoint_grasps"),
                        _number(data, "worst_quality", source, "", low=-math.inf),
                        grasp_from_dict(_need(data, "worst_grasp", source, ""), source),
                        _integer(_need(data, "failures", source, ""), source, "failures"),
                        _number(data, "threshold", source, ""), _number(data, "allowance", source, ""),
                        str(data.get("method", "")) if isinstance(data, dict) else "")


def load_result(path, obj: Any, backend: str = "hull", tol: Any = None):
    """Read the result file of ``icr-opt solve --out`` and check it against ``obj`` (:func:`icr_result_from_dict`).

    What ``icr-opt verify`` reads; an edited number is an InputError naming the file and the field.
    """
    from .io.files import read_json

    return icr_result_from_dict(read_json(path), obj, str(path), backend=backend, tol=tol)
