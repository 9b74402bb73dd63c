"""Defects a new-user trial of the command line found, each pinned by a test."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import icr_opt
from icr_opt.cli import SNAP_WARN_FRACTION, main
from icr_opt.errors import InputError
from icr_opt.io import all_examples, read_user_file

ROOT = Path(__file__).resolve().parents[1]


def run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _empty_region_result(tmp_path, capsys):
    out = tmp_path / "paper.json"
    rc, _, _ = run(capsys, ["solve", "paper_ex1", "--rule", "paper", "--fraction", "1", "--out", out, "--quiet"])
    assert rc == 0
    data = json.loads(out.read_text())
    empty = [c for c, r in enumerate(data["regions"]) if not r["indices"]]
    assert empty, "this grasp is expected to have empty paper-rule regions"
    return out, data, empty


def test_verify_reports_empty_regions_by_file_and_field(tmp_path, capsys):
    out, data, empty = _empty_region_result(tmp_path, capsys)
    rc, text, err = run(capsys, ["verify", "paper_ex1", out])
    assert rc == 0 and err == ""
    assert str(out) in text and all(f"regions[{c}]" for c in empty)
    assert f"{len(empty)} region" in text and "nothing to re-test" in text
    rc, text, _ = run(capsys, ["verify", "paper_ex1", out, "--json"])
    v = json.loads(text)
    assert rc == 0 and v["n_grasps"] == 0 and v["empty_regions"] == empty and v["ok"] is True


def test_verify_still_refuses_an_edited_empty_region_result(tmp_path, capsys):
    out, data, empty = _empty_region_result(tmp_path, capsys)
    data["quality_threshold"] *= 0.5
    out.write_text(json.dumps(data))
    rc, text, err = run(capsys, ["verify", "paper_ex1", out])
    assert rc == 2 and text == "" and len(err.strip().splitlines()) == 1
    assert str(out) in err and "quality_threshold" in err


def test_unknown_example_lists_the_2d_and_3d_built_ins(capsys):
    rc, out, err = run(capsys, ["examples", "nope"])
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1
    for name in all_examples():
        assert name in err
    assert "box_3d" in err and "paper_ex1" in err


def test_examples_listing_is_aligned(capsys):
    rc, out, _ = run(capsys, ["examples"])
    lines = out.strip().splitlines()
    assert rc == 0 and [line.split()[0] for line in lines] == list(all_examples())
    starts = {re.match(r"\S+\s+", line).end() for line in lines}
    assert len(starts) == 1  # every description starts in the same column
    assert starts.pop() >= max(map(len, all_examples())) + 2


def test_examples_prints_a_3d_example(capsys):
    rc, out, _ = run(capsys, ["examples", "box_3d"])
    assert rc == 0 and json.loads(out)["dim"] == 3


def _far_point_grasp(tmp_path, distance):
    """An FC grasp of rigid_box whose contact 0 is asked for ``distance`` outside the box, along its normal."""
    from icr_opt.search import find_fc_grasp

    obj = icr_opt.load_object("rigid_box")
    pairs = find_fc_grasp(obj, seed=0).grasp.pairs()
    L = obj.links[0]
    j = pairs[0][1]
    far = (L.points[j] - distance * L.normals[j]).tolist()  # normals point into the link
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"contacts": [{"link": 0, "point": far}] + [{"link": 0, "index": i} for _, i in pairs[1:]]}))
    return g, float(np.linalg.norm(np.ptp(L.points, axis=0)))


def test_far_point_snap_warns_on_stderr(tmp_path, capsys):
    g, size = _far_point_grasp(tmp_path, 20.0)
    rc, out, err = run(capsys, ["certify", "rigid_box", g])
    assert rc == 0 and "snapped" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "warning" in lines[0] and str(g) in lines[0] and "contacts[0].point" in lines[0]
    assert "--max-snap" in lines[0]
    rc, out, err = run(capsys, ["certify", "rigid_box", g, "--json"])
    assert rc == 0 and "warning" in err
    snap = json.loads(out)["grasp"]["contacts"][0]["snap_distance"]
    assert snap == pytest.approx(20.0, rel=1e-6) and snap > SNAP_WARN_FRACTION * size


def test_near_point_snap_does_not_warn(tmp_path, capsys):
    g, size = _far_point_grasp(tmp_path, 0.01)
    assert 0.01 < SNAP_WARN_FRACTION * size
    rc, out, err = run(capsys, ["certify", "rigid_box", g])
    assert rc == 0 and err == ""


def test_far_point_snap_warns_in_solve_grasp_too(tmp_path, capsys):
    g, _ = _far_point_grasp(tmp_path, 5.0)
    rc, out, err = run(capsys, ["solve", "rigid_box", "--grasp", g, "--quiet"])
    assert rc == 0 and "warning" in err and "contacts[0].point" in err


def test_solve_names_the_grasp_file_when_the_given_grasp_is_not_fc(tmp_path, capsys):
    g = tmp_path / "nonfc.json"
    g.write_text(json.dumps({"contacts": [{"link": 0, "index": 0}, {"link": 0, "index": 1}, {"link": 0, "index": 2}]}))
    rc, out, err = run(capsys, ["solve", "rigid_box", "--grasp", g])
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert str(g) in err and "not force closure" in err


@pytest.mark.parametrize("command", [["certify", "paper_ex1", "GRASP"], ["solve", "paper_ex1"],
                                     ["certify", "paper_ex1", "GRASP", "--backend", "both"],
                                     ["certify", "paper_ex1", "--batch", "GRASP", "--out", "OUT"]])
def test_cone_edges_on_a_2d_object_is_refused(tmp_path, capsys, command):
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"contacts": [{"link": 0, "index": 3}, {"link": 1, "index": 5}]}))
    names = {"GRASP": str(g), "OUT": str(tmp_path / "out.jsonl")}
    argv = [names.get(a, a) for a in command] + ["--cone-edges", "6"]
    rc, out, err = run(capsys, argv)
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "--cone-edges" in err and "3D" in err
    assert not (tmp_path / "out.jsonl").exists()


def test_cone_edges_default_is_not_refused_on_2d(tmp_path, capsys):
    rc, out, _ = run(capsys, ["solve", "rigid_box", "--quiet"])
    assert rc == 0 and "FC grasp" in out


def test_singular_wording(capsys):
    rc, out, _ = run(capsys, ["solve", "rigid_box", "--quiet"])
    assert rc == 0 and "(1 link," in out and "1 links" not in out
    assert not re.search(r"\b1 points\b", out)


def test_progress_lines_come_in_stage_order_with_optimize(capsys):
    rc, _, err = run(capsys, ["solve", "paper_ex2", "--optimize", "regions", "--budget", "0.3"])
    lines = err.strip().splitlines()
    assert rc == 0
    first = next(i for i, line in enumerate(lines) if "first FC grasp after" in line)
    header = next(i for i, line in enumerate(lines) if line.startswith("optimizing regions"))
    search = next(i for i, line in enumerate(lines) if line.startswith("searching an FC grasp"))
    steps = [i for i, line in enumerate(lines) if "optimizing:" in line]
    done = next(i for i, line in enumerate(lines) if line.startswith("computed ICRs"))
    assert search < first < header < done
    assert all(header < i < done for i in steps)


def test_optimized_threshold_line_names_the_fraction_asked_for(capsys):
    rc, out, _ = run(capsys, ["solve", "paper_ex2", "--optimize", "regions", "--budget", "0.2", "--fraction", "0.4",
                              "--quiet"])
    line = next(line for line in out.splitlines() if line.startswith("FC grasp:"))
    assert rc == 0 and "q = 0.4 * the first FC grasp's Q0" in line


@pytest.mark.parametrize("command", ["certify", "solve", "verify", "batch", "examples"])
def test_every_subcommand_help_lists_the_exit_codes(capsys, command):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    out = capsys.readouterr().out
    assert exc.value.code == 0 and "exit status" in out
    for code in ("0", "1", "2"):
        assert re.search(rf"^\s+{code}\s+\S", out, re.M), code


def test_verify_help_describes_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["verify", "--help"])
    out = capsys.readouterr().out
    for flag in ("--samples", "--seed", "--backend", "--json"):
        line = next(line for line in out.splitlines() if line.strip().startswith(flag))
        block = out[out.index(line):].split("\n  -")[0]
        assert len(block.split()) > 3, flag  # the flag, its metavar and a description
    assert "empty" in out


def test_top_level_help_and_package_description_mention_3d(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "3D" in out and "2D articulated objects." not in out
    toml = (ROOT / "pyproject.toml").read_text()
    desc = re.search(r'^description = "(.*)"', toml, re.M).group(1)
    assert "3D" in desc


def test_mesh_install_hint_is_the_same_everywhere():
    readme = (ROOT / "README.md").read_text()
    three_d = (ROOT / "docs" / "three_d.md").read_text()
    mesh = (ROOT / "icr_opt" / "three_d" / "mesh.py").read_text()
    for text in (readme, three_d, mesh):
        assert 'icr_opt[mesh]' in text and '.[mesh]' in text
    assert "pip install 'icr_opt[mesh]'" not in mesh  # one quoting style, as in the README


def test_jobs_file_errors_come_from_the_one_file_reader(tmp_path):
    from icr_opt.jobs import read_jobs

    for path in (tmp_path / "missing.jsonl", tmp_path):
        with pytest.raises(InputError) as theirs:
            read_jobs(path)
        with pytest.raises(InputError) as ours:
            read_user_file(path, "JSON-lines file")
        assert str(theirs.value) == str(ours.value) and str(path) in str(ours.value)
    bad = tmp_path / "latin1.jsonl"
    bad.write_bytes(b'{"id": "\xe9"}\n')
    with pytest.raises(InputError, match="cannot read"):
        read_jobs(bad)


def test_jobs_file_lines_keep_their_numbers(tmp_path):
    from icr_opt.jobs import read_jobs

    p = tmp_path / "jobs.jsonl"
    p.write_bytes(b'{"id": "a", "object": "rigid_box", "grasp": {"contacts": []}}\r\n\r\n'
                  b'{"id": "b\xe2\x80\xa8c", "object": "rigid_box", "grasp": {"contacts": []}}\n')
    jobs = read_jobs(p)
    assert [j.line for j in jobs] == [1, 3] and jobs[1].id == "b\u2028c"


@pytest.mark.parametrize("name, seed", [("rigid_box", 9), ("rigid_ellipse", 3)])
def test_overlapping_regions_of_two_fingers_on_one_link_keep_the_guarantee(name, seed):
    """What docs/concepts.md says: regions of two contacts on one link may overlap; a grasp putting both
    fingers in the shared stretch, even on one sample, is still FC with Q >= q (each from its own region)."""
    from icr_opt.analysis import analyze_grasp
    from icr_opt.icr import compute_icrs
    from icr_opt.search import find_fc_grasp

    obj = icr_opt.load_object(name)
    res = compute_icrs(obj, find_fc_grasp(obj, seed=seed).grasp, fraction=0.1)
    pairs = [(a, b) for a in range(len(res.regions)) for b in range(a + 1, len(res.regions))
             if res.regions[a].link == res.regions[b].link
             and np.intersect1d(res.regions[a].indices, res.regions[b].indices).size]
    assert pairs, "this grasp is expected to have two overlapping regions"
    a, b = pairs[0]
    shared = np.intersect1d(res.regions[a].indices, res.regions[b].indices)
    base = [(r.link, r.contact_index) for r in res.regions]
    for j in shared.tolist():
        grasp = list(base)
        grasp[a] = grasp[b] = (res.regions[a].link, j)  # both fingers on one shared sample
        q = analyze_grasp(obj, grasp).quality
        assert q >= res.quality_threshold * (1 - 1e-9)


def test_overlapping_regions_on_one_link_are_documented():
    concepts = (ROOT / "docs" / "concepts.md").read_text()
    assert re.search(r"two (fingers|contacts) on (one|the same) link", concepts, re.I)
    assert "overlap" in concepts
