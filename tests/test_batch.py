"""certify_many against analyze_grasp, grasp by grasp, on both backends.

Over more than 2,000 grasps per backend — random grasps on every built-in
example (FC and not), FC grasps from the search, and degenerate ones (a
contact repeated, too few contacts, grasps of several sizes in one call) —
the batch must give the FC verdict of ``analyze_grasp`` exactly and its Q to
1e-9 relative; the certificates it returns must prove what they claim.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import icr_opt
from icr_opt import analyze_grasp, load_object
from icr_opt.batch import BatchCertification, certify_many, compare_certifications
from icr_opt.errors import InputError
from icr_opt.search import default_contacts_per_link, find_fc_grasp
from icr_opt.wrench import contact_set

#: random grasps per backend, shared among the built-in examples (plus the special ones below)
RANDOM_GRASPS = 2100


def _random_grasps(obj, n, rng):
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    sizes = np.array([link.size for link in obj.links])
    return [list(zip(links.tolist(), rng.integers(0, sizes[links]).tolist())) for _ in range(n)]


def _special_grasps(obj, rng):
    """FC grasps from the search, repeated contacts, short grasps: the paths off the batched fast path."""
    out = [find_fc_grasp(obj, seed=s).grasp.pairs() for s in range(3)]
    g = out[0]
    out.append(g[:1] + g[:1] + g[1:])          # a contact repeated
    out.append(g[:2])                            # too few contacts for FC
    out.append([g[0]] * len(g))                  # every contact the same point (rank 2)
    out.append(g + [g[-1]])                      # one more contact than the others
    return out


@pytest.fixture(scope="module")
def grasp_sets(examples):
    rng = np.random.default_rng(20261214)
    per_example = -(-RANDOM_GRASPS // len(examples))
    return {name: _random_grasps(obj, per_example, rng) + _special_grasps(obj, rng)
            for name, obj in examples.items()}


def _check_against_analyze(obj, grasps, backend, **kw):
    """Certificates on (every grasp through the backend's own path) and, for ``hull``, the default run whose
    margins of screened grasps are computed on first read (:mod:`icr_opt.batch_hull`): both equal analyze_grasp."""
    batch = certify_many(obj, grasps, backend=backend, certificates=True, **kw)
    lazy = certify_many(obj, grasps, backend=backend, **kw) if backend == "hull" else None
    assert isinstance(batch, BatchCertification) and len(batch) == len(grasps)
    for i, g in enumerate(grasps):
        ref = analyze_grasp(obj, g, backend=backend, **kw)
        if lazy is not None:
            assert lazy.force_closure[i] == ref.force_closure, (i, g)
            assert lazy.quality[i] == pytest.approx(ref.quality, rel=1e-9, abs=1e-300), (i, g)
            # margins read: rounding-level margins (|m| ~ 1e-15, the origin on the hull's boundary) to 1e-12
            assert lazy.margin[i] == pytest.approx(ref.fc.margin, rel=1e-9, abs=1e-12), (i, g)
        assert batch.force_closure[i] == ref.force_closure, (i, g)
        assert batch.quality[i] == pytest.approx(ref.quality, rel=1e-9, abs=1e-300), (i, g)
        assert batch.rank[i] == ref.fc.rank
        if np.isfinite(ref.fc.margin):
            # conic margins are LP optima: equal to solver accuracy (near 0 on degenerate grasps, up to ~1e-8)
            assert batch.margin[i] == pytest.approx(ref.fc.margin, rel=1e-8, abs=1e-12 if backend == "hull" else 1e-7)
        else:
            assert batch.margin[i] == ref.fc.margin
        _check_certificate(contact_set(obj, g, ref.basis, kw.get("mu")).points, batch.row(i))
    return batch


def _check_certificate(points, row):
    cert = row["certificate"]
    scale = np.max(np.linalg.norm(points, axis=1))
    if cert["kind"] == "multipliers":
        lam = np.asarray(cert["multipliers"])
        assert row["force_closure"]
        assert lam.min() > 0
        assert np.linalg.norm(points.T @ lam) <= 1e-7 * scale * lam.sum()
    elif cert["kind"] == "separating_direction":
        u = np.asarray(cert["direction"])
        assert not row["force_closure"]
        assert np.linalg.norm(u) == pytest.approx(1.0)
        assert np.max(points @ u) <= 1e-6 * scale


@pytest.mark.parametrize("backend", ["hull", "conic"])
def test_certify_many_equals_analyze_grasp(examples, grasp_sets, backend):
    n = 0
    n_fc = 0
    for name, obj in examples.items():
        batch = _check_against_analyze(obj, grasp_sets[name], backend)
        n += len(batch)
        n_fc += int(batch.force_closure.sum())
    assert n >= 2000
    assert n_fc >= 200  # FC and non-FC grasps both well represented


@pytest.mark.parametrize("backend", ["hull", "conic"])
def test_certify_many_other_basis_and_friction(examples, grasp_sets, backend):
    obj = examples["paper_ex2"]
    _check_against_analyze(obj, grasp_sets["paper_ex2"][:120], backend,
                           basis=icr_opt.WrenchBasis("relative", 0.05), mu=0.3)


def _without_simplex(monkeypatch):
    """Make the numpy simplex find nothing, so that every batched grasp goes through Clarabel."""
    import icr_opt.backends.conic.many as batch_conic
    import icr_opt.batch_screen as batch_screen

    real = batch_conic._simplex_bases

    def nothing(X, max_iter=None):
        basis, found = real(X, max_iter)
        return basis, np.zeros_like(found)

    monkeypatch.setattr(batch_conic, "_simplex_bases", nothing)  # the batched conic LPs
    monkeypatch.setattr(batch_screen, "_simplex_bases", nothing)  # the numpy non-FC screen


def test_conic_batch_splits_and_falls_back_on_unsolved_chunks(examples, grasp_sets, monkeypatch):
    """A chunk Clarabel does not solve cleanly is split, down to the backend's own per-grasp test."""
    import icr_opt.backends.conic.many as batch_conic

    obj = examples["paper_ex3"]
    grasps = grasp_sets["paper_ex3"][:40]
    real = batch_conic._margin_lps
    calls = []

    def flaky(X, settings):
        calls.append(X.shape[0])
        if X.shape[0] > 5:
            return "AlmostSolved", None, None, None
        return real(X, settings)

    monkeypatch.setattr(batch_conic, "_margin_lps", flaky)
    _without_simplex(monkeypatch)
    got = certify_many(obj, grasps, backend="conic", chunk=16)
    assert max(calls) == 16 and min(calls) <= 5
    for i, g in enumerate(grasps):
        ref = analyze_grasp(obj, g, backend="conic")
        assert got.force_closure[i] == ref.force_closure
        assert got.quality[i] == pytest.approx(ref.quality, rel=1e-9, abs=1e-300)


def test_conic_fc_only_leaves_quality_unset(examples, grasp_sets):
    obj = examples["paper_ex1"]
    full = certify_many(obj, grasp_sets["paper_ex1"][:60], backend="conic")
    fc_only = certify_many(obj, grasp_sets["paper_ex1"][:60], backend="conic", compute_quality=False)
    assert np.array_equal(full.force_closure, fc_only.force_closure)
    assert np.all(np.isnan(fc_only.quality))
    assert np.all(full.quality[full.force_closure] > 0)


def test_certify_many_accepts_grasp_objects_and_arrays(examples):
    obj = examples["paper_ex1"]
    g = find_fc_grasp(obj, seed=0).grasp
    as_points = icr_opt.Grasp([icr_opt.Contact(c.link, None, tuple(obj.links[c.link].points[c.index]))
                               for c in g.contacts])
    arr = np.array([g.pairs(), g.pairs()])
    a = certify_many(obj, [g, as_points])
    b = certify_many(obj, arr)
    ref = analyze_grasp(obj, g)
    assert list(a.force_closure) == list(b.force_closure) == [True, True]
    assert a.quality == pytest.approx([ref.quality] * 2, rel=1e-12)
    assert b.quality == pytest.approx([ref.quality] * 2, rel=1e-12)


@pytest.mark.parametrize("bad, field", [
    ([[(0, 0), (5, 1)]], "grasps[0].contacts[1].link"),
    ([[(0, 1)], [(1, 10_000)]], "grasps[1].contacts[0].index"),
    ([[(0, -1)]], "grasps[0].contacts[0].index"),
    ([["a", "b"]], "grasps[0]"),
])
def test_certify_many_names_the_bad_contact(examples, bad, field):
    with pytest.raises(InputError) as err:
        certify_many(examples["paper_ex1"], bad)
    assert err.value.field == field


def test_certify_many_rejects_bad_options(examples):
    obj = examples["rigid_box"]
    with pytest.raises(InputError):
        certify_many(obj, [[(0, 0)]], chunk=0)
    with pytest.raises(icr_opt.BackendNotFound):
        certify_many(obj, [[(0, 0)]], backend="qhull")
    empty = certify_many(obj, [])
    assert len(empty) == 0 and empty.rows() == []


def test_compare_certifications_agrees_on_backends_and_flags_a_difference(examples, grasp_sets):
    obj = examples["paper_ex2"]
    grasps = grasp_sets["paper_ex2"][:80]
    h = certify_many(obj, grasps, backend="hull")
    c = certify_many(obj, grasps, backend="conic")
    cmp = compare_certifications(h, c)
    assert cmp.agree.all()
    assert np.max(np.abs(cmp.quality_difference)) < 1e-9
    i = int(np.flatnonzero(h.force_closure)[0])
    q = c.quality.copy()
    q[i] *= 1.01
    skewed = BatchCertification(c.force_closure, q, c.margin, c.rank, c.scale, c.dim, "conic")
    cmp = compare_certifications(h, skewed)
    assert not cmp.quality_agree[i] and cmp.fc_agree.all()
    assert cmp.agree.sum() == len(grasps) - 1
    fc = c.force_closure.copy()
    fc[i] = False
    flipped = BatchCertification(fc, c.quality, c.margin, c.rank, c.scale, c.dim, "conic")
    assert not compare_certifications(h, flipped).fc_agree[i]



def test_certify_many_on_a_3d_object_equals_analyze_grasp():
    pytest.importorskip("trimesh")  # box_3d is a mesh primitive
    obj = icr_opt.load_object("box_3d")
    rng = np.random.default_rng(3)
    grasps = [find_fc_grasp(obj, seed=s).grasp.pairs() for s in range(2)]
    grasps += [[(0, int(i)) for i in rng.integers(0, obj.links[0].size, 4)] for _ in range(6)]
    for backend in ("hull", "conic"):
        batch = certify_many(obj, grasps, backend=backend)
        for i, g in enumerate(grasps):
            ref = analyze_grasp(obj, g, backend=backend)
            assert batch.force_closure[i] == ref.force_closure
            assert batch.quality[i] == pytest.approx(ref.quality, rel=1e-9, abs=1e-300)
        assert batch.force_closure[:2].all()


def test_compare_inscribed_allows_only_a_weaker_first_backend():
    """3D: the hull's inscribed pyramids may only be weaker than the exact cones."""
    def cert(fc, q):
        n = len(fc)
        return BatchCertification(np.array(fc), np.array(q, dtype=float), np.full(n, 0.1), np.full(n, 6),
                                  np.ones(n), 6, "x")

    hull = cert([True, False, True, True], [0.09, 0.0, 0.2, 0.1])
    exact = cert([True, True, False, True], [0.10, 0.05, 0.0, 0.1])
    cmp = compare_certifications(hull, exact, inscribed=True)
    assert cmp.agree.tolist() == [True, True, False, True]
    assert compare_certifications(hull, exact).agree.tolist() == [False, False, False, True]


@pytest.mark.parametrize("backend", ["hull", "conic"])
def test_margins_false_skips_only_grasps_proven_not_fc(examples, grasp_sets, backend):
    """The numpy separation test changes no FC verdict and no Q; its certificates separate."""
    obj = examples["paper_ex3"]
    grasps = grasp_sets["paper_ex3"]
    full = certify_many(obj, grasps, backend=backend)
    fast = certify_many(obj, grasps, backend=backend, margins=False, certificates=True)
    assert np.array_equal(full.force_closure, fast.force_closure)
    assert np.array_equal(full.quality, fast.quality) or np.allclose(full.quality, fast.quality, rtol=1e-12, atol=0)
    assert np.array_equal(full.rank, fast.rank)
    skipped = np.isnan(fast.margin)
    assert 0 < skipped.sum() < len(grasps) and not fast.force_closure[skipped].any()
    assert np.all(full.margin[skipped] <= 0)  # 0: degenerate hulls (e.g. every contact at one point)
    for i in np.flatnonzero(skipped):
        u = np.asarray(fast.certificates[i]["direction"])
        assert np.max(contact_set(obj, grasps[i]).points @ u) < 0


@pytest.mark.parametrize("simplex", [True, False], ids=["simplex", "clarabel"])
def test_conic_batch_results_do_not_depend_on_the_chunking(examples, grasp_sets, monkeypatch, simplex):
    """Margins, Q and certificates are bit for bit the same whatever the grasps batched with them.

    The numpy simplex's basis, or each batched Clarabel solution's support, names a vertex that is solved
    exactly and checked (``_basis_vertex``, ``_polish``), or the grasp goes to the backend alone; either way
    the answer depends on the grasp only.  Frictionless contacts (two equal primitives: several optimal λ)
    and the palm (the origin often exactly on the hull's boundary) exercise the degenerate cases.
    """
    if not simplex:
        _without_simplex(monkeypatch)
    rng = np.random.default_rng(4)
    for name in ("paper_ex3", "palm_two_fingers", "frictionless_pair", "rigid_box"):
        obj, grasps = examples[name], grasp_sets[name][:90]
        subset = np.sort(rng.choice(len(grasps), 25, replace=False))
        runs = [certify_many(obj, grasps, backend="conic", chunk=c, certificates=True) for c in (1, 7, 32)]
        part = certify_many(obj, [grasps[i] for i in subset], backend="conic", certificates=True)
        for other in runs[1:]:
            assert np.array_equal(runs[0].margin, other.margin, equal_nan=True), name
            assert np.array_equal(runs[0].quality, other.quality), name
            assert np.array_equal(runs[0].force_closure, other.force_closure), name
            assert runs[0].certificates == other.certificates, name
        assert np.array_equal(runs[0].margin[subset], part.margin, equal_nan=True), name
        assert [runs[0].certificates[i] for i in subset] == part.certificates, name


def test_polished_margin_is_the_exact_lp_optimum(examples, grasp_sets):
    """The polished vertex satisfies the LP's constraints exactly and its dual proves it optimal."""
    import icr_opt.backends.conic.many as batch_mod

    obj = examples["paper_ex1"]
    P = np.stack([contact_set(obj, g).points for g in grasp_sets["paper_ex1"][:40]])
    X = P / np.max(np.abs(P), axis=1, keepdims=True)
    status, t, lam, u = batch_mod._margin_lps(X, icr_opt.tolerance.DEFAULT)
    assert status == "Solved"
    ok, exact_primal, exact_dual, tp, lp, up = batch_mod._polish(X, t, lam, u)
    assert ok.sum() >= 30
    for m in np.flatnonzero(ok & exact_primal & exact_dual):
        assert np.linalg.norm(X[m].T @ lp[m]) <= 1e-12 and lp[m].sum() == pytest.approx(1.0, abs=1e-12)
        assert lp[m].min() == pytest.approx(tp[m], abs=1e-12)           # t = min λ_i: primal value
        v = 1.0 / X.shape[1] + X[m].mean(axis=0) @ up[m]
        assert np.max(X[m] @ up[m]) <= v + 1e-12                          # dual feasible ...
        assert v == pytest.approx(tp[m], abs=1e-12)                       # ... with the same value
        assert abs(tp[m] - t[m]) <= 1e-7                                  # and the solver was close


def test_conic_batch_keeps_the_backends_verdict_on_ill_conditioned_lps(examples, grasp_sets):
    """At μ = 1e6 each contact's primitives are nearly opposite: the exact LP vertex and the solver's answer
    may differ there, so such grasps are left to the backend and FC stays analyze_grasp's."""
    obj = examples["paper_ex2"]
    grasps = grasp_sets["paper_ex2"][:60]
    batch = certify_many(obj, grasps, backend="conic", mu=1e6, compute_quality=False)
    ref = [analyze_grasp(obj, g, backend="conic", mu=1e6) for g in grasps]
    assert [r.force_closure for r in ref] == batch.force_closure.tolist()
    assert 0 < batch.force_closure.sum() < len(grasps)


def test_hull_margins_of_screened_grasps_wait_until_read_and_equal_analyze_grasp(examples, grasp_sets):
    """Without certificates the hull path skips Qhull for grasps proven not FC; their margins, computed on the
    first read of ``margin``, are analyze_grasp's; FC and Q are equal before anything is read."""
    for name in ("paper_ex3", "palm_two_fingers", "rigid_box"):
        obj, grasps = examples[name], grasp_sets[name][:120]
        res = certify_many(obj, grasps)
        assert res._pending is not None and res._pending[0].size >= 20, name
        ref = [analyze_grasp(obj, g) for g in grasps]
        assert res.force_closure.tolist() == [r.force_closure for r in ref], name
        assert np.allclose(res.quality, [r.quality for r in ref], rtol=1e-9, atol=0), name
        assert not res.force_closure[res._pending[0]].any()
        assert np.allclose(res.margin, [r.fc.margin for r in ref], rtol=1e-9, atol=1e-12), name
        assert res._pending is None
        eager = certify_many(obj, grasps, certificates=True)
        assert np.allclose(res.margin, eager.margin, rtol=1e-9, atol=1e-12), name


@pytest.mark.parametrize("mu", [0.0, 1e-8, 1e-3, 10.0, 1e6])
def test_hull_margins_read_equal_analyze_grasp_at_extreme_friction(examples, grasp_sets, mu):
    """Margins read, FC and Q of the default hull run equal analyze_grasp's from μ = 0 to 10⁶ (thin hulls,
    nearly opposite primitives, frictionless contacts) on objects of 3 to 7 wrench dimensions."""
    for name in ("paper_ex1", "paper_ex4", "palm_two_fingers", "slider", "frictionless_pair"):
        obj, grasps = examples[name], grasp_sets[name][:70]
        res = certify_many(obj, grasps, mu=mu)
        ref = [analyze_grasp(obj, g, mu=mu) for g in grasps]
        assert res.force_closure.tolist() == [r.force_closure for r in ref], (name, mu)
        assert np.allclose(res.quality, [r.quality for r in ref], rtol=1e-9, atol=0), (name, mu)
        assert np.allclose(res.margin, [r.fc.margin for r in ref], rtol=1e-9, atol=1e-12), (name, mu)


def test_outside_margins_settle_most_screened_grasps_and_equal_the_backend(examples, grasp_sets):
    """The local method of icr_opt.batch_hull (nearest point, candidate facets) settles most non-FC grasps
    without Qhull on all their points, and the margins it proves are the backend's own."""
    from icr_opt.backends.hull import compute_facets, fc_margin
    from icr_opt.batch_hull import outside_margins

    for name in ("paper_ex3", "palm_two_fingers", "four_bar"):
        obj, grasps = examples[name], grasp_sets[name][:150]
        sets = [contact_set(obj, g).points for g in grasps]
        ref = np.array([fc_margin(P, compute_facets(P))[0] for P in sets])
        # the hull backend's own separating directions, as the screen supplies them
        dirs = np.array([fc_margin(P, compute_facets(P))[2] if r <= 0 else np.full(P.shape[1], np.nan)
                         for P, r in zip(sets, ref)], dtype=float)
        by_shape: dict = {}
        for i, P in enumerate(sets):
            by_shape.setdefault(P.shape, []).append(i)
        got = np.full(len(sets), np.nan)
        for idx in by_shape.values():
            got[idx] = outside_margins(np.stack([sets[i] for i in idx]), directions=dirs[idx])
        settled = np.isfinite(got)
        assert np.all(ref[settled] <= 0), name                  # FC grasps are never settled here
        assert settled.sum() >= 0.5 * np.sum(ref <= 0), name
        assert np.allclose(got[settled], ref[settled], rtol=1e-9, atol=1e-12), name


def test_nearest_points_are_convex_combinations_at_the_minimum_distance():
    """Wolfe's algorithm, batched: weights on the simplex, and the point's norm equals an independent QP's."""
    import cvxpy as cp

    from icr_opt.batch_hull import nearest_points

    rng = np.random.default_rng(7)
    Z = rng.normal(size=(40, 12, 5)) + np.array([2.0, 0, 0, 0, 0])      # the origin outside most hulls
    Z /= np.linalg.norm(Z, axis=2).max(axis=1)[:, None, None]
    lam = nearest_points(Z)
    assert np.all(lam >= 0) and np.allclose(lam.sum(axis=1), 1.0)
    got = np.linalg.norm(np.einsum("bn,bnd->bd", lam, Z), axis=1)
    for b in range(Z.shape[0]):
        w = cp.Variable(Z.shape[1], nonneg=True)
        cp.Problem(cp.Minimize(cp.sum_squares(Z[b].T @ w)), [cp.sum(w) == 1]).solve(solver=cp.CLARABEL)
        assert got[b] == pytest.approx(np.linalg.norm(Z[b].T @ w.value), abs=1e-6)


def test_a_result_with_pending_margins_pickles_with_them(examples, grasp_sets):
    import pickle

    obj = examples["paper_ex3"]
    res = certify_many(obj, grasp_sets["paper_ex3"][:40])
    assert res._pending is not None
    back = pickle.loads(pickle.dumps(res))
    assert back._pending is None and np.array_equal(back.margin, res.margin)
    assert np.array_equal(back.force_closure, res.force_closure) and len(back) == 40


def test_hull_batch_q_equals_analyze_grasp_at_wide_cones(examples):
    """At μ = 1e6 each contact's primitives are nearly opposite and the hull is thin in column-normalized
    coordinates: the batch ran Qhull there, the backend in its whitened margin coordinates, and Q differed
    by up to 1.5e-7 relative (1.4 % of random grasps).  Both now run Qhull on the same points."""
    rng = np.random.default_rng(6)
    checked = 0
    for name in ("paper_ex1", "paper_ex2", "slider", "rigid_box"):
        obj = examples[name]
        grasps = _random_grasps(obj, 60, rng)
        batch = certify_many(obj, grasps, mu=1e6)
        for i, g in enumerate(grasps):
            ref = analyze_grasp(obj, g, mu=1e6)
            assert batch.force_closure[i] == ref.force_closure, (name, g)
            assert batch.quality[i] == pytest.approx(ref.quality, rel=1e-9, abs=1e-300), (name, g)
            checked += ref.quality > 0
    assert checked >= 60


@pytest.mark.parametrize("name, mu, grasp", [
    ("paper_ex3", 1e-14, [(0, 19), (0, 104), (1, 23), (1, 103), (2, 131), (2, 115), (3, 57), (3, 121)]),
    ("palm_two_fingers", 1e-12, [(0, 4), (0, 148), (1, 39), (1, 14), (2, 42), (2, 58), (3, 65), (3, 76), (4, 60),
                                 (4, 51)]),
])
@pytest.mark.parametrize("certificates", [False, True])
def test_certify_many_is_silent_when_qhull_fails_on_a_grasp(name, mu, grasp, certificates):
    """Nearly coincident primitives (μ ≈ 1e-14) make Qhull fail on the whole point set: the batch's padded
    facet array then holds a row of infinite offsets (and zero normals), which must not emit a RuntimeWarning
    (inf − inf; with certificates, 0 / 0 when normalizing the nearest facet's normal)."""
    obj = load_object(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = certify_many(obj, [grasp, grasp[:-1]], mu=mu, certificates=certificates)
        margins = res.margin
    for b, g in enumerate([grasp, grasp[:-1]]):
        a = analyze_grasp(obj, g, mu=mu)
        assert bool(res.force_closure[b]) == a.force_closure
        assert res.quality[b] == pytest.approx(a.quality, rel=1e-9, abs=1e-12)
        assert np.isfinite(margins[b])

