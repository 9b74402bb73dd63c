"""Independent contact regions, paper Algorithm 2 (docs/concepts.md)."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import reference_buried
from scipy.spatial import ConvexHull

import icr_opt
from icr_opt import IcrError, InputError, WrenchBasis, analyze_grasp, link_from_ellipse, serial_object
from icr_opt.backends import hull
from icr_opt.icr import compute_icrs, compute_icrs_naive, cyclic_run, verify_icrs
from icr_opt.search import find_fc_grasp
from icr_opt.wrench import contact_set, link_primitive_wrenches

ROOT = Path(__file__).resolve().parents[1]

SEEDS = range(50)


def _mask_of(region):
    m = np.zeros(region.link_size, dtype=bool)
    m[region.indices] = True
    return m


# --- the guarantee on every built-in example ---------------------------------------------------------

@pytest.mark.parametrize("name", sorted(icr_opt.builtin_examples()))
def test_regions_contain_contacts_and_guarantee_holds_on_every_seed(examples, name):
    obj = examples[name]
    for seed in SEEDS:
        grasp = find_fc_grasp(obj, seed=seed).grasp
        res = compute_icrs(obj, grasp, fraction=0.5, rule="primitive")
        assert res.quality == pytest.approx(analyze_grasp(obj, grasp).quality, rel=1e-12)
        assert res.quality_threshold == pytest.approx(0.5 * res.quality, rel=1e-12)
        assert len(res.regions) == len(grasp)
        for r, (link, index) in zip(res.regions, grasp.pairs()):
            assert r.link == link and r.contact_index == index
            assert r.contains(index), (name, seed, link, index)
            assert np.all(np.diff(r.indices) > 0)
        v = verify_icrs(obj, res, samples=8, seed=seed, endpoint_cap=24)
        assert v.failures == 0, (name, seed, v.worst_quality, v.threshold, v.worst_grasp)
        assert v.worst_quality >= res.quality_threshold * (1 - 1e-9)
        # rule containment: paper ⊆ primitive, region by region
        paper = compute_icrs(obj, grasp, fraction=0.5, rule="paper")
        for rp, rq in zip(paper.regions, res.regions):
            assert np.all(np.isin(rp.indices, rq.indices)), (name, seed)


def test_empty_paper_rule_regions_cannot_be_verified(examples):
    # The paper's literal rule often rejects the contact itself (docs/concepts.md); then there is
    # no grasp to draw and verify_icrs says so instead of inventing one.
    empty_seen = 0
    for seed in range(4):
        obj = examples["paper_ex3"]
        res = compute_icrs(obj, find_fc_grasp(obj, seed=seed).grasp, fraction=0.5, rule="paper")
        for r in res.regions:
            assert (r.size == 0) == (r.start == -1 == r.stop)
        if any(r.size == 0 for r in res.regions):
            empty_seen += 1
            with pytest.raises(IcrError):
                verify_icrs(obj, res, samples=5)
    assert empty_seen > 0


def test_regions_with_fraction_one_still_contain_the_contact(examples):
    for name, obj in examples.items():
        for seed in range(8):
            grasp = find_fc_grasp(obj, seed=seed).grasp
            res = compute_icrs(obj, grasp, fraction=1.0)
            for r, (_, index) in zip(res.regions, grasp.pairs()):
                assert r.contains(index), (name, seed)
            assert res.quality_threshold == res.quality


def test_regions_shrink_as_the_fraction_grows(examples):
    obj = examples["paper_ex2"]
    grasp = find_fc_grasp(obj, seed=5).grasp
    prev = None
    for frac in (0.1, 0.3, 0.6, 0.9, 1.0):
        regions = compute_icrs(obj, grasp, fraction=frac).regions
        if prev is not None:
            for small, big in zip(regions, prev):
                assert np.all(np.isin(small.indices, big.indices))
        prev = regions
    assert sum(r.size for r in compute_icrs(obj, grasp, fraction=0.1).regions) > \
        sum(r.size for r in compute_icrs(obj, grasp, fraction=1.0).regions)


def test_guarantee_in_relative_basis(examples):
    rel = WrenchBasis("relative", 0.5)
    for name in ("paper_ex1", "paper_ex3"):
        obj = examples[name]
        for seed in range(3):
            grasp = find_fc_grasp(obj, seed=seed, basis=rel).grasp
            res = compute_icrs(obj, grasp, basis=rel)
            assert verify_icrs(obj, res, samples=15, seed=seed).failures == 0


# --- vectorized versus naive -----------------------------------------------------------------------

def test_vectorized_regions_equal_naive_reference(examples):
    for name, obj in examples.items():
        for seed, frac, rule in [(0, 0.5, "primitive"), (1, 1.0, "primitive"), (2, 0.5, "paper"), (3, 0.2, "paper")]:
            grasp = find_fc_grasp(obj, seed=seed).grasp
            fast = compute_icrs(obj, grasp, fraction=frac, rule=rule)
            slow = compute_icrs_naive(obj, grasp, fraction=frac, rule=rule)
            assert fast.quality == slow.quality and fast.quality_threshold == slow.quality_threshold
            for a, b in zip(fast.regions, slow.regions):
                np.testing.assert_array_equal(a.indices, b.indices)
                assert (a.start, a.stop) == (b.start, b.stop), (name, seed, rule)
                assert a.ends == b.ends


# --- an independent reimplementation of the regions --------------------------------------------------

def _independent_regions(obj, pairs, fraction):
    """Zones and the ``primitive`` rule from scratch: scipy facets, tolerance-free qualification.

    Runs stop at samples buried inside another link (matplotlib point-in-polygon, not the library's).
    """
    pts = contact_set(obj, pairs).points  # (2k, d), contact-major
    h = ConvexHull(pts)
    A, b = h.equations[:, :-1], -h.equations[:, -1]
    q = fraction * b.min()
    on = np.abs(pts @ A.T - b) < 1e-9  # (2k, F)
    verts = set(h.vertices.tolist())
    out = []
    for c, (link, index) in enumerate(pairs):
        zones = [A[on[p]] for p in (2 * c, 2 * c + 1) if p in verts]
        prims = link_primitive_wrenches(obj, link)  # (m, 2, d)
        m = prims.shape[0]
        margin = np.full(m, np.inf)  # how far each point is inside the qualification condition
        for Z in zones:
            per_prim = (prims @ Z.T - q).min(axis=2)  # (m, 2): worst facet of the zone
            margin = np.minimum(margin, per_prim.max(axis=1))
        ok = (margin >= 0) & ~reference_buried(obj, link)
        run = {index} if ok[index] else set()
        for step in (1, -1):
            j = (index + step) % m
            while ok[j] and j not in run:
                run.add(j)
                j = (j + step) % m
        out.append((np.array(sorted(run)), margin))
    return out


def test_regions_match_an_independent_reimplementation(examples):
    for name, obj in examples.items():
        for seed in range(3):
            grasp = find_fc_grasp(obj, seed=seed).grasp
            res = compute_icrs(obj, grasp, fraction=0.5)
            for r, (idx, margin) in zip(res.regions, _independent_regions(obj, grasp.pairs(), 0.5)):
                diff = np.setxor1d(r.indices, idx)
                # only points sitting on the zone boundary (within the tolerance policy) may differ
                assert np.all(np.abs(margin[diff]) < 1e-7), (name, seed, diff)


# --- cyclic runs ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("mask,start,expect", [
    ("TTFFTT", 0, ([0, 1, 4, 5], 4, 1)),       # wraps past index 0, start at the front
    ("TTFFTT", 5, ([0, 1, 4, 5], 4, 1)),       # ... start at the back
    ("TFFFFT", 0, ([0, 5], 5, 0)),
    ("FTTTFF", 2, ([1, 2, 3], 1, 3)),          # no wrap
    ("FTTFTT", 4, ([4, 5], 4, 5)),             # run ending at the last index, index 0 False
    ("FTTFTT", 1, ([1, 2], 1, 2)),
    ("TFTFTF", 2, ([2], 2, 2)),                # single point
    ("TTTFTT", 3, ([], -1, -1)),               # start not qualifying
])
def test_cyclic_run_cases(mask, start, expect):
    m = np.array([c == "T" for c in mask])
    idx, first, last = cyclic_run(m, start)
    assert idx.tolist() == expect[0] and (first, last) == expect[1:]


def test_cyclic_run_of_full_contour_is_everything():
    idx, first, last = cyclic_run(np.ones(7, dtype=bool), 3)
    assert idx.tolist() == list(range(7))
    # walking from first to last in contour order visits every point once
    assert (last - first) % 7 == 6


def test_cyclic_run_matches_brute_force_walk():
    rng = np.random.default_rng(12)
    for _ in range(300):
        m = int(rng.integers(1, 15))
        mask = rng.random(m) < 0.7
        start = int(rng.integers(m))
        idx, first, last = cyclic_run(mask, start)
        if not mask[start]:
            assert idx.size == 0 and first == last == -1
            continue
        if mask.all():
            assert idx.size == m
            continue
        lo = start
        while mask[(lo - 1) % m]:
            lo -= 1
        hi = start
        while mask[(hi + 1) % m]:
            hi += 1
        assert (first, last) == (lo % m, hi % m)
        assert idx.tolist() == sorted(j % m for j in range(lo, hi + 1))


# --- brute force: every grasp from the regions of a small rigid object -------------------------------------

def _small_rigid():
    L = link_from_ellipse((0.2, 0.1), (1.6, 1.0), 0.3, samples=48)  # coarse on purpose: few grasps
    return serial_object([L], [(0.0, 0.0), (1.0, 0.0)], 0.5)


@pytest.mark.parametrize("k,seeds,cap", [(3, (0, 1, 2), None), (4, (0,), 2500)])
def test_every_grasp_from_the_regions_of_a_small_rigid_object_meets_the_threshold(ref, k, seeds, cap):
    obj = _small_rigid()
    L = obj.links[0]
    rng = np.random.default_rng(14)
    checked = 0
    for seed in seeds:
        grasp = find_fc_grasp(obj, (k,), seed=seed).grasp
        res = compute_icrs(obj, grasp, fraction=0.3)
        combos = list(itertools.product(*[r.indices.tolist() for r in res.regions]))
        if cap is not None and len(combos) > cap:  # a large random sample of the product
            combos = [combos[i] for i in rng.choice(len(combos), cap, replace=False)]
        q = res.quality_threshold
        for n, combo in enumerate(combos):
            cs = contact_set(obj, [(0, j) for j in combo])
            Q = hull.quality(cs).quality
            assert Q >= q * (1 - 1e-9), (seed, combo, Q, q)
            if n % 5 == 0:  # independent recomputation on a subset
                contacts = [(0, L.points[j], L.normals[j]) for j in combo]
                assert ref.quality(ref.primitives(obj.joints, contacts, obj.friction)) >= q * (1 - 1e-9)
        checked += len(combos)
    assert checked > 150


def test_random_grasps_from_the_regions_of_an_articulated_object_meet_the_threshold(ref, examples):
    obj = examples["paper_ex2"]
    rng = np.random.default_rng(13)
    grasp = find_fc_grasp(obj, seed=9).grasp
    res = compute_icrs(obj, grasp, fraction=0.6)
    links = [r.link for r in res.regions]
    for _ in range(300):
        idx = [int(rng.choice(r.indices)) for r in res.regions]
        contacts = [(l, obj.links[l].points[j], obj.links[l].normals[j]) for l, j in zip(links, idx)]
        assert ref.quality(ref.primitives(obj.joints, contacts, obj.friction)) >= res.quality_threshold * (1 - 1e-9)


# --- errors --------------------------------------------------------------------------------------------

def test_non_force_closure_grasp_has_no_regions(examples):
    obj = examples["rigid_box"]
    g = [(0, 3), (0, 4), (0, 5)]  # three points on one side of the box
    assert not analyze_grasp(obj, g).force_closure
    with pytest.raises(IcrError):
        compute_icrs(obj, g)
    with pytest.raises(IcrError):
        compute_icrs_naive(obj, g)


@pytest.mark.parametrize("kwargs", [{"fraction": 0.0}, {"fraction": 1.5}, {"fraction": -0.2}, {"rule": "magic"}])
def test_bad_icr_options_are_input_errors(examples, kwargs):
    obj = examples["rigid_box"]
    grasp = find_fc_grasp(obj, seed=0).grasp
    with pytest.raises(InputError):
        compute_icrs(obj, grasp, **kwargs)


def test_result_round_trips_through_json(examples):
    from icr_opt.results_check import icr_result_from_dict
    obj = examples["paper_ex1"]
    res = compute_icrs(obj, find_fc_grasp(obj, seed=2).grasp)
    back = icr_result_from_dict(res.to_dict(obj), obj)
    for a, b in zip(res.regions, back.regions):
        np.testing.assert_array_equal(a.indices, b.indices)
        assert (a.start, a.stop) == (b.start, b.stop)
    assert back.quality_threshold == res.quality_threshold


@pytest.mark.parametrize("name, seed", [("rigid_box", 9), ("rigid_ellipse", 3)])
def test_overlapping_regions_of_two_fingers_on_one_link_keep_the_guarantee(name, seed):
    """What docs/concepts.md says: regions of two contacts on one link may overlap; a grasp putting both
    fingers in the shared stretch, even on one sample, is still FC with Q >= q (each from its own region)."""
    from icr_opt.analysis import analyze_grasp
    from icr_opt.icr import compute_icrs
    from icr_opt.search import find_fc_grasp

    obj = icr_opt.load_object(name)
    res = compute_icrs(obj, find_fc_grasp(obj, seed=seed).grasp, fraction=0.1)
    pairs = [(a, b) for a in range(len(res.regions)) for b in range(a + 1, len(res.regions))
             if res.regions[a].link == res.regions[b].link
             and np.intersect1d(res.regions[a].indices, res.regions[b].indices).size]
    assert pairs, "this grasp is expected to have two overlapping regions"
    a, b = pairs[0]
    shared = np.intersect1d(res.regions[a].indices, res.regions[b].indices)
    base = [(r.link, r.contact_index) for r in res.regions]
    for j in shared.tolist():
        grasp = list(base)
        grasp[a] = grasp[b] = (res.regions[a].link, j)  # both fingers on one shared sample
        q = analyze_grasp(obj, grasp).quality
        assert q >= res.quality_threshold * (1 - 1e-9)


def test_overlapping_regions_on_one_link_are_documented():
    concepts = (ROOT / "docs" / "concepts.md").read_text()
    assert re.search(r"two (fingers|contacts) on (one|the same) link", concepts, re.I)
    assert "overlap" in concepts

