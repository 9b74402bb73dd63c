"""Reachable boundary (docs/concepts.md §8): samples buried inside another link are never used."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import reference_buried
from hypothesis import given
from strategies import build_object, default_counts, fixed, objects

import icr_opt
from icr_opt import InputError, link_from_polygon, serial_object
from icr_opt.grasp import Grasp, check_reachable, unreachable_contacts
from icr_opt.icr import compute_icrs, cyclic_run, qualifying_points, search_zones, verify_icrs
from icr_opt.search import find_fc_grasp

ROOT = Path(__file__).resolve().parents[1]

# Two boxes: link 0 is [0, 2] x [0, 1], link 1 is [1.5, 3.5] x [0.2, 0.8], both sampled every 0.1.
BOX0 = [[0, 0], [2, 0], [2, 1], [0, 1]]
BOX1 = [[1.5, 0.2], [3.5, 0.2], [3.5, 0.8], [1.5, 0.8]]


def two_boxes(mu: float = 0.5):
    links = [link_from_polygon(BOX0, 0.1), link_from_polygon(BOX1, 0.1)]
    return serial_object(links, [[0.0, 0.5], [1.75, 0.5], [3.5, 0.5]], mu, "two_boxes")


def strictly_inside(points, box, margin=1e-9):
    (x0, y0), (x1, y1) = np.min(box, axis=0), np.max(box, axis=0)
    x, y = points[:, 0], points[:, 1]
    return (x > x0 + margin) & (x < x1 - margin) & (y > y0 + margin) & (y < y1 - margin)


def test_two_boxes_bury_exactly_the_samples_strictly_inside_the_other_box():
    obj = two_boxes()
    P0, P1 = obj.links[0].points, obj.links[1].points
    # link 0: its right edge x = 2 for 0.2 < y < 0.8, i.e. y = 0.3 ... 0.7 -> 5 samples
    # link 1: x = 1.5 ... 1.9 on the bottom edge (5), 1.6 ... 1.9 on the top (4), the left edge (6) -> 15
    assert (~obj.reachable(0)).sum() == 5 and (~obj.reachable(1)).sum() == 15
    np.testing.assert_array_equal(~obj.reachable(0), strictly_inside(P0, BOX1))
    np.testing.assert_array_equal(~obj.reachable(1), strictly_inside(P1, BOX0))
    # samples on the other box's contour (e.g. (2, 0.2) and (2, 0.8)) stay reachable
    for p in ((2.0, 0.2), (2.0, 0.8)):
        assert obj.reachable(0)[obj.links[0].nearest_index(p)[0]]
    assert set(obj.buried_in(0)[~obj.reachable(0)].tolist()) == {1}
    assert set(obj.buried_in(1)[~obj.reachable(1)].tolist()) == {0}
    assert np.all(obj.buried_in(0)[obj.reachable(0)] == -1)


def test_reachability_matches_an_independent_point_in_polygon_on_the_examples(examples):
    for name, obj in examples.items():
        for i in range(obj.n_links):
            np.testing.assert_array_equal(~obj.reachable(i), reference_buried(obj, i), err_msg=f"{name} link {i}")


def test_reachability_survives_rigid_motion_and_scale():
    obj = two_boxes()
    moved = obj.transformed(0.7, (100.0, -3.0), 1e-3)
    for i in range(2):
        np.testing.assert_array_equal(obj.reachable(i), moved.reachable(i))


def test_search_and_regions_use_only_reachable_samples_on_two_boxes():
    obj = two_boxes()
    for seed in range(8):
        found = find_fc_grasp(obj, (2, 2), seed=seed)
        assert unreachable_contacts(obj, found.grasp) == []
        res = compute_icrs(obj, found.grasp, fraction=0.5)
        for r in res.regions:
            assert obj.reachable(r.link)[r.indices].all()
        assert verify_icrs(obj, res, samples=20).ok


def test_a_region_is_the_reachable_qualifying_run_around_its_contact():
    """Recompute each region from the qualification mask of the whole contour, cut at buried samples."""
    from icr_opt.backends import get_backend
    from icr_opt.tolerance import wrench_scale
    from icr_opt.wrench import contact_set, link_primitive_wrenches

    obj = two_boxes()
    cut = 0
    for seed in range(6):
        g = find_fc_grasp(obj, (2, 2), seed=seed, improve=5).grasp
        res = compute_icrs(obj, g, fraction=0.3)
        cs = contact_set(obj, g.pairs())
        F = get_backend("hull").facets(cs)
        zones = search_zones(F, cs.k)
        for c, (link, index) in enumerate(g.pairs()):
            ok = qualifying_points(link_primitive_wrenches(obj, link), zones[c], res.quality_threshold,
                                   wrench_scale(cs.points), "primitive")
            expect = cyclic_run(ok & obj.reachable(link), index)[0]
            np.testing.assert_array_equal(res.regions[c].indices, expect)
            cut += cyclic_run(ok, index)[0].size > expect.size  # the buried stretch really cut a run
    assert cut > 0, "no region was cut by a buried stretch: the test did not exercise the rule"


def test_a_buried_contact_is_refused_unless_allowed():
    obj = two_boxes()
    j = int(np.flatnonzero(~obj.reachable(1))[0])
    g = Grasp([(0, 0), (0, 15), (1, j), (1, 25)]).resolve(obj)
    assert unreachable_contacts(obj, g) == [(2, 1, j, 0)]
    with pytest.raises(InputError, match=r"contact 2 \(link 1, index \d+\) lies inside link 0"):
        check_reachable(obj, g)


@fixed(12)
@given(drawn=objects(min_links=2, max_links=4))
def test_generated_objects_never_get_buried_contacts_or_region_samples(drawn):
    kinds, seed, obj = drawn
    buried = [reference_buried(obj, i) for i in range(obj.n_links)]
    for i in range(obj.n_links):
        np.testing.assert_array_equal(~obj.reachable(i), buried[i])
    try:
        found = find_fc_grasp(obj, default_counts(obj.n_links), seed=seed % 1000, max_iter=400, improve=3)
    except icr_opt.IcrError:
        return
    for link, index in found.grasp.pairs():
        assert not buried[link][index]
    res = compute_icrs(obj, found.grasp)
    for r in res.regions:
        assert not buried[r.link][r.indices].any()


def test_generated_chains_do_overlap_around_their_joints():
    """The generated objects used above really have buried samples (else the test proves nothing)."""
    n_buried = 0
    for seed in range(10):
        obj = build_object(("convex", "star", "ellipse"), 0.5, seed, 60)
        n_buried += sum(int((~obj.reachable(i)).sum()) for i in range(obj.n_links))
    assert n_buried > 20


def test_self_intersecting_polygon_is_refused():
    with pytest.raises(InputError, match="cross"):
        link_from_polygon([[0, 0], [2, 2], [2, 0], [0, 1]], 0.1)  # a bow tie (non-zero signed area)
    bad = {"friction": 0.5, "links": [{"polygon": [[0, 0], [3, 0], [0, 1], [2, 1]], "spacing": 0.1}]}
    with pytest.raises(InputError) as err:
        icr_opt.io.object_from_dict(bad, "bowtie.json")
    assert "bowtie.json: links[0].polygon" in str(err.value)


# --- the command line, through the console script ------------------------------------------------

def _console(args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    exe = Path(sys.executable).with_name("icr-opt")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "icr_opt"]
    return subprocess.run(cmd + [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _write_two_boxes(tmp_path):
    data = {"name": "two_boxes", "friction": 0.5, "joints": [[0.0, 0.5], [1.75, 0.5], [3.5, 0.5]],
            "links": [{"polygon": BOX0, "spacing": 0.1}, {"polygon": BOX1, "spacing": 0.1}]}
    path = tmp_path / "two_boxes.json"
    path.write_text(json.dumps(data))
    return path


def test_certify_and_solve_refuse_a_buried_contact_with_one_line(tmp_path):
    obj_path = _write_two_boxes(tmp_path)
    obj = two_boxes()
    j = int(np.flatnonzero(~obj.reachable(1))[3])
    grasp = {"contacts": [{"link": 0, "index": 0}, {"link": 0, "index": 15}, {"link": 1, "index": j},
                          {"link": 1, "index": 25}]}
    gpath = tmp_path / "grasp.json"
    gpath.write_text(json.dumps(grasp))
    for args in (["certify", obj_path, gpath], ["solve", obj_path, "--grasp", gpath, "--quiet"]):
        r = _console(args, tmp_path)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, r.stderr
        assert f"contact 2 (link 1, index {j}) lies inside link 0" in lines[0] and "--allow-unreachable" in lines[0]
    r = _console(["certify", obj_path, gpath, "--allow-unreachable"], tmp_path)
    assert r.returncode == 0, r.stderr


def test_rigid_object_without_joints_measures_torques_about_the_area_centroid():
    # A box [0, 4] x [0, 2] sampled densely on its bottom edge only: the sample mean is not the centre.
    bottom = [[x, 0.0] for x in np.linspace(0, 4, 81)]
    pts = np.array(bottom + [[4.0, 1.0], [4.0, 2.0], [2.0, 2.0], [0.0, 2.0], [0.0, 1.0]])
    mean = pts.mean(axis=0)
    assert abs(mean[1] - 1.0) > 0.5
    data = {"friction": 0.5, "links": [{"polygon": pts.tolist(), "spacing": 10.0}]}  # every vertex a sample
    obj = icr_opt.io.object_from_dict(data)
    np.testing.assert_allclose(obj.joints[0], [2.0, 1.0], atol=1e-12)
    explicit = icr_opt.io.object_from_dict(dict(data, joints=[[2.0, 1.0], [2.0, 1.0]]))
    at_mean = icr_opt.io.object_from_dict(dict(data, joints=[mean.tolist(), mean.tolist()]))
    g = [(0, 40), (0, 83), (0, 85), (0, 81)]  # (2, 0), (2, 2), (0, 1), (4, 1): the middle of each side
    q = icr_opt.analyze_grasp(obj, g).quality
    assert q > 0 and q == pytest.approx(icr_opt.analyze_grasp(explicit, g).quality, rel=1e-12)
    assert abs(icr_opt.analyze_grasp(at_mean, g).quality - q) > 1e-3 * q  # the reference point matters
    with pytest.raises(InputError, match="joints"):
        icr_opt.io.object_from_dict({"friction": 0.5, "links": data["links"] * 2})
