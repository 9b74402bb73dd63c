"""Unit tests of the conic backend (LP / SOCP through cvxpy + Clarabel, no Qhull).

scipy's ConvexHull is the independent reference here (only in the tests):
its equations are ``[a, b]`` with ``a·x + b ≤ 0`` inside and ``|a| = 1``, so
the signed distance of the origin to the nearest facet is ``min(-b)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

from icr_opt.backends import conic
from icr_opt.backends.conic import problems, solver
from icr_opt.certificates import check_fc_certificate
from icr_opt.errors import InputError, SolverError
from icr_opt.tolerance import DEFAULT, Tolerances, wrench_scale
from icr_opt.wrench import ContactSet

CONES = ("polyhedral", "circular")


# --------------------------------------------------------------------------- references

def hull_reference(points):
    """``(fc, margin, Q)`` from Qhull: margin = min(-b) / scale, Q = min(-b) (0 if not FC)."""
    X = np.asarray(points, dtype=float)
    n, d = X.shape
    scale = wrench_scale(X)
    if n < d + 1 or np.linalg.matrix_rank(X - X.mean(axis=0), tol=1e-9 * scale) < d:
        return False, None, 0.0
    try:
        hull = ConvexHull(X)
    except QhullError:
        return False, None, 0.0
    dist = float(np.min(-hull.equations[:, -1]))
    margin = dist / scale
    fc = margin > DEFAULT.margin
    return fc, margin, (dist if fc else 0.0)


def distinct_planes(eq, digits=9):
    _, idx = np.unique(np.round(eq, digits), axis=0, return_index=True)
    return eq[np.sort(idx)]


def random_sets(rng, d, k, n, mu_range=(0.2, 1.0)):
    return [ContactSet.from_arrays(rng.normal(size=(k, d, 2)), rng.uniform(*mu_range, size=k)) for _ in range(n)]


def fc_sets(rng, d, k, n):
    out = []
    while len(out) < n:
        cs = ContactSet.from_arrays(rng.normal(size=(k, d, 2)), rng.uniform(0.3, 1.0, size=k))
        fc, margin, _ = hull_reference(cs.points)
        if fc and margin > 1e-4:
            out.append(cs)
    return out


def cross_polytope_set(d, shift=0.0):
    """Contacts whose two primitives coincide at ±e_j (+ shift·e_0): Q = 1/√d when shift = 0."""
    v = np.vstack([np.eye(d), -np.eye(d)])
    v[:, 0] += shift
    G = np.zeros((2 * d, d, 2))
    G[:, :, 0] = v
    return ContactSet.from_arrays(G, 0.5)


def assert_certificate(cs, res):
    X = cs.points
    if res.force_closure:
        assert res.multipliers is not None and res.multipliers.shape == (X.shape[0],)
        chk = conic.check_fc_certificate(X, res.multipliers)
        assert chk["residual"] < 1e-7
        assert chk["min_multiplier"] > 0
        assert chk["sum"] == pytest.approx(1.0, abs=1e-7)
    else:
        assert res.direction is not None and res.direction.shape == (X.shape[1],)
        assert np.linalg.norm(res.direction) == pytest.approx(1.0)
        assert conic.check_separating_direction(X, res.direction)["max_dot"] <= 1e-7


# --------------------------------------------------------------------------- force closure

@pytest.mark.parametrize("d,k", [(3, 2), (3, 3), (4, 3), (4, 5), (5, 4), (6, 6), (6, 9)])
def test_force_closure_matches_hull(d, k):
    rng = np.random.default_rng(100 * d + k)
    band = DEFAULT.margin_band
    n_fc = n_not = 0
    for cs in random_sets(rng, d, k, 25):
        ref_fc, ref_margin, _ = hull_reference(cs.points)
        res = {cone: conic.force_closure(cs, cone=cone) for cone in CONES}
        for cone, r in res.items():
            assert r.backend == "conic" and r.dim == d
            assert_certificate(cs, r)
            assert set(r.timings) >= {"build", "solve", "total"}
            undecided = abs(r.margin) <= band or (ref_margin is not None and abs(ref_margin) <= band)
            if not undecided:
                assert r.force_closure == ref_fc, (cone, r.margin, ref_margin)
        # both cone models solve the same problem in 2D
        assert res["polyhedral"].force_closure == res["circular"].force_closure
        if np.isfinite(res["polyhedral"].margin):
            assert res["circular"].margin == pytest.approx(res["polyhedral"].margin, abs=1e-7)
        else:
            assert res["circular"].margin == -np.inf
        n_fc += ref_fc
        n_not += not ref_fc
    if k >= d:  # the random draws give both kinds of grasp
        assert n_not > 0
    if 2 * k >= d + 3:
        assert n_fc > 0


@pytest.mark.parametrize("cone", CONES)
def test_clearly_inside_and_outside(cone):
    for d in (3, 4, 6):
        inside = conic.force_closure(cross_polytope_set(d), cone=cone)
        assert inside.force_closure and inside.rank == d and inside.margin > 0.01
        assert_certificate(cross_polytope_set(d), inside)
        outside = cross_polytope_set(d, shift=5.0)
        res = conic.force_closure(outside, cone=cone)
        assert not res.force_closure and res.margin < -0.01
        assert_certificate(outside, res)
        # every primitive has a positive first coordinate: the certificate is strict
        assert conic.check_separating_direction(outside.points, res.direction)["max_dot"] < -1e-3


@pytest.mark.parametrize("cone", CONES)
def test_rank_deficient(cone):
    rng = np.random.default_rng(7)
    # d = 4 but no torque: primitives span only the force plane
    G = rng.normal(size=(6, 4, 2))
    G[:, 2:, :] = 0.0
    cs = ContactSet.from_arrays(G, 0.6)
    r = conic.force_closure(cs, cone=cone)
    assert r.rank == 2 and not r.force_closure and not r.undecided
    assert_certificate(cs, r)
    assert conic.quality(cs, cone=cone).quality == 0.0
    # too few contacts: 2k < d + 1
    for k, d in [(1, 3), (2, 5), (1, 6)]:
        cs = ContactSet.from_arrays(rng.normal(size=(k, d, 2)), 0.5)
        r = conic.force_closure(cs, cone=cone)
        assert not r.force_closure and r.rank <= 2 * k
        assert_certificate(cs, r)
    # no contact at all
    r = conic.force_closure(ContactSet.from_arrays(np.zeros((0, 3, 2)), 0.5), cone=cone)
    assert not r.force_closure and r.rank == 0 and r.direction.shape == (3,)


@pytest.mark.parametrize("cone", CONES)
def test_coincident_contacts_and_zero_friction(cone):
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(30):
        G = rng.normal(size=(3, 4, 2))
        G = np.concatenate([G, G, rng.normal(size=(1, 4, 2))])  # contacts 0-2 doubled
        mu = rng.choice([0.0, 0.7])
        cs = ContactSet.from_arrays(G, mu)
        ref_fc, ref_margin, ref_q = hull_reference(cs.points)
        r = conic.force_closure(cs, cone=cone)
        assert_certificate(cs, r)
        if ref_margin is None or abs(ref_margin) > DEFAULT.margin_band:
            assert r.force_closure == ref_fc
        if ref_fc:
            q = conic.quality(cs, cone=cone)
            assert q.quality == pytest.approx(ref_q, rel=1e-6)
            checked += 1
    assert checked > 0


def test_dual_sign_convention():
    """The FC LP's dual y of ``W λ = 0`` satisfies w_i·y ≥ -t*, so u = -y separates (cvxpy and Clarabel alike)."""
    cs = cross_polytope_set(4, shift=3.0)
    X = cs.points / wrench_scale(cs.points)
    prob, var, cons = problems.fc_polyhedral_cvxpy(X.T)
    prob.solve(solver="CLARABEL")
    t = float(var["t"].value)
    y = cons["eq"].dual_value
    assert t < 0
    assert np.all(X @ y >= -t - 1e-7)
    assert np.max(X @ -y) <= 1e-9
    sol = solver.solve(problems.fc_polyhedral(X.T), DEFAULT)
    assert float(sol.values["t"]) == pytest.approx(t, abs=1e-9)
    assert np.allclose(sol.duals["eq"], y, atol=1e-7)


def test_check_functions_by_hand():
    pts = np.array([[1.0, 0.0], [-1.0, 1.0], [-1.0, -1.0]])
    chk = conic.check_fc_certificate(pts, np.array([0.5, 0.25, 0.25]))
    assert chk["residual"] == pytest.approx(0.0, abs=1e-15)
    assert chk["min_multiplier"] == 0.25 and chk["sum"] == 1.0
    bad = conic.check_fc_certificate(pts, np.array([1.0, 0.0, 0.0]))
    assert bad["residual"] == pytest.approx(1.0 / math.sqrt(2))
    assert conic.check_separating_direction(pts + [3.0, 0.0], np.array([-1.0, 0.0]))["max_dot"] < 0
    assert conic.check_separating_direction(pts, np.array([-1.0, 0.0]))["max_dot"] > 0
    with pytest.raises(InputError):
        conic.check_fc_certificate(pts, np.ones(2))


# --------------------------------------------------------------------------- quality

@pytest.mark.parametrize("d,k", [(3, 3), (4, 4), (5, 5), (6, 6), (6, 10)])
def test_quality_matches_hull(d, k):
    rng = np.random.default_rng(1000 + 10 * d + k)
    for cs in fc_sets(rng, d, k, 6):
        _, _, ref_q = hull_reference(cs.points)
        X = cs.points
        results = {cone: conic.quality(cs, cone=cone) for cone in CONES}
        for q in results.values():
            assert q.force_closure and q.backend == "conic"
            assert q.quality == pytest.approx(ref_q, rel=1e-6)
            assert abs(q.quality - ref_q) <= 1e-9 * max(ref_q, wrench_scale(X))
            assert q.lower <= q.quality <= q.upper
            assert q.upper - q.lower <= 1e-8 * wrench_scale(X)
            assert q.offset == q.upper
            assert np.linalg.norm(q.normal) == pytest.approx(1.0)
            assert np.max(X @ q.normal) <= q.upper + 1e-12 * wrench_scale(X)
            assert q.iterations >= 1
            assert set(q.timings) >= {"build", "solve", "total"}
        assert results["circular"].quality == pytest.approx(results["polyhedral"].quality, rel=1e-9)


@pytest.mark.parametrize("cone", CONES)
def test_quality_known_value_and_not_fc(cone):
    for d in (3, 5):
        q = conic.quality(cross_polytope_set(d), cone=cone)
        assert q.quality == pytest.approx(1 / math.sqrt(d), rel=1e-9)
    q = conic.quality(cross_polytope_set(4, shift=2.0), cone=cone)
    assert (q.quality, q.lower, q.upper, q.force_closure, q.iterations) == (0.0, 0.0, 0.0, False, 0)


def test_quality_scale_invariant():
    rng = np.random.default_rng(5)
    cs = fc_sets(rng, 5, 5, 1)[0]
    q1 = conic.quality(cs).quality
    q2 = conic.quality(ContactSet.from_arrays(cs.G * 1e3, cs.mu)).quality
    assert q2 == pytest.approx(1e3 * q1, rel=1e-9)


def test_degenerate_integer_grasps_match_hull():
    """Integer force maps: many coplanar primitives, duplicates, μ = 0, rank deficiency."""
    rng = np.random.default_rng(31)
    n_q = 0
    for _ in range(60):
        d, k = int(rng.integers(3, 7)), int(rng.integers(2, 8))
        cs = ContactSet.from_arrays(rng.integers(-2, 3, size=(k, d, 2)).astype(float), rng.choice([0.0, 0.5, 1.0]))
        ref_fc, ref_margin, ref_q = hull_reference(cs.points)
        for cone in CONES:
            r = conic.force_closure(cs, cone=cone)
            assert_certificate(cs, r)
            if ref_margin is None or abs(ref_margin) > DEFAULT.margin_band:
                assert r.force_closure == ref_fc
            if r.force_closure:
                q = conic.quality(cs, cone=cone)
                assert abs(q.quality - ref_q) <= 1e-9 * max(ref_q, 1.0)
                n_q += 1
    assert n_q > 10


# --------------------------------------------------------------------------- facets

@pytest.mark.parametrize("d,n", [(3, 25), (4, 20), (5, 16), (6, 14)])
def test_enumerate_facets_matches_qhull(d, n):
    rng = np.random.default_rng(d * 31 + n)
    for trial in range(3):
        X = rng.normal(size=(n, d)) * rng.uniform(0.1, 10.0)
        if trial == 2:
            X = np.vstack([X, X[:3]])  # exact duplicates: only the first copy is a vertex
        f = conic.enumerate_facets(X)
        hull = ConvexHull(X)
        ref = distinct_planes(hull.equations)
        mine = np.hstack([f.normals, -f.offsets[:, None]])
        assert f.n_facets == ref.shape[0]
        scale = wrench_scale(X)
        dist = np.abs(mine[:, None, :] - ref[None, :, :]) / np.r_[np.ones(d), scale]
        assert np.all(dist.max(axis=2).min(axis=1) < 1e-9)
        assert np.all(dist.max(axis=2).min(axis=0) < 1e-9)
        ref_vertices = np.unique(hull.vertices)
        if trial == 2:  # Qhull may report either copy; the first copy is the one to keep
            ref_vertices = np.unique(np.where(ref_vertices >= n, ref_vertices - n, ref_vertices))
        assert np.array_equal(f.vertices, ref_vertices)
        # incidence: every facet has ≥ d points on it, the hull contains every point
        assert f.incidence.shape == (f.n_facets, X.shape[0])
        assert np.all(f.incidence.sum(axis=1) >= d)
        assert np.all(X @ f.normals.T <= f.offsets + 1e-9 * scale)
        assert np.allclose(np.linalg.norm(f.normals, axis=1), 1.0)


def test_enumerate_facets_integer_points():
    """Exactly coplanar points: Qhull's triangulated facets merge into one plane each."""
    rng = np.random.default_rng(17)
    for d in (3, 4, 5):
        for _ in range(4):
            X = rng.integers(-2, 3, size=(12, d)).astype(float)
            try:
                hull = ConvexHull(X)
            except QhullError:
                continue
            f = conic.enumerate_facets(X)
            ref = distinct_planes(hull.equations)
            mine = np.hstack([f.normals, -f.offsets[:, None]])
            assert f.n_facets == ref.shape[0]
            dist = np.abs(mine[:, None, :] - ref[None, :, :]).max(axis=2)
            assert np.all(dist.min(axis=1) < 1e-9) and np.all(dist.min(axis=0) < 1e-9)
            first = {tuple(p): i for i, p in reversed(list(enumerate(X)))}
            ref_vertices = sorted({first[tuple(X[v])] for v in hull.vertices})
            assert f.vertices.tolist() == ref_vertices


def test_enumerate_facets_degenerate_and_guard():
    rng = np.random.default_rng(3)
    for X in (rng.normal(size=(3, 3)),                          # N < d + 1
              np.c_[rng.normal(size=(10, 2)), np.zeros(10)],    # flat in R^3
              np.zeros((0, 4))):
        f = conic.enumerate_facets(X)
        d = X.shape[1]
        assert f.normals.shape == (0, d) and f.offsets.shape == (0,)
        assert f.incidence.shape == (0, X.shape[0]) and f.vertices.shape == (0,)
    # a cube with a point in the middle of each face: 6 merged facets, 8 vertices
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    centres = np.vstack([np.eye(3), -np.eye(3)])
    f = conic.enumerate_facets(np.vstack([cube, centres]))
    assert f.n_facets == 6 and np.array_equal(f.vertices, np.arange(8))
    assert np.all(f.incidence.sum(axis=1) == 5)
    assert np.allclose(np.sort(f.offsets), 1.0)
    with pytest.raises(InputError):
        conic.enumerate_facets(rng.normal(size=(200, 6)))
    # facets(cs) is enumerate_facets of the primitives
    cs = cross_polytope_set(3)
    f = conic.facets(cs)
    assert f.n_facets == 8 and np.allclose(f.offsets, 1 / math.sqrt(3))


# --------------------------------------------------------------------------- cone rule margins

def _hull_zones(cs):
    """Zones of every hull vertex: normals of the facets incident to it (docs/concepts.md)."""
    hull = ConvexHull(cs.points)
    eq = distinct_planes(hull.equations)
    zones = []
    for v in np.unique(hull.vertices):
        on = np.abs(eq[:, :-1] @ cs.points[v] + eq[:, -1]) <= 1e-9
        zones.append(eq[on, :-1])
    return zones, float(np.min(-eq[:, -1]))


def _grid_margins(G, mu, zones, threshold, n=4001):
    lam = np.linspace(0.0, 1.0, n)
    mu = np.broadcast_to(mu, G.shape[:1])
    wl = G[:, :, 0] + mu[:, None] * G[:, :, 1]
    wr = G[:, :, 0] - mu[:, None] * G[:, :, 1]
    out = np.zeros((G.shape[0], len(zones)))
    for z, A in enumerate(zones):
        w = lam[None, :, None] * wl[:, None, :] + (1 - lam)[None, :, None] * wr[:, None, :]
        out[:, z] = np.minimum(0.0, np.max(np.min(w @ A.T, axis=2), axis=1) - threshold)
    return out


@pytest.mark.parametrize("cone", CONES)
def test_cone_margins_lp_matches_closed_form_random_zones(cone):
    rng = np.random.default_rng(21)
    d, m = 4, 300
    G = rng.normal(size=(m, d, 2))
    mu = rng.uniform(0.0, 1.0, size=m)
    zones = []
    for r in (1, 2, 3, 5, 0):
        A = rng.normal(size=(r, d))
        zones.append(A / np.linalg.norm(A, axis=1, keepdims=True))
    threshold = 0.4
    lp = conic.cone_zone_margins(G, mu, zones, threshold, cone=cone, chunk=128)
    cf = conic.cone_zone_margins_closed_form(G, mu, zones, threshold, cone=cone)
    assert lp.shape == cf.shape == (m, len(zones))
    assert np.all(lp <= 0) and np.all(cf <= 0)
    assert np.max(np.abs(lp - cf)) < 1e-6
    scale = wrench_scale(np.concatenate([G[:, :, 0] + mu[:, None] * G[:, :, 1],
                                         G[:, :, 0] - mu[:, None] * G[:, :, 1]]))
    hit_lp = lp >= -conic.hit_slack(scale)
    hit_cf = cf >= -conic.hit_slack(scale, exact=True)
    assert np.array_equal(hit_lp, hit_cf)
    assert 0.05 < hit_cf[:, :4].mean() < 0.95      # both outcomes occur
    assert np.all(cf[:, 4] == 0)                     # empty zone: always hit
    # the closed form is the exact maximum: a fine grid never beats it, and gets close
    grid = _grid_margins(G[:60], mu[:60], zones[:4], threshold)
    assert np.all(grid <= cf[:60, :4] + 1e-12)
    assert np.max(cf[:60, :4] - grid) < 2e-3


@pytest.mark.parametrize("cone", CONES)
def test_cone_margins_hull_zones(cone):
    rng = np.random.default_rng(8)
    for cs in fc_sets(rng, 5, 5, 2):
        zones, Q = _hull_zones(cs)
        q = 0.5 * Q
        cand = np.concatenate([cs.G, rng.normal(size=(200, 5, 2))])
        mu = np.concatenate([cs.mu, np.full(200, 0.5)])
        lp = conic.cone_zone_margins(cand, mu, zones, q, cone=cone)
        cf = conic.cone_zone_margins_closed_form(cand, mu, zones, q)
        assert np.max(np.abs(lp - cf)) < 1e-6
        scale = wrench_scale(cs.points)
        assert np.array_equal(lp >= -conic.hit_slack(scale), cf >= -conic.hit_slack(scale, exact=True))
        # each vertex lies in its own zone (a_k·v = h_k ≥ Q > q): its contact hits it
        hull = ConvexHull(cs.points)
        for z, v in enumerate(np.unique(hull.vertices)):
            assert cf[v // 2, z] == 0.0 and lp[v // 2, z] >= -conic.hit_slack(scale)


@pytest.mark.parametrize("cone", CONES)
def test_cone_margins_presolve_is_exact(cone):
    rng = np.random.default_rng(33)
    d, m = 5, 120
    G = rng.normal(size=(m, d, 2))
    zones = [A / np.linalg.norm(A, axis=1, keepdims=True) for A in (rng.normal(size=(r, d)) for r in (2, 9, 17))]
    ref = conic.cone_zone_margins_closed_form(G, 0.6, zones, 0.3, presolve=False)
    assert np.allclose(conic.cone_zone_margins_closed_form(G, 0.6, zones, 0.3), ref, rtol=0, atol=1e-12)
    for presolve in (True, False):
        lp = conic.cone_zone_margins(G, 0.6, zones, 0.3, cone=cone, presolve=presolve)
        assert np.max(np.abs(lp - ref)) < 1e-6


def test_cone_margins_edge_cases():
    rng = np.random.default_rng(2)
    G = rng.normal(size=(5, 3, 2))
    zones = [np.array([[1.0, 0.0, 0.0]])]
    assert conic.cone_zone_margins(G, 0.5, [], 0.1).shape == (5, 0)
    assert conic.cone_zone_margins(np.zeros((0, 3, 2)), 0.5, zones, 0.1).shape == (0, 1)
    with pytest.raises(InputError):
        conic.cone_zone_margins(G, 0.5, [np.ones((2, 4))], 0.1)
    # margin of a single row is exact: max over the edges of a·w - q
    wl = G[:, :, 0] + 0.5 * G[:, :, 1]
    wr = G[:, :, 0] - 0.5 * G[:, :, 1]
    expect = np.minimum(0.0, np.maximum(wl[:, 0], wr[:, 0]) - 0.1)
    for fn in (conic.cone_zone_margins, conic.cone_zone_margins_closed_form):
        assert np.allclose(fn(G, 0.5, zones, 0.1)[:, 0], expect, atol=1e-8)


# --------------------------------------------------------------------------- API, caching, errors

def test_invalid_cone_and_inputs():
    cs = cross_polytope_set(3)
    for fn in (conic.force_closure, conic.quality):
        with pytest.raises(InputError):
            fn(cs, cone="pyramid")
    for fn in (conic.cone_zone_margins, conic.cone_zone_margins_closed_form):
        with pytest.raises(InputError):
            fn(cs.G, 0.5, [np.eye(3)], 0.1, cone="pyramid")
    with pytest.raises(InputError):
        conic.force_closure(ContactSet(np.full((2, 3, 2), np.nan), np.ones(2)))


def test_solves_are_counted():
    rng = np.random.default_rng(4)
    sets = fc_sets(rng, 6, 6, 4)
    conic.clear_cache()
    for cone in CONES:
        res = [conic.force_closure(cs, cone=cone) for cs in sets]
        for r in res:  # the phases are reported (seconds: finite, never negative); how long they took is not tested
            assert {"build", "solve", "total"} <= set(r.timings)
            assert all(math.isfinite(v) and v >= 0 for v in r.timings.values()), r.timings
    info = conic.cache_info()
    assert info["fc_polyhedral"]["solves"] == len(sets)
    assert info["fc_circular"]["solves"] == len(sets)


def test_solver_failure_raises(monkeypatch):
    """A Clarabel status other than Solved is a SolverError carrying that status unless a proven answer exists.

    With Clarabel failing on the data and on whitened data, the numpy simplex's vertex, proven by
    certificates.margin_lower_bound, decides (its phase is in the timings); without it the error is raised."""
    from icr_opt.backends.conic import fc as fc_module

    def one_iteration(tol, updatable=False):
        st = solver.clarabel.DefaultSettings()
        st.verbose = False
        st.max_iter = 1
        st.presolve_enable = not updatable
        return st

    solver.clear_cache()  # no kept solver built with the real settings
    monkeypatch.setattr(solver, "settings", one_iteration)
    res = conic.force_closure(cross_polytope_set(3))
    assert res.force_closure and "numpy" in res.timings
    assert check_fc_certificate(cross_polytope_set(3).points, res.multipliers)["residual"] <= 1e-14
    monkeypatch.setattr(fc_module, "_numpy_verdict", lambda *a: None)
    with pytest.raises(SolverError) as err:
        conic.force_closure(cross_polytope_set(3))
    assert err.value.status == "MaxIterations"
    # the failed kept solver is dropped: the next call builds a new one (and fails the same way)
    with pytest.raises(SolverError):
        conic.force_closure(cross_polytope_set(3))
    monkeypatch.undo()
    solver.clear_cache()
    assert conic.force_closure(cross_polytope_set(3)).force_closure


def test_other_tolerances():
    tol = Tolerances(solver=1e-8)
    rng = np.random.default_rng(12)
    cs = fc_sets(rng, 4, 4, 1)[0]
    _, _, ref_q = hull_reference(cs.points)
    assert conic.quality(cs, tol=tol).quality == pytest.approx(ref_q, rel=1e-6)
