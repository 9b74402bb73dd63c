"""The rest of the 2D toolkit on 3D objects: result files, the fast pyramid hull (docs/three_d.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import icr_opt
from icr_opt.backends.hull import compute_facets
from icr_opt.cli import main
from icr_opt.three_d import contact_set_3d
from icr_opt.three_d.icr import compute_icrs_3d, icr_result_3d_from_dict
from icr_opt.three_d.search import find_fc_grasp_3d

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
    res = icr_result_3d_from_dict(data, obj, str(out))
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


def test_search_and_regions_reuse_the_cached_force_maps():
    """The contact set of a grasp slices the same per-link force maps the regions test."""
    obj = icr_opt.load_object("can_3d")
    g = find_fc_grasp_3d(obj, seed=2).grasp
    cs = contact_set_3d(obj, g.pairs())
    from icr_opt.three_d.wrench import force_maps, link_force_maps

    L = obj.links[0]
    j = [i for _, i in g.pairs()]
    assert np.array_equal(cs.G, force_maps(obj, 0, L.vertices[j], L.normals[j]))
    assert link_force_maps(obj, 0) is link_force_maps(obj, 0)
    assert not link_force_maps(obj, 0).flags.writeable
    assert link_force_maps(obj.with_friction(0.9), 0) is link_force_maps(obj, 0)
    res = compute_icrs_3d(obj, g)
    assert all(r.size >= 1 for r in res.regions)
