"""Force closure and Q at very low friction (μ ≈ 1e-12 .. 1e-6): hull and conic agree.

At such μ each contact's two primitive wrenches are nearly equal; in margin
coordinates the hull of a grasp can be thinner than the incidence tolerance
while still full-dimensional, so every point is incident to every Qhull
plane.  Planes with one incidence row are one facet only when they are the
same plane (``icr_opt.backends.hull._distinct_planes``); before, all
planes but the first were dropped and grasps with the origin outside the
hull were called force closure.
"""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt import analyze_grasp, load_object
from icr_opt.backends import get_backend
from icr_opt.backends.hull import compute_facets
from icr_opt.batch import certify_many
from icr_opt.errors import IcrError
from icr_opt.tolerance import DEFAULT
from icr_opt.wrench import contact_set

HULL, CONIC = get_backend("hull"), get_backend("conic")
BOX_PAIR = [(0, 43), (0, 246)]  # two contacts on rigid_box: not FC at any μ ≪ 1


def test_thin_hull_keeps_the_facets_with_the_origin_outside():
    obj = load_object("rigid_box")
    cs = contact_set(obj, BOX_PAIR, mu=1e-8)
    F = compute_facets(cs.points)
    # a thin tetrahedron (4 points, d = 3): at least its two large opposite faces, one on each side of the origin
    assert F.n_facets >= 2
    assert F.incidence.all()  # every point within tolerance of every plane: the rows alone cannot tell facets apart
    assert F.margins.min() < -0.1 < 0.1 < F.margins.max()
    # every kept facet supports the points (no point beyond a plane by more than the incidence tolerance)
    scale = np.abs(cs.points).max()
    assert np.all(cs.points @ F.normals.T - F.offsets <= DEFAULT.incidence * scale * 10)


def test_low_friction_box_pair_is_not_force_closure_in_every_path():
    obj = load_object("rigid_box")
    for backend in ("hull", "conic"):
        r = analyze_grasp(obj, BOX_PAIR, backend=backend, mu=1e-8)
        assert not r.force_closure and r.quality == 0.0 and r.fc.margin < -0.1, backend
    batch = certify_many(obj, [BOX_PAIR], backend="hull", mu=1e-8)
    assert not batch.force_closure[0] and batch.quality[0] == 0.0
    assert batch.margin[0] < -0.1  # the lazily computed margin agrees with the verdict
    full = certify_many(obj, [BOX_PAIR], backend="hull", mu=1e-8, margins=True, certificates=True)
    assert not full.force_closure[0] and full.margin[0] < -0.1


def _random_pairs(obj, rng, k):
    out = []
    for _ in range(k):
        link = int(rng.integers(obj.n_links))
        out.append((link, int(rng.integers(len(obj.links[link].points)))))
    return out


@pytest.mark.parametrize("name", ["rigid_box", "locked_triangle", "palm_two_fingers", "paper_ex2", "slider",
                                  "rigid_ellipse"])
def test_hull_and_conic_agree_at_low_friction(name):
    """Random grasps at μ ∈ {1e-10, 1e-8, 1e-7}: the same verdict wherever the conic margin is clear of the band."""
    obj = load_object(name)
    rng = np.random.default_rng(11)
    compared = fc = 0
    for mu in (1e-10, 1e-8, 1e-7):
        for _ in range(60):
            cs = contact_set(obj, _random_pairs(obj, rng, int(rng.integers(2, 7))), mu=mu)
            h = HULL.force_closure(cs)
            try:
                c = CONIC.force_closure(cs)
            except IcrError:
                continue
            if abs(c.margin) <= DEFAULT.margin_band:
                continue
            compared += 1
            fc += c.force_closure
            assert h.force_closure == c.force_closure, (name, mu, cs.k, h.margin, c.margin)
            if h.rank == cs.dim:  # a rank-deficient grasp's margin is 0 on the hull backend
                assert (h.margin > 0) == (c.margin > 0), (name, mu, cs.k, h.margin, c.margin)
    assert compared >= 120
    if name in ("rigid_box", "locked_triangle", "rigid_ellipse"):
        assert fc > 0  # FC grasps in the sample too, not only non-FC ones


def _compare_redundancy(obj, grasp) -> int:
    from icr_opt.icr import redundant_contacts, redundant_contacts_plain

    g = grasp.resolve(obj)
    cs = contact_set(obj, g.pairs())
    F = HULL.facets(cs)
    assert CONIC.force_closure(cs).force_closure  # the search's grasp is FC for the other backend too
    for fraction in (0.3, 0.7, 1.0):
        q = fraction * float(F.offsets.min())
        assert redundant_contacts(obj, g, q, backend=HULL, cs=cs, facets=F) == redundant_contacts_plain(obj, g, q, backend=HULL)
    return 3


def test_fast_redundancy_equals_plain_on_a_thin_hull():
    """A star and a convex link at μ = 1e-9 (the search once returned a grasp whose hull was thin, not FC)."""
    from strategies import build_object

    from icr_opt.search import find_fc_grasp

    obj = build_object(("star", "convex"), 1e-9, 112227987, 38, name="thin")
    _compare_redundancy(obj, find_fc_grasp(obj, [3, 2], seed=0).grasp)


@pytest.mark.slow
def test_fast_redundancy_equals_plain_at_nearly_zero_friction():
    """μ = 1e-9 on unseen random chains: thin hulls, where the merged facets decided the fast test wrongly."""
    from strategies import build_object, default_counts

    from icr_opt.search import find_fc_grasp

    rng = np.random.default_rng(7)
    shapes = ("convex", "star", "ellipse")
    compared = 0
    for i in range(12):
        kinds = tuple(shapes[j] for j in rng.integers(0, 3, int(rng.integers(1, 4))))
        obj = build_object(kinds, 1e-9, int(rng.integers(2**31)), int(rng.integers(24, 60)), name=f"chain{i}")
        for seed in range(3):
            counts = [c + int(rng.integers(0, 2)) for c in (obj.default_contacts or default_counts(obj.n_links))]
            try:
                g = find_fc_grasp(obj, counts, seed=seed).grasp
            except IcrError:
                continue
            compared += _compare_redundancy(obj, g)
    assert compared >= 60


# --- conic Q at μ = 1e-12: near-coincident primitives ------------------------------------------------------------

ELLIPSE_GRASP = [(0, 177), (0, 14), (0, 186), (0, 106), (0, 71), (0, 134)]


def test_conic_quality_of_near_coincident_primitives_equals_the_hull_quality():
    obj = load_object("rigid_ellipse")
    h = analyze_grasp(obj, ELLIPSE_GRASP, backend="hull", mu=1e-12)
    c = analyze_grasp(obj, ELLIPSE_GRASP, backend="conic", mu=1e-12)  # raised HullError before
    assert h.force_closure and c.force_closure
    assert c.quality == pytest.approx(h.quality, rel=1e-9)
    assert c.q.lower <= c.quality <= c.q.upper and c.q.upper - c.q.lower <= 1e-9 * h.quality
    batch = certify_many(obj, [ELLIPSE_GRASP, ELLIPSE_GRASP[:2]], backend="conic", mu=1e-12)
    assert batch.force_closure.tolist() == [True, False]
    assert batch.quality[0] == pytest.approx(h.quality, rel=1e-9)


@pytest.mark.parametrize("name", ["rigid_ellipse", "rigid_box", "locked_triangle"])
def test_conic_quality_equals_hull_quality_at_nearly_zero_friction(name):
    obj = load_object(name)
    rng = np.random.default_rng(3)
    compared = 0
    for mu in (1e-12, 1e-11):
        for _ in range(120):
            cs = contact_set(obj, _random_pairs(obj, rng, int(rng.integers(3, 7))), mu=mu)
            F = HULL.facets(cs)
            hf = HULL.force_closure(cs, F=F)
            if not hf.force_closure or hf.margin < DEFAULT.margin_band:
                continue
            hq = HULL.quality(cs, F=F, fc=hf).quality
            cq = CONIC.quality(cs).quality
            assert cq == pytest.approx(hq, rel=1e-9, abs=1e-12 * np.abs(cs.points).max()), (name, mu)
            compared += 1
    assert compared >= 30


def test_certify_many_names_the_grasp_whose_quality_failed(monkeypatch):
    import importlib

    from icr_opt.polytope import HullError

    conic_quality = importlib.import_module("icr_opt.backends.conic.quality")

    def broken(*args, **kwargs):
        raise HullError("a point lies beyond a facet")

    monkeypatch.setattr(conic_quality, "_inner_polytope", broken)
    obj = load_object("rigid_ellipse")
    with pytest.raises(HullError, match=r"^grasps\[1\]: a point lies beyond a facet"):
        certify_many(obj, [ELLIPSE_GRASP[:2], ELLIPSE_GRASP], backend="conic", mu=0.5)
    assert certify_many(obj, [ELLIPSE_GRASP[:2]], backend="conic", mu=0.5).force_closure.tolist() == [False]


# --- conic FC at μ ≈ 1e-8: an ill-conditioned margin LP ---------------------------------------------------------

def test_conic_force_closure_of_an_ill_conditioned_lp_is_decided():
    obj = load_object("paper_ex1")
    grasp = [(1, 158), (1, 29), (0, 184)]
    c = analyze_grasp(obj, grasp, backend="conic", mu=1e-8)  # Clarabel stalled (InsufficientProgress) before
    h = analyze_grasp(obj, grasp, backend="hull", mu=1e-8)
    assert not c.force_closure and not h.force_closure
    assert c.fc.rank == h.fc.rank == 4 and c.fc.margin < -1.0 and h.fc.margin < -0.1
    cs = contact_set(obj, grasp, mu=1e-8)
    u = c.fc.direction / np.linalg.norm(c.fc.direction)
    assert np.max(cs.points @ u) <= 1e-9 * np.abs(cs.points).max()  # the separating direction checks out
    batch = certify_many(obj, [grasp], backend="conic", mu=1e-8)
    assert not batch.force_closure[0] and batch.margin[0] == pytest.approx(c.fc.margin, rel=1e-6)


def _failing_first(monkeypatch, failures):
    from icr_opt.backends.conic import solver
    from icr_opt.errors import SolverError

    real = solver.solve
    calls = []

    def solve(data, tol, reuse=False, **kwargs):
        if data.kind != "fc_polyhedral":
            return real(data, tol, reuse=reuse, **kwargs)
        # the grasp's own LP on its shape's kept solver first (None), the whitened LP (a fresh solver) on the retry
        calls.append(None if reuse else "whitened")
        if len(calls) <= failures:
            raise SolverError("Clarabel did not solve the fc_polyhedral problem", "InsufficientProgress")
        return real(data, tol, reuse=reuse, **kwargs)

    monkeypatch.setattr(solver, "solve", solve)
    return calls


@pytest.mark.parametrize("grasp", [[(0, 166), (0, 169), (1, 100), (1, 2)], [(1, 158), (1, 29), (0, 184)]])
def test_the_whitened_retry_gives_the_direct_answer(monkeypatch, grasp):
    from icr_opt.certificates import check_fc_certificate

    obj = load_object("paper_ex1")
    cs = contact_set(obj, grasp)
    direct = CONIC.force_closure(cs)
    calls = _failing_first(monkeypatch, 1)
    retried = CONIC.force_closure(contact_set(obj, grasp))
    assert len(calls) == 2 and calls[0] is None and calls[1] is not None
    assert retried.force_closure == direct.force_closure == (len(grasp) == 4)  # one FC grasp, one not
    assert retried.margin == pytest.approx(direct.margin, rel=1e-6, abs=1e-9)
    if direct.force_closure:
        cert = check_fc_certificate(cs.points, retried.multipliers)
        assert cert["residual"] <= 1e-8 and cert["min_multiplier"] > 0
    else:
        assert np.max(cs.points @ retried.direction) <= 1e-9 * np.abs(cs.points).max()


@pytest.mark.parametrize("grasp", [[(0, 166), (0, 169), (1, 100), (1, 2)], [(1, 158), (1, 29), (0, 184)]])
def test_a_second_solver_failure_is_decided_by_a_proven_numpy_vertex(monkeypatch, grasp):
    obj = load_object("paper_ex1")
    direct = CONIC.force_closure(contact_set(obj, grasp))
    calls = _failing_first(monkeypatch, 2)
    got = CONIC.force_closure(contact_set(obj, grasp))
    assert len(calls) == 2 and "numpy" in got.timings
    assert got.force_closure == direct.force_closure
    assert got.margin == pytest.approx(direct.margin, rel=1e-6, abs=1e-9)


def test_a_second_solver_failure_without_a_proof_is_raised_not_a_verdict(monkeypatch):
    from icr_opt.errors import SolverError

    calls = _failing_first(monkeypatch, 2)
    monkeypatch.setattr("icr_opt.backends.conic.fc._numpy_verdict", lambda *a: None)
    with pytest.raises(SolverError, match="InsufficientProgress"):
        CONIC.force_closure(contact_set(load_object("paper_ex1"), [(0, 10), (0, 60), (1, 30), (1, 80)]))
    assert len(calls) == 2


def test_cli_exits_1_with_one_line_when_the_solver_fails(monkeypatch, tmp_path, capsys):
    import json

    from icr_opt.cli import main

    _failing_first(monkeypatch, 2)
    monkeypatch.setattr("icr_opt.backends.conic.fc._numpy_verdict", lambda *a: None)
    grasp = tmp_path / "grasp.json"
    grasp.write_text(json.dumps({"contacts": [{"link": 0, "index": 166}, {"link": 0, "index": 169},
                                              {"link": 1, "index": 100}, {"link": 1, "index": 2}]}))
    status = main(["certify", "paper_ex1", str(grasp), "--backend", "conic", "--require-fc"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1 and len(err) == 1
    assert err[0].startswith("icr-opt: error: could not decide:") and "InsufficientProgress" in err[0]
    assert "bad input" not in err[0].replace("not bad input", "")
    assert main(["certify", "paper_ex1", str(grasp), "--backend", "hull", "--require-fc"]) == 0  # the grasp is FC
