"""The public API's conventions (issue 22, item 5).

* every entry point takes the object and the thing it acts on positionally
  and every option by keyword (a positional option is a TypeError);
* the 2D entry points and their 3D twins have the same option names in the
  same order;
* an unknown option value is an InputError naming the field;
* a Backend object is accepted wherever a backend name is, in 2D and 3D;
* every public exception and the 3D object types are exported from icr_opt.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import icr_opt
from icr_opt import errors
from icr_opt.backends import get_backend
from icr_opt.icr import redundant_contacts, redundant_contacts_plain
from icr_opt.icr_mesh import compute_icrs_3d
from icr_opt.search_mesh import find_fc_grasp_3d

pytest.importorskip("trimesh")

#: entry point -> how many leading parameters are positional
ENTRY_POINTS = {
    icr_opt.analyze_grasp: 2, icr_opt.certify_many: 2, icr_opt.compute_icrs: 2,
    compute_icrs_3d: 2, icr_opt.verify_icrs: 2, icr_opt.find_fc_grasp: 2, find_fc_grasp_3d: 2,
    icr_opt.solve: 2, redundant_contacts: 3, redundant_contacts_plain: 3,
}

TWINS = [(icr_opt.compute_icrs, compute_icrs_3d), (icr_opt.find_fc_grasp, find_fc_grasp_3d)]


@pytest.fixture(scope="module")
def two_d():
    obj = icr_opt.load_object("paper_ex1")
    return obj, icr_opt.find_fc_grasp(obj, seed=0).grasp


@pytest.fixture(scope="module")
def three_d():
    obj = icr_opt.load_object("box_3d")
    return obj, icr_opt.find_fc_grasp(obj, seed=0).grasp


def _options(fn) -> list:
    return [p.name for p in inspect.signature(fn).parameters.values() if p.kind is p.KEYWORD_ONLY]


@pytest.mark.parametrize("fn", list(ENTRY_POINTS), ids=lambda f: f.__qualname__)
def test_every_option_of_an_entry_point_is_keyword_only(fn):
    params = list(inspect.signature(fn).parameters.values())
    n = ENTRY_POINTS[fn]
    assert all(p.kind is p.POSITIONAL_OR_KEYWORD for p in params[:n])
    assert params[n:] and all(p.kind is p.KEYWORD_ONLY for p in params[n:]), fn.__qualname__


@pytest.mark.parametrize("two_d_fn, three_d_fn", TWINS, ids=lambda f: f.__name__)
def test_2d_and_3d_twins_have_the_same_option_names_in_the_same_order(two_d_fn, three_d_fn):
    assert _options(two_d_fn) == _options(three_d_fn)


def test_a_positional_option_is_a_type_error(two_d, three_d):
    for obj, grasp in (two_d, three_d):
        with pytest.raises(TypeError):
            icr_opt.analyze_grasp(obj, grasp, "hull")
        with pytest.raises(TypeError):
            icr_opt.certify_many(obj, [grasp], "hull")
        with pytest.raises(TypeError):
            icr_opt.compute_icrs(obj, grasp, 0.5)
        with pytest.raises(TypeError):
            icr_opt.find_fc_grasp(obj, None, 0)
        res = icr_opt.compute_icrs(obj, grasp)
        with pytest.raises(TypeError):
            icr_opt.verify_icrs(obj, res, 10)
    with pytest.raises(TypeError):
        icr_opt.analyze_grasp(*three_d, "hull")
    with pytest.raises(TypeError):
        compute_icrs_3d(*three_d, 0.5)


def _field(call) -> str:
    with pytest.raises(errors.InputError) as info:
        call()
    return info.value.field


@pytest.mark.parametrize("dim", [2, 3])
def test_an_unknown_backend_is_an_input_error_on_field_backend_in_every_entry_point(dim, two_d, three_d):
    obj, grasp = two_d if dim == 2 else three_d
    res = icr_opt.compute_icrs(obj, grasp)
    calls = [lambda: icr_opt.analyze_grasp(obj, grasp, backend="bogus"),
             lambda: icr_opt.certify_many(obj, [grasp], backend="bogus"),
             lambda: icr_opt.certify_many(obj, [], backend="bogus"),
             lambda: icr_opt.compute_icrs(obj, grasp, backend="bogus"),
             lambda: icr_opt.verify_icrs(obj, res, samples=2, endpoint_cap=2, backend="bogus"),
             lambda: icr_opt.find_fc_grasp(obj, backend="bogus"),
             lambda: icr_opt.solve(obj, grasp=grasp, backend="bogus"),
             lambda: icr_opt.analyze_grasp(obj, grasp, backend=42)]
    for call in calls:
        assert _field(call) == "backend"


@pytest.mark.parametrize("dim", [2, 3])
def test_unknown_option_values_are_input_errors_naming_the_field(dim, two_d, three_d):
    obj, grasp = two_d if dim == 2 else three_d
    assert _field(lambda: icr_opt.find_fc_grasp(obj, candidate_side="bogus")) == "candidate_side"
    assert _field(lambda: icr_opt.compute_icrs(obj, grasp, rule="bogus")) == "rule"
    assert _field(lambda: icr_opt.analyze_grasp(obj, grasp, basis="bogus")) == "basis"
    assert _field(lambda: icr_opt.compute_icrs(obj, grasp, basis="bogus")) == "basis"
    assert _field(lambda: icr_opt.find_fc_grasp(obj, basis="bogus")) == "basis"
    assert _field(lambda: icr_opt.analyze_grasp(obj, grasp, torque_length=-1.0)) == "torque_length"
    assert _field(lambda: icr_opt.compute_icrs(obj, grasp, redundant="yes")) == "redundant"
    assert _field(lambda: icr_opt.solve(obj, grasp=grasp, optimize="bogus")) == "optimize"


def test_the_3d_search_refuses_the_centroid_side_it_does_not_have(three_d):
    obj, _ = three_d
    assert _field(lambda: icr_opt.find_fc_grasp(obj, candidate_side="centroid")) == "candidate_side"
    assert icr_opt.find_fc_grasp(obj, seed=0, candidate_side="origin").grasp == \
        icr_opt.find_fc_grasp(obj, seed=0).grasp


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("name", ["hull", "conic"])
def test_a_backend_object_gives_the_answers_of_its_name(dim, name, two_d, three_d):
    pytest.importorskip("clarabel")
    obj, grasp = two_d if dim == 2 else three_d
    be = get_backend(name)
    a, b = icr_opt.analyze_grasp(obj, grasp, backend=be), icr_opt.analyze_grasp(obj, grasp, backend=name)
    assert (a.force_closure, a.quality, a.margin, a.backend) == (b.force_closure, b.quality, b.margin, b.backend)
    c, d = icr_opt.certify_many(obj, [grasp], backend=be), icr_opt.certify_many(obj, [grasp], backend=name)
    assert c.force_closure.tolist() == d.force_closure.tolist() and np.array_equal(c.quality, d.quality)
    assert c.backend == d.backend == name
    if name == "hull":
        r, s = icr_opt.compute_icrs(obj, grasp, backend=be), icr_opt.compute_icrs(obj, grasp, backend=name)
        assert [x.indices.tolist() for x in r.regions] == [x.indices.tolist() for x in s.regions]
        assert r.backend == name
        v = icr_opt.verify_icrs(obj, r, samples=3, endpoint_cap=3, backend=be)
        assert v.n_grasps == icr_opt.verify_icrs(obj, r, samples=3, endpoint_cap=3, backend=name).n_grasps


def test_the_analysis_margin_is_the_force_closure_margin(two_d, three_d):
    for obj, grasp in (two_d, three_d):
        res = icr_opt.analyze_grasp(obj, grasp)
        assert res.margin == res.fc.margin


def test_torque_length_is_the_basis_torque_length(two_d, three_d):
    for obj, grasp in (two_d, three_d):
        a = icr_opt.analyze_grasp(obj, grasp, torque_length=2.0)
        b = icr_opt.analyze_grasp(obj, grasp, basis=icr_opt.WrenchBasis("auto", 2.0))
        assert (a.quality, a.margin) == (b.quality, b.margin)


def test_every_public_exception_and_the_3d_types_are_exported():
    for name in errors.__all__:
        if name != "solver_context":
            assert getattr(icr_opt, name) is getattr(errors, name) and name in icr_opt.__all__
    from icr_opt.polytope import HullError
    from icr_opt.qhull import QhullFailed

    assert icr_opt.HullError is HullError and issubclass(HullError, icr_opt.IcrError)
    assert icr_opt.QhullFailed is QhullFailed and issubclass(QhullFailed, icr_opt.SolverError)
    assert issubclass(icr_opt.BackendNotFound, icr_opt.InputError)
    from icr_opt.mesh import MeshLink
    from icr_opt.object3d import Joint3D, Object3D

    for cls in (Object3D, Joint3D, MeshLink):
        assert getattr(icr_opt, cls.__name__) is cls
    assert sorted(set(icr_opt.__all__)) == sorted(icr_opt.__all__)
    assert all(hasattr(icr_opt, name) for name in icr_opt.__all__)
    assert "3D" in icr_opt.__doc__.splitlines()[0]


def test_certify_many_dispatches_on_the_backends_batched_method_not_their_names(two_d):
    from icr_opt.backends.hull import HullBackend

    class Renamed(HullBackend):  # hull's answers under another name: batched as hull
        name = "renamed"

    class NoBatch(HullBackend):  # no batched form: grasp by grasp through analyze_grasp
        name = "nobatch"
        certify_many = None

    obj, grasp = two_d
    out = icr_opt.certify_many(obj, [grasp, grasp.pairs()[:2]], backend=Renamed())
    ref = icr_opt.certify_many(obj, [grasp, grasp.pairs()[:2]], backend="hull")
    assert out.force_closure.tolist() == ref.force_closure.tolist() and np.array_equal(out.quality, ref.quality)
    per_grasp = icr_opt.certify_many(obj, [grasp, grasp.pairs()[:2]], backend=NoBatch())
    assert per_grasp.backend == "nobatch" and per_grasp.force_closure.tolist() == ref.force_closure.tolist() == [True,
                                                                                                               False]
    assert np.allclose(per_grasp.quality, ref.quality, rtol=1e-12, atol=0) and ref.quality[0] > 0
    assert _field(lambda: icr_opt.certify_many(obj, [grasp], chunk=0)) == "chunk"
