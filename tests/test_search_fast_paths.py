"""The FC search's fast paths against the plain computations they replace (issue 9, FC search speed).

* ``_by_distance`` yields the indices in ``np.argsort(dd, kind="stable")``
  order (ties by index, NaN last) although it sorts only when asked for a
  second index.
* ``_CandidateScan`` gives, contact by contact and point by point, the
  candidates of the plain scan one contact at a time: the contact's own
  product with its critical facets, reachable points only, no point another
  contact of its link holds (nor its own); also when two contacts of one
  link touch the same facets (the product is then shared).
* ``rank_from_singular_values`` (Python floats for one vector) counts as
  the plain numpy count does; ``margin_coordinates_from`` equals
  ``margin_coordinates``; ``compute_facets`` of points with a NaN or an
  infinite coordinate has no facets.
* ``link_tables`` (every link a search uses at once) gives the arrays, the
  strides and the cache entries of the per-link functions.
* ``_candidate_distances`` gives the bits of the row norms of the candidates'
  centroids in either layout.
"""

from __future__ import annotations

import numpy as np
import pytest

import icr_opt.backends.hull as hull_module
import icr_opt.tolerance as tolerance_module
from icr_opt import load_object
from icr_opt.errors import SolverError
from icr_opt.search import (
    SEQUENTIAL_SUM_MAX,
    _by_distance,
    _candidate_distances,
    _SearchTables,
    default_contacts_per_link,
)
from icr_opt.tolerance import margin_coordinates, margin_coordinates_from, rank_from_singular_values
from icr_opt.wrench import (
    as_basis,
    link_primitive_wrenches,
    link_tables,
    link_wrench_maps,
    primitive_wrenches,
    wrench_maps,
)


@pytest.mark.parametrize("seed", range(12))
def test_by_distance_is_the_stable_sort_order(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    dd = np.round(rng.random(n) * 5) / 5  # many ties
    if seed % 3 == 0:
        dd[rng.integers(0, n)] = np.nan
    if seed % 4 == 1:
        dd[:] = dd[0]  # all equal
    assert list(_by_distance(dd)) == np.argsort(dd, kind="stable").tolist()
    first = next(_by_distance(dd))
    assert first == int(np.argsort(dd, kind="stable")[0])


def _plain_scan(tables, counts, crit_normals, touching, idx):
    """The paper's candidate scan one contact at a time (the code before the stacked masks)."""
    links = [i for i, c in enumerate(counts) for _ in range(c)]
    ends = np.cumsum(counts)
    starts = ends - np.array(counts)
    out = []
    for c in touching.any(axis=0).nonzero()[0].tolist():
        l = links[c]
        beyond = tables.means[l] @ crit_normals[touching[:, c]].T > 0
        sel = beyond.any(axis=1) & tables.reach[l]
        sel[idx[starts[l]:ends[l]]] = False
        out += [(c, int(j)) for j in np.flatnonzero(sel)]
    return out


@pytest.mark.parametrize("name", ["paper_ex2", "paper_ex4", "palm_two_fingers", "rigid_ellipse"])
def test_candidate_scan_equals_the_plain_scan(name):
    obj = load_object(name)
    counts = default_contacts_per_link(obj)
    tables = _SearchTables(obj, as_basis("auto", obj), obj.friction, counts)
    scan = tables.scan
    rng = np.random.default_rng(7)
    links = np.repeat(np.arange(obj.n_links), counts)
    d = obj.dim
    compared = 0
    for trial in range(40):
        idx = np.array([rng.choice(tables.pool[l]) for l in links])
        r = int(rng.integers(0, 6))
        normals = rng.normal(size=(r, d))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        touching = rng.random((r, links.size)) < 0.5
        if trial % 4 == 0 and links.size > 1 and links[0] == links[1]:
            touching[:, 1] = touching[:, 0]  # two contacts of one link on the same facets: one shared product
        if trial % 5 == 0:
            idx[1] = idx[0]  # a point held twice: excluded for every contact of the link
        cc, rows = scan(normals, touching, scan.row_of(idx))
        got = [(int(c), int(j) - scan.offset_of[int(c)]) for c, j in zip(cc, rows)]
        assert got == _plain_scan(tables, counts, normals, touching, idx)
        compared += len(got)
    assert compared > 100  # the comparison saw candidates


def test_rank_count_equals_the_numpy_count():
    rng = np.random.default_rng(3)
    cases = [np.zeros(0), np.zeros(4), np.array([1.0, 1e-9, 1e-10]), np.array([2.0, 2e-9, 2e-9 * (1 + 1e-15)])]
    cases += [np.sort(10.0 ** rng.uniform(-12, 2, size=int(rng.integers(1, 9))))[::-1] for _ in range(200)]
    for s in cases:
        for ref in (None, 0.5, 1e3):
            fast = rank_from_singular_values(s, 1e-9, ref)
            if not (s.size and s[0] > 0):
                plain = 0
            else:
                top = s[0] if ref is None else max(s[0], ref)
                plain = int(np.count_nonzero(s > 1e-9 * top))
            assert fast == plain
    big = np.sort(rng.random(100))[::-1]  # a long vector
    assert rank_from_singular_values(big, 0.5) == int(np.count_nonzero(big > 0.5 * big[0]))
    assert isinstance(tolerance_module.rank_from_singular_values(np.array([1.0, 0.5]), 0.1), int)


def test_margin_coordinates_from_the_column_maxima():
    rng = np.random.default_rng(5)
    for trial in range(50):
        P = rng.normal(size=(int(rng.integers(1, 12)), 5)) * 10.0 ** rng.uniform(-6, 6, size=5)
        if trial % 5 == 0:
            P[:, 2] = 0.0  # a zero column: scale 1 there
        if trial % 7 == 0:
            P[:, 4] = P[:, 0]  # rank deficient
        T, rank = margin_coordinates(P)
        T2, rank2 = margin_coordinates_from(P, np.abs(P).max(axis=0))
        assert rank == rank2 and np.array_equal(T, T2)
    Z = np.zeros((3, 4))
    assert margin_coordinates_from(Z, np.abs(Z).max(axis=0))[1] == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_facets_of_non_finite_points_raise_instead_of_reading_as_no_facets(bad):
    """No facets would read as "not FC": a hull of non-finite points is no answer, a SolverError."""
    P = np.random.default_rng(2).normal(size=(9, 4))
    assert hull_module.compute_facets(P).n_facets > 0
    P[3, 1] = bad
    with pytest.raises(SolverError, match="non-finite"):
        hull_module.compute_facets(P)


@pytest.mark.parametrize("name", ["paper_ex1", "paper_ex3", "paper_ex4", "palm_two_fingers", "four_bar", "slider",
                                  "frictionless_pair", "rigid_box"])
@pytest.mark.parametrize("basis", ["auto", "relative"])
def test_link_tables_equal_the_per_link_arrays(name, basis):
    """All links at once on a new object (or per link where it falls back): the per-link functions' numbers."""
    fresh, plain = load_object(name), load_object(name)
    b_fresh, b_plain = as_basis(basis, fresh), as_basis(basis, plain)
    links = list(range(fresh.n_links))[::-1] if fresh.n_links > 2 else list(range(fresh.n_links))
    for mu in (None, 0.0, 1e6):
        maps, prims, stacked = link_tables(fresh, links, b_fresh, mu)
        for j, i in enumerate(links):
            want_maps = wrench_maps(plain, i, plain.links[i].points, plain.links[i].normals, b_plain)
            want_prims = primitive_wrenches(want_maps, plain.friction if mu is None else mu)
            assert maps[j].tobytes() == want_maps.tobytes() and maps[j].strides == want_maps.strides
            assert prims[j].tobytes() == want_prims.tobytes() and prims[j].strides == want_prims.strides
            assert maps[j] is link_wrench_maps(fresh, i, b_fresh)  # stored where the per-link functions look
            assert prims[j] is link_primitive_wrenches(fresh, i, b_fresh, mu)
            assert not maps[j].flags.writeable and not prims[j].flags.writeable
            if stacked is not None:
                assert np.shares_memory(prims[j], stacked)
        if name in ("paper_ex3", "palm_two_fingers") and mu is None:
            assert stacked is not None  # a new object's links computed together
        if mu is not None:
            assert stacked is None  # the maps were cached by then: read per link


@pytest.mark.parametrize("d", range(1, 11))
def test_candidate_distances_equal_the_row_norms(d):
    """Bit for bit: the (d, n) layout up to SEQUENTIAL_SUM_MAX coordinates relies on numpy adding a row's squares
    left to right, as it adds the rows of the transposed array (a numpy that sums short rows otherwise fails here)."""
    rng = np.random.default_rng(d)
    M, k, n = 300, 5, 400
    sums = rng.normal(size=(M, d)) * 10.0 ** rng.uniform(-6, 6, size=(M, d))
    P = rng.normal(size=d)
    rows = rng.integers(0, M, size=n)
    cur_rows = rng.integers(0, M, size=k)
    cc = np.sort(rng.integers(0, k, size=n))
    newP = P + (sums[rows] - sums[cur_rows[cc]]) / (2 * k)
    want = np.sqrt(np.add.reduce(newP * newP, axis=1))
    got = _candidate_distances(P, sums, np.ascontiguousarray(sums.T), rows, cur_rows, cc, k)
    assert got.tobytes() == want.tobytes()
    assert np.allclose(got, np.linalg.norm(newP, axis=1), rtol=1e-14)
    if d <= SEQUENTIAL_SUM_MAX:
        X = newP * newP
        seq = X[:, 0].copy()
        for j in range(1, d):
            seq = seq + X[:, j]
        assert seq.tobytes() == np.add.reduce(X, axis=1).tobytes()
