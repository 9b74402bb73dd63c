"""Per-vertex tables built row by row (``icr_opt.mesh_tables``, ``wrench3d.lazy_force_maps``/``lazy_pyramids``):
the same numbers as the full tables, the same regions and certificates, and only the rows a growth touches.

Also: a batch run on a pool started before the jobs were read (``jobs.start_workers``) gives the lines of a
run in this process.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from icr_opt import analyze_grasp, wrench3d
from icr_opt.icr import compute_icrs
from icr_opt.io.objects3d import object3d_from_dict
from icr_opt.mesh_tables import LazyRows, ring_expansion
from icr_opt.search_mesh import find_fc_grasp_3d
from icr_opt.wrench3d import lazy_force_maps, lazy_pyramids, link_force_maps, link_pyramids

pytest.importorskip("trimesh")  # the cans are trimesh primitives

#: The lazy tables' threshold in these tests: a 20,482-vertex link is above it (the default is larger, and an
#: 80,000-vertex link costs seconds to build).
THRESHOLD = 10_000


@pytest.fixture(autouse=True)
def _lazy_above_threshold(monkeypatch):
    monkeypatch.setattr(wrench3d, "LAZY_TABLES_ABOVE", THRESHOLD)


def _can(subdivisions: int):
    return object3d_from_dict({"dim": 3, "friction": 0.5, "name": "can",
                               "links": [{"cylinder": {"radius": 0.35, "height": 1.2, "sections": 40},
                                          "subdivisions": subdivisions}]})


@pytest.fixture(scope="module")
def big():
    """A 20,482-vertex can (above THRESHOLD) and an FC grasp of 4 contacts on it."""
    obj = _can(4)
    assert obj.links[0].size > THRESHOLD
    return obj, find_fc_grasp_3d(obj, [4], seed=0).grasp


def test_lazy_rows_compute_each_row_once_in_request_order():
    calls = []

    def square(idx):
        calls.append(idx.tolist())
        return np.stack([idx * idx, -idx], axis=1).astype(float)

    t = LazyRows(10, (2,), square)
    assert t[[3, 1, 3]].tolist() == [[9, -3], [1, -1], [9, -3]]
    assert t[np.array([1, 4])].tolist() == [[1, -1], [16, -4]]
    assert calls == [[1, 3], [4]] and t.computed == 3 and len(t) == 10


def test_lazy_rows_expand_a_miss_to_the_next_rings():
    # a path graph 0 - 1 - ... - 9: a miss at 4 computes 2..6 (two rings), a later miss at 7 computes 7..9
    edges = [(i, i + 1) for i in range(9)] + [(i + 1, i) for i in range(9)]
    edges.sort()
    indptr = np.searchsorted([a for a, _ in edges], np.arange(11))
    indices = np.array([b for _, b in edges])
    calls = []
    t = LazyRows(10, (), lambda idx: calls.append(idx.tolist()) or idx.astype(float),
                 ring_expansion(indptr, indices, rings=2))
    assert t[[4]].tolist() == [4.0] and t[[3, 5]].tolist() == [3.0, 5.0]
    assert t[[7]].tolist() == [7.0]
    assert calls == [[2, 3, 4, 5, 6], [7, 8, 9]]


def test_lazy_rows_are_the_full_tables_rows(big):
    obj, _ = big
    fresh = _can(4)
    rows = np.array([0, 7, 5000, obj.links[0].size - 1, 7])
    G, P = lazy_force_maps(fresh, 0), lazy_pyramids(fresh, 0, 0.5, 8)
    assert isinstance(G, LazyRows) and isinstance(P, LazyRows)
    assert np.array_equal(G[rows], link_force_maps(obj, 0)[rows])
    assert np.array_equal(P[rows], link_pyramids(obj, 0, 0.5, 8)[rows])
    assert lazy_force_maps(obj, 0) is link_force_maps(obj, 0)  # a full table already built is used as it is


def test_small_links_keep_full_tables():
    obj = _can(2)
    assert obj.links[0].size <= THRESHOLD
    assert lazy_force_maps(obj, 0) is link_force_maps(obj, 0)
    assert lazy_pyramids(obj, 0, 0.5, 8) is link_pyramids(obj, 0, 0.5, 8)


@pytest.mark.parametrize("rule", ["primitive", "cone"])
def test_regions_and_quality_identical_with_lazy_and_full_tables(big, rule):
    obj, grasp = big
    lazy_obj = _can(4)
    lazy = compute_icrs(lazy_obj, grasp, rule=rule)
    link_force_maps(obj, 0), link_pyramids(obj, 0, obj.friction, 8)  # the full tables, as before
    full = compute_icrs(obj, grasp, rule=rule)
    assert lazy.quality == full.quality and lazy.quality_threshold == full.quality_threshold
    for a, b in zip(lazy.regions, full.regions):
        assert np.array_equal(a.indices, b.indices)
    touched = lazy_force_maps(lazy_obj, 0).computed
    assert sum(len(r.indices) for r in lazy.regions) <= touched < obj.links[0].size // 4
    assert analyze_grasp(lazy_obj, grasp).quality == analyze_grasp(obj, grasp).quality


def test_batch_on_a_pool_started_early_gives_the_in_process_lines(tmp_path):
    from icr_opt.jobs import JobDefaults, ResultLog, read_jobs, run_batch, start_workers, strip_timings

    jobs_path = tmp_path / "jobs.jsonl"
    grasps = [[(0, 17), (0, 120), (1, 40), (1, 120)], [(0, 3), (0, 90), (1, 10), (1, 70)], [(0, 1), (1, 2)]]
    jobs_path.write_text("".join(json.dumps({"id": k, "object": "paper_ex1", "grasp": {"contacts": [
        {"link": a, "index": b} for a, b in g]}}) + "\n" for k, g in enumerate(grasps)), encoding="utf-8")
    lines = {}
    for name, workers in (("one", 1), ("pool", 2)):
        pool = start_workers(2) if workers > 1 else None
        try:
            log = ResultLog(tmp_path / f"{name}.jsonl")
            summary = run_batch(read_jobs(jobs_path), log, JobDefaults(), workers=workers, pool=pool)
            log.finish()
        finally:
            if pool is not None:
                pool.shutdown()
        assert summary.ran == 3 and summary.where == ("this process" if workers == 1 else "a pool of 2 processes")
        lines[name] = sorted(json.dumps(strip_timings(json.loads(t)), sort_keys=True)
                             for t in (tmp_path / f"{name}.jsonl").read_text(encoding="utf-8").splitlines())
    assert lines["one"] == lines["pool"]
