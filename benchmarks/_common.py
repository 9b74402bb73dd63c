"""Small helpers shared by the benchmarks (timing, machine description)."""

from __future__ import annotations

import os
import platform
import statistics
import time


def best_of(fn, repeat: int = 5) -> float:
    """Smallest wall time of ``repeat`` calls of ``fn()`` (seconds)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def median(values) -> float:
    return float(statistics.median(values))


def machine() -> dict:
    """What the numbers were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import numpy
    import scipy

    info = {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__}
    try:
        import clarabel
        import cvxpy

        info["cvxpy"] = cvxpy.__version__
        info["clarabel"] = getattr(clarabel, "__version__", "?")
    except ImportError:
        pass
    return info


def cli(run, markdown) -> None:
    """Command line of a single benchmark: ``[--quick] [--json]``, result on stdout."""
    import argparse
    import json

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer seeds and grasps (a smoke run)")
    ap.add_argument("--json", action="store_true", help="print the raw results as JSON")
    a = ap.parse_args()
    res = run(a.quick)
    print(json.dumps(res, indent=2) if a.json else markdown(res))


def cli_with_base(run, markdown) -> None:
    """Command line of a benchmark that can also time an older checkout: ``[--quick] [--base DIR] [--json FILE]``."""
    import argparse
    import json
    from pathlib import Path

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--base", help="an older checkout to run the same commands from")
    ap.add_argument("--json", help="also write the results here")
    a = ap.parse_args()
    result = run(a.quick, a.base)
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=2), encoding="utf-8")
    print(markdown(result))
