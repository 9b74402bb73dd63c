"""The region optimizer's objective, its monotone best-so-far, threshold first and the proven upper bound."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from icr_opt import verify_icrs
from icr_opt.batch import certify_many
from icr_opt.errors import BelowThreshold, NotForceClosure, SolverError
from icr_opt.io import load_object
from icr_opt.model import link_from_polygon, serial_object
from icr_opt.optimize import region_score, solve
from icr_opt.optimize_bound import BoundTracker, is_obstacle
from icr_opt.region_bound import ObstacleLattice
from icr_opt.results_check import solution_from_dict
from icr_opt.wrench import PAPER_BASIS

EXAMPLES = "icr_opt/examples"


def _tiny():
    """A rigid quadrilateral with 12 boundary samples: 3-contact grasps can be enumerated (1,320)."""
    link = link_from_polygon([[0, 0], [2, 0], [2.4, 1.0], [0.3, 1.4]], 0.6)
    return serial_object([link], None, 0.6, name="tiny")


def _invalid_tensor(obj, q):
    """``(n, n, n)`` bool: grasp ``(i, j, l)`` with distinct samples is not FC or has ``Q < q`` (enumerated)."""
    n = obj.links[0].size
    G = np.array([g for g in itertools.product(range(n), repeat=3) if len(set(g)) == 3])
    cert = certify_many(obj, np.stack([np.zeros_like(G), G], axis=-1), basis=PAPER_BASIS, margins=False)
    bad = ~cert.force_closure | (cert.quality < q)
    inv = np.zeros((n, n, n), dtype=bool)
    inv[tuple(G[bad].T)] = True
    return inv


def _brute_optimum(obj, inv):
    """Largest smallest-arc of a box (one cyclic run per contact) holding no invalid grasp: every box tried."""
    pts = obj.links[0].points
    n = pts.shape[0]
    seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    sides = [(a, m) for a in range(n) for m in range(1, n + 1)]
    M = np.array([[(o - a) % n < m for o in range(n)] for a, m in sides], dtype=float)  # (S, n) membership
    arcs = np.array([seg.sum() if m == n else seg[(a + np.arange(m - 1)) % n].sum() for a, m in sides])
    T1 = (M @ inv.reshape(n, n * n).astype(float)).reshape(-1, n, n) > 0  # (S, n, n): some o0 in side 0
    T2 = np.einsum("bj,sjl->sbl", M, T1.astype(float)) > 0  # (S, S, n): o0 in side 0, o1 in side 1
    hit = (T2.reshape(-1, n).astype(float) @ M.T).reshape(len(sides), len(sides), len(sides)) > 0
    free = np.argwhere(~hit)
    return float(np.max(np.minimum(np.minimum(arcs[free[:, 0]], arcs[free[:, 1]]), arcs[free[:, 2]])))


@pytest.fixture(scope="module")
def tiny_case():
    obj = _tiny()
    sol = solve(obj, seed=0, optimize="regions", budget=600.0, max_evaluations=40)
    inv = _invalid_tensor(obj, sol.first.quality_threshold)
    return obj, sol, inv, _brute_optimum(obj, inv)


def test_bound_is_at_least_the_enumerated_optimum_and_the_certified_regions(tiny_case):
    obj, sol, _, optimum = tiny_case
    assert sol.upper_bound is not None
    assert sol.best_value <= optimum + 1e-12 <= sol.upper_bound + 2e-12
    assert sol.bound_ratio == pytest.approx(sol.best_value / sol.upper_bound) and sol.bound_ratio <= 1
    assert verify_icrs(obj, sol.icrs, samples=200).ok


def test_lattice_of_every_invalid_grasp_gives_the_exact_optimum(tiny_case):
    obj, _, inv, optimum = tiny_case
    lattice = ObstacleLattice(obj, [0, 0, 0])
    G = np.argwhere(inv)
    lattice.add(G, np.ones(len(G), dtype=bool))
    assert lattice.exact and lattice.bound()[0] == pytest.approx(optimum, rel=1e-12)
    coarse = ObstacleLattice(obj, [0, 0, 0], max_cells=100)  # every 3rd sample: looser, never below
    coarse.add(G, np.ones(len(G), dtype=bool))
    assert not coarse.exact and coarse.bound()[0] >= optimum - 1e-12


def test_obstacles_are_only_proven_invalid_grasps():
    assert is_obstacle(NotForceClosure("not FC"))
    assert is_obstacle(BelowThreshold("low", quality=0.5, threshold=1.0))
    assert not is_obstacle(BelowThreshold("rounding", quality=1.0 - 1e-12, threshold=1.0))
    assert not is_obstacle(SolverError("no answer", status="MaxIterations"))


def test_a_solver_failure_while_probing_adds_no_obstacle(monkeypatch):
    obj = _tiny()
    tracker = BoundTracker(obj, [0, 0, 0], 0.05, dict(basis=PAPER_BASIS))
    before = tracker.bound()[0]

    def fail(*args, **kwargs):
        raise SolverError("no answer")

    monkeypatch.setattr("icr_opt.batch.certify_many", fail)
    assert tracker.probe(np.random.default_rng(0)) == []
    assert not tracker.lattice.obstacles.any() and tracker.bound()[0] == before


def test_more_evaluations_never_return_smaller_regions():
    obj = load_object(f"{EXAMPLES}/paper_ex1.json")
    runs = [solve(obj, seed=3, optimize="regions", budget=600.0, max_evaluations=m) for m in (10, 30, 60)]
    assert [s.evaluations for s in runs] == [10, 30, 60]
    scores = [region_score(s.icrs) for s in runs]  # (smallest arc, total arc), exact
    assert scores == sorted(scores)
    again = solve(obj, seed=3, optimize="regions", budget=600.0, max_evaluations=30)
    assert again.grasp == runs[1].grasp and again.upper_bound == runs[1].upper_bound  # deterministic
    for s in runs:
        assert s.upper_bound >= s.best_value


def test_total_objective_ranks_by_total():
    obj = _tiny()
    sol = solve(obj, seed=1, optimize="regions", objective="total", budget=600.0, max_evaluations=40)
    assert sol.objective == "total" and sol.best_value == pytest.approx(sum(sol.icrs.arc_lengths))
    assert sol.upper_bound >= sol.best_value


def test_threshold_first_serves_a_threshold_above_the_first_grasp():
    obj = load_object(f"{EXAMPLES}/paper_ex1.json")
    q0 = solve(obj, seed=0).icrs.quality
    q = 1.15 * q0  # above the first FC grasp's Q0: without optimize it is refused
    with pytest.raises(BelowThreshold):
        solve(obj, seed=0, min_quality=q)
    sol = solve(obj, seed=0, min_quality=q, optimize="regions", budget=600.0, max_evaluations=30)
    assert sol.icrs.quality_threshold == q and sol.icrs.quality >= q
    assert verify_icrs(obj, sol.icrs, samples=100).ok


def test_threshold_first_refuses_in_one_line_when_none_is_found():
    obj = _tiny()
    with pytest.raises(BelowThreshold) as info:
        solve(obj, seed=0, min_quality=50.0, optimize="regions", budget=600.0, max_evaluations=4)
    assert "no FC grasp with Q >= q found" in str(info.value) and "\n" not in str(info.value)


def test_result_json_reports_the_bound_and_reads_back(tiny_case):
    obj, sol, _, _ = tiny_case
    data = json.loads(json.dumps(sol.to_dict(obj)))
    opt = data["optimization"]
    assert opt["objective"] == "smallest" and opt["best"] == pytest.approx(min(sol.icrs.arc_lengths))
    assert opt["upper_bound"] == sol.upper_bound and opt["bound_ratio"] == pytest.approx(opt["best"] / opt["upper_bound"])
    assert 0 < opt["bound_ratio"] <= 1 and opt["probes"] == sol.probes > 0
    back = solution_from_dict(data, obj)
    assert back.upper_bound == sol.upper_bound and back.objective == "smallest" and back.probes == sol.probes


def test_gap_stops_the_search_once_the_ratio_is_reached():
    obj = _tiny()
    kw = dict(seed=0, optimize="regions", budget=600.0, max_evaluations=40, cover=False)  # zone-rule regions only
    full = solve(obj, **kw)
    assert full.bound_ratio < 0.6  # measured: 0.53 after 40 evaluations
    sol = solve(obj, **kw, gap=0.5)
    assert sol.evaluations < full.evaluations and sol.bound_ratio >= 0.5


def test_cli_summary_and_json_report_the_bound(tmp_path, capsys):
    from icr_opt.cli import main

    out = tmp_path / "r.json"
    rc = main(["solve", "paper_ex1", "--optimize", "regions", "--budget", "0.5", "--gap", "0.05", "--out", str(out),
               "--quiet"])
    printed = capsys.readouterr().out
    assert rc == 0 and "proven upper bound" in printed and "best / bound = " in printed
    opt = json.loads(out.read_text())["optimization"]
    assert opt["upper_bound"] >= opt["best"] > 0 and opt["bound_ratio"] <= 1


def test_cli_refuses_an_unreachable_threshold_in_one_line(capsys):
    from icr_opt.cli import main

    rc = main(["solve", "paper_ex1", "--optimize", "regions", "--budget", "0.3", "--min-quality", "50", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and "no FC grasp with Q >= q found" in err and len(err.splitlines()) == 1
