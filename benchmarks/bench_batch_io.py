"""Benchmark: ``icr-opt batch`` on certify jobs against ``certify_many`` alone, same grasps, one run.

* in this process: ``certify_many(obj, grasps).rows()`` on every grasp of
  the job file (margins read, as the result lines carry them), against
  :func:`icr_opt.jobs.run_batch` with its defaults (a write and an fsync per
  chunk, certify jobs 2048 per chunk) and with ``chunk=32, flush_seconds=0``
  (a write and an fsync per job, 32 jobs per ``certify_many`` call: the
  pattern before, kept as an option; on the first :data:`PER_LINE_JOBS` jobs
  only, an fsync per job being slow).  The process's heap (the job file's
  values, the modules) is frozen out of the garbage collector's walks first
  (``gc.freeze``, as the command does), so that ``certify_many`` is timed at
  its best;
* the whole command ``python -m icr_opt batch JOBS --out OUT --workers W``
  for W = 1 and 2, its own jobs/s (from its summary line: the run, without
  the start-up and the reading of the job file) and the wall time of the
  whole command, and with ``--base DIR`` the same commands run from an older
  checkout (e.g. ``git clone -q REPO /tmp/base && git -C /tmp/base checkout
  -q COMMIT``), alternated.  :data:`JOBS` jobs (64,000: enough that the
  start-up, about a second, is not the whole run; ``--quick``: 4,000).

Every measurement is repeated (:data:`REPEATS` times, alternating the
variants) and the median is reported with the 1-minute load average, and
with the machine's own two-process ratio (:func:`ceiling`: a pure-Python
loop in two processes against one), a reference for what two workers can get.  Run:
``python benchmarks/bench_batch_io.py [--quick] [--base DIR]``.
"""

from __future__ import annotations

import gc
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import cli_with_base, machine, median  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import icr_opt  # noqa: E402
from icr_opt.batch import certify_many  # noqa: E402
from icr_opt.jobs import ResultLog, read_jobs, run_batch  # noqa: E402
from icr_opt.search import default_contacts_per_link  # noqa: E402

#: Certify jobs of a full run (``--quick``: :data:`QUICK_JOBS`).
JOBS = 64000
QUICK_JOBS = 4000

#: Alternated repeats of every measurement (medians reported): the machine's speed wanders between runs.
REPEATS = 5

#: Jobs of the ``chunk=32, flush_seconds=0`` variant (an fsync per job).
PER_LINE_JOBS = 2000


def write_jobs(path: Path, name: str, n: int, seed: int = 0) -> list:
    """``n`` certify jobs of random reachable grasps on ``name``; returns the grasps as pair lists."""
    obj = icr_opt.load_object(name)
    rng = np.random.default_rng(seed)
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    grasps = [[(int(a), int(rng.choice(reach[a]))) for a in links] for _ in range(n)]
    path.write_text("".join(json.dumps({"id": k, "object": name, "grasp": {"contacts": [
        {"link": a, "index": b} for a, b in g]}}) + "\n" for k, g in enumerate(grasps)), encoding="utf-8")
    return grasps


def in_process(jobs_path: Path, name: str, grasps: list, repeats: int, tmp: Path) -> dict:
    obj = icr_opt.load_object(name)
    jobs = read_jobs(jobs_path)
    certify_many(obj, grasps[:50]).rows()  # warm up
    gc.freeze()  # the jobs, the grasps and the modules: out of the collector's walks, as in the command

    def run_log(subset=None, **kw) -> float:
        out = tmp / "inproc.jsonl"
        if out.exists():
            out.unlink()
        log = ResultLog(out)
        t = time.perf_counter()
        run_batch(jobs if subset is None else jobs[:subset], log, **kw)
        dt = time.perf_counter() - t
        log.finish()
        return dt

    def many() -> float:
        t = time.perf_counter()
        certify_many(obj, grasps).rows()
        return time.perf_counter() - t

    per_line = min(PER_LINE_JOBS, len(jobs))
    variants = {"certify_many": many, "run_batch": run_log,
                "run_batch_per_line": lambda: run_log(per_line, chunk=32, flush_seconds=0)}
    times: dict = {k: [] for k in variants}
    for _ in range(repeats):
        for k, f in variants.items():
            times[k].append(f())
    n = len(grasps)
    rates = {k: (per_line if k == "run_batch_per_line" else n) / median(v) for k, v in times.items()}
    return {"rates": rates, "ratio": rates["run_batch"] / rates["certify_many"],
            "ratio_per_line": rates["run_batch_per_line"] / rates["certify_many"]}


_RATE = re.compile(r"\(([0-9.]+) jobs/s\)")

#: One process's share of the machine's own two-process check (:func:`ceiling`): a pure-Python loop.
_SPIN = "s = 0\nfor i in range(12_000_000):\n    s += i\n"


def ceiling() -> float:
    """What two CPU-bound processes get on this machine against one: the loop :data:`_SPIN` run once alone and
    twice at once (two interpreters), the ratio of loops per second: a reference for what two processes get here
    (one short sample per repeat, taken before the commands, so a noisy one and not a bound)."""
    def wall(k: int) -> float:
        t = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", _SPIN]) for _ in range(k)]
        for p in procs:
            p.wait()
        return time.perf_counter() - t

    one = wall(1)
    return 2 * one / wall(2)


def commands(jobs_path: Path, n: int, repeats: int, tmp: Path, base: str | None) -> dict:
    """Whole ``icr-opt batch`` commands, alternated; medians of the summary's jobs/s and of the wall time."""
    roots = {"new": str(ROOT)} | ({"base": base} if base else {})
    runs: dict = {}
    loads = []
    ceilings = []
    for _ in range(repeats):
        ceilings.append(ceiling())
        for tag, root in roots.items():
            for w in (1, 2):
                out = tmp / f"{tag}{w}.jsonl"
                if out.exists():
                    out.unlink()
                env = dict(os.environ, PYTHONPATH=root)
                loads.append(os.getloadavg()[0])
                t = time.perf_counter()
                p = subprocess.run([sys.executable, "-m", "icr_opt", "batch", str(jobs_path), "--out", str(out),
                                    "--workers", str(w)], env=env, capture_output=True, text=True, cwd=root)
                wall = time.perf_counter() - t
                m = _RATE.search(p.stderr)
                lines = out.read_text(encoding="utf-8").count("\n") if out.exists() else 0
                if p.returncode != 0 or m is None or lines != n:
                    raise RuntimeError(f"{tag} --workers {w} failed ({p.returncode}): {p.stderr[-400:]}")
                runs.setdefault(f"{tag}_{w}", {"rate": [], "wall": []})
                runs[f"{tag}_{w}"]["rate"].append(float(m.group(1)))
                runs[f"{tag}_{w}"]["wall"].append(wall)
    res = {k: {"rate": median(v["rate"]), "wall": median(v["wall"])} for k, v in runs.items()}
    for tag in roots:
        res[f"{tag}_speedup"] = {"rate": res[f"{tag}_2"]["rate"] / res[f"{tag}_1"]["rate"],
                                 "wall": res[f"{tag}_1"]["wall"] / res[f"{tag}_2"]["wall"]}
    res["speedup_2_vs_1"] = res["new_speedup"]["rate"]
    res["load_1min"] = [min(loads), median(loads), max(loads)]
    res["two_process_ceiling"] = {"median": median(ceilings), "all": ceilings}
    return res


def same_lines(tmp: Path, base: str | None) -> bool | None:
    """Whether the results of the new and the base command are the same lines (in any order)."""
    if not base:
        return None
    def lines(name):
        return sorted((tmp / name).read_text(encoding="utf-8").splitlines())

    base = lines("base1.jsonl")
    return lines("new1.jsonl") == base and lines("new2.jsonl") == base and lines("base2.jsonl") == base


def run(quick: bool = False, base: str | None = None) -> dict:
    name = "paper_ex1"
    n, repeats = (QUICK_JOBS, 1) if quick else (JOBS, REPEATS)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        jobs_path = tmp / "jobs.jsonl"
        grasps = write_jobs(jobs_path, name, n)
        start = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        inproc = in_process(jobs_path, name, grasps, repeats, tmp)
        cmds = commands(jobs_path, n, repeats, tmp, base)
        same = same_lines(tmp, base)
    return {"machine": machine(), "example": name, "jobs": n, "repeats": repeats, "start": start,
            "in_process": inproc, "commands": cmds, "same_lines_as_base": same, "base": base}


def markdown(res: dict) -> str:
    ip, c = res["in_process"], res["commands"]
    r = ip["rates"]
    out = ["### `icr-opt batch` certify jobs against `certify_many` (`bench_batch_io.py`)", "", f"{res['jobs']} certify jobs on {res['example']} (random reachable grasps, default contacts per link),"
           f" {res['repeats']} alternated repeats, medians; started {res['start']} on {res['machine']['cores']}"
           f" cores, 1-minute load average {c['load_1min'][0]:.1f}–{c['load_1min'][2]:.1f}.", "",
           "| in this process | grasps/s | vs certify_many |", "|---|---|---|",
           f"| `certify_many(obj, grasps).rows()` | {r['certify_many']:.0f} | 1.00 |",
           f"| `run_batch` (defaults: a write + fsync per chunk, 2048 certify jobs per chunk) | {r['run_batch']:.0f} |"
           f" {ip['ratio']:.2f} |",
           f"| `run_batch(chunk=32, flush_seconds=0)` (a write + fsync per job; first {PER_LINE_JOBS} jobs) |"
           f" {r['run_batch_per_line']:.0f} | {ip['ratio_per_line']:.2f} |", "",
           "| `python -m icr_opt batch JOBS --out OUT --workers W` | jobs/s (its summary) | vs certify_many |"
           " wall s (whole command) | jobs / wall s |", "|---|---|---|---|---|"]
    for k in sorted(k for k in c if k.startswith(("new_", "base_")) and k.endswith(("_1", "_2"))):
        tag, w = k.rsplit("_", 1)
        out.append(f"| {'this branch' if tag == 'new' else 'base ' + str(res['base'])}, `--workers {w}` |"
                   f" {c[k]['rate']:.0f} | {c[k]['rate'] / r['certify_many']:.2f} | {c[k]['wall']:.2f} |"
                   f" {res['jobs'] / c[k]['wall']:.0f} |")
    out.append("")
    for tag in ("new", "base"):
        if f"{tag}_speedup" in c:
            sp = c[f"{tag}_speedup"]
            out.append(f"`--workers 2` / `--workers 1` ({'this branch' if tag == 'new' else 'base'}): "
                       f"{sp['rate']:.2f}× in jobs/s, {sp['wall']:.2f}× in wall time.")
    if "two_process_ceiling" in c:
        ce = c["two_process_ceiling"]
        out.append(f"Two CPU-bound processes against one on this machine (a pure-Python loop, run once per repeat"
                   f" before the commands): {ce['median']:.2f}× (median; "
                   + ", ".join(f"{x:.2f}" for x in ce["all"]) + f"); this branch's `--workers 2` reaches"
                   f" {c['new_speedup']['rate'] / ce['median']:.2f} of it in jobs/s.")
    if res["same_lines_as_base"] is not None:
        out.append(f"Same result lines as the base run (sorted, both worker counts): {res['same_lines_as_base']}.")
    return "\n".join(out) + "\n"

if __name__ == "__main__":
    cli_with_base(run, markdown)
