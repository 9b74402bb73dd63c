"""The rest of the 2D toolkit on 3D objects: result files, the fast pyramid hull (docs/three_d.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import icr_opt
from icr_opt.backends.hull import compute_facets
from icr_opt.cli import main
from icr_opt.icr_mesh import compute_icrs_3d
from icr_opt.results_check import icr_result_from_dict
from icr_opt.search_mesh import find_fc_grasp_3d
from icr_opt.wrench3d import contact_set_3d

pytest.importorskip("trimesh")


def _random_grasps(obj, counts, n, seed):
    rng = np.random.default_rng(seed)
    return [[(l, int(rng.integers(obj.links[l].size))) for l, c in enumerate(counts) for _ in range(c)]
            for _ in range(n)]


@pytest.mark.parametrize("name, counts, m", [("box_3d", [4], 8), ("can_3d", [4], 8), ("hinged_3d", [3, 2], 6),
                                             ("finger_3d", [3, 2, 2], 4)])
def test_unmerged_qhull_first_gives_the_facets_of_the_default_qhull(name, counts, m):
    """Pyramid hulls by Qhull's ``Q0`` (with its fallback) equal the default Qhull's: facets, Q, incidences."""
    obj = icr_opt.load_object(name)
    fallbacks = 0
    for g in _random_grasps(obj, counts, 40 if len(counts) == 1 else 12, 7):
        X = contact_set_3d(obj, g, cone_edges=m).points
        A, B = compute_facets(X), compute_facets(X, unmerged_first=True)
        assert A.n_facets == B.n_facets
        if not A.n_facets:
            continue
        assert abs(A.offsets.min() - B.offsets.min()) <= 1e-12 * max(1.0, abs(A.offsets.min()))
        assert {r.tobytes() for r in A.incidence} == {r.tobytes() for r in B.incidence}
        hull = ConvexHull(X)  # an independent Q: the nearest of Qhull's own (unmerged) planes
        assert abs(A.offsets.min() - (-hull.equations[:, -1]).min()) <= 1e-9 * max(1.0, abs(A.offsets.min()))
        try:
            ConvexHull(X, qhull_options="Q0")
        except Exception:  # noqa: BLE001 - Qhull's precision error: the fallback ran
            fallbacks += 1
    if name in ("box_3d", "can_3d"):
        assert fallbacks > 0  # the fallback path was exercised on these pyramids


def _solved(tmp_path, name="hinged_3d", extra=()):
    out = tmp_path / "r.json"
    assert main(["solve", name, "--seed", "1", "--out", str(out), "--quiet", *extra]) == 0
    return out, json.loads(out.read_text())


def test_result_reader_refuses_duplicates_and_edited_numbers(tmp_path, capsys):
    out, data = _solved(tmp_path)
    capsys.readouterr()
    obj = icr_opt.load_object("hinged_3d")
    res = icr_result_from_dict(data, obj, str(out))
    assert [r.indices.tolist() for r in res.regions] == [r["indices"] for r in data["regions"]]

    def refused(edit, field):
        bad = json.loads(json.dumps(data))
        edit(bad)
        p = tmp_path / "bad.json"
        p.write_text(json.dumps(bad))
        assert main(["verify", "hinged_3d", str(p)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "bad.json" in err and field in err, err

    r0 = data["regions"][0]["indices"]
    refused(lambda d: d["regions"][0].__setitem__("indices", r0 + [r0[0]]), "regions[0].indices")
    refused(lambda d: d.__setitem__("quality", d["quality"] * 1.5), "quality")
    refused(lambda d: d.__setitem__("quality_threshold", d["quality_threshold"] * 1.01), "quality_threshold")
    refused(lambda d: d.__setitem__("friction", 0.2), "")  # Q0 differs (or no FC) with another friction
    refused(lambda d: d.__setitem__("fraction", 1.5), "fraction")
    huge = 10 ** 30  # a JSON integer too large for a float
    refused(lambda d: d.__setitem__("friction", huge), "friction")
    refused(lambda d: d.__setitem__("quality", huge), "quality")
    refused(lambda d: d.__setitem__("min_quality", huge), "min_quality")
    refused(lambda d: d.__setitem__("basis", {"torque_length": huge}), "basis")  # out of range, as in 2D


def test_search_and_regions_reuse_the_cached_force_maps():
    """The contact set of a grasp slices the same per-link force maps the regions test."""
    obj = icr_opt.load_object("can_3d")
    g = find_fc_grasp_3d(obj, seed=2).grasp
    cs = contact_set_3d(obj, g.pairs())
    from icr_opt.wrench3d import force_maps, link_force_maps

    L = obj.links[0]
    j = [i for _, i in g.pairs()]
    assert np.array_equal(cs.G, force_maps(obj, 0, L.vertices[j], L.normals[j]))
    assert link_force_maps(obj, 0) is link_force_maps(obj, 0)
    assert not link_force_maps(obj, 0).flags.writeable
    assert link_force_maps(obj.with_friction(0.9), 0) is link_force_maps(obj, 0)
    res = compute_icrs_3d(obj, g)
    assert all(r.size >= 1 for r in res.regions)


# --- frictionless contacts (μ = 0): each contact is its normal force only ---------------------------------------


def _naive_normal_wrench(obj, link, j):
    """``[n, (p − origin) × n]`` then the joint rows, from the docs' formula with plain loops (no library wrench code)."""
    L = obj.links[link]
    p, n = L.vertices[j], L.normals[j]
    w = list(n) + list(np.cross(p - obj.origin, n))
    for i in range(1, obj.n_links):
        jt = obj.joints[i]
        k, on_path = link, False
        while k >= 0:
            on_path |= k == i
            k = jt.parent if False else (obj.joints[k].parent if k > 0 else -1)
        if not on_path:
            w.append(0.0)
        elif jt.kind == "revolute":
            w.append(float(jt.axis @ np.cross(p - jt.at, n)))
        else:
            w.append(float(jt.axis @ n))
    return np.array(w)


@pytest.mark.parametrize("name", ["box_3d", "hinged_3d"])
def test_frictionless_primitives_are_the_normal_wrenches(name):
    obj = icr_opt.load_object(name).with_friction(0.0)
    g = _random_grasps(obj, [4] + [2] * (obj.n_links - 1), 1, 3)[0]
    cs = contact_set_3d(obj, g)
    assert cs.edges == 1 and cs.primitives.shape == (len(g), 1, obj.dim)
    for c, (link, j) in enumerate(g):
        assert np.allclose(cs.primitives[c, 0], _naive_normal_wrench(obj, link, j), atol=1e-12)


@pytest.mark.parametrize("name", ["box_3d", "hinged_3d"])
def test_frictionless_search_regions_and_backends_agree(name):
    """μ = 0: d + 1 contacts by default; hull and conic give the same FC and Q; rule cone = rule primitive; verify."""
    obj = icr_opt.load_object(name).with_friction(0.0)
    s = find_fc_grasp_3d(obj, seed=0)
    assert len(s.grasp) == obj.dim + 1
    h = icr_opt.analyze_grasp(obj, s.grasp, backend="hull")
    c = icr_opt.analyze_grasp(obj, s.grasp, backend="conic")
    assert h.force_closure and c.force_closure
    assert c.q.lower - 1e-9 * h.quality <= h.quality <= c.q.upper + 1e-9 * h.quality
    # an independent Q: the nearest facet of Qhull's hull of the naive normal wrenches
    W = np.array([_naive_normal_wrench(obj, link, j) for link, j in s.grasp.pairs()])
    assert h.quality == pytest.approx((-ConvexHull(W).equations[:, -1]).min(), rel=1e-9)
    prim = compute_icrs_3d(obj, s.grasp, rule="primitive")
    cone = compute_icrs_3d(obj, s.grasp, rule="cone")
    assert [r.indices.tolist() for r in prim.regions] == [r.indices.tolist() for r in cone.regions]
    assert icr_opt.icr.verify_icrs(obj, cone, samples=40, endpoint_cap=64).ok
    with pytest.raises(icr_opt.InputError, match="needs at least"):
        find_fc_grasp_3d(obj, [6] + [0] * (obj.n_links - 1) if obj.n_links == 1 else [4, 2])


def test_frictionless_drawer_is_never_force_closure():
    """The drawer's only reachable faces push it along -x or not at all: its joint row is never positive."""
    drawer = icr_opt.load_object("drawer_3d").with_friction(0.0)
    reach = drawer.reachable(1)
    assert np.all(drawer.links[1].normals[reach] @ drawer.joints[1].axis <= 1e-9)  # why: f_x ≤ 0 on link 1
    with pytest.raises(icr_opt.errors.SearchFailed):
        find_fc_grasp_3d(drawer, seed=0, max_iter=150)
    for g in _random_grasps(drawer, [4, 4], 10, 5):
        g = [(l, int(np.flatnonzero(drawer.reachable(l))[j % int(drawer.reachable(l).sum())])) for l, j in g]
        assert not icr_opt.analyze_grasp(drawer, g, backend="conic").force_closure


def test_frictionless_object_json_and_cli(tmp_path, capsys):
    obj_file = tmp_path / "box0.json"
    data = dict(icr_opt.examples.objects3d.example_data_3d("box_3d"), friction=0, name="box0")
    data.pop("default_contacts")
    obj_file.write_text(json.dumps(data))
    out = tmp_path / "r.json"
    assert main(["solve", str(obj_file), "--out", str(out), "--quiet"]) == 0
    res = json.loads(out.read_text())
    assert len(res["grasp"]["contacts"]) == 7 and res["friction"] == 0
    assert main(["verify", str(obj_file), str(out), "--samples", "20"]) == 0
    assert "guarantee holds" in capsys.readouterr().out
    data["friction"] = -0.1
    obj_file.write_text(json.dumps(data))
    assert main(["certify", str(obj_file), str(out)]) == 2
    assert "friction" in capsys.readouterr().err


# --- the rest of the pipeline: --improve, --optimize regions, --min-quality, --csv, redundant contacts ----------


def _unseen_block(seed):
    """A randomly sized, posed, subdivided box (not a built-in)."""
    rng = np.random.default_rng(seed)
    ext = rng.uniform(0.4, 1.2, 3).tolist()
    return icr_opt.io.objects3d.object3d_from_dict({"dim": 3, "friction": float(rng.uniform(0.4, 0.8)), "name": "blk",
                                               "links": [{"box": {"extents": ext,
                                                                  "center": rng.uniform(-1, 1, 3).tolist()},
                                                          "subdivisions": 3}]})


def test_improve_raises_the_pyramid_quality_in_3d():
    obj = icr_opt.load_object("can_3d")
    raised = 0
    for seed in range(3):
        s = icr_opt.search.find_fc_grasp(obj, seed=seed, improve=2)
        base = find_fc_grasp_3d(obj, seed=seed)
        assert s.quality_at_fc == pytest.approx(base.quality, rel=1e-12)
        assert s.quality >= s.quality_at_fc
        assert s.quality == pytest.approx(icr_opt.analyze_grasp(obj, s.grasp).quality, rel=1e-9)  # recomputed
        raised += s.improve_rounds > 0 and s.quality > s.quality_at_fc
    assert raised >= 1


def test_optimize_regions_on_an_unseen_mesh_keeps_q_and_passes_verify():
    from icr_opt.optimize import solve

    obj = _unseen_block(4)
    sol = solve(obj, seed=0, optimize="regions", budget=60.0, max_evaluations=25)
    first, best = sol.first.areas(obj), sol.icrs.areas(obj)
    assert sol.icrs.quality_threshold == sol.first.quality_threshold
    quantum = 6 * float(np.median(obj.links[0].vertex_areas))  # the optimizer's comparison (docs/three_d.md)

    def score(a):
        return (np.floor(min(a) / quantum + 1e-9), sum(a))

    assert score(best) >= score(first)
    for r in sol.icrs.regions:
        assert r.contact_index in r.indices and np.all(obj.reachable(r.link)[r.indices])
    assert icr_opt.icr.verify_icrs(obj, sol.icrs, samples=60, endpoint_cap=128).ok
    assert sum(best) == pytest.approx(sum(float(obj.links[0].vertex_areas[r.indices].sum())
                                          for r in sol.icrs.regions))


def test_min_quality_and_redundant_flags_in_3d():
    obj = icr_opt.load_object("box_3d")
    g = find_fc_grasp_3d(obj, seed=1).grasp
    res = icr_opt.icr.compute_icrs(obj, g, min_quality=0.2 * icr_opt.analyze_grasp(obj, g).quality, redundant=True)
    assert res.quality_threshold == pytest.approx(0.2 * res.quality) and res.fraction == pytest.approx(0.2)
    with pytest.raises(icr_opt.IcrError, match="above"):
        icr_opt.icr.compute_icrs(obj, g, min_quality=2 * res.quality)
    pairs = g.pairs()
    for c, r in enumerate(res.regions):  # the flag against an independent certify of the grasp without contact c
        rest = icr_opt.analyze_grasp(obj, pairs[:c] + pairs[c + 1:])
        assert r.redundant == (rest.force_closure and rest.quality >= res.quality_threshold * (1 - 1e-9))
    assert all(r.redundant is None for r in icr_opt.icr.compute_icrs(obj, g).regions)  # default: not checked


def test_cli_optimize_csv_and_min_quality_on_3d(tmp_path, capsys):
    out, csv = tmp_path / "r.json", tmp_path / "r.csv"
    assert main(["solve", "box_3d", "--optimize", "regions", "--budget", "1", "--seed", "2", "--out", str(out),
                 "--csv", str(csv), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "optimized (regions" in text and "smallest area" in text
    data = json.loads(out.read_text())
    assert data["optimization"]["mode"] == "regions" and all("area" in r for r in data["regions"])
    rows = csv.read_text().strip().splitlines()
    assert rows[0] == "contact,link,index,x,y,z,nx,ny,nz"
    assert len(rows) - 1 == sum(len(r["indices"]) for r in data["regions"])
    obj = icr_opt.load_object("box_3d")
    c, link, j, *vals = rows[1].split(",")
    assert np.allclose([float(v) for v in vals], np.concatenate([obj.links[0].vertices[int(j)],
                                                                obj.links[0].normals[int(j)]]))
    assert main(["verify", "box_3d", str(out), "--samples", "20"]) == 0
    capsys.readouterr()
    assert main(["solve", "box_3d", "--min-quality", "0.01", "--out", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["quality_threshold"] == pytest.approx(0.01)
    assert main(["verify", "box_3d", str(out), "--samples", "10"]) == 0


# --- the closed-form cone rule: O(R²) edge intervals, cutting planes for many lines -----------------------------


def test_lazy_disc_test_equals_the_exact_one_and_a_grid_on_many_lines():
    from icr_opt.icr_mesh import disc_hits_polygon, disc_hits_polygon_lazy

    rng = np.random.default_rng(11)
    P, R = 60, 80
    c = rng.normal(size=(P, R)) * 0.4 + 0.8
    g = rng.normal(size=(P, R, 2))
    c[:, -20:] = np.inf  # padding rows are ignored
    exact, lazy = disc_hits_polygon(c, g), disc_hits_polygon_lazy(c, g)
    assert np.array_equal(exact, lazy) and exact.any() and (~exact).any()
    ang = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    rad = np.sqrt(np.linspace(0, 1, 40))
    T = np.stack([np.outer(rad, np.cos(ang)).ravel(), np.outer(rad, np.sin(ang)).ravel()], axis=1)
    with np.errstate(invalid="ignore"):
        best = np.max(np.min(np.where(np.isfinite(c)[:, None, :], c[:, None, :] + np.einsum("tj,prj->ptr", T, g),
                                      np.inf), axis=2), axis=1)
    clear = np.abs(best) > 0.05  # the grid is coarse next to the boundary and in slivers
    assert np.array_equal(lazy[clear], best[clear] >= 0) and clear.mean() > 0.5


def test_cone_rule_on_an_articulated_object_matches_the_socp_and_nests():
    obj = icr_opt.load_object("hinged_3d")
    g = find_fc_grasp_3d(obj, seed=1).grasp
    prim = compute_icrs_3d(obj, g, rule="primitive", cone_edges=4)
    cone = compute_icrs_3d(obj, g, rule="cone", cone_edges=4)
    socp = compute_icrs_3d(obj, g, rule="cone", backend="conic", cone_edges=4)
    for p, c, s in zip(prim.regions, cone.regions, socp.regions):
        assert set(p.indices) <= set(c.indices)
        assert np.array_equal(c.indices, s.indices)
    assert icr_opt.icr.verify_icrs(obj, cone, samples=20, endpoint_cap=40).ok


def test_figure_colours_region_faces_and_marks_every_contact():
    import matplotlib

    matplotlib.use("Agg")
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from icr_opt.plotting_mesh import REGION_COLORS, face_regions, figure_3d

    obj = icr_opt.load_object("hinged_3d")
    res = compute_icrs_3d(obj, find_fc_grasp_3d(obj, seed=1).grasp)
    fr = face_regions(obj, res)
    for i, L in enumerate(obj.links):  # a face is region c's when two or more of its vertices are
        for f in np.flatnonzero(fr[i] >= 0)[:50]:
            r = res.regions[fr[i][f]]
            assert r.link == i and np.isin(L.faces[f], r.indices).sum() >= 2
    fig = figure_3d(obj, result=res)
    ax = fig.axes[0]
    polys = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    assert len(polys) == obj.n_links
    for i, pc in enumerate(polys):  # (matplotlib may hold the faces in depth order: compare as multisets)
        fc = pc.get_facecolor()
        opaque = fc[:, 3] == 1.0
        assert opaque.sum() == np.count_nonzero(fr[i] >= 0)  # region faces opaque, the rest translucent
        for rgb in fc[opaque, :3]:  # each in the hue of some region on this link (shaded)
            hues = [REGION_COLORS[c % len(REGION_COLORS)] for c in set(fr[i][fr[i] >= 0].tolist())]
            assert any(np.allclose(rgb / rgb.max(), h / h.max(), atol=1e-9) for h in hues)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == len(res.regions) and all(f"— {r.size} {'vertex' if r.size == 1 else 'vertices'}, area" in t
                                                   for t, r in zip(labels, res.regions))
    assert ax.get_box_aspect() is not None
