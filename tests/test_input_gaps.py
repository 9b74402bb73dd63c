"""The last input gaps of issue 10, defect 8, and the outputs of defect 6.

* A JSON object with a duplicate key is bad input (``json`` would keep the last value silently).
* An oversized file is refused from its size, before it is read or parsed.
* Errors are the only line on stderr, also without ``--quiet``: progress lines never come first.
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

import icr_opt.io
from icr_opt.cli import main
from icr_opt.errors import IcrError, InputError
from icr_opt.io import MAX_JSON_BYTES, load_grasp, load_object, parse_json, read_json

DATA = Path(__file__).resolve().parent / "data"


def run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("text, key", [
    ('{"friction": 0.5, "friction": 5.0, "joints": [[0, 0], [1, 0]], "links": []}', "friction"),
    ('{"contacts": [{"link": 0, "index": 1, "index": 7}]}', "index"),
    ('{"a": {"b": 1, "b": 1}}', "b"),
])
def test_duplicate_keys_are_bad_input(tmp_path, text, key):
    p = tmp_path / "dup.json"
    p.write_text(text)
    with pytest.raises(InputError, match=f"duplicate key '{key}'") as exc:
        read_json(p)
    assert str(p) in str(exc.value)
    with pytest.raises(ValueError):
        parse_json(text)
    assert parse_json('{"a": 1, "b": {"a": 2}}') == {"a": 1, "b": {"a": 2}}  # the same key in two objects is fine


def test_duplicate_key_in_a_grasp_file_exits_2(tmp_path, capsys):
    p = tmp_path / "grasp.json"
    p.write_text('{"contacts": [{"link": 0, "index": 3}, {"link": 0, "index": 40}, {"link": 0, "index": 90, '
                 '"link": 0}]}')
    rc, out, err = run(capsys, ["certify", "rigid_box", p])
    assert rc == 2 and out == "" and "duplicate key 'link'" in err and len(err.strip().splitlines()) == 1


def test_oversized_object_file_fails_fast_on_its_size(tmp_path):
    p = tmp_path / "big.json"
    with open(p, "wb") as fh:  # a sparse 100 MB file: refused from its size, before reading
        fh.truncate(100 * 10 ** 6)
    # the size check's message (a file read first would be refused as "more than ... bytes")
    with pytest.raises(InputError, match=f"file of {100 * 10 ** 6} bytes is above the limit of {MAX_JSON_BYTES}") as exc:
        load_object(p)
    assert str(p) in str(exc.value)
    assert 100 * 10 ** 6 > MAX_JSON_BYTES


def test_limit_applies_to_streams_without_a_size(tmp_path, monkeypatch):
    monkeypatch.setattr(icr_opt.io.files, "MAX_JSON_BYTES", 64)
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    text = '{"contacts": [' + ", ".join(['{"link": 0, "index": 1}'] * 20) + "]}"

    def feed():
        with open(fifo, "w") as fh:
            try:
                fh.write(text)
            except BrokenPipeError:
                pass

    writer = threading.Thread(target=feed, daemon=True)
    writer.start()
    with pytest.raises(InputError, match="limit"):
        load_grasp(fifo)
    writer.join(timeout=10)


def test_not_fc_grasp_error_is_one_line_without_quiet(tmp_path, capsys):
    g = tmp_path / "nonfc.json"
    g.write_text(json.dumps({"contacts": [{"link": 0, "index": 0}, {"link": 0, "index": 1}, {"link": 0, "index": 2}]}))
    rc, out, err = run(capsys, ["solve", "rigid_box", "--grasp", g, "--contacts", "3", "--improve", "2"])
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "not force closure" in err


def test_failed_search_error_is_one_line_without_quiet(capsys):
    rc, out, err = run(capsys, ["solve", "paper_ex2", "--contacts", "0,0,4", "--max-iter", "20"])
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1


def test_progress_lines_appear_after_success(capsys):
    rc, out, err = run(capsys, ["solve", "rigid_box"])
    assert rc == 0 and "searching an FC grasp on rigid_box" in err and "computed ICRs" in err
    assert "Q0 =" in out


@pytest.fixture(scope="module")
def box_3d_grasp(tmp_path_factory):
    from icr_opt.search import find_fc_grasp

    path = tmp_path_factory.mktemp("box_3d") / "grasp.json"
    pairs = find_fc_grasp(load_object("box_3d"), seed=0).grasp.pairs()
    path.write_text(json.dumps({"contacts": [{"link": int(a), "index": int(b)} for a, b in pairs]}))
    return path


@pytest.mark.parametrize("argv, progress", [
    (["solve", "paper_ex1"], ["searching an FC grasp on paper_ex1", "first FC grasp after"]),
    (["solve", "paper_ex1", "--optimize", "regions", "--budget", "0.2"], ["first FC grasp after", "optimizing regions"]),
    (["solve", "paper_ex1", "--improve", "1", "--backend", "conic"], ["searching an FC grasp", "first FC grasp after"]),
    (["solve", "box_3d"], ["searching an FC grasp on box_3d", "first FC grasp after"]),
    (["solve", "box_3d", "--grasp", "GRASP", "--contacts", "4"], ["note: --contacts and --improve apply"]),
], ids=["2d", "2d-optimize", "2d-conic-improve", "3d", "3d-grasp-note"])
def test_min_quality_above_q0_is_the_only_line(capsys, box_3d_grasp, argv, progress):
    """The threshold can be checked only against the grasp found; no line reports that search before the error.

    The same command with a threshold the grasp meets prints its progress lines."""
    argv = [box_3d_grasp if a == "GRASP" else a for a in argv]
    rc, out, err = run(capsys, argv + ["--min-quality", "1e9"])
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--min-quality" in lines[0] and "above the grasp's quality Q0" in lines[0], err
    rc, out, err = run(capsys, argv + ["--min-quality", "0.01"])  # below Q0 on each of these
    assert rc == 0 and "Q0 =" in out
    assert all(p in err for p in progress), err


def test_solve_reports_the_first_grasp_only_once_its_regions_exist():
    from icr_opt.optimize import solve

    said = []
    with pytest.raises(IcrError, match="above the grasp's quality"):
        solve(load_object("paper_ex1"), seed=0, min_quality=1e9, progress=said.append)
    assert said == []  # a short search: no periodic line, and no "first FC grasp after ..." before the error
    solve(load_object("paper_ex1"), seed=0, progress=said.append)
    assert len(said) == 1 and said[0].startswith("  first FC grasp after")
