"""Property-based tests: what must hold for every object and grasp.

Random serial objects of 1–4 links (convex polygons, star-shaped non-convex
polygons, ellipses) with random joints; grasps either random or found by the
grasp search.  Hypothesis runs derandomized with no database (see
``strategies.fixed``), so every run checks the same examples.

Invariances checked, and why they must hold:

* rigid motion ``x -> R x + t``: forces rotate by R, every torque is a cross
  product of two rotated vectors (unchanged), so the wrench points move by the
  orthogonal map ``diag(R, I)``: FC and Q unchanged;
* uniform scaling ``x -> s x``: forces are unit-normal based (unchanged),
  torques scale by ``s``; the points move by ``D_s = diag(I_2, s I_n)``.
  Hence (a) with ``torque_length`` scaled by ``s`` too, Q is unchanged;
  (b) Q of the scaled object equals Q of the original with
  ``torque_length = 1/s``; (c) ``min(1, s) Q ≤ Q_s ≤ max(1, s) Q`` (the
  singular values of ``D_s`` are 1 and s); (d) Q_s does not decrease with s;
* contact order and contour start index only relabel the same points;
* a larger μ gives friction cones containing the old ones (the old edges
  ``n ± μ t`` are convex combinations of the new ones), and an added contact
  only adds points, so the hull can only grow: Q never decreases, FC is kept;
* ICRs: each region contains its contact, is one cyclic run, and every grasp
  drawn from the regions keeps Q ≥ q (``verify_icrs``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from icr_opt import ArticulatedObject, WrenchBasis, analyze_grasp
from icr_opt.icr import compute_icrs, cyclic_run, verify_icrs

try:
    from strategies import brute_force_quality, conic_problem, fc_cases, fixed, random_cases
except ImportError:  # tests/ made a package
    from tests.strategies import brute_force_quality, conic_problem, fc_cases, fixed, random_cases


needs_conic = pytest.mark.skipif(conic_problem() is not None,
                                 reason=f"conic backend not usable: {conic_problem()}")
needs_cone_rule = pytest.mark.skipif(conic_problem("cone") is not None,
                                     reason=f"rule 'cone' not usable: {conic_problem('cone')}")

REL = 1e-7  # relative agreement of Q between two computations of the same hull


def close(a: float, b: float, rel: float = REL, abs_: float = 1e-12) -> bool:
    return abs(a - b) <= rel * max(abs(a), abs(b)) + abs_


def decided(res) -> bool:
    """FC verdict not in the tolerance band where two computations may differ."""
    return not res.fc.undecided


def tally(case, res) -> None:
    """Hypothesis statistics (``--hypothesis-show-statistics``): what the examples covered."""
    event(f"{case.obj.n_links} link(s)")
    event("force closure" if res.force_closure else "not force closure")


def roll_links(obj: ArticulatedObject, shifts) -> ArticulatedObject:
    links = tuple(L.rolled(int(s)) for L, s in zip(obj.links, shifts))
    return dataclasses.replace(obj, links=tuple(links))


any_case = st.one_of(fc_cases(), random_cases())


# --------------------------------------------------------------------------- rigid motion


@fixed(60)
@given(case=any_case, angle=st.floats(-np.pi, np.pi), tx=st.floats(-20, 20), ty=st.floats(-20, 20))
def test_fc_and_quality_are_invariant_under_rigid_motion(case, angle, tx, ty):
    a = analyze_grasp(case.obj, case.grasp)
    b = analyze_grasp(case.obj.transformed(angle, (tx, ty)), case.grasp)
    tally(case, a)
    if decided(a) and decided(b):
        assert a.force_closure == b.force_closure
        assert close(a.quality, b.quality, abs_=1e-10), (a.quality, b.quality)
    assert a.fc.rank == b.fc.rank


# --------------------------------------------------------------------------- uniform scaling


@fixed(50)
@given(case=fc_cases(), s1=st.floats(0.2, 5.0), s2=st.floats(0.2, 5.0))
def test_quality_under_uniform_scaling(case, s1, s2):
    obj, g = case.obj, case.grasp
    base = analyze_grasp(obj, g)
    Q = base.quality
    assert Q > 0
    for s in (s1, s2):
        scaled = obj.transformed(0.0, (0.0, 0.0), s)
        # (a) torque_length scaled with the object: the wrench points are the same.
        same = analyze_grasp(scaled, g, basis=WrenchBasis(torque_length=s))
        assert same.force_closure
        assert close(same.quality, Q), (s, same.quality, Q)
        # (b) scaling the object is dividing the torques by 1/s.
        Qs = analyze_grasp(scaled, g).quality
        assert close(Qs, analyze_grasp(obj, g, basis=WrenchBasis(torque_length=1.0 / s)).quality)
        # (c) bracketed by the singular values of diag(I, s I).
        assert min(1.0, s) * Q * (1 - REL) <= Qs <= max(1.0, s) * Q * (1 + REL), (s, Qs, Q)
    # (d) monotone in the scale factor.
    lo, hi = sorted((s1, s2))
    Qlo = analyze_grasp(obj.transformed(scale=lo), g).quality
    Qhi = analyze_grasp(obj.transformed(scale=hi), g).quality
    assert Qlo <= Qhi * (1 + REL) + 1e-12, (lo, Qlo, hi, Qhi)


@fixed(50)
@given(case=any_case, s=st.floats(0.2, 5.0))
def test_force_closure_is_invariant_under_uniform_scaling(case, s):
    a = analyze_grasp(case.obj, case.grasp)
    b = analyze_grasp(case.obj.transformed(scale=s), case.grasp)
    # The margin may shrink by up to max(s, 1/s)^2 under scaling: compare clear cases only.
    if abs(a.fc.margin) > 1e-4 and decided(b):
        assert a.force_closure == b.force_closure


@fixed(50)
@given(case=any_case, L=st.floats(0.1, 10.0), kind=st.sampled_from(["absolute", "relative"]))
def test_force_closure_does_not_depend_on_the_wrench_basis(case, L, kind):
    a = analyze_grasp(case.obj, case.grasp)
    b = analyze_grasp(case.obj, case.grasp, basis=WrenchBasis(kind, L))
    if abs(a.fc.margin) > 1e-3 and decided(b):
        assert a.force_closure == b.force_closure
    assert a.fc.rank == b.fc.rank


# --------------------------------------------------------------------------- relabelling


@fixed(50)
@given(case=any_case, data=st.data())
def test_fc_quality_and_regions_are_invariant_under_contact_reordering(case, data):
    perm = data.draw(st.permutations(range(len(case.grasp))))
    shuffled = [case.grasp[p] for p in perm]
    a = analyze_grasp(case.obj, case.grasp)
    b = analyze_grasp(case.obj, shuffled)
    tally(case, a)
    if not (decided(a) and decided(b)):
        return
    assert a.force_closure == b.force_closure
    assert close(a.quality, b.quality)
    # random grasps may touch buried samples; reachability is not what is tested here
    if a.force_closure:
        ra = compute_icrs(case.obj, case.grasp, allow_unreachable=True)
        rb = compute_icrs(case.obj, shuffled, allow_unreachable=True)
        for new_pos, old_pos in enumerate(perm):
            assert ra.regions[old_pos].indices.tolist() == rb.regions[new_pos].indices.tolist()


@fixed(50)
@given(case=any_case, data=st.data())
def test_fc_quality_and_regions_are_invariant_under_contour_start_index(case, data):
    obj = case.obj
    shifts = [data.draw(st.integers(0, L.size - 1)) for L in obj.links]
    rolled = roll_links(obj, shifts)
    moved = [(l, (j - shifts[l]) % obj.links[l].size) for l, j in case.grasp]
    for l, j in case.grasp:  # the relabelled contact is the same point
        np.testing.assert_array_equal(obj.links[l].points[j], rolled.links[l].points[(j - shifts[l]) % obj.links[l].size])
    a = analyze_grasp(obj, case.grasp)
    b = analyze_grasp(rolled, moved)
    if not (decided(a) and decided(b)):
        return
    assert a.force_closure == b.force_closure
    assert close(a.quality, b.quality)
    if a.force_closure:
        ra = compute_icrs(obj, case.grasp, allow_unreachable=True)
        rb = compute_icrs(rolled, moved, allow_unreachable=True)
        for c, (l, _) in enumerate(case.grasp):
            m = obj.links[l].size
            expected = sorted(((ra.regions[c].indices - shifts[l]) % m).tolist())
            assert rb.regions[c].indices.tolist() == expected


# --------------------------------------------------------------------------- monotonicity


@fixed(60)
@given(case=any_case, mu1=st.floats(0.01, 3.0), mu2=st.floats(0.01, 3.0))
def test_quality_never_decreases_with_friction(case, mu1, mu2):
    lo, hi = sorted((mu1, mu2))
    a = analyze_grasp(case.obj.with_friction(lo), case.grasp)
    b = analyze_grasp(case.obj.with_friction(hi), case.grasp)
    assert a.quality <= b.quality * (1 + REL) + 1e-12, (lo, a.quality, hi, b.quality)
    if a.force_closure and decided(a) and decided(b):
        assert b.force_closure
    # The per-call override is the same thing as a changed object.
    c = analyze_grasp(case.obj, case.grasp, mu=hi)
    assert close(b.quality, c.quality) and b.force_closure == c.force_closure


@fixed(60)
@given(case=any_case, data=st.data())
def test_quality_never_decreases_with_added_contacts(case, data):
    obj = case.obj
    extra = data.draw(st.lists(
        st.integers(0, obj.n_links - 1).flatmap(lambda l: st.tuples(st.just(l), st.integers(0, obj.links[l].size - 1))),
        min_size=1, max_size=4))
    a = analyze_grasp(obj, case.grasp)
    b = analyze_grasp(obj, case.grasp + extra)
    assert a.quality <= b.quality * (1 + REL) + 1e-12, (a.quality, b.quality)
    if a.force_closure and decided(a) and decided(b):
        assert b.force_closure
    assert b.fc.rank >= a.fc.rank


# --------------------------------------------------------------------------- Qhull against a reference


@fixed(60)
@given(case=st.one_of(fc_cases(max_links=3), random_cases(max_links=3)))
def test_hull_quality_matches_brute_force_facet_enumeration(case):
    if len(case.grasp) > 6:
        case = type(case)(case.obj, case.grasp[:6], case.kinds, case.seed)
    a = analyze_grasp(case.obj, case.grasp)
    ref = brute_force_quality(a.contact_set.points)
    tally(case, a)
    if decided(a):
        assert a.force_closure == (ref > 0), (a.fc.margin, ref)
        assert close(a.quality, ref, rel=1e-6, abs_=1e-10), (a.quality, ref)


@needs_conic
@fixed(40)
@given(case=any_case)
def test_hull_and_conic_backends_agree(case):
    h = analyze_grasp(case.obj, case.grasp, backend="hull")
    c = analyze_grasp(case.obj, case.grasp, backend="conic")
    if decided(h) and decided(c):
        assert h.force_closure == c.force_closure
    assert h.fc.rank == c.fc.rank
    scale = float(np.max(np.linalg.norm(h.contact_set.points, axis=1)))
    slack = 1e-6 * scale
    assert c.q.lower - slack <= h.quality <= c.q.upper + slack, (c.q.lower, h.quality, c.q.upper)
    assert c.q.lower <= c.q.upper + slack


# --------------------------------------------------------------------------- independent contact regions


def _check_region_shape(obj, result):
    for c, (r, (link, index)) in enumerate(zip(result.regions, result.grasp.pairs())):
        m = obj.links[link].size
        assert r.link == link and r.contact_index == index and r.link_size == m
        if r.size == 0:
            assert result.rule == "paper", f"region {c} is empty under rule {result.rule}"
            continue
        assert r.contains(index), f"region {c} does not contain its contact {index}"
        mask = np.zeros(m, dtype=bool)
        mask[r.indices] = True
        run, _, _ = cyclic_run(mask, index)
        assert run.size == r.size, f"region {c} is not one run along the contour"
        assert r.contains(r.start) and r.contains(r.stop)


@fixed(50)
@given(case=fc_cases(), fraction=st.floats(0.2, 1.0), rule=st.sampled_from(["primitive", "paper"]))
def test_every_region_contains_its_contact_and_passes_verification(case, fraction, rule):
    result = compute_icrs(case.obj, case.grasp, fraction=fraction, rule=rule)
    event(f"{case.obj.n_links} link(s)")
    assert result.quality_threshold == pytest.approx(fraction * result.quality)
    _check_region_shape(case.obj, result)
    if all(r.size for r in result.regions):
        v = verify_icrs(case.obj, result, samples=40, seed=1)
        assert v.ok, f"{v.failures} grasps below q = {v.threshold}: worst {v.worst_quality} at {v.worst_grasp}"
        assert v.worst_quality >= result.quality_threshold * (1 - 1e-7)


@fixed(40)
@given(case=fc_cases())
def test_paper_regions_lie_inside_primitive_regions(case):
    prim = compute_icrs(case.obj, case.grasp, rule="primitive")
    paper = compute_icrs(case.obj, case.grasp, rule="paper")
    for rp, rq in zip(paper.regions, prim.regions):
        assert set(rp.indices.tolist()) <= set(rq.indices.tolist())


@needs_cone_rule
@fixed(20)
@given(case=fc_cases(max_links=3))
def test_cone_regions_contain_primitive_regions_and_verify(case):
    prim = compute_icrs(case.obj, case.grasp, rule="primitive")
    for backend in ("hull", "conic"):
        cone = compute_icrs(case.obj, case.grasp, rule="cone", backend=backend)
        _check_region_shape(case.obj, cone)
        for rp, rc in zip(prim.regions, cone.regions):
            assert set(rp.indices.tolist()) <= set(rc.indices.tolist())
        assert verify_icrs(case.obj, cone, samples=30, seed=2).ok


@fixed(40)
@given(case=fc_cases(), angle=st.floats(-np.pi, np.pi), s=st.floats(0.3, 3.0))
def test_regions_are_invariant_under_similarity_with_scaled_torque_length(case, angle, s):
    """A rotated, shifted and scaled copy, measured with torque_length scaled too, has the same ICRs."""
    a = compute_icrs(case.obj, case.grasp)
    moved = case.obj.transformed(angle, (3.0, -1.0), s)
    b = compute_icrs(moved, case.grasp, basis=WrenchBasis(torque_length=s))
    assert close(a.quality, b.quality)
    for ra, rb in zip(a.regions, b.regions):
        assert ra.indices.tolist() == rb.indices.tolist()
