"""A solver failure is an error or a retry, never a verdict (no "not FC", no Q = 0, no empty facet list).

Qhull can fail on full-dimensional wrench sets that it hulls in other
coordinates; the hull backend retries (``icr_opt.qhull.hull_planes``) and
raises ``SolverError`` naming the grasp when no attempt is proven to bound
the points.  The data: a 7-link chain grasp where Qhull fails in margin
coordinates (QH6154, a flat initial simplex), and a hinged 3D grasp where it
fails with a wide merge (QH6271) and without pre-merging (QH6115).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import icr_opt
import icr_opt.qhull as qhull_module
from icr_opt.batch import certify_many
from icr_opt.cli import main
from icr_opt.errors import SolverError

DATA = Path(__file__).parent / "data"
SERIAL7_Q = 0.28156  # an independent reference and the conic backend (repro data)


@pytest.fixture(scope="module")
def serial7():
    obj = icr_opt.load_object(str(DATA / "serial7_object.json"))
    return obj, icr_opt.load_grasp(str(DATA / "serial7_grasp.json"))


def _failing_qhull(monkeypatch, fail_first: int | None = None):
    """Make Qhull fail: on every call (``fail_first=None``) or on the first ``fail_first`` calls."""
    real = qhull_module._qhull
    calls = {"n": 0}

    def fake(Z, options):
        calls["n"] += 1
        if fail_first is None or calls["n"] <= fail_first:
            return None
        return real(Z, options)

    monkeypatch.setattr(qhull_module, "_qhull", fake)
    return calls


@pytest.mark.parametrize("basis", ["absolute", "relative"])
def test_hull_decides_the_serial7_grasp_where_qhull_fails_in_margin_coordinates(serial7, basis):
    obj, grasp = serial7
    hull = icr_opt.analyze_grasp(obj, grasp, backend="hull", basis=basis)
    conic = icr_opt.analyze_grasp(obj, grasp, backend="conic", basis=basis)
    assert hull.force_closure and conic.force_closure
    assert hull.fc.margin > 1e-3 and hull.fc.rank == hull.fc.dim == 9
    assert hull.quality == pytest.approx(conic.quality, rel=1e-9)
    if basis == "absolute":  # the paper's basis: the reference's number
        assert hull.quality == pytest.approx(SERIAL7_Q, abs=1e-5)


def test_each_retry_of_a_failed_qhull_gives_the_same_facets():
    """Qhull failing on the first 1, 2, 3, 4 attempts: the retries (Qs, other coordinates, QJ) find the same hull."""
    obj = icr_opt.load_object("paper_ex2")
    grasp = icr_opt.find_fc_grasp(obj, seed=3).grasp
    ref = icr_opt.analyze_grasp(obj, grasp)
    assert ref.force_closure
    ref_planes = np.column_stack([ref.facets.normals, ref.facets.offsets])
    for n in (1, 2, 3):  # default fails; then Qs; then column-normalized; then original coordinates
        with pytest.MonkeyPatch.context() as mp:
            _failing_qhull(mp, fail_first=n)
            got = icr_opt.analyze_grasp(obj, grasp)
        assert got.force_closure == ref.force_closure
        assert got.quality == pytest.approx(ref.quality, rel=1e-9)
        assert got.facets.n_facets == ref.facets.n_facets
        planes = np.column_stack([got.facets.normals, got.facets.offsets])
        # the same set of planes (Qhull's order may differ between coordinate systems)
        dist = np.abs(planes[:, None, :] - ref_planes[None, :, :]).max(axis=2)
        assert dist.min(axis=1).max() < 1e-9 and dist.min(axis=0).max() < 1e-9


def test_a_joggled_retry_is_kept_only_when_it_bounds_the_points(monkeypatch):
    """Only QJ left (every exact attempt fails): its planes bound every point, or it raises; never "not FC"."""
    obj = icr_opt.load_object("paper_ex1")
    grasp = icr_opt.find_fc_grasp(obj, seed=1).grasp
    ref = icr_opt.analyze_grasp(obj, grasp)
    _failing_qhull(monkeypatch, fail_first=4)  # default, Qs and both other coordinate systems fail
    try:
        got = icr_opt.analyze_grasp(obj, grasp)
    except SolverError:
        return
    P = got.contact_set.points
    assert np.all(P @ got.facets.normals.T <= got.facets.offsets + 1e-6 * np.abs(P).max())
    assert got.force_closure == ref.force_closure


@pytest.mark.parametrize("name", ["paper_ex1", "paper_ex4", "palm_two_fingers"])
def test_a_qhull_that_always_fails_raises_naming_the_grasp_in_every_entry_point(monkeypatch, name):
    obj = icr_opt.load_object(name)
    grasp = icr_opt.find_fc_grasp(obj, seed=0).grasp.pairs()
    assert icr_opt.analyze_grasp(obj, grasp).force_closure  # a grasp whose points are not flat
    _failing_qhull(monkeypatch)
    with pytest.raises(SolverError, match=r"grasp \[\(") as exc:
        icr_opt.analyze_grasp(obj, grasp)
    assert str(grasp[0]) in str(exc.value)
    with pytest.raises(SolverError):
        certify_many(obj, [grasp], backend="hull")
    with pytest.raises(SolverError):
        icr_opt.compute_icrs(obj, grasp, backend="hull")


def test_a_failing_qhull_on_a_3d_grasp_raises_instead_of_not_fc(monkeypatch):
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object("box_3d")
    found = icr_opt.find_fc_grasp(obj, seed=0)
    grasp = found.grasp.pairs()
    assert icr_opt.analyze_grasp(obj, grasp, backend="hull").force_closure
    _failing_qhull(monkeypatch)
    with pytest.raises(SolverError, match="grasp"):
        icr_opt.analyze_grasp(obj, grasp, backend="hull")


def test_flat_wrench_sets_stay_proven_not_fc_without_raising():
    """A failure Qhull is expected to have (flat points) is the proven answer "not FC", not an error."""
    obj = icr_opt.load_object("frictionless_polygon")
    grasp = [(0, 1), (0, 3), (0, 5), (0, 7)]  # four pushes along one normal: collinear wrenches
    assert np.ptp(obj.links[0].normals[[1, 3, 5, 7]], axis=0).max() == 0.0
    got = icr_opt.analyze_grasp(obj, grasp)
    assert not got.force_closure and got.quality == 0.0 and got.fc.direction is not None
    P = got.contact_set.points
    assert np.all(P @ got.fc.direction <= 1e-9 * np.abs(P).max())


def test_hinged_3d_grasp_where_qhull_fails_is_decided_and_bracketed():
    """The grasp `solve hinged_3d --seed 1` then `verify` found: Q = 0 under a Qhull failure before."""
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object("hinged_3d")
    grasp = [(0, 182), (0, 205), (0, 217), (1, 174), (1, 13)]
    conic = icr_opt.analyze_grasp(obj, grasp, backend="conic")
    previous = 0.0
    for m in (6, 8, 16):
        hull = icr_opt.analyze_grasp(obj, grasp, backend="hull", cone_edges=m)
        assert hull.force_closure
        # the inscribed pyramid: Q_exact(mu cos(pi/m)) <= Q_hull(m) <= Q_exact(mu)
        low = icr_opt.analyze_grasp(obj, grasp, backend="conic", mu=obj.friction * np.cos(np.pi / m))
        assert low.quality - 1e-6 <= hull.quality <= conic.quality + 1e-6
        if m != 6:  # 8 and 16 edges: 16's pyramid holds 8's
            assert hull.quality >= previous - 1e-12
        previous = hull.quality


def test_cli_certify_reports_a_solver_failure_as_could_not_decide(monkeypatch, tmp_path, capsys):
    pairs = icr_opt.find_fc_grasp(icr_opt.load_object("paper_ex1"), seed=0).grasp.pairs()
    grasp = tmp_path / "g.json"
    grasp.write_text(json.dumps({"contacts": [{"link": link, "index": i} for link, i in pairs]}))
    _failing_qhull(monkeypatch)
    assert main(["certify", "paper_ex1", str(grasp)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("icr-opt: error: could not decide:")
    assert f"grasp {pairs}" in err[0]


def test_the_3d_search_lp_reads_only_a_proven_infeasibility_as_not_fc(monkeypatch):
    """pyramid_fc_lp: a Clarabel failure is "not FC" only with a direction proving it, else it is re-raised."""
    from icr_opt.backends.conic import solver
    from icr_opt.search_mesh import pyramid_fc_lp

    rng = np.random.default_rng(0)
    off_origin = np.column_stack([rng.normal(size=(10, 2)), np.ones(10)])  # affine hull misses the origin
    fc, t, u = pyramid_fc_lp(off_origin)
    assert not fc and t == -np.inf and np.all(off_origin @ u < 0)
    around_origin = rng.normal(size=(12, 3))
    assert pyramid_fc_lp(around_origin)[0]

    def stalled(*a, **k):
        raise SolverError("Clarabel did not return an optimal solution", "MaxIterations")

    monkeypatch.setattr(solver, "solve", stalled)
    with pytest.raises(SolverError, match="MaxIterations"):
        pyramid_fc_lp(around_origin)
    assert not pyramid_fc_lp(off_origin)[0]  # still proven by the direction


def test_a_hull_flat_only_in_margin_coordinates_is_proven_not_fc():
    """rigid_box [(0,26),(0,261),(0,35)] at μ = 1e-9 (the slow hull-vs-conic sweep): flat at the rank tolerance in
    the whitened coordinates compute_facets decides in, not in the column-normalized ones; the flat normal there
    proves not FC (every primitive strictly on one side), where it raised SolverError (and before, read 0)."""
    obj = icr_opt.load_object("rigid_box")
    grasp = [(0, 26), (0, 261), (0, 35)]
    hull = icr_opt.analyze_grasp(obj, grasp, mu=1e-9)
    conic = icr_opt.analyze_grasp(obj, grasp, mu=1e-9, backend="conic")
    assert not hull.force_closure and not conic.force_closure and hull.facets.n_facets == 0
    P = hull.contact_set.points
    assert float(np.max(P @ hull.fc.direction)) < 0 and hull.fc.margin < 0
