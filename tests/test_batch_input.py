"""Job files that ``icr-opt batch`` and ``certify --batch`` must refuse as a whole, and errors that come alone.

* A line with a duplicate key is bad input, as in object, grasp and result files (``json`` would keep
  the last value: the last ``id`` would win).
* A file without a job line (empty, or only blank lines) is bad input: nothing would run.
* Bad input is one line on stderr, exit 2, no results file; an unreachable ``--scheduler`` is reported
  before any progress bar or note.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import icr_opt
from icr_opt.cli import main
from icr_opt.errors import InputError
from icr_opt.io import read_user_file
from icr_opt.jobs import Job, read_jobs, run_chunk

DATA = Path(__file__).resolve().parent / "data"

GRASP = {"contacts": [{"link": 0, "index": 166}, {"link": 0, "index": 169}, {"link": 1, "index": 100},
                      {"link": 1, "index": 2}]}


def run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def only_line(err: str) -> str:
    lines = err.strip().splitlines()  # also splits at the carriage returns of a progress bar
    assert len(lines) == 1, err
    return lines[0]


def test_duplicate_id_in_a_job_line_is_bad_input(tmp_path, capsys):
    jobs = DATA / "batch_duplicate_key_jobs.jsonl"  # {"id": "a", "id": "b", ...}: "b" used to win silently
    out = tmp_path / "out.jsonl"
    rc, stdout, err = run(capsys, ["batch", jobs, "--out", out])
    line = only_line(err)
    assert rc == 2 and stdout == ""
    assert str(jobs) in line and "line 1" in line and "duplicate key 'id'" in line
    assert not out.exists()


@pytest.mark.parametrize("bad, key", [
    ('{"id": "x", "object": "paper_ex1", "object": "rigid_box", "grasp": GRASP}', "object"),
    ('{"id": "x", "object": "paper_ex1", "grasp": {"contacts": [], "contacts": GRASP_CONTACTS}}', "contacts"),
    ('{"id": "x", "object": "paper_ex1", "solve": {"seed": 1, "seed": 2}}', "seed"),
])
def test_duplicate_key_anywhere_in_a_job_line_refuses_the_file(tmp_path, capsys, bad, key):
    good = json.dumps({"id": "ok", "object": "paper_ex1", "grasp": GRASP})
    bad = bad.replace("GRASP_CONTACTS", json.dumps(GRASP["contacts"])).replace("GRASP", json.dumps(GRASP))
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(good + "\n\n" + bad + "\n", encoding="utf-8")
    out = tmp_path / "out.jsonl"
    rc, _, err = run(capsys, ["batch", jobs, "--out", out])
    line = only_line(err)
    assert rc == 2 and str(jobs) in line and "line 3" in line and f"duplicate key {key!r}" in line
    assert not out.exists()  # nothing ran, not even the good line
    # the same key in different objects of a line ("link", "index" in each contact) is no duplicate
    jobs.write_text(good + "\n", encoding="utf-8")
    assert main(["batch", str(jobs), "--out", str(out), "--quiet"]) == 0
    assert [json.loads(t)["id"] for t in out.read_text().splitlines()] == ["ok"]


def test_duplicate_key_in_a_grasp_line_of_certify_batch_is_bad_input(tmp_path, capsys):
    grasps = tmp_path / "grasps.jsonl"
    grasps.write_text(json.dumps(GRASP) + "\n" + '{"id": 7, "id": 8, "contacts": []}' + "\n", encoding="utf-8")
    out = tmp_path / "out.jsonl"
    rc, _, err = run(capsys, ["certify", "paper_ex1", "--batch", grasps, "--out", out])
    line = only_line(err)
    assert rc == 2 and str(grasps) in line and "line 2" in line and "duplicate key 'id'" in line
    assert not out.exists()


@pytest.mark.parametrize("text", ["", "\n", "  \n\t\n\r\n"], ids=["empty", "one-blank-line", "blank-lines"])
@pytest.mark.parametrize("command", ["batch", "certify"])
def test_a_file_without_job_lines_is_bad_input(tmp_path, capsys, text, command):
    path = tmp_path / "nothing.jsonl"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out.jsonl"
    argv = ["batch", path] if command == "batch" else ["certify", "paper_ex1", "--batch", path]
    rc, stdout, err = run(capsys, argv + ["--out", out])
    line = only_line(err)
    assert rc == 2 and stdout == ""
    assert str(path) in line and "empty or has only blank lines" in line
    assert not out.exists()


@pytest.fixture
def unreachable_scheduler(monkeypatch):
    """Dask's Client failing at once, as it does after its connect timeout on an address nobody answers."""
    distributed = pytest.importorskip("dask.distributed")

    def refuse(*args, **kwargs):
        raise OSError("Timed out trying to connect to tcp://10.255.255.1:8786 after 10 s")

    monkeypatch.setattr(distributed, "Client", refuse)


def test_unreachable_scheduler_is_the_only_line(tmp_path, capsys, unreachable_scheduler):
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"id": "a", "object": "paper_ex1", "grasp": GRASP}) + "\n", encoding="utf-8")
    rc, _, err = run(capsys, ["batch", jobs, "--out", tmp_path / "out.jsonl", "--scheduler", "tcp://10.255.255.1:8786"])
    line = only_line(err)  # no progress bar first (the bar used to start before the scheduler was reached)
    assert rc == 2 and "--scheduler" in line and "cannot reach" in line


def test_notes_of_a_rerun_are_not_printed_when_the_scheduler_is_unreachable(tmp_path, capsys, unreachable_scheduler):
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"id": "a", "object": "paper_ex1", "grasp": GRASP}) + "\n"
                    + json.dumps({"id": "b", "object": "missing.json", "grasp": GRASP}) + "\n", encoding="utf-8")
    out, again = tmp_path / "out.jsonl", tmp_path / "again.jsonl"
    assert main(["batch", str(jobs), "--out", str(out), "--quiet"]) == 1  # "b" gets an error line
    again.write_bytes(out.read_bytes())
    capsys.readouterr()
    rc, _, err = run(capsys, ["batch", jobs, "--out", out, "--retry-failed", "--scheduler", "tcp://10.255.255.1:8786"])
    line = only_line(err)  # not "retrying 1 failed job ..." first
    assert rc == 2 and "cannot reach" in line
    assert out.read_bytes() == again.read_bytes()  # a run that never started leaves --out as it was (its error line)
    rc, _, err = run(capsys, ["batch", jobs, "--out", again, "--retry-failed"])  # a run that starts says it
    assert rc == 1 and f"retrying 1 failed job recorded in {again}" in err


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


def test_jobs_file_errors_come_from_the_one_file_reader(tmp_path):
    for path in (tmp_path / "missing.jsonl", tmp_path):
        with pytest.raises(InputError) as theirs:
            read_jobs(path)
        with pytest.raises(InputError) as ours:
            read_user_file(path, "JSON-lines file")
        assert str(theirs.value) == str(ours.value) and str(path) in str(ours.value)
    bad = tmp_path / "latin1.jsonl"
    bad.write_bytes(b'{"id": "\xe9"}\n')
    with pytest.raises(InputError, match="cannot read"):
        read_jobs(bad)


def test_jobs_file_lines_keep_their_numbers(tmp_path):
    p = tmp_path / "jobs.jsonl"
    p.write_bytes(b'{"id": "a", "object": "rigid_box", "grasp": {"contacts": []}}\r\n\r\n'
                  b'{"id": "b\xe2\x80\xa8c", "object": "rigid_box", "grasp": {"contacts": []}}\n')
    jobs = read_jobs(p)
    assert [j.line for j in jobs] == [1, 3] and jobs[1].id == "b\u2028c"

