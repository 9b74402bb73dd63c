"""General kinematics: trees, prismatic joints, closed chains, frictionless contacts (docs/kinematics.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_model_io import _DELETE, _mutate

import icr_opt
from icr_opt import InputError, WrenchBasis, analyze_grasp, link_from_ellipse, link_from_polygon, serial_object
from icr_opt.backends import get_backend
from icr_opt.icr import compute_icrs, verify_icrs
from icr_opt.model import LoopJoint, area_centroid, tree_object
from icr_opt.search import default_contacts_per_link, find_fc_grasp
from icr_opt.wrench import (
    contact_set,
    generalized_wrenches,
    link_primitive_wrenches,
    link_wrench_maps,
    loop_constraints,
    loop_null_space,
    resolve_basis,
    wrench_maps,
)

hull = get_backend("hull")


def _blob(center, axes=(0.6, 0.3), angle=0.0, samples=24):
    return link_from_ellipse(center, axes, angle, samples)


def _bar(a, b, w=0.2, ext=0.25, spacing=0.05):
    a, b = np.asarray(a, float), np.asarray(b, float)
    u = (b - a) / np.linalg.norm(b - a)
    n = np.array([-u[1], u[0]])
    p0, p1 = a - ext * u, b + ext * u
    return link_from_polygon([p0 - w * n, p1 - w * n, p1 + w * n, p0 + w * n], spacing)


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


# --- hand-derived wrenches ---------------------------------------------------------------------------

def test_two_link_prismatic_wrench_matches_hand_computation():
    # Root at origin (0, 0); link 1 slides along u = (0.6, 0.8).
    obj = tree_object([_blob((0, 0)), _blob((2, 1))], 0.5, [-1, 0], ["root", "prismatic"],
                      axes=[[0, 0], [3, 4]], origin=(0, 0))
    f = np.array([[1.0, -2.0]])
    # On link 1 at P = (2, 1): [f, P x f, u . f] = [1, -2, 2*(-2) - 1*1 = -5, 0.6 - 1.6 = -1]
    np.testing.assert_allclose(generalized_wrenches(obj, 1, [[2.0, 1.0]], f), [[1, -2, -5, -1]], atol=1e-12)
    # On link 0 at P = (0.5, 0.2): the prismatic coordinate feels nothing: [1, -2, -1 - 0.2 = -1.2, 0]
    np.testing.assert_allclose(generalized_wrenches(obj, 0, [[0.5, 0.2]], f), [[1, -2, -1.2, 0]], atol=1e-12)
    # torque_length divides the rotational coordinate only, not the prismatic force
    W = generalized_wrenches(obj, 1, [[2.0, 1.0]], f, WrenchBasis("relative", 2.0))
    np.testing.assert_allclose(W, [[1, -2, -2.5, -1]], atol=1e-12)
    assert resolve_basis(obj).kind == "relative"


def test_three_link_tree_wrench_matches_hand_computation():
    # Root 0 with two children: link 1 at a1 = (1, 0), link 2 at a2 = (0, 1); origin (0, 0).
    obj = tree_object([_blob((0, 0)), _blob((1.5, 0)), _blob((0, 1.5))], 0.5, [-1, 0, 0],
                      anchors=[[0, 0], [1, 0], [0, 1]], origin=(0, 0))
    f = np.array([[-1.0, 0.5]])
    P = np.array([[0.5, 2.0]])  # on link 2
    # relative: [f, P x f, 0 (link 1 is not on the path), (P - a2) x f]
    #   P x f = 0.5*0.5 - 2*(-1) = 2.25; (P - a2) x f = (0.5, 1) x f = 0.25 + 1 = 1.25
    np.testing.assert_allclose(generalized_wrenches(obj, 2, P, f, "relative"), [[-1, 0.5, 2.25, 0, 1.25]], atol=1e-12)
    # absolute (link angles): root torque (a2 - o) x f = (0, 1) x f = 1, link 2: 1.25, link 1: 0
    np.testing.assert_allclose(generalized_wrenches(obj, 2, P, f, "absolute"), [[-1, 0.5, 1, 0, 1.25]], atol=1e-12)
    assert resolve_basis(obj).kind == "absolute"  # revolute tree: the paper's basis by default


def _four_bar():
    A, B, C, D = (0.0, 0.0), (0.0, 1.0), (2.0, 1.0), (2.0, 0.0)  # a parallelogram
    links = [_bar(A, D), _bar(A, B), _bar(B, C), _bar(C, D)]
    return tree_object(links, 0.5, [-1, 0, 1, 2], anchors=[A, A, B, C], origin=A, loops=[(3, 0, D)])


def test_four_bar_has_one_internal_degree_of_freedom_and_the_parallelogram_motion():
    obj = _four_bar()
    A = loop_constraints(obj)
    assert A.shape == (2, 6) and np.linalg.matrix_rank(A) == 2
    assert obj.dim == 4  # 3 rigid-body coordinates + 1 internal
    N = loop_null_space(obj)
    np.testing.assert_allclose(N.T @ N, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(A @ N, 0, atol=1e-12)
    # Hand-derived: crank turns by w, the coupler translates (relative angle -w), the rocker turns back (+w).
    qdot = np.array([0, 0, 0, 1.0, -1.0, 1.0])
    np.testing.assert_allclose(A @ qdot, 0, atol=1e-12)
    np.testing.assert_allclose(N @ (N.T @ qdot), qdot, atol=1e-12)  # it lies in the null space
    # A motion that breaks the loop (the crank alone) does not.
    assert np.linalg.norm(A @ np.array([0, 0, 0, 1.0, 0, 0])) > 0.5
    # Reduced wrench of a force on the coupler does the same work on that motion: W · s = f · v(P).
    P, f = np.array([1.0, 1.1]), np.array([0.3, -0.7])
    W = generalized_wrenches(obj, 2, P[None], f[None])[0]
    v = np.array([-1.0, 0.0])  # crank tip B = (0, 1) turning at w = 1 moves at (-1, 0); the coupler translates
    assert W @ (N.T @ qdot) == pytest.approx(f @ v, abs=1e-12)


def test_slider_crank_has_one_internal_degree_of_freedom():
    obj = _slider_crank(np.random.default_rng(0))
    assert obj.n_coordinates == 6 and obj.dim == 4
    A = loop_constraints(obj)
    # Hand-derived: with the ground fixed, turning the crank by w moves the pin C along x only; the slider
    # follows at the same speed.  Rod angle rate from the loop, slider speed = C's x-velocity.
    B, C = obj.anchors[2], obj.anchors[3]
    vB = np.array([-B[1], B[0]])  # crank about A = (0, 0) at w = 1
    rod = C - B
    w_rod_abs = -vB[1] / rod[0]  # C's y-velocity vB_y + w_rod * rod_x must vanish
    vC = vB + w_rod_abs * np.array([-rod[1], rod[0]])
    qdot = np.array([0, 0, 0, 1.0, w_rod_abs - 1.0, vC[0]])
    np.testing.assert_allclose(A @ qdot, 0, atol=1e-12)


def test_absolute_basis_is_refused_for_prismatic_joints_and_loops():
    with pytest.raises(InputError, match="absolute"):
        resolve_basis(_four_bar(), "absolute")
    prism = tree_object([_blob((0, 0)), _blob((2, 1))], 0.5, [-1, 0], ["root", "prismatic"], axes=[[0, 0], [1, 0]])
    with pytest.raises(InputError, match="prismatic"):
        analyze_grasp(prism, [(0, 0), (0, 8), (1, 3), (1, 15)], basis="absolute")


# --- regression on serial revolute chains ------------------------------------------------------------

def _random_chain(rng, n):
    joints = np.cumsum(rng.normal(size=(n + 1, 2)) * 1.5, axis=0)
    links = [_blob((joints[i] + joints[i + 1]) / 2, (1.0, 0.3), rng.uniform(0, np.pi), 20) for i in range(n)]
    return serial_object(links, joints, 0.4)


@pytest.mark.parametrize("seed", range(4))
def test_serial_chain_bases_reproduce_the_paper_and_the_relative_torques(ref, seed):
    rng = np.random.default_rng(seed)
    obj = _random_chain(rng, 1 + seed)
    for link in range(obj.n_links):
        P, f = rng.normal(size=(6, 2)) * 3, rng.normal(size=(6, 2))
        paper = np.array([ref.wrench(obj.joints, link, p, q) for p, q in zip(P, f)])
        np.testing.assert_allclose(generalized_wrenches(obj, link, P, f, "absolute"), paper, rtol=0, atol=1e-12)
        np.testing.assert_allclose(generalized_wrenches(obj, link, P, f), paper, rtol=0, atol=1e-12)  # auto
        # relative: the torque about every joint on the path to the link
        rel = np.array([np.r_[q, [_cross(p - obj.joints[k], q) if k <= link else 0.0 for k in range(obj.n_links)]]
                        for p, q in zip(P, f)])
        np.testing.assert_allclose(generalized_wrenches(obj, link, P, f, "relative"), rel, rtol=0, atol=1e-12)


# --- invariances -------------------------------------------------------------------------------------

def _tree(rng, n, prismatic=0.0, mu=0.5):
    """A random tree of ellipse links; each joint revolute, or prismatic with probability ``prismatic``."""
    centers = [np.zeros(2)]
    links = [_blob((0, 0), (1.0, 0.6), rng.uniform(0, np.pi), 40)]
    parents, types, anchors, axes = [-1], ["root"], [np.zeros(2)], [np.zeros(2)]
    for i in range(1, n):
        p = int(rng.integers(0, i))
        d = rng.normal(size=2)
        d /= np.linalg.norm(d)
        at = centers[p] + 0.7 * d
        c = at + 0.8 * d
        links.append(_blob(c, (0.9, 0.35), np.arctan2(d[1], d[0]), 40))
        centers.append(c)
        parents.append(p)
        types.append("prismatic" if rng.random() < prismatic else "revolute")
        anchors.append(at)
        axes.append(d)
    return tree_object(links, mu, parents, types, anchors, axes)


def _quad_loop(rng, locked=False, mu=0.5):
    """A random four-bar (or, with ``locked``, a triangle) of bars pinned at their corners."""
    k = 3 if locked else 4
    ang = np.sort(rng.uniform(0, 2 * np.pi, k)) if not locked else np.array([0.3, 2.2, 4.2]) + rng.uniform(-0.3, 0.3, 3)
    rad = rng.uniform(1.5, 2.5, k)
    P = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    links = [_bar(P[i], P[(i + 1) % k]) for i in range(k)]
    anchors = [P[0]] + [P[i] for i in range(1, k)]
    return tree_object(links, mu, list(range(-1, k - 1)), anchors=anchors, loops=[(k - 1, 0, P[0])])


def _slider_crank(rng, mu=0.5):
    """A random slider-crank: ground 0, crank 1 (revolute), rod 2 (revolute), slider 3 (prismatic on the
    ground), the rod pinned to the slider by a loop joint: a closed chain through a prismatic joint."""
    A = np.zeros(2)
    r = rng.uniform(0.8, 1.2)
    phi = rng.uniform(0.4, 1.2)
    B = A + r * np.array([np.cos(phi), np.sin(phi)])
    C = np.array([B[0] + rng.uniform(2.0, 2.8), 0.0])
    links = [_bar((-1.0, -0.6), (C[0] + 1.2, -0.6), w=0.2), _bar(A, B, w=0.15), _bar(B, C, w=0.12),
             link_from_polygon([C + (-0.4, -0.25), C + (0.4, -0.25), C + (0.4, 0.25), C + (-0.4, 0.25)], 0.05)]
    return tree_object(links, mu, [-1, 0, 1, 0], ["root", "revolute", "revolute", "prismatic"],
                       anchors=[A, A, B, C], axes=[[0, 0], [0, 0], [0, 0], [1, 0]], origin=(0.0, -0.6),
                       loops=[(2, 3, C)])


def _fc_grasps(obj, seeds, **kw):
    return [find_fc_grasp(obj, seed=s, **kw).grasp for s in seeds]


def test_force_closure_is_the_same_in_every_basis(ref):
    rng = np.random.default_rng(3)
    obj = _tree(rng, 4)
    bases = [WrenchBasis("absolute"), WrenchBasis("relative"), WrenchBasis("relative", 3.0), WrenchBasis("absolute", 0.2)]
    grasps = _fc_grasps(obj, range(3))
    for g in grasps:
        pairs = g.pairs()
        for c in range(len(pairs)):  # the grasp and neighbours that are often not FC
            trial = list(pairs)
            trial[c] = (trial[c][0], (trial[c][1] + 7 * (c + 1)) % obj.links[trial[c][0]].size)
            for gg in (pairs, trial):
                verdicts = {analyze_grasp(obj, gg, basis=b).force_closure for b in bases}
                assert len(verdicts) == 1, (gg, verdicts)


@pytest.mark.parametrize("kind", ["tree", "prismatic", "four_bar"])
def test_quality_invariant_under_rigid_motion_of_the_whole_object(kind):
    rng = np.random.default_rng(11)
    obj = {"tree": lambda: _tree(rng, 4), "prismatic": lambda: _tree(rng, 3, prismatic=1.0),
           "four_bar": lambda: _quad_loop(rng)}[kind]()
    moved = obj.transformed(1.1, (3.0, -2.0))
    for g in _fc_grasps(obj, range(2)):
        q0 = analyze_grasp(obj, g).quality
        assert q0 > 0
        assert analyze_grasp(moved, g).quality == pytest.approx(q0, rel=1e-9)


def test_quality_invariant_under_a_change_of_orthonormal_null_space_basis():
    rng = np.random.default_rng(5)
    obj = _quad_loop(rng)
    N = loop_null_space(obj)
    R, _ = np.linalg.qr(rng.normal(size=(obj.dim, obj.dim)))  # a random orthogonal change of basis
    for g in _fc_grasps(obj, range(3)):
        cs = contact_set(obj, g.pairs())
        # the full (unreduced) wrench maps, reduced by N and by N R
        G_full = np.stack([np.einsum("ij,mjk->mik", N, link_wrench_maps(obj, l, "relative")[[j]])[0]
                           for l, j in g.pairs()])
        np.testing.assert_allclose(np.einsum("ji,mjk->mik", N, G_full), cs.G, atol=1e-12)
        G_rot = np.einsum("ji,mjk->mik", N @ R, G_full)
        q = hull.quality(cs).quality
        q_rot = hull.quality(icr_opt.wrench.ContactSet.from_arrays(G_rot, obj.friction)).quality
        assert q > 0 and q_rot == pytest.approx(q, rel=1e-9)


def test_locked_triangle_is_a_rigid_body_on_the_same_points():
    rng = np.random.default_rng(2)
    tri = _quad_loop(rng, locked=True)
    assert tri.dim == 3
    rigid_rows = []  # the same boundary points as one rigid body about the same origin
    for g in _fc_grasps(tri, range(3)) + [icr_opt.Grasp([(l, int(rng.integers(tri.links[l].size))) for l in (0, 0, 1, 2)])
                                          for _ in range(20)]:
        pairs = g.pairs()
        pts = np.array([tri.links[l].points[j] for l, j in pairs])
        nrm = np.array([tri.links[l].normals[j] for l, j in pairs])
        rigid = serial_object([link_from_ellipse((0, 0), (1, 1), 0, 8)], [tri.origin, tri.origin + 1], tri.friction)
        G_rigid = wrench_maps(rigid, 0, pts, nrm)
        a = analyze_grasp(tri, pairs)
        b = hull.quality(icr_opt.wrench.ContactSet.from_arrays(G_rigid, tri.friction))
        assert a.force_closure == b.force_closure
        assert a.quality == pytest.approx(b.quality, rel=1e-9, abs=1e-12)  # N is a rotation of the rigid coordinates
        rigid_rows.append(a.force_closure)
    assert any(rigid_rows) and not all(rigid_rows)


# --- frictionless contacts ---------------------------------------------------------------------------

def test_frictionless_primitives_are_the_normal_force():
    obj = icr_opt.load_object("frictionless_pair")
    assert obj.friction == 0.0
    P = link_primitive_wrenches(obj, 1)
    G = link_wrench_maps(obj, 1)
    np.testing.assert_array_equal(P[:, 0], P[:, 1])
    np.testing.assert_allclose(P[:, 0], G[:, :, 0], atol=0)
    assert default_contacts_per_link(obj) == (3, 3)
    assert default_contacts_per_link(obj.with_friction(0.5)) == (2, 2)
    assert default_contacts_per_link(icr_opt.load_object("rigid_box"), mu=0.0) == (4,)


def test_frictionless_search_refuses_too_few_contacts():
    obj = icr_opt.load_object("frictionless_polygon")
    with pytest.raises(InputError, match="at least 4 contacts"):
        find_fc_grasp(obj, (3,))
    box = icr_opt.load_object("rigid_box")
    find_fc_grasp(box, (2,))  # with friction, two contacts can do
    with pytest.raises(InputError, match="frictionless"):
        find_fc_grasp(box, (3,), mu=0.0)


def test_impossible_layouts_on_a_closed_chain_are_refused_up_front():
    fb = icr_opt.load_object("four_bar")
    with pytest.raises(InputError, match="3 of the 4"):  # link 0 alone moves as one rigid body
        find_fc_grasp(fb, (6, 0, 0, 0), mu=0.0)
    with pytest.raises(InputError, match="at least 5 contacts"):
        find_fc_grasp(fb, (1, 1, 1, 1), mu=0.0)
    assert find_fc_grasp(fb, (2, 1, 1, 1), mu=0.0).quality > 0


def test_frictionless_cone_rule_equals_primitive_rule():
    for name in ("frictionless_polygon", "frictionless_pair"):
        obj = icr_opt.load_object(name)
        g = find_fc_grasp(obj, seed=1).grasp
        a = compute_icrs(obj, g, rule="primitive")
        for backend in ("hull", "conic"):  # closed form and LPs
            b = compute_icrs(obj, g, rule="cone", backend=backend)
            assert [r.indices.tolist() for r in a.regions] == [r.indices.tolist() for r in b.regions]
        assert verify_icrs(obj, a, samples=60).ok


def test_frictionless_search_defaults_to_the_origin_side_and_keeps_the_paper_side_as_an_option():
    obj = icr_opt.load_object("frictionless_polygon")
    fast = [find_fc_grasp(obj, seed=s).iterations for s in range(5)]
    slow = [find_fc_grasp(obj, seed=s, candidate_side="centroid").iterations for s in range(5)]
    assert max(fast) <= 10 and sum(slow) > 5 * sum(fast)


def test_frictionless_quality_never_exceeds_the_frictional_one():
    obj = icr_opt.load_object("frictionless_pair")
    for g in _fc_grasps(obj, range(2)):
        q0 = analyze_grasp(obj, g).quality
        assert q0 > 0 and analyze_grasp(obj, g, mu=0.3).quality >= q0 * (1 - 1e-9)


# --- unseen objects of each kind: backends agree, regions verify ---------------------------------------

_KINDS = {
    "tree": lambda rng: _tree(rng, 4),
    "prismatic": lambda rng: _tree(rng, 3, prismatic=0.7),
    "four_bar": lambda rng: _quad_loop(rng),
    "locked": lambda rng: _quad_loop(rng, locked=True),
    "frictionless": lambda rng: _tree(rng, 2, mu=0.0),
    "slider_crank": lambda rng: _slider_crank(rng),
}


def _check_unseen(kind: int, obj_seed: int, n_search: int, n_random: int) -> None:
    """One generated object: hull and conic agree on FC and Q, the regions of a solve verify and are reachable."""
    rng = np.random.default_rng(1000 * obj_seed + sum(map(ord, kind)))
    obj = _KINDS[kind](rng)
    reach = [np.flatnonzero(obj.reachable(l)) for l in range(obj.n_links)]
    for s in range(n_search):
        g = find_fc_grasp(obj, seed=s).grasp
        pairs = g.pairs()
        # the FC grasp and random grasps with the same layout (mostly not FC)
        grasps = [pairs] + [[(l, int(rng.choice(reach[l]))) for l, _ in pairs] for _ in range(n_random)]
        for gg in grasps:
            h, c = analyze_grasp(obj, gg, backend="hull"), analyze_grasp(obj, gg, backend="conic")
            if not (h.fc.undecided or c.fc.undecided):
                assert h.force_closure == c.force_closure, (kind, obj_seed, gg)
            assert c.quality == pytest.approx(h.quality, rel=1e-6, abs=1e-9), (kind, obj_seed, gg)
        res = compute_icrs(obj, g, fraction=0.5)
        v = verify_icrs(obj, res, samples=40)
        assert v.ok, (kind, obj_seed, s, v.worst_quality, res.quality_threshold)
        assert sum(r.size for r in res.regions) > len(pairs)
        assert all(obj.reachable(r.link)[r.indices].all() for r in res.regions)


@pytest.mark.parametrize("obj_seed", range(3))
@pytest.mark.parametrize("kind", sorted(_KINDS))
def test_unseen_objects_hull_and_conic_agree_and_regions_verify(kind, obj_seed):
    _check_unseen(kind, obj_seed, n_search=2, n_random=3)


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(_KINDS))
def test_unseen_objects_sweep(kind):
    for obj_seed in range(3, 23):
        _check_unseen(kind, obj_seed, n_search=3, n_random=10)


# --- built-in examples --------------------------------------------------------------------------------

NEW_EXAMPLES = ["palm_two_fingers", "slider", "four_bar", "locked_triangle", "frictionless_polygon", "frictionless_pair"]


@pytest.mark.parametrize("name", NEW_EXAMPLES)
def test_new_builtin_examples_solve_and_verify(name):
    obj = icr_opt.load_object(name)
    s = find_fc_grasp(obj, seed=0)
    res = compute_icrs(obj, s.grasp)
    assert verify_icrs(obj, res, samples=50).ok
    assert all(r.size >= 1 and obj.reachable(r.link)[r.indices].all() for r in res.regions)


def test_kinds_of_the_builtin_examples():
    palm = icr_opt.load_object("palm_two_fingers")
    assert palm.parents.tolist() == [-1, 0, 1, 0, 3] and palm.dim == 7 and palm.joints is None
    np.testing.assert_allclose(palm.origin, area_centroid(palm.links[0].points))
    slider = icr_opt.load_object("slider")
    assert slider.joint_types == ("root", "prismatic", "revolute") and slider.dim == 5
    assert icr_opt.load_object("four_bar").dim == 4
    assert icr_opt.load_object("locked_triangle").dim == 3


# --- object JSON ----------------------------------------------------------------------------------------

def _doc():
    sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    return {"name": "t", "friction": 0.5, "links": [
        {"polygon": sq, "spacing": 0.1},
        {"polygon": [[1, 0], [2, 0], [2, 1], [1, 1]], "spacing": 0.1,
         "joint": {"type": "revolute", "parent": 0, "at": [1.0, 0.5]}},
        {"polygon": [[0, 1], [1, 1], [1, 2], [0, 2]], "spacing": 0.1,
         "joint": {"type": "prismatic", "parent": 0, "axis": [0.0, 2.0]}},
        {"polygon": [[1, 1], [2, 1], [2, 2], [1, 2]], "spacing": 0.1,
         "joint": {"type": "revolute", "parent": 1, "at": [1.5, 1.0]}}],
        "loops": [{"links": [2, 3], "at": [1.0, 1.5]}]}


def test_object_json_with_tree_prismatic_and_loop(tmp_path):
    p = tmp_path / "o.json"
    p.write_text(json.dumps(_doc()))
    obj = icr_opt.load_object(p)
    assert obj.parents.tolist() == [-1, 0, 0, 1]
    assert obj.joint_types == ("root", "revolute", "prismatic", "revolute")
    np.testing.assert_allclose(obj.axes[2], [0, 1])
    np.testing.assert_allclose(obj.origin, [0.5, 0.5])  # link 0's area centroid
    np.testing.assert_allclose(obj.anchors[2], [0.5, 1.5])  # a prismatic link's marker: its centroid
    assert obj.loops == (LoopJoint(2, 3, (1.0, 1.5)),)
    assert obj.dim == 6 - 2
    d = _doc()
    d["origin"] = [0.0, 0.0]
    p.write_text(json.dumps(d))
    np.testing.assert_allclose(icr_opt.load_object(p).origin, [0, 0])


def test_rigid_object_may_omit_joints(tmp_path):
    p = tmp_path / "o.json"
    p.write_text(json.dumps({"friction": 0.0, "links": [{"polygon": [[0, 0], [4, 0], [4, 2], [0, 2]], "spacing": 0.1}]}))
    obj = icr_opt.load_object(p)
    np.testing.assert_allclose(obj.origin, [2, 1])
    assert obj.dim == 3 and obj.friction == 0.0


BAD = {
    "parent_not_earlier": (_mutate(["links", 1, "joint", "parent"], 1), "links[1].joint.parent"),
    "parent_later": (_mutate(["links", 1, "joint", "parent"], 3), "links[1].joint.parent"),
    "parent_negative": (_mutate(["links", 1, "joint", "parent"], -1), "links[1].joint.parent"),
    "zero_axis": (_mutate(["links", 2, "joint", "axis"], [0, 0]), "links[2].joint.axis"),
    "nonfinite_axis": (_mutate(["links", 2, "joint", "axis"], [1e999, 0]), "links[2].joint.axis"),
    "loop_missing_link": (_mutate(["loops", 0, "links"], [2, 7]), "loops[0].links"),
    "loop_self": (_mutate(["loops", 0, "links"], [2, 2]), "loops[0].links"),
    "joints_and_joint": (_mutate(["joints"], [[0, 0], [1, 0], [1, 1], [1, 2], [2, 2]]), "joints"),
    "negative_friction": (_mutate(["friction"], -0.1), "friction"),
    "missing_joint": (_mutate(["links", 3, "joint"], _DELETE), "links[3]"),
    "root_with_joint": (_mutate(["links", 0, "joint"], {"type": "revolute", "parent": 0, "at": [0, 0]}), "links[0].joint"),
    "unknown_type": (_mutate(["links", 1, "joint", "type"], "helical"), "links[1].joint.type"),
    "revolute_without_at": (_mutate(["links", 1, "joint", "at"], _DELETE), "links[1].joint"),
    "prismatic_without_axis": (_mutate(["links", 2, "joint", "axis"], _DELETE), "links[2].joint"),
    "revolute_with_axis": (_mutate(["links", 1, "joint", "axis"], [1, 0]), "links[1].joint"),
    "loop_without_at": (_mutate(["loops", 0, "at"], _DELETE), "loops[0]"),
    "loops_not_list": (_mutate(["loops"], {"links": [2, 3]}), "loops"),
    "origin_bad": (_mutate(["origin"], [0, "x"]), "origin"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_kinematics_in_object_json_is_one_line_input_error(tmp_path, case):
    fix, field = BAD[case]
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(fix(_doc())).replace("Infinity", "1e999"))
    with pytest.raises(InputError) as info:
        icr_opt.load_object(p)
    msg = str(info.value)
    assert str(p) in msg and field in msg and "\n" not in msg, msg


def test_serial_joints_list_still_means_the_revolute_chain(examples):
    obj = examples["paper_ex2"]
    assert obj.joint_types == ("root",) + ("revolute",) * (obj.n_links - 1) and not obj.loops
    np.testing.assert_allclose(obj.origin, obj.joints[0])
    np.testing.assert_allclose(obj.anchors, obj.joints[:-1])
    # the same chain written joint by joint gives the same wrenches
    tree = tree_object(obj.links, obj.friction, obj.parents, anchors=obj.anchors, origin=obj.origin)
    for l in range(obj.n_links):
        np.testing.assert_allclose(link_wrench_maps(tree, l), link_wrench_maps(obj, l), atol=1e-12)


# --- command line ---------------------------------------------------------------------------------------

def _cli(capsys, argv):
    from icr_opt.cli import main

    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_solves_a_closed_chain_and_verifies_it(capsys, tmp_path):
    out = tmp_path / "r.json"
    rc, _, err = _cli(capsys, ["solve", "four_bar", "--out", out, "--quiet"])
    assert rc == 0, err
    data = json.loads(out.read_text())
    assert data["basis"]["kind"] == "relative" and len(data["regions"]) == 6
    rc, _, err = _cli(capsys, ["verify", "four_bar", out])
    assert rc == 0, err


def test_cli_absolute_basis_on_a_prismatic_object_is_one_line_error(capsys):
    rc, _, err = _cli(capsys, ["solve", "slider", "--basis", "absolute", "--quiet"])
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "absolute" in err


def test_cli_mu_zero_makes_a_rigid_box_frictionless(capsys, tmp_path):
    out = tmp_path / "r.json"
    rc, _, err = _cli(capsys, ["solve", "rigid_box", "--mu", "0", "--out", out, "--quiet"])
    assert rc == 0, err
    data = json.loads(out.read_text())
    assert data["friction"] == 0.0 and len(data["regions"]) == 4  # d + 1 = 4 frictionless contacts
    rc, _, err = _cli(capsys, ["verify", "rigid_box", out])
    assert rc == 0, err
    rc, _, err = _cli(capsys, ["solve", "rigid_box", "--mu", "0", "--contacts", "3", "--quiet"])
    assert rc == 2 and "at least 4" in err


def test_tree_object_needs_the_positions_of_revolute_joints():
    with pytest.raises(InputError, match="anchors"):
        tree_object([_blob((0, 0)), _blob((2, 0))], 0.5, [-1, 0])
    slide = tree_object([_blob((0, 0)), _blob((2, 0))], 0.5, [-1, 0], ["root", "prismatic"], axes=[[0, 0], [0, 2]])
    np.testing.assert_allclose(slide.anchors[1], area_centroid(slide.links[1].points))
    np.testing.assert_allclose(slide.axes[1], [0, 1])
