"""3D benchmarks: certify a 4-contact grasp and compute its ICRs on a ~5,000-vertex mesh.

Targets (issue "3D objects"): certify ≤ 5 ms (hull, m = 8) and ≤ 20 ms
(conic, exact cones); ICRs ≤ 20 ms (rule primitive, hull).  Also the hull's
cost against the number of cone edges and the dimension (practical sizes).

Run: ``python benchmarks/bench_three_d.py [--quick] [--json]``.
"""

from __future__ import annotations

import time

import numpy as np
from _common import best_of, cli, median

from icr_opt.three_d import analyze_grasp_3d, contact_set_3d, object3d_from_dict
from icr_opt.three_d.analysis import hull_certify
from icr_opt.three_d.icr import compute_icrs_3d
from icr_opt.three_d.search import find_fc_grasp_3d, pyramid_fc_lp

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


def run(quick: bool = False) -> dict:
    obj = _can()
    n_grasps = 5 if quick else 20
    rows = []
    for seed in range(n_grasps):
        g = find_fc_grasp_3d(obj, [4], seed=seed).grasp
        rep = 3 if quick else 5
        t_hull = best_of(lambda g=g: analyze_grasp_3d(obj, g, "hull"), rep)
        t_conic = best_of(lambda g=g: analyze_grasp_3d(obj, g, "conic"), rep)
        t_icr = best_of(lambda g=g: compute_icrs_3d(obj, g, rule="primitive"), rep)
        res = compute_icrs_3d(obj, g)
        c = analyze_grasp_3d(obj, g, "conic")
        rows.append({"seed": seed, "certify_hull_ms": 1e3 * t_hull, "certify_conic_ms": 1e3 * t_conic,
                     "icr_primitive_ms": 1e3 * t_icr, "region_vertices": int(sum(r.size for r in res.regions)),
                     "conic_gap_rel": float((c.q.upper - c.q.lower) / c.q.upper)})
    summary = {k: median([r[k] for r in rows]) for k in ("certify_hull_ms", "certify_conic_ms", "icr_primitive_ms",
                                                          "region_vertices", "conic_gap_rel")}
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
        t0 = time.perf_counter()
        F = hull_certify(cs)[0]
        t_h = time.perf_counter() - t0
        t_lp = best_of(lambda cs=cs: pyramid_fc_lp(cs.points), 3)
        sizes.append({"dim": cs.dim, "contacts": cs.k, "cone_edges": m, "points": cs.k * m,
                      "hull_ms": 1e3 * t_h, "facets": F.n_facets, "fc_lp_ms": 1e3 * t_lp})
    return {"mesh_vertices": obj.links[0].size, "grasps": rows, "summary": summary, "targets": TARGETS,
            "sizes": sizes}


def markdown(res: dict) -> str:
    s = res["summary"]
    lines = ["## 3D (`bench_three_d.py`)\n",
             (f"4-contact FC grasps (found by the search, {len(res['grasps'])} seeds) on a can mesh of "
              f"{res['mesh_vertices']} vertices; best of repeated calls, median over grasps.\n"),
             "| operation | median ms | target ms |", "|---|---|---|",
             f"| certify, hull (m = 8) | {s['certify_hull_ms']:.2f} | {TARGETS['certify_hull_ms']:g} |",
             f"| certify, conic (exact cones, bounds) | {s['certify_conic_ms']:.2f} | {TARGETS['certify_conic_ms']:g} |",
             f"| ICRs, rule primitive, hull | {s['icr_primitive_ms']:.2f} | {TARGETS['icr_primitive_ms']:g} |",
             "",
             (f"Median region vertices in all: {s['region_vertices']:.0f}; median relative gap of the conic Q bounds:"
              f" {s['conic_gap_rel']:.2e}.\n"),
             "Hull cost against dimension and cone edges (one random grasp each; the FC LP for comparison):\n",
             "| d | contacts | m | points | facets | Qhull certify ms | FC LP ms |", "|---|---|---|---|---|---|---|"]
    for r in res["sizes"]:
        lines.append(f"| {r['dim']} | {r['contacts']} | {r['cone_edges']} | {r['points']} | {r['facets']} |"
                     f" {r['hull_ms']:.1f} | {r['fc_lp_ms']:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
