"""Benchmark: batch certification and the batch runner.

In this one run, on the same random grasps (default contacts per link,
reachable samples):

* ``certify_many(backend="hull")`` against the per-grasp ``analyze_grasp``
  loop (target ≥ 4×), also when its lazily computed margins are read, and
  with ``certificates=True`` (margins and certificates computed at once);
* conic force closure: ``certify_many(backend="conic",
  compute_quality=False)`` (batched margin LPs, several grasps per Clarabel
  call) against the per-grasp loop of the conic backend's
  ``force_closure`` (target ≥ 3×); and the full conic certification (FC and
  Q) against the ``analyze_grasp`` loop, for information;
* ``icr-opt batch`` on a job file of solve jobs (grasp search + ICRs) with
  ``--workers 1`` and ``--workers 2``: wall time of the whole command
  (process start-up included), alternated three times, medians and the
  load average.  The machine's core count and its other work bound what the
  second worker can add.

Each ratio compares two measurements of this run (best of a few repeats for
the in-process timings).  Run: ``python benchmarks/bench_batch.py [--quick]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_of, cli, machine, median  # noqa: E402

import icr_opt  # noqa: E402
from icr_opt.backends import get_backend  # noqa: E402
from icr_opt.batch import certify_many  # noqa: E402
from icr_opt.search import default_contacts_per_link  # noqa: E402
from icr_opt.wrench import contact_set  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _random_grasps(obj, n, rng):
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    return [[(int(a), int(rng.choice(reach[a]))) for a in links] for _ in range(n)]


def certify_rates(name: str, n: int, repeat: int, rng) -> dict:
    obj = icr_opt.load_object(name)
    grasps = _random_grasps(obj, n, rng)
    conic = get_backend("conic")
    # warm up both paths (imports, first Clarabel/cvxpy calls)
    certify_many(obj, grasps[:40], backend="conic")
    [icr_opt.analyze_grasp(obj, g, backend="conic") for g in grasps[:5]]
    t_loop_h = best_of(lambda: [icr_opt.analyze_grasp(obj, g) for g in grasps], repeat)
    t_batch_h = best_of(lambda: certify_many(obj, grasps), repeat)
    t_read_h = best_of(lambda: certify_many(obj, grasps).margin, repeat)
    t_fast_h = best_of(lambda: certify_many(obj, grasps, margins=False), repeat)
    t_cert_h = best_of(lambda: certify_many(obj, grasps, certificates=True), repeat)
    lazy = certify_many(obj, grasps)._pending
    screened = 0 if lazy is None else int(lazy[0].size)
    t_loop_fc = best_of(lambda: [conic.force_closure(contact_set(obj, g)) for g in grasps], repeat)
    t_batch_fc = best_of(lambda: certify_many(obj, grasps, backend="conic", compute_quality=False), repeat)
    t_fast_fc = best_of(lambda: certify_many(obj, grasps, backend="conic", compute_quality=False, margins=False),
                        repeat)
    t_loop_c = best_of(lambda: [icr_opt.analyze_grasp(obj, g, backend="conic") for g in grasps], 1)
    t_batch_c = best_of(lambda: certify_many(obj, grasps, backend="conic"), 1)
    fc = certify_many(obj, grasps).force_closure
    return {"example": name, "grasps": n, "fc_fraction": float(fc.mean()), "screened_fraction": screened / n,
            "hull_loop_per_s": n / t_loop_h, "hull_batch_per_s": n / t_batch_h, "hull_ratio": t_loop_h / t_batch_h,
            "hull_read_per_s": n / t_read_h, "hull_read_ratio": t_loop_h / t_read_h,
            "hull_fast_per_s": n / t_fast_h, "hull_fast_ratio": t_loop_h / t_fast_h,
            "hull_cert_per_s": n / t_cert_h, "hull_cert_ratio": t_loop_h / t_cert_h,
            "conic_fc_loop_per_s": n / t_loop_fc, "conic_fc_batch_per_s": n / t_batch_fc,
            "conic_fc_ratio": t_loop_fc / t_batch_fc, "conic_fc_fast_per_s": n / t_fast_fc,
            "conic_fc_fast_ratio": t_loop_fc / t_fast_fc,
            "conic_loop_per_s": n / t_loop_c, "conic_batch_per_s": n / t_batch_c, "conic_ratio": t_loop_c / t_batch_c}


def _solve_jobs(n: int) -> list:
    names = ["paper_ex1", "paper_ex2", "paper_ex3", "rigid_ellipse"]
    return [{"id": i, "object": names[i % len(names)], "solve": {"seed": i // len(names), "fraction": 0.5}}
            for i in range(n)]


def worker_scaling(n_jobs: int, repeats: int) -> dict:
    """``--workers 1`` and ``--workers 2`` on the same solve jobs, alternated ``repeats`` times; medians.

    The load average (1 min) is read before each command: other work on the
    machine takes cores from the second worker.
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = {"jobs": n_jobs, "repeats": repeats, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    times = {1: [], 2: []}
    loads = []
    with tempfile.TemporaryDirectory() as tmp:
        jobs = Path(tmp) / "jobs.jsonl"
        jobs.write_text("".join(json.dumps(j) + "\n" for j in _solve_jobs(n_jobs)))
        for r in range(repeats):
            for w in (1, 2):
                res = Path(tmp) / f"r{w}_{r}.jsonl"
                loads.append(os.getloadavg()[0])
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "icr_opt", "batch", str(jobs), "--out", str(res), "--workers",
                                str(w), "--chunk", "8", "--quiet"], env=env, check=False)
                times[w].append(time.perf_counter() - t0)
                out[f"workers_{w}_lines"] = sum(1 for _ in res.open())
    for w in (1, 2):
        out[f"workers_{w}_s"] = median(times[w])
        out[f"workers_{w}_all_s"] = times[w]
    out["speedups"] = [a / b for a, b in zip(times[1], times[2])]
    out["speedup"] = median(out["speedups"])
    out["load_1min"] = [min(loads), median(loads), max(loads)]
    return out


def run(quick: bool = False) -> dict:
    rng = np.random.default_rng(0)
    n, repeat, n_jobs, repeats = (300, 1, 40, 1) if quick else (2000, 3, 1200, 3)
    start = (time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0])
    rows = [certify_rates(name, n, repeat, rng) for name in ("paper_ex1", "paper_ex3", "palm_two_fingers")]
    certify = {"start": start[0], "load_1min": [start[1], os.getloadavg()[0]]}
    return {"machine": machine(), "rows": rows, "certify": certify, "scaling": worker_scaling(n_jobs, repeats),
            "targets": {"hull_ratio": 4.0, "conic_fc_ratio": 3.0}}


def markdown(res: dict) -> str:
    out = ["### Batch certification (`certify_many`) vs per-grasp loops, same grasps, one run", "",
           "Grasps per second; ratio = loop time / batch time.", "",
           "| example | grasps | FC share | screened | hull loop | hull batch | ratio | hull batch + margins read |"
           " ratio | hull batch, certificates=True | ratio | hull batch, margins=False | ratio | conic FC loop |"
           " conic FC batch | ratio | conic FC batch, margins=False | ratio | conic FC+Q loop | conic FC+Q batch |"
           " ratio |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        out.append(f"| {r['example']} | {r['grasps']} | {r['fc_fraction']:.2f} | {r['screened_fraction']:.2f} | "
                   f"{r['hull_loop_per_s']:.0f} | {r['hull_batch_per_s']:.0f} | {r['hull_ratio']:.1f}x | "
                   f"{r['hull_read_per_s']:.0f} | {r['hull_read_ratio']:.1f}x | {r['hull_cert_per_s']:.0f} | "
                   f"{r['hull_cert_ratio']:.1f}x | {r['hull_fast_per_s']:.0f} | "
                   f"{r['hull_fast_ratio']:.1f}x | {r['conic_fc_loop_per_s']:.0f} | "
                   f"{r['conic_fc_batch_per_s']:.0f} | {r['conic_fc_ratio']:.1f}x | {r['conic_fc_fast_per_s']:.0f} | "
                   f"{r['conic_fc_fast_ratio']:.1f}x | {r['conic_loop_per_s']:.0f} | "
                   f"{r['conic_batch_per_s']:.0f} | {r['conic_ratio']:.1f}x |")
    s = res["scaling"]
    c = res["certify"]
    out += ["", f"Certification rows started {c['start']}; 1-minute load average {c['load_1min'][0]:.1f} before them,"
            f" {c['load_1min'][1]:.1f} after."]
    out += ["", "Loops: `analyze_grasp` per grasp (hull; conic FC+Q) and the conic backend's `force_closure` per"
            " grasp (conic FC). Screened: share of the grasps the numpy test proves not FC, which skip Qhull;"
            " `hull batch` (the default) computes their margins only when `.margin` is read, `+ margins read`"
            " reads them (from the part of each hull near the origin, `icr_opt.batch_hull`), `certificates=True`"
            " computes them at once with the certificates, `margins=False` leaves them NaN (same FC and Q in all"
            " four)."
            " Targets: hull ratio ≥ 4×, conic FC ratio ≥ 3×.", "",
            f"`icr-opt batch` on {s['jobs']} solve jobs (search + ICRs; paper_ex1–3, rigid_ellipse), whole command"
            f" (`python -m icr_opt batch JOBS --out OUT --workers W --chunk 8 --quiet`), {s['repeats']} alternated"
            f" runs each, medians: `--workers 1` {s['workers_1_s']:.1f} s, `--workers 2` {s['workers_2_s']:.1f} s,"
            f" speed-up {s['speedup']:.2f}× (runs: " + ", ".join(f"{x:.2f}×" for x in s["speedups"]) +
            f") on {res['machine']['cores']} cores, {s['date']}, 1-minute load average before the runs"
            f" {s['load_1min'][0]:.1f}–{s['load_1min'][2]:.1f} (median {s['load_1min'][1]:.1f}); results:"
            f" {s['workers_1_lines']} and {s['workers_2_lines']} lines."]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
