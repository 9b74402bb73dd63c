"""URDF loading: a 100k-face mesh link read through ``load_object("x.urdf")`` against trimesh's own load.

Target (issue "Real objects"): loading the URDF takes at most 3× trimesh's
own ``trimesh.load`` of that mesh.  The mesh is a UV sphere of 158 × 158
segments (98,592 faces) written as OBJ into a temporary folder, referenced
by a one-link URDF.  Timed, best of ``repeat`` calls each, all in this run:

* ``trimesh.load(path)`` (its defaults: the mesh is processed, vertices merged),
* ``trimesh.load(path, process=False, maintain_order=True)`` (what icr_opt asks of trimesh),
* ``icr_opt.load_object(urdf)`` (yourdfpy parse, trimesh read, our checks: watertight,
  oriented, volume, normals, edge graph),
* the same with ``surface_samples=2000`` (lattice samples and their neighbour graph; no target).

Run: ``python benchmarks/bench_urdf.py [--quick] [--json]``.
"""

from __future__ import annotations

import os
import tempfile
from datetime import datetime, timezone

from _common import best_of, cli

import icr_opt

TARGET_RATIO = 3.0


def run(quick: bool = False) -> dict:
    import trimesh

    repeat = 2 if quick else 5
    with tempfile.TemporaryDirectory() as tmp:
        mesh = trimesh.creation.uv_sphere(radius=0.1, count=[158, 158])
        path = os.path.join(tmp, "sphere.obj")
        mesh.export(path)
        urdf = os.path.join(tmp, "ball.urdf")
        with open(urdf, "w") as fh:
            fh.write('<robot name="ball"><link name="ball"><collision><geometry><mesh filename="sphere.obj"/>'
                     "</geometry></collision></link></robot>")
        obj = icr_opt.load_object(urdf)
        out = {"faces": int(obj.links[0].faces.shape[0]), "vertices": int(obj.links[0].size), "repeat": repeat}
        out["trimesh_ms"] = 1e3 * best_of(lambda: trimesh.load(path), repeat)
        out["trimesh_raw_ms"] = 1e3 * best_of(lambda: trimesh.load(path, process=False, maintain_order=True), repeat)
        out["urdf_ms"] = 1e3 * best_of(lambda: icr_opt.load_object(urdf), repeat)
        out["urdf_samples_ms"] = 1e3 * best_of(lambda: icr_opt.load_object(urdf, surface_samples=2000), repeat)
        out["samples"] = int(icr_opt.load_object(urdf, surface_samples=2000).links[0].size)
    out["ratio"] = out["urdf_ms"] / out["trimesh_ms"]
    out["load_average"] = os.getloadavg()
    out["measured"] = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return out


def markdown(r: dict) -> str:
    la = ", ".join(f"{x:.2f}" for x in r["load_average"])
    return (f"## URDF loading (`bench_urdf.py`)\n\n"
            f"Measured {r['measured']} (`python benchmarks/bench_urdf.py`). A one-link URDF whose collision mesh is an OBJ of {r['faces']:,} faces ({r['vertices']:,} vertices);"
            f" best of {r['repeat']} calls each, one run; load average after: {la}.\n\n"
            "| load | ms |\n|---|---|\n"
            f"| `trimesh.load(path)` (its defaults) | {r['trimesh_ms']:.0f} |\n"
            f"| `trimesh.load(path, process=False, maintain_order=True)` | {r['trimesh_raw_ms']:.0f} |\n"
            f"| `icr_opt.load_object(urdf)` | {r['urdf_ms']:.0f} |\n"
            f"| the same with `surface_samples=2000` ({r['samples']} samples) | {r['urdf_samples_ms']:.0f} |\n\n"
            f"URDF load / trimesh's own load: **{r['ratio']:.2f}×** (target ≤ {TARGET_RATIO:g}×).\n")


if __name__ == "__main__":
    cli(run, markdown)
