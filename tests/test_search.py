"""The force-closure grasp search, paper Algorithm 1 (docs/concepts.md)."""

from __future__ import annotations

import pytest

import icr_opt
from icr_opt import InputError, WrenchBasis, analyze_grasp, link_from_ellipse, serial_object
from icr_opt.search import default_contacts_per_link, find_fc_grasp

SEEDS = range(50)


@pytest.mark.parametrize("name", sorted(icr_opt.builtin_examples()))
def test_search_reaches_force_closure_on_every_seed(examples, name):
    obj = examples[name]
    counts = default_contacts_per_link(obj)
    for seed in SEEDS:
        res = find_fc_grasp(obj, seed=seed)
        check = analyze_grasp(obj, res.grasp)  # independent re-test with the public API
        assert check.force_closure, (name, seed)
        assert check.quality == pytest.approx(res.quality, rel=1e-9)
        # the grasp has the requested number of contacts on each link, all valid indices
        links = [l for l, _ in res.grasp.pairs()]
        assert [links.count(i) for i in range(obj.n_links)] == list(counts)
        assert len(res.initial_grasp) == len(res.grasp)
        # no evaluated grasp has two contacts on one point (tests/test_search_distinct_contacts.py)
        for _, idx in res.path:
            assert len(set(zip(links, idx))) == len(links), (name, seed, idx)


def test_same_seed_gives_same_grasp_and_history(examples):
    for name in ("paper_ex2", "paper_ex3", "rigid_box"):
        obj = examples[name]
        a = find_fc_grasp(obj, seed=17)
        b = find_fc_grasp(obj, seed=17)
        assert a.grasp.pairs() == b.grasp.pairs()
        assert a.initial_grasp.pairs() == b.initial_grasp.pairs()
        assert a.centroid_distances == b.centroid_distances
        assert a.iterations == b.iterations


def test_different_seeds_give_different_initial_grasps(examples):
    obj = examples["paper_ex3"]
    starts = {tuple(find_fc_grasp(obj, seed=s).initial_grasp.pairs()) for s in range(10)}
    assert len(starts) == 10


def test_zero_contacts_on_a_middle_link_allowed(examples):
    obj = examples["paper_ex2"]
    for seed in range(5):
        res = find_fc_grasp(obj, (3, 0, 3), seed=seed)
        assert all(l != 1 for l, _ in res.grasp.pairs())
        assert analyze_grasp(obj, res.grasp).force_closure
    # paper example 4's default puts none on link 2
    res = find_fc_grasp(examples["paper_ex4"], seed=0)
    assert all(l != 2 for l, _ in res.grasp.pairs())


@pytest.mark.parametrize("name,counts,why", [
    ("paper_ex2", (2, 2, 0), "no contact on link 2"),
    ("paper_ex3", (2, 2, 2, 0), "no contact on link 3"),
    ("paper_ex2", (1, 0, 1), "too few"),
    ("rigid_box", (1,), "too few"),
    ("paper_ex1", (2, 1, 1), "wrong length"),
    ("paper_ex1", (2, -1), "negative"),
])
def test_impossible_contact_counts_raise_input_error_before_any_search_step(examples, name, counts, why):
    obj = examples[name]
    steps = []  # progress is called once per search step: refused up front means it is never called
    with pytest.raises(InputError) as info:
        find_fc_grasp(obj, counts, seed=0, progress=lambda it, dist: steps.append(it))
    assert steps == []
    assert info.value.field == "contacts_per_link"


def test_minimum_contact_count_is_exactly_what_force_closure_needs():
    # d + 1 primitives are needed: a rigid object (d = 3) with 2 contacts is feasible (Nguyen grasps).
    obj = serial_object([link_from_ellipse((0, 0), (1.5, 1.0), samples=60)], [(0, 0), (1, 0)], 0.5)
    res = find_fc_grasp(obj, (2,), seed=1)
    assert analyze_grasp(obj, res.grasp).force_closure


def test_improvement_never_lowers_quality(examples):
    raised = 0
    for name, obj in examples.items():
        for seed in range(2):
            base = find_fc_grasp(obj, seed=seed)
            better = find_fc_grasp(obj, seed=seed, improve=3)
            # same path to the first FC grasp, then only gains
            assert better.quality_at_fc == pytest.approx(base.quality, rel=1e-12)
            assert better.quality >= base.quality
            q = analyze_grasp(obj, better.grasp).quality
            assert q == pytest.approx(better.quality, rel=1e-9)
            assert q >= base.quality * (1 - 1e-12)
            raised += better.improve_rounds > 0 and q > base.quality
    assert raised > 0


def test_search_in_relative_basis_reaches_force_closure_in_both_bases(examples):
    obj = examples["paper_ex3"]
    for seed in range(5):
        res = find_fc_grasp(obj, seed=seed, basis=WrenchBasis("relative"))
        assert analyze_grasp(obj, res.grasp, basis=WrenchBasis("relative")).force_closure
        assert analyze_grasp(obj, res.grasp).force_closure


def test_friction_override_is_used(examples):
    obj = examples["rigid_ellipse"]
    res = find_fc_grasp(obj, seed=4, mu=0.2)
    assert analyze_grasp(obj, res.grasp, mu=0.2).force_closure
    assert res.quality == pytest.approx(analyze_grasp(obj.with_friction(0.2), res.grasp).quality, rel=1e-9)


def test_iteration_cap_raises_search_failed():
    # Nearly frictionless, two contacts on a circle with an odd number of samples: no pair is within
    # atan(1e-4) of antipodal (the best is pi/401 off), so no FC grasp exists and the cap must trigger.
    obj = serial_object([link_from_ellipse((0, 0), (1, 1), samples=401)], [(0, 0), (1, 0)], 1e-4)
    with pytest.raises(icr_opt.SearchFailed):
        find_fc_grasp(obj, (2,), seed=0, max_iter=3)


def test_bad_max_iter_is_input_error(examples):
    with pytest.raises(InputError):
        find_fc_grasp(examples["rigid_box"], max_iter=0)


@pytest.mark.parametrize("seed", [-1, 1.5, "abc"])
def test_bad_seed_is_input_error(examples, seed):
    with pytest.raises(InputError):
        find_fc_grasp(examples["rigid_box"], seed=seed)


def test_origin_side_candidates_also_reach_force_closure(examples):
    for name, obj in examples.items():
        for seed in range(10):
            found = find_fc_grasp(obj, seed=seed, candidate_side="origin")
            assert icr_opt.analyze_grasp(obj, found.grasp).force_closure, (name, seed)
    with pytest.raises(icr_opt.InputError):
        find_fc_grasp(examples["rigid_box"], candidate_side="beyond")
