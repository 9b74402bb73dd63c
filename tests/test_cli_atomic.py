"""The CLI never leaves a partial output file.

After any failed or interrupted ``icr-opt solve --out/--plot`` run, each
target file either does not exist or still holds its previous, complete
content, and the directory holds no temporary files.  Failures are one-line
errors with exit status 2; interrupts exit with 130.

In-process cases call :func:`icr_opt.cli.main` with the writer's system
calls monkeypatched to fail or raise ``KeyboardInterrupt`` at the worst
moment; subprocess cases send a real SIGINT to ``python -m icr_opt``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import icr_opt.io.files
from icr_opt.cli import main

REPO = Path(__file__).resolve().parent.parent
PREVIOUS = '{"previous": "complete content"}\n'


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """An empty directory as the working directory, with one previous result file in it."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "result.json").write_text(PREVIOUS)
    (tmp_path / "fig.png").write_bytes(b"previous figure")
    return tmp_path


def listing(directory: Path) -> set:
    return set(os.listdir(directory))


def assert_untouched(directory: Path, expected=frozenset({"result.json", "fig.png"})):
    """Only the previous files, with their previous content, and nothing else (no temporaries)."""
    assert listing(directory) == set(expected), f"left behind: {sorted(listing(directory) - set(expected))}"
    if "result.json" in expected:
        assert (directory / "result.json").read_text() == PREVIOUS
    if "fig.png" in expected:
        assert (directory / "fig.png").read_bytes() == b"previous figure"


def fc_grasp_file(directory: Path) -> Path:
    p = directory / "fc.grasp.json"
    # Opposed fingers at the middle of the short sides of rigid_box, plus one on top: FC.
    p.write_text(json.dumps({"contacts": [{"link": 0, "point": [-1.0, 0.0]}, {"link": 0, "point": [1.0, 0.0]},
                                          {"link": 0, "point": [0.0, 0.5]}]}))
    return p


def run_main(argv, capsys) -> tuple:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------- failures


def test_out_into_missing_directory_fails_cleanly(workdir, capsys):
    code, _, err = run_main(["solve", "rigid_box", "--quiet", "--out", "missing/dir/result.json"], capsys)
    assert code == 2 and "error" in err and "Traceback" not in err
    assert not (workdir / "missing").exists()
    assert_untouched(workdir)


def test_failing_search_keeps_previous_result(workdir, capsys):
    code, _, err = run_main(["solve", "paper_ex2", "--quiet", "--contacts", "1,1,1", "--max-iter", "3",
                             "--out", "result.json", "--plot", "fig.png"], capsys)
    assert code == 2 and "force-closure" in err
    assert_untouched(workdir)


def test_refused_contact_counts_keep_previous_result(workdir, capsys):
    code, _, err = run_main(["solve", "paper_ex2", "--quiet", "--contacts", "4,0,0", "--out", "result.json"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert_untouched(workdir)


def test_non_fc_start_grasp_keeps_previous_result(workdir, capsys):
    g = workdir / "bad.grasp.json"
    g.write_text(json.dumps({"contacts": [{"link": 0, "point": [x, -0.5]} for x in (-0.5, 0.0, 0.5)]}))
    code, _, err = run_main(["solve", "rigid_box", "--quiet", "--grasp", str(g), "--out", "result.json"], capsys)
    assert code == 2 and "not force closure" in err
    assert_untouched(workdir, {"result.json", "fig.png", "bad.grasp.json"})


def test_out_onto_a_directory_is_a_clean_error(workdir, capsys):
    (workdir / "taken.json").mkdir()
    code, _, err = run_main(["solve", "rigid_box", "--quiet", "--out", "taken.json"], capsys)
    assert code == 2 and "Traceback" not in err
    assert (workdir / "taken.json").is_dir() and not os.listdir(workdir / "taken.json")
    assert_untouched(workdir, {"result.json", "fig.png", "taken.json"})


def _assert_complete_result_or_previous(path: Path):
    text = path.read_text()
    if text != PREVIOUS:
        data = json.loads(text)  # complete JSON, not a prefix
        assert data["force_closure"] is True and len(data["regions"]) == 3


def test_plot_into_missing_directory_writes_no_result(workdir, capsys, monkeypatch):
    """Every output path is checked before any work: nothing is computed, nothing written."""
    import icr_opt.search

    monkeypatch.setattr(icr_opt.search, "find_fc_grasp", _interrupt)  # would exit 130 if the work had started
    for out in ("result.json", "o.json"):
        code, _, err = run_main(["solve", "rigid_box", "--out", out, "--plot", "nowhere/fig.png"], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "nowhere" in err
        assert_untouched(workdir)


def test_plot_with_unknown_format_writes_no_result(workdir, capsys, monkeypatch):
    """matplotlib refuses the suffix: refused before any work, and no result file appears."""
    import icr_opt.search

    monkeypatch.setattr(icr_opt.search, "find_fc_grasp", _interrupt)
    code, _, err = run_main(["solve", "rigid_box", "--out", "new.json", "--plot", "fig.xyz"], capsys)
    assert code == 2 and "fig.xyz" in err and len(err.strip().splitlines()) == 1
    assert_untouched(workdir)


def test_two_outputs_to_one_file_are_refused(workdir, capsys):
    code, _, err = run_main(["solve", "rigid_box", "--quiet", "--out", "same.png", "--plot", "./same.png"], capsys)
    assert code == 2 and "two outputs" in err
    assert_untouched(workdir)


def test_failed_figure_leaves_no_result(workdir, capsys, monkeypatch):
    """The figure fails after the work: the result file is not written either (all outputs or none)."""
    from matplotlib.figure import Figure

    def failing_savefig(self, fname, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", failing_savefig)
    code, _, err = run_main(["solve", "rigid_box", "--quiet", "--out", "new.json", "--plot", "fig.png"], capsys)
    assert code == 2 and "No space left" in err and "fig.png" in err
    assert_untouched(workdir)


def test_success_replaces_the_file_whole_with_usual_permissions(workdir, capsys):
    code, out, _ = run_main(["solve", "rigid_box", "--quiet", "--out", "result.json"], capsys)
    assert code == 0 and "wrote result.json" in out
    data = json.loads((workdir / "result.json").read_text())
    assert data["force_closure"] is True and data["object"] == "rigid_box"
    umask = os.umask(0)
    os.umask(umask)
    assert (workdir / "result.json").stat().st_mode & 0o777 == 0o666 & ~umask
    assert listing(workdir) == {"result.json", "fig.png"}


# --------------------------------------------------------------------------- interrupts (in process)


def _interrupt(*_args, **_kwargs):
    raise KeyboardInterrupt


def test_interrupt_during_fsync_keeps_previous_result(workdir, capsys, monkeypatch):
    monkeypatch.setattr(icr_opt.io.files.os, "fsync", _interrupt)
    code, _, err = run_main(["solve", "rigid_box", "--quiet", "--out", "result.json"], capsys)
    assert code == 130 and "interrupted" in err
    assert_untouched(workdir)


def test_interrupt_at_rename_keeps_previous_result(workdir, capsys, monkeypatch):
    monkeypatch.setattr(icr_opt.io.files.os, "replace", _interrupt)
    code, _, _ = run_main(["solve", "rigid_box", "--quiet", "--out", "result.json"], capsys)
    assert code == 130
    assert_untouched(workdir)


def test_interrupt_half_way_through_writing_keeps_previous_result(workdir, capsys, monkeypatch):
    real_open = open

    class HalfWriter:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()
            return False

        def write(self, text):
            self.fh.write(text[: len(text) // 2])
            self.fh.flush()
            raise KeyboardInterrupt

        def __getattr__(self, name):
            return getattr(self.fh, name)

    def fake_open(file, mode="r", *args, **kwargs):
        fh = real_open(file, mode, *args, **kwargs)
        return HalfWriter(fh) if "w" in mode else fh

    monkeypatch.setattr(icr_opt.io.files, "open", fake_open, raising=False)
    code, _, _ = run_main(["solve", "rigid_box", "--quiet", "--out", "result.json"], capsys)
    assert code == 130
    assert_untouched(workdir)


def test_interrupt_while_computing_regions_writes_nothing(workdir, capsys, monkeypatch):
    import icr_opt.icr

    monkeypatch.setattr(icr_opt.icr, "compute_icrs", _interrupt)
    code, _, _ = run_main(["solve", "rigid_box", "--quiet", "--out", "result.json", "--plot", "fig.png"], capsys)
    assert code == 130
    assert_untouched(workdir)


def test_interrupt_while_saving_the_figure_keeps_previous_figure(workdir, capsys, monkeypatch):
    from matplotlib.figure import Figure

    def partial_savefig(self, fname, *args, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", partial_savefig)
    code, _, _ = run_main(["solve", "rigid_box", "--quiet", "--out", "new.json", "--plot", "fig.png"], capsys)
    assert code == 130
    assert_untouched(workdir)  # the result is written only together with the figure: neither, here


# --------------------------------------------------------------------------- real SIGINT (subprocess)


#: Seconds after which a process that should have reached a point is taken as hung. Only a stuck run gets
#: there: nothing here asserts how long anything takes.
HANG_GUARD = 300.0


class _Stderr:
    """The lines of ``proc.stderr``, read by a thread, so that waiting for one never blocks past the hang guard."""

    def __init__(self, proc: subprocess.Popen):
        self.lines: list = []
        self.changed = threading.Condition()
        self.reader = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.reader.start()

    def _read(self, proc) -> None:
        for line in proc.stderr:
            with self.changed:
                self.lines.append(line)
                self.changed.notify_all()
        with self.changed:
            self.lines.append(None)  # end of the stream
            self.changed.notify_all()

    def text(self) -> str:
        return "".join(line for line in self.lines if line is not None)

    def wait_for(self, marker: str) -> bool:
        """True once a line holds ``marker``; False when the stream ends without one or the hang guard passes."""
        with self.changed:
            self.changed.wait_for(lambda: any(line is None or marker in line for line in self.lines),
                                  timeout=HANG_GUARD)
            return any(line is not None and marker in line for line in self.lines)


def _spawn(args, cwd: Path, code: str | None = None) -> tuple:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
    cmd = [sys.executable, "-c", code, *args] if code else [sys.executable, "-m", "icr_opt", *args]
    # SIGINT at its default in the child: a run started in the background by a non-interactive shell (as CI
    # may be) inherits it ignored, and Python then installs no KeyboardInterrupt handler
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)
    return proc, _Stderr(proc)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(proc: subprocess.Popen, err: _Stderr, marker: str) -> None:
    """Wait until a line of stderr holds ``marker``; fail if the process ends first or hangs."""
    if not err.wait_for(marker):
        proc.kill()
        proc.wait()
        err.reader.join()
        pytest.fail(f"never saw {marker!r}; stderr:\n{err.text()}")


def _interrupt_and_collect(proc: subprocess.Popen, err: _Stderr) -> tuple:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=HANG_GUARD)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail("the process did not stop after SIGINT")
    out = proc.stdout.read()
    err.reader.join()
    return proc.returncode, out, err.text()


SEARCH_NEVER_SUCCEEDS = """
import sys
from icr_opt.backends.hull import HullBackend
HullBackend.is_force_closure = staticmethod(lambda *args, **kwargs: False)  # every grasp tried is refused
from icr_opt.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigint_during_search_leaves_previous_result(workdir):
    # the search cannot end (no grasp is accepted, and --max-iter is huge), so it is still running when
    # interrupted on any machine; its periodic progress line shows that it is inside the search loop
    proc, err = _spawn(["solve", "paper_ex2", "--max-iter", "100000000", "--out", "result.json"], workdir,
                       code=SEARCH_NEVER_SUCCEEDS)
    _wait_for(proc, err, "searching: iteration")
    code, _, text = _interrupt_and_collect(proc, err)
    assert code == 130, text
    assert "interrupted" in text and "Traceback" not in text
    assert_untouched(workdir)


WRITER_STALLS = """
import os, sys, time
import icr_opt.io.files
def stalled_fsync(fd):
    print("FSYNC-REACHED", file=sys.stderr, flush=True)
    time.sleep(600)  # until the SIGINT (a hang guard, never an expected wait)
icr_opt.io.files.os.fsync = stalled_fsync
from icr_opt.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigint_inside_the_atomic_write_leaves_previous_result(workdir):
    proc, err = _spawn(["solve", "rigid_box", "--quiet", "--out", "result.json"], workdir, code=WRITER_STALLS)
    _wait_for(proc, err, "FSYNC-REACHED")
    # the temporary file exists right now, holding the new text
    assert any(name.endswith(".tmp.json") for name in listing(workdir))
    code, _, text = _interrupt_and_collect(proc, err)
    assert code == 130, text
    assert_untouched(workdir)
