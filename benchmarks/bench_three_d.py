"""3D benchmarks: certify a 4-contact grasp and compute its ICRs on a ~5,000-vertex mesh.

Targets (issue "3D objects"): certify ≤ 5 ms (hull, m = 8) and ≤ 20 ms
(conic, exact cones); ICRs ≤ 20 ms (rule primitive, hull).  Also the hull's
cost against the number of cone edges and the dimension (practical sizes).

Each operation is timed over ``repeat`` calls per grasp (median of the
calls, then the median over grasps; the best call is reported too), through
the public API (``analyze_grasp``; ``compute_icrs`` with its default
options and with ``redundant=True``, the redundant-contact flags, which cost one more hull per contact).  The load average before and after is recorded:
the machine may be shared.

Run: ``python benchmarks/bench_three_d.py [--quick] [--json]``.
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np
from _common import best_of, cli, median

from icr_opt import analyze_grasp
from icr_opt.analysis import pyramid_certificate
from icr_opt.examples.objects3d import load_example_3d
from icr_opt.icr import compute_icrs
from icr_opt.io.objects3d import object3d_from_dict
from icr_opt.search_mesh import find_fc_grasp_3d, pyramid_fc_lp
from icr_opt.wrench3d import contact_set_3d

TARGETS = {"certify_hull_ms": 5.0, "certify_conic_ms": 20.0, "icr_primitive_ms": 20.0}


def _can():
    """A can of 40 sections subdivided 3 times: 5,122 vertices."""
    return object3d_from_dict({"dim": 3, "friction": 0.5, "name": "can5k",
                               "links": [{"cylinder": {"radius": 0.35, "height": 1.2, "sections": 40},
                                          "subdivisions": 3}]})


def _finger():
    return object3d_from_dict({"dim": 3, "friction": 0.6, "links": [
        {"capsule": {"radius": 0.15, "height": 0.7, "axis": [1, 0, 0]}},
        {"capsule": {"radius": 0.13, "height": 0.5, "center": [0.9, 0, 0], "axis": [1, 0, 0]},
         "joint": {"type": "revolute", "parent": 0, "at": [0.5, 0, 0], "axis": [0, 0, 1]}},
        {"capsule": {"radius": 0.11, "height": 0.4, "center": [1.62, 0, 0], "axis": [1, 0, 0]},
         "joint": {"type": "revolute", "parent": 1, "at": [1.3, 0, 0], "axis": [0, 0, 1]}}]})


def _times(fn, repeat: int) -> list:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def run(quick: bool = False) -> dict:
    load_before = os.getloadavg()
    obj = _can()
    n_grasps = 5 if quick else 20
    rep = 5 if quick else 9
    ops = {"certify_hull_ms": lambda g: analyze_grasp(obj, g, backend="hull"),
           "certify_conic_ms": lambda g: analyze_grasp(obj, g, backend="conic"),
           "icr_primitive_ms": lambda g: compute_icrs(obj, g, rule="primitive"),
           "icr_primitive_flags_ms": lambda g: compute_icrs(obj, g, rule="primitive", redundant=True),
           "icr_cone_ms": lambda g: compute_icrs(obj, g, rule="cone")}
    rows = []
    for seed in range(n_grasps):
        g = find_fc_grasp_3d(obj, [4], seed=seed).grasp
        row = {"seed": seed}
        for name, fn in ops.items():
            fn(g)  # warm: per-object caches (force maps, reachability)
            ts = _times(lambda fn=fn, g=g: fn(g), rep)
            row[name] = 1e3 * statistics.median(ts)
            row[name.replace("_ms", "_best_ms")] = 1e3 * min(ts)
        res = compute_icrs(obj, g)
        c = analyze_grasp(obj, g, backend="conic")
        row["region_vertices"] = int(sum(r.size for r in res.regions))
        row["conic_gap_rel"] = float((c.q.upper - c.q.lower) / c.q.upper)
        rows.append(row)
    keys = [k for k in rows[0] if k != "seed"]
    summary = {k: median([r[k] for r in rows]) for k in keys}
    summary["certify_conic_max_ms"] = max(r["certify_conic_ms"] for r in rows)
    # the closed-form cone rule on an articulated object (7 dimensions)
    hinged = load_example_3d("hinged_3d")
    gh = find_fc_grasp_3d(hinged, seed=1).grasp
    cone_art = {}
    for rule in ("primitive", "cone"):
        compute_icrs(hinged, gh, rule=rule)
        cone_art[rule + "_ms"] = 1e3 * statistics.median(_times(
            lambda r=rule: compute_icrs(hinged, gh, rule=r), 3 if quick else 5))
    # practical sizes: one Qhull call (hull certify) against cone edges and dimension, next to the FC LP
    sizes = []
    fing = _finger()
    rng = np.random.default_rng(0)
    cases = [(obj, [4], m) for m in (4, 8, 12, 16)] + [(fing, [3, 2, 2], m) for m in (4, 6, 8)]
    if quick:
        cases = cases[:2] + cases[4:5]
    for o, counts, m in cases:
        g = [(l, int(rng.integers(o.links[l].size))) for l, c in enumerate(counts) for _ in range(c)]
        cs = contact_set_3d(o, g, cone_edges=m)
        F = pyramid_certificate(cs)[0]
        t_h = best_of(lambda cs=cs: pyramid_certificate(cs), 3)
        t_lp = best_of(lambda cs=cs: pyramid_fc_lp(cs.points), 3)
        sizes.append({"dim": cs.dim, "contacts": cs.k, "cone_edges": m, "points": cs.k * m,
                      "hull_ms": 1e3 * t_h, "facets": F.n_facets, "fc_lp_ms": 1e3 * t_lp})
    return {"mesh_vertices": obj.links[0].size, "grasps": rows, "summary": summary, "targets": TARGETS,
            "repeats": rep, "hinged": cone_art, "sizes": sizes, "load_before": list(load_before),
            "load_after": list(os.getloadavg()), "utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}


def markdown(res: dict) -> str:
    s = res["summary"]
    lines = ["## 3D (`bench_three_d.py`)\n",
             (f"Measured {res['utc']} UTC; load average (1, 5, 15 min) {_load(res['load_before'])} before and"
              f" {_load(res['load_after'])} after.  4-contact FC grasps (found by the search,"
              f" {len(res['grasps'])} seeds) on a can mesh of {res['mesh_vertices']} vertices; each operation"
              f" called {res['repeats']} times per grasp: median of the calls, then median over the grasps"
              " (best call in brackets).\n"),
             "| operation | median ms (best) | target ms |", "|---|---|---|",
             f"| certify, hull (m = 8) | {s['certify_hull_ms']:.2f} ({s['certify_hull_best_ms']:.2f}) |"
             f" {TARGETS['certify_hull_ms']:g} |",
             f"| certify, conic (exact cones, bounds) | {s['certify_conic_ms']:.2f} ({s['certify_conic_best_ms']:.2f})"
             f" | {TARGETS['certify_conic_ms']:g} |",
             f"| ICRs, rule primitive, hull | {s['icr_primitive_ms']:.2f}"
             f" ({s['icr_primitive_best_ms']:.2f}) | {TARGETS['icr_primitive_ms']:g} |",
             f"| the same with the redundant-contact flags (`redundant=True`, what `icr-opt solve` does) |"
             f" {s['icr_primitive_flags_ms']:.2f} ({s['icr_primitive_flags_best_ms']:.2f}) | – |",
             f"| ICRs, rule cone, hull (closed form) | {s['icr_cone_ms']:.2f} ({s['icr_cone_best_ms']:.2f}) | – |",
             "",
             (f"Slowest grasp for conic certify: {s['certify_conic_max_ms']:.1f} ms.  Median region vertices in all:"
              f" {s['region_vertices']:.0f}; median relative gap of the conic Q bounds: {s['conic_gap_rel']:.2e}."
              f"  Articulated (hinged_3d, 7 dimensions, seed 1, no redundant flags): ICRs rule primitive"
              f" {res['hinged']['primitive_ms']:.1f} ms, rule cone {res['hinged']['cone_ms']:.1f} ms.\n"),
             "Hull cost against dimension and cone edges (one random grasp each, best of 3 calls; the FC LP for comparison):\n",
             "| d | contacts | m | points | facets | Qhull certify ms | FC LP ms |", "|---|---|---|---|---|---|---|"]
    for r in res["sizes"]:
        lines.append(f"| {r['dim']} | {r['contacts']} | {r['cone_edges']} | {r['points']} | {r['facets']} |"
                     f" {r['hull_ms']:.1f} | {r['fc_lp_ms']:.2f} |")
    return "\n".join(lines) + "\n"


def _load(avg) -> str:
    return ", ".join(f"{x:.2f}" for x in avg)


if __name__ == "__main__":
    cli(run, markdown)
