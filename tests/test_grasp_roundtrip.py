"""A grasp written by icr_opt is a grasp file: results round-trip; an empty grasp is bad input."""

from __future__ import annotations

import json

import pytest

import icr_opt
from icr_opt.cli import main
from icr_opt.errors import InputError
from icr_opt.io import grasp_from_dict, load_grasp
from icr_opt.search import find_fc_grasp


@pytest.mark.parametrize("name, seed", [("paper_ex4", 0), ("paper_ex2", 3), ("four_bar", 1)])
def test_certify_json_grasp_reads_back_as_the_same_grasp(tmp_path, capsys, name, seed):
    obj = icr_opt.load_object(name)
    grasp = find_fc_grasp(obj, seed=seed).grasp
    src = tmp_path / "g.json"
    src.write_text(json.dumps(grasp.to_dict()))
    assert main(["certify", name, str(src), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    written = tmp_path / "written.json"
    written.write_text(json.dumps(first["grasp"]))  # carries point and normal beside each index
    assert load_grasp(written).pairs() == grasp.pairs()
    assert main(["certify", name, str(written), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["quality"] == first["quality"] and again["force_closure"] == first["force_closure"]


def test_snapped_contact_reads_back_by_its_index():
    obj = icr_opt.load_object("paper_ex1")
    target = obj.links[0].points[40] + [0.01, -0.02]
    g = icr_opt.Grasp([{"link": 0, "point": target.tolist()}]).resolve(obj)
    row = g.to_dict(obj)["contacts"][0]
    assert {"requested_point", "snap_distance", "normal"} <= row.keys()
    back = grasp_from_dict({"contacts": [row]})
    assert back.pairs() == g.pairs() == [(0, g.pairs()[0][1])]


def test_written_fields_without_an_index_are_refused():
    with pytest.raises(InputError, match="normal"):
        grasp_from_dict({"contacts": [{"link": 0, "point": [0, 0], "normal": [1, 0]}]}, source="g.json")


def test_empty_grasp_is_bad_input(tmp_path, capsys):
    g = tmp_path / "empty.json"
    g.write_text('{"contacts": []}')
    assert main(["certify", "paper_ex1", str(g)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "empty.json" in err[0] and "contacts" in err[0]
