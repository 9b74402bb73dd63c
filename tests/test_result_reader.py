"""The one result reader (``icr_opt.results_check.icr_result_from_dict``) on 2D and 3D results: fields named."""

from __future__ import annotations

import copy
import json

import pytest

import icr_opt
from icr_opt.cli import main
from icr_opt.errors import InputError
from icr_opt.jobs.log import ResultLog
from icr_opt.results_check import icr_result_from_dict


def _solved(tmp_path, name: str) -> dict:
    out = tmp_path / f"{name}.json"
    assert main(["solve", name, "--seed", "0", "--out", str(out), "--quiet"]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("name", ["paper_ex1", "box_3d"])
def test_a_missing_top_level_field_is_named(tmp_path, capsys, name):
    if name == "box_3d":
        pytest.importorskip("trimesh")
    data = _solved(tmp_path, name)
    obj = icr_opt.load_object(name)
    for key in ("fraction", "quality", "quality_threshold", "grasp"):
        bad = copy.deepcopy(data)
        del bad[key]
        with pytest.raises(InputError) as exc:
            icr_result_from_dict(bad, obj, "r.json")
        assert exc.value.field == key and "r.json" in str(exc.value), str(exc.value)


def test_a_3d_results_basis_is_the_surfaces_one_and_absolute_is_refused_naming_file_and_field(tmp_path, capsys):
    pytest.importorskip("trimesh")
    data = _solved(tmp_path, "box_3d")
    obj = icr_opt.load_object("box_3d")
    tl = data["basis"]["torque_length"]
    auto = copy.deepcopy(data)
    auto["basis"] = {"kind": "auto", "torque_length": tl}
    assert icr_result_from_dict(auto, obj, "r.json").basis.kind == "relative"  # as written by solve
    absolute = copy.deepcopy(data)
    absolute["basis"] = {"kind": "absolute", "torque_length": tl}
    with pytest.raises(InputError) as exc:
        icr_result_from_dict(absolute, obj, "r.json")
    assert exc.value.field == "basis" and "r.json" in str(exc.value)


def test_forget_failed_schedules_only_ids_whose_kept_line_is_an_error(tmp_path):
    """An id with a good line and an error line keeps its good line (as retry_failed leaves it): not rescheduled."""
    out = tmp_path / "r.jsonl"
    lines = [{"id": "a", "kind": "certify", "force_closure": True},
             {"id": "a", "kind": "certify", "error": {"message": "x"}},
             {"id": "b", "kind": "certify", "error": {"message": "y"}}]
    out.write_text("".join(json.dumps(r) + "\n" for r in lines), encoding="utf-8")
    log = ResultLog(out)
    before = out.read_bytes()
    assert log.forget_failed() == 2
    keys = set(log.done)
    assert len(keys) == 1 and out.read_bytes() == before  # "a" stays done, "b" runs again; nothing written yet
    assert log.retry_failed() == 2 and set(log.done) == keys
    log.close()
