"""``icr-opt batch``, ``certify --batch`` and ``--backend both``: nothing lost, nothing twice.

Interrupted runs (SIGINT and SIGKILL part-way, a torn last line) resume to
exactly the results of an uninterrupted run; a Dask LocalCluster and a
process pool give the results of one process; bad jobs become error lines;
``--backend both`` fails the run when one backend is made to disagree.  Results are written per
finished job (also inside a chunk, also on Ctrl-C) and the progress bar moves per job; ``--quiet``
keeps the torn-line note; batch-only options without ``--batch`` are bad input; ``batch --help``
lists the exit codes; every example of docs/batch.md runs.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import icr_opt
import icr_opt.jobs as jobs_mod
import icr_opt.jobs.run as jobs_run
from icr_opt.backends import get_backend
from icr_opt.cli import main
from icr_opt.grasp import check_reachable
from icr_opt.io import grasp_from_dict
from icr_opt.jobs import Job, iter_results, read_jobs, run_chunk, strip_timings
from icr_opt.search import default_contacts_per_link, find_fc_grasp

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "batch.md"


def _grasp_json(pairs):
    return {"contacts": [{"link": int(a), "index": int(b)} for a, b in pairs]}


def _certify_jobs(name, n, rng, prefix):
    """Random grasps on reachable boundary samples."""
    obj = icr_opt.load_object(name)
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    return [{"id": f"{prefix}{i}", "object": name,
             "grasp": _grasp_json((a, rng.choice(reach[a])) for a in links)} for i in range(n)]


def _write_jobs(path, jobs):
    path.write_text("".join(json.dumps(j) + "\n" for j in jobs), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def job_file(tmp_path_factory):
    """Certify jobs on two objects (an FC grasp among them), solve jobs, and four bad jobs."""
    rng = np.random.default_rng(5)
    jobs = _certify_jobs("paper_ex1", 300, rng, "a") + _certify_jobs("rigid_box", 300, rng, "b")
    fc = find_fc_grasp(icr_opt.load_object("paper_ex1"), seed=0).grasp.pairs()
    jobs.append({"id": "fc", "object": "paper_ex1", "grasp": _grasp_json(fc)})
    jobs += [{"id": 1000 + s, "object": "rigid_ellipse", "solve": {"seed": s, "fraction": 0.5}} for s in range(4)]
    obj = icr_opt.load_object("paper_ex1")
    link = next(i for i in range(obj.n_links) if not obj.reachable(i).all())
    buried = _grasp_json([(link, int(np.flatnonzero(~obj.reachable(link))[0]))] + fc[1:])
    jobs += [
        {"id": "buried", "object": "paper_ex1", "grasp": buried},
        {"id": "buried-allowed", "object": "paper_ex1", "grasp": buried, "allow_unreachable": True},
        {"id": "missing-object", "object": "no_such_object.json", "grasp": _grasp_json(fc)},
        {"id": "bad-contact", "object": "paper_ex1", "grasp": _grasp_json([(7, 0)])},
        {"id": "bad-solve", "object": "paper_ex1", "solve": {"fraction": 3}},
    ]
    return _write_jobs(tmp_path_factory.mktemp("jobs") / "jobs.jsonl", jobs)


@pytest.fixture(scope="module")
def reference(job_file, tmp_path_factory):
    """An uninterrupted in-process run: id -> result (timings removed)."""
    out = tmp_path_factory.mktemp("ref") / "ref.jsonl"
    assert main(["batch", str(job_file), "--out", str(out), "--quiet"]) == 1  # the four bad jobs
    return _by_id(out)


def _by_id(path):
    lines = [json.loads(t) for t in Path(path).read_text(encoding="utf-8").splitlines() if t.strip()] \
        if str(path).endswith(".jsonl") else list(iter_results(path))
    ids = [json.dumps(r["id"]) for r in lines]
    assert len(ids) == len(set(ids)), "a job appears twice"
    return {k: strip_timings(r) for k, r in zip(ids, lines)}


def _cli(*args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env = kw.pop("env", env)
    return subprocess.Popen([sys.executable, "-m", "icr_opt", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_reference_run_has_every_job_and_error_lines(job_file, reference):
    n_jobs = sum(1 for t in job_file.read_text().splitlines() if t.strip())
    assert len(reference) == n_jobs
    assert "no finger can reach" in reference['"buried"']["error"]["message"]
    assert "error" not in reference['"buried-allowed"']
    for key in ('"missing-object"', '"bad-contact"', '"bad-solve"'):
        assert "error" in reference[key] and reference[key]["error"]["message"]
    assert reference['"fc"']["force_closure"] is True and reference['"fc"']["quality"] > 0
    ref = icr_opt.analyze_grasp(icr_opt.load_object("paper_ex1"), [(c["link"], c["index"]) for c in
                                                                  reference['"fc"']["grasp"]["contacts"]])
    assert reference['"fc"']["quality"] == pytest.approx(ref.quality, rel=1e-12)
    solve = reference["1002"]
    assert solve["kind"] == "solve" and len(solve["regions"]) > 0 and "error" not in solve
    assert all(isinstance(r["redundant"], bool) for r in solve["regions"])  # checked, as by icr-opt solve


#: Seconds after which a run that should have reached a point is taken as hung. Only a stuck run gets there:
#: nothing here asserts how long anything takes.
HANG_GUARD = 300.0

_STALL_HOOK = """
import os, signal, time
import icr_opt.jobs as _jobs

_real = _jobs.run_chunk


def _interrupted(signum, frame):
    # Ctrl-C reached the batch process: the held chunk may go on (a pool waits for its running chunks), and the
    # process stops as on any Ctrl-C
    open(os.environ["STALL_RELEASE"], "w").close()
    raise KeyboardInterrupt


signal.signal(signal.SIGINT, _interrupted)


def run_chunk(jobs, *args, **kw):
    # the chunk of the job named by STALL_ID is held until the run is interrupted (or the hang guard passes)
    if any(j.id == os.environ["STALL_ID"] for j in jobs):
        open(os.environ["STALL_MARKER"], "w").close()
        give_up = time.monotonic() + float(os.environ["STALL_GUARD"])
        while not os.path.exists(os.environ["STALL_RELEASE"]) and time.monotonic() < give_up:
            time.sleep(0.01)
    return _real(jobs, *args, **kw)


_jobs.run_chunk = run_chunk
"""


def _wait_until(proc: subprocess.Popen, ready, what: str) -> None:
    """Poll ``ready()``; fail when ``proc`` ends first, or (a hang) when HANG_GUARD passes."""
    give_up = time.monotonic() + HANG_GUARD
    while not ready():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the batch ended (status {proc.returncode}) before {what}:\n{err}")
        if time.monotonic() > give_up:
            proc.kill()
            proc.communicate()
            pytest.fail(f"hung: no {what} after {HANG_GUARD:g} s")
        time.sleep(0.01)


@pytest.mark.parametrize("sig, workers", [(signal.SIGINT, 1), (signal.SIGKILL, 1), (signal.SIGINT, 2),
                                          (signal.SIGKILL, 2)],
                         ids=["SIGINT", "SIGKILL", "SIGINT-pool", "SIGKILL-pool"])
def test_interrupted_batch_resumes_to_the_uninterrupted_results(job_file, reference, tmp_path, sig, workers):
    """Killed part-way (with a pool: Ctrl-C reaches the whole process group, as from a terminal), then rerun.

    A hook holds the chunk of job ``a250`` until the signal is sent, so the run is interrupted part-way
    however fast or loaded the machine is: at least 40 results written, and not all.
    """
    out = tmp_path / "out.jsonl"
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_STALL_HOOK, encoding="utf-8")
    held, release = tmp_path / "held", tmp_path / "release"
    env = dict(os.environ, PYTHONPATH=str(hook) + os.pathsep + str(ROOT), STALL_ID="a250", STALL_MARKER=str(held),
               STALL_RELEASE=str(release), STALL_GUARD=str(HANG_GUARD))
    pool = ["--workers", str(workers)] if workers > 1 else []
    proc = _cli("batch", str(job_file), "--out", str(out), "--chunk", "4", "--quiet", *pool, env=env,
                start_new_session=True)
    _wait_until(proc, lambda: held.exists() and out.exists() and out.read_bytes().count(b"\n") >= 40,
                "40 result lines and the held chunk")
    if sig == signal.SIGINT and workers > 1:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    try:
        proc.communicate(timeout=HANG_GUARD)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the batch did not stop after the signal")
    partial = out.read_bytes().count(b"\n")
    assert 40 <= partial < len(reference)
    if sig == signal.SIGINT:
        assert proc.returncode == 130
    else:
        assert proc.returncode == -signal.SIGKILL
    rerun = _cli("batch", str(job_file), "--out", str(out), "--chunk", "4", *pool)
    _, err = rerun.communicate(timeout=HANG_GUARD)
    assert rerun.returncode == 1, err  # the four bad jobs, recorded again as failed
    assert "already in" in err
    assert _by_id(out) == reference


def test_torn_last_line_is_dropped_and_its_job_runs_once(job_file, reference, tmp_path):
    out = tmp_path / "out.jsonl"
    good = [json.dumps(r) for r in list(reference.values())[:10]]
    torn = json.dumps(list(reference.values())[10])[:37]
    out.write_text("\n".join(good) + "\n" + torn, encoding="utf-8")
    assert main(["batch", str(job_file), "--out", str(out), "--quiet"]) == 1
    assert _by_id(out) == reference


def test_workers_and_dask_local_cluster_match_one_process(job_file, reference, tmp_path):
    pool = tmp_path / "pool.jsonl"
    assert main(["batch", str(job_file), "--out", str(pool), "--workers", "2", "--quiet"]) == 1
    assert _by_id(pool) == reference
    pytest.importorskip("dask.distributed")
    dask_out = tmp_path / "dask.parquet"
    pytest.importorskip("pyarrow")
    assert main(["batch", str(job_file), "--out", str(dask_out), "--scheduler", "local", "--workers", "2",
                 "--quiet"]) == 1
    assert _by_id(dask_out) == reference
    assert not Path(str(dask_out) + ".journal.jsonl").exists()


def test_parquet_output_resumes_and_has_columns(job_file, reference, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    small = _write_jobs(tmp_path / "small.jsonl", [json.loads(t) for t in job_file.read_text().splitlines()[:20]])
    out = tmp_path / "r.parquet"
    assert main(["batch", str(small), "--out", str(out), "--quiet"]) == 0
    assert main(["batch", str(job_file), "--out", str(out), "--quiet"]) == 1
    table = pq.read_table(out)
    assert table.num_rows == len(reference)
    assert {"id", "force_closure", "quality", "margin", "error", "result"} <= set(table.column_names)
    assert _by_id(out) == reference


@pytest.mark.parametrize("lines, field", [
    (['{"id": "x", "object": "paper_ex1", "grasp": {"contacts": []}}', "{not json"], "line 2"),
    (['{"id": "x", "object": "a", "grasp": {}}', '{"id": "x", "object": "a", "grasp": {}}'], "line 2.id"),
    (['{"id": true, "object": "a", "grasp": {}}'], "line 1.id"),
    (['[1, 2]'], "line 1"),
])
def test_bad_job_file_is_bad_input_and_runs_nothing(tmp_path, capsys, lines, field):
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.jsonl"
    assert main(["batch", str(jobs), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(jobs) in err[0] and field in err[0]
    assert not out.exists()


def test_bad_out_and_scheduler_are_bad_input(job_file, tmp_path, capsys):
    assert main(["batch", str(job_file), "--out", str(tmp_path / "no" / "dir.jsonl")]) == 2
    assert main(["batch", str(job_file), "--out", str(tmp_path)]) == 2
    assert main(["batch", str(job_file), "--out", str(tmp_path / "o.jsonl"), "--scheduler", "somewhere"]) == 2
    assert main(["batch", str(job_file), "--out", str(job_file)]) == 2  # the job file is not a results file
    not_results = tmp_path / "notes.jsonl"
    not_results.write_text("hello\n")
    assert main(["batch", str(job_file), "--out", str(not_results)]) == 2
    assert not_results.read_text() == "hello\n"
    capsys.readouterr()


def test_certify_batch_ids_default_to_line_numbers(tmp_path):
    rng = np.random.default_rng(2)
    grasps = [j["grasp"] for j in _certify_jobs("paper_ex2", 30, rng, "g")]
    grasps[4] = dict(grasps[4], id="named")
    path = tmp_path / "grasps.jsonl"
    path.write_text("".join(json.dumps(g) + "\n" for g in grasps) + "\n")
    out = tmp_path / "res.jsonl"
    assert main(["certify", "paper_ex2", "--batch", str(path), "--out", str(out), "--quiet"]) == 0
    res = _by_id(out)
    assert set(res) == {json.dumps(i) for i in range(1, 31) if i != 5} | {'"named"'}
    obj = icr_opt.load_object("paper_ex2")
    for i, g in enumerate(grasps, start=1):
        row = res['"named"' if i == 5 else str(i)]
        assert {"id", "force_closure", "quality", "margin"} <= set(row)
        ref = icr_opt.analyze_grasp(obj, [(c["link"], c["index"]) for c in g["contacts"]])
        assert row["force_closure"] == ref.force_closure
        assert row["quality"] == pytest.approx(ref.quality, rel=1e-9, abs=1e-300)


def test_certify_batch_bad_object_is_bad_input(tmp_path):
    path = tmp_path / "g.jsonl"
    path.write_text('{"contacts": [{"link": 0, "index": 0}]}\n')
    assert main(["certify", "no_such.json", "--batch", str(path), "--out", str(tmp_path / "o.jsonl")]) == 2
    assert main(["certify", "paper_ex1", "--batch", str(path)]) == 2  # --out is required
    with pytest.raises(SystemExit) as usage:  # neither GRASP nor --batch: a usage error
        main(["certify", "paper_ex1"])
    assert usage.value.code == 2


@pytest.fixture()
def fc_grasp_file(tmp_path):
    obj = icr_opt.load_object("paper_ex2")
    path = tmp_path / "grasp.json"
    path.write_text(json.dumps(_grasp_json(find_fc_grasp(obj, seed=3).grasp.pairs())))
    return path


def skew_conic(monkeypatch):
    """Make the conic backend report a Q 1% too high: the backends then disagree on FC grasps."""
    conic = get_backend("conic")
    real = conic.quality
    monkeypatch.setattr(conic, "quality", lambda *a, **k: _scaled(real(*a, **k), 1.01))


def test_certify_backend_both_agrees(fc_grasp_file, capsys):
    assert main(["certify", "paper_ex2", str(fc_grasp_file), "--backend", "both", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["comparison"]["agree"] is True
    assert data["hull"]["force_closure"] and data["conic"]["force_closure"]
    assert abs(data["comparison"]["quality_difference"]) <= 1e-6 * data["comparison"]["tolerances"]["scale"]


def test_certify_backend_both_fails_on_disagreement(fc_grasp_file, monkeypatch, capsys):
    skew_conic(monkeypatch)
    assert main(["certify", "paper_ex2", str(fc_grasp_file), "--backend", "both"]) == 1
    assert "DISAGREE" in capsys.readouterr().out


def test_batch_backend_both_fails_only_on_disagreement(fc_grasp_file, tmp_path, monkeypatch):
    g = json.loads(fc_grasp_file.read_text())
    rng = np.random.default_rng(9)
    jobs = _certify_jobs("paper_ex2", 40, rng, "r") + [{"id": "fc", "object": "paper_ex2", "grasp": g}]
    path = _write_jobs(tmp_path / "jobs.jsonl", jobs)
    grasps = tmp_path / "grasps.jsonl"
    grasps.write_text("".join(json.dumps(j["grasp"]) + "\n" for j in jobs))
    ok = tmp_path / "ok.jsonl"
    assert main(["batch", str(path), "--out", str(ok), "--backend", "both", "--quiet"]) == 0
    assert main(["certify", "paper_ex2", "--batch", str(grasps), "--out", str(tmp_path / "c.jsonl"),
                 "--backend", "both", "--quiet"]) == 0
    rows = _by_id(ok)
    assert all(r["comparison"]["agree"] for r in rows.values())
    skew_conic(monkeypatch)
    bad = tmp_path / "bad.jsonl"
    assert main(["batch", str(path), "--out", str(bad), "--backend", "both", "--quiet"]) == 1
    rows = _by_id(bad)
    assert rows['"fc"']["comparison"]["agree"] is False
    assert rows['"fc"']["comparison"]["quality_agree"] is False
    assert main(["certify", "paper_ex2", "--batch", str(grasps), "--out", str(tmp_path / "c2.jsonl"),
                 "--backend", "both", "--quiet"]) == 1


def _scaled(r, factor):
    return dataclasses.replace(r, quality=r.quality * factor, upper=r.upper * factor)


def test_solve_job_with_optimize_regions(tmp_path):
    """``"optimize": "regions"`` runs icr_opt.optimize.solve where it exists, else is that job's clear error."""
    import importlib.util

    jobs = _write_jobs(tmp_path / "jobs.jsonl", [
        {"id": "opt", "object": "paper_ex1", "solve": {"optimize": "regions", "max_evaluations": 4, "seed": 1}},
        {"id": "plain", "object": "paper_ex1", "solve": {"seed": 1}}])
    out = tmp_path / "out.jsonl"
    status = main(["batch", str(jobs), "--out", str(out), "--quiet"])
    res = _by_id(out)
    assert "error" not in res['"plain"']
    if importlib.util.find_spec("icr_opt.optimize") is None:
        assert status == 1 and "optimize" in res['"opt"']["error"]["message"]
    else:
        assert status == 0 and res['"opt"']["optimization"]["mode"] == "regions"
        assert len(res['"opt"']["regions"]) == len(res['"plain"']["regions"])


def test_conic_results_are_the_same_lines_whatever_the_workers_and_chunks(tmp_path):
    """Conic margins come from batched LPs; rerunning with other --workers/--chunk gives identical lines."""
    rng = np.random.default_rng(11)
    jobs = _write_jobs(tmp_path / "conic.jsonl", _certify_jobs("paper_ex3", 70, rng, "c")
                       + _certify_jobs("palm_two_fingers", 70, rng, "p"))
    one = tmp_path / "one.jsonl"
    assert main(["batch", str(jobs), "--out", str(one), "--backend", "conic", "--certificates", "--quiet"]) == 0
    pool = tmp_path / "pool.jsonl"
    assert main(["batch", str(jobs), "--out", str(pool), "--backend", "conic", "--certificates", "--quiet",
                 "--workers", "2", "--chunk", "7"]) == 0
    a, b = _by_id(one), _by_id(pool)
    assert a == b and len(a) == 140
    assert sum(r["force_closure"] for r in a.values()) > 0


_CRASH_HOOK = """
import multiprocessing, os
import icr_opt.jobs as _jobs

_real = _jobs.run_chunk


def run_chunk(jobs, *args, **kw):
    # in a pool worker only: the job named by CRASH_ID kills its process
    if multiprocessing.parent_process() is not None and any(j.id == os.environ["CRASH_ID"] for j in jobs):
        os._exit(7)
    return _real(jobs, *args, **kw)


_jobs.run_chunk = run_chunk
"""


def test_a_job_that_kills_its_worker_gets_an_error_line_and_is_retried_on_request(tmp_path):
    """A worker process that dies takes its chunk with it: only the guilty job gets an error, once."""
    rng = np.random.default_rng(8)
    job_path = _write_jobs(tmp_path / "jobs.jsonl", _certify_jobs("paper_ex1", 60, rng, "j"))
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_CRASH_HOOK, encoding="utf-8")
    ref = tmp_path / "ref.jsonl"
    assert main(["batch", str(job_path), "--out", str(ref), "--quiet"]) == 0
    out = tmp_path / "out.jsonl"
    env = {"PYTHONPATH": str(hook) + os.pathsep + str(ROOT), "CRASH_ID": "j23"}
    run = _cli("batch", str(job_path), "--out", str(out), "--workers", "2", "--chunk", "8", "--quiet",
               env=dict(os.environ, **env))
    _, err = run.communicate(timeout=HANG_GUARD)
    assert run.returncode == 1, err
    got, want = _by_id(out), _by_id(ref)
    assert got.keys() == want.keys()
    assert "worker process" in got['"j23"']["error"]["message"]
    assert {k: v for k, v in got.items() if k != '"j23"'} == {k: v for k, v in want.items() if k != '"j23"'}
    # a plain rerun skips it (exit 1: a recorded failure); --retry-failed (here without the hook) runs it again
    assert main(["batch", str(job_path), "--out", str(out), "--quiet"]) == 1
    assert "worker process" in _by_id(out)['"j23"']["error"]["message"]
    assert main(["batch", str(job_path), "--out", str(out), "--retry-failed", "--quiet"]) == 0
    assert _by_id(out) == want


def test_retry_failed_reruns_error_jobs_of_a_parquet_result_once(tmp_path, monkeypatch):
    """The object file of a failed job is fixed; --retry-failed reruns only that job, and its id stays unique."""
    pq = pytest.importorskip("pyarrow.parquet")
    monkeypatch.chdir(tmp_path)
    rng = np.random.default_rng(2)
    jobs = _certify_jobs("paper_ex1", 6, rng, "k")
    jobs.append(dict(jobs[0], id="late", object="later.json"))
    job_path = _write_jobs(tmp_path / "jobs.jsonl", jobs)
    out = tmp_path / "r.parquet"
    assert main(["batch", str(job_path), "--out", str(out), "--quiet"]) == 1
    first = {r["id"]: r for r in iter_results(out)}
    assert "error" in first["late"] and len(first) == 7
    (tmp_path / "later.json").write_bytes((ROOT / "icr_opt" / "examples" / "paper_ex1.json").read_bytes())
    assert main(["batch", str(job_path), "--out", str(out), "--quiet"]) == 1      # skipped: still failed
    assert main(["batch", str(job_path), "--out", str(out), "--retry-failed", "--quiet"]) == 0
    table = pq.read_table(out)
    assert sorted(table.column("id").to_pylist()) == sorted(str(j["id"]) for j in jobs)
    again = {r["id"]: strip_timings(r) for r in iter_results(out)}
    assert "error" not in again["late"]
    assert {k: v for k, v in again["late"].items() if k not in ("id", "object")} == \
        {k: v for k, v in strip_timings(first["k0"]).items() if k not in ("id", "object")}
    assert {k: again[k] for k in again if k != "late"} == {k: strip_timings(first[k]) for k in first if k != "late"}


def test_certify_backend_both_refuses_a_contradiction_excused_by_one_backends_doubt(fc_grasp_file, monkeypatch,
                                                                                    capsys):
    """Hull "not FC" with margin 0 (inside the band) against a clear conic "FC": a contradiction, exit 1."""
    hull = get_backend("hull")
    real = hull.force_closure
    monkeypatch.setattr(hull, "force_closure",
                        lambda *a, **k: dataclasses.replace(real(*a, **k), force_closure=False, margin=0.0))
    assert main(["certify", "paper_ex2", str(fc_grasp_file), "--backend", "both"]) == 1
    out = capsys.readouterr().out
    assert "CONTRADICTORY" in out and "DISAGREE" in out
    assert "rule: FC verdicts equal and |Q_hull - Q_conic| <= 1e-06 x wrench scale" in out


def _grasp_3d_file(tmp_path):
    obj = icr_opt.load_object("box_3d")
    path = tmp_path / "grasp3d.json"
    path.write_text(json.dumps(_grasp_json(find_fc_grasp(obj, seed=2).grasp.pairs())))
    return path


def _patch_hull_3d(monkeypatch, fc: bool | None = None, q_factor: float = 1.0):
    from icr_opt.backends import get_backend

    hull = get_backend("hull")
    real_fc, real_q = hull.force_closure, hull.quality

    def fake_fc(cs, tol=icr_opt.tolerance.DEFAULT, F=None):
        f = real_fc(cs, tol, F)
        return f if fc is None else dataclasses.replace(f, force_closure=fc, margin=0.5 if fc else -0.5)

    def fake_q(cs, tol=icr_opt.tolerance.DEFAULT, F=None, fc=None):
        q = real_q(cs, tol, F)  # Q of the real verdict, as Qhull found it
        return dataclasses.replace(q, quality=q.quality * q_factor, upper=q.upper * q_factor)

    monkeypatch.setattr(hull, "force_closure", fake_fc)
    monkeypatch.setattr(hull, "quality", fake_q)


def test_certify_backend_both_in_3d_states_the_one_sided_rule_and_agrees(tmp_path, capsys):
    pytest.importorskip("trimesh")
    g = _grasp_3d_file(tmp_path)
    assert main(["certify", "box_3d", str(g), "--backend", "both"]) == 0
    out = capsys.readouterr().out
    assert "rule: hull's pyramids lie inside conic's cones: hull FC must imply conic FC and Q_hull - Q_conic <=" in out
    assert "the backends agree" in out


@pytest.mark.parametrize("fc, q_factor, word", [(None, 1.5, "OUTSIDE the rule"), (True, 1.0, "CONTRADICTORY")])
def test_certify_backend_both_in_3d_fails_on_a_forced_disagreement(tmp_path, monkeypatch, capsys, fc, q_factor, word):
    pytest.importorskip("trimesh")
    g = _grasp_3d_file(tmp_path)
    _patch_hull_3d(monkeypatch, fc=fc, q_factor=q_factor)
    if fc:  # hull FC where conic is not: make conic's verdict "not FC" with a clear margin
        from icr_opt.backends.conic import circular

        real = circular.force_closure
        monkeypatch.setattr(circular, "force_closure",
                            lambda *a, **k: dataclasses.replace(real(*a, **k), force_closure=False, margin=-0.5))
    assert main(["certify", "box_3d", str(g), "--backend", "both"]) == 1
    out = capsys.readouterr().out
    assert word in out and "DISAGREE" in out


def test_certify_backend_both_in_3d_accepts_pyramids_weaker_than_cones(tmp_path, monkeypatch, capsys):
    """Hull not FC (pyramids) where conic is FC (exact cones) is consistent in 3D, and said so."""
    pytest.importorskip("trimesh")
    g = _grasp_3d_file(tmp_path)
    _patch_hull_3d(monkeypatch, fc=False, q_factor=0.0)
    assert main(["certify", "box_3d", str(g), "--backend", "both"]) == 0
    out = capsys.readouterr().out
    assert "FC different but consistent" in out and "the backends agree" in out


def test_job_file_given_as_out_through_a_symlink_is_refused_and_left_alone(tmp_path, capsys):
    """The "input is also --out" check compares real paths: a symlink to the job file (as --out, or as the job
    file with the real file as --out) is refused (exit 2 naming --out), not read as results (exit 0, nothing run)."""
    fc = find_fc_grasp(icr_opt.load_object("paper_ex1"), seed=0).grasp.pairs()
    jobs = _write_jobs(tmp_path / "jobs.jsonl", [{"id": "a", "object": "paper_ex1", "grasp": _grasp_json(fc)}])
    text = jobs.read_text()
    (tmp_path / "sub").mkdir()
    link = tmp_path / "sub" / "link.jsonl"
    link.symlink_to(jobs)
    relative = tmp_path / "sub" / "rel.jsonl"
    relative.symlink_to(Path("..") / "jobs.jsonl")
    for source, out in ((jobs, link), (link, jobs), (jobs, relative), (relative, link)):
        assert main(["batch", str(source), "--out", str(out), "--quiet"]) == 2, (source, out)
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--out" in err[0] and "both the input and --out" in err[0], err
        assert jobs.read_text() == text
    grasps = _write_jobs(tmp_path / "grasps.jsonl", [_grasp_json(fc)])
    glink = tmp_path / "sub" / "glink.jsonl"
    glink.symlink_to(grasps)
    assert main(["certify", "paper_ex1", "--batch", str(grasps), "--out", str(glink), "--quiet"]) == 2
    assert "both the input and --out" in capsys.readouterr().err
    assert grasps.read_text() == json.dumps(_grasp_json(fc)) + "\n"


def test_ids_1_and_string_1_are_two_jobs_and_resume_keeps_them_apart(tmp_path):
    """Ids are keyed by their JSON form: 1 and "1" are different ids (a valid file), both run, and a resumed
    run skips exactly the one already done."""
    obj = icr_opt.load_object("paper_ex1")
    fc = find_fc_grasp(obj, seed=0).grasp.pairs()
    other = find_fc_grasp(obj, seed=1).grasp.pairs()
    jobs = _write_jobs(tmp_path / "jobs.jsonl", [{"id": 1, "object": "paper_ex1", "grasp": _grasp_json(fc)},
                                                  {"id": "1", "object": "paper_ex1", "grasp": _grasp_json(other)}])
    out = tmp_path / "out.jsonl"
    assert main(["batch", str(jobs), "--out", str(out), "--quiet"]) == 0
    done = _by_id(out)
    assert set(done) == {"1", '"1"'}
    for key, pairs in (("1", fc), ('"1"', other)):
        assert [(c["link"], c["index"]) for c in done[key]["grasp"]["contacts"]] == [tuple(p) for p in pairs]
        assert done[key]["quality"] == pytest.approx(icr_opt.analyze_grasp(obj, pairs).quality, rel=1e-12)
    assert main(["batch", str(jobs), "--out", str(out), "--quiet"]) == 0  # all done: nothing runs again
    assert _by_id(out) == done and len(out.read_text().splitlines()) == 2
    for keep in (0, 1):  # only one of the two recorded: the other one (and only it) runs on resume
        lines = out.read_text().splitlines()
        partial = tmp_path / f"partial{keep}.jsonl"
        partial.write_text(lines[keep] + "\n")
        assert main(["batch", str(jobs), "--out", str(partial), "--quiet"]) == 0
        assert len(partial.read_text().splitlines()) == 2 and _by_id(partial) == done
    if importlib.util.find_spec("pyarrow") is not None:  # Parquet: the whole result (with its id's type) is kept
        table = tmp_path / "out.parquet"
        assert main(["batch", str(jobs), "--out", str(table), "--quiet"]) == 0
        assert main(["batch", str(jobs), "--out", str(table), "--quiet"]) == 0
        assert _by_id(table) == done


def _lines(path: Path) -> list:
    return [json.loads(t) for t in path.read_text(encoding="utf-8").splitlines() if t.strip()]


@pytest.fixture
def interrupted_third_solve(monkeypatch):
    """Solve jobs that finish at once, except the third, which is interrupted (Ctrl-C) while it runs."""
    calls = []

    def fake_solve(job, obj, opts):
        calls.append(job.id)
        if calls == ["s0", "s1", "s2"]:
            raise KeyboardInterrupt
        return {"regions": [], "object_name": obj.name}

    monkeypatch.setattr(jobs_run, "_solve", fake_solve)
    return calls


@pytest.mark.parametrize("chunk", [None, "1", "3"])
def test_interrupted_run_keeps_every_finished_job_whatever_the_chunk(tmp_path, interrupted_third_solve,
                                                                     chunk):
    src = tmp_path / "slow.jsonl"
    src.write_text("".join(json.dumps({"id": f"s{i}", "object": "paper_ex1",
                                       "solve": {"seed": i, "optimize": "regions", "budget": 2}}) + "\n"
                           for i in range(4)), encoding="utf-8")
    out = tmp_path / "slow.out.jsonl"
    args = ["batch", str(src), "--out", str(out)] + (["--chunk", chunk] if chunk else [])
    assert main(args) == 130
    assert interrupted_third_solve == ["s0", "s1", "s2"]
    assert [r["id"] for r in _lines(out)] == ["s0", "s1"]
    assert all("error" not in r for r in _lines(out))
    # the rerun resumes after the two finished jobs
    interrupted_third_solve.clear()
    assert main(args + ["--quiet"]) == 0
    assert interrupted_third_solve == ["s2", "s3"]
    assert sorted(r["id"] for r in _lines(out)) == ["s0", "s1", "s2", "s3"]


@pytest.mark.parametrize("flush_seconds, steps_written", [(0, ([1, 1, 1, 1], [1, 2, 3, 4])), (3600, ([4], [4]))],
                         ids=["a-line-per-job", "a-write-per-chunk"])
def test_results_are_written_per_chunk_or_per_job_and_progress_counts_written_lines(tmp_path, flush_seconds,
                                                                                    steps_written):
    """flush_seconds=0: a line (write + fsync) per job as it finishes; otherwise one write when the chunk ends."""
    out = tmp_path / "o.jsonl"
    obj = icr_opt.load_object("paper_ex1")
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    jobs = [Job(f"c{i}", i + 1, {"id": f"c{i}", "object": "paper_ex1",
                                 "grasp": {"contacts": [{"link": 0, "index": int(reach[0][3 * i])},
                                                        {"link": 0, "index": int(reach[0][-1 - i])},
                                                        {"link": 1, "index": int(reach[1][2 * i])}]}},
                "t", "paper_ex1") for i in range(3)]
    jobs.append(Job("s", 4, {"id": "s", "object": "paper_ex1", "solve": {"seed": 0, "fraction": 0.5}},
                    "t", "paper_ex1"))
    log = jobs_mod.ResultLog(out)
    written, steps = [], []

    def progress(n):
        steps.append(n)
        written.append(len(_lines(out)))  # the lines are on disk when the bar moves

    jobs_mod.run_batch(jobs, log, chunk=32, progress=progress, flush_seconds=flush_seconds)
    log.finish()
    assert (steps, written) == steps_written
    emitted = []
    ref = run_chunk(jobs, emit=emitted.append)
    assert sorted(r["id"] for r in emitted) == sorted(r["id"] for r in ref) == ["c0", "c1", "c2", "s"]


def test_every_example_of_docs_batch_md_runs(tmp_path):
    text = DOC.read_text(encoding="utf-8")
    blocks = re.findall(r"```(\w*)\n(.*?)```", text, flags=re.DOTALL)
    job_lines = [b for lang, body in blocks if lang == "json" for b in body.splitlines() if b.strip()]
    assert job_lines, "docs/batch.md shows no job file"
    src = tmp_path / "jobs.jsonl"
    src.write_text("\n".join(job_lines) + "\n", encoding="utf-8")
    results = run_chunk(read_jobs(src))
    assert len(results) == len(job_lines)
    for r in results:
        assert "error" not in r, r
    # the certify_many example, with the reachability the CLI asks for
    (code,) = [body for lang, body in blocks if lang == "python" and "certify_many" in body]
    env: dict = {}
    exec(compile(code, str(DOC), "exec"), env)  # noqa: S102 - the documented example itself
    obj = env["obj"]
    assert len(env["res"].force_closure) == len(env["grasps"])
    for g in env["grasps"]:
        grasp = grasp_from_dict({"contacts": [{"link": a, "index": b} for a, b in g]}, "docs").resolve(obj)
        check_reachable(obj, grasp)


def test_quiet_keeps_the_torn_line_note(tmp_path, capsys):
    src = tmp_path / "j.jsonl"
    grasp = {"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 120}, {"link": 1, "index": 40},
                          {"link": 1, "index": 120}]}
    src.write_text(json.dumps({"id": "a", "object": "paper_ex1", "grasp": grasp}) + "\n", encoding="utf-8")
    out = tmp_path / "o.jsonl"
    out.write_text('{"id": "a", "kind"', encoding="utf-8")
    assert main(["batch", str(src), "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "torn last line" in err
    assert "jobs ran" not in err  # the summary is what --quiet silences
    assert [r["id"] for r in _lines(out)] == ["a"]


@pytest.mark.parametrize("flag", [["--out", "x.jsonl"], ["--certificates"], ["--retry-failed"]])
def test_certify_batch_only_options_without_batch_are_bad_input(tmp_path, capsys, monkeypatch, flag):
    monkeypatch.chdir(tmp_path)
    g = tmp_path / "g1.json"
    g.write_text(json.dumps({"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 120},
                                          {"link": 1, "index": 40}, {"link": 1, "index": 120}]}), encoding="utf-8")
    assert main(["certify", "paper_ex1", str(g), *flag]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag[0] in err[0] and "--batch" in err[0]
    assert not (tmp_path / "x.jsonl").exists()


def test_batch_help_lists_the_exit_codes(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["batch", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    epilog = text[text.index("exit status"):]
    for code in ("0", "1", "2", "130"):
        assert re.search(rf"^\s+{code}\s+\S", epilog, flags=re.MULTILINE), code

