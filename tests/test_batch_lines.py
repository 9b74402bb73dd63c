"""The lines a batch writes: formatted from the arrays, or through the encoder, the same bytes; jobs sent packed."""

from __future__ import annotations

import dataclasses
import json
import pickle

import numpy as np
import pytest

import icr_opt
from icr_opt.jobs import Job, JobDefaults, ResultLog, read_jobs, run_batch, run_chunk
from icr_opt.jobs.files import pack_jobs, unpack_jobs
from icr_opt.jobs.lines import certify_lines, dump_text
from icr_opt.jobs.log import encode_results


def _contacts(obj, rng, k):
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    links = rng.integers(0, obj.n_links, size=k)
    return {"contacts": [{"link": int(a), "index": int(rng.choice(reach[a]))} for a in links]}


def _job_lines(rng):
    """Certify jobs of every kind a chunk may hold: plain ones on two objects (ids of both types, names that need
    escaping, grasps of 3 to 6 contacts), per-job options, measures, certificates, both backends, and errors."""
    obj, box = icr_opt.load_object("paper_ex1"), icr_opt.load_object("rigid_box")
    out = []
    for i in range(40):
        jid = i if i % 3 else f"j\u00e9\"{i}\\\n"
        out.append({"id": jid, "object": "paper_ex1", "grasp": _contacts(obj, rng, 3 + i % 4)})
    out += [{"id": 10 ** 30 + i, "object": "rigid_box", "grasp": _contacts(box, rng, 4)} for i in range(10)]
    out += [{"id": f"mu{i}", "object": "paper_ex1", "grasp": _contacts(obj, rng, 4), "mu": 0.3} for i in range(5)]
    out += [{"id": f"conic{i}", "object": "paper_ex1", "grasp": _contacts(obj, rng, 4), "backend": "conic"}
            for i in range(5)]
    out += [{"id": f"both{i}", "object": "paper_ex1", "grasp": _contacts(obj, rng, 4), "backend": "both"}
            for i in range(3)]
    out += [{"id": f"linf{i}", "object": "paper_ex1", "grasp": _contacts(obj, rng, 4), "measure": ["l1", "linf"]}
            for i in range(3)]
    out += [
        {"id": "no-contacts", "object": "paper_ex1", "grasp": {"contacts": []}},
        {"id": "no-link", "object": "paper_ex1", "grasp": {"contacts": [{"link": 9, "index": 0}]}},
        {"id": "bool-link", "object": "paper_ex1", "grasp": {"contacts": [{"link": True, "index": 0}]}},
        {"id": "no-object", "object": "no_such_object.json", "grasp": _contacts(obj, rng, 4)},
        {"id": "bad-mu", "object": "paper_ex1", "grasp": _contacts(obj, rng, 4), "mu": -1},
    ]
    return out


@pytest.fixture(scope="module")
def job_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("lines") / "jobs.jsonl"
    path.write_text("".join(json.dumps(j) + "\n" for j in _job_lines(np.random.default_rng(3))), encoding="utf-8")
    return path


@pytest.mark.parametrize("certificates", [False, True])
def test_encoded_chunks_are_the_bytes_of_the_encoded_dicts(job_file, certificates):
    """run_chunk(encoded=True) writes plain certify lines from the arrays: the bytes the encoder gives the dicts."""
    jobs = read_jobs(job_file)
    defaults = JobDefaults(certificates=certificates)
    dicts = run_chunk(jobs, defaults)
    assert sum("error" in r for r in dicts) == 5 and sum(r.get("force_closure") is True for r in dicts) >= 1
    assert run_chunk(jobs, defaults, encoded=True) == encode_results(dicts)
    pieces = []
    data, index = run_chunk(jobs, defaults, encoded=True, emit=pieces.append)
    # emitted as they finish: every job's line once, each with its id key
    assert sorted(b"".join(d for d, _ in pieces).splitlines()) == sorted(data.splitlines())
    assert sorted(e for _, ix in pieces for e in ix) == sorted(index)


def test_certify_lines_write_nan_and_infinite_values_as_null():
    """A certification whose quality is NaN (not computed) and whose margin is -inf: the rows' None, as null."""
    obj = icr_opt.load_object("paper_ex1")
    rng = np.random.default_rng(4)
    grasps = [[(c["link"], c["index"]) for c in _contacts(obj, rng, 4)["contacts"]] for _ in range(6)]
    run = icr_opt.certify_many(obj, grasps, compute_quality=False)
    margin = np.array(run.margin)
    margin[[1, 4]] = [-np.inf, np.nan]
    run = dataclasses.replace(run, _margin=margin, _pending=None)
    jobs = [Job(i, i + 1, {"id": i, "object": "paper_ex1"}, "t", "paper_ex1") for i in range(6)]
    lines = certify_lines(run, jobs, grasps)
    rows = [{"id": i, "kind": "certify", "object": "paper_ex1", **run.row(i),
             "grasp": {"contacts": [{"link": a, "index": b} for a, b in g]}} for i, g in enumerate(grasps)]
    assert lines == [dump_text(r) for r in rows]
    assert all('"quality":null' in t for t in lines) and '"margin":null' in lines[1] and '"margin":null' in lines[4]
    # a certification with more than the plain fields is not written this way
    assert certify_lines(dataclasses.replace(run, certificates=[{}] * 6), jobs, grasps) is None
    assert certify_lines(dataclasses.replace(run, measure="linf"), jobs, grasps) is None


def test_packed_jobs_travel_as_their_lines_and_come_back_equal(job_file):
    jobs = read_jobs(job_file)
    packed = pack_jobs(jobs)
    assert isinstance(packed, tuple)  # lines of text, not the parsed dicts
    back = unpack_jobs(pickle.loads(pickle.dumps(packed)))
    assert back == jobs
    assert [(j.source, j.object_path, j.text) for j in back] == [(j.source, j.object_path, j.text) for j in jobs]
    assert [json.dumps(j.data) for j in back] == [json.dumps(j.data) for j in jobs]  # the same key order too
    # a job without its line (made in Python, or a copy with other data) travels as it is
    changed = dataclasses.replace(jobs[0], data={**jobs[0].data, "mu": 0.5})
    assert changed.text is None
    mixed = pack_jobs([changed] + jobs[1:])
    assert isinstance(mixed, list) and unpack_jobs(mixed)[0].data["mu"] == 0.5


def test_pool_and_this_process_write_the_same_lines_each_id_once(job_file, tmp_path):
    """Default chunks in this process, chunks of 7 on a pool of two: the same lines, every id once, and a rerun
    adds nothing."""
    jobs = read_jobs(job_file)
    texts = {}
    for name, kw in {"one": {}, "pool": {"workers": 2, "chunk": 7}}.items():
        out = tmp_path / f"{name}.jsonl"
        log = ResultLog(out)
        summary = run_batch(jobs, log, **kw)
        log.finish()
        assert summary.ran == len(jobs) and summary.failed == 5
        texts[name] = out.read_text(encoding="utf-8").splitlines()
        log = ResultLog(out)
        assert run_batch(jobs, log, **kw).ran == 0
        log.finish()
        assert out.read_text(encoding="utf-8").splitlines() == texts[name]
    assert sorted(texts["one"]) == sorted(texts["pool"])
    ids = [json.dumps(json.loads(t)["id"]) for t in texts["pool"]]
    assert len(ids) == len(set(ids)) == len(jobs)


def test_chunks_hold_the_jobs_by_object_path_then_in_file_order():
    """Other jobs first (chunks of 4), then the certify jobs (chunks of 5); each kind by object path, then by line."""
    import icr_opt.jobs as jobs_mod

    paths = ["b.json", "a.json", None, "b.json", 7, "a.json", "c.json"] * 5
    jobs = [Job(i, i + 1, {"id": i, "object": p, "grasp" if i % 3 else "solve": {}}, "t", p)
            for i, p in enumerate(paths)]

    def expected(kind, size):
        ids = sorted((j.id for j in jobs if ("grasp" in j.data) == kind), key=lambda i: (str(jobs[i].object_path), i))
        return [ids[s:s + size] for s in range(0, len(ids), size)]

    got = [[j.id for j in c] for c in jobs_mod._chunks(jobs, 4, 5)]
    assert got == expected(False, 4) + expected(True, 5)
    every = sorted(range(len(jobs)), key=lambda i: (str(jobs[i].object_path), i))  # without certify_size: one kind
    assert [[j.id for j in c] for c in jobs_mod._chunks(jobs, 6)] == [every[s:s + 6] for s in range(0, len(every), 6)]


def test_parallel_chunks_cut_the_last_ones_smaller_and_keep_every_job_once_in_order():
    """With 2 workers the last 2 certify chunks are cut in pieces of a quarter (at least 32 jobs); the jobs,
    read chunk after chunk, are the jobs of the one-worker chunks in the same order."""
    import icr_opt.jobs as jobs_mod

    jobs = [Job(i, i + 1, {"id": i, "object": "o.json", "grasp": {}}, "t", "o.json") for i in range(1000)]
    jobs += [Job("s", 1001, {"id": "s", "object": "o.json", "solve": {}}, "t", "o.json")]
    one = jobs_mod._chunks(jobs, 32, 200)
    two = jobs_mod._chunks(jobs, 32, 200, workers=2)
    assert [j.id for c in two for j in c] == [j.id for c in one for j in c]
    assert [len(c) for c in one] == [1] + [200] * 5
    assert [len(c) for c in two] == [1] + [200] * 3 + [50] * 8
    small = jobs_mod._chunks(jobs[:100], 32, 40, workers=3)  # pieces of 32 (DEFAULT_JOB_CHUNK), the rest last
    assert [len(c) for c in small] == [32, 32, 32, 4]


def test_grasps_read_together_give_the_results_of_grasps_read_one_by_one(monkeypatch):
    """Plain grasps of a group are checked together; one odd grasp among them (a bool link, an index out of
    range, a buried contact, a point) sends each back to the one-by-one reading: the same results either way."""
    from icr_opt.jobs import run as jobs_run

    obj = icr_opt.load_object("paper_ex1")
    rng = np.random.default_rng(9)
    buried = [(link, int(np.flatnonzero(~obj.reachable(link))[0])) for link in range(obj.n_links)
              if not obj.reachable(link).all()]

    def job(i, grasp, o="paper_ex1", **extra):
        return Job(i, i + 1, {"id": i, "object": o, "grasp": grasp, **extra}, "t", o)

    same_k = [job(i, _contacts(obj, rng, 4)) for i in range(12)]
    mixed_k = [job(100 + i, _contacts(obj, rng, 3 + i % 3), mu=0.5) for i in range(12)]
    odd_grasps = [{"contacts": [{"link": True, "index": 0}]}, {"contacts": [{"link": 0, "index": 10 ** 20}]},
                  {"contacts": [{"link": 1, "index": -1}]}, {"contacts": [{"link": 0, "index": 1, "x": 0}]},
                  {"contacts": [{"link": 0, "point": [0.0, 0.0]}, {"link": 1, "index": 3}]}]
    if buried:
        odd_grasps.append({"contacts": [{"link": a, "index": b} for a, b in buried]})
    odd = [job(200 + k, _contacts(obj, rng, 4), basis="relative")
           for k in range(6)] + [job(300 + k, g, basis="relative") for k, g in enumerate(odd_grasps)]
    jobs = same_k + mixed_k + odd
    together = run_chunk(jobs, JobDefaults()), run_chunk(jobs, JobDefaults(), encoded=True)
    calls = []
    real = jobs_run._bulk_pairs
    monkeypatch.setattr(jobs_run, "_bulk_pairs", lambda g, t: calls.append(real(g, t)) or calls[-1])
    assert run_chunk(jobs, JobDefaults()) == together[0]
    assert [c is not None for c in calls] == [True, True, False]  # the odd group is read one by one
    assert calls[0][1] is not None and calls[0][1].shape == (12, 4, 2) and calls[1][1] is None
    monkeypatch.setattr(jobs_run, "_bulk_pairs", lambda g, t: None)
    monkeypatch.setattr(jobs_run, "_plain_pairs", lambda data, tables: None)
    one_by_one = run_chunk(jobs, JobDefaults()), run_chunk(jobs, JobDefaults(), encoded=True)
    assert one_by_one == together
    assert sum("error" in r for r in together[0]) == len(odd_grasps) - 1  # the point contact is snapped


def test_the_command_freezes_its_heap_only_while_it_runs(tmp_path, monkeypatch):
    """The batch command keeps its jobs out of the collector's walks during the run, and gives them back after."""
    import gc

    from icr_opt.cli import main
    from icr_opt.jobs import run as jobs_run

    obj = icr_opt.load_object("paper_ex1")
    path = tmp_path / "jobs.jsonl"
    path.write_text("".join(json.dumps({"id": i, "object": "paper_ex1", "grasp": _contacts(obj, np.random.default_rng(i), 4)})
                            + "\n" for i in range(5)), encoding="utf-8")
    frozen = []
    real = jobs_run.run_chunk

    def run_chunk(*a, **kw):
        frozen.append(gc.get_freeze_count())
        return real(*a, **kw)

    monkeypatch.setattr("icr_opt.jobs.run_chunk", run_chunk)
    assert gc.get_freeze_count() == 0
    assert main(["batch", str(path), "--out", str(tmp_path / "o.jsonl"), "--quiet"]) == 0
    assert frozen and all(n > 0 for n in frozen)
    assert gc.get_freeze_count() == 0
    assert len((tmp_path / "o.jsonl").read_text(encoding="utf-8").splitlines()) == 5
