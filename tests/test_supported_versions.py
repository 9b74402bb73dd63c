"""Both ends of the supported dependency versions are known, and CI installs as a new user does.

* pyproject.toml gives every requirement a lower bound, and ``constraints-min.txt``
  pins exactly those lower bounds (``==``): fast, pure parsing.
* ``.ci/run`` ends with the README's test command (set-up, command 2), verbatim.
* slow tier: a new virtual environment installs ``-c constraints-min.txt ".[test]"``
  (every pinned package lands at its pin) and a subset of the suite that touches
  every dependency passes there. Skipped, not failed, when pip cannot reach an index.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    tomllib = pytest.importorskip("tomli", reason="reading pyproject.toml needs tomllib (3.11+) or tomli")

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "constraints-min.txt"
# extras whose requirements constraints-min.txt pins; `dev` (notebook tools) only needs lower bounds
PINNED_EXTRAS = ("mesh", "distributed", "parquet", "threads", "urdf", "plot", "test")
# a subset that touches every pinned package: numpy/scipy (hull), cvxpy + clarabel (conic, its cvxpy
# specifications), matplotlib and the console script (CLI), shapely (polygon links), trimesh (3D),
# dask, pyarrow and tqdm (batch runs), ruff and hypothesis (lint, property tests)
MIN_SUBSET = ("tests/test_cli.py", "tests/test_cross_backend.py", "tests/test_conic_problems.py",
              "tests/test_model_io.py", "tests/test_three_d_model.py", "tests/test_three_d_certify.py",
              "tests/test_batch_cli.py", "tests/test_lint.py", "tests/test_properties.py")


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _lower_bound(req: Requirement) -> str | None:
    lows = [s.version for s in req.specifier if s.operator == ">="]
    return lows[0] if len(lows) == 1 else None


def _pinned_requirements() -> list[Requirement]:
    project = _project()
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in PINNED_EXTRAS:
        reqs += [Requirement(r) for r in project["optional-dependencies"][extra]]
    return reqs


def _constraints() -> dict[str, str]:
    pins = {}
    for line in CONSTRAINTS.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([0-9][^\s;]*)", line)
            assert m, f"constraints-min.txt: not a NAME==VERSION pin: {line!r}"
            name = canonicalize_name(m.group(1))
            assert name not in pins, f"constraints-min.txt pins {name} twice"
            pins[name] = m.group(2)
    return pins


def test_every_requirement_has_one_lower_bound_the_same_wherever_it_appears():
    project = _project()
    every = [Requirement(r) for r in project["dependencies"]]
    for reqs in project["optional-dependencies"].values():
        every += [Requirement(r) for r in reqs]
    unbounded = [str(r) for r in every if _lower_bound(r) is None]
    assert not unbounded, f"requirements without exactly one '>=' lower bound: {unbounded}"
    bounds: dict[str, set] = {}
    for r in every:
        bounds.setdefault(canonicalize_name(r.name), set()).add(Version(_lower_bound(r)))
    assert {n: b for n, b in bounds.items() if len(b) > 1} == {}


def test_constraints_min_pins_exactly_the_lower_bounds():
    wanted = {canonicalize_name(r.name): Version(_lower_bound(r)) for r in _pinned_requirements()}
    assert {name: Version(v) for name, v in _constraints().items()} == wanted


def _readme_test_command() -> str:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"^# 2\. .*\n(.+)$", readme, re.M)
    assert m, "README.md: no '# 2. ...' line followed by command 2 in the set-up section"
    return m.group(1).strip()


def test_ci_runs_the_readme_test_command_verbatim():
    lines = [l.strip() for l in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()]
    commands = [l for l in lines if l and not l.startswith("#")]
    assert commands[-1] == _readme_test_command()
    assert "python -m pytest" in commands[-1] and "pip install" in commands[-1]


_OFFLINE = re.compile(r"NewConnectionError|Max retries exceeded|Temporary failure in name resolution|"
                      r"Name or service not known|Network is unreachable|ConnectTimeout|ReadTimeout|ProxyError|"
                      r"Failed to establish a new connection|No route to host")


def _run(cmd, cwd, env, timeout):
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.mark.slow
def test_the_suite_passes_at_the_minimum_versions(tmp_path):
    """``pip install -c constraints-min.txt ".[test]"`` in a new venv, then a subset of the suite there."""
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis"))
    venv = tmp_path / "venv"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(PATH=str(venv / "bin") + os.pathsep + env.get("PATH", ""), MPLBACKEND="Agg")
    _run([sys.executable, "-m", "venv", venv], tmp_path, env, 300).check_returncode()
    python = venv / "bin" / "python"

    probe = _run([python, "-m", "pip", "download", "--no-deps", "--timeout", "20", "--retries", "1",
                  "-d", tmp_path / "probe", "tqdm==" + _constraints()["tqdm"]], tmp_path, env, 300)
    if probe.returncode != 0:
        if _OFFLINE.search(probe.stdout + probe.stderr):
            pytest.skip("pip cannot reach a package index (no network): " + probe.stderr.strip().splitlines()[-1])
        pytest.fail("pip download of one pinned package failed:\n" + probe.stdout + probe.stderr)

    install = _run([python, "-m", "pip", "install", "-c", CONSTRAINTS.name, ".[test]"], src, env, 3600)
    if install.returncode != 0 and _OFFLINE.search(install.stdout + install.stderr):
        pytest.skip("pip lost the package index during the install: " + install.stderr.strip().splitlines()[-1])
    assert install.returncode == 0, install.stdout[-5000:] + install.stderr[-5000:]

    listed = _run([python, "-m", "pip", "list", "--format", "json"], src, env, 300)
    installed = {canonicalize_name(p["name"]): p["version"] for p in json.loads(listed.stdout)}
    pins = _constraints()
    assert {n: installed.get(n) for n in pins} == pins, "constraints-min.txt pins that did not take effect"

    tests = _run([python, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-m", "not slow", *MIN_SUBSET],
                 src, env, 3600)
    assert tests.returncode == 0, tests.stdout[-8000:] + tests.stderr[-3000:]
    assert re.search(r"\d+ passed", tests.stdout.strip().splitlines()[-1]), tests.stdout[-2000:]
