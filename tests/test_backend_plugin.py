"""A new backend is one module plus one registry line.

The test backend of :mod:`brute_backend` (facets by enumeration, only the
protocol's required methods) is registered with one call to
``register_backend`` and then runs through ``analyze_grasp``,
``certify_many``, ``compute_icrs``, ``icr-opt certify`` and ``icr-opt batch``
with the answers of ``hull``; nothing else of the package knows about it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import icr_opt
from icr_opt.analysis import analyze_grasp
from icr_opt.backends import backend_names, get_backend, register_backend, unregister_backend
from icr_opt.batch import certify_many
from icr_opt.cli import main
from icr_opt.errors import BackendNotFound, InputError
from icr_opt.icr import compute_icrs
from icr_opt.search import default_contacts_per_link, find_fc_grasp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from brute_backend import BruteBackend  # noqa: E402

#: Small 2D objects (up to 5 contacts: the enumeration stays cheap): 1, 2 and 3 links.
OBJECTS = ("rigid_box", "paper_ex1", "paper_ex2")
RTOL = 1e-9


@pytest.fixture
def brute():
    be = register_backend(BruteBackend())  # the one registry line
    try:
        yield be
    finally:
        unregister_backend(be.name)


def _grasps(name, n=12, seed=3):
    """An FC grasp found by the search, then random reachable grasps (most not FC)."""
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(seed)
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    grasps = [find_fc_grasp(obj, seed=0).grasp.pairs()]
    grasps += [[(int(a), int(rng.choice(reach[a]))) for a in links] for _ in range(n)]
    return obj, grasps


def _close(a, b, atol=0.0):
    return abs(a - b) <= RTOL * max(abs(a), abs(b)) + atol


#: Margins are dimensionless; an origin on the hull's boundary has margin 0 to rounding either way.
MARGIN_ATOL = 1e-12


def test_registration_is_one_call_and_undone(brute):
    assert "brute" in backend_names()
    assert get_backend("brute") is brute
    with pytest.raises(BackendNotFound):
        register_backend(BruteBackend())  # a second object under a taken name
    with pytest.raises(BackendNotFound):
        unregister_backend("hull")
    unregister_backend("brute")
    assert "brute" not in backend_names()
    with pytest.raises(BackendNotFound):
        get_backend("brute")
    register_backend(brute)  # back for the fixture to remove


def test_unregistered_name_is_refused():
    assert "brute" not in backend_names()
    obj, grasps = _grasps("rigid_box", n=1)
    with pytest.raises(BackendNotFound):
        certify_many(obj, grasps, backend="brute")


@pytest.mark.parametrize("name", OBJECTS)
def test_analyze_grasp_and_certify_many_match_hull(brute, name):
    obj, grasps = _grasps(name)
    verdicts = []
    for g in grasps:
        h = analyze_grasp(obj, g, backend="hull")
        b = analyze_grasp(obj, g, backend="brute")
        assert b.backend == "brute"
        assert b.force_closure == h.force_closure
        assert b.fc.rank == h.fc.rank
        assert _close(b.quality, h.quality)
        if h.fc.rank == obj.dim:
            assert _close(b.fc.margin, h.fc.margin, MARGIN_ATOL)
        verdicts.append(h.force_closure)
    assert verdicts[0] and not all(verdicts)  # both verdicts tested, the searched grasp FC with Q > 0
    assert analyze_grasp(obj, grasps[0], backend="brute").quality > 0

    calls = brute.calls["force_closure"]
    ch = certify_many(obj, grasps, backend="hull", basis="auto")
    cb = certify_many(obj, grasps, backend="brute", basis="auto")
    assert brute.calls["force_closure"] == calls + len(grasps)  # the generic path: one analysis per grasp
    assert cb.backend == "brute"
    assert cb.force_closure.tolist() == ch.force_closure.tolist() == verdicts
    assert cb.rank.tolist() == ch.rank.tolist()
    assert all(_close(q, p) for q, p in zip(cb.quality, ch.quality))
    full = ch.rank == obj.dim
    assert all(_close(m, n, MARGIN_ATOL) for m, n in zip(cb.margin[full], ch.margin[full]))
    assert np.allclose(cb.scale, ch.scale, rtol=RTOL, atol=0)
    # the options of the batched path keep their meaning
    assert np.isnan(certify_many(obj, grasps[:2], backend="brute", compute_quality=False).quality).all()
    assert certify_many(obj, grasps[:2], backend=brute).certificates is None
    assert len(certify_many(obj, grasps[:2], backend="brute", certificates=True).certificates) == 2
    assert len(certify_many(obj, [], backend="brute")) == 0
    with pytest.raises(InputError, match="index"):
        certify_many(obj, [[(0, 10**6)]], backend="brute")


@pytest.mark.parametrize("name", OBJECTS)
@pytest.mark.parametrize("rule", ["primitive", "cone"])
def test_compute_icrs_identical_regions(brute, name, rule):
    obj, grasps = _grasps(name, n=0)
    rh = compute_icrs(obj, grasps[0], rule=rule, backend="hull")
    calls = dict(brute.calls)
    rb = compute_icrs(obj, grasps[0], rule=rule, backend="brute")
    assert rb.backend == "brute"
    assert brute.calls["facets"] > calls["facets"]
    if rule == "cone":
        assert brute.calls["cone_zone_hits"] > calls["cone_zone_hits"]  # no cone_link_masks: one call per contact
    assert _close(rb.quality, rh.quality) and rh.quality > 0
    assert _close(rb.quality_threshold, rh.quality_threshold)
    assert rb.n_zones == rh.n_zones
    assert [r.indices.tolist() for r in rb.regions] == [r.indices.tolist() for r in rh.regions]
    assert sum(len(r.indices) for r in rh.regions) > len(rh.regions)  # regions wider than their contacts


def _grasp_json(pairs):
    return {"contacts": [{"link": int(a), "index": int(b)} for a, b in pairs]}


def _lines(path):
    return {r["id"]: r for r in map(json.loads, path.read_text().splitlines())}


def test_cli_batch_with_the_plugin_backend(brute, tmp_path):
    jobs = []
    for name in OBJECTS:
        _, grasps = _grasps(name, n=4)
        jobs += [{"id": f"{name}-{i}", "object": name, "grasp": _grasp_json(g)} for i, g in enumerate(grasps)]
    jobs.append({"id": "own", "object": "paper_ex1", "backend": "brute", "grasp": jobs[5]["grasp"]})
    path = tmp_path / "jobs.jsonl"
    path.write_text("".join(json.dumps(j) + "\n" for j in jobs), encoding="utf-8")
    out_h, out_b = tmp_path / "hull.jsonl", tmp_path / "brute.jsonl"
    assert main(["batch", str(path), "--out", str(out_h), "--quiet"]) == 0
    assert main(["batch", str(path), "--out", str(out_b), "--backend", "brute", "--quiet"]) == 0
    h, b = _lines(out_h), _lines(out_b)
    assert set(h) == set(b) == {j["id"] for j in jobs}
    assert h["own"]["backend"] == "brute" and h["paper_ex1-0"]["backend"] == "hull"
    assert sum(r["force_closure"] for r in h.values()) >= len(OBJECTS)
    for i in h:
        assert b[i]["backend"] == "brute"
        assert b[i]["force_closure"] == h[i]["force_closure"]
        assert b[i]["rank"] == h[i]["rank"]
        assert _close(b[i]["quality"], h[i]["quality"])


def test_cli_certify_with_the_plugin_backend(brute, tmp_path, capsys):
    for name in ("rigid_box", "paper_ex2"):
        _, grasps = _grasps(name, n=1)
        for i, g in enumerate(grasps):
            gpath = tmp_path / f"{name}-{i}.json"
            gpath.write_text(json.dumps(_grasp_json(g)), encoding="utf-8")
            out = {}
            for backend in ("hull", "brute"):
                capsys.readouterr()
                assert main(["certify", name, str(gpath), "--backend", backend, "--json"]) == 0
                out[backend] = json.loads(capsys.readouterr().out)
            assert out["brute"]["backend"] == "brute"
            assert out["brute"]["force_closure"] == out["hull"]["force_closure"]
            assert _close(out["brute"]["quality"], out["hull"]["quality"])
    capsys.readouterr()
    assert main(["certify", "paper_ex2", str(gpath), "--backend", "brute"]) == 0
    assert "backend: brute" in capsys.readouterr().out



def _regions(result):
    return [r["indices"] if isinstance(r, dict) and "indices" in r else r for r in result["regions"]]


@pytest.mark.parametrize("name", ["rigid_box", "paper_ex1"])
def test_solve_with_the_plugin_backend(brute, name, tmp_path):
    """``icr-opt solve --backend brute`` and a solve job: the regions of hull from the same grasp; its own search.

    The grasp search may take another path than hull's (which facets are critical at margin 0 is decided by
    rounding), so from a search only the verdict is compared: hull certifies the grasp brute found.
    """
    obj, grasps = _grasps(name, n=0)
    gpath = tmp_path / "grasp.json"
    gpath.write_text(json.dumps(_grasp_json(grasps[0])), encoding="utf-8")
    out = {}
    for backend in ("hull", "brute"):
        path = tmp_path / f"{backend}.json"
        assert main(["solve", name, "--grasp", str(gpath), "--backend", backend, "--out", str(path), "--quiet"]) == 0
        out[backend] = json.loads(path.read_text())
    assert out["brute"]["backend"] == "brute" and out["hull"]["backend"] == "hull"
    assert _regions(out["brute"]) == _regions(out["hull"])
    # without subset_qualities the redundancy flags come from the generic path (the backend's quality)
    assert [r["redundant"] for r in out["brute"]["regions"]] == [r["redundant"] for r in out["hull"]["regions"]]
    assert _close(out["brute"]["quality"], out["hull"]["quality"]) and out["hull"]["quality"] > 0

    path = tmp_path / "searched.json"
    assert main(["solve", name, "--backend", "brute", "--seed", "1", "--out", str(path), "--quiet"]) == 0
    searched = json.loads(path.read_text())
    pairs = [(c["link"], c["index"]) for c in searched["grasp"]["contacts"]]
    assert analyze_grasp(obj, pairs, backend="hull").force_closure

    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"id": 1, "object": name, "backend": "brute",
                                "solve": {"grasp": _grasp_json(grasps[0])}}) + "\n", encoding="utf-8")
    lines = tmp_path / "out.jsonl"
    assert main(["batch", str(jobs), "--out", str(lines), "--quiet"]) == 0
    job = _lines(lines)[1]
    assert job["backend"] == "brute"
    assert _regions(job) == _regions(out["hull"])


def test_3d_cone_models_follow_the_exact_circular_flag():
    """On a 3D object the backend's exact_circular flag chooses the cone model the analysis reports."""
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object("box_3d")
    g = icr_opt.find_fc_grasp(obj, seed=0).grasp
    for name in ("hull", "conic"):
        a = icr_opt.analyze_grasp(obj, g, backend=name)
        assert a.exact_cones is bool(get_backend(name).exact_circular)
        assert a.to_dict()["cone"] == ("circular" if a.exact_cones else "pyramid")


def test_job_backends_come_from_the_registry(brute):
    from icr_opt.jobs import BOTH, backend_choices

    assert backend_choices() == backend_names() + (BOTH,)
    assert "brute" in backend_choices()
    unregister_backend("brute")
    assert "brute" not in backend_choices()
    register_backend(brute)
