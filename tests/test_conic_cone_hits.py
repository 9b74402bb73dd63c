"""The conic backend's cone rule: batched Clarabel LPs on the pairs a primitive does not decide."""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt.backends import conic, hull
from icr_opt.backends.conic import margins, solver
from icr_opt.cone_rule import cone_zone_hits, cone_zone_margins_closed_form
from icr_opt.errors import SolverError
from icr_opt.tolerance import wrench_scale, zone_slack
from icr_opt.wrench import primitive_wrenches

try:
    from strategies import chain12, exact_cone_hit, integer_link
except ImportError:  # pragma: no cover - when run from the repository root as a package
    from tests.strategies import chain12, exact_cone_hit, integer_link
import json
from pathlib import Path

DATA = Path(__file__).parent / "data"


def _case(seed, m=400, d=4, rows=(1, 2, 3, 5, 8, 0)):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(m, d, 2))
    mu = rng.uniform(0.1, 1.2, size=m)
    zones = []
    for r in rows:
        A = rng.normal(size=(r, d))
        zones.append(A / np.maximum(np.linalg.norm(A, axis=1, keepdims=True), 1e-300))
    return G, mu, zones, primitive_wrenches(G, mu)


def _primitive_hits(P, zones, t):
    return np.stack([np.any(np.all(P @ A.T >= t, axis=2), axis=1) for A in zones], axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lp_hits_equal_interval_hits_and_exact_margins(seed):
    G, mu, zones, P = _case(seed)
    q = 0.15
    slack = zone_slack(wrench_scale(P.reshape(-1, P.shape[-1])))
    solver.clear_cache()
    lp = margins.cone_zone_hits_lp(P, zones, q, slack)
    solves = solver.cache_info().get("margins_polyhedral", {"solves": 0})["solves"]
    assert np.array_equal(lp, cone_zone_hits(P, zones, q, slack))
    # the same hits as the exact closed-form margins (cubic in the rows: a reference)
    cf = cone_zone_margins_closed_form(G, mu, zones, q - slack)
    assert np.array_equal(lp, cf >= 0.0)
    prim = _primitive_hits(P, zones, q - slack)
    assert np.all(lp[prim])                       # never stricter than the primitive rule
    # pairs only an interior wrench of the cone decides were hit, and they went to Clarabel
    assert np.count_nonzero(lp & ~prim) >= 5
    assert solves >= 1
    assert np.all(lp[:, -1])                      # the empty zone is always hit
    assert 0.05 < lp[:, :-1].mean() < 0.95


def test_lp_hits_do_not_depend_on_the_chunk():
    G, mu, zones, P = _case(5, m=150)
    ref = margins.cone_zone_hits_lp(P, zones, 0.1, 1e-12)
    for chunk in (1, 7, 500):
        assert np.array_equal(margins.cone_zone_hits_lp(P, zones, 0.1, 1e-12, chunk=chunk), ref)


def test_links_batched_together_equal_each_contact_alone():
    # two "links" with several contacts each (one without zones): both backends' cone_link_masks against
    # the per-contact cone_zone_hits of the interval test
    cases = [_case(30, m=200), _case(31, m=120, rows=(2, 4, 6))]
    links, want = [], []
    q, slack_scale = -0.2, 1.0
    for G, mu, zones, P in cases:
        flat_t = P.reshape(-1, P.shape[-1]).T.copy()
        sets = [zones[:1], [], zones[:2], zones[1:3]]
        links.append((flat_t, sets))
        t = q - zone_slack(slack_scale)
        want.append(np.stack([np.all(cone_zone_hits(P, zs, t, 0.0), axis=1) if zs
                              else np.ones(P.shape[0], dtype=bool) for zs in sets]))
    solver.clear_cache()
    got_conic = conic.cone_link_masks(links, q, slack_scale)
    solves = solver.cache_info().get("margins_polyhedral", {"solves": 0})["solves"]
    got_hull = hull.cone_link_masks(links, q, slack_scale)
    for w, a, b in zip(want, got_conic, got_hull):
        assert np.array_equal(a, w) and np.array_equal(b, w)
        assert 0.01 < w[[0, 2, 3]].mean() < 0.99 and w[1].all()
    assert 1 <= solves <= 3  # both links' interior pairs in a few shared LPs


def test_backend_cone_rule_matches_hull_on_hull_zones():
    rng = np.random.default_rng(8)
    from scipy.spatial import ConvexHull

    n_cases = 0
    while n_cases < 3:
        G = rng.normal(size=(5, 5, 2))
        mu = rng.uniform(0.3, 1.0, size=5)
        pts = primitive_wrenches(G, mu).reshape(-1, 5)
        try:
            h = ConvexHull(pts)
        except Exception:
            continue
        if np.max(h.equations[:, -1]) >= -1e-3:       # origin not clearly inside
            continue
        n_cases += 1
        eq = h.equations
        Q = float(np.min(-eq[:, -1]))
        zones = [eq[np.abs(eq[:, :-1] @ pts[v] + eq[:, -1]) <= 1e-9, :-1] for v in np.unique(h.vertices)]
        cand = np.concatenate([G, rng.normal(size=(300, 5, 2))])
        cmu = np.concatenate([mu, np.full(300, 0.6)])
        scale = wrench_scale(pts)
        for frac in (0.3, 0.6, 0.9):
            a = conic.cone_zone_hits(cand, cmu, zones, frac * Q, scale)
            b = hull.cone_zone_hits(cand, cmu, zones, frac * Q, scale)
            assert np.array_equal(a, b)


def test_a_chunk_not_solved_is_split_and_a_pair_not_solved_is_decided_exactly(monkeypatch):
    G, mu, zones, P = _case(7, m=120)
    ref = cone_zone_hits(P, zones, 0.1, 1e-12)
    real = solver.solve
    sizes = []

    def almost_for_blocks(data, tol, reuse=False, accept=solver.OK_STATUS):
        n_pairs = data.variables["lam"][1][0]
        sizes.append(n_pairs)
        if n_pairs > 3:   # as if Clarabel ended a larger block AlmostSolved
            assert "AlmostSolved" not in accept
            raise SolverError("test", "AlmostSolved")
        return real(data, tol, reuse, accept)

    monkeypatch.setattr(solver, "solve", almost_for_blocks)
    assert np.array_equal(margins.cone_zone_hits_lp(P, zones, 0.1, 1e-12, chunk=16), ref)
    assert max(sizes) == 16 and min(sizes) <= 3

    def never(data, tol, reuse=False, accept=solver.OK_STATUS):
        raise SolverError("test", "AlmostSolved")

    monkeypatch.setattr(solver, "solve", never)   # not even one pair alone: the exact interval test decides each
    assert np.array_equal(margins.cone_zone_hits_lp(P, zones, 0.1, 1e-12), ref)
    with pytest.raises(SolverError) as err:       # the margins' values have no such fallback
        margins.cone_zone_margins(G, mu, zones, 0.1)
    assert err.value.status == "AlmostSolved"


def test_lp_hits_at_twelve_links_equal_hull():
    """d = 14, zones of ~10^4 facet rows: the LP path (presolve, witness polish linear in the rows) agrees."""
    from icr_opt.icr import search_zones
    from icr_opt.wrench import contact_set, link_wrench_maps

    obj, grasp = chain12()
    cs = contact_set(obj, grasp)
    F = hull.facets(cs)
    q = 0.5 * float(F.offsets.min())
    zones = search_zones(F, len(grasp))
    scale = wrench_scale(cs.points)
    for c in (2, 3, 8):
        assert min(z.shape[0] for z in zones[c]) > 5000
        G = link_wrench_maps(obj, grasp[c][0])
        a = conic.cone_zone_hits(G, obj.friction, zones[c], q, scale)
        b = hull.cone_zone_hits(G, obj.friction, zones[c], q, scale)
        assert np.array_equal(a, b) and a.all(axis=1).any()


def test_conic_link_masks_batched_over_links_are_the_exact_answer():
    # conic: every link's undecided pairs in shared LPs, judged by exact witness margins; integer data, slack 0
    from icr_opt.backends import conic

    rng = np.random.default_rng(16)
    links = [integer_link(rng, 4, int(rng.integers(3, 20))) for _ in range(6)]
    t = -1.0
    got = conic.cone_link_masks(links, t, 0.0)
    for (flat_t, sets), mask in zip(links, got):
        m = flat_t.shape[1] // 2
        P = flat_t.T.reshape(m, 2, 4)
        for c, zones in enumerate(sets):
            want = [all(exact_cone_hit(P[j, 1] @ A.T - t, P[j, 0] @ A.T - t) for A in zones) for j in range(m)]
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

