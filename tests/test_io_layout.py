"""The layering of reading and writing: ``icr_opt.io`` parses schemas, the check of a result runs the algorithms.

Also: ``load_grasp(path, obj)`` resolves as the command line does, and a solve job is solved by the
function ``icr-opt solve`` calls (its backend searching too).
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

import icr_opt
from icr_opt.cli import main
from icr_opt.io import dumps, load_grasp, load_object

PACKAGE = Path(icr_opt.__file__).parent

#: Modules that run the algorithms (search, regions, certification, solvers, the command line): schema
#: code imports none of them, not even inside a function.
ALGORITHM_MODULES = ("analysis", "icr", "search", "optimize", "batch", "batch_hull", "backends", "certificates",
                     "cone_rule", "polytope", "qhull", "results_check", "jobs", "cli", "plotting",
                     "icr_mesh", "search_mesh", "plotting_mesh")


def _imported(path: Path, package: str) -> set:
    """Absolute names of the icr_opt modules that the file's import statements name (anywhere in it)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            prefix = ".".join(base + ([node.module] if node.module else []))
            out.add(prefix)
            out.update(f"{prefix}.{a.name}" for a in node.names)
    return out


def _schema_files():
    for path in sorted((PACKAGE / "io").glob("*.py")):
        yield path, "icr_opt.io"



@pytest.mark.parametrize("path,package", list(_schema_files()), ids=lambda v: getattr(v, "name", ""))
def test_io_imports_no_algorithm_module(path, package):
    names = _imported(path, package)
    bad = sorted(n for n in names for m in ALGORITHM_MODULES if n == f"icr_opt.{m}" or n.startswith(f"icr_opt.{m}."))
    assert not bad, f"{path.name} imports {bad}"


def test_importing_io_alone_loads_no_algorithm_module(tmp_path):
    """Loaded on its own (a bare package stub in place of icr_opt's __init__), icr_opt.io runs no algorithm module."""
    import subprocess
    import sys

    code = (
        "import importlib.util, sys, types\n"
        f"pkg = types.ModuleType('icr_opt'); pkg.__path__ = [{str(PACKAGE)!r}]; sys.modules['icr_opt'] = pkg\n"
        "import icr_opt.io\n"
        "icr_opt.io.load_object('paper_ex1'); icr_opt.io.dumps({'a': 1})\n"
        f"bad = sorted(m for m in sys.modules for a in {ALGORITHM_MODULES!r} if m == 'icr_opt.' + a)\n"
        "assert not bad, bad\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_checked_readers_are_found_in_io_too():
    import icr_opt.io
    import icr_opt.results_check as rc

    for name in ("icr_result_from_dict", "solution_from_dict", "analysis_from_dict", "search_from_dict",
                 "verify_from_dict", "region_from_dict", "regions_from_dict"):
        assert getattr(icr_opt.io, name) is getattr(rc, name)
    with pytest.raises(AttributeError):
        icr_opt.io.no_such_reader  # noqa: B018


def test_load_grasp_with_the_object_resolves_a_point_as_the_cli(tmp_path, capsys):
    obj = load_object("paper_ex1")
    target = obj.links[1].points[40] + [0.01, -0.02]
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 166},
                                             {"link": 1, "point": target.tolist()}, {"link": 1, "index": 2}]}))
    g = load_grasp(path, obj)
    assert g.pairs() == load_grasp(path).resolve(obj).pairs()
    assert main(["certify", "paper_ex1", str(path), "--json"]) in (0, 1)
    cli = json.loads(capsys.readouterr().out)
    assert g.pairs() == [(c["link"], c["index"]) for c in cli["grasp"]["contacts"]]
    assert g.contacts[2].snap_distance == pytest.approx(cli["grasp"]["contacts"][2]["snap_distance"])


def test_a_conic_solve_job_searches_with_conic(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"id": "c", "object": "paper_ex1", "solve": {"seed": 0}, "backend": "conic"}) + "\n"
                    + json.dumps({"id": "h", "object": "paper_ex1", "solve": {"seed": 0}, "backend": "hull"}) + "\n")
    assert main(["batch", str(jobs), "--out", "res.jsonl", "--quiet"]) == 0
    lines = {r["id"]: r for r in map(json.loads, (tmp_path / "res.jsonl").read_text().splitlines())}
    for backend, jid in (("conic", "c"), ("hull", "h")):
        assert main(["solve", "paper_ex1", "--backend", backend, "--quiet", "--out", f"{backend}.json"]) == 0
        cli = json.loads((tmp_path / f"{backend}.json").read_text())
        job = lines[jid]
        assert job["backend"] == backend
        assert job["grasp"] == cli["grasp"] and job["regions"] == cli["regions"]
        assert {k: v for k, v in job["search"].items() if k != "seconds"} == \
               {k: v for k, v in cli["search"].items() if k != "seconds"}
    capsys.readouterr()
    # on this object the two searches find different grasps: the job above did search with conic
    assert lines["c"]["grasp"] != lines["h"]["grasp"]


def test_solve_job_lines_keep_their_field_order(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"id": 1, "object": "paper_ex1", "solve": {"seed": 0}}) + "\n")
    assert main(["batch", str(jobs), "--out", "res.jsonl", "--quiet"]) == 0
    line = json.loads((tmp_path / "res.jsonl").read_text())
    keys = list(line)
    assert keys[:3] == ["id", "kind", "object"] and keys[-2:] == ["object_name", "search"]
    assert dumps(line)  # a plain JSON value
def test_cli_is_one_package_without_a_3d_twin():
    assert (PACKAGE / "cli" / "__init__.py").is_file()
    assert not (PACKAGE / "three_d").exists() and not (PACKAGE / "cli_batch.py").exists()


