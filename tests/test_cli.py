"""The command line, in-process through ``icr_opt.cli.main`` and once or twice as ``python -m icr_opt``.

Its messages: an error is the only line on stderr, also without ``--quiet`` (progress lines never come
first, and come in stage order on success); a far snapped point warns; ``--cone-edges`` is refused on 2D;
the ``examples`` listing; every ``--help`` lists the exit codes.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import icr_opt
import icr_opt.io
from icr_opt.cli import SNAP_WARN_FRACTION, main
from icr_opt.errors import IcrError
from icr_opt.io import all_examples, load_object

ROOT = Path(__file__).resolve().parents[1]

def run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err

MAIN_DIR = Path(__file__).resolve().parents[1]


# --- a random object and grasp, generated here with explicit samples ---------------------------------

def _polygon_samples(verts, per_edge):
    """Boundary samples of a CCW convex polygon with inward normals (bisectors at the vertices)."""
    pts, nrm = [], []
    m = len(verts)
    inward = []
    for i in range(m):
        e = verts[(i + 1) % m] - verts[i]
        inward.append(np.array([-e[1], e[0]]) / np.linalg.norm(e))  # left of travel = inside for CCW
    for i in range(m):
        e = verts[(i + 1) % m] - verts[i]
        for s in range(per_edge):
            pts.append(verts[i] + e * s / per_edge)
            if s == 0:
                b = inward[i] + inward[i - 1]
                nrm.append(b / np.linalg.norm(b))
            else:
                nrm.append(inward[i])
    return np.array(pts), np.array(nrm)


def _ellipse_samples(center, a, b, angle, m):
    s = np.linspace(0, 2 * np.pi, m, endpoint=False)
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    pts = np.stack([a * np.cos(s), b * np.sin(s)], axis=1) @ R.T + center
    # gradient of (x/a)^2 + (y/b)^2 points out: (x/a^2, y/b^2) ~ (b cos s, a sin s)
    out = np.stack([b * np.cos(s), a * np.sin(s)], axis=1) @ R.T
    return pts, -out / np.linalg.norm(out, axis=1)[:, None]


@pytest.fixture(scope="module")
def generated(tmp_path_factory, ref):
    """A random 2-link object file, an FC grasp file and a non-FC grasp file, with the expected Q."""
    rng = np.random.default_rng(20240607)
    tmp = tmp_path_factory.mktemp("cli")
    cloud = rng.normal(size=(14, 2)) * [1.2, 0.8]
    verts = cloud[ConvexHull(cloud).vertices]  # CCW in 2D
    p0, n0 = _polygon_samples(verts, 6)
    p1, n1 = _ellipse_samples(np.array([3.0, 0.4]), 1.3, 0.6, float(rng.uniform(-0.5, 0.5)), 50)
    joints = np.array([[0.1, -0.2], [2.0, 0.2], [4.2, 0.7]])
    mu = float(rng.uniform(0.35, 0.7))
    obj_data = {"name": "random_pair", "friction": mu, "joints": joints.tolist(),
                "links": [{"points": p0.tolist(), "normals": n0.tolist()},
                          {"points": p1.tolist(), "normals": n1.tolist()}]}
    obj_path = tmp / "object.json"
    obj_path.write_text(json.dumps(obj_data))
    links = [(p0, n0), (p1, n1)]

    def quality_of(pairs):
        contacts = [(l, links[l][0][j], links[l][1][j]) for l, j in pairs]
        return ref.quality(ref.primitives(joints, contacts, mu))

    # contacts only on samples a finger can reach (not buried in the other link)
    from conftest import reference_buried

    loaded = icr_opt.io.object_from_dict(obj_data)
    pool = [np.flatnonzero(~reference_buried(loaded, i)) for i in range(2)]
    fc_pairs = nonfc_pairs = None
    for _ in range(20000):
        pairs = [(l, int(rng.choice(pool[l]))) for l in (0, 0, 1, 1)]
        q = quality_of(pairs)
        if q > 1e-3 and fc_pairs is None:
            fc_pairs, fc_q = pairs, q
        elif q == 0 and nonfc_pairs is None:
            nonfc_pairs = pairs
        if fc_pairs and nonfc_pairs:
            break
    assert fc_pairs is not None, "no random FC grasp found"
    # the last contact is given by a point near its sample; the CLI must snap it back
    l, j = fc_pairs[-1]
    offset = np.array([0.004, -0.003])
    rows = [{"link": a, "index": b} for a, b in fc_pairs[:-1]] + [{"link": l, "point": (links[l][0][j] + offset).tolist()}]
    grasp_path = tmp / "grasp.json"
    grasp_path.write_text(json.dumps({"contacts": rows}))
    nonfc_path = tmp / "grasp_nonfc.json"
    nonfc_path.write_text(json.dumps({"contacts": [{"link": a, "index": b} for a, b in nonfc_pairs]}))
    return {"obj": obj_path, "grasp": grasp_path, "nonfc": nonfc_path, "q": fc_q, "pairs": fc_pairs,
            "snap": float(np.linalg.norm(offset)), "links": links, "joints": joints, "mu": mu,
            "quality_of": quality_of, "tmp": tmp}


def _run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


# --- certify -------------------------------------------------------------------------------------

def test_certify_prints_independently_computed_quality(capsys, generated):
    rc, out, err = _run(capsys, ["certify", generated["obj"], generated["grasp"]])
    assert rc == 0, err
    q = float(re.search(r"quality Q: (\S+)", out).group(1))
    assert q == pytest.approx(generated["q"], rel=1e-7)
    assert "force closure: yes" in out
    # the point contact was snapped back to its sample, and the distance is shown
    l, j = generated["pairs"][-1]
    assert f"contact 3: link {l}, index {j}" in out
    assert f"snapped {generated['snap']:.3g}" in out


def test_certify_json_is_one_object_with_force_closure_and_quality(capsys, generated):
    rc, out, err = _run(capsys, ["certify", generated["obj"], generated["grasp"], "--json"])
    assert rc == 0, err
    data = json.loads(out)  # the whole output is one JSON document
    assert isinstance(data, dict)
    assert data["force_closure"] is True
    assert data["quality"] == pytest.approx(generated["q"], rel=1e-9)
    assert [(c["link"], c["index"]) for c in data["grasp"]["contacts"]] == [tuple(p) for p in generated["pairs"]]


def test_certify_non_force_closure_grasp_reports_zero_quality(capsys, generated):
    rc, out, err = _run(capsys, ["certify", generated["obj"], generated["nonfc"], "--json"])
    assert rc == 0
    data = json.loads(out)
    assert data["force_closure"] is False and data["quality"] == 0.0


def test_certify_mu_option_changes_quality_as_the_reference_does(capsys, generated, ref):
    rc, out, _ = _run(capsys, ["certify", generated["obj"], generated["grasp"], "--json", "--mu", "0.9"])
    assert rc == 0
    links, joints = generated["links"], generated["joints"]
    contacts = [(l, links[l][0][j], links[l][1][j]) for l, j in generated["pairs"]]
    expect = ref.quality(ref.primitives(joints, contacts, 0.9))
    assert json.loads(out)["quality"] == pytest.approx(expect, rel=1e-9)


def test_certify_builtin_example_by_name(capsys, tmp_path, examples):
    from icr_opt.search import find_fc_grasp
    obj = examples["paper_ex2"]
    g = find_fc_grasp(obj, seed=1).grasp
    p = tmp_path / "g.json"
    p.write_text(json.dumps(g.to_dict()))
    rc, out, _ = _run(capsys, ["certify", "paper_ex2", p, "--json"])
    assert rc == 0
    assert json.loads(out)["quality"] == pytest.approx(icr_opt.analyze_grasp(obj, g).quality, rel=1e-12)


# --- bad input: status 2, one line, no traceback ------------------------------------------------------

def _bad_inputs(generated):
    tmp = generated["tmp"]
    bad = tmp / "bad"
    bad.mkdir(exist_ok=True)
    (bad / "malformed.json").write_text("{\"friction\": 0.5,")
    data = json.loads(Path(generated["obj"]).read_text())
    data["links"][0]["normals"][0] = [0.0, 0.0]
    (bad / "zero_normal.json").write_text(json.dumps(data))
    (bad / "out_of_range.json").write_text(json.dumps({"contacts": [{"link": 0, "index": 10 ** 6}]}))
    (bad / "no_link.json").write_text(json.dumps({"contacts": [{"link": 7, "index": 0}]}))
    obj, grasp = generated["obj"], generated["grasp"]
    return {
        "malformed object": (["certify", bad / "malformed.json", grasp], "malformed.json"),
        "zero normal": (["certify", bad / "zero_normal.json", grasp], "links[0].normals"),
        "missing object": (["certify", bad / "absent.json", grasp], "absent.json"),
        "index out of range": (["certify", obj, bad / "out_of_range.json"], "contacts[0].index"),
        "missing link": (["certify", obj, bad / "no_link.json"], "contacts[0].link"),
        "solve from non-FC grasp": (["solve", obj, "--grasp", generated["nonfc"], "--quiet"], "force closure"),
        "impossible contacts": (["solve", obj, "--contacts", "3,0", "--quiet"], "--contacts:"),
        "unknown builtin": (["solve", "no_such_example", "--quiet"], "no_such_example"),
        "verify without result": (["verify", obj, bad / "absent_result.json"], "absent_result.json"),
        "negative seed": (["solve", obj, "--seed", "-1", "--quiet"], "seed"),
    }


BAD_INPUT_CASES = ["malformed object", "zero normal", "missing object", "index out of range", "missing link",
                   "solve from non-FC grasp", "impossible contacts", "unknown builtin", "verify without result",
                   "negative seed"]


@pytest.mark.parametrize("label", BAD_INPUT_CASES)
def test_bad_input_exits_2_with_one_line_on_stderr(capsys, generated, label):
    argv, needle = _bad_inputs(generated)[label]
    try:
        rc, out, err = _run(capsys, argv)
    except SystemExit as exc:  # argparse-level rejection is acceptable too, if it keeps the contract
        rc, err = exc.code, capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and needle in lines[0], err


@pytest.mark.parametrize("argv", [["solve", "{obj}", "--fraction", "1.5"], ["certify", "{obj}"], ["frobnicate"],
                                  ["solve", "{obj}", "--contacts", "a,b"]])
def test_usage_errors_exit_2_with_one_line_on_stderr(capsys, generated, argv):
    # cli.py's docstring: usage errors print one line and exit with status 2, like input errors.
    argv = [a.format(obj=generated["obj"]) for a in argv]
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


# --- solve, verify, examples --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def solved(generated):
    os.environ.setdefault("MPLBACKEND", "Agg")
    out = generated["tmp"] / "RESULT.json"
    png = generated["tmp"] / "fig.png"
    rc = main(["solve", str(generated["obj"]), "--seed", "3", "--out", str(out), "--plot", str(png), "--quiet"])
    assert rc == 0
    return out, png


def test_solve_writes_result_with_grasp_and_regions_in_grasp_order(generated, solved):
    out, _ = solved
    data = json.loads(out.read_text())
    assert data["force_closure"] is True
    links = generated["links"]
    contacts = data["grasp"]["contacts"]
    pairs = [(c["link"], c["index"]) for c in contacts]
    # Q and q recomputed independently from the generated samples
    assert data["quality"] == pytest.approx(generated["quality_of"](pairs), rel=1e-9)
    assert data["quality_threshold"] == pytest.approx(0.5 * data["quality"], rel=1e-12)
    for c in contacts:
        np.testing.assert_allclose(c["point"], links[c["link"]][0][c["index"]], atol=1e-12)
        np.testing.assert_allclose(c["normal"], links[c["link"]][1][c["index"]], atol=1e-12)
    assert len(data["regions"]) == len(contacts)
    for r, c in zip(data["regions"], contacts):
        assert r["link"] == c["link"]
        assert c["index"] in r["indices"]
        assert all(0 <= i < len(links[r["link"]][0]) for i in r["indices"])
    # default search: 2 contacts on each end link
    assert sorted(l for l, _ in pairs) == [0, 0, 1, 1]


def test_solve_writes_a_png(solved):
    _, png = solved
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 5000


def test_solve_quiet_prints_nothing_on_stderr(capsys, generated):
    rc, out, err = _run(capsys, ["solve", generated["obj"], "--seed", "4", "--quiet"])
    assert rc == 0 and err == ""
    assert "Q0 =" in out


def test_solve_from_given_grasp_uses_that_grasp(capsys, generated):
    out = generated["tmp"] / "from_grasp.json"
    rc, _, err = _run(capsys, ["solve", generated["obj"], "--grasp", generated["grasp"], "--out", out,
                               "--fraction", "0.8", "--quiet"])
    assert rc == 0, err
    data = json.loads(out.read_text())
    assert [(c["link"], c["index"]) for c in data["grasp"]["contacts"]] == [tuple(p) for p in generated["pairs"]]
    assert data["quality"] == pytest.approx(generated["q"], rel=1e-9)
    assert data["quality_threshold"] == pytest.approx(0.8 * generated["q"], rel=1e-9)


def test_verify_on_solve_result_reports_no_failures(capsys, generated, solved):
    out, _ = solved
    rc, text, err = _run(capsys, ["verify", generated["obj"], out, "--samples", "60"])
    assert rc == 0, err
    assert re.search(r"failures: 0\b", text)
    rc, text, _ = _run(capsys, ["verify", generated["obj"], out, "--samples", "30", "--json"])
    data = json.loads(text)
    assert rc == 0 and data["failures"] == 0 and data["ok"] is True and data["n_grasps"] >= 30


def test_certify_accepts_a_solve_result_as_grasp(capsys, generated, solved):
    out, _ = solved
    data = json.loads(out.read_text())
    rc, text, _ = _run(capsys, ["certify", generated["obj"], out, "--json"])
    assert rc == 0
    assert json.loads(text)["quality"] == pytest.approx(data["quality"], rel=1e-12)


def test_verify_refuses_an_inflated_threshold(capsys, generated, solved):
    # a threshold above Q0 itself cannot come from solve: refused as bad input, naming the field
    out, _ = solved
    data = json.loads(out.read_text())
    data["quality_threshold"] = 1.5 * data["quality"]
    bad = generated["tmp"] / "inflated.json"
    bad.write_text(json.dumps(data))
    rc, text, err = _run(capsys, ["verify", generated["obj"], bad, "--samples", "10", "--json"])
    assert rc == 2 and text == "" and "quality_threshold" in err and len(err.strip().splitlines()) == 1


def test_verify_rejects_a_result_whose_region_misses_its_contact(capsys, generated, solved):
    out, _ = solved
    data = json.loads(out.read_text())
    c = data["grasp"]["contacts"][0]
    data["regions"][0]["indices"] = [i for i in data["regions"][0]["indices"] if i != c["index"]] or [
        (c["index"] + 5) % len(generated["links"][c["link"]][0])]
    bad = generated["tmp"] / "tampered.json"
    bad.write_text(json.dumps(data))
    rc, _, err = _run(capsys, ["verify", generated["obj"], bad])
    assert rc == 2 and "regions[0].indices" in err and len(err.strip().splitlines()) == 1


def test_examples_lists_every_builtin(capsys):
    rc, out, _ = _run(capsys, ["examples"])
    assert rc == 0
    listed = [line.split()[0] for line in out.strip().splitlines()]
    from icr_opt.examples.objects3d import EXAMPLES_3D

    assert listed == list(icr_opt.builtin_examples()) + list(EXAMPLES_3D)


# --- as a real process ---------------------------------------------------------------------------------

def _python_m(*args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(MAIN_DIR) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "icr_opt", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def test_python_m_icr_opt_certify_and_bad_input(generated):
    p = _python_m("certify", generated["obj"], generated["grasp"], "--json", cwd=generated["tmp"])
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["quality"] == pytest.approx(generated["q"], rel=1e-9)
    bad = generated["tmp"] / "broken.json"
    bad.write_text("[")
    p = _python_m("certify", bad, generated["grasp"], cwd=generated["tmp"])
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr and "broken.json" in p.stderr
    assert p.stdout == ""


def test_python_m_icr_opt_examples(tmp_path):
    p = _python_m("examples", cwd=tmp_path)
    assert p.returncode == 0
    for name in icr_opt.builtin_examples():
        assert name in p.stdout


def test_installed_console_script_certifies_a_generated_file(generated):
    """The ``icr-opt`` entry point that ``pip install .`` puts on PATH (required in CI)."""
    exe = shutil.which("icr-opt")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("icr-opt is not on PATH although the package was installed with pip")
        pytest.skip("icr-opt console script not installed (run pip install .)")
    p = subprocess.run([exe, "certify", generated["obj"], generated["grasp"]], capture_output=True, text=True,
                       cwd=generated["tmp"], env=dict(os.environ, MPLBACKEND="Agg"), timeout=300)
    assert p.returncode == 0, p.stderr
    assert float(re.search(r"quality Q: (\S+)", p.stdout).group(1)) == pytest.approx(generated["q"], rel=1e-7)


def test_not_fc_grasp_error_is_one_line_without_quiet(tmp_path, capsys):
    g = tmp_path / "nonfc.json"
    g.write_text(json.dumps({"contacts": [{"link": 0, "index": 0}, {"link": 0, "index": 1}, {"link": 0, "index": 2}]}))
    rc, out, err = run(capsys, ["solve", "rigid_box", "--grasp", g, "--contacts", "3", "--improve", "2"])
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "not force closure" in err


def test_failed_search_error_is_one_line_without_quiet(capsys):
    rc, out, err = run(capsys, ["solve", "paper_ex2", "--contacts", "0,0,4", "--max-iter", "20"])
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1


def test_progress_lines_appear_after_success(capsys):
    rc, out, err = run(capsys, ["solve", "rigid_box"])
    assert rc == 0 and "searching an FC grasp on rigid_box" in err and "computed ICRs" in err
    assert "Q0 =" in out


@pytest.fixture(scope="module")
def box_3d_grasp(tmp_path_factory):
    pytest.importorskip("trimesh")  # box_3d is a mesh primitive
    from icr_opt.search import find_fc_grasp

    path = tmp_path_factory.mktemp("box_3d") / "grasp.json"
    pairs = find_fc_grasp(load_object("box_3d"), seed=0).grasp.pairs()
    path.write_text(json.dumps({"contacts": [{"link": int(a), "index": int(b)} for a, b in pairs]}))
    return path


@pytest.mark.parametrize("argv, progress", [
    (["solve", "paper_ex1"], ["searching an FC grasp on paper_ex1", "first FC grasp after"]),
    (["solve", "paper_ex1", "--optimize", "regions", "--budget", "0.2"], ["first FC grasp after", "optimizing regions"]),
    (["solve", "paper_ex1", "--improve", "1", "--backend", "conic"], ["searching an FC grasp", "first FC grasp after"]),
    (["solve", "box_3d"], ["searching an FC grasp on box_3d", "first FC grasp after"]),
    (["solve", "box_3d", "--grasp", "GRASP", "--contacts", "4"], ["note: --contacts and --improve apply"]),
], ids=["2d", "2d-optimize", "2d-conic-improve", "3d", "3d-grasp-note"])
def test_min_quality_above_q0_is_the_only_line(capsys, request, argv, progress):
    """The threshold can be checked only against the grasp found; no line reports that search before the error.

    The same command with a threshold the grasp meets prints its progress lines."""
    if "box_3d" in argv:
        pytest.importorskip("trimesh")  # a mesh primitive
    if "GRASP" in argv:  # the fixture only where it is used: the 2D cases run without trimesh
        argv = [request.getfixturevalue("box_3d_grasp") if a == "GRASP" else a for a in argv]
    rc, out, err = run(capsys, argv + ["--min-quality", "1e9"])
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    # with --optimize the threshold comes first: grasps with Q >= q are searched within the budget, and the refusal
    # (still one line) says none was found
    said = "no FC grasp with Q >= q found" if "--optimize" in argv else "above the grasp's quality Q0"
    assert len(lines) == 1 and "--min-quality" in lines[0] and said in lines[0], err
    rc, out, err = run(capsys, argv + ["--min-quality", "0.01"])  # below Q0 on each of these
    assert rc == 0 and "Q0 =" in out
    assert all(p in err for p in progress), err


def test_solve_reports_the_first_grasp_only_once_its_regions_exist():
    from icr_opt.optimize import solve

    said = []
    with pytest.raises(IcrError, match="above the grasp's quality"):
        solve(load_object("paper_ex1"), seed=0, min_quality=1e9, progress=said.append)
    assert said == []  # a short search: no periodic line, and no "first FC grasp after ..." before the error
    solve(load_object("paper_ex1"), seed=0, progress=said.append)
    assert len(said) == 1 and said[0].startswith("  first FC grasp after")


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

