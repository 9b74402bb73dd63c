"""The Backend protocol, the registry, and the hot-path shortcuts that must not change any answer."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from icr_opt import cli
from icr_opt.analysis import analyze_grasp
from icr_opt.backends import BACKENDS, available_backends, backend_names, get_backend
from icr_opt.backends import hull as hull_module
from icr_opt.backends.base import Backend, facet_margins
from icr_opt.icr import RULES, WHOLE_LINK_BELOW, compute_icrs, cyclic_run, qualifying_points, search_zones
from icr_opt.model import link_from_ellipse, serial_object
from icr_opt.search import find_fc_grasp
from icr_opt.tolerance import DEFAULT, numerical_rank, numerical_span, wrench_scale
from icr_opt.wrench import ContactSet, contact_set, link_primitive_wrenches, link_wrench_maps

REPO = Path(__file__).resolve().parents[1]


class CountingBackend:
    """A Backend that delegates to hull and counts what it is asked."""

    name = "counting"
    requirement = "scipy"
    certificates = False
    exact_circular = False
    cheap_facets = True
    numerical_solver = False

    def __init__(self):
        self.hull = get_backend("hull")
        self.calls = {"facets": 0, "force_closure": 0, "is_force_closure": 0, "quality": 0, "cone_zone_hits": 0}
        self.quality_got_fc = []

    def facets(self, cs, tol=DEFAULT):
        self.calls["facets"] += 1
        return self.hull.facets(cs, tol)

    def force_closure(self, cs, tol=DEFAULT, F=None):
        self.calls["force_closure"] += 1
        return self.hull.force_closure(cs, tol, F)

    def is_force_closure(self, cs, tol=DEFAULT, F=None):
        self.calls["is_force_closure"] += 1
        return self.hull.is_force_closure(cs, tol, F)

    def quality(self, cs, tol=DEFAULT, F=None, fc=None):
        self.calls["quality"] += 1
        self.quality_got_fc.append(fc is not None)
        return self.hull.quality(cs, tol, F, fc=fc)

    def cone_zone_hits(self, G, mu, zones, threshold, scale, tol=DEFAULT, primitives=None):
        self.calls["cone_zone_hits"] += 1
        return self.hull.cone_zone_hits(G, mu, zones, threshold, scale, tol, primitives)


@pytest.mark.parametrize("name", available_backends())
def test_registry_hands_out_backend_objects(name):
    be = get_backend(name)
    assert isinstance(be, Backend)
    assert be.name == name and be.NAME == name
    assert get_backend(be) is be
    assert isinstance(be.certificates, bool) and isinstance(be.cheap_facets, bool)


def test_capability_flags_say_what_each_backend_does():
    hull = get_backend("hull")
    assert hull.cheap_facets and not hull.certificates and not hull.exact_circular and not hull.numerical_solver
    if "conic" in available_backends():
        conic = get_backend("conic")
        assert conic.certificates and conic.exact_circular and not conic.cheap_facets
        # its cone-rule margins and Q are checked exactly (witness wrenches, incremental hull)
        assert not conic.numerical_solver


def test_hull_module_still_resolves_to_its_backend():
    assert get_backend(hull_module) is hull_module.BACKEND is get_backend("hull")


def test_unknown_backend_is_refused():
    from icr_opt.errors import BackendNotFound

    with pytest.raises(BackendNotFound):
        get_backend("qhull9")
    with pytest.raises(BackendNotFound):
        get_backend(42)


def test_analysis_search_and_icrs_dispatch_through_the_given_backend(examples):
    obj = examples["paper_ex4"]
    be = CountingBackend()
    s_ref = find_fc_grasp(obj, seed=3)
    s = find_fc_grasp(obj, seed=3, backend=be)
    assert s.grasp.pairs() == s_ref.grasp.pairs() and s.iterations == s_ref.iterations
    assert be.calls["facets"] >= s.iterations + 1 and be.calls["is_force_closure"] >= s.iterations + 1

    be = CountingBackend()
    a = analyze_grasp(obj, s.grasp, backend=be)
    ref = analyze_grasp(obj, s.grasp)
    assert a.backend == "counting" and a.quality == ref.quality and a.force_closure == ref.force_closure
    assert be.calls["force_closure"] == 1, "FC is decided once per analyze_grasp"
    assert be.quality_got_fc == [True]

    be = CountingBackend()
    r = compute_icrs(obj, s.grasp, rule="cone", backend=be)
    r_ref = compute_icrs(obj, s.grasp, rule="cone")
    assert r.backend == "counting"
    assert [x.indices.tolist() for x in r.regions] == [x.indices.tolist() for x in r_ref.regions]
    assert be.calls["cone_zone_hits"] >= len(s.grasp)


def test_cli_choices_come_from_the_registry_and_the_rules(monkeypatch, capsys):
    parser = cli._parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    for cmd in ("certify", "solve", "verify", "batch"):
        backend = next(a for a in sub[cmd]._actions if a.dest == "backend")
        both = ("both",) if cmd in ("certify", "batch") else ()  # hull and conic side by side
        assert tuple(backend.choices) == backend_names() + both
        assert backend_names() == tuple(BACKENDS)
    rule = next(a for a in sub["solve"]._actions if a.dest == "rule")
    assert tuple(rule.choices) == RULES
    monkeypatch.setitem(BACKENDS, "extra", ("icr_opt.backends.hull", "scipy"))
    sub = next(a for a in cli._parser()._actions if a.dest == "command").choices
    assert "extra" in next(a for a in sub["certify"]._actions if a.dest == "backend").choices


# --------------------------------------------------------------------------- hot paths give the same answers


def _unique_rows_reference(inc: np.ndarray) -> np.ndarray:
    _, keep = np.unique(inc, axis=0, return_index=True)
    return np.sort(keep)


@pytest.mark.parametrize("n_cols", [1, 7, 8, 63, 64, 65, 200])
def test_one_key_per_row_merges_exactly_the_equal_rows(n_cols):
    rng = np.random.default_rng(n_cols)
    base = rng.random((12, n_cols)) < 0.3
    inc = base[rng.integers(0, 12, size=60)]  # many repeated rows
    inc[0] = False
    _, keep = np.unique(hull_module._row_keys(inc), return_index=True)
    assert np.array_equal(np.sort(keep), _unique_rows_reference(inc))


def _random_sets(examples, n=40):
    rng = np.random.default_rng(7)
    for name, obj in examples.items():
        for _ in range(n // len(examples) + 1):
            pairs = [(l, int(rng.integers(obj.links[l].size))) for l in range(obj.n_links) for _ in range(2)]
            yield contact_set(obj, pairs)


def test_facet_margins_read_off_qhull_equal_the_recomputed_ones(examples):
    for cs in _random_sets(examples):
        F = hull_module.compute_facets(cs.points)
        if F.n_facets:
            assert F.margins is not None
            assert np.allclose(F.margins, facet_margins(cs.points, F), rtol=1e-12, atol=1e-15)


def test_fc_verdict_without_rank_svd_equals_the_full_test(examples):
    n_fc = 0
    for cs in _random_sets(examples, 80):
        F = hull_module.compute_facets(cs.points)
        margin, rank, _ = hull_module.fc_margin(cs.points, F)
        full = rank == cs.dim and margin > DEFAULT.margin
        assert hull_module.is_force_closure(cs.points, F) == full
        assert get_backend("hull").is_force_closure(cs, DEFAULT, F) == full
        if F.n_facets:
            assert rank == hull_module.linear_rank(cs.points) or not full
        n_fc += full
    assert n_fc > 0


def test_a_numerically_rank_deficient_grasp_is_never_force_closure():
    """The margin coordinates whiten only full-rank points: a hull flat below rank_rtol stays not FC."""
    rng = np.random.default_rng(1)
    for eps in (1e-11, 1e-13):
        base = rng.normal(size=(12, 3))
        base -= base.mean(axis=0)  # the origin well inside the 3-D hull
        # 4th coordinate = 1st + noise far below rank_rtol: flat in a direction no column scaling undoes
        points = np.column_stack([base, base[:, 0] + eps * rng.normal(size=12)])
        F = hull_module.compute_facets(points, DEFAULT)
        assert not hull_module.is_force_closure(points, F, DEFAULT)
        margin, rank, _ = hull_module.fc_margin(points, F, DEFAULT)
        assert rank < 4 and not (rank == 4 and margin > DEFAULT.margin)
    # thin (1e-6) but of full rank: FC, and decided so in the whitened margin coordinates
    wide = np.column_stack([base, base[:, 0]])
    wide = np.vstack([wide, [0, 0, 0, 1e-6], [0, 0, 0, -1e-6]])
    assert hull_module.is_force_closure(wide, hull_module.compute_facets(wide, DEFAULT), DEFAULT)


def test_numerical_rank_helpers_agree():
    rng = np.random.default_rng(0)
    for r in range(0, 5):
        X = rng.normal(size=(9, r)) @ rng.normal(size=(r, 5)) if r else np.zeros((9, 5))
        rank, V = numerical_span(X, 1e-9)
        assert rank == numerical_rank(X, 1e-9) == r
        assert V.shape == (5, 5) and np.allclose(X @ V[:, rank:], 0, atol=1e-9)


def test_link_arrays_are_computed_once_and_read_only(examples):
    obj = examples["paper_ex2"]
    P = link_primitive_wrenches(obj, 1)
    assert link_primitive_wrenches(obj, 1) is P and not P.flags.writeable
    assert link_wrench_maps(obj, 1) is link_wrench_maps(obj, 1)
    P2 = link_primitive_wrenches(obj, 1, mu=2 * obj.friction)
    assert P2 is not P and not np.allclose(P2, P)
    with pytest.raises(ValueError):
        P[0, 0, 0] = 1.0


def test_contact_set_slices_match_the_link_arrays(examples):
    obj = examples["paper_ex3"]
    pairs = [(0, 3), (2, 140), (1, 0), (3, 77), (0, 149)]
    cs = contact_set(obj, pairs)
    for c, (l, j) in enumerate(pairs):
        assert np.array_equal(cs.primitives[c], link_primitive_wrenches(obj, l)[j])
    cs2 = ContactSet.with_primitives(cs.G, cs.mu, cs.primitives)
    assert np.array_equal(cs2.points, cs.points)


def _chain(m):
    links = [link_from_ellipse([1.5 + 3 * i, 0.0], [1.8, 0.6], 0.0, m) for i in range(3)]
    return serial_object(links, [[3.0 * i, 0.0] for i in range(4)], 0.5, f"chain-{m}")


@pytest.mark.parametrize("rule", RULES)
def test_growing_windows_equal_testing_every_point(rule):
    obj = _chain(3 * WHOLE_LINK_BELOW)  # windows are grown on links this large
    g = find_fc_grasp(obj, seed=1).grasp
    res = compute_icrs(obj, g, fraction=0.3, rule=rule)
    cs = contact_set(obj, g.pairs())
    F = hull_module.facets(cs)
    zones = search_zones(F, cs.k)
    q = 0.3 * float(F.offsets.min())
    for c, (link, index) in enumerate(g.pairs()):
        mask = qualifying_points(link_primitive_wrenches(obj, link), zones[c], q, wrench_scale(cs.points), rule,
                                 "hull", link_wrench_maps(obj, link), obj.friction)
        idx, first, last = cyclic_run(mask, index)
        assert res.regions[c].indices.tolist() == idx.tolist()
        assert (res.regions[c].start, res.regions[c].stop) == (first, last)


# --------------------------------------------------------------------------- no side effects at import


def _python(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter on this checkout, with no matplotlib backend preset."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("MPLBACKEND", None)
    env.pop("DISPLAY", None)
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)


def test_importing_the_library_sets_no_process_state():
    code = (
        "import os, sys\n"
        "calls = []\n"
        "real = os.umask\n"
        "os.umask = lambda *a: calls.append(a) or real(*a)\n"
        "import icr_opt, icr_opt.io, icr_opt.plotting, icr_opt.icr, icr_opt.search, icr_opt.cli\n"
        "assert not calls, calls\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
        "print('ok')\n"
    )
    out = _python(code)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_atomic_writes_never_touch_the_umask(tmp_path, monkeypatch):
    from icr_opt import io

    umask = os.umask(0o027)
    os.umask(umask)

    def refuse(*args):
        raise AssertionError("os.umask called")

    try:
        os.umask(0o027)
        monkeypatch.setattr(os, "umask", refuse)
        io.write_atomic(tmp_path / "a.json", "{}\n")
        mode = (tmp_path / "a.json").stat().st_mode & 0o777
    finally:
        monkeypatch.undo()
        os.umask(umask)
    assert mode == 0o666 & ~0o027
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_drawing_leaves_the_matplotlib_backend_alone():
    code = (
        "import matplotlib\n"
        "matplotlib.use('svg')\n"
        "import icr_opt, icr_opt.plotting as P\n"
        "from icr_opt.icr import compute_icrs\n"
        "from icr_opt.search import find_fc_grasp\n"
        "obj = icr_opt.load_object('paper_ex1')\n"
        "s = find_fc_grasp(obj, seed=0)\n"
        "P.figure_solution(obj, s.initial_grasp, compute_icrs(obj, s.grasp))\n"
        "print(matplotlib.get_backend())\n"
    )
    out = _python(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().lower() == "svg"
