"""Grasp search, ICRs and their verification on mesh surfaces; the 3D command line (docs/three_d.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

import icr_opt
from icr_opt.analysis import analyze_grasp
from icr_opt.cli import main
from icr_opt.icr import verify_icrs
from icr_opt.icr_mesh import compute_icrs_3d, disc_hits_polygon
from icr_opt.icr_regions import region_boundary
from icr_opt.io.objects3d import object3d_from_dict
from icr_opt.search_mesh import find_fc_grasp_3d

trimesh = pytest.importorskip("trimesh")


def _unseen_can(seed):
    """A can of random size, pose and friction, ~5,000 vertices (40 sections, subdivided 3 times)."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    return object3d_from_dict({"dim": 3, "friction": float(rng.uniform(0.4, 0.7)), "name": f"can{seed}",
                               "links": [{"cylinder": {"radius": float(rng.uniform(0.2, 0.5)),
                                                       "height": float(rng.uniform(0.6, 1.5)), "sections": 40,
                                                       "center": rng.uniform(-1, 1, 3).tolist(),
                                                       "axis": axis.tolist()}, "subdivisions": 3}]})


def _unseen_hinge(seed):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(0.6, 1.2, 2)
    return object3d_from_dict({"dim": 3, "friction": 0.6, "links": [
        {"box": {"extents": [a, 0.8, 0.25]}, "subdivisions": 3},
        {"box": {"extents": [b, 0.7, 0.2], "center": [(a + b) / 2 + 0.05, 0, 0]}, "subdivisions": 3,
         "joint": {"type": "revolute", "parent": 0, "at": [a / 2 + 0.025, 0, 0],
                   "axis": rng.normal(size=3).tolist()}}]})


def _connected(L, idx):
    inside = np.zeros(L.size, dtype=bool)
    inside[idx] = True
    E = L.edges
    E = E[inside[E[:, 0]] & inside[E[:, 1]]]
    pos = -np.ones(L.size, dtype=int)
    pos[idx] = np.arange(idx.size)
    A = csr_matrix((np.ones(len(E)), (pos[E[:, 0]], pos[E[:, 1]])), shape=(idx.size, idx.size))
    return connected_components(A, directed=False)[0] == 1


def test_disc_against_polygon_matches_brute_force():
    rng = np.random.default_rng(0)
    P, R = 200, 4
    c = rng.normal(size=(P, R)) * 0.6
    g = rng.normal(size=(P, R, 2))
    ang = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    rad = np.sqrt(np.linspace(0, 1, 60))
    T = np.stack([np.outer(rad, np.cos(ang)).ravel(), np.outer(rad, np.sin(ang)).ravel()], axis=1)
    best = np.max(np.min(c[:, None, :] + np.einsum("tj,prj->ptr", T, g), axis=2), axis=1)
    got = disc_hits_polygon(c, g)
    clear = np.abs(best) > 0.05  # the grid is a little coarse right at the boundary
    assert np.array_equal(got[clear], best[clear] >= 0)
    assert got[clear].any() and (~got[clear]).any()


@pytest.mark.parametrize("seed", [0, 1])
def test_regions_on_unseen_5000_vertex_meshes_pass_verify(seed):
    obj = _unseen_can(seed)
    assert 4500 <= obj.links[0].size <= 6000
    s = find_fc_grasp_3d(obj, seed=seed)
    assert analyze_grasp(obj, s.grasp).force_closure
    res = compute_icrs_3d(obj, s.grasp, fraction=0.5)
    L = obj.links[0]
    for r in res.regions:
        assert r.contains(r.contact_index) and _connected(L, r.indices)
    assert sum(r.size for r in res.regions) > len(res.regions)  # the regions grew
    v = verify_icrs(obj, res, samples=60, endpoint_cap=200, seed=seed)
    assert v.ok and v.worst_quality >= res.quality_threshold * (1 - 1e-9)
    # the boundary vertices are tested: they have neighbours outside the region
    for r in res.regions:
        b = region_boundary(obj, r)
        assert set(b) <= set(r.indices.tolist())


def test_rules_nest_and_the_cone_rule_is_the_same_in_closed_form_and_by_socp():
    obj = icr_opt.load_object("can_3d")
    s = find_fc_grasp_3d(obj, seed=2)
    prim = compute_icrs_3d(obj, s.grasp, rule="primitive")
    cone = compute_icrs_3d(obj, s.grasp, rule="cone")
    socp = compute_icrs_3d(obj, s.grasp, rule="cone", backend="conic")
    paper = compute_icrs_3d(obj, s.grasp, rule="paper")
    for p, c, k, pp in zip(prim.regions, cone.regions, socp.regions, paper.regions):
        assert set(pp.indices) <= set(p.indices) <= set(c.indices)
        assert np.array_equal(c.indices, k.indices)
    assert sum(c.size for c in cone.regions) > sum(p.size for p in prim.regions)
    v = verify_icrs(obj, cone, samples=15, endpoint_cap=30)
    assert v.ok


def test_articulated_unseen_object_regions_are_reachable_and_verified():
    obj = _unseen_hinge(3)
    s = find_fc_grasp_3d(obj, [3, 2], seed=3)
    res = compute_icrs_3d(obj, s.grasp)
    for r in res.regions:
        assert np.all(obj.reachable(r.link)[r.indices])
    assert verify_icrs(obj, res, samples=12, endpoint_cap=24).ok
    drawer = icr_opt.load_object("drawer_3d")
    s = find_fc_grasp_3d(drawer, seed=0)
    res = compute_icrs_3d(drawer, s.grasp)
    for c, r in zip(s.grasp.pairs(), res.regions):
        assert drawer.reachable(c[0])[c[1]] and np.all(drawer.reachable(r.link)[r.indices])


def test_search_is_seeded_and_finds_fc_on_both_backends():
    obj = icr_opt.load_object("hinged_3d")
    a = find_fc_grasp_3d(obj, seed=5)
    b = find_fc_grasp_3d(obj, seed=5)
    assert a.grasp == b.grasp and a.initial_grasp == b.initial_grasp
    assert analyze_grasp(obj, a.grasp).force_closure
    c = find_fc_grasp_3d(obj, seed=5, backend="conic")
    assert analyze_grasp(obj, c.grasp, backend="conic").force_closure
    with pytest.raises(icr_opt.InputError, match="at least 3 contacts"):
        find_fc_grasp_3d(icr_opt.load_object("box_3d"), [2])
    with pytest.raises(icr_opt.InputError, match="no contact on link 1"):
        find_fc_grasp_3d(obj, [4, 0])


def test_non_fc_grasp_has_no_regions():
    obj = icr_opt.load_object("box_3d")
    with pytest.raises(icr_opt.IcrError, match="not force closure"):
        compute_icrs_3d(obj, [(0, 0), (0, 1), (0, 2)])


def test_cli_solve_verify_and_export_mesh(tmp_path, capsys):
    out, fig, ply = tmp_path / "r.json", tmp_path / "f.png", tmp_path / "m.ply"
    rc = main(["solve", "hinged_3d", "--seed", "1", "--out", str(out), "--plot", str(fig), "--export-mesh", str(ply),
               "--quiet", "--cone-edges", "6"])
    text = capsys.readouterr().out
    assert rc == 0 and "region of" in text and fig.stat().st_size > 10_000
    data = json.loads(out.read_text())
    assert data["space_dim"] == 3 and data["cone_edges"] == 6 and len(data["regions"]) == 5
    m = trimesh.load(ply, process=False)
    obj = icr_opt.load_object("hinged_3d")
    assert m.vertices.shape[0] == sum(L.size for L in obj.links)
    colours = np.asarray(m.visual.vertex_colors)[:, :3]
    r0 = data["regions"][0]
    assert np.all(colours[r0["indices"]] == colours[r0["indices"][0]])
    assert not np.all(colours == colours[0])
    assert main(["verify", "hinged_3d", str(out), "--samples", "20"]) == 0
    assert "guarantee holds" in capsys.readouterr().out
    data["regions"][0]["indices"] = [i for i in r0["indices"] if i != data["grasp"]["contacts"][0]["index"]] or [0]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["verify", "hinged_3d", str(bad)]) == 2
    assert "regions[0].indices" in capsys.readouterr().err
    assert main(["solve", "box_3d", "--export-mesh", str(tmp_path / "m.obj"), "--quiet"]) == 2
    assert ".ply" in capsys.readouterr().err


def test_public_api_dispatches_on_3d_objects():
    obj = icr_opt.load_object("box_3d")
    s = icr_opt.search.find_fc_grasp(obj, seed=3, cone_edges=6)
    assert s.grasp == find_fc_grasp_3d(obj, seed=3, cone_edges=6).grasp
    res = icr_opt.icr.compute_icrs(obj, s.grasp, cone_edges=6)
    assert res.cone_edges == 6
    assert [r.indices.tolist() for r in res.regions] == [
        r.indices.tolist() for r in compute_icrs_3d(obj, s.grasp, cone_edges=6).regions]
    assert icr_opt.icr.verify_icrs(obj, res, samples=5, endpoint_cap=5).ok
    with pytest.raises(icr_opt.InputError, match="absolute basis"):
        icr_opt.icr.compute_icrs(obj, s.grasp, basis="absolute")


def test_cli_solve_writes_all_outputs_or_none(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(["solve", "box_3d", "--quiet", "--out", str(out), "--export-mesh", str(tmp_path / "missing" / "m.ply")])
    err = capsys.readouterr().err
    assert rc == 2 and "missing" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_3d_result_with_quality_lowered_or_raised_is_refused_naming_the_field(tmp_path, capsys, factor):
    """The 3D result reader checks Q0 both ways too: quality × 0.8 (threshold untouched) is bad input."""
    out = tmp_path / "r.json"
    assert main(["solve", "box_3d", "--seed", "0", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    data = json.loads(out.read_text())
    data["quality"] *= factor
    assert data["quality_threshold"] <= data["quality"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["verify", "box_3d", str(bad), "--samples", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "quality:" in err[0], err


def test_allow_unreachable_keeps_buried_vertices_out_of_the_regions_as_on_a_contour():
    """allow_unreachable accepts a buried contact, but a region still holds only reachable vertices (and its
    contact), as on a contour (one driver, icr_zones.grow_regions): on a grasp of reachable contacts the option
    changes no region (drawer_3d has 160 buried vertices)."""
    drawer = icr_opt.load_object("drawer_3d")
    g = find_fc_grasp_3d(drawer, seed=0).grasp
    plain, allowed = compute_icrs_3d(drawer, g), compute_icrs_3d(drawer, g, allow_unreachable=True)
    assert [r.indices.tolist() for r in plain.regions] == [r.indices.tolist() for r in allowed.regions]
    assert all(np.all(drawer.reachable(r.link)[r.indices]) for r in allowed.regions)
