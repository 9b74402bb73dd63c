"""The fast redundant-contact test gives the plain test's answers (issue 9: ICRs near the hull floor).

``redundant_contacts`` decides most contacts from the whole grasp's hull
(``redundancy_refuted``) and the rest by a Qhull estimate in the whole
grasp's margin coordinates; ``redundant_contacts_plain`` computes the
backend's Q of every grasp with one contact removed.  They must agree on
every grasp: built-in objects (chains, a tree, a loop, a prismatic joint,
frictionless contacts) and unseen random chains of random polygons and
ellipses, at several thresholds and friction coefficients.  The tests also
check that every shortcut was taken (refutations, estimates deciding both
ways), so that agreement is not trivially met by the plain fallback.
"""

from __future__ import annotations

import numpy as np
import pytest
from strategies import build_object, default_counts

import icr_opt
from icr_opt import IcrError
from icr_opt.backends import available_backends, get_backend
from icr_opt.icr import (
    compute_icrs,
    cyclic_run,
    make_region,
    primitive_zone_masks,
    qualifying_points,
    redundancy_refuted,
    redundant_contacts,
    redundant_contacts_plain,
    search_zones,
)
from icr_opt.search import find_fc_grasp
from icr_opt.tolerance import DEFAULT, zone_slack
from icr_opt.wrench import contact_set

HULL = get_backend("hull")
FRACTIONS = (0.2, 0.5, 0.9, 1.0)


def _grasps(obj, seeds, extra=0, rng=None):
    """FC grasps from the search, some with extra contacts (so that some contacts are redundant)."""
    rng = np.random.default_rng(0) if rng is None else rng
    out = []
    for seed in seeds:
        counts = list(obj.default_contacts or default_counts(obj.n_links))
        for _ in range(extra):
            counts[int(rng.integers(obj.n_links))] += 1
        try:
            out.append(find_fc_grasp(obj, counts, seed=seed).grasp)
        except IcrError:
            continue
    return out


def _compare(obj, grasps, stats, backend=HULL, fractions=FRACTIONS):
    for g in grasps:
        g = g.resolve(obj)
        cs = contact_set(obj, g.pairs())
        F = backend.facets(cs)
        q0 = float(F.offsets.min())
        for fraction in fractions:
            q = fraction * q0
            fast = redundant_contacts(obj, g, q, backend=backend, cs=cs, facets=F)
            plain = redundant_contacts_plain(obj, g, q, backend=backend)
            assert fast == plain, (obj.name, g.pairs(), fraction)
            # fast without the caller's hull: recomputed, same answer
            assert redundant_contacts(obj, g, q, backend=backend) == plain
            refuted = redundancy_refuted(cs.points, F, q)
            assert not any(r and p for r, p in zip(refuted, plain)), "a refuted contact is redundant"
            stats["refuted"] += int(np.sum(refuted))
            stats["open_true"] += sum(1 for r, p in zip(refuted, plain) if not r and p)
            stats["open_false"] += sum(1 for r, p in zip(refuted, plain) if not r and not p)


def _new_stats():
    return {"refuted": 0, "open_true": 0, "open_false": 0}


@pytest.mark.parametrize("name", ["paper_ex1", "paper_ex2", "paper_ex3", "paper_ex4", "rigid_box", "four_bar",
                                  "slider", "palm_two_fingers", "locked_triangle", "frictionless_polygon"])
def test_fast_redundancy_equals_plain_on_builtin_objects(name, examples):
    obj = examples[name]
    stats = _new_stats()
    _compare(obj, _grasps(obj, range(4)) + _grasps(obj, range(4, 7), extra=2), stats)
    assert stats["refuted"] + stats["open_true"] + stats["open_false"] > 0


def test_fast_redundancy_equals_plain_on_unseen_random_chains():
    stats = _new_stats()
    rng = np.random.default_rng(2024)
    shapes = ("convex", "star", "ellipse")
    for i in range(14):
        n = int(rng.integers(1, 5))
        kinds = tuple(shapes[j] for j in rng.integers(0, 3, n))
        mu = float(rng.choice([0.0, 0.3, 0.8, 5.0])) if i % 2 else float(rng.uniform(0.2, 1.0))
        obj = build_object(kinds, mu, int(rng.integers(2**31)), int(rng.integers(24, 60)), name=f"chain{i}")
        _compare(obj, _grasps(obj, range(2), rng=rng) + _grasps(obj, range(2, 4), extra=2, rng=rng), stats,
                 fractions=(0.3, 0.7, 1.0))
    # every path was taken: contacts refuted from the whole hull, and open contacts decided both ways
    assert stats["refuted"] > 100 and stats["open_true"] > 50 and stats["open_false"] > 50, stats


def test_fast_redundancy_at_wide_friction_cones(examples):
    """μ = 10³: each contact's primitives nearly opposite; hulls thin unless whitened."""
    stats = _new_stats()
    for name in ("paper_ex1", "rigid_box"):
        obj = examples[name].with_friction(1e3)
        _compare(obj, _grasps(obj, range(3), extra=1), stats)
    assert stats["refuted"] + stats["open_true"] + stats["open_false"] > 0


def test_refuted_contacts_are_below_the_bar_by_the_plain_quality(examples):
    """A refuted contact's remaining grasp has Q below the bar by more than the margin the proof claims."""
    obj = examples["paper_ex3"]
    seen = 0
    for g in _grasps(obj, range(5)):
        g = g.resolve(obj)
        cs = contact_set(obj, g.pairs())
        F = HULL.facets(cs)
        q = 0.5 * float(F.offsets.min())
        pairs = g.pairs()
        for c, r in enumerate(redundancy_refuted(cs.points, F, q)):
            if not r:
                continue
            rest = contact_set(obj, pairs[:c] + pairs[c + 1:])
            Q = HULL.quality(rest).quality
            s = float(np.max(np.linalg.norm(rest.points, axis=1)))
            assert Q < q - 2 * zone_slack(s, DEFAULT, solver=True)
            seen += 1
    assert seen > 5


def test_compute_icrs_flags_equal_plain_and_regions_do_not_depend_on_them(examples):
    obj = examples["paper_ex2"]
    for g in _grasps(obj, range(3), extra=2):
        res = compute_icrs(obj, g, fraction=0.4, redundant=True)
        bare = compute_icrs(obj, g, fraction=0.4)  # the default: flags not checked
        plain = redundant_contacts_plain(obj, res.grasp, res.quality_threshold, backend=HULL)
        assert [r.redundant for r in res.regions] == plain
        assert all(r.redundant is None for r in bare.regions)
        assert all(r.to_dict()["redundant"] is None for r in bare.regions)
        assert [r.indices.tolist() for r in res.regions] == [r.indices.tolist() for r in bare.regions]


@pytest.mark.skipif("conic" not in available_backends(), reason="conic backend not installed")
def test_fast_redundancy_equals_plain_on_the_conic_backend(examples):
    obj = examples["paper_ex1"]
    stats = _new_stats()
    _compare(obj, _grasps(obj, range(2), extra=1), stats, backend=get_backend("conic"), fractions=(0.5, 1.0))
    assert stats["refuted"] > 0


# --------------------------------------------------------------------------- friction 1e-8 … 1e6, structures, the band

FRICTIONS = (1e-8, 1e-3, 0.0, 0.3, 5.0, 1e3, 1e6)


def _objects_across_friction(examples):
    """Built-in chains, a tree, a closed chain, a prismatic joint and unseen random chains, at μ = 1e-8 … 1e6 and 0."""
    rng = np.random.default_rng(77)
    base = [examples[n] for n in ("paper_ex1", "paper_ex3", "paper_ex4", "rigid_box", "four_bar", "slider",
                                  "palm_two_fingers", "locked_triangle", "frictionless_polygon")]
    shapes = ("convex", "star", "ellipse")
    for i in range(4):
        n = int(rng.integers(1, 5))
        kinds = tuple(shapes[j] for j in rng.integers(0, 3, n))
        base.append(build_object(kinds, 0.5, int(rng.integers(2**31)), int(rng.integers(24, 48)), name=f"rnd{i}"))
    for j, obj in enumerate(base):
        yield obj.with_friction(FRICTIONS[j % len(FRICTIONS)])
        yield obj.with_friction(FRICTIONS[(j + 3) % len(FRICTIONS)])


_CASES: list = []


def _friction_cases(examples) -> list:
    """(object, resolved FC grasp) pairs over :func:`_objects_across_friction`, two seeds with one and two extra
    contacts each (searched once per session; short searches, so low-friction layouts that rarely close are skipped)."""
    if not _CASES:
        rng = np.random.default_rng(5)
        for obj in _objects_across_friction(examples):
            for seed, extra in ((0, 1), (1, 2)):
                counts = list(obj.default_contacts or default_counts(obj.n_links))
                for _ in range(extra):
                    counts[int(rng.integers(obj.n_links))] += 1
                try:
                    g = find_fc_grasp(obj, counts, seed=seed, max_iter=150).grasp
                except IcrError:
                    continue
                _CASES.append((obj, g.resolve(obj)))
    return _CASES


def test_fast_redundancy_equals_plain_across_friction_and_structures(examples):
    stats = _new_stats()
    for obj, g in _friction_cases(examples):
        _compare(obj, [g], stats, fractions=(0.3, 0.8, 1.0))
    assert stats["refuted"] > 100 and stats["open_true"] > 20 and stats["open_false"] > 0, stats


def test_fast_redundancy_equals_plain_at_the_band(examples):
    """q set to Q(R_c) itself, and within 1e-12 … 1e-5 of it: the fast test still answers as the plain one."""
    cases = 0
    for name in ("paper_ex1", "paper_ex2", "paper_ex3", "four_bar"):
        obj = examples[name]
        for g in _grasps(obj, range(2), extra=2):
            g = g.resolve(obj)
            pairs = g.pairs()
            cs = contact_set(obj, pairs)
            F = HULL.facets(cs)
            for c in range(len(pairs)):
                Qc = HULL.quality(contact_set(obj, pairs[:c] + pairs[c + 1:])).quality
                if not Qc > 0:
                    continue
                for delta in (-1e-5, -1e-9, 0.0, 1e-9, 1e-5):
                    q = Qc * (1.0 + delta)
                    assert redundant_contacts(obj, g, q, backend=HULL, cs=cs, facets=F) == \
                        redundant_contacts_plain(obj, g, q, backend=HULL), (name, pairs, c, delta)
                    cases += 1
    assert cases > 100


def test_refutation_is_a_proof_for_every_contact_it_names(examples):
    """Every contact redundancy_refuted names has Q(R_c) below the bar by more than the proof claims."""
    seen = 0
    for obj, g in _friction_cases(examples):
        pairs = g.pairs()
        cs = contact_set(obj, pairs)
        F = HULL.facets(cs)
        q = 0.7 * float(F.offsets.min())
        for c in np.flatnonzero(redundancy_refuted(cs.points, F, q)):
            rest = contact_set(obj, pairs[:c] + pairs[c + 1:])
            s = float(np.max(np.linalg.norm(rest.points, axis=1)))
            Q = HULL.quality(rest).quality
            assert not (Q > 0 and Q >= q - 2 * zone_slack(s, DEFAULT, solver=True)), (obj.name, pairs, c, Q, q)
            seen += 1
    assert seen > 50


# --------------------------------------------------------------------------- the region hot path


def _cyclic_run_reference(mask, start):
    m = mask.size
    if not mask[start]:
        return [], -1, -1
    if mask.all():
        return list(range(m)), (start + 1) % m, start
    first = last = start
    while mask[(first - 1) % m]:
        first = (first - 1) % m
    while mask[(last + 1) % m]:
        last = (last + 1) % m
    run = [(first + i) % m for i in range((last - first) % m + 1)]
    return sorted(run), first, last


def test_cyclic_run_matches_a_walk_along_the_contour():
    rng = np.random.default_rng(3)
    for _ in range(3000):
        m = int(rng.integers(1, 25))
        mask = rng.random(m) < rng.random()
        start = int(rng.integers(m))
        idx, first, last = cyclic_run(mask, start)
        ref, rf, rl = _cyclic_run_reference(mask, start)
        assert idx.tolist() == ref and (first, last) == (rf, rl)


def test_region_arc_length_is_the_sum_of_its_segments(examples):
    obj = examples["paper_ex2"]
    rng = np.random.default_rng(4)
    for _ in range(300):
        link = int(rng.integers(obj.n_links))
        pts = obj.links[link].points
        m = len(pts)
        size, start = int(rng.integers(1, m + 1)), int(rng.integers(m))
        r = make_region(obj, link, start, np.sort((start + np.arange(size)) % m), start, (start + size - 1) % m)
        steps = [np.hypot(*(pts[(start + i + 1) % m] - pts[(start + i) % m])) for i in range(size - 1 if size < m else m)]
        assert r.arc_length == pytest.approx(sum(steps), rel=1e-12, abs=0)


def test_primitive_zone_masks_equal_one_contact_at_a_time(examples):
    obj = examples["paper_ex3"]
    for g in _grasps(obj, range(3)):
        cs = contact_set(obj, g.pairs())
        F = HULL.facets(cs)
        zones = search_zones(F, cs.k)
        q, scale = 0.5 * float(F.offsets.min()), float(np.max(np.linalg.norm(cs.points, axis=1)))
        threshold = q - zone_slack(scale)
        for link in range(obj.n_links):
            on = [c for c, (lk, _) in enumerate(g.pairs()) if lk == link]
            prims = icr_opt.wrench.link_primitive_wrenches(obj, link)
            masks = primitive_zone_masks(prims, [zones[c] for c in on], threshold)
            for j, c in enumerate(on):
                expect = qualifying_points(prims, zones[c], q, scale, "primitive")
                assert np.array_equal(masks[:, j], expect)
                assert 0 < expect.sum() < expect.size  # a real test: some points in, some out


@pytest.mark.parametrize("name", ["box_3d", "hinged_3d", "drawer_3d"])
def test_mesh_flags_are_the_plain_test_on_the_pyramids(name):
    """On a mesh the one redundant-contact test (E = cone_edges rows per contact) gives the plain test's answers
    on the friction pyramids by the hull backend, whatever backend the regions used."""
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object(name)
    seen = 0
    for seed in (0, 1):
        g = icr_opt.find_fc_grasp(obj, seed=seed).grasp
        link = g.pairs()[0][0]
        extra = g.pairs() + [(link, int(np.random.default_rng(seed).integers(obj.links[link].size)))]
        for pairs in (g, extra):
            for backend in ("hull", "conic"):
                try:
                    res = compute_icrs(obj, pairs, fraction=0.3, backend=backend, redundant=True)
                except IcrError:
                    continue
                flags = [r.redundant for r in res.regions]
                assert flags == redundant_contacts_plain(obj, res.grasp, res.quality_threshold, backend=HULL)
                seen += sum(flags)
    assert seen > 0  # some contact was redundant: the test is not met by "never redundant" alone


def test_mesh_flags_follow_the_pyramid_edges_asked():
    """The public tests build their contact sets with the ``cone_edges`` asked (not the default 8): with 4 edges
    they give the flags ``compute_icrs(cone_edges=4)`` gives, where the 8-edge flags differ on some grasp."""
    pytest.importorskip("trimesh")
    obj = icr_opt.load_object("box_3d")
    differ = 0
    for seed in (2, 3):
        g = icr_opt.find_fc_grasp(obj, [6], seed=seed, cone_edges=4).grasp
        res = compute_icrs(obj, g, cone_edges=4, redundant=True)
        flags = [r.redundant for r in res.regions]
        q = res.quality_threshold
        assert redundant_contacts(obj, res.grasp, q, cone_edges=4) == flags
        assert redundant_contacts(obj, res.grasp, q, cone_edges=4, shortcuts=False) == flags
        assert redundant_contacts_plain(obj, res.grasp, q, cone_edges=4) == flags
        differ += redundant_contacts(obj, res.grasp, q) != flags
    assert differ  # the edge count matters on these grasps, so the test can fail
