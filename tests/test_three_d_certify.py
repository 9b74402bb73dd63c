"""Certifying 3D grasps with both backends: pyramids (Qhull) and exact circular cones (SOCP).

The bracket ``Q_exact(μ cos(π/m)) ≤ Q_hull(m, μ) ≤ Q_exact(μ)`` ties the
backends together (docs/three_d.md): the inscribed pyramid of m edges lies
inside the circular cone of μ and contains the one of ``μ cos(π/m)``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import icr_opt
from icr_opt.analysis import analyze_grasp, pyramid_certificate
from icr_opt.backends.conic import circular as conic
from icr_opt.cli import main
from icr_opt.examples.objects3d import EXAMPLES_3D
from icr_opt.wrench3d import contact_set_3d

pytest.importorskip("trimesh")

COUNTS = {"box_3d": [4], "can_3d": [4], "hinged_3d": [2, 2], "finger_3d": [2, 1, 1], "drawer_3d": [2, 2]}
EPS = 1e-9


@pytest.fixture(scope="module")
def objects():
    return {name: icr_opt.load_object(name) for name in EXAMPLES_3D}


def _random_grasps(obj, counts, n, seed):
    rng = np.random.default_rng(seed)
    return [[(l, int(rng.integers(obj.links[l].size))) for l, c in enumerate(counts) for _ in range(c)]
            for _ in range(n)]


def _face_centre_grasp(obj):
    L = obj.links[0]
    return [(0, L.nearest_index(p)[0]) for p in ([0.5, 0, 0.1], [-0.5, 0, -0.1], [0, 0.3, 0.1], [0, -0.3, -0.1])]


def test_opposing_face_grasp_is_fc_on_both_backends_with_checked_certificates(objects):
    obj = objects["box_3d"]
    g = _face_centre_grasp(obj)
    h = analyze_grasp(obj, g, backend="hull")
    c = analyze_grasp(obj, g, backend="conic")
    assert h.force_closure and c.force_closure
    assert 0 < h.quality <= c.q.lower <= c.q.upper
    forces = c.fc.multipliers.reshape(-1, 3)
    chk = conic.check_contact_forces(c.contact_set.G, c.contact_set.mu, forces)
    assert chk["residual"] < 1e-7 and chk["min_cone_slack"] > 0 and chk["sum_normal"] == pytest.approx(1.0)
    # the attaining direction really supports the wrench set at `upper`
    sup = np.max(conic.cap_support(c.contact_set.G, c.contact_set.mu, c.q.normal[None, :]))
    assert sup == pytest.approx(c.q.upper, rel=1e-9)
    d = c.to_dict(obj)
    assert d["certificate"]["kind"] == "contact_forces" and d["space_dim"] == 3 and d["cone"] == "circular"
    assert len(d["grasp"]["contacts"][0]["point"]) == 3


def test_two_contacts_are_never_fc_and_the_direction_proves_it(objects):
    obj = objects["can_3d"]
    for g in _random_grasps(obj, [2], 20, 1):
        h = analyze_grasp(obj, g, backend="hull")
        c = analyze_grasp(obj, g, backend="conic")
        assert not h.force_closure and not c.force_closure and c.quality == 0.0
        chk = conic.check_separating_direction(c.contact_set.G, c.contact_set.mu, c.fc.direction)
        assert chk["max_dot"] <= 1e-7


def test_exact_quality_bounds_are_proven_and_tighten(objects):
    obj = objects["box_3d"]
    g = _face_centre_grasp(obj)
    cs = contact_set_3d(obj, g)
    loose = conic.quality(cs, max_iter=0)
    tight = conic.quality(cs, rel_gap=1e-5, max_iter=8)
    assert loose.lower <= tight.lower <= tight.upper <= loose.upper
    # any direction's exact support bounds Q from above
    rng = np.random.default_rng(0)
    U = rng.normal(size=(2000, cs.dim))
    U /= np.linalg.norm(U, axis=1)[:, None]
    assert np.min(np.max(conic.cap_support(cs.G, cs.mu, U), axis=1)) >= tight.lower * (1 - EPS)
    # a finer inscribed pyramid is a better (still valid) lower bound
    q32 = pyramid_certificate(contact_set_3d(obj, g, cone_edges=16))[2].quality
    assert pyramid_certificate(cs)[2].quality <= q32 <= tight.upper * (1 + EPS)


def test_q_hull_grows_towards_q_exact_with_the_cone_edges(objects):
    obj = objects["box_3d"]
    g = _face_centre_grasp(obj)
    exact = conic.quality(contact_set_3d(obj, g), rel_gap=1e-6, max_iter=10)
    qs = [pyramid_certificate(contact_set_3d(obj, g, cone_edges=m))[2].quality for m in (4, 8, 16)]
    assert qs[0] < qs[1] < qs[2] <= exact.upper * (1 + EPS)
    assert exact.upper - qs[2] < exact.upper - qs[0]


def _bracket_checks(obj, grasps, m, n_quality):
    """FC implications on every grasp; the quality bracket on the first ``n_quality`` FC grasps."""
    mu = obj.friction
    cos = np.cos(np.pi / m)
    n_fc = n_q = 0
    for g in grasps:
        cs = contact_set_3d(obj, g, cone_edges=m)
        cs_in = contact_set_3d(obj, g, mu=mu * cos, cone_edges=m)
        _, fch, qh = pyramid_certificate(cs)
        fc_mu = conic.force_closure(cs)
        fc_in = conic.force_closure(cs_in)
        # pyramid(m, μ) ⊂ cone(μ) and cone(μ cos(π/m)) ⊂ pyramid(m, μ)
        if fch.force_closure:
            assert fc_mu.force_closure or fc_mu.undecided, g
        if fc_in.force_closure and not fc_in.undecided:
            assert fch.force_closure or fch.undecided, g
        n_fc += fch.force_closure
        if fch.force_closure and n_q < n_quality:
            n_q += 1
            up_mu = conic.quality(cs, max_iter=0, initial_edges=4, fc=fc_mu).upper
            assert qh.quality <= up_mu * (1 + EPS) + EPS, g
            if fc_in.force_closure:
                # an inner polytope of the μ cos(π/m) cones (another pyramid, refined by exact support
                # points) lies inside pyramid(m, μ): its Q cannot exceed Q_hull(m, μ)
                lo_in = conic.quality(cs_in, rel_gap=0.0, max_iter=2, initial_edges=3, fc=fc_in).lower
                assert lo_in <= qh.quality * (1 + EPS) + EPS, g
    return n_fc, n_q


@pytest.mark.parametrize("name", sorted(EXAMPLES_3D))
def test_bracket_on_300_random_grasps(objects, name):
    obj = objects[name]
    n_fc, n_q = _bracket_checks(obj, _random_grasps(obj, COUNTS[name], 300, 7), 4, 10)
    assert n_fc >= 5 and n_q >= 5  # the sample exercises both sides


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXAMPLES_3D))
@pytest.mark.parametrize("m", [4, 8])
def test_bracket_on_1000_random_grasps_slow(objects, name, m):
    obj = objects[name]
    _bracket_checks(obj, _random_grasps(obj, COUNTS[name], 1000, 11), m, 1000)


def _agreement(obj, m, n):
    agree = 0
    for g in _random_grasps(obj, [4], n, 5):
        lo = conic.force_closure(contact_set_3d(obj, g, mu=obj.friction * np.cos(np.pi / m)))
        hi = conic.force_closure(contact_set_3d(obj, g))
        if lo.force_closure != hi.force_closure or lo.undecided or hi.undecided:
            continue  # inside the band where pyramid and cone may differ
        _, fch, _ = pyramid_certificate(contact_set_3d(obj, g, cone_edges=m))
        assert fch.force_closure == hi.force_closure, g
        agree += 1
    return agree


def test_hull_with_many_edges_agrees_with_conic_away_from_the_band(objects):
    assert _agreement(objects["can_3d"], 10, 30) >= 20


@pytest.mark.slow
def test_hull_with_32_edges_agrees_with_conic_away_from_the_band_slow(objects):
    assert _agreement(objects["box_3d"], 32, 100) >= 80


def test_quality_is_invariant_under_a_rigid_motion(objects):
    import trimesh

    obj = objects["box_3d"]
    g = _face_centre_grasp(obj)
    # the pyramid's tangent frame is fixed to the world axes: Q_hull is invariant under translations
    shifted = obj.transformed(None, [1.0, 2.0, -3.0])
    assert analyze_grasp(shifted, g).quality == pytest.approx(analyze_grasp(obj, g).quality, rel=1e-9)
    # the circular cone has no frame: the exact Q is invariant under rotations too
    R = trimesh.transformations.rotation_matrix(1.1, [0.3, -1, 2])[:3, :3]
    moved = obj.transformed(R, [1.0, 2.0, -3.0])
    a, b = analyze_grasp(moved, g, backend="conic"), analyze_grasp(obj, g, backend="conic")
    assert a.fc.force_closure and b.fc.force_closure
    assert a.q.lower <= b.q.upper * (1 + 1e-9) and b.q.lower <= a.q.upper * (1 + 1e-9)
    assert a.q.upper - a.q.lower <= 1e-3 * a.q.upper


def test_analyze_grasp_dispatches_on_3d_objects(objects):
    obj = objects["hinged_3d"]
    g = _random_grasps(obj, [3, 2], 1, 0)[0]
    a = icr_opt.analyze_grasp(obj, g, cone_edges=6)
    b = analyze_grasp(obj, g, cone_edges=6)
    assert a.quality == b.quality and a.contact_set.points.shape == (5 * 6, 7)


def test_cli_certify_on_a_3d_object_file(tmp_path, capsys):
    pytest.importorskip("trimesh").creation.box(extents=[1, 0.6, 0.4]).export(tmp_path / "block.obj")
    (tmp_path / "block.json").write_text(json.dumps({"dim": 3, "friction": 0.5,
                                                     "links": [{"mesh": "block.obj", "subdivisions": 2}]}))
    obj = icr_opt.load_object(tmp_path / "block.json")
    pts = [[0.5, 0, 0.1], [-0.5, 0, -0.1], [0, 0.3, 0.1], [0, -0.3, -0.1]]
    (tmp_path / "grasp.json").write_text(json.dumps({"contacts": [{"link": 0, "point": p} for p in pts]}))
    rc = main(["certify", str(tmp_path / "block.json"), str(tmp_path / "grasp.json"), "--json", "--cone-edges", "6"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["force_closure"] and out["cone_edges"] == 6
    g = [(0, obj.links[0].nearest_index(p)[0]) for p in pts]
    assert out["quality"] == pytest.approx(analyze_grasp(obj, g, cone_edges=6).quality, rel=1e-12)
    assert all("snap_distance" in c for c in out["grasp"]["contacts"])
    rc = main(["certify", str(tmp_path / "block.json"), str(tmp_path / "grasp.json"), "--backend", "conic"])
    text = capsys.readouterr().out
    assert rc == 0 and "force closure: yes" in text and "proven bounds" in text
    (tmp_path / "bad.json").write_text(json.dumps({"dim": 3, "friction": 0.5, "links": [{"mesh": "nope.obj"}]}))
    rc = main(["certify", str(tmp_path / "bad.json"), str(tmp_path / "grasp.json")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "bad.json" in err and "links[0].mesh" in err


def test_contact_force_check_of_frictionless_opposed_normals_measures_the_normal_ray(objects):
    """μ = 0: a contact's cone is its normal ray, so the slack of ``[f_n, 0, 0]`` is f_n (0.5 of Σ f_n = 1 for
    two opposed normals pushing equally), a tangential part is outside the ray by its length, and μ > 0
    contacts keep ``μ f_n − ‖f_t‖``.  (A frictionless slack ``μ f_n − ‖f_t‖ = 0`` would call the strictly
    feasible pair borderline.)"""
    from icr_opt.wrench3d import force_maps

    obj = objects["box_3d"]
    p = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    G = force_maps(obj, 0, p, [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    push = np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    chk = conic.check_contact_forces(G, 0.0, push)
    assert chk["residual"] == pytest.approx(0.0, abs=1e-15) and chk["sum_normal"] == 1.0
    assert chk["min_cone_slack"] == pytest.approx(0.5, rel=1e-15)
    assert conic.check_contact_forces(G, [0.0, 0.0], push * 4)["min_cone_slack"] == pytest.approx(0.5, rel=1e-15)
    sliding = push + [[0.0, 0.1, 0.0], [0.0, 0.0, 0.0]]
    assert conic.check_contact_forces(G, 0.0, sliding)["min_cone_slack"] == pytest.approx(-0.1, rel=1e-12)
    assert conic.check_contact_forces(G, 0.5, push)["min_cone_slack"] == pytest.approx(0.25, rel=1e-15)
    assert conic.check_contact_forces(G, [0.0, 0.5], push)["min_cone_slack"] == pytest.approx(0.25, rel=1e-15)
    assert conic.check_contact_forces(G, [0.0, 0.5], sliding[::-1])["min_cone_slack"] == pytest.approx(0.15)
