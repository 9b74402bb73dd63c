"""Degenerate and extreme geometry: a correct answer or an icr_opt error, nothing else.

Every call here either returns a result that is checked against a value
worked out by hand (or by an independent enumeration), or raises a subclass
of :class:`icr_opt.IcrError`.  Qhull tracebacks, NumPy errors and warnings
turned into errors (see ``filterwarnings`` in pyproject) all fail.
"""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt import (
    IcrError,
    InputError,
    SearchFailed,
    WrenchBasis,
    analyze_grasp,
    link_from_ellipse,
    link_from_points,
    link_from_polygon,
    load_object,
    serial_object,
)
from icr_opt.icr import compute_icrs, compute_icrs_naive, verify_icrs
from icr_opt.search import find_fc_grasp
from icr_opt.wrench import contact_set

try:
    from strategies import brute_force_quality, conic_problem
except ImportError:  # tests/ made a package
    from tests.strategies import brute_force_quality, conic_problem


BACKENDS = ["hull"] + (["conic"] if conic_problem() is None else [])


def box(mu: float = 0.5, half_width: float = 1.0, half_height: float = 0.5, spacing: float = 0.02):
    """A rigid rectangle [-w, w] x [-h, h] sampled every ``spacing``."""
    w, h = half_width, half_height
    L = link_from_polygon([[-w, -h], [w, -h], [w, h], [-w, h]], spacing)
    return serial_object([L], [[0.0, 0.0], [w, 0.0]], mu, "box")


def at(obj, link: int, point) -> tuple:
    j, dist = obj.links[link].nearest_index(point)
    assert dist < 1e-9, f"no sample at {point}"
    return (link, j)


def antipodal_quality(mu: float, a: float = 1.0) -> float:
    """Q of two opposed fingers at (±a, 0) on the box (absolute basis, unit torque length).

    The four primitive wrenches are (1, μ, -aμ), (1, -μ, aμ), (-1, -μ, -aμ),
    (-1, μ, aμ): a tetrahedron whose faces all lie at distance
    aμ / sqrt(a²μ² + a² + 1) from the origin.
    """
    return a * mu / np.sqrt(a * a * mu * mu + a * a + 1.0)


def assert_icrs_sound(obj, grasp, samples: int = 60, **kw):
    """compute_icrs works, each region holds its contact, and the guarantee re-tests."""
    res = compute_icrs(obj, grasp, **kw)
    for r in res.regions:
        assert r.contains(r.contact_index)
    v = verify_icrs(obj, res, samples=samples, seed=3)
    assert v.ok, (v.failures, v.worst_quality, v.threshold)
    return res


# --------------------------------------------------------------------------- collinear / coincident


@pytest.mark.parametrize("backend", BACKENDS)
def test_collinear_contacts_on_one_edge_are_not_force_closure(backend):
    obj = box()
    grasp = [at(obj, 0, (x, -0.5)) for x in (-0.6, 0.0, 0.4, 0.8)]
    res = analyze_grasp(obj, grasp, backend=backend)
    assert not res.force_closure
    assert res.quality == 0.0
    # every force pushes up (+y): the separating direction must say so
    if res.fc.direction is not None:
        W = res.contact_set.points
        assert np.all(W @ res.fc.direction <= 1e-9 * np.abs(W).max())
    with pytest.raises(IcrError):
        compute_icrs(obj, grasp)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("mu", [1e-6, 1e-3, 0.5, 1.0, 1e3, 1e6])
def test_collinear_antipodal_pair_has_the_closed_form_quality(mu, backend):
    obj = box(mu)
    grasp = [at(obj, 0, (-1.0, 0.0)), at(obj, 0, (1.0, 0.0))]
    res = analyze_grasp(obj, grasp, backend=backend)
    assert res.force_closure
    exact = antipodal_quality(mu)
    if backend == "hull":
        assert res.quality == pytest.approx(exact, rel=1e-9)
        assert sorted(res.nearest_facet_contacts) == [0, 1]
        assert_icrs_sound(obj, grasp)
    else:
        assert res.quality == pytest.approx(exact, rel=1e-6)
        assert res.q.lower <= exact * (1 + 1e-6) and exact <= res.q.upper * (1 + 1e-6)


def test_coincident_contacts_do_not_change_the_hull():
    obj = box()
    base = [at(obj, 0, (-1.0, 0.0)), at(obj, 0, (1.0, 0.0))]
    doubled = [base[0], base[0], base[1], base[1], base[0]]
    a, b = analyze_grasp(obj, base), analyze_grasp(obj, doubled)
    assert b.force_closure and a.force_closure
    assert b.quality == pytest.approx(a.quality, rel=1e-12)
    res = assert_icrs_sound(obj, doubled)
    # a copy that owns the vertex gets the same region as with a single finger there
    single = compute_icrs(obj, base)
    assert res.regions[0].indices.tolist() == single.regions[0].indices.tolist()


def test_all_fingers_on_one_point_is_not_force_closure():
    obj = box()
    grasp = [at(obj, 0, (-1.0, 0.0))] * 5
    res = analyze_grasp(obj, grasp)
    assert not res.force_closure and res.quality == 0.0
    assert res.fc.rank == 2  # a single point's two primitive wrenches
    with pytest.raises(IcrError):
        compute_icrs(obj, grasp)


def test_nearly_flat_wrench_set_is_not_force_closure_and_no_qhull_error():
    """Fingers on the bottom edge with normals tilted by 1e-12: a numerically flat hull."""
    xs = np.linspace(-0.9, 0.9, 7)
    pts = np.concatenate([np.stack([xs, np.full(7, -0.5)], 1), [[0.9, 0.5], [-0.9, 0.5]]])
    tilt = 1e-12 * np.arange(7)
    nrm = np.concatenate([np.stack([np.sin(tilt), np.cos(tilt)], 1), [[0.0, -1.0], [0.0, -1.0]]])
    obj = serial_object([link_from_points(pts, nrm)], [[0.0, 0.0], [1.0, 0.0]], 1e-9)
    res = analyze_grasp(obj, [(0, j) for j in range(7)])
    assert not res.force_closure and res.quality == 0.0


def test_empty_and_single_contact_grasps_are_not_force_closure():
    obj = box()
    for grasp in ([], [at(obj, 0, (1.0, 0.0))]):
        res = analyze_grasp(obj, grasp)
        assert not res.force_closure and res.quality == 0.0
        with pytest.raises(IcrError):
            compute_icrs(obj, grasp)


def test_out_of_range_contacts_are_input_errors():
    obj = box()
    for grasp in ([(0, obj.links[0].size)], [(1, 0)], [(0, -1)], [(-1, 0)]):
        with pytest.raises(InputError):
            analyze_grasp(obj, grasp)


# --------------------------------------------------------------------------- distribution over links


def test_contacts_on_one_link_only_are_not_force_closure():
    obj = load_object("paper_ex2")  # three links, d = 5
    for link in range(3):
        m = obj.links[link].size
        grasp = [(link, j) for j in np.linspace(0, m - 1, 6).astype(int)]
        res = analyze_grasp(obj, grasp)
        assert not res.force_closure and res.quality == 0.0
        # wrenches of one link live in the forces plus that link's own torque (plus
        # torques of earlier links, which are linear in the force): rank ≤ 3 < 5
        assert res.fc.rank <= 3


def test_search_refuses_or_fails_cleanly_when_a_link_carries_no_contact():
    obj = load_object("paper_ex2")
    with pytest.raises(InputError):  # link 1 and 2 have no torque at all
        find_fc_grasp(obj, (4, 0, 0))
    steps = []
    with pytest.raises(InputError, match="never be force closure"):  # all on the last link: rank 3 < 5, refused up front
        find_fc_grasp(obj, (0, 0, 4), max_iter=300, progress=lambda it, dist: steps.append(it))
    assert steps == []  # before the first search step is reported: no walk of 300 iterations


@pytest.mark.parametrize("name, counts", [("paper_ex4", (2, 1, 0, 2)), ("paper_ex2", (2, 0, 2)), ("paper_ex3", (2, 0, 0, 2))])
def test_zero_contacts_on_a_middle_link(name, counts):
    obj = load_object(name)
    try:
        found = find_fc_grasp(obj, counts, seed=0, max_iter=1500)
    except SearchFailed:
        pytest.skip("no FC grasp found for this count (allowed outcome)")  # pragma: no cover
    assert [l for l, _ in found.grasp.pairs()].count(counts.index(0)) == 0
    res = analyze_grasp(obj, found.grasp)
    assert res.force_closure and res.quality == pytest.approx(found.quality, rel=1e-9)
    assert_icrs_sound(obj, found.grasp)


# --------------------------------------------------------------------------- friction extremes


@pytest.mark.parametrize("backend", BACKENDS)
def test_tiny_friction_pinwheel_matches_frictionless_quality(backend):
    """Four fingers in a pinwheel form-close a rectangle without friction; μ = 1e-6 is within O(μ) of it."""
    obj = box(1e-6)
    grasp = [at(obj, 0, p) for p in [(-1.0, 0.4), (1.0, -0.4), (-0.8, 0.5), (0.8, -0.5)]]
    frictionless = brute_force_quality(contact_set(obj, grasp).G[:, :, 0])  # normal-force wrenches only
    assert frictionless > 0.1
    res = analyze_grasp(obj, grasp, backend=backend)
    assert res.force_closure
    assert res.quality == pytest.approx(frictionless, rel=1e-4)
    assert res.quality >= frictionless * (1 - 1e-6)  # cones only add wrenches
    if backend == "hull":
        assert_icrs_sound(obj, grasp)


def test_tiny_friction_three_fingers_on_a_box_are_not_form_closure():
    obj = box(1e-6)
    grasp = [at(obj, 0, p) for p in [(-1.0, 0.4), (1.0, -0.4), (-0.8, 0.5)]]
    res = analyze_grasp(obj, grasp)
    assert not res.force_closure  # nothing pushes up


@pytest.mark.parametrize("mu", [1e-6, 1e6])
@pytest.mark.parametrize("name", ["rigid_ellipse", "paper_ex1", "paper_ex4"])
def test_extreme_friction_search_and_regions_answer_or_raise_icr_error(name, mu):
    obj = load_object(name).with_friction(mu)
    try:
        found = find_fc_grasp(obj, seed=1, max_iter=300)
    except IcrError:
        return
    res = analyze_grasp(obj, found.grasp)
    assert res.force_closure
    ref = brute_force_quality(res.contact_set.points) if res.contact_set.points.shape[0] <= 10 else None
    if ref is not None:
        assert res.quality == pytest.approx(ref, rel=1e-6)
    assert_icrs_sound(obj, found.grasp, samples=30)


# --------------------------------------------------------------------------- tiny and huge links


def test_three_point_links():
    tri = link_from_polygon([[0.0, 0.0], [2.0, 0.0], [0.7, 1.5]], spacing=100.0)
    assert tri.size == 3
    tri2 = link_from_polygon([[2.0, -0.4], [3.5, 0.0], [2.0, 0.4]], spacing=100.0)
    for obj in (serial_object([tri], [[0.5, 0.5], [1.0, 0.5]], 0.5),
                serial_object([tri, tri2], [[0.5, 0.5], [2.0, 0.0], [3.5, 0.0]], 0.5)):
        try:
            found = find_fc_grasp(obj, seed=0, max_iter=300)
        except SearchFailed:
            continue
        res = assert_icrs_sound(obj, found.grasp)
        for r in res.regions:
            assert set(r.indices.tolist()) <= {0, 1, 2}


def test_regions_on_a_100k_point_link_match_the_reference():
    # how long this takes is for the benchmarks (benchmarks/), not a test
    L = link_from_ellipse((0.0, 0.0), (1.5, 0.8), 0.3, 100_000)
    obj = serial_object([L], [[0.0, 0.0], [1.0, 0.0]], 0.5)
    found = find_fc_grasp(obj, seed=0)
    res = compute_icrs(obj, found.grasp)
    assert all(r.size > 1 for r in res.regions)
    naive = compute_icrs_naive(obj, found.grasp)
    for a, b in zip(res.regions, naive.regions):
        assert a.indices.tolist() == b.indices.tolist()
    assert verify_icrs(obj, res, samples=40).ok


def test_search_and_regions_on_two_100k_point_links():
    L0 = link_from_ellipse((0.5, 0.0), (0.9, 0.5), 0.0, 100_000)
    L1 = link_from_polygon([[1.0, -0.3], [3.0, -0.3], [3.0, 0.3], [1.0, 0.3]], 4.6 / 100_000)
    obj = serial_object([L0, L1], [[0.0, 0.0], [1.2, 0.0], [3.0, 0.0]], 0.5)
    found = find_fc_grasp(obj, seed=0)
    res = compute_icrs(obj, found.grasp)
    assert analyze_grasp(obj, found.grasp).force_closure and all(r.size >= 1 for r in res.regions)
    assert verify_icrs(obj, res, samples=30).ok


# --------------------------------------------------------------------------- coordinate scale


EXAMPLES = ["rigid_box", "paper_ex1", "paper_ex2", "paper_ex4"]


def _fc_grasp(name):
    obj = load_object(name)
    return obj, find_fc_grasp(obj, seed=0).grasp


@pytest.mark.parametrize("s", [1e-6, 1e6])
@pytest.mark.parametrize("name", EXAMPLES)
def test_extreme_scale_with_scaled_torque_length_changes_nothing(name, s):
    obj, grasp = _fc_grasp(name)
    scaled = obj.transformed(0.4, (3.0 * s, -2.0 * s), s)
    basis = WrenchBasis(torque_length=s)
    a, b = analyze_grasp(obj, grasp), analyze_grasp(scaled, grasp, basis=basis)
    assert b.force_closure
    assert b.quality == pytest.approx(a.quality, rel=1e-6)
    ra, rb = compute_icrs(obj, grasp), compute_icrs(scaled, grasp, basis=basis)
    for x, y in zip(ra.regions, rb.regions):
        assert x.indices.tolist() == y.indices.tolist()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("s", [1e-6, 1e6])
@pytest.mark.parametrize("name", EXAMPLES)
def test_extreme_scale_in_the_paper_basis_keeps_the_fc_verdict(name, s, backend):
    """Scaling is an invertible linear map of the wrench space: FC must not change.

    Q must lie between min(1, s)·Q and max(1, s)·Q (the singular values of diag(I, s I)).
    """
    obj, grasp = _fc_grasp(name)
    a = analyze_grasp(obj, grasp, backend=backend)
    b = analyze_grasp(obj.transformed(0.0, (0.0, 0.0), s), grasp, backend=backend)
    assert b.force_closure, f"margin {b.fc.margin:.3g} at scale {s:g} (was {a.fc.margin:.3g})"
    assert min(1, s) * a.quality * (1 - 1e-6) <= b.quality <= max(1, s) * a.quality * (1 + 1e-6)


@pytest.mark.parametrize("offset", [1e6, -1e6])
@pytest.mark.parametrize("name", EXAMPLES)
def test_far_away_object_has_the_same_quality(name, offset):
    obj, grasp = _fc_grasp(name)
    far = obj.transformed(0.0, (offset, 0.5 * offset))
    a, b = analyze_grasp(obj, grasp), analyze_grasp(far, grasp)
    assert b.force_closure
    assert b.quality == pytest.approx(a.quality, rel=1e-6)


@pytest.mark.parametrize("s", [1e-6, 1e6])
@pytest.mark.parametrize("name", EXAMPLES)
def test_extreme_scale_pipeline_answers_or_raises_icr_error(name, s):
    obj = load_object(name).transformed(1.0, (s, s), s)
    try:
        found = find_fc_grasp(obj, seed=0, max_iter=400)
    except IcrError:
        return
    assert analyze_grasp(obj, found.grasp).force_closure
    try:
        assert_icrs_sound(obj, found.grasp, samples=30)
    except IcrError as exc:
        # Tiny objects in the paper basis have torques, hence Q, far below the
        # force scale; compute_icrs refuses thresholds under the zone tolerance.
        assert "not small against the quality threshold" in str(exc)  # refused: zone tests cannot resolve q
        scaled = compute_icrs(obj, found.grasp, basis=WrenchBasis(torque_length=s))
        assert all(r.contains(r.contact_index) for r in scaled.regions)


def test_every_public_entry_point_raises_only_icr_errors_on_nonsense():
    obj = box()
    calls = [
        lambda: analyze_grasp(obj, [(0, 0)], backend="nope"),
        lambda: analyze_grasp(obj, [(0, 0.5)]),
        lambda: analyze_grasp(obj, [(0,)]),
        lambda: analyze_grasp(obj, [(True, 0)]),
        lambda: compute_icrs(obj, [(0, 0), (0, 150)], fraction=0.0),
        lambda: compute_icrs(obj, [(0, 0), (0, 150)], fraction=float("nan")),
        lambda: compute_icrs(obj, [(0, 0), (0, 150)], rule="bogus"),
        lambda: find_fc_grasp(obj, (1,)),
        lambda: find_fc_grasp(obj, (3, 1)),
        lambda: find_fc_grasp(obj, (-3,)),
        lambda: find_fc_grasp(obj, (3,), max_iter=0),
        lambda: obj.with_friction(-0.1),
        lambda: obj.with_friction(float("inf")),
        lambda: WrenchBasis("absolute", 0.0),
        lambda: WrenchBasis("polar"),
        lambda: link_from_ellipse((0, 0), (1, 0), 0.0, 10),
        lambda: link_from_ellipse((0, 0), (1, 1), 0.0, 2),
        lambda: link_from_polygon([[0, 0], [1, 0], [2, 0]], 0.1),
        lambda: link_from_polygon([[0, 0], [1, 0], [0, 1]], 0.0),
        lambda: link_from_points([[0, 0], [1, 0], [0, 1]], [[0, 0], [1, 0], [0, 1]]),
        lambda: serial_object([obj.links[0]], [[0, 0]], 0.5),
    ]
    for i, call in enumerate(calls):
        with pytest.raises(IcrError):
            call()
