"""``icr-opt solve`` then ``icr-opt verify``: no guarantee violated on any built-in example (seeds 0-5).

The default tier runs the grasps where a Qhull failure once read as "not FC"
(the 7-link chain of tests/data/serial7_*.json, hinged_3d seed 1); the slow
tier runs every built-in example, 2D and 3D, at seeds 0-5.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import icr_opt
from icr_opt.cli import main

DATA = Path(__file__).parent / "data"
BUILTINS_3D = ["box_3d", "can_3d", "hinged_3d", "finger_3d", "drawer_3d"]
BUILTINS_2D = sorted(set(icr_opt.builtin_examples()) - set(BUILTINS_3D))


def _solve_then_verify(tmp_path, capsys, obj: str, *extra: str, samples: int = 20) -> dict:
    out = tmp_path / "r.json"
    assert main(["solve", obj, "--out", str(out), "--quiet", *extra]) == 0
    capsys.readouterr()
    rc = main(["verify", obj, str(out), "--samples", str(samples), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert rc == 0, report
    assert report["failures"] == 0 and report["n_grasps"] > 0
    assert report["worst_quality"] >= report["threshold"] - report["allowance"]
    return report


def test_solve_and_verify_the_serial7_grasp_qhull_failed_on(tmp_path, capsys):
    report = _solve_then_verify(tmp_path, capsys, str(DATA / "serial7_object.json"),
                                "--grasp", str(DATA / "serial7_grasp.json"))
    assert report["threshold"] == pytest.approx(0.5 * 0.28156, rel=1e-4)


def test_solve_and_verify_hinged_3d_seed_1_with_six_edges(tmp_path, capsys):
    pytest.importorskip("trimesh")
    _solve_then_verify(tmp_path, capsys, "hinged_3d", "--seed", "1", "--cone-edges", "6")


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("name", BUILTINS_2D)
def test_solve_and_verify_every_2d_builtin(tmp_path, capsys, name, seed):
    _solve_then_verify(tmp_path, capsys, name, "--seed", str(seed), samples=100)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("name", BUILTINS_3D)
def test_solve_and_verify_every_3d_builtin(tmp_path, capsys, name, seed):
    pytest.importorskip("trimesh")
    _solve_then_verify(tmp_path, capsys, name, "--seed", str(seed), samples=10)
