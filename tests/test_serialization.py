"""Serialization lives in io.py: every result the command line writes reads back equal.

Each ``x_to_dict`` / ``x_from_dict`` pair of :mod:`icr_opt.io` is tested on
random objects and grasps: the JSON text of ``from_dict(to_dict(x))`` is the
same text, and the rebuilt object has the same grasp, regions and numbers.
The written JSON keeps every key of the earlier releases (fields are only
added).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import fc_cases, fixed, random_cases

import icr_opt
from icr_opt.analysis import analyze_grasp
from icr_opt.errors import InputError
from icr_opt.icr import RULES, compute_icrs, verify_icrs
from icr_opt.io import (
    analysis_from_dict,
    analysis_to_dict,
    dumps,
    grasp_from_dict,
    grasp_to_dict,
    icr_result_from_dict,
    icr_result_to_dict,
    search_from_dict,
    search_to_dict,
    solution_from_dict,
    solution_to_dict,
    verify_from_dict,
    verify_to_dict,
)
from icr_opt.optimize import solve
from icr_opt.search import find_fc_grasp


def _json(d: dict) -> dict:
    """What a file holds: the dict after one trip through JSON text."""
    return json.loads(dumps(d))


def _same_regions(a, b) -> None:
    assert len(a.regions) == len(b.regions)
    for r, s in zip(a.regions, b.regions):
        assert (r.link, r.contact_index, r.start, r.stop, r.redundant) == (s.link, s.contact_index, s.start, s.stop,
                                                                            s.redundant)
        assert np.array_equal(r.indices, s.indices) and r.arc_length == s.arc_length
        assert np.array_equal(r.end_points, s.end_points)


@fixed(50)
@given(fc_cases(max_links=3), st.sampled_from(RULES), st.sampled_from([0.3, 0.5, 0.8, 1.0]))
def test_icr_result_reads_back_equal_on_random_objects(case, rule, fraction):
    res = compute_icrs(case.obj, case.grasp, fraction=fraction, rule=rule, allow_unreachable=True)
    written = _json(icr_result_to_dict(res, case.obj))
    back = icr_result_from_dict(written, case.obj, "r.json")
    assert _json(icr_result_to_dict(back, case.obj)) == written
    assert back.grasp == res.grasp and back.quality == res.quality
    assert back.quality_threshold == res.quality_threshold and back.fraction == res.fraction
    assert (back.rule, back.backend, back.basis, back.mu) == (res.rule, res.backend, res.basis, res.mu)
    assert back.n_zones == res.n_zones and back.timings == res.timings
    _same_regions(back, res)


@fixed(60)
@given(random_cases(max_links=3))
def test_certify_result_reads_back_equal_on_random_grasps(case):
    a = analyze_grasp(case.obj, case.grasp)
    written = _json(analysis_to_dict(a, case.obj))
    back = analysis_from_dict(written, case.obj, "c.json")
    assert _json(analysis_to_dict(back, case.obj)) == written
    assert back.grasp == a.grasp and back.force_closure == a.force_closure and back.quality == a.quality


@pytest.mark.parametrize("name", ["paper_ex2", "four_bar", "frictionless_polygon"])
def test_certify_result_reads_back_equal_with_the_conic_backend(name):
    obj = icr_opt.load_object(name)
    g = find_fc_grasp(obj, seed=2).grasp
    a = analyze_grasp(obj, g, backend="conic", mu=None)
    written = _json(analysis_to_dict(a, obj, gates={"passed": True, "failed": []}))
    assert written["gates"] == {"passed": True, "failed": []} and written["friction"] == obj.friction
    back = analysis_from_dict(written, obj)
    again = _json(analysis_to_dict(back, obj))
    assert again == {k: v for k, v in written.items() if k != "gates"}


def test_certify_result_records_the_friction_it_used():
    obj = icr_opt.load_object("paper_ex1")
    g = find_fc_grasp(obj, seed=0).grasp
    a = analyze_grasp(obj, g, mu=0.8)
    written = _json(analysis_to_dict(a, obj))
    assert written["friction"] == 0.8
    back = analysis_from_dict(written, obj)
    assert back.quality == a.quality != analyze_grasp(obj, g).quality


def test_an_edited_certify_result_is_refused_naming_the_field():
    obj = icr_opt.load_object("paper_ex1")
    a = analyze_grasp(obj, find_fc_grasp(obj, seed=0).grasp)
    written = _json(analysis_to_dict(a, obj))
    with pytest.raises(InputError, match=r"c\.json: quality: .*differs"):
        analysis_from_dict({**written, "quality": written["quality"] * 1.01}, obj, "c.json")
    with pytest.raises(InputError, match=r"c\.json: force_closure"):
        analysis_from_dict({**written, "force_closure": False}, obj, "c.json")
    with pytest.raises(InputError, match=r"c\.json: object: .*paper_ex2"):
        analysis_from_dict({**written, "object": "paper_ex2"}, obj, "c.json")
    with pytest.raises(InputError, match=r"c\.json: margin: .*differs"):
        analysis_from_dict({**written, "margin": written["margin"] + 0.01}, obj, "c.json")
    with pytest.raises(InputError, match=r"c\.json: margin"):
        analysis_from_dict({**written, "margin": "big"}, obj, "c.json")


@pytest.mark.parametrize("name, seed", [("paper_ex1", 0), ("paper_ex4", 1), ("slider", 2), ("palm_two_fingers", 3)])
def test_solution_reads_back_equal(name, seed):
    obj = icr_opt.load_object(name)
    sol = solve(obj, seed=seed)
    written = _json(solution_to_dict(sol, obj))
    assert written["object"] == name and "search" in written
    back = solution_from_dict(written, obj, "s.json")
    assert _json(solution_to_dict(back, obj)) == written
    assert back.grasp == sol.grasp and back.search.initial_grasp == sol.search.initial_grasp
    assert (back.search.iterations, back.search.restarts, back.search.seed) == (sol.search.iterations,
                                                                                sol.search.restarts, sol.search.seed)
    assert back.search.quality == sol.search.quality
    _same_regions(back.icrs, sol.icrs)


def test_optimized_solution_reads_back_with_its_first_grasp():
    obj = icr_opt.load_object("paper_ex4")
    sol = solve(obj, seed=1, optimize="regions", budget=30.0, max_evaluations=12)
    written = _json(solution_to_dict(sol, obj))
    back = solution_from_dict(written, obj, "o.json")
    assert _json(solution_to_dict(back, obj)) == written
    assert back.first.grasp == sol.first.grasp and back.grasp == sol.grasp
    assert back.summary() == sol.summary() and back.moves == sol.moves
    _same_regions(back.first, sol.first)


def test_search_result_reads_back_equal():
    obj = icr_opt.load_object("paper_ex3")
    s = find_fc_grasp(obj, seed=5, improve=2)
    back = search_from_dict(_json(search_to_dict(s)), s.grasp, obj)
    assert search_to_dict(back) == search_to_dict(s)
    assert back.initial_grasp == s.initial_grasp and back.grasp == s.grasp
    assert (back.quality, back.quality_at_fc, back.improve_rounds) == (s.quality, s.quality_at_fc, s.improve_rounds)


def test_verify_result_reads_back_equal():
    obj = icr_opt.load_object("paper_ex2")
    res = compute_icrs(obj, find_fc_grasp(obj, seed=1).grasp)
    v = verify_icrs(obj, res, samples=20)
    written = _json(verify_to_dict(v, res))
    assert written["empty_regions"] == [] and written["ok"] is True
    back = verify_from_dict(written)
    assert verify_to_dict(back) == {k: v for k, v in written.items() if k != "empty_regions"}
    with pytest.raises(InputError, match=r"v\.json: worst_quality"):
        verify_from_dict({**written, "worst_quality": "low"}, "v.json")


@pytest.mark.parametrize("name", ["paper_ex1", "rigid_ellipse"])
def test_snapped_grasp_reads_back_equal_with_its_requested_points(name):
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(7)
    contacts = []
    for link in range(obj.n_links):
        for j in rng.choice(obj.links[link].size, size=2, replace=False):
            contacts.append({"link": link, "point": (obj.links[link].points[j] + rng.normal(0, 0.01, 2)).tolist()})
    g = icr_opt.Grasp(contacts).resolve(obj)
    written = _json(grasp_to_dict(g, obj))
    back = grasp_from_dict(written, "g.json")
    assert back == g and all(c.snap_distance > 0 for c in back.contacts)
    assert _json(grasp_to_dict(back, obj)) == written


def test_requested_point_without_its_snap_distance_is_refused():
    row = {"link": 0, "index": 3, "point": [0, 0], "normal": [1, 0], "requested_point": [0.1, 0]}
    with pytest.raises(InputError, match=r"g\.json: contacts\[0\]: .*snap_distance"):
        grasp_from_dict({"contacts": [row]}, "g.json")


# Keys the JSON of earlier releases had: a reader of those files must keep finding them.
_SOLVE_KEYS = {"force_closure", "quality", "quality_threshold", "fraction", "rule", "backend", "basis", "friction",
               "grasp", "regions", "n_zones", "timings", "object", "search"}
_REGION_KEYS = {"link", "contact_index", "indices", "start", "stop", "size", "arc_length", "end_points", "redundant"}
_SEARCH_KEYS = {"initial_grasp", "quality_at_fc", "iterations", "restarts", "improve_rounds", "seconds", "seed",
                "contacts_per_link"}
_CERTIFY_KEYS = {"force_closure", "quality", "backend", "basis", "grasp", "margin", "rank", "dim", "nearest_facet",
                 "quality_bounds", "certificate", "n_facets"}
_OPT_KEYS = {"mode", "budget", "evaluations", "restarts", "seconds", "moves", "first_grasp", "quality_before",
             "quality_after", "sizes_before", "sizes_after", "smallest_arc_before", "smallest_arc_after",
             "total_arc_before", "total_arc_after"}


def test_command_line_json_keeps_every_earlier_key(tmp_path, capsys):
    from icr_opt.cli import main

    out = tmp_path / "r.json"
    assert main(["solve", "paper_ex2", "--out", str(out), "--quiet", "--optimize", "regions", "--budget", "0.2"]) == 0
    data = json.loads(out.read_text())
    assert _SOLVE_KEYS <= data.keys() and _SEARCH_KEYS <= data["search"].keys()
    assert all(_REGION_KEYS <= r.keys() for r in data["regions"]) and _OPT_KEYS <= data["optimization"].keys()
    assert all(isinstance(r["redundant"], bool) for r in data["regions"])  # solve checks them, also when optimizing
    capsys.readouterr()
    assert main(["certify", "paper_ex2", str(out), "--json", "--require-fc"]) == 0
    cert = json.loads(capsys.readouterr().out)
    assert _CERTIFY_KEYS | {"gates", "object"} <= cert.keys()
    assert cert["quality"] == pytest.approx(data["quality"], rel=1e-9)


def test_three_d_result_reader_refuses_duplicate_region_indices():
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object("box_3d")
    from icr_opt.icr_mesh import compute_icrs_3d
    from icr_opt.search_mesh import find_fc_grasp_3d

    res = compute_icrs_3d(obj, find_fc_grasp_3d(obj, seed=0).grasp)
    written = _json(res.to_dict(obj))
    back = icr_result_from_dict(written, obj, "b.json")
    assert _json(back.to_dict(obj)) == written
    r0 = written["regions"][0]
    edited = {**written, "regions": [{**r0, "indices": r0["indices"] + r0["indices"][:1]}] + written["regions"][1:]}
    with pytest.raises(InputError, match=r"b\.json: regions\[0\]\.indices: .*twice"):
        icr_result_from_dict(edited, obj, "b.json")


@pytest.mark.parametrize("name", ["box_3d", "hinged_3d"])
def test_three_d_certify_results_read_back_equal_on_random_grasps(name):
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(11)
    for trial in range(6):
        grasp = [(link, int(rng.integers(obj.links[link].size))) for link in range(obj.n_links) for _ in range(2)]
        for backend in ("hull", "conic") if trial < 2 else ("hull",):
            a = analyze_grasp(obj, grasp, backend=backend, cone_edges=int(rng.integers(4, 9)))
            written = _json(analysis_to_dict(a, obj))
            assert written["space_dim"] == 3 and written["cone"] == ("pyramid" if backend == "hull" else "circular")
            back = analysis_from_dict(written, obj, "c.json")
            assert _json(analysis_to_dict(back, obj)) == written and back.grasp == a.grasp


@pytest.mark.parametrize("name", ["four_bar", "slider", "palm_two_fingers", "frictionless_pair"])
def test_icr_results_read_back_equal_on_jointed_objects(name):
    obj = icr_opt.load_object(name)
    for seed in range(3):
        g = find_fc_grasp(obj, seed=seed).grasp
        for rule in RULES:
            res = compute_icrs(obj, g, rule=rule)
            written = _json(icr_result_to_dict(res, obj))
            back = icr_result_from_dict(written, obj, "r.json")
            assert _json(icr_result_to_dict(back, obj)) == written
            _same_regions(back, res)


def test_regions_csv_rows_are_the_region_samples_in_contour_order():
    import csv
    import io as _io

    from icr_opt.io import regions_csv

    obj = icr_opt.load_object("paper_ex4")
    res = compute_icrs(obj, find_fc_grasp(obj, seed=3).grasp)
    rows = list(csv.reader(_io.StringIO(regions_csv(res, obj))))
    assert rows[0] == ["contact", "link", "index", "x", "y", "nx", "ny"]
    body = rows[1:]
    assert len(body) == sum(res.sizes)
    for c, r in enumerate(res.regions):
        mine = [row for row in body if int(row[0]) == c]
        expect = [(r.start + t) % r.link_size for t in range(r.size)]
        assert [int(row[2]) for row in mine] == expect
        pts = obj.links[r.link].points[expect]
        assert np.array_equal(np.array([[float(row[3]), float(row[4])] for row in mine]).reshape(-1, 2), pts)


def test_write_outputs_writes_all_or_nothing(tmp_path):
    from icr_opt.io import write_outputs, write_text

    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    b.write_text("old")

    def fail(tmp):
        raise OSError(28, "No space left on device")

    with pytest.raises(InputError, match=r"b\.txt: cannot write: No space left"):
        write_outputs([(a, lambda tmp: write_text(tmp, "new a")), (b, fail)])
    assert not a.exists() and b.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.txt"]  # no temporary left behind
    write_outputs([(a, lambda tmp: write_text(tmp, "A")), (b, lambda tmp: write_text(tmp, "B"))])
    assert a.read_text() == "A" and b.read_text() == "B"


def test_redundant_flag_reads_back_as_written_and_a_wrong_type_is_refused():
    obj = icr_opt.load_object("paper_ex2")
    g = find_fc_grasp(obj, seed=0).grasp
    checked = compute_icrs(obj, g, redundant=True)
    for res in (checked, compute_icrs(obj, g)):  # flags checked; not checked (None, written as null)
        data = _json(icr_result_to_dict(res, obj))
        assert [r["redundant"] for r in data["regions"]] == [r.redundant for r in res.regions]
        back = icr_result_from_dict(data, obj)
        assert [r.redundant for r in back.regions] == [r.redundant for r in res.regions]
    data = _json(icr_result_to_dict(checked, obj))
    del data["regions"][1]["redundant"]  # a file without the key: not checked
    assert icr_result_from_dict(data, obj).regions[1].redundant is None
    data["regions"][0]["redundant"] = "yes"
    with pytest.raises(InputError, match=r"r\.json: regions\[0\]\.redundant: must be true, false or null"):
        icr_result_from_dict(data, obj, source="r.json")


@pytest.mark.parametrize("name, dim", [("paper_ex4", 2), ("rigid_box", 2), ("box_3d", 3)])
def test_certify_result_states_a_cone_model_only_for_surfaces(name, dim):
    """A contour grasp's analysis has no pyramid (``cone_edges`` None) and its JSON no 3D fields; a surface
    grasp's has both, with the edges asked."""
    if dim == 3:
        pytest.importorskip("trimesh")
    obj = icr_opt.load_object(name)
    g = icr_opt.find_fc_grasp(obj, seed=0).grasp
    a = analyze_grasp(obj, g, cone_edges=5)
    d = analysis_to_dict(a, obj)
    if dim == 2:
        assert a.cone_edges is None and not {"space_dim", "cone", "cone_edges"} & set(d)
    else:
        assert a.cone_edges == 5 and d["space_dim"] == 3 and d["cone_edges"] == 5
