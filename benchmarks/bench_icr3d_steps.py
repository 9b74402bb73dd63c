"""Benchmark: each step of a 3D ICR call against a lean reimplementation of the C++ ICR library's steps.

icrcpp (C++, Eigen, libqhullcpp, libobj) cannot be built here, so the
reference is ``icr_reference3d.py``: its steps in lean numpy (see that
module).  Meshes: cans of 40 sections subdivided 3, 4 and 5 times (5,122,
20,482 and 81,922 vertices; the KIT object meshes are not in the
repository), written to OBJ files; one FC grasp of 4 contacts per mesh
(``find_fc_grasp_3d``, seed 0), μ 0.5, 8 cone edges, rule ``primitive``,
``fraction`` 0.5.  Steps, CPU seconds (``time.process_time``), best of
``repeat`` runs each:

* *OBJ loading*: ``mesh_from_file`` (trimesh, then the mesh's checks, normals
  and edges) against ``load_obj``;
* *tables* (the first ICR call's per-vertex tables): before, the full tables
  ``link_force_maps`` + ``link_pyramids`` (what every first call built);
  after, the first ``compute_icrs`` minus a warm one on a fresh object (the
  rows the growth asks for, built lazily); reference ``pyramid_table`` of
  every vertex (icrcpp builds each finger's wrench cones at every point);
* *zones*: ``icr_zones.region_setup`` (options, contact set, FC, Q₀ by
  Qhull, the zones), what a warm ``compute_icrs`` runs first, against
  ``search_zones``; *growth*: a warm ``compute_icrs``' CPU time minus that
  (the growth of every region and the result) against ``grow``.

The regions are compared too (same vertex sets, or how many differ).  Run:
``python benchmarks/bench_icr3d_steps.py [--quick] [--json]``.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import icr_reference3d as ref  # noqa: E402
from _common import cli  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from icr_opt.icr import compute_icrs  # noqa: E402
from icr_opt.icr_zones import region_setup  # noqa: E402
from icr_opt.io.objects3d import object3d_from_dict  # noqa: E402
from icr_opt.mesh import mesh_from_file  # noqa: E402
from icr_opt.search_mesh import find_fc_grasp_3d  # noqa: E402
from icr_opt.tolerance import DEFAULT  # noqa: E402
from icr_opt.wrench3d import link_force_maps, link_pyramids, pyramid_primitives  # noqa: E402

MU, EDGES, FRACTION = 0.5, 8, 0.5


def _can(subdivisions: int):
    return object3d_from_dict({"dim": 3, "friction": MU, "name": f"can{subdivisions}",
                               "links": [{"cylinder": {"radius": 0.35, "height": 1.2, "sections": 40},
                                          "subdivisions": subdivisions}]})


def _write_obj(mesh, path: Path) -> None:
    v = "\n".join(f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.tolist())
    f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces.tolist())
    path.write_text(v + "\n" + f + "\n", encoding="utf-8")


def _cpu(fn, repeat: int) -> tuple:
    """(best CPU seconds over ``repeat`` calls, last result)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t)
    return best, out


def _case(sub: int, repeat: int, tmp: Path) -> dict:
    obj = _can(sub)
    mesh = obj.links[0]
    path = tmp / f"can{sub}.obj"
    _write_obj(mesh, path)
    grasp = find_fc_grasp_3d(obj, [4], seed=0).grasp
    pairs = grasp.pairs()
    row: dict = {"vertices": int(mesh.size)}
    row["load_ours"], _ = _cpu(lambda: mesh_from_file(str(path)), repeat)
    row["load_ref"], (v, _, n, csr) = _cpu(lambda: ref.load_obj(str(path)), repeat)

    def full_tables():
        fresh = _can(sub)
        t = time.process_time()
        link_force_maps(fresh, 0), link_pyramids(fresh, 0, MU, EDGES)
        return time.process_time() - t

    def lazy_first_call():
        fresh = _can(sub)
        t = time.process_time()
        compute_icrs(fresh, grasp, fraction=FRACTION, cone_edges=EDGES)
        first = time.process_time() - t
        t = time.process_time()
        res = compute_icrs(fresh, grasp, fraction=FRACTION, cone_edges=EDGES)
        return first - (time.process_time() - t), res

    row["tables_before"] = min(full_tables() for _ in range(repeat))
    firsts = [lazy_first_call() for _ in range(repeat)]
    row["tables_after"] = min(f for f, _ in firsts)
    row["tables_ref"], table = _cpu(lambda: ref.pyramid_table(v, n, obj.origin, MU, EDGES), repeat)
    compute_icrs(obj, grasp, fraction=FRACTION, cone_edges=EDGES)  # warm: tables built
    row["zones_ours"], _ = _cpu(lambda: region_setup(obj, grasp, FRACTION, "primitive", "hull", "auto", None, DEFAULT,
                                                     None, EDGES), repeat)
    total, last = _cpu(lambda: compute_icrs(obj, grasp, fraction=FRACTION, cone_edges=EDGES), repeat)
    row["growth_ours"] = total - row["zones_ours"]  # the call's CPU time but its setup: growth and result
    warm = [last]
    prims = pyramid_primitives(link_force_maps(obj, 0)[[j for _, j in pairs]], MU, EDGES)
    row["zones_ref"], (zones, q) = _cpu(lambda: ref.search_zones(prims, FRACTION), repeat)
    row["growth_ref"], regions = _cpu(lambda: [ref.grow(csr, table, zones[c], q, j) for c, (_, j) in enumerate(pairs)],
                                      repeat)
    ours = warm[-1].regions
    row["regions_equal"] = all(np.array_equal(a.indices, b) for a, b in zip(ours, regions))
    row["region_sizes"] = [len(r.indices) for r in ours]
    row["region_sizes_ref"] = [len(r) for r in regions]
    row["q_rel_diff"] = abs(q - warm[-1].quality_threshold) / warm[-1].quality_threshold
    return row


def run(quick: bool = False) -> dict:
    subs, repeat = ((3, 4), 2) if quick else ((3, 4, 5), 3)
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as d:
        rows = [_case(s, repeat, Path(d)) for s in subs]
    load.append(os.getloadavg()[0])
    return {"rows": rows, "repeat": repeat, "load_1min": load, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def markdown(res: dict) -> str:
    out = ["### 3D ICR steps against a lean reimplementation of icrcpp's (`bench_icr3d_steps.py`)", "",
           f"`python benchmarks/bench_icr3d_steps.py`, {res['date']}, best of {res['repeat']}, CPU ms; 1-minute load"
           f" average {res['load_1min'][0]:.1f}–{res['load_1min'][1]:.1f}.  Reference: `benchmarks/icr_reference3d.py`"
           " (icrcpp's steps in lean numpy; icrcpp itself cannot be built here).  Ratio = ours / reference.", "",
           "| vertices | OBJ load ours / ref (ratio) | tables before / after / ref (ratio before → after) |"
           " zones ours / ref (ratio) | growth ours / ref (ratio) | regions equal (sizes) |",
           "|---|---|---|---|---|---|"]
    for r in res["rows"]:
        ms = {k: 1e3 * v for k, v in r.items() if isinstance(v, float)}
        out.append(
            f"| {r['vertices']} | {ms['load_ours']:.1f} / {ms['load_ref']:.1f} ({r['load_ours'] / r['load_ref']:.2f}) |"
            f" {ms['tables_before']:.1f} / {ms['tables_after']:.1f} / {ms['tables_ref']:.1f}"
            f" ({r['tables_before'] / r['tables_ref']:.2f} → {r['tables_after'] / r['tables_ref']:.2f}) |"
            f" {ms['zones_ours']:.1f} / {ms['zones_ref']:.1f} ({r['zones_ours'] / r['zones_ref']:.2f}) |"
            f" {ms['growth_ours']:.1f} / {ms['growth_ref']:.1f} ({r['growth_ours'] / r['growth_ref']:.2f}) |"
            f" {r['regions_equal']} ({r['region_sizes']} vs {r['region_sizes_ref']}) |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
