"""Review of round 6: the cone rule for all contacts of a link at once, and its conic LPs batched over links.

Each test names the property it checks; data under ``tests/data/review_*``.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import icr_opt
import icr_opt.icr as icr_module
from icr_opt.backends.conic import margins, solver
from icr_opt.cone_rule import cone_link_masks, cone_zone_hits
from icr_opt.errors import SolverError
from icr_opt.icr import compute_icrs
from icr_opt.search import find_fc_grasp

DATA = Path(__file__).parent / "data"


def _exact_cone_hit(b, c) -> bool:
    """Some λ in [0, 1] with b_k + λ (c_k − b_k) ≥ 0 for every k, decided in rationals (b: at w_r, c: at w_l)."""
    lo, hi = Fraction(0), Fraction(1)
    for bk, ck in zip(map(Fraction, b), map(Fraction, c)):
        if bk < 0 and ck < 0:
            return False
        if bk < 0:
            lo = max(lo, bk / (bk - ck))
        elif ck < 0:
            hi = min(hi, bk / (bk - ck))
    return lo <= hi


def _integer_link(rng, d: int, m: int):
    """Primitives ``(d, 2m)`` and zone sets of small integers: exact products, rows exactly 0 at an end, b == c."""
    flat_t = rng.integers(-2, 3, size=(d, 2 * m)).astype(float)
    same = rng.integers(0, m, size=m // 2 + 1)
    flat_t[:, 2 * same] = flat_t[:, 2 * same + 1]                # w_l == w_r (μ = 0, or a degenerate cone)
    sets = []
    for _ in range(int(rng.integers(0, 5))):                      # contacts (maybe none), zones (maybe none, or empty)
        zones = []
        for _ in range(int(rng.integers(0, 4))):
            A = rng.integers(-2, 3, size=(int(rng.integers(0, 5)), d)).astype(float)
            if A.shape[0] > 1:
                A[-1] = A[0]                                      # a duplicate row
            zones.append(A)
        sets.append(zones)
    return flat_t, sets


def test_link_cone_masks_are_the_exact_rational_answer_on_integer_zones():
    # hull: cone_link_masks (one product per link) and the per-contact cone_zone_hits against rationals
    rng = np.random.default_rng(6)
    decided = 0
    for _ in range(200):
        d, m = int(rng.integers(1, 6)), int(rng.integers(1, 9))
        flat_t, sets = _integer_link(rng, d, m)
        t = float(rng.integers(-2, 3))
        got = cone_link_masks(flat_t, sets, t)
        P = flat_t.T.reshape(m, 2, d)
        assert got.shape == (len(sets), m)
        for c, zones in enumerate(sets):
            want = np.array([all(_exact_cone_hit(P[j, 1] @ A.T - t, P[j, 0] @ A.T - t) for A in zones)
                             for j in range(m)])
            per = np.all(cone_zone_hits(P, zones, t, 0.0), axis=1) if zones else np.ones(m, dtype=bool)
            assert np.array_equal(got[c], want) and np.array_equal(per, want)
            decided += int((~want).sum())
    assert decided > 100  # misses as well as hits


def test_conic_link_masks_batched_over_links_are_the_exact_answer():
    # conic: every link's undecided pairs in shared LPs, judged by exact witness margins; integer data, slack 0
    from icr_opt.backends import conic

    rng = np.random.default_rng(16)
    links = [_integer_link(rng, 4, int(rng.integers(3, 20))) for _ in range(6)]
    t = -1.0
    got = conic.cone_link_masks(links, t, 0.0)
    for (flat_t, sets), mask in zip(links, got):
        m = flat_t.shape[1] // 2
        P = flat_t.T.reshape(m, 2, 4)
        for c, zones in enumerate(sets):
            want = [all(_exact_cone_hit(P[j, 1] @ A.T - t, P[j, 0] @ A.T - t) for A in zones) for j in range(m)]
            assert mask[c].tolist() == want


def _stalled_pair():
    """One pair's point and zone: ``w_r = β``, ``w_l = β + Δ`` against the unit rows of R^8 (so b = β, c = β + Δ)."""
    data = json.loads((DATA / "review_cone_pair_almost_solved.json").read_text())
    b = np.array(data["beta"])
    c = b + np.array(data["delta"])
    return np.stack([c, b])[None], np.eye(b.size)


def test_conic_cone_rule_decides_a_pair_clarabel_leaves_almost_solved():
    # The pair's LP ends AlmostSolved at the project's tolerances, alone and so after every split of its chunk.
    # The cone rule must still answer (exactly: a miss here, margin −0.003 at λ = 0.5), not raise SolverError.
    P, A = _stalled_pair()
    assert not cone_zone_hits(P, [A], 0.0, 0.0)[0, 0]
    assert not margins.cone_zone_hits_lp(P, [A], 0.0, 0.0)[0, 0]
    for shift in (-0.004, -0.0031, -0.003):  # the same lines moved: exact answers hit, hit, miss
        assert margins.cone_zone_hits_lp(P, [A], shift, 0.0)[0, 0] == cone_zone_hits(P, [A], shift, 0.0)[0, 0]


def test_conic_cone_hits_equal_the_exact_test_when_no_lp_is_solved(monkeypatch):
    # Every margins LP fails (as the stalled pair's does): each pair is then decided without Clarabel, and the
    # answers are the exact interval test's, hits and misses alike.
    real = solver.solve

    def failing(data, tol, *args, **kwargs):
        if data.kind == "margins_polyhedral":
            raise SolverError("test: not solved", status="AlmostSolved")
        return real(data, tol, *args, **kwargs)

    monkeypatch.setattr(solver, "solve", failing)
    rng = np.random.default_rng(61)
    P = rng.normal(size=(300, 2, 5))
    zones = [rng.normal(size=(r, 5)) for r in (1, 3, 6)]
    zones = [A / np.linalg.norm(A, axis=1, keepdims=True) for A in zones]
    want = cone_zone_hits(P, zones, 0.2, 0.0)
    got = margins.cone_zone_hits_lp(P, zones, 0.2, 0.0)
    assert np.array_equal(got, want)
    assert 0.05 < want.mean() < 0.95


def test_conic_cone_regions_at_huge_friction_do_not_depend_on_the_batching(monkeypatch):
    # paper_ex1, μ = 1e8: batching the LPs of both links put the stalled pair alone in a chunk (SolverError),
    # where the per-contact growth path had solved it among others.  Both paths must give the same regions.
    obj = icr_opt.load_object("paper_ex1")
    g = find_fc_grasp(obj, seed=2, mu=1e8, max_iter=400).grasp
    kw = dict(fraction=0.05, rule="cone", backend="conic", mu=1e8)
    whole = compute_icrs(obj, g, **kw)
    monkeypatch.setattr(icr_module, "WHOLE_LINK_BELOW", 0)  # every link by growth, contact by contact
    grown = compute_icrs(obj, g, **kw)
    assert [r.indices.tolist() for r in whole.regions] == [r.indices.tolist() for r in grown.regions]
    assert all(r.size > 0 for r in whole.regions)


@pytest.mark.parametrize("name", ["paper_ex2", "box_3d"])
def test_an_optimized_solution_carries_checked_flags_only_when_asked(name):
    # solve(optimize="regions"): with redundant=True the best grasp (recomputed after exploring without flags) and
    # the first grasp carry the flags of removing each contact and recomputing Q; without it every flag is None,
    # written as null and read back as None.  Flags never change a region.
    from icr_opt.icr import redundant_contacts_plain
    from icr_opt.io import solution_from_dict
    from icr_opt.optimize import solve

    obj = icr_opt.load_object(name)
    for redundant in (False, True):
        # budget: a hang guard only; the 12 evaluations end the run, so where it moves does not depend on the machine
        sol = solve(obj, seed=1, optimize="regions", max_evaluations=12, budget=600.0, redundant=redundant)
        assert sol.evaluations == 12
        assert sol.icrs is not sol.first  # the exploration moved, so the best grasp was recomputed
        for res in (sol.icrs, sol.first):
            flags = [r.redundant for r in res.regions]
            if redundant:
                q = res.quality_threshold
                if getattr(obj, "space_dim", 2) == 3:
                    pairs = res.grasp.pairs()
                    want = []
                    for c in range(len(pairs)):
                        rest = icr_opt.analyze_grasp(obj, pairs[:c] + pairs[c + 1:])
                        want.append(bool(rest.force_closure and rest.quality >= q * (1 - 1e-9)))
                else:
                    want = [bool(x) for x in redundant_contacts_plain(obj, res.grasp, q)]
                assert flags == want
            else:
                assert flags == [None] * len(flags)
        plain = compute_icrs(obj, sol.icrs.grasp, min_quality=sol.first.quality_threshold)
        assert [r.indices.tolist() for r in plain.regions] == [r.indices.tolist() for r in sol.icrs.regions]
        data = json.loads(json.dumps(sol.to_dict(obj)))
        assert [r["redundant"] for r in data["regions"]] == [r.redundant for r in sol.icrs.regions]
        back = solution_from_dict(data, obj)
        assert [r.redundant for r in back.icrs.regions] == [r.redundant for r in sol.icrs.regions]
        assert [r.redundant for r in back.first.regions] == [r.redundant for r in sol.first.regions]


def test_conic_regions_at_huge_friction_contain_their_contacts():
    # paper_ex2, μ = 1e6, q = 0.05 Q0: every contact's primitive in each of its zones by at least 0.95 Q0 on the
    # true hull, so every region holds its contact; hull's regions (11, 52, 1, 55, 62 samples) do.
    obj = icr_opt.load_object("paper_ex2")
    g = find_fc_grasp(obj, seed=1, mu=1e6, max_iter=400).grasp
    hull = compute_icrs(obj, g, fraction=0.05, mu=1e6)
    assert all(r.size > 0 for r in hull.regions)
    conic = compute_icrs(obj, g, fraction=0.05, mu=1e6, backend="conic")
    assert [r.contact_index in r.indices for r in conic.regions] == [True] * len(conic.regions)


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__, "-q"])
