"""The grasp search never puts two contacts on one boundary sample (docs/concepts.md §5).

Found by a review: on palm_two_fingers seeds 19 and 43 returned a grasp with
``(0, 145)`` twice, a step having moved one contact onto another.  Two fingers
on one point are one contact, so the answer was a grasp of fewer contacts
than asked.  The rule is checked on every grasp the search evaluates (its
``path``), with and without improvement rounds, in 2D and 3D; the sweep over
50 seeds of every built-in is in tests/test_search.py.
"""

from __future__ import annotations

import pytest

from icr_opt import InputError, analyze_grasp, link_from_ellipse, serial_object
from icr_opt.search import find_fc_grasp


def _distinct(links, indices) -> bool:
    pairs = list(zip(links, indices))
    return len(set(pairs)) == len(pairs)


def _assert_no_shared_point(res) -> None:
    links = [l for l, _ in res.grasp.pairs()]
    assert _distinct(links, [j for _, j in res.grasp.pairs()]), res.grasp.pairs()
    assert _distinct(links, [j for _, j in res.initial_grasp.pairs()])
    for how, idx in res.path:
        assert _distinct(links, idx), (how, idx)


@pytest.mark.parametrize("seed", [19, 43])
def test_reported_seeds_give_distinct_force_closure_contacts(examples, seed):
    obj = examples["palm_two_fingers"]
    res = find_fc_grasp(obj, seed=seed)
    _assert_no_shared_point(res)
    check = analyze_grasp(obj, res.grasp)
    assert check.force_closure
    assert check.quality == pytest.approx(res.quality, rel=1e-9)


def test_improvement_rounds_keep_contacts_distinct(examples):
    obj = examples["palm_two_fingers"]
    for seed in (19, 43):
        res = find_fc_grasp(obj, seed=seed, improve=2)
        _assert_no_shared_point(res)
        assert analyze_grasp(obj, res.grasp).quality == pytest.approx(res.quality, rel=1e-9)


def test_crowded_link_gets_distinct_points():
    # 6 contacts on a link of 8 samples: random draws often repeat a point, the search must not
    obj = serial_object([link_from_ellipse((0, 0), (1.5, 1.0), samples=8)], [(0, 0), (1, 0)], 0.5)
    for seed in range(20):
        _assert_no_shared_point(find_fc_grasp(obj, (6,), seed=seed))


def test_more_contacts_than_reachable_samples_is_input_error():
    obj = serial_object([link_from_ellipse((0, 0), (1.5, 1.0), samples=8)], [(0, 0), (1, 0)], 0.5)
    with pytest.raises(InputError) as info:
        find_fc_grasp(obj, (9,), seed=0)
    assert info.value.field == "contacts_per_link"
    assert "share a point" in str(info.value)


def test_three_d_search_keeps_contacts_distinct():
    pytest.importorskip("trimesh")  # box_3d is a mesh primitive
    from icr_opt.examples.objects3d import load_example_3d

    for name in ("box_3d",):
        obj = load_example_3d(name)
        for seed in range(4):
            res = find_fc_grasp(obj, seed=seed)
            pairs = res.grasp.pairs()
            assert len(set(pairs)) == len(pairs), (name, seed, pairs)


def test_region_optimizer_never_evaluates_two_contacts_on_one_point(monkeypatch):
    # the optimizer's jumps, slides and kicks on a crowded link would often land on another contact's sample
    from icr_opt import icr as icr_module
    from icr_opt.optimize import solve

    obj = serial_object([link_from_ellipse((0, 0), (1.5, 1.0), samples=12)], [(0, 0), (1, 0)], 0.5)
    seen = []
    real = icr_module.compute_icrs

    def recording(o, grasp, **kw):
        seen.append(grasp.pairs())
        return real(o, grasp, **kw)

    monkeypatch.setattr(icr_module, "compute_icrs", recording)
    for seed in range(3):
        # the budget is a hang guard only: max_evaluations ends each run, so what is explored is machine-independent
        sol = solve(obj, (6,), seed=seed, optimize="regions", budget=600.0, max_evaluations=60)
        assert sol.evaluations == 60
        pairs = sol.grasp.pairs()
        assert len(set(pairs)) == len(pairs), pairs
    assert len(seen) > 30
    assert all(len(set(p)) == len(p) for p in seen), [p for p in seen if len(set(p)) < len(p)][:3]
