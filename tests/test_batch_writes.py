"""How ``icr-opt batch`` reads certify jobs and writes results: per chunk, same lines as the general path."""

from __future__ import annotations

import json

import numpy as np
import pytest

import icr_opt
import icr_opt.jobs as jobs_mod
from icr_opt.jobs import Job, JobDefaults, run_chunk
from icr_opt.jobs import run as jobs_run


def _job(i, grasp, **extra):
    return Job(i, i + 1, {"id": i, "object": "paper_ex1", "grasp": grasp, **extra}, "t", "paper_ex1")


def _grasps(n, seed=0):
    obj = icr_opt.load_object("paper_ex1")
    rng = np.random.default_rng(seed)
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    return [{"contacts": [{"link": a, "index": int(rng.choice(reach[a]))} for a in (0, 0, 1, 1)]} for _ in range(n)]


def test_plain_grasps_read_fast_give_the_lines_of_the_general_reader(monkeypatch):
    """Plain {"link", "index"} contacts skip the Grasp objects; every other form goes the general way, same lines."""
    obj = icr_opt.load_object("paper_ex1")
    buried = int(np.flatnonzero(~obj.reachable(0))[0]) if not obj.reachable(0).all() else None
    plain = _grasps(6)
    odd = [
        {"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 120}, {"link": 1, "index": 40},
                      {"link": 1, "point": [0.0, 0.0]}]},                         # a point contact: snapped
        {"name": "g", "contacts": plain[0]["contacts"]},                           # a named grasp
        {"contacts": [{"link": True, "index": 3}, {"link": 1, "index": 4}]},       # a bool link: refused
        {"contacts": [{"link": 0, "index": 10 ** 6}, {"link": 1, "index": 4}]},     # index out of range
        {"contacts": [{"link": 2, "index": 1}, {"link": 1, "index": 4}]},          # no such link
        {"contacts": []},
        {"contacts": [{"link": 0, "index": 1.0}, {"link": 1, "index": 4}]},        # a float index
        {"grasp": {"contacts": plain[1]["contacts"]}},                             # a result's grasp
    ]
    if buried is not None:
        odd.append({"contacts": [{"link": 0, "index": buried}] + plain[2]["contacts"][1:]})
    jobs = [_job(i, g) for i, g in enumerate(plain + odd)]
    fast = run_chunk(jobs, JobDefaults())
    monkeypatch.setattr(jobs_run, "_plain_pairs", lambda data, tables: None)
    general = run_chunk(jobs, JobDefaults())
    assert fast == general
    assert sum("error" in r for r in fast) >= 5 and sum("error" not in r for r in fast) >= 8


def test_jobs_of_a_chunk_share_options_only_when_their_fields_are_equal_in_type_too():
    """mu = 1 is friction 1; mu = true is refused, even after a job with mu = 1 in the same chunk."""
    g = _grasps(1)[0]
    out = run_chunk([_job(0, g, mu=1), _job(1, g, mu=True), _job(2, g, mu=1.0)], JobDefaults())
    assert "error" not in out[0] and "error" not in out[2]
    assert out[1]["error"]["type"] == "InputError" and "mu" in out[1]["error"]["message"]
    assert {k: v for k, v in out[0].items() if k != "id"} == {k: v for k, v in out[2].items() if k != "id"}


def test_certify_results_are_written_once_per_default_chunk(tmp_path):
    """Default chunks: DEFAULT_CERTIFY_CHUNK certify jobs each; each chunk's lines are on disk (one write) when progress moves."""
    out = tmp_path / "o.jsonl"
    n = jobs_mod.DEFAULT_CERTIFY_CHUNK + 40
    jobs = [_job(i, g) for i, g in enumerate(_grasps(n, seed=1))]
    log = jobs_mod.ResultLog(out)
    steps, written = [], []

    def progress(k):
        steps.append(k)
        written.append(out.read_bytes().count(b"\n"))

    jobs_mod.run_batch(jobs, log, progress=progress, flush_seconds=3600)
    log.finish()
    assert steps == [jobs_mod.DEFAULT_CERTIFY_CHUNK, 40]
    assert written == [jobs_mod.DEFAULT_CERTIFY_CHUNK, n]
    lines = [json.loads(t) for t in out.read_text(encoding="utf-8").splitlines()]
    assert sorted(r["id"] for r in lines) == list(range(n))
    # the same results as chunks of 32 written a line at a time
    out2 = tmp_path / "o2.jsonl"
    log2 = jobs_mod.ResultLog(out2)
    jobs_mod.run_batch(jobs, log2, chunk=32, flush_seconds=0)
    log2.finish()
    assert sorted(out.read_text(encoding="utf-8").splitlines()) == sorted(out2.read_text(encoding="utf-8").splitlines())


def test_default_certify_chunks_leave_no_worker_idle():
    jobs = [_job(i, {"contacts": []}) for i in range(200)]
    assert jobs_mod._certify_chunk(jobs, 1) == jobs_mod.DEFAULT_CERTIFY_CHUNK
    assert jobs_mod._certify_chunk(jobs, 2) == jobs_mod.DEFAULT_JOB_CHUNK  # 200 jobs: chunks of 32, 7 of them
    many = jobs * 20
    assert jobs_mod._certify_chunk(many, 2) == 500


def test_a_batch_interrupted_in_this_process_keeps_the_finished_results_of_its_chunk(tmp_path, monkeypatch):
    """Ctrl-C in the middle of a chunk: the results finished before it are written, the rest run on the rerun."""
    out = tmp_path / "o.jsonl"
    jobs = [_job(i, g) for i, g in enumerate(_grasps(5, seed=2))]
    jobs.insert(2, Job("s", 9, {"id": "s", "object": "paper_ex1", "solve": {"seed": 0}}, "t", "paper_ex1"))
    jobs.insert(0, Job("s0", 8, {"id": "s0", "object": "paper_ex1", "solve": {"seed": 0}}, "t", "paper_ex1"))

    def fake_solve(job, obj, opts):
        if job.id == "s":
            raise KeyboardInterrupt
        return {"regions": [], "object_name": obj.name}

    monkeypatch.setattr(jobs_run, "_solve", fake_solve)
    log = jobs_mod.ResultLog(out)
    with pytest.raises(KeyboardInterrupt):
        jobs_mod.run_batch(jobs, log, chunk=32, flush_seconds=3600)
    log.close()
    assert [json.loads(t)["id"] for t in out.read_text(encoding="utf-8").splitlines()] == ["s0"]
