"""Benchmark: the ``linf`` measure by enumeration (hull, Qhull) against the support loop (conic, no enumeration).

Both run on the same primitive wrenches (:func:`icr_opt.measures.polyhedral_measure`
with ``method="facets"`` and ``method="lp"``), on FC grasps of 3–8 contacts:
a 2D rigid box (d = 3, 2 edges per contact) and the 3D box with 4-edge
pyramids (d = 6).  The table gives, per contact count, the median time of
each method over the grasps, their ratio, the sums the enumeration hulled
and the largest relative difference of the two values.  A hull run above
``--hull-budget`` seconds stops the hull column for larger grasps.

Run: ``python benchmarks/bench_measures.py [--seeds N] [--hull-budget S]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median

import icr_opt
from icr_opt.errors import InputError
from icr_opt.measures import polyhedral_measure
from icr_opt.tolerance import DEFAULT


def _grasps(obj, k, seeds, **kw):
    out = []
    for s in range(seeds):
        try:
            r = icr_opt.find_fc_grasp(obj, [k], seed=s, **kw)
        except icr_opt.errors.IcrError:
            continue
        out.append(r.grasp)
    return out


def _timed(fn):
    t0 = time.perf_counter()
    r = fn()
    return r, time.perf_counter() - t0


def run(seeds: int, budget: float) -> list:
    rows = []
    for name, kw in (("rigid_box", {}), ("box_3d", {"cone_edges": 4})):
        obj = icr_opt.load_object(name)
        hull_on = True
        for k in range(3, 9):
            grasps = _grasps(obj, k, seeds, **kw)
            th, tc, hulled, diff = [], [], [], 0.0
            refused = None
            for g in grasps:
                P = icr_opt.analyze_grasp(obj, g, **kw).contact_set.primitives
                c, t = _timed(lambda: polyhedral_measure(P, "linf", method="lp", force_closure=True, tol=DEFAULT))
                tc.append(t)
                if not hull_on:
                    continue
                try:
                    h, t = _timed(lambda: polyhedral_measure(P, "linf", method="facets", force_closure=True,
                                                             tol=DEFAULT))
                except InputError as exc:
                    refused = str(exc).split(" (")[0]
                    continue
                th.append(t)
                hulled.append(h.iterations)
                diff = max(diff, abs(h.quality - c.quality) / h.quality)
                if t > budget:
                    hull_on = False
            rows.append({"object": name, "d": obj.dim, "k": k, "grasps": len(grasps),
                         "conic_ms": 1e3 * median(tc) if tc else None,
                         "hull_ms": 1e3 * median(th) if th else None,
                         "sums": int(median(hulled)) if hulled else None, "rel_diff": diff if th else None,
                         "hull_note": refused or ("" if th else "not run (budget)")})
            print(rows[-1], file=sys.stderr, flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--hull-budget", type=float, default=120.0)
    args = ap.parse_args()
    t0 = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load0 = os.getloadavg()
    rows = run(args.seeds, args.hull_budget)
    load1 = os.getloadavg()
    print(f"Measured {t0}; load average (1 min) {load0[0]:.2f} before, {load1[0]:.2f} after.\n")
    print("| object | d | contacts | grasps | hull (enumeration) ms | conic (support loop) ms | hull / conic |"
          " sums hulled | max rel. difference |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = f"{r['hull_ms'] / r['conic_ms']:.1f}x" if r["hull_ms"] and r["conic_ms"] else "–"
        hull = f"{r['hull_ms']:.1f}" if r["hull_ms"] else r["hull_note"]
        conic = f"{r['conic_ms']:.1f}" if r["conic_ms"] else "–"
        diff = f"{r['rel_diff']:.1e}" if r["rel_diff"] is not None else "–"
        print(f"| {r['object']} | {r['d']} | {r['k']} | {r['grasps']} | {hull} | {conic} | {ratio} |"
              f" {r['sums'] or '–'} | {diff} |")


if __name__ == "__main__":
    main()
