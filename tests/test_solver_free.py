"""The ``hull`` path and the solver-free modules work without cvxpy and clarabel.

A subprocess installs an import hook that refuses ``cvxpy`` and ``clarabel``
(and their submodules), then certifies a grasp, searches an FC grasp and
computes ICRs with rules ``primitive`` and ``cone`` on ``backend="hull"``;
asking for the ``conic`` backend must then be a clear ``BackendNotFound``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r'''
import json, sys

class Blocker:
    blocked = ("cvxpy", "clarabel")

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.blocked:
            raise ImportError(f"{name} is blocked by the test")
        return None

sys.meta_path.insert(0, Blocker())

import numpy as np
from icr_opt import analyze_grasp, load_object
from icr_opt.certificates import check_fc_certificate, check_separating_direction
from icr_opt.cone_rule import cone_zone_margins_closed_form
from icr_opt.errors import BackendNotFound
from icr_opt.icr import compute_icrs
from icr_opt.polytope import enumerate_facets
from icr_opt.search import find_fc_grasp

obj = load_object("paper_ex1")
found = find_fc_grasp(obj, seed=0)
res = analyze_grasp(obj, found.grasp, backend="hull")
sizes = {}
for rule in ("primitive", "cone"):
    icrs = compute_icrs(obj, found.grasp, fraction=0.5, rule=rule, backend="hull")
    sizes[rule] = [int(r.size) for r in icrs.regions]
pts = res.contact_set.points
F = enumerate_facets(np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]))
chk = check_separating_direction(pts + 10.0, -np.ones(pts.shape[1]))
try:
    analyze_grasp(obj, found.grasp, backend="conic")
    conic = "imported"
except BackendNotFound as exc:
    conic = str(exc)
print(json.dumps({"fc": bool(res.force_closure), "quality": float(res.quality), "sizes": sizes,
                  "n_facets": F.n_facets, "max_dot": chk["max_dot"], "conic": conic,
                  "loaded": sorted(m for m in sys.modules if m.split(".")[0] in ("cvxpy", "clarabel"))}))
'''


def test_hull_path_needs_no_solver():
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, cwd=ROOT, check=False,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout.strip().splitlines()[-1])
    assert data["loaded"] == []
    assert data["fc"] and data["quality"] > 0
    # every contact keeps at least its own point, and the cone rule never gives less than primitive
    assert all(s >= 1 for s in data["sizes"]["primitive"])
    assert all(c >= p for c, p in zip(data["sizes"]["cone"], data["sizes"]["primitive"]))
    assert data["n_facets"] == 3
    assert data["max_dot"] < 0
    assert "cvxpy" in data["conic"] and "pip install" in data["conic"]
