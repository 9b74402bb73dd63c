"""``icr-opt batch`` details found by a new user: results written per finished job (also inside a
chunk, also on Ctrl-C), a job's ``mu`` of 0, the documented examples, ``--quiet`` and the torn-line
note, ``certify --out`` without ``--batch``, and the exit codes in ``batch --help``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import icr_opt
import icr_opt.jobs as jobs_mod
import icr_opt.jobs.run as jobs_run
from icr_opt.cli import main
from icr_opt.grasp import check_reachable
from icr_opt.io import grasp_from_dict
from icr_opt.jobs import Job, read_jobs, run_chunk

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "batch.md"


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


def test_results_are_emitted_one_by_one_and_progress_advances_per_job(tmp_path):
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

    jobs_mod.run_batch(jobs, log, chunk=32, progress=progress)
    log.finish()
    assert steps == [1, 1, 1, 1]
    assert written == [1, 2, 3, 4]
    emitted = []
    ref = run_chunk(jobs, emit=emitted.append)
    assert sorted(r["id"] for r in emitted) == sorted(r["id"] for r in ref) == ["c0", "c1", "c2", "s"]


@pytest.mark.parametrize("mu, ok", [(0, True), (0.0, True), (0.4, True), (-0.1, False), (float("nan"), False),
                                    (True, False)])
def test_job_mu_zero_is_frictionless_and_negative_is_refused(mu, ok):
    grasp = {"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 120}, {"link": 1, "index": 40},
                          {"link": 1, "index": 120}]}
    job = Job("m", 1, {"id": "m", "object": "paper_ex1", "grasp": grasp, "mu": mu}, "t", "paper_ex1")
    (res,) = run_chunk([job])
    if not ok:
        assert "mu" in res["error"]["message"]
        return
    assert "error" not in res, res
    ref = icr_opt.analyze_grasp(icr_opt.load_object("paper_ex1"), [(c["link"], c["index"])
                                                                  for c in grasp["contacts"]], mu=float(mu))
    assert res["force_closure"] == ref.force_closure
    assert res["quality"] == pytest.approx(ref.quality, rel=1e-12)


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
