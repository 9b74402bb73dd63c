"""What the grasp search does at each step, checked from its path (issue 10, test gaps).

* ``candidate_side`` means what the docs say: at every step the new contact's
  mean primitive wrench lies on the centroid's side (``"centroid"``) or on
  the origin's far side (``"origin"``) of the hyperplane through the origin
  parallel to a critical facet that the replaced contact touches.  Facets
  are recomputed here with scipy, independently of the hull backend.
* The revisit guard: no wrench set is evaluated twice (counted by a spy on
  the hull computation, independently of the path the search reports).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import icr_opt.backends.hull as hull_backend
import icr_opt.search as search_module
from icr_opt import load_object
from icr_opt.search import find_fc_grasp
from icr_opt.wrench import link_primitive_wrenches

CASES = [("paper_ex1", 0), ("paper_ex1", 4), ("paper_ex2", 1), ("paper_ex3", 2), ("paper_ex4", 5), ("rigid_ellipse", 3)]


def _links(res) -> list:
    return [l for l, _ in res.grasp.pairs()]


def _critical_pieces(W: np.ndarray):
    """(normal, incident rows) of each hull piece with the origin not strictly inside, by plain scipy."""
    D = np.max(np.abs(W), axis=0)
    D[D == 0] = 1.0
    X = W / D
    h = ConvexHull(X)
    scale = np.max(np.linalg.norm(X, axis=1))
    for eq, simplex in zip(h.equations, h.simplices):
        a, off = eq[:-1], -eq[-1]
        if off <= 1e-5 * scale:  # generous: every facet the search may call critical
            yield a / D, set(simplex.tolist())  # normal in the original coordinates (direction only)


@pytest.mark.parametrize("side", ["centroid", "origin"])
@pytest.mark.parametrize("name,seed", CASES)
def test_every_candidate_lies_on_the_documented_side(name, seed, side):
    obj = load_object(name)
    res = find_fc_grasp(obj, seed=seed, candidate_side=side)
    links = _links(res)
    prims = [link_primitive_wrenches(obj, i) for i in range(obj.n_links)]
    steps = 0
    for (_, prev), (how, cur) in zip(res.path, res.path[1:]):
        if how != "step":
            continue
        changed = [c for c in range(len(cur)) if cur[c] != prev[c]]
        assert len(changed) == 1, "a step replaces exactly one contact"
        c = changed[0]
        W = np.concatenate([prims[l][j] for l, j in zip(links, prev)], axis=0)  # (2k, d)
        P = W.mean(axis=0)
        new_mean = prims[links[c]][cur[c]].mean(axis=0)
        sides = [np.sign(a @ new_mean) * np.sign(a @ P) for a, rows in _critical_pieces(W) if rows & {2 * c, 2 * c + 1}]
        want = 1.0 if side == "centroid" else -1.0
        assert want in sides, (name, seed, side, prev, cur)
        steps += 1
    assert steps >= 1 or res.iterations == 0


def test_candidate_sides_differ_in_what_they_pick():
    """The two options are not the same rule under two names: their paths part on some seed."""
    obj = load_object("paper_ex2")
    differ = sum(find_fc_grasp(obj, seed=s, candidate_side="centroid").path
                 != find_fc_grasp(obj, seed=s, candidate_side="origin").path for s in range(6))
    assert differ >= 3


def _record_wrench_sets(monkeypatch) -> list:
    seen: list = []
    real = hull_backend.compute_facets

    def spy(points, *args, **kwargs):
        rows = np.round(np.asarray(points, dtype=float), 12)
        seen.append(rows[np.lexsort(rows.T[::-1])].tobytes())
        return real(points, *args, **kwargs)

    monkeypatch.setattr(hull_backend, "compute_facets", spy)
    if hasattr(search_module, "compute_facets"):
        monkeypatch.setattr(search_module, "compute_facets", spy)
    return seen


@pytest.mark.parametrize("name,seed", CASES + [(n, s) for n in ("paper_ex2", "paper_ex3") for s in range(6, 16)])
def test_no_wrench_set_is_evaluated_twice(monkeypatch, name, seed):
    obj = load_object(name)
    seen = _record_wrench_sets(monkeypatch)
    res = find_fc_grasp(obj, seed=seed)
    assert len(seen) >= len(res.path) >= res.iterations + 1
    assert len(set(seen)) == len(seen), f"{len(seen) - len(set(seen))} wrench sets evaluated again"
    keys = [tuple(sorted(zip(_links(res), p))) for _, p in res.path]
    assert len(set(keys)) == len(keys)
    assert res.path[0] == ("start", tuple(j for _, j in res.initial_grasp.pairs()))
    assert res.path[-1][1] == tuple(j for _, j in res.grasp.pairs())
