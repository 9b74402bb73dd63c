"""The cone rule decided by interval intersections (:func:`icr_opt.cone_rule.cone_zone_hits`)."""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt.cone_rule import cone_link_masks, cone_zone_hits, cone_zone_margins_closed_form
from icr_opt.icr import _zone_masks

try:
    from strategies import chain12, exact_cone_hit, integer_link
except ImportError:  # pragma: no cover - when run from the repository root as a package
    from tests.strategies import chain12, exact_cone_hit, integer_link

from icr_opt.icr import compute_icrs
from icr_opt.wrench import primitive_wrenches


def _random_case(seed: int, m: int = 300, d: int = 5, sizes=(1, 3, 6, 0, 12), mu: float = 0.6):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(m, d, 2))
    zones = []
    for r in sizes:
        A = rng.normal(size=(r, d))
        zones.append(A / np.linalg.norm(A, axis=1, keepdims=True) if r else A.reshape(0, d))
    return G, np.full(m, mu), zones, float(rng.uniform(-0.5, 0.5))


@pytest.mark.parametrize("seed", range(6))
def test_interval_hits_equal_the_closed_form_margins(seed):
    G, mu, zones, q = _random_case(seed, mu=[0.6, 0.0, 2.0, 0.3, 1e-3, 0.9][seed])
    P = primitive_wrenches(G, mu)
    slack = 1e-9
    hits = cone_zone_hits(P, zones, q, slack)
    margins = cone_zone_margins_closed_form(G, mu, zones, q)
    assert hits.shape == margins.shape == (G.shape[0], len(zones))
    assert np.array_equal(hits, margins >= -slack)
    assert hits[:, 3].all()  # the empty zone is always hit
    assert 0 < hits[:, [0, 1, 2, 4]].mean() < 1  # the cases are not trivial


def test_interval_hits_agree_with_a_dense_grid_of_cone_wrenches():
    G, mu, zones, q = _random_case(11, m=200)
    P = primitive_wrenches(G, mu)
    hits = cone_zone_hits(P, zones, q, 0.0)
    lam = np.linspace(0.0, 1.0, 2001)
    W = lam[None, :, None] * P[:, None, 0] + (1 - lam)[None, :, None] * P[:, None, 1]  # (m, L, d)
    for z, A in enumerate(zones):
        if not A.shape[0]:
            continue
        grid = np.any(np.all(W @ A.T >= q, axis=2), axis=1)
        assert not np.any(grid & ~hits[:, z]), "a cone wrench in the zone was missed"
        # the other way only up to the grid's resolution: widen the zone a little
        coarse = np.any(np.all(W @ A.T >= q - 1e-2, axis=2), axis=1)
        assert not np.any(hits[:, z] & ~coarse)


def test_cone_rule_contains_the_primitive_rule_exactly():
    G, mu, zones, q = _random_case(5, m=500, sizes=(4, 9))
    P = primitive_wrenches(G, mu)
    for z, A in enumerate(zones):
        prim = np.any(np.all(P @ A.T >= q, axis=2), axis=1)
        assert np.all(cone_zone_hits(P, [A], q, 0.0)[prim, 0])


@pytest.mark.parametrize("seed", range(4))
def test_one_link_at_once_equals_each_contact_alone(seed):
    # several contacts' zone sets on one link (one with no zone, one zone without rows) against cone_zone_hits
    rng = np.random.default_rng(100 + seed)
    G, mu, zones, q = _random_case(20 + seed, m=400, d=4 + seed % 3, sizes=(2, 5, 0, 9, 1, 7, 3))
    P = primitive_wrenches(G, mu)
    flat_t = P.reshape(-1, P.shape[-1]).T.copy()            # (d, 2m): column 2j is w_l, 2j + 1 is w_r
    sets = [[zones[i] for i in rng.choice(len(zones), size=n, replace=False)] for n in (3, 0, 1, 4, 2)]
    slack = 1e-9
    got = cone_link_masks(flat_t, sets, q - slack)
    margins = cone_zone_margins_closed_form(G, mu, zones, q)   # (m, Z): the exact value behind each hit
    for c, zs in enumerate(sets):
        want = np.all(cone_zone_hits(P, zs, q, slack), axis=1) if zs else np.ones(G.shape[0], dtype=bool)
        idx = [next(i for i, A in enumerate(zones) if A is Z) for Z in zs]
        clear = np.all(np.abs(margins[:, idx] + slack) > 1e-12, axis=1)  # no 1-ulp borderline point
        assert np.array_equal(got[c][clear], want[clear]), c
        assert clear.mean() > 0.99
    assert got[1].all() and any(0 < got[c].mean() < 1 for c in (0, 2, 3, 4))  # not trivial
    # never stricter than the rule primitive on the same product, bit for bit
    prim = _zone_masks(flat_t, sets, q - slack)
    assert not np.any(prim & ~got)


def test_batches_do_not_change_the_answer():
    G, mu, zones, q = _random_case(3, m=257)
    P = primitive_wrenches(G, mu)
    assert np.array_equal(cone_zone_hits(P, zones, q, 1e-9), cone_zone_hits(P, zones, q, 1e-9, max_elements=7))


def test_work_is_linear_in_the_rows_of_a_zone():
    # 5000 rows: the closed form would build ~1.25e7 crossings per pair; the interval test holds 2 x 5000 values.
    rng = np.random.default_rng(2)
    d, r = 14, 5000
    A = rng.normal(size=(r, d))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    w = rng.normal(size=d)
    P = np.stack([w + 0.1 * rng.normal(size=d), w + 0.1 * rng.normal(size=d)])[None]  # (1, 2, d)
    q = float(np.min(A @ w)) - 0.5  # both edges in the zone: a hit
    assert cone_zone_hits(P, [A], q, 0.0).all()
    assert not cone_zone_hits(P, [A], float(np.max(P @ A.T)) + 1.0, 0.0).any()


def test_cone_rule_regions_at_twelve_links():
    """12 links (d = 14): zones of ~10^4 facet rows each; the old closed form needed ~R^3 memory here."""
    from icr_opt.icr import verify_icrs

    obj, grasp = chain12()
    cone = compute_icrs(obj, grasp, rule="cone")
    prim = compute_icrs(obj, grasp, rule="primitive")
    assert max(cone.n_zones) == 2 and cone.quality == prim.quality > 0
    grown = 0
    for rc, rp, (link, index) in zip(cone.regions, prim.regions, grasp):
        assert rc.contains(index) and set(rp.indices.tolist()) <= set(rc.indices.tolist())
        grown += rc.size > rp.size
    assert grown > 0  # the cone rule admits points the primitive rule does not
    v = verify_icrs(obj, cone, samples=1, endpoint_cap=1)
    assert v.ok and v.worst_quality >= cone.quality_threshold * (1 - 1e-6)


def test_link_cone_masks_are_the_exact_rational_answer_on_integer_zones():
    # hull: cone_link_masks (one product per link) and the per-contact cone_zone_hits against rationals
    rng = np.random.default_rng(6)
    decided = 0
    for _ in range(200):
        d, m = int(rng.integers(1, 6)), int(rng.integers(1, 9))
        flat_t, sets = integer_link(rng, d, m)
        t = float(rng.integers(-2, 3))
        got = cone_link_masks(flat_t, sets, t)
        P = flat_t.T.reshape(m, 2, d)
        assert got.shape == (len(sets), m)
        for c, zones in enumerate(sets):
            want = np.array([all(exact_cone_hit(P[j, 1] @ A.T - t, P[j, 0] @ A.T - t) for A in zones)
                             for j in range(m)])
            per = np.all(cone_zone_hits(P, zones, t, 0.0), axis=1) if zones else np.ones(m, dtype=bool)
            assert np.array_equal(got[c], want) and np.array_equal(per, want)
            decided += int((~want).sum())
    assert decided > 100  # misses as well as hits

