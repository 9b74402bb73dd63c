"""The exact-cone Q of the conic backend: within its documented gap and above every inscribed pyramid's Q.

Issue 21, item 5.  The pyramid of ``m`` edges lies inside the circular cone,
so ``Q_hull(m) ≤ Q_exact ≤ upper``, and ``quality = lower ≥ (1 − rel_gap) ·
upper`` (docs/three_d.md).  The 3D conic quality stopped refining when Qhull
failed on its inner polytope (a topology error on the coplanar points of a
cap, taken as the end of refinement) or after 4 rounds, and reported the
bounds reached: 177 % apart on ``artic3d_bracket``, its Q 44 % below the
6-edge pyramid's.  At scale 1e9 its hull, scaled by the largest wrench only,
was thinner than Qhull's precision in the force directions: Q = 0.
The reproduction data are in ``tests/data``: ``artic3d_bracket``,
``rigid3d_bracket`` (a jointed and a rigid random mesh) and
``hinged_boxes_1e9`` (two hinged boxes, coordinates in the 1e9 range).
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numpy as np
import pytest

import icr_opt
from icr_opt.analysis import analyze_grasp
from icr_opt.backends.conic import circular as conic
from icr_opt.cli import main
from icr_opt.errors import SolverError
from icr_opt.examples.objects3d import EXAMPLES_3D
from icr_opt.tolerance import QUALITY_REL_GAP
from icr_opt.wrench import ContactSet
from icr_opt.wrench3d import contact_set_3d

pytest.importorskip("trimesh")

DATA = Path(__file__).resolve().parent / "data"
COUNTS = {"box_3d": [4], "can_3d": [4], "hinged_3d": [2, 2], "finger_3d": [2, 1, 1], "drawer_3d": [2, 2]}
RTOL = 1e-9  # rounding allowed on comparisons of proven bounds


def _load(name):
    return icr_opt.load_object(str(DATA / f"{name}_object.json")), icr_opt.load_grasp(str(DATA / f"{name}_grasp.json"))


def _check_bracket(obj, g, c, edges=(6, 8), torque_length=1.0):
    """``c`` (conic analysis of ``g``) is FC with proven bounds within the gap, above the pyramids of ``edges``."""
    q = c.q
    assert c.force_closure and q.force_closure
    assert 0 < q.lower == q.quality <= q.upper
    assert q.upper - q.lower <= QUALITY_REL_GAP * q.upper
    # `upper` is the exact support of the cones in the reported direction
    cs = c.contact_set
    assert np.linalg.norm(q.normal) == pytest.approx(1.0)
    assert np.max(conic.cap_support(cs.G, cs.mu, q.normal[None, :])) == pytest.approx(q.upper, rel=RTOL)
    qh = {}
    for m in edges:
        h = analyze_grasp(obj, g, backend="hull", torque_length=torque_length, cone_edges=m)
        if h.force_closure:  # an FC pyramid grasp is FC on the exact cones, with at most its Q
            qh[m] = h.quality
            assert h.quality <= q.quality * (1 + RTOL), (g, m, h.quality, q.lower, q.upper)
    return qh


@pytest.mark.parametrize("name", ["artic3d_bracket", "rigid3d_bracket"])
def test_conic_q_of_the_bracket_repros_is_within_the_gap_and_above_the_pyramids(name):
    obj, g = _load(name)
    c = icr_opt.analyze_grasp(obj, g, backend="conic")
    qh = _check_bracket(obj, g, c)
    assert set(qh) == {6, 8}
    # the exact Q is within 1e-3 of both bounds; the reported Q was 0.0204 and 0.129 (the 4-edge pyramid's)
    expected = {"artic3d_bracket": 0.04079, "rigid3d_bracket": 0.16147}[name]
    assert c.quality == pytest.approx(expected, rel=2e-3)
    assert qh[8] > qh[6]  # Q_hull(m) grows with m, below Q_exact
    # no direction has a smaller exact support than the proven lower bound
    rng = np.random.default_rng(0)
    U = rng.normal(size=(4000, c.contact_set.dim))
    U /= np.linalg.norm(U, axis=1)[:, None]
    assert np.min(np.max(conic.cap_support(c.contact_set.G, c.contact_set.mu, U), axis=1)) >= c.q.lower


def test_conic_q_at_scale_1e9_is_the_scaled_objects_q():
    obj, g = _load("hinged_boxes_1e9")
    c = analyze_grasp(obj, g, backend="conic")
    # the 4-, 6- and 8-edge pyramids of this grasp are not FC (at any scale), the 16-edge one is
    qh = _check_bracket(obj, g, c, edges=(8, 16))
    assert set(qh) == {16} and c.quality > qh[16]
    assert c.quality == pytest.approx(0.011252, rel=1e-3)  # was 0.0, bounds [0, 0.052]
    # Q is not scale invariant (forces keep their size, torques grow with it): the same object 1e9 times
    # smaller has another Q, but dividing the torques by the same factor (torque_length) gives back this
    # wrench set exactly, and the object at 1e9 with torque_length 1e9 has the small object's Q
    small = obj.transformed(None, [0.0, 0.0, 0.0], 1e-9)
    same = analyze_grasp(small, g, backend="conic", torque_length=1e-9)
    assert same.q.lower <= c.q.upper * (1 + RTOL) and c.q.lower <= same.q.upper * (1 + RTOL)
    unscaled = analyze_grasp(small, g, backend="conic")
    scaled_back = analyze_grasp(obj, g, backend="conic", torque_length=1e9)
    _check_bracket(small, g, unscaled, edges=(16,))
    assert unscaled.quality == pytest.approx(0.004806, rel=1e-3)
    assert scaled_back.q.lower <= unscaled.q.upper * (1 + RTOL)
    assert unscaled.q.lower <= scaled_back.q.upper * (1 + RTOL)
    # between the two sizes Q grows towards its limit (the zero-torque section of the wrench set)
    mid = analyze_grasp(obj.transformed(None, [0.0, 0.0, 0.0], 1e-6), g, backend="conic")
    assert unscaled.quality < mid.quality <= c.q.upper * (1 + RTOL)
    assert mid.q.upper >= c.q.lower * (1 - RTOL)


def test_cli_certify_conic_reports_q_above_the_hull_with_6_edges(capsys):
    obj_path, g_path = str(DATA / "rigid3d_bracket_object.json"), str(DATA / "rigid3d_bracket_grasp.json")
    assert main(["certify", obj_path, g_path, "--backend", "conic", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert main(["certify", obj_path, g_path, "--backend", "hull", "--cone-edges", "6", "--json"]) == 0
    h = json.loads(capsys.readouterr().out)
    lower, upper = c["quality_bounds"]
    assert c["force_closure"] and h["force_closure"]
    assert h["quality"] <= c["quality"] == lower <= upper <= lower / (1 - QUALITY_REL_GAP)


def test_a_gap_not_reached_is_an_error_naming_the_grasp(monkeypatch):
    obj, g = _load("rigid3d_bracket")
    cs = contact_set_3d(obj, g.pairs())
    # an explicit round budget returns the bounds reached: the caller asked for them
    loose = conic.quality(cs, max_iter=0)
    assert loose.iterations == 0 and loose.upper - loose.lower > QUALITY_REL_GAP * loose.upper
    # the default refines until the gap; when its budget runs out it raises instead of reporting a loose bound
    monkeypatch.setattr(conic, "QUALITY_MAX_ROUNDS", 0)
    with pytest.raises(SolverError, match=r"grasp \[\(0, 28\).*not within rel_gap"):
        analyze_grasp(obj, g, backend="conic")


def test_qhull_failing_in_every_way_is_an_error_not_the_last_bound(monkeypatch):
    obj, g = _load("artic3d_bracket")
    cs = contact_set_3d(obj, g.pairs())
    import icr_opt.qhull as qhull_module

    real = qhull_module.ConvexHull
    calls = []

    def failing_after_the_first(points, qhull_options=None):
        calls.append(points.shape[0])
        if len(calls) > 1:
            raise qhull_module.QhullError("QH6271 qhull topology error (test)")
        return real(points, qhull_options=qhull_options)

    monkeypatch.setattr(qhull_module, "ConvexHull", failing_after_the_first)
    with pytest.raises(SolverError, match="Qhull failed on the .* inner polytope .* every one of the 7 ways"):
        conic.quality(cs)
    assert len(calls) == 1 + 7


def _fc_grasps(obj, counts, n_fc, seed):
    """The first ``n_fc`` grasps FC on the exact cones among seeded random ones."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(200 * n_fc):
        g = [(l, int(rng.integers(obj.links[l].size))) for l, c in enumerate(counts) for _ in range(c)]
        if conic.force_closure(contact_set_3d(obj, g)).force_closure:
            out.append(g)
            if len(out) == n_fc:
                break
    return out


def _sweep(name, n_fc, seed, edges):
    obj = icr_opt.load_object(name)
    grasps = _fc_grasps(obj, COUNTS[name], n_fc, seed)
    assert len(grasps) == n_fc
    n_pyramid = 0
    for g in grasps:
        n_pyramid += len(_check_bracket(obj, g, analyze_grasp(obj, g, backend="conic"), edges))
    return n_pyramid


@pytest.mark.parametrize("name", sorted(EXAMPLES_3D))
def test_random_fc_grasps_of_the_examples_are_within_the_gap_and_above_the_pyramids(name):
    # 8 per example: 40 grasps; on the code before the fix 23 % of such grasps ended outside the gap
    n_pyramid = _sweep(name, 8, 3, (6, 8))
    assert n_pyramid >= 4  # the pyramids are FC on some of them: the bracket is exercised


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXAMPLES_3D))
def test_random_fc_grasps_of_the_examples_are_within_the_gap_and_above_the_pyramids_slow(name):
    # 300 grasps; 16 edges on the rigid examples only (its hull takes seconds in 7 and 8 dimensions)
    _sweep(name, 60, 11, (6, 8, 16) if len(COUNTS[name]) == 1 else (6, 8))


def test_2d_conic_quality_converges_by_default_on_a_large_contact_set():
    # 300 contacts in 6 dimensions, every primitive on the unit sphere: the nearest facet is found only after
    # 236 support queries; the old default cap of 200 returned bounds 6.7 % apart as the answer
    cq = importlib.import_module("icr_opt.backends.conic.quality")
    rng = np.random.default_rng(0)
    d, k, mu = 6, 300, 0.5
    P = rng.normal(size=(k, 2, d))
    P /= np.linalg.norm(P, axis=2)[:, :, None]
    cs = ContactSet.from_arrays(np.stack([(P[:, 0] + P[:, 1]) / 2, (P[:, 0] - P[:, 1]) / (2 * mu)], axis=2), mu)
    q = cq.quality(cs)
    assert q.force_closure and q.iterations > 200
    assert q.lower == q.quality and q.upper - q.lower <= 1e-12 * q.upper
    assert np.max(cs.points @ q.normal) == pytest.approx(q.upper, rel=1e-12)
    capped = cq.quality(cs, max_iter=200)  # an explicit cap still returns the bounds reached
    assert capped.iterations == 200 and capped.lower < q.quality < capped.upper
