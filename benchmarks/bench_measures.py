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
from icr_opt.backends.conic.measure_problems import minkowski_support  # noqa: E402
from icr_opt.backends.hull import compute_facets  # noqa: E402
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


def measure_rows(seeds: int, budget: float) -> list:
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
                c, t = _timed(lambda: polyhedral_measure(P, "linf", force_closure=True, tol=DEFAULT,
                                                              support_lp=minkowski_support))
                tc.append(t)
                if not hull_on:
                    continue
                try:
                    h, t = _timed(lambda: polyhedral_measure(P, "linf", force_closure=True, facets_of=compute_facets,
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


def run(quick: bool = False) -> dict:
    """:func:`measure_rows` for ``run_all.py``: 3 seeds and a 60 s hull budget (quick: 1 seed, 5 s)."""
    load0 = os.getloadavg()[0]
    rows = measure_rows(1 if quick else 3, 5.0 if quick else 60.0)
    return {"rows": rows, "load": [load0, os.getloadavg()[0]]}


def markdown(r: dict) -> str:
    """The section of ``report.md``: linf by enumeration (hull) against the support loop (conic)."""
    out = ["## Quality measure linf: enumeration (hull) vs support loop (conic), `bench_measures.py`", "",
           f"Load average (1 min) {r['load'][0]:.2f} before, {r['load'][1]:.2f} after.", "",
           "| object | d | contacts | grasps | hull (enumeration) ms | conic (support loop) ms | hull / conic |"
           " sums hulled | max rel. difference |", "|---|---|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        ratio = f"{row['hull_ms'] / row['conic_ms']:.1f}x" if row["hull_ms"] and row["conic_ms"] else "–"
        hull = f"{row['hull_ms']:.1f}" if row["hull_ms"] else row["hull_note"]
        conic = f"{row['conic_ms']:.1f}" if row["conic_ms"] else "–"
        diff = f"{row['rel_diff']:.1e}" if row["rel_diff"] is not None else "–"
        out.append(f"| {row['object']} | {row['d']} | {row['k']} | {row['grasps']} | {hull} | {conic} | {ratio} |"
                   f" {row['sums'] or '–'} | {diff} |")
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--hull-budget", type=float, default=120.0)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    rows = measure_rows(args.seeds, args.hull_budget)
    print(f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.\n")
    print(markdown({"rows": rows, "load": [load0, os.getloadavg()[0]]}))


if __name__ == "__main__":
    main()
