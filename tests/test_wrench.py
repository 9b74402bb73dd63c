"""Generalized wrenches, primitive wrenches and wrench bases (docs/concepts.md)."""

from __future__ import annotations

import numpy as np
import pytest

import icr_opt
from icr_opt import InputError, WrenchBasis, analyze_grasp, link_from_ellipse, link_from_polygon, serial_object
from icr_opt.search import find_fc_grasp
from icr_opt.wrench import basis_matrix, contact_set, generalized_wrenches, link_primitive_wrenches, wrench_maps


def _dummy_links(n):
    # Shapes are irrelevant for generalized_wrenches at explicit points.
    return [link_from_ellipse((i, 0.0), (0.6, 0.3), samples=12) for i in range(n)]


@pytest.fixture
def two_link():
    return serial_object(_dummy_links(2), [(0, 0), (2, 0), (3, 1)], 0.5)


@pytest.fixture
def three_link():
    return serial_object(_dummy_links(3), [(0, 0), (2, 0), (3, 1), (3, 3)], 0.5)


# --- hand-computed generalized wrenches --------------------------------------------------------

def test_two_link_wrench_of_force_on_second_link_matches_hand_computation(two_link):
    # f = (1, -2) at P = (2.5, 1) on link 1 (joint Q1 = (2, 0)).
    # tau_0 = r_1 x f = (2, 0) x (1, -2) = 2*(-2) - 0*1 = -4
    # tau_1 = p x f   = (0.5, 1) x (1, -2) = 0.5*(-2) - 1*1 = -2
    W = generalized_wrenches(two_link, 1, np.array([[2.5, 1.0]]), np.array([[1.0, -2.0]]))
    np.testing.assert_allclose(W, [[1.0, -2.0, -4.0, -2.0]], atol=1e-12)


def test_two_link_wrench_of_force_on_first_link_has_no_torque_on_second(two_link):
    # f = (1, -2) at P = (1, 0.5) on link 0: tau_0 = (1, 0.5) x (1, -2) = -2 - 0.5 = -2.5, tau_1 = 0
    W = generalized_wrenches(two_link, 0, np.array([[1.0, 0.5]]), np.array([[1.0, -2.0]]))
    np.testing.assert_allclose(W, [[1.0, -2.0, -2.5, 0.0]], atol=1e-12)


def test_three_link_wrenches_match_hand_computation(three_link):
    f = np.array([[-1.0, 0.5]])
    # On link 2 at P = (3.5, 2):
    #   tau_0 = (2, 0) x f = 2*0.5 - 0 = 1
    #   tau_1 = (1, 1) x f = 0.5 + 1 = 1.5
    #   tau_2 = (0.5, 1) x f = 0.25 + 1 = 1.25
    W2 = generalized_wrenches(three_link, 2, np.array([[3.5, 2.0]]), f)
    np.testing.assert_allclose(W2, [[-1.0, 0.5, 1.0, 1.5, 1.25]], atol=1e-12)
    # On link 1 at P = (2.5, 0.8): tau_0 = 1, tau_1 = (0.5, 0.8) x f = 0.25 + 0.8 = 1.05, tau_2 = 0
    W1 = generalized_wrenches(three_link, 1, np.array([[2.5, 0.8]]), f)
    np.testing.assert_allclose(W1, [[-1.0, 0.5, 1.0, 1.05, 0.0]], atol=1e-12)
    # On link 0 at P = (1, -0.2): tau_0 = (1, -0.2) x f = 0.5 - 0.2 = 0.3
    W0 = generalized_wrenches(three_link, 0, np.array([[1.0, -0.2]]), f)
    np.testing.assert_allclose(W0, [[-1.0, 0.5, 0.3, 0.0, 0.0]], atol=1e-12)


def test_relative_basis_torques_are_torques_about_each_joint(three_link):
    rel = WrenchBasis("relative")
    f = np.array([[-1.0, 0.5]])
    # P = (3.5, 2) on link 2: torque of f about Q0 = (0,0): (3.5, 2) x f = 1.75 + 2 = 3.75;
    # about Q1 = (2, 0): (1.5, 2) x f = 0.75 + 2 = 2.75; about Q2 = (3, 1): (0.5, 1) x f = 1.25.
    W = generalized_wrenches(three_link, 2, np.array([[3.5, 2.0]]), f, rel)
    np.testing.assert_allclose(W, [[-1.0, 0.5, 3.75, 2.75, 1.25]], atol=1e-12)
    # P = (2.5, 0.8) on link 1: about Q0: 1.25 + 0.8 = 2.05; about Q1: (0.5, 0.8) x f = 1.05; joint 2 is above: 0.
    W = generalized_wrenches(three_link, 1, np.array([[2.5, 0.8]]), f, rel)
    np.testing.assert_allclose(W, [[-1.0, 0.5, 2.05, 1.05, 0.0]], atol=1e-12)


def test_relative_basis_equals_torque_about_joint_on_random_points(three_link):
    rng = np.random.default_rng(5)
    joints = three_link.joints
    rel = WrenchBasis("relative")
    for link in range(3):
        P = rng.normal(size=(20, 2)) * 3
        f = rng.normal(size=(20, 2))
        W = generalized_wrenches(three_link, link, P, f, rel)
        for j in range(20):
            for k in range(3):
                expect = 0.0
                if k <= link:
                    r = P[j] - joints[k]
                    expect = r[0] * f[j, 1] - r[1] * f[j, 0]
                assert W[j, 2 + k] == pytest.approx(expect, abs=1e-10)


def test_generalized_wrench_matches_reference_on_random_chain(ref):
    rng = np.random.default_rng(11)
    joints = np.cumsum(rng.normal(size=(5, 2)), axis=0)
    obj = serial_object(_dummy_links(4), joints, 0.3)
    for link in range(4):
        P = rng.normal(size=(10, 2))
        f = rng.normal(size=(10, 2))
        W = generalized_wrenches(obj, link, P, f)
        expect = np.array([ref.wrench(joints, link, P[j], f[j]) for j in range(10)])
        np.testing.assert_allclose(W, expect, atol=1e-12)


def test_torque_length_divides_torques_only(three_link):
    f = np.array([[-1.0, 0.5]])
    W = generalized_wrenches(three_link, 2, np.array([[3.5, 2.0]]), f, WrenchBasis("absolute", 2.0))
    np.testing.assert_allclose(W, [[-1.0, 0.5, 0.5, 0.75, 0.625]], atol=1e-12)
    W = generalized_wrenches(three_link, 2, np.array([[3.5, 2.0]]), f, WrenchBasis("relative", 0.5))
    np.testing.assert_allclose(W, [[-1.0, 0.5, 7.5, 5.5, 2.5]], atol=1e-12)


def test_basis_matrix_is_invertible_and_maps_paper_to_relative(three_link):
    # basis_matrix maps the Jacobian (relative) wrench to a basis; paper -> relative is B_rel B_abs^-1.
    B_abs = basis_matrix(three_link, WrenchBasis("absolute"))
    B_rel = basis_matrix(three_link, WrenchBasis("relative"))
    np.testing.assert_allclose(B_rel, np.eye(5))
    # Serial chain: tau_rel_k = sum of tau_abs_j for j >= k (upper triangular ones).
    expect = np.eye(5)
    expect[2:, 2:] = np.triu(np.ones((3, 3)))
    np.testing.assert_allclose(B_rel @ np.linalg.inv(B_abs), expect, atol=1e-12)
    assert abs(np.linalg.det(B_abs)) > 0.5


# --- primitive wrenches --------------------------------------------------------------------------

def test_primitive_wrench_order_left_edge_first():
    # Rigid object, joint (base) at (0, 0). Point (1, 2) with inward normal (0, 1):
    # t = rot90(n) = (-1, 0); f_l = n + mu t = (-0.4, 1); f_r = n - mu t = (0.4, 1).
    # tau(f_l) = (1, 2) x (-0.4, 1) = 1 + 0.8 = 1.8;  tau(f_r) = 1 - 0.8 = 0.2
    link = icr_opt.link_from_points([[1, 2], [0, 3], [-1, 2], [0, 1.5]],
                                    [[0, 1], [0, -1], [0, 1], [0, 1]], check_inward=False)
    obj = serial_object([link], [(0, 0), (1, 0)], 0.4)
    P = link_primitive_wrenches(obj, 0)
    assert P.shape == (4, 2, 3)
    np.testing.assert_allclose(P[0, 0], [-0.4, 1.0, 1.8], atol=1e-12)
    np.testing.assert_allclose(P[0, 1], [0.4, 1.0, 0.2], atol=1e-12)


def test_wrench_maps_columns_are_normal_and_tangent(two_link):
    n = np.array([[0.6, 0.8]])
    G = wrench_maps(two_link, 1, np.array([[2.5, 1.0]]), n)
    # normal force (0.6, 0.8): tau_0 = (2,0) x n = 1.6; tau_1 = (0.5, 1) x n = 0.4 - 0.6 = -0.2
    np.testing.assert_allclose(G[0, :, 0], [0.6, 0.8, 1.6, -0.2], atol=1e-12)
    # tangent (-0.8, 0.6): tau_0 = 1.2; tau_1 = 0.3 + 0.8 = 1.1
    np.testing.assert_allclose(G[0, :, 1], [-0.8, 0.6, 1.2, 1.1], atol=1e-12)


def test_contact_set_rows_are_contact_major(ref):
    obj = icr_opt.load_object("paper_ex2")
    pairs = [(0, 5), (2, 40), (1, 17)]
    cs = contact_set(obj, pairs)
    contacts = [(l, obj.links[l].points[j], obj.links[l].normals[j]) for l, j in pairs]
    np.testing.assert_allclose(cs.points, ref.primitives(obj.joints, contacts, obj.friction), atol=1e-12)


def test_wrench_basis_rejects_bad_options():
    with pytest.raises(InputError):
        WrenchBasis("joint")
    for bad in (0.0, -1.0, float("nan"), float("inf"), True):
        with pytest.raises(InputError):
            WrenchBasis("absolute", bad)


# --- basis (in)dependence of FC and Q -----------------------------------------------------------

def _random_grasps(obj, rng, count):
    """Mostly non-FC random grasps plus FC ones from the search and their perturbations."""
    from icr_opt.search import default_contacts_per_link
    counts = default_contacts_per_link(obj)
    links = np.repeat(np.arange(obj.n_links), counts)
    sizes = np.array([l.size for l in obj.links])
    out = [list(zip(links.tolist(), rng.integers(0, sizes[links]).tolist())) for _ in range(count)]
    for seed in range(count // 4):
        g = find_fc_grasp(obj, seed=seed).grasp.pairs()
        out.append(g)
        c = int(rng.integers(len(g)))
        l, j = g[c]
        g2 = list(g)
        g2[c] = (l, int((j + rng.integers(-15, 16)) % sizes[l]))
        out.append(g2)
    return out


def test_force_closure_is_basis_independent_but_quality_is_not(examples):
    rng = np.random.default_rng(2024)
    bases = [WrenchBasis("relative"), WrenchBasis("absolute", 3.0), WrenchBasis("relative", 0.7)]
    n_fc = n_nonfc = compared = skipped = 0
    quality_differs = False
    for name, obj in examples.items():
        for g in _random_grasps(obj, rng, 40):
            a0 = analyze_grasp(obj, g)
            for b in bases:
                if b.kind == "absolute" and not obj.is_serial_revolute:
                    continue  # link angles are no coordinates with prismatic joints or loops
                a1 = analyze_grasp(obj, g, basis=b)
                # Margins of exactly ~0 are structural (a facet through the origin, e.g. the hyperplane
                # tau_k = 0 when link k's contacts all push one way): not FC in every basis.  Only
                # genuinely borderline margins are skipped.
                if (a0.fc.undecided or a1.fc.undecided) and max(abs(a0.fc.margin), abs(a1.fc.margin)) > 1e-12:
                    skipped += 1
                    continue
                compared += 1
                assert a1.force_closure == a0.force_closure, (name, g, b)
                if a0.force_closure and abs(a1.quality - a0.quality) > 1e-6 * a0.quality:
                    quality_differs = True
            n_fc += a0.force_closure
            n_nonfc += not a0.force_closure
    assert n_fc >= 50 and n_nonfc >= 50, (n_fc, n_nonfc)
    assert skipped <= 0.02 * compared
    assert quality_differs


def test_quality_differs_between_bases_on_a_known_grasp():
    obj = icr_opt.load_object("paper_ex1")
    g = find_fc_grasp(obj, seed=0).grasp
    q_abs = analyze_grasp(obj, g).quality
    q_rel = analyze_grasp(obj, g, basis=WrenchBasis("relative")).quality
    assert q_abs > 0 and q_rel > 0
    assert abs(q_abs - q_rel) > 1e-3 * q_abs


def test_scaling_object_and_torque_length_together_leaves_quality_unchanged(examples):
    # Forces are unit-normalized (no length), torques scale with length: scaling the object by s and
    # dividing torques by s gives the same wrench set, hence the same Q.
    for name in ("paper_ex2", "rigid_box"):
        obj = examples[name]
        g = find_fc_grasp(obj, seed=3).grasp
        q = analyze_grasp(obj, g).quality
        big = obj.transformed(0.4, (1.0, -2.0), scale=2.5)
        assert analyze_grasp(big, g, basis=WrenchBasis("absolute", 2.5)).quality == pytest.approx(q, rel=1e-9)
        assert analyze_grasp(big, g).quality != pytest.approx(q, rel=1e-3)


def test_polygon_link_wrenches_are_vectorized_consistently():
    # link_primitive_wrenches over all samples equals contact_set one contact at a time.
    link = link_from_polygon([(0, 0), (2, 0), (2, 1), (0, 1)], 0.3)
    obj = serial_object([link], [(0.5, 0.5), (1.5, 0.5)], 0.7)
    P = link_primitive_wrenches(obj, 0)
    for j in range(link.size):
        np.testing.assert_allclose(P[j], contact_set(obj, [(0, j)]).primitives[0], atol=1e-13)
