"""Issue 10 on the conic backend: it never hangs, never over-claims, keeps each contact, reports one Q.

The reproduction objects and grasps are in ``tests/data`` (``tiny_scaled``:
paper example 1 scaled by 1e-10; ``small_5link``: a 5-link chain whose
Q ≈ 4.6e-8 is tiny against its wrench scale).  Where Clarabel ends AlmostSolved
(``review_conic_almost_solved.json``), the margin, batched or not, is the exact LP optimum.
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import icr_opt
from icr_opt.analysis import analyze_grasp
from icr_opt.backends import conic, hull
from icr_opt.backends.conic import solver
from icr_opt.cone_rule import cone_zone_margins_closed_form
from icr_opt.icr import compute_icrs
from icr_opt.tolerance import DEFAULT, wrench_scale
from icr_opt.wrench import ContactSet, contact_set

try:
    from strategies import build_object, default_counts
except ImportError:  # pragma: no cover
    from tests.strategies import build_object, default_counts
from icr_opt.tolerance import SOLVER_SLACK

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


def _load(name):
    return icr_opt.load_object(str(DATA / f"{name}_object.json")), icr_opt.load_grasp(str(DATA / f"{name}_grasp.json"))


def _run(code: str, timeout: float = 300):
    """Run ``code`` in a fresh interpreter (a hang becomes a clear timeout failure, not a stuck suite)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT,
                         timeout=timeout, check=False)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- defect 1: no endless loop

def test_conic_quality_returns_on_the_tiny_scaled_repro():
    """Paper example 1 scaled by 1e-10: conic answered never; now it equals hull, in two Clarabel solves."""
    data = _run(f'''
import json, icr_opt
from icr_opt.analysis import analyze_grasp
from icr_opt.backends.conic import solver
obj = icr_opt.load_object({str(DATA / "tiny_scaled_object.json")!r})
g = icr_opt.load_grasp({str(DATA / "tiny_scaled_grasp.json")!r})
solver.clear_cache()
c = analyze_grasp(obj, g, backend="conic")
h = analyze_grasp(obj, g, backend="hull")
n = sum(v["solves"] for v in solver.cache_info().values())
print(json.dumps({{"fc": [c.force_closure, h.force_closure], "q": [c.quality, h.quality], "lower": c.q.lower,
                  "upper": c.q.upper, "solves": n}}))
''')
    assert data["fc"] == [True, True]
    qc, qh = data["q"]
    assert qh > 0 and abs(qc - qh) <= 1e-9 * qh
    assert data["lower"] <= qc <= data["upper"]
    assert data["solves"] <= 2      # one FC LP, one certifying support LP


def test_conic_quality_returns_on_a_box_with_tiny_friction():
    """A 2×1 box with μ = 1e-12, contacts 10, 160, 50, 210: a clear answer, the same as hull's."""
    data = _run('''
import json, icr_opt
from icr_opt.analysis import analyze_grasp
obj = icr_opt.load_object("rigid_box")
g = [(0, 10), (0, 160), (0, 50), (0, 210)]
out = {}
for be in ("hull", "conic"):
    try:
        r = analyze_grasp(obj, g, backend=be, mu=1e-12)
        out[be] = [bool(r.force_closure), float(r.quality), bool(r.fc.undecided)]
    except icr_opt.IcrError as exc:
        out[be] = str(exc)
print(json.dumps(out))
''')
    c, h = data["conic"], data["hull"]
    assert isinstance(c, list), c
    if not (c[2] or h[2]):                       # outside the band the verdicts agree
        assert c[0] == h[0]
    if c[0] and h[0]:
        assert abs(c[1] - h[1]) <= 1e-9 * h[1]


# --------------------------------------------------------------------------- defects 2 and 3

@pytest.fixture(scope="module")
def small5():
    obj, g = _load("small_5link")
    return obj, g


@pytest.mark.parametrize("fraction", [0.5, 0.9])
def test_conic_regions_keep_each_contact_and_equal_hull(small5, fraction):
    obj, g = small5
    for rule in ("primitive", "cone"):
        rc = compute_icrs(obj, g, fraction=fraction, rule=rule, backend="conic", allow_unreachable=True)
        rh = compute_icrs(obj, g, fraction=fraction, rule=rule, backend="hull", allow_unreachable=True)
        for a, b, (link, index) in zip(rc.regions, rh.regions, g.pairs()):
            assert index in a.indices.tolist(), (rule, link, index)
            assert np.array_equal(a.indices, b.indices), (rule, link)


def test_conic_cone_regions_keep_the_guarantee_at_their_end_points(small5):
    """Every grasp of region end points (the issue's failing grasp among them) has Q ≥ q up to a slack ≪ q."""
    obj, g = small5
    res = compute_icrs(obj, g, fraction=0.5, rule="cone", backend="conic", allow_unreachable=True)
    q = res.quality_threshold
    ends = [sorted({r.start, r.stop}) for r in res.regions]
    worst = np.inf
    for combo in itertools.product(*ends):
        pairs = [(r.link, int(i)) for r, i in zip(res.regions, combo)]
        worst = min(worst, hull.quality(contact_set(obj, pairs)).quality)
    assert worst >= q * (1 - DEFAULT.zone_rtol)


def test_lp_margins_never_exceed_the_exact_margins():
    """The conic margins are exact margins of wrenches of the cone: lower bounds, equal in practice."""
    rng = np.random.default_rng(11)
    for trial in range(6):
        d, m = 3 + trial % 3, 40
        G = rng.normal(size=(m, d, 2)) * 10.0 ** rng.uniform(-6, 3)
        zones = [rng.normal(size=(int(rng.integers(1, 5)), d)) for _ in range(3)]
        zones = [A / np.linalg.norm(A, axis=1)[:, None] for A in zones]
        mu = rng.uniform(0.1, 1.0)
        scale = wrench_scale(G.reshape(-1, d))
        q = 0.05 * scale
        for cone in ("polyhedral", "circular"):
            lp = conic.cone_zone_margins(G, mu, zones, q, cone=cone)
            cf = cone_zone_margins_closed_form(G, mu, zones, q)
            assert np.all(lp <= cf + 1e-13 * scale)
            assert np.max(cf - lp) <= 1e-9 * scale


# --------------------------------------------------------------------------- defect 4: one Q

@pytest.mark.parametrize("name", ["small_5link", "tiny_scaled"])
def test_conic_facets_equal_hull_facets_on_the_repros(name):
    """The brute-force list missed facets here (166 of 170; none at all for tiny_scaled)."""
    obj, g = _load(name)
    cs = contact_set(obj, g.pairs())
    fh, fc = hull.facets(cs), conic.facets(cs)
    assert fc.n_facets == fh.n_facets > 0
    assert np.array_equal(fc.vertices, fh.vertices)
    # the same planes: each conic facet has a hull facet with the same normal and offset
    scale = wrench_scale(cs.points)
    dist = np.abs(fc.normals @ fh.normals.T - 1) + np.abs(fc.offsets[:, None] - fh.offsets[None, :]) / scale
    assert np.all(dist.min(axis=1) < 1e-9) and np.all(dist.min(axis=0) < 1e-9)
    assert abs(fc.offsets.min() - fh.offsets.min()) <= 1e-9 * fh.offsets.min()


def test_conic_q0_of_regions_equals_certify_and_hull_on_a_6_link_chain():
    obj = build_object(["ellipse", "convex", "star", "ellipse", "convex", "ellipse"], 0.5, 21, 48)
    from icr_opt.search import find_fc_grasp

    g = find_fc_grasp(obj, contacts_per_link=default_counts(6), seed=3).grasp
    assert len(g.pairs()) == 8
    q_cert = analyze_grasp(obj, g, backend="conic").quality
    q_icr = compute_icrs(obj, g, fraction=0.5, backend="conic", allow_unreachable=True).quality
    q_hull = analyze_grasp(obj, g, backend="hull").quality
    assert abs(q_cert - q_hull) <= 1e-9 * q_hull
    assert abs(q_icr - q_hull) <= 1e-9 * q_hull


def test_cli_certify_and_solve_report_the_same_conic_q(small5, tmp_path):
    from icr_opt.cli import main

    obj_path, grasp_path = str(DATA / "small_5link_object.json"), str(DATA / "small_5link_grasp.json")
    out = tmp_path / "r.json"
    assert main(["solve", obj_path, "--grasp", grasp_path, "--backend", "conic", "--out", str(out), "--quiet",
                 "--allow-unreachable"]) == 0
    q_solve = json.loads(out.read_text())["quality"]
    obj, g = small5
    q_cert = analyze_grasp(obj, g, backend="conic").quality
    q_hull = analyze_grasp(obj, g, backend="hull").quality
    assert abs(q_solve - q_hull) <= 1e-9 * q_hull and abs(q_cert - q_hull) <= 1e-9 * q_hull


# --------------------------------------------------------------------------- property: scales 1e-9 … 1e3

def _scaled(cs: ContactSet, s: float) -> ContactSet:
    """The contact set of the object scaled by ``s`` (torque rows scale with lengths in the paper basis)."""
    G = np.array(cs.G, dtype=float)
    G[:, 2:, :] *= s
    return ContactSet.from_arrays(G, cs.mu)


def _check_scales(n_objects: int, scales):
    rng = np.random.default_rng(5)
    checked = 0
    for i in range(n_objects):
        n = int(rng.integers(1, 4))
        obj = build_object(["ellipse", "convex", "star"][: n] if n > 1 else ["convex"], float(rng.uniform(0.2, 1.0)),
                           100 + i, 40)
        counts = default_counts(n)
        links = np.repeat(np.arange(n), counts)
        pairs = list(zip(links.tolist(), rng.integers(0, 40, size=links.size).tolist()))
        base = contact_set(obj, pairs)
        for s in scales:
            cs = _scaled(base, float(s))
            solver.clear_cache()
            fc_c = conic.force_closure(cs)
            q_c = conic.quality(cs, fc=fc_c)
            solves = sum(v["solves"] for v in solver.cache_info().values())
            assert solves <= 2                     # bounded: one FC LP, one support LP
            fc_h = hull.force_closure(cs)
            if not (fc_c.undecided or fc_h.undecided):
                assert fc_c.force_closure == fc_h.force_closure, (i, s)
            if fc_c.force_closure and fc_h.force_closure:
                q_h = hull.quality(cs).quality
                assert abs(q_c.quality - q_h) <= 1e-9 * q_h, (i, s)
            checked += 1
    return checked


def test_conic_certify_is_bounded_and_agrees_with_hull_across_scales():
    assert _check_scales(4, [1e-9, 1e-5, 1e-2, 1.0, 1e3]) == 20


@pytest.mark.slow
def test_conic_certify_across_scales_sweep():
    assert _check_scales(40, np.logspace(-9, 3, 13)) == 40 * 13


def _almost_solved_sets():
    import json
    from pathlib import Path

    from icr_opt.wrench import ContactSet

    data = json.loads((Path(__file__).parent / "data" / "review_conic_almost_solved.json").read_text())
    return [ContactSet.from_arrays(np.array(v["G"]), v["mu"]) for k, v in sorted(data.items()) if k != "description"]


def _exact_margin(points):
    """The margin LP's optimum of column-normalized ``points`` (N, d), solved and proven exactly in numpy."""
    from icr_opt.certificates import _basis_vertex, _simplex_bases

    X = points / np.abs(points).max(axis=0)
    basis, found = _simplex_bases(X[None])
    ok, t, _, _ = _basis_vertex(X[None], basis)
    assert found[0] and ok[0]
    return float(t[0])


def test_batched_conic_margin_is_the_exact_optimum_where_clarabel_ends_almost_solved():
    from icr_opt import get_backend
    from icr_opt.backends.conic import fc as conic_fc

    for cs in _almost_solved_sets():
        exact = _exact_margin(cs.points)
        one = conic_fc.force_closure(cs)
        G = np.asarray(cs.G)[None]
        fc, _, margin, _, _, _ = get_backend("conic").certify_many(G, cs.points[None], float(cs.mu[0]), DEFAULT,
                                                                   chunk=32, compute_quality=False)
        assert bool(fc[0]) == one.force_closure and margin[0] == pytest.approx(exact, rel=1e-12)


def test_conic_margin_is_accurate_where_clarabel_ends_almost_solved():
    from icr_opt.backends.conic import fc as conic_fc

    for cs in _almost_solved_sets():
        exact = _exact_margin(cs.points)
        assert conic_fc.force_closure(cs).margin == pytest.approx(exact, rel=SOLVER_SLACK * DEFAULT.solver)

