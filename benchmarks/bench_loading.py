"""Benchmark: loading a large 2D object and a large mesh, against ``json.load`` and trimesh's own load.

* a 2D object file of 4 links given by ``points`` and ``normals``, 100k
  samples each: ``icr_opt.load_object`` against ``json.load`` of the same
  file (target ≤ 2×);
* an icosphere mesh (OBJ, 655,362 vertices): ``mesh_from_file`` (trimesh's
  load, then :func:`~icr_opt.mesh.mesh_link`'s checks, normals and
  edges) against ``trimesh.load`` of the file with the same options
  (target ≤ 3×).

Each ratio is measured inside one process (the two loads alternated,
medians).  With ``--base DIR`` the same measurement runs from an older
checkout too, alternated with this one (``git worktree add /tmp/base
COMMIT``).  Run: ``python benchmarks/bench_loading.py [--quick] [--base DIR]``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def write_object(path: Path, samples: int) -> None:
    links, joints = [], [[0.0, 0.0]]
    t = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    for i in range(4):
        pts = np.c_[1.5 * i + 0.75 + 0.9 * np.cos(t), 0.4 * np.sin(t)]
        nrm = -np.c_[0.4 * np.cos(t), 0.9 * np.sin(t)]
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        links.append({"points": pts.tolist(), "normals": nrm.tolist()})
        joints.append([1.5 * (i + 1), 0.0])
    path.write_text(json.dumps({"name": "big", "friction": 0.5, "joints": joints, "links": links}), encoding="utf-8")


def write_mesh(path: Path, subdivisions: int) -> int:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    m.export(str(path))
    return int(m.vertices.shape[0])


def one(obj_path: str, mesh_path: str, repeats: int) -> dict:
    """In this process (icr_opt from PYTHONPATH): the loads alternated, medians."""
    import trimesh

    from icr_opt.io import load_object
    from icr_opt.mesh import mesh_from_file

    t = {"json": [], "object": [], "trimesh": [], "mesh": []}
    for _ in range(repeats):
        for key, f in (("json", lambda: json.load(open(obj_path, encoding="utf-8"))),
                       ("object", lambda: load_object(obj_path)),
                       ("trimesh", lambda: trimesh.load(mesh_path, process=False, force="mesh",
                                                        maintain_order=True)),
                       ("mesh", lambda: mesh_from_file(mesh_path))):
            t0 = time.perf_counter()
            f()
            t[key].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in t.items()}
    return {"seconds": med, "object_ratio": med["object"] / med["json"], "mesh_ratio": med["mesh"] / med["trimesh"]}


def run(quick: bool = False, base: str | None = None) -> dict:
    samples, sub, repeats = (20_000, 6, 1) if quick else (100_000, 8, 3)
    roots = {"new": str(ROOT)} | ({"base": base} if base else {})
    with tempfile.TemporaryDirectory() as d:
        obj_path, mesh_path = Path(d) / "big.json", Path(d) / "sphere.obj"
        write_object(obj_path, samples)
        n_vertices = write_mesh(mesh_path, sub)
        start = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        load = [os.getloadavg()[0]]
        out = {}
        for tag, root in roots.items():  # one process per checkout, each measuring its own ratios
            p = subprocess.run([sys.executable, __file__, "--one", str(obj_path), str(mesh_path), str(repeats)],
                               env=dict(os.environ, PYTHONPATH=root), capture_output=True, text=True, check=True)
            out[tag] = json.loads(p.stdout)
            load.append(os.getloadavg()[0])
    return {"samples": samples, "vertices": n_vertices, "repeats": repeats, "start": start, "load_1min": load,
            "runs": out, "base": base}


def markdown(res: dict) -> str:
    lines = ["### Loading large objects and meshes (`bench_loading.py`)", "", f"2D object: 4 links × {res['samples']:,} samples (points and normals); mesh: icosphere OBJ,"
             f" {res['vertices']:,} vertices; {res['repeats']} alternated repeats per process, medians; started"
             f" {res['start']}, 1-minute load average {min(res['load_1min']):.1f}–{max(res['load_1min']):.1f}.", "",
             "| checkout | json.load s | load_object s | ratio (target ≤ 2) | trimesh.load s | mesh_from_file s |"
             " ratio (target ≤ 3) |", "|---|---|---|---|---|---|---|"]
    for tag, r in res["runs"].items():
        s = r["seconds"]
        name = "this branch" if tag == "new" else f"base {res['base']}"
        lines.append(f"| {name} | {s['json']:.2f} | {s['object']:.2f} | {r['object_ratio']:.2f} | {s['trimesh']:.2f} |"
                     f" {s['mesh']:.2f} | {r['mesh_ratio']:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--one":
        print(json.dumps(one(sys.argv[2], sys.argv[3], int(sys.argv[4]))))
        sys.exit(0)
    from _common import cli_with_base  # this script's folder is on sys.path

    cli_with_base(run, markdown)
