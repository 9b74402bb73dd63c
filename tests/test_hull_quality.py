"""The hull backend: facets, force closure and the quality Q (docs/concepts.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from icr_opt import analyze_grasp, link_from_ellipse, link_from_polygon, serial_object
from icr_opt.backends import hull
from icr_opt.search import find_fc_grasp
from icr_opt.wrench import ContactSet


def _cs_from_points(points) -> ContactSet:
    """A ContactSet whose primitive wrenches are exactly ``points`` (rows paired per contact, μ = 1)."""
    points = np.asarray(points, dtype=float)
    if points.shape[0] % 2:
        points = np.vstack([points, points[-1]])
    a, b = points[0::2], points[1::2]
    G = np.stack([(a + b) / 2, (a - b) / 2], axis=2)
    return ContactSet.from_arrays(G, 1.0)


# --- Nguyen's planar two-finger criterion ----------------------------------------------------------

def _nguyen_pairs(link, mu, rng, n_each, band):
    """Stratified random index pairs with Nguyen's verdict; pairs near the cone boundary are skipped."""
    P, N = link.points, link.normals
    m = P.shape[0]
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    i, j = i.ravel(), j.ravel()
    keep = i != j
    i, j = i[keep], j[keep]
    d = P[j] - P[i]
    d /= np.linalg.norm(d, axis=1)[:, None]
    ang_i = np.arccos(np.clip(np.einsum("ij,ij->i", N[i], d), -1, 1))
    ang_j = np.arccos(np.clip(np.einsum("ij,ij->i", N[j], -d), -1, 1))
    half = np.arctan(mu)
    near = (np.abs(ang_i - half) < band) | (np.abs(ang_j - half) < band)
    fc = (ang_i < half) & (ang_j < half)
    pos = np.flatnonzero(fc & ~near)
    neg = np.flatnonzero(~fc & ~near)
    pick = np.concatenate([rng.choice(pos, n_each, replace=False), rng.choice(neg, n_each, replace=False)])
    return i[pick], j[pick], fc[pick], int(near.sum())


@pytest.mark.parametrize("shape", ["ellipse", "polygon"])
def test_two_contacts_on_rigid_object_agree_with_nguyen_criterion(shape):
    rng = np.random.default_rng(7 if shape == "ellipse" else 8)
    if shape == "ellipse":
        link = link_from_ellipse((0.3, -0.2), (2.0, 1.0), angle=0.4, samples=90)
    else:
        link = link_from_polygon([(0, 0), (3, -0.5), (3.5, 1.5), (1.5, 2.5), (-0.5, 1.2)], 0.2)
    mu = 0.45
    obj = serial_object([link], [(0.3, -0.2), (1.0, 0.0)], mu)
    ii, jj, expect, n_near = _nguyen_pairs(link, mu, rng, 160, band=0.01)
    for a, b, e in zip(ii, jj, expect):
        res = analyze_grasp(obj, [(0, int(a)), (0, int(b))])
        assert res.contact_set.points.shape == (4, 3)
        assert res.force_closure == bool(e), (int(a), int(b))
        assert (res.quality > 0) == bool(e)
    print(f"{shape}: 320 pairs compared, {n_near} pairs within the boundary band not drawn")


# --- invariances -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fc_grasps(examples):
    return {name: [find_fc_grasp(obj, seed=s).grasp.pairs() for s in range(3)] for name, obj in examples.items()}


def test_quality_invariant_under_rigid_motion(examples, fc_grasps):
    for name, obj in examples.items():
        moved = obj.transformed(2.1, (-3.0, 7.5))
        for g in fc_grasps[name]:
            q = analyze_grasp(obj, g).quality
            assert q > 0
            assert analyze_grasp(moved, g).quality == pytest.approx(q, rel=1e-9, abs=1e-12)


def test_quality_invariant_under_contact_reordering(examples, fc_grasps):
    rng = np.random.default_rng(1)
    for name, obj in examples.items():
        for g in fc_grasps[name]:
            q = analyze_grasp(obj, g).quality
            for _ in range(3):
                perm = [g[p] for p in rng.permutation(len(g))]
                assert analyze_grasp(obj, perm).quality == pytest.approx(q, rel=1e-9)


def test_quality_invariant_under_contour_start_index(examples, fc_grasps):
    rng = np.random.default_rng(2)
    for name, obj in examples.items():
        shifts = [int(rng.integers(1, l.size)) for l in obj.links]
        rolled = dataclasses.replace(obj, links=tuple(l.rolled(s) for l, s in zip(obj.links, shifts)))
        for i, (l, s) in enumerate(zip(obj.links, shifts)):
            j = int(rng.integers(l.size))
            np.testing.assert_array_equal(rolled.links[i].points[(j - s) % l.size], l.points[j])
            np.testing.assert_array_equal(rolled.links[i].normals[(j - s) % l.size], l.normals[j])
        for g in fc_grasps[name]:
            q = analyze_grasp(obj, g).quality
            g2 = [(l, (j - shifts[l]) % obj.links[l].size) for l, j in g]
            assert analyze_grasp(rolled, g2).quality == pytest.approx(q, rel=1e-12)


# --- monotonicity --------------------------------------------------------------------------------

def test_quality_never_decreases_when_a_contact_is_added(examples):
    rng = np.random.default_rng(3)
    grew = 0
    for name, obj in examples.items():
        sizes = [l.size for l in obj.links]
        for s in range(8):
            g = find_fc_grasp(obj, seed=100 + s).grasp.pairs() if s % 2 else [
                (l, int(rng.integers(sizes[l]))) for l in rng.integers(0, obj.n_links, size=obj.dim)]
            q = analyze_grasp(obj, g).quality
            for _ in range(3):
                l = int(rng.integers(obj.n_links))
                g2 = g + [(l, int(rng.integers(sizes[l])))]
                q2 = analyze_grasp(obj, g2).quality
                assert q2 >= q - 1e-12 * max(1.0, q), (name, g, g2)
                grew += q2 > q + 1e-9
                g, q = g2, q2
    assert grew > 10  # the property is not vacuous


def test_quality_never_decreases_when_friction_grows(examples):
    rng = np.random.default_rng(4)
    for name, obj in examples.items():
        sizes = [l.size for l in obj.links]
        grasps = [find_fc_grasp(obj, seed=200 + s).grasp.pairs() for s in range(3)]
        grasps += [[(l, int(rng.integers(sizes[l]))) for l in rng.integers(0, obj.n_links, size=obj.dim + 1)]
                   for _ in range(3)]
        for g in grasps:
            prev = -1.0
            for mu in (0.1, 0.3, 0.5, 0.8, 1.5):
                q = analyze_grasp(obj.with_friction(mu), g).quality
                assert q >= prev - 1e-12, (name, g, mu)
                # the mu override and with_friction agree
                assert analyze_grasp(obj, g, mu=mu).quality == pytest.approx(q, rel=1e-12, abs=1e-15)
                prev = q


# --- facets and Q on point sets with known answers --------------------------------------------------

def test_quality_of_square_and_hexagon_in_the_plane():
    square = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) + [0.25, -0.1]
    # distances to the sides: 1 - 0.25, 1 - 0.1 ... the nearest is x = 1.25 - 2 = -0.75 side -> 0.75
    assert hull.quality(_cs_from_points(square)).quality == pytest.approx(0.75, abs=1e-12)
    ang = np.arange(6) * np.pi / 3 + 0.3
    hexagon = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    assert hull.quality(_cs_from_points(hexagon)).quality == pytest.approx(np.cos(np.pi / 6), abs=1e-12)


def test_cube_facets_are_merged_and_signed_outward():
    c = np.array([0.2, -0.3, 0.1])
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) + c
    F = hull.compute_facets(cube)
    assert F.n_facets == 6  # Qhull's triangles on one face are one facet
    np.testing.assert_allclose(np.linalg.norm(F.normals, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sort(F.offsets), np.sort(1 + np.concatenate([c, -c])), atol=1e-12)
    assert F.incidence.sum(axis=1).tolist() == [4] * 6
    np.testing.assert_array_equal(F.vertices, np.arange(8))
    q = hull.quality(_cs_from_points(cube))
    assert q.quality == pytest.approx(0.7, abs=1e-12) and q.force_closure
    np.testing.assert_allclose(q.normal, [0, 1, 0], atol=1e-12)  # the face y = 1 + c_y = 0.7 is the nearest


def test_random_point_sets_facet_convention_and_q_is_min_offset():
    rng = np.random.default_rng(9)
    for d in (3, 4, 5, 6):
        for trial in range(10):
            pts = rng.normal(size=(2 * d + 4, d)) + rng.normal(scale=0.3, size=d)
            F = hull.compute_facets(pts)
            assert F.n_facets > 0
            np.testing.assert_allclose(np.linalg.norm(F.normals, axis=1), 1.0, atol=1e-10)
            slack = pts @ F.normals.T - F.offsets  # (N, F), must be <= 0
            assert slack.max() <= 1e-9
            # each facet is a supporting hyperplane: at least d points lie on it
            assert F.incidence.sum(axis=1).min() >= d
            np.testing.assert_allclose(slack.max(axis=0), 0.0, atol=1e-9)
            cs = _cs_from_points(pts)
            q = hull.quality(cs)
            fc = hull.force_closure(cs)
            assert fc.force_closure == (F.offsets.min() > 0)
            if fc.force_closure:
                assert q.quality == pytest.approx(F.offsets.min(), abs=1e-12)
                # independent check: the support function in random directions is never below Q
                u = rng.normal(size=(3000, d))
                u /= np.linalg.norm(u, axis=1)[:, None]
                assert (pts @ u.T).max(axis=0).min() >= q.quality - 1e-12
            else:
                assert q.quality == 0.0
                u = fc.direction
                assert u is not None and np.linalg.norm(u) > 0.5
                assert (pts @ u).max() <= 1e-9 * np.abs(pts).max()


def test_quality_matches_independent_reference_on_real_grasps(examples, ref):
    rng = np.random.default_rng(10)
    for name, obj in examples.items():
        for s in range(4):
            g = find_fc_grasp(obj, seed=300 + s).grasp.pairs()
            if s >= 2:  # and a random neighbour, often not FC
                c = int(rng.integers(len(g)))
                g[c] = (g[c][0], int(rng.integers(obj.links[g[c][0]].size)))
            contacts = [(l, obj.links[l].points[j], obj.links[l].normals[j]) for l, j in g]
            expect = ref.quality(ref.object_primitives(obj, contacts, obj.friction))
            got = analyze_grasp(obj, g)
            assert got.quality == pytest.approx(expect, rel=1e-9, abs=1e-12)


# --- degenerate input ----------------------------------------------------------------------------

@pytest.mark.parametrize("case", ["rank_deficient", "too_few", "flat", "single_point", "coplanar_origin"])
def test_degenerate_point_sets_are_not_force_closure_and_do_not_raise(case):
    rng = np.random.default_rng(11)
    if case == "rank_deficient":  # spans only a 2-plane through the origin of R^4
        pts = rng.normal(size=(10, 2)) @ rng.normal(size=(2, 4))
    elif case == "too_few":  # 4 points in R^4 cannot contain a ball
        pts = rng.normal(size=(4, 4))
    elif case == "flat":  # full linear rank, but all on the affine plane w_2 = 1
        pts = rng.normal(size=(12, 3))
        pts[:, 2] = 1.0
    elif case == "single_point":
        pts = np.tile(rng.normal(size=3), (6, 1))
    else:  # symmetric about the origin, but inside the hyperplane w_3 = 0 of R^3
        pts = np.concatenate([rng.normal(size=(6, 2)), np.zeros((6, 1))], axis=1)
        pts = np.vstack([pts, -pts])
    cs = _cs_from_points(pts)
    fc = hull.force_closure(cs)
    q = hull.quality(cs)
    assert not fc.force_closure
    assert q.quality == 0.0 and not q.force_closure
    u = fc.direction
    assert u is not None and np.linalg.norm(u) > 0.5
    assert (cs.points @ u).max() <= 1e-9 * max(1.0, np.abs(cs.points).max())


def test_coincident_contacts_give_no_force_closure(examples):
    for name in ("rigid_box", "rigid_ellipse", "paper_ex1"):
        obj = examples[name]
        g = [(obj.n_links - 1, 7)] * (obj.dim + 2)
        res = analyze_grasp(obj, g)
        assert not res.force_closure and res.quality == 0.0
        assert res.fc.rank <= 2


def test_nearly_flat_wrench_sets_do_not_raise_and_q_stays_bounded():
    # Two antipodal contacts on a circle with mu -> tiny: primitives nearly coplanar; the hull
    # backend must answer (FC with small Q, or not FC) without raising, and Q must be >= 0.
    link = link_from_ellipse((0, 0), (1, 1), samples=40)
    for mu in (1e-3, 1e-6, 1e-9, 1e-12):
        obj = serial_object([link], [(0, 0), (1, 0)], mu)
        res = analyze_grasp(obj, [(0, 0), (0, 20)])
        assert res.quality >= 0.0
        # on the unit circle p x n = 0 and |p x t| = 1, so every primitive has |tau| = mu: Q <= mu
        assert res.quality <= mu * (1 + 1e-9)
