"""Region sets proven by a cover (zone-rule boxes plus grasps certified one by one) are sound, larger, monotone."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from icr_opt import verify_icrs
from icr_opt.batch import certify_many
from icr_opt.errors import SolverError
from icr_opt.icr import compute_icrs
from icr_opt.io import load_object
from icr_opt.model import link_from_polygon, serial_object
from icr_opt.optimize import region_score, solve
from icr_opt.optimize_bound import BoundTracker
from icr_opt.region_bound import ObstacleLattice, box_arcs
from icr_opt.region_cover import BoxCover
from icr_opt.results_check import solution_from_dict
from icr_opt.wrench import PAPER_BASIS

EXAMPLES = "icr_opt/examples"


def _quad():
    """A rigid quadrilateral with 13 boundary samples: every 3-contact grasp can be enumerated (2,197 ordered)."""
    link = link_from_polygon([[0, 0], [2, 0], [2.4, 1.0], [0.3, 1.4]], 0.55)
    return serial_object([link], None, 0.6, name="quad")


def _invalid(obj, q):
    """``(n, n, n)`` bool over ordered triples of samples: not FC or ``Q < q`` (duplicates included: a region
    set proven by a cover also holds for two contacts on one sample, which ``verify`` draws)."""
    n = obj.links[0].size
    G = np.array(list(itertools.product(range(n), repeat=3)))
    cert = certify_many(obj, np.stack([np.zeros_like(G), G], axis=-1), basis=PAPER_BASIS, margins=False)
    inv = np.zeros((n, n, n), dtype=bool)
    inv[tuple(G[~cert.force_closure | (cert.quality < q)].T)] = True
    return inv


def _contains_invalid(regions, inv) -> bool:
    idx = np.ix_(*[r.indices for r in regions])
    return bool(inv[idx].any())


def _optimum(obj, inv):
    """The exact optimum (largest smallest arc of a box without an invalid grasp of distinct samples)."""
    n = inv.shape[0]
    G = np.argwhere(inv)
    G = G[(G[:, 0] != G[:, 1]) & (G[:, 0] != G[:, 2]) & (G[:, 1] != G[:, 2])]
    lattice = ObstacleLattice(obj, [0, 0, 0], max_cells=n ** 3)
    lattice.add(G, np.ones(len(G), dtype=bool))
    return lattice.bound()[0]


@pytest.fixture(scope="module")
def quad_case():
    obj = _quad()
    sol = solve(obj, seed=0, optimize="regions", budget=600.0, max_evaluations=40)
    inv = _invalid(obj, sol.icrs.quality_threshold)
    return obj, sol, inv


def _cover(obj, q, tracker=None):
    tracker = tracker or BoundTracker(obj, [0, 0, 0], q, dict(basis=PAPER_BASIS))
    return BoxCover(obj, [0, 0, 0], q, tracker.judge_kw, lambda g: compute_icrs(obj, g, min_quality=q), tracker,
                    tracker.lattice.perms), tracker


def test_cover_regions_hold_no_invalid_grasp_of_the_enumeration(quad_case):
    obj, sol, inv = quad_case
    assert sol.certified_by == "zones+enumeration" and sol.enumerated > 0
    assert not _contains_invalid(sol.icrs.regions, inv)
    assert verify_icrs(obj, sol.icrs, samples=300).ok


def test_cover_reaches_what_no_single_grasp_zone_rule_does(quad_case):
    obj, sol, inv = quad_case
    zones = solve(obj, seed=0, optimize="regions", budget=600.0, max_evaluations=40, cover=False)
    assert zones.certified_by == "zones" and zones.enumerated == 0
    assert sol.best_value > zones.best_value  # measured: 1.01 against 0.54
    assert sol.best_value == pytest.approx(_optimum(obj, inv))  # and here it is the exact optimum
    assert sol.upper_bound >= sol.best_value


def test_a_box_with_an_invalid_grasp_is_not_certified(quad_case):
    obj, sol, inv = quad_case
    q = sol.icrs.quality_threshold
    cover, tracker = _cover(obj, q)
    rng = np.random.default_rng(0)
    box = tuple((int(r.start), int(r.size)) for r in sol.icrs.regions)
    assert cover.certify_box(box, rng, float("inf")) is not None  # the returned box: proven again from scratch
    bigger = [list(side) for side in box]
    for c in range(3):  # some one-sample extension of the box holds an invalid grasp
        for grow in ((0, 1), (-1, 1)):
            trial = [tuple(s) for s in bigger]
            trial[c] = ((box[c][0] + grow[0]) % 13, box[c][1] + grow[1])
            axes = [(a + np.arange(m)) % 13 for a, m in trial]
            if inv[np.ix_(*axes)].any():
                assert cover.certify_box(tuple(trial), rng, float("inf")) is None
                assert tracker.lattice.obstacles.any()  # the invalid grasp found is an obstacle of the bound
                return
    pytest.fail("no extension of the optimum box holds an invalid grasp")


def test_growth_stops_at_an_invalid_grasp_and_stays_sound(quad_case):
    obj, sol, inv = quad_case
    q = sol.icrs.quality_threshold
    start = compute_icrs(obj, sol.grasp.pairs(), min_quality=q)  # the zone-rule regions of the returned grasp
    cover, _ = _cover(obj, q)
    cover.add_result(start)
    box0 = tuple((int(r.start), int(r.size)) for r in start.regions)
    box, direct, done = cover.grow(box0, np.random.default_rng(0), float("inf"))
    assert done and direct > 0 and all(m >= m0 for (_, m), (_, m0) in zip(box, box0))
    axes = [(a + np.arange(m)) % 13 for a, m in box]
    assert not inv[np.ix_(*axes)].any()
    for c in range(3):  # maximal: each side's next sample brings an invalid grasp (or is the whole contour)
        for d in (1, -1):
            a, m = box[c]
            side = (a + m) % 13 if d == 1 else (a - 1) % 13
            trial = list(axes)
            trial[c] = np.array([side])
            assert m >= 12 or inv[np.ix_(*trial)].any()


def test_a_solver_failure_certifies_nothing_and_adds_no_obstacle(monkeypatch, quad_case):
    obj, sol, _ = quad_case
    cover, tracker = _cover(obj, sol.icrs.quality_threshold)

    def fail(*args, **kwargs):
        raise SolverError("no answer")

    monkeypatch.setattr("icr_opt.batch.certify_many", fail)
    box = tuple((int(r.start), int(r.size)) for r in sol.icrs.regions)
    assert cover.certify_box(box, np.random.default_rng(0), float("inf")) is None
    assert not tracker.lattice.obstacles.any()


def test_more_evaluations_never_return_smaller_regions_with_the_cover():
    obj = _quad()
    runs = [solve(obj, seed=2, optimize="regions", budget=600.0, max_evaluations=m) for m in (8, 20, 45)]
    assert [s.evaluations for s in runs] == [8, 20, 45]
    scores = [region_score(s.icrs) for s in runs]
    assert scores == sorted(scores)
    again = solve(obj, seed=2, optimize="regions", budget=600.0, max_evaluations=20)
    assert again.grasp == runs[1].grasp and region_score(again.icrs) == scores[1]  # deterministic
    assert again.certified_by == runs[1].certified_by and again.enumerated == runs[1].enumerated


def test_paper_example_cover_result_passes_verify_and_reads_back(tmp_path, capsys):
    from icr_opt.cli import main

    out = tmp_path / "r.json"
    rc = main(["solve", "paper_ex1", "--optimize", "regions", "--budget", "1.5", "--out", str(out), "--quiet"])
    printed = capsys.readouterr().out
    assert rc == 0
    data = json.loads(out.read_text())
    opt = data["optimization"]
    assert opt["certified_by"] in ("zones", "zones+enumeration") and opt["enumerated"] >= 0
    if opt["certified_by"] != "zones":
        assert "certified one by one" in printed
    assert main(["verify", "paper_ex1", str(out), "--samples", "300"]) == 0
    obj = load_object(f"{EXAMPLES}/paper_ex1.json")
    back = solution_from_dict(data, obj)
    assert back.certified_by == opt["certified_by"] and back.enumerated == opt["enumerated"]
    assert back.to_dict(obj)["optimization"]["certified_by"] == opt["certified_by"]


def test_no_cover_flag_returns_zone_rule_regions(tmp_path):
    from icr_opt.cli import main

    out = tmp_path / "z.json"
    assert main(["solve", "paper_ex1", "--optimize", "regions", "--budget", "0.3", "--no-cover", "--out", str(out),
                 "--quiet"]) == 0
    assert json.loads(out.read_text())["optimization"]["certified_by"] == "zones"


# -- the box walk (sideways moves, restarts from recent zone-rule boxes) --------------------------------------


def _pent():
    """A rigid pentagon with 16 samples: its 3-contact grasps can be enumerated (4,096 ordered)."""
    link = link_from_polygon([[0, 0], [2.0, 0.1], [2.4, 1.1], [1.1, 1.8], [-0.2, 1.0]], 0.5)
    return serial_object([link], None, 0.5, name="pent16")


def _holds_invalid(box, n, inv) -> bool:
    return bool(inv[np.ix_(*[(a + np.arange(m)) % n for a, m in box])].any())


@pytest.fixture(scope="module")
def pent_case():
    obj = _pent()
    first = solve(obj, seed=1)
    q = first.icrs.quality_threshold
    tracker = BoundTracker(obj, [0, 0, 0], q, dict(basis=PAPER_BASIS))
    cover = BoxCover(obj, [0, 0, 0], q, tracker.judge_kw, lambda g: compute_icrs(obj, g, min_quality=q), tracker,
                     tracker.lattice.perms)
    cover.add_result(first.icrs)
    return obj, first.icrs, cover, _invalid(obj, q)


def test_sideways_moves_keep_the_smallest_arc_and_hold_no_invalid_grasp(pent_case):
    obj, start, cover, inv = pent_case
    n = obj.links[0].size
    rng = np.random.default_rng(3)
    box, _, done = cover.grow(cover.box_of(start), rng, float("inf"))
    assert done and not _holds_invalid(box, n, inv)
    floor = min(box_arcs(obj, [0, 0, 0], box))
    moved = 0
    for _ in range(40):
        got = cover.perturb(box, rng, float("inf"))
        if got is None:
            continue
        new, direct = got
        assert direct >= 0 and new != box
        assert min(box_arcs(obj, [0, 0, 0], new)) >= floor - 1e-12  # the value is kept
        assert not _holds_invalid(new, n, inv)  # a shifted arc's new slab was proven, a shortened one is a sub-box
        moved += 1
        box, _, _ = cover.grow(new, rng, float("inf"))
        assert not _holds_invalid(box, n, inv)
        floor = max(floor, min(box_arcs(obj, [0, 0, 0], box)))
    assert moved > 0


def test_walk_results_are_sound_boxes_around_their_own_grasp(pent_case):
    obj, start, cover, inv = pent_case
    n = obj.links[0].size
    rng = np.random.default_rng(5)
    best, results = start, []
    for step in range(1, 60):
        for res in cover.step(best, min(best.arc_lengths), "smallest", rng, float("inf"), 4 * step):
            results.append(res)
            if region_score(res) > region_score(best):
                best = res
    assert results  # the walk (or a witness box) found larger regions than the zone rule's
    assert region_score(best) > region_score(start)
    for res in results:
        box = cover.box_of(res)
        assert not _holds_invalid(box, n, inv)
        for (link, idx), r in zip(res.grasp.pairs(), res.regions):  # the grasp lies in its regions
            assert idx in set(r.indices.tolist())
        assert cover.certified_by(res)[0] == "zones+enumeration"


def test_walk_restarts_use_recent_zone_rule_boxes(pent_case):
    obj, start, cover, _ = pent_case
    other = solve(obj, seed=4).icrs
    cover.add_result(other)
    assert cover.recent[-1] == cover.box_of(other)  # where a restarted walk may begin: a valid zone-rule box
    assert len(cover.recent) <= cover.recent.maxlen


def test_lattice_records_repeated_samples_only_when_asked():
    obj = _pent()
    lattice = ObstacleLattice(obj, [0, 0, 0])
    assert lattice.add([[2, 2, 5]], [True]) == 0  # two contacts on one sample: never an obstacle of the bound
    assert not lattice.obstacles.any()
    assert lattice.add([[2, 2, 5]], [True], repeated=True) > 0  # the benchmark's box of every grasp
    assert lattice.obstacles[2, 2, 5] and lattice.obstacles[5, 2, 2]
