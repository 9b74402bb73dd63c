"""Regions a user can read and use: arc lengths, CSV, absolute thresholds, redundancy, optimized regions,
and ``certify`` as a CI gate through the installed console script."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import reference_buried

import icr_opt
from icr_opt import IcrError
from icr_opt.icr import compute_icrs, verify_icrs
from icr_opt.optimize import region_score, solve
from icr_opt.search import find_fc_grasp

ROOT = Path(__file__).resolve().parents[1]


def console(args, cwd):
    """Run the installed ``icr-opt`` console script against this checkout."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    exe = Path(sys.executable).with_name("icr-opt")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "icr_opt"]
    return subprocess.run(cmd + [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


# --- region geometry --------------------------------------------------------------------------------

def test_arc_length_and_end_points_are_measured_along_the_contour(examples):
    for name in ("paper_ex1", "paper_ex4", "rigid_ellipse"):
        obj = examples[name]
        res = compute_icrs(obj, find_fc_grasp(obj, seed=1).grasp, fraction=0.3)
        for r in res.regions:
            P = obj.links[r.link].points
            m = P.shape[0]
            walk, j, length = [r.start], r.start, 0.0
            while j != r.stop:  # walk the contour from start to stop, one sample at a time
                nxt = (j + 1) % m
                length += float(np.hypot(*(P[nxt] - P[j])))
                j = nxt
                walk.append(j)
            assert sorted(walk) == r.indices.tolist()
            assert r.arc_length == pytest.approx(length, rel=1e-12, abs=1e-15)
            np.testing.assert_array_equal(r.end_points, P[[r.start, r.stop]] if r.size > 1 else P[[r.start]])
            d = r.to_dict()
            assert d["arc_length"] == r.arc_length and d["end_points"] == r.end_points.tolist()


def test_arc_length_on_a_straight_edge_is_samples_minus_one_times_spacing():
    L = icr_opt.link_from_polygon([[0, 0], [10, 0], [10, 1], [0, 1]], 0.25)
    obj = icr_opt.serial_object([L], None, 0.6)
    g = [(0, L.nearest_index(p)[0]) for p in ((5, 0), (5, 1), (0, 0.5), (10, 0.5))]
    for r in compute_icrs(obj, g, fraction=0.2).regions:
        if r.size < 5:  # contacts on the short sides
            continue
        P = L.points[r.indices]
        if np.ptp(P[:, 1]) == 0:  # the whole region on one long side
            assert r.arc_length == pytest.approx(0.25 * (r.size - 1), rel=1e-12)


def test_csv_has_one_row_per_region_sample(tmp_path, examples):
    obj = examples["paper_ex3"]
    out = tmp_path / "regions.csv"
    r = console(["solve", "paper_ex3", "--quiet", "--seed", "2", "--csv", out, "--out", tmp_path / "r.json"], tmp_path)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    data = json.loads((tmp_path / "r.json").read_text())
    assert len(rows) == sum(reg["size"] for reg in data["regions"])
    for c, reg in enumerate(data["regions"]):
        mine = [row for row in rows if int(row["contact"]) == c]
        assert sorted(int(row["index"]) for row in mine) == reg["indices"]
        for row in mine:
            link, j = int(row["link"]), int(row["index"])
            assert link == reg["link"]
            assert [float(row["x"]), float(row["y"])] == obj.links[link].points[j].tolist()
            assert [float(row["nx"]), float(row["ny"])] == obj.links[link].normals[j].tolist()
    # solve always marks redundant contacts (the library's compute_icrs only with redundant=True)
    pairs = [(c["link"], c["index"]) for c in data["grasp"]["contacts"]]
    for c, reg in enumerate(data["regions"]):
        rest = icr_opt.analyze_grasp(obj, pairs[:c] + pairs[c + 1:])
        assert reg["redundant"] is (rest.force_closure and rest.quality >= data["quality_threshold"])


def test_an_unusable_csv_path_is_refused_before_any_work(tmp_path):
    r = console(["solve", "paper_ex2", "--csv", tmp_path / "missing" / "r.csv"], tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "missing" in r.stderr
    assert "searching" not in r.stderr


# --- thresholds and redundancy ----------------------------------------------------------------------

def test_min_quality_sets_q_and_lower_thresholds_give_larger_regions(examples):
    obj = examples["paper_ex2"]
    g = find_fc_grasp(obj, seed=3).grasp
    q0 = icr_opt.analyze_grasp(obj, g).quality
    prev = None
    for q in (0.9 * q0, 0.5 * q0, 0.1 * q0):
        res = compute_icrs(obj, g, min_quality=q)
        assert res.quality_threshold == q and res.min_quality == q and res.fraction == pytest.approx(q / q0)
        assert verify_icrs(obj, res, samples=30).ok
        if prev is not None:
            for a, b in zip(prev.regions, res.regions):
                assert set(a.indices.tolist()) <= set(b.indices.tolist())
        prev = res
    with pytest.raises(IcrError, match="above the grasp's quality"):
        compute_icrs(obj, g, min_quality=1.01 * q0)


def test_redundant_must_be_a_bool(examples):
    g = find_fc_grasp(examples["paper_ex2"], seed=0).grasp
    for bad in ("yes", 1, None):
        with pytest.raises(icr_opt.InputError, match="redundant must be True or False"):
            compute_icrs(examples["paper_ex2"], g, redundant=bad)


def test_redundant_flags_match_removing_each_contact(examples):
    obj = examples["rigid_box"]
    seen = set()
    for seed in range(6):
        g = find_fc_grasp(obj, [5], seed=seed).grasp
        res = compute_icrs(obj, g, fraction=0.3, redundant=True)
        pairs = g.pairs()
        for c, r in enumerate(res.regions):
            rest = icr_opt.analyze_grasp(obj, pairs[:c] + pairs[c + 1:])
            expect = rest.force_closure and rest.quality >= res.quality_threshold
            assert r.redundant == expect
            assert r.to_dict()["redundant"] is expect
            seen.add(expect)
    assert seen == {True, False}, "the test needs both redundant and necessary contacts"


# --- optimized regions ------------------------------------------------------------------------------

def test_paper_mode_is_algorithm_1_then_algorithm_2(examples):
    obj = examples["paper_ex4"]
    sol = solve(obj, seed=5, fraction=0.7)
    found = find_fc_grasp(obj, seed=5)
    ref = compute_icrs(obj, found.grasp, fraction=0.7)
    assert sol.grasp == found.grasp and sol.icrs.sizes == ref.sizes and sol.first is sol.icrs
    assert sol.optimize is None and sol.evaluations == 1


@pytest.mark.parametrize("name", ["paper_ex1", "paper_ex4"])
def test_optimized_regions_are_larger_keep_q_and_pass_verify(name, examples):
    obj = examples[name]
    # max_evaluations ends the run, never the clock: the budget is only a hang guard, so the result is the same
    # on every machine (a budget in seconds would let a slow machine explore less)
    sol = solve(obj, seed=0, fraction=0.5, optimize="regions", budget=600.0, max_evaluations=120)
    assert sol.evaluations == 120
    first, best = sol.first, sol.icrs
    assert best.quality_threshold == first.quality_threshold  # the same guarantee as the paper's regions
    assert region_score(best) >= region_score(first)
    s = sol.summary()
    assert s["sizes_before"] == first.sizes and s["sizes_after"] == best.sizes
    assert s["quality_after"] == best.quality >= best.quality_threshold
    assert verify_icrs(obj, best, samples=60).ok
    for r in best.regions:
        assert not reference_buried(obj, r.link)[r.indices].any()
    assert sum(best.sizes) > sum(first.sizes)  # measured on these examples, after 120 evaluations


def test_solve_cli_reports_before_and_after(tmp_path):
    r = console(["solve", "paper_ex2", "--optimize", "regions", "--budget", "0.5", "--out", tmp_path / "r.json",
                 "--quiet"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "Q0:" in r.stdout and "region sizes:" in r.stdout
    data = json.loads((tmp_path / "r.json").read_text())
    opt = data["optimization"]
    assert opt["mode"] == "regions" and opt["budget"] == 0.5
    assert opt["sizes_after"] == [reg["size"] for reg in data["regions"]]
    v = console(["verify", "paper_ex2", tmp_path / "r.json", "--samples", "40"], tmp_path)
    assert v.returncode == 0, v.stdout + v.stderr


# --- certify as a CI gate ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def grasp_files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("gate")
    obj = icr_opt.load_object("paper_ex2")
    fc = find_fc_grasp(obj, seed=1).grasp
    q = icr_opt.analyze_grasp(obj, fc).quality
    (tmp / "fc.json").write_text(json.dumps(fc.to_dict()))
    rng = np.random.default_rng(0)
    pool = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    while True:  # a random reachable grasp that is not force closure
        pairs = [(l, int(rng.choice(pool[l]))) for l in (0, 0, 1, 2, 2)]
        if not icr_opt.analyze_grasp(obj, pairs).force_closure:
            break
    (tmp / "nonfc.json").write_text(json.dumps(icr_opt.Grasp(pairs).to_dict()))
    far = [{"link": l, "index": j} for l, j in fc.pairs()[:-1]]
    l, j = fc.pairs()[-1]
    far.append({"link": l, "point": (obj.links[l].points[j] + [0.0, 3.0]).tolist()})
    (tmp / "far.json").write_text(json.dumps({"contacts": far}))
    return tmp, q


def test_certify_require_fc_exits_1_only_for_a_grasp_that_is_not_fc(grasp_files):
    tmp, _ = grasp_files
    assert console(["certify", "paper_ex2", tmp / "fc.json", "--require-fc"], tmp).returncode == 0
    r = console(["certify", "paper_ex2", tmp / "nonfc.json", "--require-fc"], tmp)
    assert r.returncode == 1 and "FAILED" in r.stdout
    assert console(["certify", "paper_ex2", tmp / "nonfc.json"], tmp).returncode == 0  # no gate, no failure
    r = console(["certify", "paper_ex2", tmp / "nonfc.json", "--require-fc", "--json"], tmp)
    assert r.returncode == 1 and json.loads(r.stdout)["gates"]["passed"] is False


def test_certify_min_quality_compares_with_q(grasp_files):
    tmp, q = grasp_files
    assert console(["certify", "paper_ex2", tmp / "fc.json", "--min-quality", 0.99 * q], tmp).returncode == 0
    assert console(["certify", "paper_ex2", tmp / "fc.json", "--min-quality", 1.01 * q], tmp).returncode == 1
    assert console(["certify", "paper_ex2", tmp / "nonfc.json", "--min-quality", 1e-9], tmp).returncode == 1


def test_certify_max_snap_refuses_a_far_point_with_one_line(grasp_files):
    tmp, _ = grasp_files
    r = console(["certify", "paper_ex2", tmp / "far.json", "--max-snap", "0.5"], tmp)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "contacts[4].point" in r.stderr and "--max-snap" in r.stderr
    assert console(["certify", "paper_ex2", tmp / "far.json", "--max-snap", "5"], tmp).returncode == 0


def test_help_documents_the_exit_codes(tmp_path):
    for args in (["--help"], ["certify", "--help"], ["solve", "--help"]):
        r = console(args, tmp_path)
        assert r.returncode == 0 and "exit status" in r.stdout and "gate failed" in r.stdout


def test_examples_name_prints_that_examples_json(tmp_path):
    r = console(["examples", "paper_ex3"], tmp_path)
    assert r.returncode == 0
    (tmp_path / "copy.json").write_text(r.stdout)
    a, b = icr_opt.load_object(tmp_path / "copy.json"), icr_opt.load_object("paper_ex3")
    for la, lb in zip(a.links, b.links):
        np.testing.assert_array_equal(la.points, lb.points)
    r = console(["examples", "no_such_thing"], tmp_path)
    assert r.returncode == 2 and "built-ins" in r.stderr


# --- API polish -------------------------------------------------------------------------------------

def test_top_level_exports_and_short_reprs(examples):
    for name in ("find_fc_grasp", "compute_icrs", "verify_icrs", "solve", "IcrResult", "Region", "SearchResult",
                 "VerifyResult", "Solution", "figure_solution", "draw_object", "draw_grasp", "draw_regions"):
        assert name in icr_opt.__all__ and hasattr(icr_opt, name)
    obj = examples["paper_ex4"]
    found = icr_opt.find_fc_grasp(obj, seed=0)
    res = icr_opt.compute_icrs(obj, found.grasp)
    for thing in (obj, obj.links[0], found, res, res.regions[0], icr_opt.analyze_grasp(obj, found.grasp),
                  icr_opt.solve(obj)):
        text = repr(thing)
        assert len(text) < 300 and "array(" not in text, text
    assert (ROOT / "icr_opt" / "py.typed").is_file()


def test_grasp_accepts_the_json_forms(examples):
    obj = examples["paper_ex1"]
    L = obj.links[1]
    p = (L.points[30] + [0.01, 0.0]).tolist()
    rows = [{"link": 0, "index": 17}, {"link": 1, "point": p}]
    for g in (icr_opt.Grasp({"contacts": rows}), icr_opt.Grasp(rows)):
        r = g.resolve(obj)
        assert r.pairs() == [(0, 17), (1, 30)] and r.contacts[1].snap_distance == pytest.approx(0.01, abs=1e-12)
    with pytest.raises(icr_opt.InputError):
        icr_opt.Grasp([{"link": 0, "index": 1, "point": [0, 0]}])


def _run_all_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_all_under_test", ROOT / "benchmarks" / "run_all.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quick_benchmark_run_never_overwrites_the_committed_report(tmp_path, monkeypatch):
    mod = _run_all_module()
    monkeypatch.setattr(mod, "BENCHMARKS", {})  # the folder logic only; no benchmark is run
    report = ROOT / "benchmarks" / "report.md"
    before = report.read_bytes() if report.exists() else None
    with pytest.raises(SystemExit) as exc:
        mod.main(["--quick", "--out-dir", str(ROOT / "benchmarks")])
    assert exc.value.code == 2
    assert (report.read_bytes() if report.exists() else None) == before
    target = tmp_path / "new" / "folder"
    assert mod.main(["--quick", "--out-dir", str(target)]) == 0  # a missing --out-dir is created
    assert (target / "report.md").is_file() and (target / "report.json").is_file()
    (tmp_path / "file").write_text("x")
    with pytest.raises(SystemExit):
        mod.main(["--quick", "--out-dir", str(tmp_path / "file")])


@pytest.mark.parametrize("name", ["paper_ex2", "box_3d"])
def test_an_optimized_solution_carries_checked_flags_only_when_asked(name):
    if name == "box_3d":
        pytest.importorskip("trimesh")  # a mesh primitive
    # solve(optimize="regions"): with redundant=True the best grasp (recomputed after exploring without flags) and
    # the first grasp carry the flags of removing each contact and recomputing Q; without it every flag is None,
    # written as null and read back as None.  Flags never change a region.
    from icr_opt.icr import redundant_contacts_plain
    from icr_opt.io import solution_from_dict
    from icr_opt.optimize import solve

    obj = icr_opt.load_object(name)
    for redundant in (False, True):
        # budget: a hang guard only; the 12 evaluations end the run, so where it moves does not depend on the machine
        sol = solve(obj, seed=1, optimize="regions", max_evaluations=12, budget=600.0, redundant=redundant)
        assert sol.evaluations == 12
        assert sol.icrs is not sol.first  # the exploration moved, so the best grasp was recomputed
        for res in (sol.icrs, sol.first):
            flags = [r.redundant for r in res.regions]
            if redundant:
                q = res.quality_threshold
                if getattr(obj, "space_dim", 2) == 3:
                    pairs = res.grasp.pairs()
                    want = []
                    for c in range(len(pairs)):
                        rest = icr_opt.analyze_grasp(obj, pairs[:c] + pairs[c + 1:])
                        want.append(bool(rest.force_closure and rest.quality >= q * (1 - 1e-9)))
                else:
                    want = [bool(x) for x in redundant_contacts_plain(obj, res.grasp, q)]
                assert flags == want
            else:
                assert flags == [None] * len(flags)
        if sol.certified_by == "zones":  # a cover's regions are a larger box (docs/optimal_regions.md)
            plain = compute_icrs(obj, sol.icrs.grasp, min_quality=sol.first.quality_threshold)
            assert [r.indices.tolist() for r in plain.regions] == [r.indices.tolist() for r in sol.icrs.regions]
        data = json.loads(json.dumps(sol.to_dict(obj)))
        assert [r["redundant"] for r in data["regions"]] == [r.redundant for r in sol.icrs.regions]
        back = solution_from_dict(data, obj)
        assert [r.redundant for r in back.icrs.regions] == [r.redundant for r in sol.icrs.regions]
        assert [r.redundant for r in back.first.regions] == [r.redundant for r in sol.first.regions]

