"""Benchmark: ``compute_icrs`` with the zone product on one BLAS thread (the default) and on BLAS's own threads.

The two settings (:data:`icr_opt.threads.SMALL_PRODUCT_THREADS` = 1 and
None) alternate call by call on the same FC grasps (paper_ex1–3 and chains
of 5, 6 and 8 ellipse links), medians; the regions are compared.  The machine's
load decides how much the threads cost: the 1-minute load average is
reported.  Run: ``python benchmarks/bench_threads.py [--quick]``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import cli, machine, median  # noqa: E402
from bench_conic import _chain  # noqa: E402

import icr_opt  # noqa: E402
import icr_opt.threads as threads  # noqa: E402
from icr_opt.search import find_fc_grasp  # noqa: E402


def _same(a, b) -> bool:
    return all(np.array_equal(x.indices, y.indices) for x, y in zip(a.regions, b.regions))


def run(quick: bool = False) -> dict:
    repeats = 5 if quick else 30
    objects = {name: icr_opt.load_object(name) for name in ("paper_ex1", "paper_ex2", "paper_ex3")}
    objects.update({f"chain{n}": _chain(n) for n in (5, 6, 8)})
    rows = []
    load = [os.getloadavg()[0]]
    try:
        for name, obj in objects.items():
            g = find_fc_grasp(obj, seed=1).grasp
            icr_opt.compute_icrs(obj, g)  # warm caches
            t = {1: [], None: []}
            res = {}
            for _ in range(repeats):
                for n in (1, None):
                    threads.SMALL_PRODUCT_THREADS = n
                    t0 = time.perf_counter()
                    res[n] = icr_opt.compute_icrs(obj, g)
                    t[n].append(time.perf_counter() - t0)
            rows.append({"object": name, "one_thread_ms": 1e3 * median(t[1]), "blas_threads_ms": 1e3 * median(t[None]),
                         "one_thread_max_ms": 1e3 * max(t[1]), "blas_threads_max_ms": 1e3 * max(t[None]),
                         "same_regions": _same(res[1], res[None])})
    finally:
        threads.SMALL_PRODUCT_THREADS = 1
    load.append(os.getloadavg()[0])
    return {"machine": machine(), "repeats": repeats, "rows": rows, "load_1min": load,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def markdown(res: dict) -> str:
    out = ["### The zone product on one BLAS thread (`bench_threads.py`)", "", f"`compute_icrs` (rule primitive, fraction 0.5), {res['repeats']} alternated calls per setting, {res['date']},"
           f" {res['machine']['cores']} cores, 1-minute load average {res['load_1min'][0]:.1f} before,"
           f" {res['load_1min'][1]:.1f} after.", "",
           "| object | one BLAS thread: median ms (max) | BLAS's threads: median ms (max) | same regions |",
           "|---|---|---|---|"]
    for r in res["rows"]:
        out.append(f"| {r['object']} | {r['one_thread_ms']:.2f} ({r['one_thread_max_ms']:.1f}) |"
                   f" {r['blas_threads_ms']:.2f} ({r['blas_threads_max_ms']:.1f}) | {r['same_regions']} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
