"""Conic Q (incremental inner polytope, LP-certified) against hull Q, where hull Q works.

Serial chains of 1–10 links with FC grasps from the search, and 48 contacts
on chains of 1, 2 and 4 links: conic Q equals hull Q to 1e-9 relative, its
bounds bracket it, the attaining plane supports every primitive, and the
number of support queries stays below the number of primitives (each query
adds a new one).  Conic facets equal hull facets (same planes).
"""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt.backends import conic, hull
from icr_opt.polytope import IncrementalHull, grow_hull, initial_simplex
from icr_opt.search import find_fc_grasp
from icr_opt.tolerance import wrench_scale
from icr_opt.wrench import contact_set

try:
    from strategies import build_object, default_counts
except ImportError:  # pragma: no cover - when run from the repository root as a package
    from tests.strategies import build_object, default_counts


def _assert_same_quality(cs):
    qh = hull.quality(cs)
    qc = conic.quality(cs)
    assert qh.force_closure and qc.force_closure
    assert abs(qc.quality - qh.quality) <= 1e-9 * qh.quality
    assert qc.lower <= qc.quality <= qc.upper
    assert qc.upper - qc.lower <= 1e-9 * qh.quality
    assert np.max(cs.points @ qc.normal) <= qc.upper * (1 + 1e-12)
    assert 1 <= qc.iterations <= cs.points.shape[0]
    return qh, qc


@pytest.mark.parametrize("n_links", range(1, 11))
def test_conic_quality_equals_hull_on_chains(n_links):
    obj = build_object(["ellipse"] * n_links, 0.5, 10 + n_links, 48)
    res = find_fc_grasp(obj, contacts_per_link=default_counts(n_links), seed=2)
    cs = contact_set(obj, res.grasp.pairs())
    _assert_same_quality(cs)
    if n_links <= 8:  # the full facet list: at 9–10 links only slower, not different
        fh, fc = hull.facets(cs), conic.facets(cs)
        assert fc.n_facets == fh.n_facets
        assert np.array_equal(fc.vertices, fh.vertices)
        assert abs(fc.offsets.min() - fh.offsets.min()) <= 1e-9 * fh.offsets.min()


@pytest.mark.parametrize("n_links", [1, 2, 4])
def test_conic_quality_with_48_contacts(n_links):
    obj = build_object(["ellipse"] * n_links, 0.5, 3, 60)
    rng = np.random.default_rng(n_links)
    counts = np.full(n_links, 48 // n_links)
    links = np.repeat(np.arange(n_links), counts)
    checked = 0
    for _ in range(6):
        cs = contact_set(obj, list(zip(links.tolist(), rng.integers(0, 60, size=48).tolist())))
        if not hull.force_closure(cs).force_closure:
            continue
        _assert_same_quality(cs)
        checked += 1
    assert checked >= 3


def test_incremental_hull_matches_qhull_on_random_and_integer_points():
    """Facets of the beneath-beyond hull = Qhull's (distinct planes), including coplanar/duplicate points."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(8)
    for d, n in [(2, 15), (3, 30), (5, 30), (7, 25)]:
        for integer in (False, True):
            X = rng.integers(-2, 3, size=(n, d)).astype(float) if integer else rng.normal(size=(n, d))
            H = grow_hull(X, 1e-12, 1e-9)
            H.check(1e-9)
            ref = ConvexHull(X)
            inc = np.abs(ref.equations[:, :d] @ X.T + ref.equations[:, -1:]) <= 1e-9
            mine = np.abs(H.normals @ X.T - H.offsets[:, None]) <= 1e-9
            assert {r.tobytes() for r in np.packbits(mine, axis=1)} == {r.tobytes() for r in np.packbits(inc, axis=1)}
            assert np.isclose(H.offsets.min(), np.min(-ref.equations[:, -1]), rtol=1e-12)
            assert np.array_equal(H.vertices(), np.sort(ref.vertices))


def test_initial_simplex_refuses_flat_points():
    rng = np.random.default_rng(1)
    flat = np.c_[rng.normal(size=(10, 3)), np.zeros(10)]
    assert initial_simplex(flat, 1e-9) is None
    X = rng.normal(size=(10, 4))
    start = initial_simplex(X, 1e-9)
    assert start.shape == (5,) and np.linalg.matrix_rank(X[start[1:]] - X[start[0]]) == 4
    H = IncrementalHull(X, start, 1e-12)
    assert H.n_facets == 5
    H.check(1e-12)


def test_hull_check_refuses_an_open_or_violated_boundary():
    """The certificate behind conic Q's lower bound: a missing facet or a point beyond one is a HullError."""
    import copy

    from icr_opt.polytope import HullError

    rng = np.random.default_rng(4)
    for d in (2, 3, 5):
        X = rng.normal(size=(25, d))
        H = grow_hull(X, 1e-12, 1e-9)
        H.check(1e-12)
        open_ = copy.copy(H)
        open_.simplices, open_.normals, open_.offsets = H.simplices[1:], H.normals[1:], H.offsets[1:]
        with pytest.raises(HullError, match="exactly two facets"):
            open_.check(1e-12)
        moved = copy.copy(H)
        moved.offsets = H.offsets - np.eye(1, H.n_facets)[0]   # facet 0 moved inward: its vertices lie beyond it
        with pytest.raises(HullError, match="beyond"):
            moved.check(1e-12)


def _greedy_simplex(X, rtol):
    """The rule of initial_simplex, naively: farthest from the centroid, then farthest from the affine hull so far."""
    dist = np.linalg.norm(X - X.mean(axis=0), axis=1)
    first = int(np.argmax(dist))
    chosen = [first]
    V = X - X[first]
    for step in range(X.shape[1]):
        res = V
        if step:
            E = V[chosen[1:]].T                                   # (d, step): the chosen edges
            res = V - (E @ np.linalg.lstsq(E, V.T, rcond=None)[0]).T
        r = np.linalg.norm(res, axis=1)
        j = int(np.argmax(r))
        if not r[j] > rtol * dist.max():
            return None
        chosen.append(j)
    return np.array(chosen)


def test_initial_simplex_is_the_greedy_choice():
    """Pivoted QR picks what the greedy rule picks: random points, duplicated points (the first copy), flat ones."""
    rng = np.random.default_rng(21)
    for d in (2, 3, 5, 8, 12):
        for trial in range(20):
            X = rng.normal(size=(2 * d + 3, d)) * rng.uniform(1e-6, 1e6)
            if trial % 2:  # exact duplicates, shuffled: the greedy argmax takes the first of equal points
                X = np.concatenate([X, X[rng.integers(0, X.shape[0], size=d)]])[rng.permutation(X.shape[0] + d)]
            start = initial_simplex(X, 1e-9)
            ref = _greedy_simplex(X, 1e-9)
            first_copy = np.argmax(np.all(X[ref][:, None] == X[None], axis=2), axis=1)   # ties by rounding apart
            assert np.array_equal(start, first_copy)
        flat = rng.normal(size=(2 * d + 3, d))
        flat[:, -1] = 0.3 * flat[:, 0] - 2.0   # an affine hyperplane
        assert initial_simplex(flat, 1e-9) is None and _greedy_simplex(flat, 1e-9) is None


def test_quality_bounds_when_capped():
    """With max_iter below what is needed, the answer is the proven lower bound and the gap shows."""
    obj = build_object(["ellipse"] * 6, 0.5, 4, 48)
    cs = contact_set(obj, find_fc_grasp(obj, contacts_per_link=default_counts(6), seed=0).grasp.pairs())
    full = conic.quality(cs)
    capped = conic.quality(cs, max_iter=1)
    assert capped.iterations == 1
    assert capped.lower <= full.quality <= capped.upper
    assert capped.quality == capped.lower
    assert wrench_scale(cs.points) > 0


def _support_by_hand(cs, u: np.ndarray) -> np.ndarray:
    """Each contact's largest ``u · w`` over its cone (unit normal force), from the force maps alone: the
    better primitive on a contour, ``u · G n + μ ‖(u · G t₁, u · G t₂)‖`` on a surface's circular cone."""
    out = []
    for Gc, m in zip(cs.G, cs.mu):
        n_part, t_part = u @ Gc[:, 0], u @ Gc[:, 1:]
        out.append(n_part + m * float(np.sqrt(np.sum(t_part ** 2))))
    return np.array(out)


@pytest.mark.parametrize("dim, cases, apart, enough", [
    # apart(cs, u, h): the grasp's largest and smallest support along u are told apart (2D: of the primitives,
    # 3D: of the contacts' cones); enough: how many such grasps are needed, given how many were seen
    (2, (("paper_ex1", None, 15), ("paper_ex2", None, 15), ("rigid_box", None, 15)),
     lambda cs, u, h: np.ptp(cs.points @ u) > 1e-3 * wrench_scale(cs.points), lambda seen: 0.9 * seen),
    (3, (("can_3d", [2], 5), ("box_3d", [4], 20), ("drawer_3d", [2, 2], 20)),
     lambda cs, u, h: np.ptp(h) > 1e-6, lambda seen: 5),
], ids=["2d", "3d"])
def test_conic_quality_of_a_not_fc_grasp_reports_the_largest_support_of_its_direction(dim, cases, apart, enough):
    """A not-FC grasp: Q = 0 and the reported hyperplane is the FC test's separating direction u with
    ``offset`` the largest support of a contact's cone along u (every wrench of every cone below it,
    QualityResult's contract; in 3D the exact circular cones, which contain the pyramids), ``upper =
    max(offset, 0)``.  Through the backend protocol, for both kinds of object."""
    import icr_opt
    from icr_opt.contacts import grasp_contacts

    if dim == 3:
        pytest.importorskip("trimesh")
    be = icr_opt.get_backend("conic")
    rng = np.random.default_rng(7)
    seen, spread = 0, 0
    for name, counts, n in cases:
        obj = icr_opt.load_object(name)
        counts = icr_opt.search.default_contacts_per_link(obj) if counts is None else counts
        links = np.repeat(np.arange(obj.n_links), counts)
        for _ in range(n):
            pairs = [(int(a), int(rng.integers(obj.links[a].size))) for a in links]
            cs, _ = grasp_contacts(obj, pairs)
            fc = be.force_closure(cs)
            if fc.force_closure:
                continue
            qr = be.quality(cs, fc=fc)
            assert not qr.force_closure and qr.quality == 0.0 == qr.lower
            np.testing.assert_array_equal(qr.normal, fc.direction)
            h = _support_by_hand(cs, qr.normal)
            assert qr.offset == pytest.approx(float(h.max()), rel=1e-9, abs=1e-12)
            assert qr.upper == max(qr.offset, 0.0)
            assert np.max(cs.points @ qr.normal) <= qr.offset + 1e-12  # the primitives lie below too
            seen += 1
            spread += bool(apart(cs, qr.normal, h))
    assert seen >= 15 and spread >= enough(seen)  # the contacts' supports differ: max and min are told apart
