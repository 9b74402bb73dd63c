"""Quality measures linf, volume and task (icr_opt.measures), on both backends, against independent enumerations.

The references are computed here from the primitive wrenches with numpy and
scipy directly: ``linf`` from the hull of *every* sum of one point of
``{0} ∪ P_c`` per contact (no pruning), ``volume`` from the hull of the
primitives, ``task`` from scipy's ``linprog``.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

import icr_opt
from icr_opt import analyze_grasp
from icr_opt.batch import certify_many
from icr_opt.cli import main
from icr_opt.errors import InputError

RTOL = 1e-7
SOLVER_ABS = 1e-9  # Clarabel's accuracy on an LP whose optimum is 0 (tol.solver)


def _fc_grasps(obj, seeds, **kw):
    return [icr_opt.find_fc_grasp(obj, seed=s, **kw).grasp for s in seeds]


def _inradius(points: np.ndarray) -> float:
    """Distance from the origin to the nearest facet plane of the hull of ``points`` (scipy's unit normals)."""
    h = ConvexHull(points)
    return float(np.min(-h.equations[:, -1]))


def _all_sums(P: np.ndarray) -> np.ndarray:
    """Every sum of one point of ``{0} ∪ P_c`` per contact: ``(E + 1)^k`` rows."""
    d = P.shape[-1]
    choices = [np.vstack([np.zeros((1, d)), Pc]) for Pc in P]
    return np.array([np.sum(c, axis=0) for c in itertools.product(*choices)])


def _task_reference(points: np.ndarray, T: np.ndarray) -> float:
    """``max s: s t_j ∈ conv({0} ∪ points)`` for every row ``t_j`` of ``T``, by scipy's HiGHS."""
    N, d = points.shape
    n = T.shape[0]
    c = np.zeros(1 + n * N)
    c[0] = -1.0
    A_eq = np.zeros((n * d, 1 + n * N))
    A_ub = np.zeros((n, 1 + n * N))
    for j in range(n):
        A_eq[j * d:(j + 1) * d, 0] = -T[j]
        A_eq[j * d:(j + 1) * d, 1 + j * N:1 + (j + 1) * N] = points.T
        A_ub[j, 1 + j * N:1 + (j + 1) * N] = 1.0
    res = linprog(c, A_ub=A_ub, b_ub=np.ones(n), A_eq=A_eq, b_eq=np.zeros(n * d), bounds=(0, None), method="highs")
    assert res.status == 0
    return float(res.x[0])


def _task(d: int, rng) -> np.ndarray:
    """Gravity along −y plus a small disturbance box in the first two force coordinates."""
    g = np.zeros(d)
    g[1] = -1.0
    box = [g + 0.2 * np.r_[sx, sy, np.zeros(d - 2)] for sx in (-1, 1) for sy in (-1, 1)]
    return np.array(box) + 0.01 * rng.normal(size=(4, d))


CASES_2D = {"rigid_box": (0, 1, 2), "paper_ex2": (0, 1), "slider": (0, 1), "four_bar": (0,)}


@pytest.mark.parametrize("name", sorted(CASES_2D))
def test_linf_volume_task_of_2d_grasps_equal_the_independent_enumeration_on_both_backends(name):
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(3)
    for g in _fc_grasps(obj, CASES_2D[name]):
        h = {m: analyze_grasp(obj, g, measure=m, task=_task(obj.dim, rng) if m == "task" else None)
             for m in ("linf", "volume")}
        c = analyze_grasp(obj, g, backend="conic", measure="linf")
        assert h["linf"].measure == c.measure == "linf" and h["linf"].force_closure
        P = h["linf"].contact_set.primitives
        assert h["linf"].quality == pytest.approx(_inradius(_all_sums(P)), rel=RTOL)
        assert c.quality == pytest.approx(h["linf"].quality, rel=RTOL)
        assert c.measure_result.method == "support" and h["linf"].measure_result.method == "facets"
        # Q∞ ≥ Q₁: conv(P) ⊂ W∞
        assert h["linf"].quality >= h["linf"].q.quality * (1 - RTOL)
        assert h["volume"].quality == pytest.approx(ConvexHull(P.reshape(-1, obj.dim)).volume, rel=RTOL)
        T = _task(obj.dim, rng)
        th = analyze_grasp(obj, g, measure="task", task=T)
        tc = analyze_grasp(obj, g, backend="conic", measure="task", task=T)
        ref = _task_reference(P.reshape(-1, obj.dim), T)
        assert th.quality == pytest.approx(ref, rel=RTOL) and tc.quality == pytest.approx(ref, rel=RTOL)


def test_l1_is_the_default_and_unchanged():
    obj = icr_opt.load_object("paper_ex2")
    g = _fc_grasps(obj, (0,))[0]
    a, b = analyze_grasp(obj, g), analyze_grasp(obj, g, measure="l1")
    assert a.measure == b.measure == "l1" and a.measure_result is None
    assert a.quality == b.quality == a.q.quality
    assert a.to_dict()["measure"] == "l1"


def test_linf_and_task_of_a_grasp_that_is_not_force_closure():
    obj = icr_opt.load_object("rigid_box")
    g = [(0, 0), (0, 1), (0, 2)]  # three neighbouring samples: not FC
    for be in ("hull", "conic"):
        r = analyze_grasp(obj, g, backend=be, measure="linf")
        assert not r.force_closure and r.quality == 0.0
    # a task inside the cone the contacts push in still has a positive scale
    P = analyze_grasp(obj, g).contact_set.primitives.reshape(-1, obj.dim)
    T = 0.5 * P[:1]
    s = [analyze_grasp(obj, g, backend=be, measure="task", task=T).quality for be in ("hull", "conic")]
    assert s[0] == pytest.approx(_task_reference(P, T), rel=RTOL) and s[1] == pytest.approx(s[0], rel=RTOL)
    assert s[0] > 0


def test_measure_errors_name_the_field():
    obj = icr_opt.load_object("rigid_box")
    g = _fc_grasps(obj, (0,))[0]
    with pytest.raises(InputError, match="measure") as e:
        analyze_grasp(obj, g, backend="conic", measure="volume")
    assert e.value.field == "measure"
    with pytest.raises(InputError) as e:
        analyze_grasp(obj, g, measure="l2")
    assert e.value.field == "measure"
    with pytest.raises(InputError) as e:
        analyze_grasp(obj, g, measure="task")
    assert e.value.field == "task"
    with pytest.raises(InputError) as e:
        analyze_grasp(obj, g, measure="task", task=np.zeros((2, obj.dim)))
    assert e.value.field == "task"
    with pytest.raises(InputError) as e:
        analyze_grasp(obj, g, torsion=0.1)
    assert e.value.field == "torsion"


def test_linf_hull_enumeration_has_a_stated_limit(monkeypatch):
    from icr_opt import measures

    obj = icr_opt.load_object("paper_ex2")
    g = _fc_grasps(obj, (0,))[0]
    monkeypatch.setattr(measures, "LINF_HULL_MAX_POINTS", 20)
    with pytest.raises(InputError, match="conic backend") as e:
        analyze_grasp(obj, g, measure="linf")
    assert e.value.field == "measure"
    assert analyze_grasp(obj, g, backend="conic", measure="linf").quality > 0  # no enumeration there


def test_certify_many_carries_the_measure():
    obj = icr_opt.load_object("paper_ex2")
    grasps = _fc_grasps(obj, (0, 1)) + [[(0, 0), (0, 1), (1, 0), (2, 0), (2, 1)]]
    for be in ("hull", "conic"):
        out = certify_many(obj, grasps, backend=be, measure="linf")
        assert out.measure == "linf" and out.row(0)["measure"] == "linf"
        ref = [analyze_grasp(obj, g, backend=be, measure="linf").quality for g in grasps]
        np.testing.assert_allclose(out.quality, ref, rtol=RTOL)
    assert "measure" not in certify_many(obj, grasps).row(0)


def _grasp_file(tmp_path, obj, g):
    path = tmp_path / "grasp.json"
    path.write_text(json.dumps({"contacts": [{"link": int(a), "index": int(b)} for a, b in g.pairs()]}))
    return str(path)


def test_cli_certify_measure_json_and_both(tmp_path, capsys):
    obj = icr_opt.load_object("paper_ex2")
    g = _fc_grasps(obj, (0,))[0]
    gp = _grasp_file(tmp_path, obj, g)
    assert main(["certify", "paper_ex2", gp, "--measure", "linf", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = analyze_grasp(obj, g, measure="linf")
    assert out["measure"] == "linf" and out["quality"] == pytest.approx(ref.quality, rel=1e-12)
    assert out["l1_quality"] == pytest.approx(ref.q.quality, rel=1e-12)
    assert main(["certify", "paper_ex2", gp, "--measure", "linf", "--backend", "both", "--json"]) == 0
    both = json.loads(capsys.readouterr().out)
    assert both["comparison"]["measure"] == "linf" and both["comparison"]["agree"]
    assert both["conic"]["quality"] == pytest.approx(both["hull"]["quality"], rel=RTOL)
    task = tmp_path / "task.json"
    task.write_text(json.dumps({"vertices": _task(obj.dim, np.random.default_rng(0)).tolist()}))
    assert main(["certify", "paper_ex2", gp, "--measure", "task", "--task", str(task), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["measure"] == "task"
    assert main(["certify", "paper_ex2", gp, "--measure", "volume"]) == 0
    assert "quality (volume)" in capsys.readouterr().out
    assert main(["certify", "paper_ex2", gp, "--measure", "volume", "--backend", "conic"]) == 2
    assert main(["certify", "paper_ex2", gp, "--measure", "task"]) == 2
    assert main(["certify", "paper_ex2", gp, "--torsion", "0.1"]) == 2
    batch = tmp_path / "grasps.jsonl"
    batch.write_text(json.dumps({"contacts": [{"link": a, "index": b} for a, b in g.pairs()]}) + "\n")
    assert main(["certify", "paper_ex2", "--batch", str(batch), "--out", str(tmp_path / "o.jsonl"),
                 "--measure", "linf"]) == 2
    capsys.readouterr()


# --------------------------------------------------------------------------- 3D

COUNTS_3D = {"box_3d": [4], "hinged_3d": [2, 2]}  # 5^4 sums in the reference (M = 4)


@pytest.mark.parametrize("name", sorted(COUNTS_3D))
def test_3d_hull_measures_equal_the_enumeration_and_bracket_the_exact_cones(name):
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object(name)
    M = 4
    rng = np.random.default_rng(5)
    for g in _fc_grasps(obj, (0,) if name == "hinged_3d" else (0, 1), contacts_per_link=COUNTS_3D[name], cone_edges=M):
        h = analyze_grasp(obj, g, measure="linf", cone_edges=M)
        if not h.force_closure:
            continue
        P = h.contact_set.primitives
        assert h.quality == pytest.approx(_inradius(_all_sums(P)), rel=RTOL)
        v = analyze_grasp(obj, g, measure="volume", cone_edges=M)
        assert v.quality == pytest.approx(ConvexHull(P.reshape(-1, obj.dim)).volume, rel=RTOL)
        T = _task(obj.dim, rng)
        t = analyze_grasp(obj, g, measure="task", task=T, cone_edges=M)
        assert t.quality == pytest.approx(_task_reference(P.reshape(-1, obj.dim), T), rel=RTOL)
        # the pyramid lies in the exact cone, which lies in the pyramid of friction μ / cos(π/M)
        c = analyze_grasp(obj, g, backend="conic", measure="linf")
        out = analyze_grasp(obj, g, measure="linf", cone_edges=M, mu=obj.friction / np.cos(np.pi / M))
        assert h.quality <= c.measure_result.upper * (1 + 1e-9)
        assert c.measure_result.lower <= out.quality * (1 + 1e-9)
        assert c.measure_result.upper - c.measure_result.lower <= 1e-3 * c.measure_result.upper
        tc = analyze_grasp(obj, g, backend="conic", measure="task", task=T)
        to = analyze_grasp(obj, g, measure="task", task=T, cone_edges=M, mu=obj.friction / np.cos(np.pi / M))
        assert t.quality <= tc.quality * (1 + 1e-7) and tc.quality <= to.quality * (1 + 1e-7)


def test_batch_jobs_carry_one_field_and_parquet_column_per_measure(tmp_path):
    obj = icr_opt.load_object("paper_ex2")
    g = _fc_grasps(obj, (0,))[0]
    grasp = {"contacts": [{"link": a, "index": b} for a, b in g.pairs()]}
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text("\n".join(json.dumps(j) for j in [
        {"id": "a", "object": "paper_ex2", "grasp": grasp, "measure": ["l1", "linf", "volume"]},
        {"id": "b", "object": "paper_ex2", "grasp": grasp},
        {"id": "c", "object": "paper_ex2", "grasp": grasp, "measure": "l2"}]) + "\n")
    out = tmp_path / "out.jsonl"
    assert main(["batch", str(jobs), "--out", str(out), "--quiet"]) == 1  # job c: unknown measure
    rows = {r["id"]: r for r in map(json.loads, out.read_text().splitlines())}
    assert rows["a"]["quality_linf"] == pytest.approx(analyze_grasp(obj, g, measure="linf").quality, rel=1e-12)
    assert rows["a"]["quality_volume"] == pytest.approx(analyze_grasp(obj, g, measure="volume").quality, rel=1e-12)
    assert rows["a"]["quality"] == rows["b"]["quality"] and "quality_linf" not in rows["b"]
    assert "measure" in json.dumps(rows["c"]["error"])
    pq = pytest.importorskip("pyarrow.parquet")
    pout = tmp_path / "out.parquet"
    main(["batch", str(jobs), "--out", str(pout), "--quiet"])
    table = {r["id"]: r for r in pq.read_table(str(pout)).to_pylist()}
    assert table["a"]["quality_linf"] == rows["a"]["quality_linf"] and table["b"]["quality_linf"] is None
    assert table["a"]["quality_task"] is None


def _random_2d_grasps(obj, n, seed):
    from icr_opt.search import default_contacts_per_link

    rng = np.random.default_rng(seed)
    counts = default_contacts_per_link(obj)
    links = np.repeat(np.arange(obj.n_links), counts)
    return [[(int(a), int(rng.integers(obj.links[a].points.shape[0]))) for a in links] for _ in range(n)]


@pytest.mark.parametrize("name", ["rigid_box", "paper_ex2", "slider", "palm_two_fingers"])
def test_task_and_linf_agree_across_backends_on_random_grasps_fc_or_not(name):
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(11)
    for g in _random_2d_grasps(obj, 4, 2):
        T = _task(obj.dim, rng)
        h = analyze_grasp(obj, g, measure="task", task=T)
        c = analyze_grasp(obj, g, backend="conic", measure="task", task=T)
        ref = _task_reference(h.contact_set.points, T)
        # the LP's value is Clarabel's: at s = 0 (a task vertex out of the grasp's cone) it is 0 to its accuracy
        assert h.quality == pytest.approx(ref, rel=RTOL, abs=1e-12)
        assert c.quality == pytest.approx(ref, rel=RTOL, abs=SOLVER_ABS)
        if name != "palm_two_fingers" or not h.force_closure:  # the 8-contact enumeration is the slow tier's
            lh = analyze_grasp(obj, g, measure="linf")
            lc = analyze_grasp(obj, g, backend="conic", measure="linf")
            assert lh.force_closure == lc.force_closure
            assert lc.quality == pytest.approx(lh.quality, rel=RTOL)


@pytest.mark.slow
def test_linf_on_a_tree_with_eight_contacts_is_the_same_on_both_backends():
    obj = icr_opt.load_object("palm_two_fingers")
    for g in _fc_grasps(obj, (1,)):
        h = analyze_grasp(obj, g, measure="linf")
        c = analyze_grasp(obj, g, backend="conic", measure="linf")
        assert c.quality == pytest.approx(h.quality, rel=RTOL)
