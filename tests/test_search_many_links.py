"""The FC search beyond 10 links: LP-guided (icr_opt.search_lp), no hull at every step, Q only when asked."""

import math

import numpy as np
import pytest

import icr_opt
from icr_opt.errors import InputError
from icr_opt.search_lp import ENUMERATED_SEARCH_MAX_DIM, FACET_SEARCH_MAX_DIM, lp_search_dim, search_strategy
from icr_opt.wrench import contact_set

try:
    from strategies import serial_chain
except ImportError:  # pragma: no cover - run from the repository root
    from tests.strategies import serial_chain


def _conic_verdict(obj, grasp):
    """FC of ``grasp`` by the conic backend's margin LP alone (its Q costs seconds at these dimensions)."""
    cs = contact_set(obj, grasp.pairs())
    return icr_opt.backends.get_backend("conic").force_closure(cs)


def test_a_12_link_chain_gets_an_fc_grasp_confirmed_by_analyze_grasp_conic():
    obj = serial_chain(12)
    assert obj.dim == 14
    found = icr_opt.find_fc_grasp(obj, seed=0)
    assert math.isnan(found.quality) and math.isnan(found.quality_at_fc)  # Q only when asked
    check = icr_opt.analyze_grasp(obj, found.grasp, backend="conic")
    assert check.force_closure and check.fc.rank == 14 and check.fc.margin > 0 and check.quality > 0
    assert found.path[0][0] == "start" and found.path[-1][1] == tuple(j for _, j in found.grasp.pairs())


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_12_link_chain_grasps_of_other_seeds_are_fc(seed):
    obj = serial_chain(12)
    fc = _conic_verdict(obj, icr_opt.find_fc_grasp(obj, seed=seed).grasp)
    assert fc.force_closure and fc.rank == 14


def test_the_lp_guided_search_is_seeded_and_reproducible():
    obj = serial_chain(12)
    a, b = (icr_opt.find_fc_grasp(obj, seed=5) for _ in range(2))
    assert a.grasp.pairs() == b.grasp.pairs() and a.path == b.path and a.centroid_distances == b.centroid_distances


def test_the_conic_search_at_10_links_raises_no_hull_error():
    obj = serial_chain(10)
    for seed in range(3):
        found = icr_opt.find_fc_grasp(obj, seed=seed, backend="conic")
        assert _conic_verdict(obj, found.grasp).force_closure


def test_a_16_link_chain_gets_an_fc_grasp():
    obj = serial_chain(16)
    found = icr_opt.find_fc_grasp(obj, seed=0, backend="conic")
    assert _conic_verdict(obj, found.grasp).force_closure


def test_quality_is_computed_when_asked_and_equals_the_backends():
    obj = serial_chain(11, samples=40)
    found = icr_opt.find_fc_grasp(obj, seed=0, backend="conic", compute_quality=True)
    ref = icr_opt.analyze_grasp(obj, found.grasp, backend="conic")
    assert found.quality == found.quality_at_fc == pytest.approx(ref.quality, rel=1e-9) and found.quality > 0


def test_the_threshold_keeps_the_papers_search_up_to_10_links_with_hull():
    hull, conic = icr_opt.backends.get_backend("hull"), icr_opt.backends.get_backend("conic")
    assert lp_search_dim(hull) == FACET_SEARCH_MAX_DIM + 1 == 13  # 10 links (d = 12): the paper's search
    assert lp_search_dim(conic) == ENUMERATED_SEARCH_MAX_DIM + 1 == 12
    assert search_strategy("auto", 12, hull) == "facets" and search_strategy("auto", 13, hull) == "lp"
    assert search_strategy("auto", 12, conic) == "lp" and search_strategy("auto", 11, conic) == "facets"
    assert search_strategy("facets", 20, hull) == "facets" and search_strategy("lp", 3, hull) == "lp"


def test_strategy_lp_on_a_small_object_finds_an_fc_grasp_and_the_default_is_unchanged():
    obj = icr_opt.load_object("paper_ex3")
    paper = icr_opt.find_fc_grasp(obj, seed=0)
    assert paper.path == icr_opt.find_fc_grasp(obj, seed=0, strategy="facets").path
    assert paper.quality > 0
    lp = icr_opt.find_fc_grasp(obj, seed=0, strategy="lp")
    assert icr_opt.analyze_grasp(obj, lp.grasp).force_closure and math.isnan(lp.quality)
    no_q = icr_opt.find_fc_grasp(obj, seed=0, compute_quality=False)
    assert no_q.path == paper.path and math.isnan(no_q.quality)


def test_bad_strategy_and_quality_options_are_input_errors():
    obj = icr_opt.load_object("paper_ex3")
    with pytest.raises(InputError, match="strategy"):
        icr_opt.find_fc_grasp(obj, strategy="hull")
    with pytest.raises(InputError, match="compute_quality"):
        icr_opt.find_fc_grasp(obj, compute_quality="yes")
    with pytest.raises(InputError, match="improve"):
        icr_opt.find_fc_grasp(obj, improve=2, compute_quality=False)
    with pytest.raises(InputError, match="improve"):
        icr_opt.find_fc_grasp(obj, improve=2, strategy="lp")
    with pytest.raises(InputError, match="candidate_side"):
        icr_opt.find_fc_grasp(obj, strategy="lp", candidate_side="centroid")


def test_the_3d_search_takes_the_same_options():
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object("box_3d")
    found = icr_opt.find_fc_grasp(obj, seed=0, strategy="lp", compute_quality=False)
    assert math.isnan(found.quality)
    assert found.grasp.pairs() == icr_opt.find_fc_grasp(obj, seed=0).grasp.pairs()
    with pytest.raises(InputError, match="strategy"):
        icr_opt.find_fc_grasp(obj, strategy="facets")
    assert np.isfinite(icr_opt.find_fc_grasp(obj, seed=0).quality)
