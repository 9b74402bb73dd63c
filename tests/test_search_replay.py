"""The search's hot paths against plain re-computations (issue 9, FC search at its floor).

* ``_distinct_planes`` (one key per incidence row, the first triangle of each
  row kept, planes of one row that differ kept too) equals a plain greedy
  merge with ``np.unique(axis=0)`` and ``np.linalg.norm``.
* Every step of a search is the paper's rule re-applied from scratch with
  plain numpy: the replaced contact and its new point are a candidate (its
  mean primitive wrench on the documented side of a critical facet at that
  contact, not a point another contact holds), the grasp is new, and no clear candidate that is not yet visited
  brings the centroid closer to the origin.  Products within rounding of 0
  (a mean wrench on the hyperplane through the origin) count either way.
"""

from __future__ import annotations

import numpy as np
import pytest

import icr_opt.backends.hull as hull_module
from icr_opt import load_object
from icr_opt.search import find_fc_grasp
from icr_opt.tolerance import DEFAULT
from icr_opt.wrench import link_primitive_wrenches


def _plain_distinct_planes(inc, normals, offsets, slack, scale):
    _, first, inverse = np.unique(inc, axis=0, return_index=True, return_inverse=True)
    rows = inverse.ravel()
    kept: list[int] = []
    for f in range(inc.shape[0]):
        same = [g for g in kept if rows[g] == rows[f]]
        gaps = [np.linalg.norm(normals[f] - normals[g]) * scale + abs(offsets[f] - offsets[g]) for g in same]
        if not same or min(gaps) > slack:
            kept.append(f)
    assert set(first.tolist()) <= set(kept)
    return np.array(kept, dtype=int)


@pytest.mark.parametrize("n_cols", [1, 5, 8, 52, 53, 54, 64, 65, 200])
def test_distinct_planes_equal_the_plain_merge(n_cols):
    rng = np.random.default_rng(n_cols)
    base = rng.random((10, n_cols)) < 0.4
    rows = rng.integers(0, 10, size=50)
    inc = base[rows]  # many repeated rows
    normals = rng.normal(size=(10, 4))[rows]
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = rng.random(10)[rows]
    slack = 1e-9
    thin = rng.random(50) < 0.2  # some planes share their row with other planes (a thin hull)
    normals[thin] = -normals[thin]
    normals[~thin] += rng.normal(size=normals[~thin].shape) * 1e-13  # one facet's triangles: rounding apart
    keep = hull_module._distinct_planes(inc, normals, offsets, slack, 1.0)
    assert np.array_equal(keep, _plain_distinct_planes(inc, normals, offsets, slack, 1.0))
    distinct = np.unique(inc[:5], axis=0).shape[0] == 5
    if distinct:
        assert np.array_equal(hull_module._distinct_planes(inc[:5], normals[:5], offsets[:5], slack, 1.0),
                              np.arange(5))


def _key(links, idx) -> tuple:
    out: dict = {}
    for l, j in zip(links, idx):
        out.setdefault(l, []).append(j)
    return tuple(tuple(sorted(v)) for _, v in sorted(out.items()))


def _check_steps(obj, res, side: str) -> int:
    links = [l for l, _ in res.grasp.pairs()]
    prims = [link_primitive_wrenches(obj, i) for i in range(obj.n_links)]
    reach = [obj.reachable(i) for i in range(obj.n_links)]
    sign = -1.0 if side == "centroid" else 1.0
    k = len(links)
    checked = 0
    seen = set()
    for i, (how, cur) in enumerate(res.path):
        W = np.concatenate([prims[l][j] for l, j in zip(links, cur)])  # (2k, d)
        P = W.sum(axis=0) / W.shape[0]
        assert np.isclose(res.centroid_distances[i], np.linalg.norm(P), rtol=1e-12, atol=1e-15)
        key = _key(links, cur)
        assert key not in seen
        seen.add(key)
        if i + 1 == len(res.path) or res.path[i + 1][0] != "step":
            continue
        nxt = res.path[i + 1][1]
        changed = [c for c in range(k) if nxt[c] != cur[c]]
        assert len(changed) == 1
        c_star = changed[0]
        F = hull_module.compute_facets(W)
        critical = F.margins <= DEFAULT.margin
        clear, loose, dist = {}, {}, {}
        for c in range(k):
            l = links[c]
            at_c = critical & (F.incidence[:, 2 * c] | F.incidence[:, 2 * c + 1])
            if not at_c.any():
                continue
            means = prims[l].mean(axis=1)  # (m, d)
            v = np.einsum("fd,md->mf", sign * F.normals[at_c], means)
            noise = 1e-12 * np.linalg.norm(means, axis=1)[:, None]
            free = reach[l].copy()
            free[[j for l2, j in zip(links, cur) if l2 == l]] = False  # never onto a point a contact holds
            clear[c] = (v > noise).any(axis=1) & free
            loose[c] = (v > -noise).any(axis=1) & free
            sums = prims[l].sum(axis=1)
            dist[c] = np.linalg.norm(P + (sums - sums[cur[c]]) / (2 * k), axis=1)
        j_star = nxt[c_star]
        assert c_star in loose and loose[c_star][j_star], "the new point is a candidate"
        d_star = dist[c_star][j_star]
        for c, ok in clear.items():
            for j in np.flatnonzero(ok & (dist[c] < d_star * (1 - 1e-12))):
                trial = list(cur)
                trial[c] = int(j)
                assert _key(links, trial) in seen, f"step {i}: ({c}, {j}) is closer and not visited"
        checked += 1
    return checked


CASES = [("paper_ex1", s) for s in range(3)] + [("paper_ex2", s) for s in range(3)] + \
        [("paper_ex3", 0), ("paper_ex3", 5), ("paper_ex4", 1), ("paper_ex4", 2), ("rigid_ellipse", 0),
         ("palm_two_fingers", 3), ("four_bar", 1), ("frictionless_pair", 0), ("slider", 2)]


@pytest.mark.parametrize("name,seed", CASES)
def test_every_step_is_the_rule_reapplied(name, seed):
    obj = load_object(name)
    res = find_fc_grasp(obj, seed=seed)
    side = "centroid" if obj.friction > 0 else "origin"
    steps = _check_steps(obj, res, side)
    assert steps >= 1 or res.iterations == 0


def test_a_new_object_searches_like_a_reused_one():
    """The per-object tables (cached on the object) change nothing: a fresh object gives the same paths."""
    shared = load_object("paper_ex2")
    for seed in range(4):
        first = find_fc_grasp(shared, seed=seed)
        again = find_fc_grasp(shared, seed=seed)
        fresh = find_fc_grasp(load_object("paper_ex2"), seed=seed)
        assert first.path == again.path == fresh.path
        assert first.quality == again.quality == fresh.quality
