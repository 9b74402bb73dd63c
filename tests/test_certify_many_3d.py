"""certify_many on 3D objects (icr_opt.batch3d) gives analyze_grasp's answers, grasp by grasp, on both backends."""

import numpy as np
import pytest
from strategies import random_grasps

import icr_opt
from icr_opt.backends import get_backend
from icr_opt.batch import certify_many
from icr_opt.errors import SolverError

pytest.importorskip("trimesh")


def _assert_same_as_one_by_one(obj, grasps, backend):
    got = certify_many(obj, grasps, backend=backend)
    ref = [icr_opt.analyze_grasp(obj, g, backend=backend) for g in grasps]
    assert got.force_closure.tolist() == [a.force_closure for a in ref]
    q = np.array([a.quality for a in ref])
    assert np.allclose(got.quality, q, rtol=1e-12, atol=0.0)
    m = np.array([a.fc.margin for a in ref])
    both = np.isfinite(m)
    assert np.array_equal(np.isfinite(got.margin), both)
    assert np.allclose(got.margin[both], m[both], rtol=1e-12, atol=0.0)
    assert got.rank.tolist() == [a.fc.rank for a in ref]
    return got


@pytest.mark.parametrize("backend", ["hull", "conic"])
@pytest.mark.parametrize("name,n", [("box_3d", 16), ("hinged_3d", 12), ("finger_3d", 8)])
def test_batched_3d_certification_equals_analyze_grasp(name, n, backend):
    obj = icr_opt.load_object(name)
    grasps = random_grasps(obj, n, seed=3)
    if name == "box_3d":
        grasps.append(icr_opt.find_fc_grasp(obj, seed=0).grasp.pairs())
    got = _assert_same_as_one_by_one(obj, grasps, backend)
    assert not got.force_closure.all()  # some grasps not FC: the screen is exercised
    if name == "box_3d":
        assert got.force_closure[-1] and got.quality[-1] > 0


@pytest.mark.parametrize("backend", ["hull", "conic"])
def test_a_grasp_proven_not_fc_by_the_screen_keeps_the_backends_margin(backend):
    obj = icr_opt.load_object("box_3d")
    grasp = [(0, 0), (0, 1)]  # two neighbouring vertices: every cone on one side
    got = certify_many(obj, [grasp], backend=backend)
    assert got._pending is not None  # proven not FC in numpy, margin left for its first read
    ref = icr_opt.analyze_grasp(obj, grasp, backend=backend)
    assert not got.force_closure[0] and not ref.force_closure
    assert got.quality[0] == 0.0 == ref.quality
    assert got.margin[0] == pytest.approx(ref.fc.margin, rel=1e-12)
    assert got.rank[0] == ref.fc.rank


def test_batched_3d_certificates_are_the_backends():
    obj = icr_opt.load_object("box_3d")
    grasps = [[(0, 0), (0, 1)], icr_opt.find_fc_grasp(obj, seed=0).grasp.pairs()]
    got = certify_many(obj, grasps, backend="hull", certificates=True)
    ref = [icr_opt.analyze_grasp(obj, g, backend="hull").to_dict()["certificate"] for g in grasps]
    assert got.certificates == ref


def test_a_solver_failure_in_the_batched_3d_path_raises_naming_the_grasp():
    obj = icr_opt.load_object("box_3d")
    fc_grasp = icr_opt.find_fc_grasp(obj, seed=0).grasp.pairs()
    hull = get_backend("hull")

    class Failing(type(hull)):
        name = "failing"

        @staticmethod
        def force_closure(cs, tol=None, F=None):
            raise SolverError("no answer")

    with pytest.raises(SolverError, match=r"grasps\[1\]"):
        certify_many(obj, [[(0, 0), (0, 1)], fc_grasp], backend=Failing())


def test_compute_quality_false_and_margins_false_on_a_3d_object():
    obj = icr_opt.load_object("box_3d")
    grasps = [[(0, 0), (0, 1)], icr_opt.find_fc_grasp(obj, seed=0).grasp.pairs()]
    got = certify_many(obj, grasps, backend="hull", compute_quality=False, margins=False)
    assert np.isnan(got.quality).all()
    assert got.force_closure.tolist() == [False, True]
    assert np.isnan(got.margin[0]) and got.margin[1] > 0


def test_soft_fingers_on_a_3d_object_stay_on_the_per_grasp_path_with_the_same_answers():
    obj = icr_opt.load_object("box_3d")
    grasps = [icr_opt.find_fc_grasp(obj, seed=0).grasp.pairs(), [(0, 0), (0, 1), (0, 2)]]
    got = certify_many(obj, grasps, torsion=0.01)
    ref = [icr_opt.analyze_grasp(obj, g, torsion=0.01) for g in grasps]
    assert got.force_closure.tolist() == [a.force_closure for a in ref]
    assert np.allclose(got.quality, [a.quality for a in ref], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("rule", ["primitive", "cone"])
def test_verify_on_a_3d_result_in_batches_equals_grasp_by_grasp_and_says_how(rule, monkeypatch):
    from icr_opt import icr as icr_module

    obj = icr_opt.load_object("box_3d")
    result = icr_opt.compute_icrs(obj, icr_opt.find_fc_grasp(obj, seed=0).grasp, rule=rule)
    got = icr_opt.verify_icrs(obj, result, samples=6, endpoint_cap=6)
    if rule == "primitive":
        assert got.method.startswith("through certify_many in batches of 256")
        assert "friction pyramid of 8 edges by the hull backend" in got.method
    else:  # the proven upper bound on the exact cones: no certify_many column, grasp by grasp
        assert got.method.startswith("one by one") and "upper bound" in got.method
    monkeypatch.setattr(icr_module, "_retest_batched", lambda *a: None)
    ref = icr_opt.verify_icrs(obj, result, samples=6, endpoint_cap=6)
    assert ref.method.startswith("one by one")
    assert (got.n_grasps, got.n_endpoint_grasps, got.failures, got.worst_grasp.pairs()) == \
        (ref.n_grasps, ref.n_endpoint_grasps, ref.failures, ref.worst_grasp.pairs())
    assert got.worst_quality == ref.worst_quality and got.allowance == ref.allowance
    assert got.to_dict()["method"] == got.method and got.n_grasps == 12
