"""The Surface members of both kinds of link (icr_opt.surface): a closed contour and a closed mesh.

The region growth asks the link for the connected qualifying component around a
contact; here it is checked against a breadth-first search over ``neighbours``
on every sample, for random masks, with and without a reach mask.
"""

from __future__ import annotations

import numpy as np
import pytest

import icr_opt
from icr_opt.surface import Surface


def _link(kind: str):
    if kind == "contour":
        return icr_opt.load_object("paper_ex1").links[0]
    pytest.importorskip("trimesh")  # the built-in box is made by trimesh.creation
    return icr_opt.load_object("box_3d").links[0]


def _component(link, mask: np.ndarray, start: int) -> np.ndarray:
    """Brute force: the connected set of True samples containing ``start``, by BFS over ``neighbours``."""
    if not mask[start]:
        return np.zeros(0, dtype=int)
    seen, todo = {start}, [start]
    while todo:
        j = todo.pop()
        for n in link.neighbours(j):
            n = int(n)
            if mask[n] and n not in seen:
                seen.add(n)
                todo.append(n)
    return np.array(sorted(seen))


@pytest.mark.parametrize("kind", ["contour", "mesh"])
def test_both_links_are_surfaces_with_measures_summing_to_their_size(kind):
    link = _link(kind)
    assert isinstance(link, Surface)
    w = link.sample_measures
    assert w.shape == (link.size,) and np.all(w > 0)
    if kind == "contour":
        p = link.points
        assert w.sum() == pytest.approx(np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1).sum(), rel=1e-12)
    else:
        T = link.vertices[link.faces]
        area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1).sum()
        assert w.sum() == pytest.approx(area, rel=1e-12)
    j = link.size // 3
    nb = link.neighbours(j)
    assert j not in nb.tolist() and all(j in link.neighbours(int(n)).tolist() for n in nb)  # symmetric adjacency


@pytest.mark.parametrize("kind", ["contour", "mesh"])
@pytest.mark.parametrize("seed", range(6))
def test_grow_is_the_connected_qualifying_component(kind, seed):
    link = _link(kind)
    rng = np.random.default_rng(seed)
    m = link.size
    density = [0.5, 0.8, 0.95, 1.0, 0.7, 0.9][seed]
    mask = rng.random(m) < density
    reach = rng.random(m) < 0.97 if seed % 2 else None
    start = int(rng.integers(m))
    mask[start] = True
    tested = []

    def qualify(js):
        tested.append(np.arange(m)[js])
        return mask[js]

    if reach is not None:
        reach[start] = True
    want = _component(link, mask if reach is None else mask & reach, start)
    idx, first, last = link.grow(start, qualify, reach)
    assert idx.tolist() == want.tolist()
    asked = set(np.concatenate(tested).tolist())
    assert link.grow(start, qualify, reach, whole=True)[0].tolist() == want.tolist()
    if kind == "contour" and 0 < idx.size < m:  # the run's ends, in contour order, just inside its gaps
        assert {first, last} <= set(idx.tolist()) and (first - 1) % m not in idx and (last + 1) % m not in idx
    if kind == "mesh":
        assert (first, last) == (-1, -1)
        border = {int(n) for j in idx for n in link.neighbours(int(j))} | set(idx.tolist())
        assert asked <= border  # only the region and its one-vertex border were tested


@pytest.mark.parametrize("kind", ["contour", "mesh"])
def test_grow_of_a_failing_start_is_empty(kind):
    link = _link(kind)
    idx = link.grow(0, lambda js: np.zeros(np.arange(link.size)[js].size, dtype=bool))[0]
    assert idx.size == 0
