"""Soft-finger contacts (icr_opt.soft_finger): |moment about the normal| ≤ γ f_n, on both 3D backends.

The hull backend's Q must equal an independent hull of the ``2M`` primitives
built here (pyramid edges ± γ times the normal moment's wrench); the conic
backend's exact sets must bracket it: the soft pyramid lies inside the
exact set, and the exact set at friction ``μ cos(π/M)`` inside the soft
pyramid, so ``Q_conic(μ cos(π/M)) ≤ Q_hull(M, μ) ≤ Q_conic(μ)``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import icr_opt
from icr_opt import analyze_grasp
from icr_opt.cli import main
from icr_opt.errors import InputError
from icr_opt.wrench3d import contact_set_3d

pytest.importorskip("trimesh")

RTOL = 1e-7
M = 6


def _moment_rows(obj, pairs, L=1.0):
    """The wrench of a unit moment about each contact's inward normal, written out from the Jacobian's definition."""
    rows = []
    for link, v in pairs:
        n = obj.links[link].normals[v]
        w = np.zeros(obj.dim)
        w[3:6] = n / L
        j = link
        while j != 0:  # the contact's link and its ancestors below the root
            jt = obj.joints[j]
            if jt.kind == "revolute":
                w[5 + j] = jt.axis @ n / L
            j = jt.parent
        rows.append(w)
    return np.array(rows)


def _random_grasps(obj, counts, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append([(link, int(rng.integers(obj.links[link].vertices.shape[0])))
                    for link, c in enumerate(counts) for _ in range(c)])
    return out


def _bracket(obj, g, gamma):
    """Check the bracket on one grasp; True when the hull says FC."""
    h = analyze_grasp(obj, g, torsion=gamma, cone_edges=M)
    c = analyze_grasp(obj, g, backend="conic", torsion=gamma)
    if h.force_closure:  # the soft pyramid inside the exact set: FC there too, with at least its Q
        assert c.force_closure
        assert h.quality <= c.q.upper * (1 + 1e-9)
        low = analyze_grasp(obj, g, backend="conic", torsion=gamma, mu=obj.friction * np.cos(np.pi / M))
        assert (not low.force_closure) or low.q.lower <= h.quality * (1 + 1e-9)
    if c.force_closure:
        assert c.q.lower <= c.quality <= c.q.upper and c.q.upper - c.q.lower <= 1e-3 * c.q.upper
    return h.force_closure


COUNTS = {"box_3d": [4], "can_3d": [4], "drawer_3d": [2, 2], "hinged_3d": [2, 2], "finger_3d": [2, 1, 1]}


@pytest.mark.parametrize("name", ["box_3d", "hinged_3d"])
def test_soft_hull_q_equals_the_hull_of_the_2m_primitives(name):
    obj = icr_opt.load_object(name)
    gamma = 0.02
    g = icr_opt.find_fc_grasp(obj, COUNTS[name], seed=2).grasp
    r = analyze_grasp(obj, g, torsion=gamma, cone_edges=M)
    cs = contact_set_3d(obj, g.pairs(), cone_edges=M)
    moment = _moment_rows(obj, g.pairs())
    np.testing.assert_allclose(r.contact_set.Gm, moment, atol=1e-15)
    P = np.concatenate([cs.primitives + gamma * moment[:, None, :], cs.primitives - gamma * moment[:, None, :]], axis=1)
    assert r.contact_set.primitives.shape == (len(g.pairs()), 2 * M, obj.dim)
    assert r.force_closure
    hull = ConvexHull(P.reshape(-1, obj.dim))
    assert r.quality == pytest.approx(float(np.min(-hull.equations[:, -1])), rel=RTOL)
    # torsion only adds wrenches: Q grows, and γ = 0 is the point contact exactly
    point = analyze_grasp(obj, g, cone_edges=M)
    assert r.quality >= point.quality
    assert analyze_grasp(obj, g, torsion=0.0, cone_edges=M).quality == point.quality
    assert analyze_grasp(obj, g, backend="conic", torsion=0.0).quality == analyze_grasp(obj, g, backend="conic").quality


def test_soft_fingers_make_an_antipodal_pair_force_closure():
    obj = icr_opt.load_object("box_3d")
    V, N = obj.links[0].vertices, obj.links[0].normals
    # a vertex and the vertex whose normal is most nearly opposite and that lies on its normal line
    i = int(np.argmax(N[:, 2]))
    j = int(np.argmin(N @ N[i] + 0.01 * np.linalg.norm(np.cross(V - V[i], N[i]), axis=1)))
    g = [(0, i), (0, j)]
    for be in ("hull", "conic"):
        assert not analyze_grasp(obj, g, backend=be).force_closure
    soft = analyze_grasp(obj, g, backend="conic", torsion=0.05)
    hull = analyze_grasp(obj, g, torsion=0.05, cone_edges=M)
    assert soft.force_closure == hull.force_closure
    if soft.force_closure:
        f = soft.fc.multipliers.reshape(-1, 4)
        W = np.einsum("kdj,kj->d", soft.contact_set.G, f[:, :3]) + f[:, 3] @ soft.contact_set.Gm
        assert np.linalg.norm(W) <= 1e-6
        assert np.all(np.abs(f[:, 3]) <= 0.05 * f[:, 0] + 1e-9)


@pytest.mark.parametrize("name", ["box_3d", "hinged_3d"])
def test_soft_finger_bracket_on_random_grasps(name):
    obj = icr_opt.load_object(name)
    fc = sum(_bracket(obj, g, 0.01) for g in _random_grasps(obj, COUNTS[name], 6, 0))
    assert fc >= 0


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COUNTS))
def test_soft_finger_bracket_on_300_random_grasps(name):
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(1)
    grasps = _random_grasps(obj, COUNTS[name], 300, 1)
    fc = sum(_bracket(obj, g, float(rng.uniform(0.0, 0.05))) for g in grasps)
    assert fc > 0  # the sweep met force-closure grasps


def test_torsion_is_checked_and_reported(tmp_path, capsys):
    obj = icr_opt.load_object("box_3d")
    g = icr_opt.find_fc_grasp(obj, seed=0).grasp
    with pytest.raises(InputError) as e:
        analyze_grasp(obj, g, torsion=-1.0)
    assert e.value.field == "torsion"
    with pytest.raises(InputError):
        analyze_grasp(obj, g, torsion=[0.1, 0.2])  # one per contact
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"contacts": [{"link": a, "index": b} for a, b in g.pairs()]}))
    assert main(["certify", "box_3d", str(path), "--torsion", "0.02", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["torsion"] == [0.02] * len(g.pairs())
    assert out["quality"] == pytest.approx(analyze_grasp(obj, g, torsion=0.02).quality, rel=1e-12)


def test_soft_grasp_whose_sets_miss_the_origin_affinely_is_not_fc_with_a_separating_direction():
    # four contacts on one face of the box: every wrench pushes into the face (the slow sweep's grasp, on which
    # the SOCP was infeasible)
    from icr_opt.measures import cone_support

    obj = icr_opt.load_object("box_3d")
    g = [(0, 1298), (0, 1066), (0, 469), (0, 828)]
    c = analyze_grasp(obj, g, backend="conic", torsion=0.02)
    h = analyze_grasp(obj, g, torsion=0.02)
    assert not c.force_closure and not h.force_closure and c.quality == 0.0
    cs = c.contact_set
    assert cone_support(cs.G, cs.mu, cs.Gm, cs.torsion, linf=False)(c.fc.direction)[0] < 0


def test_torsion_in_the_object_file_gives_the_soft_fingers_of_the_api(tmp_path):
    """An object file's top-level ``torsion`` applies to every link, a link's own overrides it, and
    analyze_grasp without ``torsion`` then equals the point-contact object asked with those γ per contact."""
    pytest.importorskip("trimesh")
    from icr_opt.examples.objects3d import example_data_3d
    from icr_opt.io.objects3d import object3d_from_dict

    data = example_data_3d("hinged_3d")
    point = object3d_from_dict(data, "<hinged>")
    soft_data = dict(data, torsion=0.02)
    soft_data["links"] = [dict(data["links"][0]), dict(data["links"][1], torsion=0.05)]
    soft = object3d_from_dict(soft_data, "<hinged soft>")
    assert soft.torsion == (0.02, 0.05) and point.torsion is None
    g = icr_opt.find_fc_grasp(point, seed=1).grasp
    gammas = [soft.torsion[link] for link, _ in g.pairs()]
    for backend in ("hull", "conic"):
        a = icr_opt.analyze_grasp(soft, g, backend=backend)
        b = icr_opt.analyze_grasp(point, g, backend=backend, torsion=gammas)
        c = icr_opt.analyze_grasp(point, g, backend=backend)
        assert a.force_closure == b.force_closure and a.quality == pytest.approx(b.quality, rel=1e-12)
        assert a.quality >= c.quality * (1 - 1e-9)  # a soft finger resists more than a point contact
        assert hasattr(a.contact_set, "torsion") and not hasattr(c.contact_set, "torsion")
    with pytest.raises(icr_opt.InputError) as info:
        object3d_from_dict(dict(data, torsion=-1.0), "bad.json")
    assert info.value.field == "torsion" and "bad.json" in str(info.value)
    bad = dict(data)
    bad["links"] = [dict(data["links"][0], torsion="x"), data["links"][1]]
    with pytest.raises(icr_opt.InputError) as info:
        object3d_from_dict(bad, "bad.json")
    assert info.value.field == "links[0].torsion"


@pytest.mark.parametrize("name, samples", [("box_3d", 40), ("hinged_3d", 6)])
def test_regions_with_soft_fingers_hold_on_their_2m_primitives(name, samples):
    """An object with torsion: the region setup takes the soft primitives (Q0 at least the point contacts'),
    every region passes verify on the soft fingers, the result file reads back against the object, and the
    cone rule (no zone test for the exact soft sets) is refused naming the field."""
    pytest.importorskip("trimesh")
    from icr_opt.examples.objects3d import example_data_3d
    from icr_opt.io.objects3d import object3d_from_dict
    from icr_opt.results_check import icr_result_from_dict

    data = example_data_3d(name)
    point = object3d_from_dict(data, "<point>")
    soft = object3d_from_dict(dict(data, torsion=0.03), "<soft>")
    g = icr_opt.find_fc_grasp(point, seed=0).grasp
    rp = icr_opt.compute_icrs(point, g)
    rs = icr_opt.compute_icrs(soft, g)
    q_soft = icr_opt.analyze_grasp(soft, g).quality
    assert rs.quality == pytest.approx(q_soft, rel=1e-12) and rs.quality >= rp.quality * (1 - 1e-12)
    assert all(r.contains(r.contact_index) for r in rs.regions)
    v = icr_opt.verify_icrs(soft, rs, samples=samples, endpoint_cap=2 * samples)
    assert v.ok and v.worst_quality >= rs.quality_threshold * (1 - 1e-6)
    back = icr_result_from_dict(rs.to_dict(soft), soft, "r.json")
    assert back.quality == rs.quality and [r.indices.tolist() for r in back.regions] == \
        [r.indices.tolist() for r in rs.regions]
    with pytest.raises(InputError) as info:
        icr_opt.compute_icrs(soft, g, rule="cone")
    assert info.value.field == "rule"


def test_torsion_on_a_contact_of_a_grasp_file(tmp_path, capsys):
    """A grasp file's contact ``"torsion"`` makes that contact a soft finger (the others keep the object's γ,
    here none): certify gives the API's answer with those γ, the field is written back, and a negative γ is
    bad input naming the contact."""
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object("box_3d")
    g = icr_opt.find_fc_grasp(obj, seed=0).grasp
    rows = [{"link": link, "index": index} for link, index in g.pairs()]
    rows[0]["torsion"], rows[2]["torsion"] = 0.04, 0.01
    path = tmp_path / "soft.grasp.json"
    path.write_text(json.dumps({"contacts": rows}))
    loaded = icr_opt.load_grasp(path, obj)
    assert [c.torsion for c in loaded.contacts] == [0.04, None, 0.01, None]
    want = analyze_grasp(obj, g, torsion=[0.04, 0.0, 0.01, 0.0])
    got = analyze_grasp(obj, loaded)
    assert got.quality == want.quality and hasattr(got.contact_set, "torsion")
    assert got.quality > analyze_grasp(obj, g).quality  # the moments about the normals add to the point contacts
    assert [c.get("torsion") for c in loaded.to_dict()["contacts"]] == [0.04, None, 0.01, None]
    assert main(["certify", "box_3d", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["quality"] == pytest.approx(want.quality, rel=1e-12)
    rows[1]["torsion"] = -0.1
    path.write_text(json.dumps({"contacts": rows}))
    assert main(["certify", "box_3d", str(path)]) == 2
    assert "contacts[1].torsion" in capsys.readouterr().err
