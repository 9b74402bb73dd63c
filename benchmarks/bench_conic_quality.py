"""Benchmark: the ``conic`` backend's Q against one FC LP on every built-in, and its answers before and after.

Issue 26, item 6: conic FC + Q within 5× conic FC alone (median over the
built-ins), with the same Q to 1e-9 (relative).  Per built-in, on the FC
grasps of ``find_fc_grasp(obj, seed=s)`` (``s`` = 0, 1, 2), one process times
``force_closure`` alone and ``force_closure`` then ``quality`` alternately
(medians of ``--repeat`` calls each); the ratio of the two medians, per grasp,
then the median over the grasps, is the example's ratio.  The same process
also computes Q on random FC grasps of every 2D built-in, at its friction and
at μ = 1e-6 and 1e3 (near-degenerate and very wide cones), for the comparison.

``--before TREE`` (a checkout of the package from before the change, e.g.
``git archive <commit> | tar -x -C /tmp/old``) runs the same measurement in a
process on that tree and one on this one, alternately, ``--rounds`` times; the
table gives per example the median over rounds of each tree's ratio, and the
largest relative difference of Q over every grasp of both measurements.
Without it, only this tree is measured, with the private switch
``icr_opt.backends.conic.quality._ADJACENT`` off and on in the same process.

Run: ``python benchmarks/bench_conic_quality.py [--quick] [--before TREE] [--rounds 3] [--json]``.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TREE = HERE.parent


def _grasps(name: str, n_random: int):
    """(object, search grasps, random FC pair lists of a 2D object) of the built-in ``name``."""
    import numpy as np

    import icr_opt
    from icr_opt.backends import get_backend
    from icr_opt.contacts import grasp_contacts

    obj = icr_opt.load_object(name)
    searched = [icr_opt.find_fc_grasp(obj, seed=s).grasp.pairs() for s in range(3)]
    random = []
    if hasattr(obj, "n_links") and hasattr(obj.links[0], "size") and n_random:
        from icr_opt.search import default_contacts_per_link

        rng = np.random.default_rng(0)
        links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
        sizes = np.array([link.size for link in obj.links])
        be = get_backend("conic")
        for _ in range(20 * n_random):
            pairs = list(zip(links.tolist(), rng.integers(0, sizes[links]).tolist()))
            try:
                cs = grasp_contacts(obj, pairs)[0]
            except Exception:  # an unreachable sample: draw again
                continue
            if be.force_closure(cs).force_closure:
                random.append(pairs)
            if len(random) == n_random:
                break
    return obj, searched, random


def measure(quick: bool, switch: bool | None) -> dict:
    """This tree's ratios and Q values (``switch``: set ``_ADJACENT`` to it first; None: leave it)."""
    import icr_opt  # noqa: F401  (the tree on sys.path)
    from icr_opt.backends import conic, get_backend
    from icr_opt.contacts import grasp_contacts
    from icr_opt.io import all_examples
    from icr_opt.model import ArticulatedObject

    if switch is not None:
        importlib.import_module("icr_opt.backends.conic.quality")._ADJACENT = switch
    be = get_backend("conic")
    repeat = 3 if quick else 7
    out = {"ratio": {}, "fc_s": {}, "q_s": {}, "q": {}}
    for name in all_examples():
        obj, searched, random = _grasps(name, 4 if quick else 10)
        ratios, fcs, qs, values = [], [], [], []
        for pairs in searched:
            cs = grasp_contacts(obj, pairs)[0]
            t_fc, t_q = [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                be.force_closure(cs)
                t1 = time.perf_counter()
                fc = be.force_closure(cs)
                q = be.quality(cs, fc=fc)
                t2 = time.perf_counter()
                t_fc.append(t1 - t0)
                t_q.append(t2 - t1)
            fcs.append(statistics.median(t_fc))
            qs.append(statistics.median(t_q))
            ratios.append(qs[-1] / fcs[-1])
            values.append(float(q.quality))
        if "support_lp" in inspect.signature(conic.quality).parameters and isinstance(obj, ArticulatedObject):
            t_lp = []  # this tree's Q with Clarabel's cross-check of the upper bound (as before issue 26)
            for pairs in searched:
                cs = grasp_contacts(obj, pairs)[0]
                times = []
                for _ in range(repeat):
                    t0 = time.perf_counter()
                    conic.quality(cs, fc=be.force_closure(cs), support_lp=True)
                    times.append(time.perf_counter() - t0)
                t_lp.append(statistics.median(times))
            out.setdefault("lp_ratio", {})[name] = statistics.median(t / f for t, f in zip(t_lp, fcs))
        for pairs in random:
            for mu in (None, 1e-6, 1e3):
                cs = grasp_contacts(obj, pairs, mu=mu)[0]
                fc = be.force_closure(cs)
                values.append(float(be.quality(cs, fc=fc).quality) if fc.force_closure else 0.0)
        out["ratio"][name] = statistics.median(ratios)
        out["fc_s"][name] = statistics.median(fcs)
        out["q_s"][name] = statistics.median(qs)
        out["q"][name] = values
    return out


def _worker(tree: Path, switch: bool | None, quick: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    args = [sys.executable, str(Path(__file__).resolve()), "--worker"] + (["--quick"] if quick else [])
    if switch is not None:
        args += ["--switch", str(int(switch))]
    res = subprocess.run(args, env=env, capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"the measurement on {tree} failed:\n{res.stderr}")
    return json.loads(res.stdout)


def _worst(a: dict, b: dict) -> tuple[float, int]:
    """Largest relative difference of Q over every grasp of the two measurements, and how many grasps."""
    worst, n = 0.0, 0
    for name, qa in a["q"].items():
        for x, y in zip(qa, b["q"][name]):
            worst = max(worst, abs(x - y) / max(abs(x), abs(y), 1e-300))
            n += 1
    return worst, n


def run(quick: bool = False, before: str | None = None, rounds: int = 3) -> dict:
    """Both measurements, ``rounds`` times alternately (which goes first alternates too)."""
    names = ("before", "after")
    if before is None:
        jobs = {"before": (TREE, False), "after": (TREE, True)}
    else:
        jobs = {"before": (Path(before).resolve(), None), "after": (TREE, None)}
    got: dict = {k: [] for k in names}
    for r in range(rounds):
        for k in (names if r % 2 == 0 else names[::-1]):
            got[k].append(_worker(*jobs[k], quick))
    examples = list(got["after"][0]["ratio"])
    table = {}
    for name in examples:
        table[name] = {k: statistics.median(m["ratio"][name] for m in got[k]) for k in names}
        table[name].update({f"{k}_q_ms": 1e3 * statistics.median(m["q_s"][name] for m in got[k]) for k in names})
        table[name]["fc_ms"] = 1e3 * statistics.median(m["fc_s"][name] for m in got["after"])
        lp = [m["lp_ratio"][name] for m in got["after"] if name in m.get("lp_ratio", {})]
        table[name]["after_support_lp"] = statistics.median(lp) if lp else None
    worst = max(_worst(a, b)[0] for a in got["before"] for b in got["after"])
    return {"table": table, "median": {k: statistics.median(t[k] for t in table.values()) for k in names},
            "worst_rel_diff": worst, "grasps": _worst(got["before"][0], got["after"][0])[1],
            "before": "tree " + str(before) if before else "this tree, _ADJACENT off", "rounds": rounds,
            "quick": quick}


def markdown(r: dict) -> str:
    lines = [f"Before: {r['before']}; after: this tree; {r['rounds']} rounds, alternately.", "",
             "| example | FC (ms) | FC+Q before (ms) | FC+Q after (ms) | ratio before | ratio after |"
             " ratio after, `support_lp=True` |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name, t in r["table"].items():
        lp = "–" if t.get("after_support_lp") is None else f"{t['after_support_lp']:.2f}"
        lines.append(f"| {name} | {t['fc_ms']:.2f} | {t['before_q_ms']:.2f} | {t['after_q_ms']:.2f} "
                     f"| {t['before']:.2f} | {t['after']:.2f} | {lp} |")
    lines += ["", f"Median ratio (FC+Q) / FC over the {len(r['table'])} built-ins: before {r['median']['before']:.2f},"
              f" after {r['median']['after']:.2f}.  Q on {r['grasps']} grasps: largest relative difference"
              f" {r['worst_rel_diff']:.2g}."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats and random grasps (a smoke run)")
    ap.add_argument("--json", action="store_true", help="print the raw results as JSON")
    ap.add_argument("--before", help="a checkout of the package from before the change")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--switch", type=int, choices=(0, 1), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(measure(a.quick, None if a.switch is None else bool(a.switch))))
        return
    res = run(a.quick, a.before, a.rounds)
    print(json.dumps(res, indent=2) if a.json else markdown(res))


if __name__ == "__main__":
    main()
