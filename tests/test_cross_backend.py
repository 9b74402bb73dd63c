"""Hull (Qhull) against conic (LP/SOCP, Clarabel) on the built-in examples.

This is the hull-vs-LP comparison users copy into their CI: over more than
a thousand grasps — random ones (FC and not), FC grasps from the search, and
near-degenerate ones (contacts slid to the boundary of force closure,
coincident contacts) — the FC verdicts must agree except where *both*
backends report a margin inside the shared tolerance band, and Q must agree
to 1e-6 relative.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import icr_opt
from icr_opt.backends import conic, hull
from icr_opt.cli import main
from icr_opt.icr import compute_icrs, verify_icrs
from icr_opt.search import default_contacts_per_link, find_fc_grasp
from icr_opt.wrench import contact_set

EXAMPLES = list(icr_opt.builtin_examples())


def _random_grasps(obj, n, rng):
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    sizes = np.array([l.size for l in obj.links])
    return [list(zip(links.tolist(), rng.integers(0, sizes[links]).tolist())) for _ in range(n)]


def _near_degenerate(obj, rng, n):
    """Grasps next to the FC boundary: slide one contact of an FC grasp until FC is lost (keep both sides)."""
    out = []
    for seed in range(n):
        g = find_fc_grasp(obj, seed=seed).grasp.pairs()
        c = int(rng.integers(len(g)))
        link, idx = g[c]
        m = obj.links[link].size
        prev = g
        for step in range(1, m):
            trial = list(g)
            trial[c] = (link, (idx + step) % m)
            if not hull.force_closure(contact_set(obj, trial)).force_closure:
                out += [prev, trial]  # last FC grasp and first non-FC one
                break
            prev = trial
        dup = list(g)
        dup[(c + 1) % len(g)] = g[c] if g[(c + 1) % len(g)][0] == g[c][0] else dup[(c + 1) % len(g)]
        out.append(dup)  # coincident contacts where the links allow it
    return out


@pytest.fixture(scope="module")
def grasp_pool():
    rng = np.random.default_rng(2026)
    pool = []
    for name in EXAMPLES:
        obj = icr_opt.load_object(name)
        pool += [(name, g) for g in _random_grasps(obj, 130, rng)]
        pool += [(name, find_fc_grasp(obj, seed=s).grasp.pairs()) for s in range(20)]
        pool += [(name, g) for g in _near_degenerate(obj, rng, 12)]
    return pool


def test_pool_is_large_and_mixed(grasp_pool):
    fc = [hull.force_closure(contact_set(icr_opt.load_object(n), g)).force_closure for n, g in grasp_pool]
    assert len(grasp_pool) >= 1000
    assert 0.2 < np.mean(fc) < 0.8  # both kinds well represented


@pytest.mark.parametrize("cone", ["polyhedral", "circular"])
def test_fc_verdicts_agree_outside_the_shared_band(grasp_pool, cone):
    objs = {n: icr_opt.load_object(n) for n in EXAMPLES}
    disagreements, undecided = [], 0
    for name, g in grasp_pool:
        cs = contact_set(objs[name], g)
        h, c = hull.force_closure(cs), conic.force_closure(cs, cone=cone)
        if h.force_closure != c.force_closure:
            if h.undecided and c.undecided:
                undecided += 1
            else:
                disagreements.append((name, g, h.margin, c.margin))
    assert disagreements == []
    assert undecided <= 0.05 * len(grasp_pool)


def test_quality_agrees_to_1e_6_relative(grasp_pool):
    objs = {n: icr_opt.load_object(n) for n in EXAMPLES}
    worst, n_fc = 0.0, 0
    for name, g in grasp_pool:
        cs = contact_set(objs[name], g)
        qh = hull.quality(cs)
        if not qh.force_closure or hull.force_closure(cs).undecided:
            continue
        qc = conic.quality(cs)
        n_fc += 1
        assert qc.lower <= qc.quality <= qc.upper
        rel = abs(qc.quality - qh.quality) / qh.quality
        worst = max(worst, rel)
        assert rel <= 1e-6, (name, g, qh.quality, qc.quality)
        # the attaining hyperplane supports every primitive wrench
        assert np.max(cs.points @ qc.normal) <= qc.upper * (1 + 1e-9) + 1e-12
    assert n_fc >= 300


def test_certificates_check_without_the_solver(grasp_pool):
    objs = {n: icr_opt.load_object(n) for n in EXAMPLES}
    for name, g in grasp_pool[::5]:
        cs = contact_set(objs[name], g)
        r = conic.force_closure(cs)
        if r.force_closure:
            chk = conic.check_fc_certificate(cs.points, r.multipliers)
            assert chk["residual"] < 1e-7 and chk["min_multiplier"] > 0
        elif r.rank == cs.dim and r.margin > 0:
            continue  # inside the band: no exact separating direction exists
        else:
            assert conic.check_separating_direction(cs.points, r.direction)["max_dot"] <= 1e-7


@pytest.mark.parametrize("name", EXAMPLES)
def test_cone_rule_contains_primitive_and_keeps_the_guarantee(name):
    """All 50 seeds with the closed form; LPs (conic) must give the same regions on every seed
    whose grasp has distinct contacts."""
    obj = icr_opt.load_object(name)
    compared = 0
    for seed in range(50):
        g = find_fc_grasp(obj, seed=seed).grasp
        prim = compute_icrs(obj, g, rule="primitive")
        cone = compute_icrs(obj, g, rule="cone")
        for p, c in zip(prim.regions, cone.regions):
            assert set(p.indices.tolist()) <= set(c.indices.tolist())
            assert c.contains(c.contact_index)
        v = verify_icrs(obj, cone, samples=10, endpoint_cap=32, seed=seed)
        assert v.failures == 0, (seed, v.worst_quality, v.threshold)
        if len(set(g.pairs())) < len(g.pairs()):
            # a contact repeated: its coincident primitives are one hull vertex, which the two
            # backends may give to either copy (both valid), so the regions may differ
            continue
        compared += 1
        lp = compute_icrs(obj, g, rule="cone", backend="conic")
        assert [r.indices.tolist() for r in lp.regions] == [r.indices.tolist() for r in cone.regions]
    assert compared >= 45


def test_cli_certify_conic_json_prints_the_certificate(tmp_path, capsys):
    obj = icr_opt.load_object("paper_ex2")
    fc = find_fc_grasp(obj, seed=4).grasp
    (tmp_path / "fc.json").write_text(json.dumps(fc.to_dict()))
    (tmp_path / "bad.json").write_text(json.dumps({"contacts": [{"link": 0, "index": 0}, {"link": 0, "index": 1},
                                                                {"link": 1, "index": 0}, {"link": 2, "index": 0}]}))
    assert main(["certify", "paper_ex2", str(tmp_path / "fc.json"), "--backend", "conic", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["force_closure"] is True and out["backend"] == "conic"
    lam = np.array(out["certificate"]["multipliers"])
    assert out["certificate"]["kind"] == "multipliers" and lam.min() > 0
    cs = contact_set(obj, fc.pairs())
    assert conic.check_fc_certificate(cs.points, lam)["residual"] < 1e-7
    assert out["quality"] == pytest.approx(hull.quality(cs).quality, rel=1e-6)
    assert main(["certify", "paper_ex2", str(tmp_path / "bad.json"), "--backend", "conic", "--json",
                 "--allow-unreachable"]) == 0  # (1, 0) lies inside link 2; only FC is tested here
    out = json.loads(capsys.readouterr().out)
    assert out["force_closure"] is False and out["certificate"]["kind"] == "separating_direction"
    u = np.array(out["certificate"]["direction"])
    bad = contact_set(obj, [(0, 0), (0, 1), (1, 0), (2, 0)])
    assert np.max(bad.points @ u) <= 1e-7 * np.linalg.norm(u) * np.abs(bad.points).max()
