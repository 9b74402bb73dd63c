"""Start-up: ``icr-opt --help``, every subcommand's ``--help`` and usage errors load no scipy, solver or plotting
library, ``import icr_opt`` none either, and every public name is still found where the docs say.

Each check runs in a fresh interpreter (``sys.modules`` of this one is full of everything the suite imported).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import icr_opt

ROOT = Path(__file__).resolve().parents[1]

#: Libraries a command may import only once it runs numerics or draws.
HEAVY = ("scipy", "cvxpy", "clarabel", "matplotlib", "trimesh", "shapely", "plotly", "dask", "pyarrow")

PROBE = r'''
import json, sys
from icr_opt.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:  # argparse: --help exits 0, a usage error 2
    code = exc.code
print(json.dumps({"code": code, "loaded": sorted({m.split(".")[0] for m in sys.modules} & set(%r))}),
      file=sys.stderr)
''' % (HEAVY,)


def _run(code: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, cwd=ROOT,
                          check=False, timeout=120)


def _probe(*args: str) -> dict:
    out = _run(PROBE, *args)
    return json.loads(out.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("args", [("--help",), ("certify", "--help"), ("solve", "--help"), ("verify", "--help"),
                                  ("batch", "--help"), ("examples", "--help"), ("--version",)])
def test_help_loads_no_numerics_library(args):
    res = _probe(*args)
    assert res["code"] == 0
    assert res["loaded"] == []


@pytest.mark.parametrize("args", [("certify", "paper_ex1", "g.json", "--mu", "x"), ("solve", "paper_ex1", "--seed", "-1"),
                                  ("nonsense",), ("verify", "paper_ex1")])
def test_usage_errors_exit_2_without_numerics_library(args):
    res = _probe(*args)
    assert res["code"] == 2
    assert res["loaded"] == []


def test_import_package_loads_no_numerics_library():
    out = _run("import json, sys, icr_opt; print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & set(%r))))"
               % (HEAVY,))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == []


def test_examples_listing_loads_no_solver():
    res = _probe("examples")
    assert res["code"] == 0
    assert not {"cvxpy", "clarabel", "matplotlib"} & set(res["loaded"])


def test_2d_certify_loads_no_3d_module_nor_solver(tmp_path):
    grasp = tmp_path / "g.json"
    grasp.write_text(json.dumps({"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 120},
                                              {"link": 1, "index": 40}, {"link": 1, "index": 120}]}),
                     encoding="utf-8")
    code = PROBE.replace('sorted({m.split(".")[0] for m in sys.modules} & set(%r))' % (HEAVY,),
                         'sorted(m for m in sys.modules if m.split(".")[0] in ("cvxpy", "clarabel", "matplotlib",'
                         ' "trimesh") or m in ("icr_opt.wrench3d", "icr_opt.mesh", "icr_opt.jobs"))')
    assert code != PROBE
    out = _run(code, "certify", "paper_ex1", str(grasp))
    res = json.loads(out.stderr.strip().splitlines()[-1])
    assert res["code"] == 0
    assert "force closure: yes" in out.stdout
    assert res["loaded"] == []


def test_every_public_name_resolves_and_star_import_gives_all():
    for name in icr_opt.__all__:
        assert getattr(icr_opt, name) is not None, name
    namespace: dict = {}
    exec("from icr_opt import *", namespace)
    assert set(icr_opt.__all__) <= set(namespace)
    assert set(icr_opt.__all__) <= set(dir(icr_opt))


def test_public_names_are_the_objects_of_their_modules():
    from icr_opt import DEFAULT_TOLERANCES, Object3D, analyze_grasp, compute_icrs, solve
    from icr_opt.analysis import analyze_grasp as analyze
    from icr_opt.icr import compute_icrs as icrs
    from icr_opt.object3d import Object3D as O3
    from icr_opt.optimize import solve as solve_fn
    from icr_opt.tolerance import DEFAULT

    assert (analyze_grasp, compute_icrs, Object3D, solve, DEFAULT_TOLERANCES) == (analyze, icrs, O3, solve_fn, DEFAULT)
    with pytest.raises(AttributeError):
        icr_opt.no_such_name  # noqa: B018


def test_submodules_are_reachable_as_attributes_after_import_icr_opt():
    out = _run("import icr_opt; print(icr_opt.io.load_object is icr_opt.load_object,"
               " icr_opt.tolerance.DEFAULT is icr_opt.DEFAULT_TOLERANCES, icr_opt.model.__name__)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True", "icr_opt.model"]


def test_moved_choices_are_found_where_they_were():
    from icr_opt import choices
    from icr_opt.icr import MAX_VERIFY_SAMPLES
    from icr_opt.icr_zones import RULES
    from icr_opt.jobs.files import BOTH
    from icr_opt.measures import MEASURES
    from icr_opt.wrench3d import DEFAULT_CONE_EDGES, MAX_CONE_EDGES

    assert RULES == ("primitive", "cone", "paper") and MEASURES == ("l1", "linf", "volume", "task")
    assert (MAX_VERIFY_SAMPLES, MAX_CONE_EDGES, DEFAULT_CONE_EDGES, BOTH) == (1_000_000, 4096, 8, "both")
    assert choices.RULES is RULES and choices.MEASURES is MEASURES
