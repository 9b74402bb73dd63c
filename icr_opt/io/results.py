"""Writing results: one ``x_to_dict`` per thing the command line writes, and the CSV of regions.

Reading them back checks them against their object, which recomputes ``Q_0``
and ``q``: that is :mod:`icr_opt.results_check` (the analysis and ICR layer),
not this package.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from .fields import _number, shown
from .grasps import grasp_to_dict

__all__ = ["object_reference", "check_object_reference", "region_to_dict", "icr_result_to_dict", "search_to_dict",
           "solution_to_dict", "certificate_to_dict", "analysis_to_dict", "verify_to_dict", "regions_csv"]

def object_reference(obj: Any) -> str:
    """What a result records of its object (field ``object``): the object's name."""
    return str(getattr(obj, "name", "") or "")


def check_object_reference(data: Any, obj: Any, source: str | None = None) -> None:
    """InputError when ``data["object"]`` names another object than ``obj`` (an absent or empty name passes)."""
    name = data.get("object") if isinstance(data, dict) else None
    if name is not None and not isinstance(name, str):
        raise InputError(f"must be the object's name, got {shown(name)}", source, "object")
    if name and obj.name and name != obj.name:
        raise InputError(f"the result is for object {name!r}, not {obj.name!r}", source, "object")


def _basis_to_dict(basis) -> dict:
    return {"kind": basis.kind, "torque_length": basis.torque_length}


def _basis_from_dict(data: dict, obj, source: str | None):
    from ..wrench import WrenchBasis, as_basis

    d = data.get("basis", {}) or {}
    try:
        if getattr(obj, "space_dim", 2) == 3:
            return WrenchBasis(d.get("kind", "relative"), d.get("torque_length", 1.0))
        return as_basis(WrenchBasis(d.get("kind", "auto"), d.get("torque_length", 1.0)), obj)
    except (InputError, AttributeError, TypeError):
        raise InputError("basis must be {'kind': 'auto'|'absolute'|'relative', 'torque_length': L} and defined for"
                         " the object", source, "basis") from None


def region_to_dict(region) -> dict:
    """JSON form of a :class:`~icr_opt.icr.Region` (:meth:`Region.to_dict`).

    The sorted ``indices``, the run's ``start``/``stop``, ``size``,
    ``arc_length``, ``end_points`` (``[[x, y], …]``) and ``redundant``
    (``null`` when not checked).
    """
    return {"link": int(region.link), "contact_index": int(region.contact_index), "indices": region.indices.tolist(),
            "start": int(region.start), "stop": int(region.stop), "size": region.size,
            "arc_length": float(region.arc_length), "end_points": np.asarray(region.end_points).tolist(),
            "redundant": None if region.redundant is None else bool(region.redundant)}


def icr_result_to_dict(result, obj: Any = None) -> dict:
    """JSON form of an :class:`~icr_opt.icr.IcrResult` (``icr-opt solve --out``; :func:`icr_result_from_dict`).

    With ``obj``, the grasp's contacts carry their points and normals and the
    result names its ``object``.
    """
    out = {
        "force_closure": True,
        "quality": float(result.quality),
        "quality_threshold": float(result.quality_threshold),
        "fraction": float(result.fraction),
        "rule": result.rule,
        "backend": result.backend,
        "basis": _basis_to_dict(result.basis),
        "friction": result.mu,
        "grasp": grasp_to_dict(result.grasp, obj),
        "regions": [region_to_dict(r) for r in result.regions],
        "n_zones": list(result.n_zones),
        "timings": dict(result.timings),
    }
    if result.min_quality is not None:
        out["min_quality"] = float(result.min_quality)
    if hasattr(result, "cone_edges"):  # a 3D result (IcrResult3D)
        out["space_dim"] = 3
        out["cone_edges"] = int(result.cone_edges)
    if obj is not None:
        out["object"] = object_reference(obj)
    return out


def _recorded(result, data: dict, source: str | None):
    """``result`` with what the file records and nothing recomputes: ``n_zones`` and ``timings``."""
    from dataclasses import replace

    n_zones = data.get("n_zones", [])
    if not isinstance(n_zones, list) or any(isinstance(z, bool) or not isinstance(z, int) or z < 0 for z in n_zones):
        raise InputError("n_zones must be a list of integers ≥ 0", source, "n_zones")
    timings = data.get("timings", {})
    if not isinstance(timings, dict):
        raise InputError("timings must be an object of seconds", source, "timings")
    for key in timings:
        _number(timings, key, source, "timings")
    return replace(result, n_zones=list(n_zones), timings={k: float(v) for k, v in timings.items()})


def search_to_dict(search) -> dict:
    """JSON form of a :class:`~icr_opt.search.SearchResult` (the ``search`` of a solve result).

    The initial grasp, ``quality`` and ``quality_at_fc``, iterations,
    restarts, timings, seed and contacts per link; the FC grasp is the
    result's ``grasp`` and is not repeated, the path and the centroid
    distances of every iteration are not stored.
    """
    return {
        "initial_grasp": grasp_to_dict(search.initial_grasp),
        "quality": float(search.quality),
        "quality_at_fc": float(search.quality_at_fc),
        "iterations": int(search.iterations),
        "restarts": int(search.restarts),
        "improve_rounds": int(search.improve_rounds),
        "seconds": float(search.seconds),
        "seed": int(search.seed),
        "contacts_per_link": [int(c) for c in search.contacts_per_link],
    }


def solution_to_dict(sol, obj: Any = None) -> dict:
    """JSON form of a :class:`~icr_opt.optimize.Solution` (what ``icr-opt solve --out`` writes).

    :func:`icr_result_to_dict` of the returned regions, the ``search`` (when
    there was one) and, when optimized, ``optimization``: the mode, budget,
    counts, the first FC grasp (``first_grasp``) and its whole result
    (``first``), :meth:`Solution.summary`, the ``objective``, its value
    ``best``, the proven ``upper_bound`` (null without one) and
    ``bound_ratio = best / upper_bound``, and how the regions are proven (``certified_by``, ``enumerated``).
    """
    out = sol.icrs.to_dict(obj)  # a 3D result adds its own fields
    if sol.search is not None:
        out["search"] = search_to_dict(sol.search)
    if sol.optimize is not None:
        first = sol.first.to_dict(obj)
        first.pop("object", None)
        out["optimization"] = {"mode": sol.optimize, "budget": sol.budget, "evaluations": sol.evaluations,
                               "restarts": sol.restarts, "seconds": sol.seconds, "moves": dict(sol.moves),
                               "first_grasp": grasp_to_dict(sol.first.grasp), **sol.summary(), "first": first,
                               "objective": sol.objective, "best": sol.best_value, "upper_bound": sol.upper_bound,
                               "bound_ratio": sol.bound_ratio, "probes": sol.probes,
                               "certified_by": sol.certified_by, "enumerated": sol.enumerated}
    return out


def certificate_to_dict(fc) -> dict:
    """JSON form of the certificate of a :class:`~icr_opt.backends.base.ForceClosureResult`.

    ``{"kind": "multipliers", "multipliers": [...]}`` proving FC,
    ``{"kind": "separating_direction", "direction": [...]}`` proving the
    opposite, or ``{"kind": "none"}``.
    """
    return fc.certificate()


def analysis_to_dict(analysis, obj: Any = None, gates: dict | None = None) -> dict:
    """JSON form of a :class:`~icr_opt.analysis.GraspAnalysis` (``icr-opt certify --json``).

    At least ``force_closure`` and ``quality``; the friction used, the
    margin, rank, nearest facet, bounds and certificate; with ``obj`` the
    ``object`` name and contact points; ``gates`` when the CLI gates ran.
    """
    a = analysis
    out = {
        "force_closure": bool(a.force_closure),
        "quality": float(a.quality),
        "backend": a.backend,
        "basis": _basis_to_dict(a.basis),
        "grasp": grasp_to_dict(a.grasp, obj),
        "margin": float(a.fc.margin) if np.isfinite(a.fc.margin) else None,
        "rank": int(a.fc.rank),
        "dim": int(a.fc.dim),
        "nearest_facet": {
            "normal": None if a.q.normal is None else a.q.normal.tolist(),
            "offset": float(a.q.offset),
            "contacts": list(a.nearest_facet_contacts),
        },
        "quality_bounds": [float(a.q.lower), float(a.q.upper)],
        "certificate": certificate_to_dict(a.fc),
    }
    measure = getattr(a, "measure", "l1")
    out["measure"] = measure
    if measure != "l1" and a.measure_result is not None:  # "quality" is the measure; Q (l1) stays beside it
        out["quality_bounds"] = [float(a.measure_result.lower), float(a.measure_result.upper)]
        out["l1_quality"] = float(a.q.quality)
        out["measure_method"] = a.measure_result.method
    if getattr(a.contact_set, "torsion", None) is not None:
        out["torsion"] = np.asarray(a.contact_set.torsion, dtype=float).tolist()
    if a.facets is not None:
        out["n_facets"] = a.facets.n_facets
    mu = np.asarray(getattr(a.contact_set, "mu", []), dtype=float).ravel()
    if mu.size and np.all(mu == mu[0]):
        out["friction"] = float(mu[0])
    if getattr(a, "cone_edges", None) is not None:  # a 3D analysis: the cone model
        out["space_dim"] = 3
        frictionless = a.contact_set.k > 0 and bool(np.all(a.contact_set.mu == 0))
        out["cone"] = "ray" if frictionless else "circular" if a.exact_cones else "pyramid"
        out["cone_edges"] = None if a.exact_cones else int(a.cone_edges)
        if a.exact_cones and a.fc.force_closure and a.fc.multipliers is not None:
            per = 4 if getattr(a.contact_set, "torsion", None) is not None else 3  # soft fingers: [f_n, f₁, f₂, τ_n]
            out["certificate"] = {"kind": "contact_forces", "forces": a.fc.multipliers.reshape(-1, per).tolist()}
    if obj is not None:
        out["object"] = object_reference(obj)
    if gates is not None:
        out["gates"] = gates
    return out


def verify_to_dict(v, result: Any = None) -> dict:
    """JSON form of a :class:`~icr_opt.icr.VerifyResult` (``icr-opt verify --json``).

    ``v`` None stands for a result with an empty region (no grasp to test):
    ``n_grasps`` 0, ``worst_quality`` and ``worst_grasp`` null, ``ok`` true.
    With ``result``, ``empty_regions`` lists the contacts whose region is empty.
    """
    if v is None:
        out = {"n_grasps": 0, "n_endpoint_grasps": 0, "worst_quality": None, "worst_grasp": None, "failures": 0,
               "threshold": None if result is None else float(result.quality_threshold), "allowance": 0.0,
               "ok": True}
    else:
        out = {"n_grasps": v.n_grasps, "n_endpoint_grasps": v.n_endpoint_grasps, "worst_quality": v.worst_quality,
               "worst_grasp": grasp_to_dict(v.worst_grasp), "failures": v.failures, "threshold": v.threshold,
               "allowance": v.allowance, "ok": v.ok, "method": v.method}
    if result is not None:
        out["empty_regions"] = [c for c, r in enumerate(result.regions) if r.size == 0]
    return out


def regions_csv(result, obj: Any) -> str:
    """CSV text of a result's regions (``solve --csv``): a header, then one row per region sample.

    2D: ``contact, link, index, x, y, nx, ny`` (samples in contour order from
    each region's ``start``); 3D: ``contact, link, index, x, y, z, nx, ny, nz``
    (vertices in index order).  Floats are written so that they read back
    exactly.
    """
    import csv
    import io as _io

    rows = result.csv_rows(obj)
    axes = ("x", "y", "z") if getattr(obj, "space_dim", 2) == 3 else ("x", "y")
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["contact", "link", "index", *axes, *(f"n{a}" for a in axes)])
    w.writerows(rows)
    return buf.getvalue()
