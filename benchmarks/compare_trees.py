"""Time the same workload on two checkouts of the package, interleaved, and report the ratios.

    python benchmarks/compare_trees.py OLD_TREE NEW_TREE [--rounds 5] [--out table.md]

Each round runs one fresh process per tree (alternating which goes first), with
``PYTHONPATH`` set to the tree, on the workload below; each process times every
step with ``time.perf_counter`` (best of ``--repeat`` calls after one warm-up
call) and prints JSON.  The table gives, per step, the median over rounds of
each tree's time and the median of the per-round ratios NEW / OLD, so that a
drift of the machine's load affects both trees alike.  The answers of every
step (FC, Q, region sizes, verify verdicts, batch verdicts) are compared too:
a ratio is only reported for steps whose answers are equal in both trees.

The workload is what a user calls through the public API: certify (both
backends), the FC search, the regions (both rules on ``hull``, ``cone`` on
``conic``), their re-test, and ``certify_many`` on 2D and 3D built-ins.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

WORKLOAD = r'''
import json, sys, time
import numpy as np
import icr_opt

REPEAT = int(sys.argv[1])
out = {}

def step(name, fn):
    answer = fn()
    best = float("inf")
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    out[name] = {"seconds": best, "answer": answer}

for name, seed in (("paper_ex4", 0), ("four_bar", 0), ("box_3d", 1), ("hinged_3d", 1)):
    obj = icr_opt.load_object(name)
    g = icr_opt.find_fc_grasp(obj, seed=seed).grasp
    step(f"{name}: find_fc_grasp", lambda: icr_opt.find_fc_grasp(obj, seed=seed).grasp.pairs())
    for be in ("hull", "conic"):
        step(f"{name}: analyze_grasp {be}",
             lambda: [bool((a := icr_opt.analyze_grasp(obj, g, backend=be)).force_closure), round(a.quality, 12)])
    for be, rule in (("hull", "primitive"), ("hull", "cone"), ("conic", "cone")):
        res = icr_opt.compute_icrs(obj, g, backend=be, rule=rule)
        step(f"{name}: compute_icrs {be} {rule}",
             lambda: icr_opt.compute_icrs(obj, g, backend=be, rule=rule).sizes)
        step(f"{name}: verify_icrs {be} {rule}",
             lambda: [bool((v := icr_opt.verify_icrs(obj, res, samples=10, endpoint_cap=20)).ok), v.n_grasps])
    rng = np.random.default_rng(0)
    links = [l for l, _ in g.pairs()]
    grasps = [[(l, int(rng.integers(obj.links[l].size))) for l in links] for _ in range(40)]
    step(f"{name}: certify_many hull (40)",
         lambda: icr_opt.certify_many(obj, grasps, backend="hull").force_closure.tolist())
print(json.dumps(out))
'''


def run(tree: str, repeat: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(Path(tree).resolve()))
    proc = subprocess.run([sys.executable, "-c", WORKLOAD, str(repeat)], env=env, capture_output=True, text=True,
                          check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=None, help="write the markdown table there (default: stdout)")
    args = ap.parse_args(argv)
    rounds = []
    for r in range(args.rounds):
        order = (args.old, args.new) if r % 2 == 0 else (args.new, args.old)
        got = {tree: run(tree, args.repeat) for tree in order}
        rounds.append((got[args.old], got[args.new]))
    steps = list(rounds[0][0])
    lines = [f"Interleaved: {args.rounds} rounds, best of {args.repeat} calls per step and round; "
             f"load average at the end {os.getloadavg()[0]:.2f}.", "",
             "| step | old (ms) | new (ms) | new / old (median of rounds) | same answers |", "|---|---:|---:|---:|---|"]
    for s in steps:
        old_t = statistics.median(o[s]["seconds"] for o, _ in rounds)
        new_t = statistics.median(n[s]["seconds"] for _, n in rounds)
        ratio = statistics.median(n[s]["seconds"] / o[s]["seconds"] for o, n in rounds)
        same = all(o[s]["answer"] == n[s]["answer"] for o, n in rounds)
        lines.append(f"| {s} | {1e3 * old_t:.2f} | {1e3 * new_t:.2f} | {ratio:.2f} | {'yes' if same else 'NO'} |"
                     if same else f"| {s} | {1e3 * old_t:.2f} | {1e3 * new_t:.2f} | (answers differ) | NO |")
    text = "\n".join(lines) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
