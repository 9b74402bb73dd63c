"""Check that the FC search takes the same paths as another revision (a speed change must change no path).

Runs ``find_fc_grasp`` on every built-in 2D example (seeds ``0..n-1``, plus
``candidate_side="origin"`` and ``improve=3`` on a few seeds) and on random
serial chains of polygons and ellipses at μ = 1e-8 … 1e6 and frictionless,
in this checkout and in ``--against REV`` (checked out into a temporary
``git worktree``, run in a subprocess), and compares per search: the path
(every evaluated grasp), iterations, restarts, the final grasp, Q, the
centroid distances, and a fingerprint of each evaluated grasp's facets
(incidences, offsets and margins to 9 digits, rank, vertices; from a spy on
the hull backend's ``compute_facets``).  Errors (``SearchFailed`` …) are
compared by message.

Run: ``python benchmarks/check_search_paths.py [--against main] [--seeds 30] [--quick]``;
exit status 1 when some search differs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

_RECORDER = r"""
import hashlib, json, sys
import numpy as np
import icr_opt
import icr_opt.backends.hull as hull
from icr_opt import link_from_ellipse, link_from_polygon, serial_object
from icr_opt.errors import IcrError
from icr_opt.search import find_fc_grasp

seeds, quick = json.loads(sys.argv[1])
record = []
real = hull.compute_facets

def spy(points, *args, **kwargs):
    F = real(points, *args, **kwargs)
    margins = np.zeros(0) if F.margins is None else np.asarray(F.margins)
    rows = sorted(zip([r.tobytes() for r in F.incidence], ["%.8e" % x for x in F.offsets], ["%.8e" % x for x in margins]))
    record.append(hashlib.md5(repr((F.n_facets, F.rank, rows, F.vertices.tolist())).encode()).hexdigest()[:12])
    return F

hull.compute_facets = spy

def one(obj, **kw):
    record.clear()
    try:
        r = find_fc_grasp(obj, **kw)
    except IcrError as exc:
        return {"error": f"{type(exc).__name__}: {exc}", "facets": list(record)}
    path = getattr(r, "path", None)  # (revisions before the path was reported: None)
    return {"path": None if path is None else [[how, list(idx)] for how, idx in path], "iterations": r.iterations, "restarts": r.restarts,
            "grasp": r.grasp.pairs(), "quality": repr(r.quality), "quality_at_fc": repr(r.quality_at_fc),
            "distances": [repr(x) for x in r.centroid_distances], "facets": list(record)}

def chain(kinds, mu, seed):
    rng = np.random.default_rng(seed)
    joints = [rng.uniform(-1, 1, size=2)]
    heading = rng.uniform(0, 2 * np.pi)
    for _ in kinds:
        heading += rng.uniform(-1.2, 1.2)
        joints.append(joints[-1] + rng.uniform(1.0, 2.0) * np.array([np.cos(heading), np.sin(heading)]))
    links = []
    for i, kind in enumerate(kinds):
        seg = joints[i + 1] - joints[i]
        c, a = 0.5 * (joints[i] + joints[i + 1]), float(np.arctan2(seg[1], seg[0]))
        half, width = 0.5 * float(np.hypot(*seg)) + rng.uniform(0.15, 0.4), rng.uniform(0.3, 0.7)
        if kind == "ellipse":
            links.append(link_from_ellipse(c, (half, width), a, 40))
            continue
        n = int(rng.integers(5, 10))
        theta = (np.arange(n) + rng.uniform(-0.3, 0.3, size=n)) / n * 2 * np.pi
        radius = rng.uniform(0.45, 1.0, size=n) if kind == "star" else np.ones(n)
        local = np.stack([half * radius * np.cos(theta), width * radius * np.sin(theta)], axis=1)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        verts = local @ R.T + c
        perimeter = float(np.linalg.norm(np.roll(verts, -1, axis=0) - verts, axis=1).sum())
        links.append(link_from_polygon(verts, perimeter / 40))
    return serial_object(links, np.array(joints), mu, "random")

out = {}
for name in icr_opt.builtin_examples():
    obj = icr_opt.load_object(name)
    if getattr(obj, "space_dim", 2) != 2:
        continue
    for s in range(seeds):
        out[f"{name}/{s}"] = one(obj, seed=s)
    for s in range(2 if quick else 4):
        out[f"{name}/{s}/origin"] = one(obj, seed=s, candidate_side="origin")
        out[f"{name}/{s}/improve"] = one(obj, seed=s, improve=3)
shapes = [("convex",), ("star",), ("ellipse",), ("convex", "star"), ("ellipse", "convex", "star"),
          ("star", "star", "convex", "ellipse")]
for i, kinds in enumerate(shapes):
    for mu in (1e-8, 1e-3, 0.3, 1.0, 1e6, 0.0):
        obj = chain(kinds, mu, 100 + i)
        for s in range(2 if quick else 6):
            out[f"random{i}/{mu:g}/{s}"] = one(obj, seed=s, max_iter=200)
print(json.dumps(out))
"""


def record(tree: Path, seeds: int, quick: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    run = subprocess.run([sys.executable, "-c", _RECORDER, json.dumps([seeds, quick])], env=env, cwd=tree,
                         capture_output=True, text=True, timeout=3600)
    if run.returncode:
        raise RuntimeError(f"recording failed in {tree}:\n{run.stderr}")
    return json.loads(run.stdout)


def compare(old: dict, new: dict) -> list:
    """(case, differing fields) for every search that differs."""
    out = []
    for case in sorted(set(old) | set(new)):
        a, b = old.get(case, {}), new.get(case, {})
        if a != b:
            out.append((case, sorted(f for f in set(a) | set(b) if a.get(f) != b.get(f))))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", default="main", help="revision to compare with (default main)")
    ap.add_argument("--seeds", type=int, default=30, help="seeds per built-in example (default 30)")
    ap.add_argument("--quick", action="store_true", help="8 seeds and fewer random searches")
    a = ap.parse_args()
    seeds = 8 if a.quick else a.seeds
    with tempfile.TemporaryDirectory(prefix="icr_paths_") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), a.against], check=True,
                       capture_output=True)
        try:
            old = record(tree, seeds, a.quick)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], capture_output=True)
    new = record(REPO, seeds, a.quick)
    diffs = compare(old, new)
    failed = sum("error" in v for v in new.values())
    print(f"{len(new)} searches ({failed} end in an error in both trees or here), {len(diffs)} differ from {a.against}")
    for case, fields in diffs[:20]:
        print(f"  {case}: {', '.join(fields)}")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
