"""Closed chains at any size (issue 21, item 4): the loop null space and its rank do not depend on the scale.

``tests/data/fourbar_scaled_1e-9_object.json`` and ``fourbar_scaled_1e9_object.json`` are one closed
four-bar scaled by 1e-9 and 1e9 (grasp ``fourbar_scaled_grasp.json``, 7 contacts).  Both backends called
them rank 3 of 4, not FC, while the four-bar at unit size is FC with ``Q = 0.1919``.  The cause: the loop
null space ``N`` came from an SVD, whose basis mixed the force coordinates ``x, y`` with the joint
angles, so every reduced wrench coordinate was a force plus moments ``∝ s``, and at ``s = 1e9`` (or
``1e-9``) one part was below the rank tolerance of the other.

What ``Q`` does under scaling: at size ``s`` a wrench is ``[f, s τ / L]`` (forces, then moments divided
by ``torque_length = L``), so the object at size ``s`` has the wrenches of the unit object with
``torque_length = L / s``: ``Q(s, L) = Q(1, L / s)``.  With ``L`` following the size, ``Q`` is the unit
object's.  In the default basis (``L = 1``) ``Q`` is no single power of ``s``: the moments bound the
inscribed ball at small sizes (``Q ∝ s``), the forces at large ones (``Q`` constant), as measured below.
The force-closure margins are dimensionless and the same at every size.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_kinematics import _fc_grasps, _quad_loop, _slider_crank

import icr_opt
from icr_opt import WrenchBasis, analyze_grasp
from icr_opt.wrench import loop_constraints, loop_null_space

DATA = Path(__file__).resolve().parent / "data"
BACKENDS = ("hull", "conic")
SCALES = [10.0 ** e for e in range(-9, 10, 3)]  # 1e-9, 1e-6, ..., 1e9


def _repro(tag: str):
    return icr_opt.load_object(str(DATA / f"fourbar_scaled_{tag}_object.json"))


@pytest.fixture(scope="module")
def grasp():
    return icr_opt.load_grasp(str(DATA / "fourbar_scaled_grasp.json"))


@pytest.fixture(scope="module")
def unit():
    """The four-bar at unit size (the 1e9 file scaled back)."""
    return _repro("1e9").transformed(scale=1e-9)


def _analyses(obj, grasp, basis=icr_opt.wrench.DEFAULT_BASIS):
    return {b: analyze_grasp(obj, grasp, backend=b, basis=basis) for b in BACKENDS}


def test_unit_four_bar_is_the_reference(unit, grasp):
    for r in _analyses(unit, grasp).values():
        assert r.force_closure and r.fc.rank == unit.dim == 4
        assert r.quality == pytest.approx(0.1919, abs=5e-5)


@pytest.mark.parametrize("tag,s", [("1e-9", 1e-9), ("1e9", 1e9)])
def test_scaled_four_bar_files_are_force_closure_on_both_backends(tag, s, unit, grasp):
    obj = _repro(tag)
    assert obj.dim == 4
    ref = _analyses(unit, grasp)
    # the same wrenches: the unit object with torque_length 1/s
    same = _analyses(unit, grasp, WrenchBasis("relative", 1.0 / s))
    for b, r in _analyses(obj, grasp).items():
        assert r.force_closure, b
        assert r.fc.rank == 4, b
        assert r.fc.margin == pytest.approx(ref[b].fc.margin, rel=1e-6), b  # dimensionless: the same at every size
        assert same[b].force_closure and r.quality == pytest.approx(same[b].quality, rel=1e-9), b
    # torque_length following the size gives back the unit object's Q
    for b, r in _analyses(obj, grasp, WrenchBasis("relative", s)).items():
        assert r.force_closure and r.quality == pytest.approx(ref[b].quality, rel=1e-9), b


def test_quality_against_size_in_the_default_basis(unit, grasp):
    """``Q(s) = c₀ s`` for ``s ≤ 1e-6`` and ``c∞`` for ``s ≥ 1e6``, the same on both backends, at every size FC."""
    Q = {}
    for s in SCALES:
        obj = unit.transformed(scale=s)
        rs = _analyses(obj, grasp)
        for b, r in rs.items():
            assert r.force_closure and r.fc.rank == obj.dim == 4, (s, b)
        assert rs["hull"].quality == pytest.approx(rs["conic"].quality, rel=1e-9), s
        Q[s] = rs["hull"].quality
    assert Q[1e-9] / 1e-9 == pytest.approx(Q[1e-6] / 1e-6, rel=1e-9)
    assert Q[1e-9] / 1e-9 == pytest.approx(0.2015189, rel=1e-6)
    assert Q[1e9] == pytest.approx(Q[1e6], rel=1e-9)
    assert Q[1e9] == pytest.approx(0.5897638, rel=1e-6)
    q = list(Q.values())  # larger moments: the wrench set only grows, so Q never drops
    assert all(a <= b * (1 + 1e-12) for a, b in zip(q, q[1:]))


def _loop_objects():
    return {"four_bar": icr_opt.load_object("four_bar"), "quad": _quad_loop(np.random.default_rng(5)),
            "triangle": _quad_loop(np.random.default_rng(2), locked=True),
            "slider_crank": _slider_crank(np.random.default_rng(0))}


@pytest.mark.parametrize("name", ["four_bar", "quad", "triangle", "slider_crank"])
def test_loop_null_space_is_orthonormal_and_keeps_units_apart_at_every_scale(name):
    base = _loop_objects()[name]
    N1 = loop_null_space(base)
    for s in SCALES:
        for L in (1.0, s):
            obj = base.transformed(scale=s)
            basis = WrenchBasis("relative", L)
            N = loop_null_space(obj, basis)
            A = loop_constraints(obj, basis)
            assert N.shape == N1.shape, (s, L)
            np.testing.assert_allclose(N.T @ N, np.eye(N.shape[1]), atol=1e-12)
            assert np.abs(A @ N).max() <= 1e-12 * np.abs(A).max(), (s, L)
            # the rigid motions are reduced coordinates of their own: x, y and θ untouched
            np.testing.assert_array_equal(N[:, :3], np.eye(N.shape[0])[:, :3])
            if name != "slider_crank":  # revolute loops: N is one and the same at every size
                np.testing.assert_allclose(N, N1, atol=1e-12)


@pytest.mark.parametrize("name", ["quad", "triangle", "slider_crank"])
def test_generated_loops_are_force_closure_at_every_scale(name):
    base = _loop_objects()[name]
    g = _fc_grasps(base, [0])[0]
    for s in SCALES:
        obj = base.transformed(scale=s)
        same = _analyses(base, g, WrenchBasis("relative", 1.0 / s))
        for b, r in _analyses(obj, g).items():
            assert r.force_closure and r.fc.rank == obj.dim, (s, b)
            assert r.quality == pytest.approx(same[b].quality, rel=1e-9), (s, b)
